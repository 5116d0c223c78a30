"""landmarks: dlib's 68 points against hand-annotated iBUG files and by invariants."""
import pathlib

import cv2
import numpy as np
import pytest

from betty_vision import face
from betty_vision import landmarks as lm

SHARED_FACES = pathlib.Path(__file__).resolve().parents[3] / 'shared' / 'faces'
DEV_SET = pathlib.Path(__file__).resolve().parents[2] / 'bench' / 'portraits'


def _box_around(points):
    """The square (x, y, w, h) box that spans the jaw's width, brows to chin."""
    x0, x1 = points[lm.JAW, 0].min(), points[lm.JAW, 0].max()
    y0 = min(points[lm.BROW_R, 1].min(), points[lm.BROW_L, 1].min())
    y1 = points[lm.JAW, 1].max()
    side = max(x1 - x0, y1 - y0)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return (cx - 0.5 * side, cy - 0.5 * side, side, side)


def _read_pts(path):
    lines = path.read_text().split('{')[1].split('}')[0].split()
    return np.array(lines, dtype=float).reshape(-1, 2)


# breakingbad.pts annotates a head turned near profile, where the 68-point model is known
# to fail (26 % of the face width); tongue.pts has the 19 points of the tongue only.
# Boxes: the annotation's own, shifted by 10 % of the face (a detector's box is never
# exact), and the detector's. einstein's head is tilted: from the detector's box, a fit
# refined from its own points drifted to 40 % of the face width off
@pytest.mark.parametrize('start', ['shifted annotation box', 'detector box'])
@pytest.mark.parametrize('name', ['einstein.jpg', 'takeo.ppm'])
def test_points_match_the_hand_annotation(name, start):
    photo = SHARED_FACES / name
    if not photo.is_file():
        pytest.skip(f'{photo} is not on this machine')
    truth = _read_pts(photo.with_suffix('.pts'))
    gray = cv2.imread(str(photo), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = _box_around(truth)
    box = ((x + 0.1 * w, y - 0.1 * h, w * 1.1, h * 1.1) if start == 'shifted annotation box'
           else face.detect_photo(cv2.imread(str(photo)))[0])
    found = lm.locate(gray, box)
    error = np.linalg.norm(found - truth, axis=1).mean() / lm.face_width(truth)
    assert found.shape == (68, 2) and error < 0.07, error


@pytest.mark.parametrize('name', ['guido.jpg', 'guillaume_paumier.jpg'])
def test_a_turned_head_gets_the_points_of_dlibs_own_detector(name):
    # the predictor's intended use is a box of dlib's HOG detector on the whole photo; from
    # the Haar box, a fit refined from its own points put an eye on the cheek (17 and 28 %
    # of the face width off)
    import dlib
    photo = cv2.imread(str(DEV_SET / name))
    gray = face.to_gray(photo)
    box = face.detect_photo(photo)[0]
    found = lm.locate(gray, box)
    (r,) = [r for r in dlib.get_frontal_face_detector()(gray, 0)
            if box[0] <= r.center().x <= box[0] + box[2]]
    reference = lm._predict(gray, (r.left(), r.top(), r.width(), r.height()))
    error = np.linalg.norm(found - reference, axis=1).mean() / lm.face_width(reference)
    assert error < 0.06, error


def test_the_hog_box_is_the_face_inside_the_given_box(astronaut):
    gray = face.to_gray(astronaut)
    x, y, w, h = face.detect(astronaut)[0]
    got = lm.hog_box(gray, (x, y, w, h))
    assert got is not None
    cx, cy = got[0] + 0.5 * got[2], got[1] + 0.5 * got[3]
    assert x <= cx <= x + w and y <= cy <= y + h and 0.5 * w < got[2] < 1.5 * w
    assert lm.hog_box(gray, (5, 5, 60, 60)) is None          # a corner of the picture


def test_without_a_hog_box_the_points_start_from_the_given_box():
    # a face the HOG detector does not see (here: a flat grey picture) still gets its 68
    # points, inside the neighbourhood of the box
    gray = np.full((200, 200), 128, np.uint8)
    box = (60, 50, 80, 80)
    assert lm.hog_box(gray, box) is None
    pts = lm.locate(gray, box)
    assert pts.shape == (68, 2) and np.all(np.isfinite(pts))
    assert np.all(np.abs(pts.mean(axis=0) - (100, 90 + lm.HAAR_TO_HOG['dy'] * 80)) < 40)


def test_the_layout_of_a_face(astronaut):
    gray = face.to_gray(astronaut)
    pts = lm.locate(gray, face.detect(astronaut)[0])
    eyes = lm.eye_centres(pts)
    assert eyes[0, 0] < eyes[1, 0]                      # the sitter's right eye: image left
    assert eyes[:, 1].max() < pts[33, 1] < pts[lm.LIPS_OUTER, 1].min() < pts[8, 1]
    assert pts[lm.BROW_R, 1].mean() < eyes[0, 1]


def test_the_points_do_not_depend_on_the_box_much(astronaut):
    gray = face.to_gray(astronaut)
    x, y, w, h = face.detect(astronaut)[0]
    a = lm.locate(gray, (x, y, w, h))
    b = lm.locate(gray, (x - 0.08 * w, y + 0.05 * h, 1.15 * w, 1.15 * h))
    assert np.linalg.norm(a - b, axis=1).mean() < 0.02 * lm.face_width(a)


def test_a_colour_image_is_refused(astronaut):
    with pytest.raises(ValueError):
        lm.locate(astronaut, (0, 0, 10, 10))
