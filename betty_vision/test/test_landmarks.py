"""landmarks: dlib's 68 points against hand-annotated iBUG files and by invariants."""
import pathlib

import cv2
import numpy as np
import pytest

from betty_vision import face
from betty_vision import landmarks as lm

SHARED_FACES = pathlib.Path(__file__).resolve().parents[3] / 'shared' / 'faces'


def _read_pts(path):
    lines = path.read_text().split('{')[1].split('}')[0].split()
    return np.array(lines, dtype=float).reshape(-1, 2)


# breakingbad.pts annotates a head turned near profile, where the 68-point model is known
# to fail (26 % of the face width); tongue.pts has the 19 points of the tongue only
@pytest.mark.parametrize('name', ['einstein.jpg', 'takeo.ppm'])
def test_points_match_the_hand_annotation(name):
    photo = SHARED_FACES / name
    if not photo.is_file():
        pytest.skip(f'{photo} is not on this machine')
    truth = _read_pts(photo.with_suffix('.pts'))
    gray = cv2.imread(str(photo), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = lm.box_from_points(truth)
    # a detector's box is never exact: start from one shifted by 10 % of the face
    found = lm.locate(gray, (x + 0.1 * w, y - 0.1 * h, w * 1.1, h * 1.1))
    error = np.linalg.norm(found - truth, axis=1).mean() / lm.face_width(truth)
    assert found.shape == (68, 2) and error < 0.07, error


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
