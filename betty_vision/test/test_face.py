"""face: the paper's cascade on real photos, the fast detector against it, crops."""
import json
import pathlib

import cv2
import numpy as np
import pytest

from betty_vision import face

REPO = pathlib.Path(__file__).resolve().parents[2]
DETECTOR_SET = REPO / 'bench' / 'detector_set'
PORTRAITS = REPO / 'bench' / 'portraits'
DATA = pathlib.Path(__file__).resolve().parent / 'data'


@pytest.fixture(scope='module')
def set_sample():
    """Every 8th image of the evaluation set (bench/detector_set), both splits:
    -> [(file, grey image, true face box or None)]."""
    files = json.loads((DETECTOR_SET / 'set.json').read_text())['files']
    return [(e['file'], cv2.imread(str(DETECTOR_SET / e['file']), cv2.IMREAD_GRAYSCALE),
             e.get('face_box')) for e in files[::8]]


def on_face(box, truth):
    cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
    return truth[0] <= cx <= truth[0] + truth[2] and truth[1] <= cy <= truth[1] + truth[3]


def finds(box, truth):
    """bench/vision.py's measure: the centre on the face, the width 0.6 to 2.5 times its."""
    return on_face(box, truth) and 0.6 * truth[2] <= box[2] <= 2.5 * truth[2]


def test_every_face_the_paper_finds_in_a_set_sample_is_found(set_sample):
    faces = [(name, g, t) for name, g, t in set_sample if t is not None]
    assert len(faces) >= 12
    paper_found = 0
    for name, gray, truth in faces:
        if any(on_face(b, truth) for b in face.detect_paper(gray)):
            paper_found += 1
            assert any(on_face(b, truth) for b in face.detect(gray)), name
    assert paper_found >= len(faces) * 3 // 4      # the sample does test something


def test_a_small_image_is_scanned_at_its_own_resolution():
    """Every face the paper's configuration finds in the whole set is found; downscaled
    like a camera frame, the set's small crops lose some of them (the coarse grid)."""
    files = json.loads((DETECTOR_SET / 'set.json').read_text())['files']
    faces = [(e['file'], cv2.imread(str(DETECTOR_SET / e['file']), cv2.IMREAD_GRAYSCALE),
              e['face_box']) for e in files if e.get('face_box')]
    assert len(faces) >= 100
    shrunk = face.DetectorConfig(full_res_max_px=0)
    missed, missed_shrunk = [], []
    for name, gray, truth in faces:
        if not any(finds(b, truth) for b in face.detect_paper(gray)):
            continue
        if not any(finds(b, truth) for b in face.detect(gray)):
            missed.append(name)
        if not any(finds(b, truth) for b in face.detect(gray, shrunk)):
            missed_shrunk.append(name)
    assert missed == []
    assert missed_shrunk                    # the rule is what finds them


def test_no_face_on_the_non_faces_of_a_set_sample(set_sample):
    non_faces = [(name, g) for name, g, t in set_sample if t is None]
    assert len(non_faces) >= 12
    for name, gray in non_faces:
        assert face.detect(gray) == [], name


def test_hog_verification_drops_the_boxes_on_a_knitted_sweater():
    """guillaume_paumier.jpg: the scan alone fires all over the sweater; HOG keeps the face."""
    photo = cv2.imread(str(PORTRAITS / 'guillaume_paumier.jpg'), cv2.IMREAD_GRAYSCALE)
    unverified = face.detect(photo, face.DetectorConfig(verify=False))
    verified = face.detect(photo)
    head = verified[0]
    assert head[2] > 600 and head[1] + head[3] < 2000   # the head (about 1000 px), on top
    assert head == unverified[0]            # verification drops boxes, it does not move them
    sweater = [b for b in unverified if b[1] > head[1] + head[3]]
    assert len(sweater) >= 8
    kept = [b for b in sweater if b in verified]
    assert len(kept) <= len(sweater) // 4
    assert all(not face.hog_sees_a_face(photo, b) for b in sweater if b not in kept)
    assert face.hog_sees_a_face(photo, head)


@pytest.mark.parametrize('sim_time', ['5.6', '9.6'])
def test_a_false_box_beside_the_face_is_not_verified_off_its_centre(sim_time):
    """Two frames of the twin's head camera (data/README.md): the scan fires on the shuttle
    beside Eileen Collins with a box larger than her face (it would be drawn, the largest),
    and the lenient HOG check finds a weak face in that box's grown region, off its
    centre. Only her face is kept."""
    frame = cv2.imread(str(DATA / f'twin_head_camera_{sim_time}s.png'), cv2.IMREAD_COLOR)
    gray = face.to_gray(frame)
    truth = [(r.left(), r.top(), r.width(), r.height()) for r in face.hog_detector()(gray, 1)]
    assert len(truth) == 1
    anywhere = face.DetectorConfig(verify_centre=float('inf'))
    shuttle = [b for b in face.detect(gray, anywhere) if face.iou(b, truth[0]) < 0.2]
    assert len(shuttle) == 1 and shuttle[0][2] > truth[0][2]
    assert not face.hog_sees_a_face(gray, shuttle[0])
    boxes = face.detect(gray)
    assert len(boxes) == 1 and face.iou(boxes[0], truth[0]) > 0.5


@pytest.mark.parametrize('name', ['obama.jpg', 'katherine_maher.jpg'])
def test_a_strong_face_off_the_box_centre_still_verifies_it(name):
    """A box on the brow, as the cascade frames a tilted head (einstein.jpg: 0.41 w above
    HOG's face): the clear face below its centre verifies it; a weak one would not."""
    gray = cv2.imread(str(PORTRAITS / name), cv2.IMREAD_GRAYSCALE)
    x, y, w, h = face.detect(gray)[0]
    on_the_brow = (x, int(y - 0.35 * w), w, h)
    assert face.hog_sees_a_face(gray, on_the_brow)
    weak_only = face.DetectorConfig(verify_anywhere_threshold=float('inf'))
    assert not face.hog_sees_a_face(gray, on_the_brow, weak_only)


def test_cascade_is_the_papers():
    assert face.CASCADE_FILE == 'haarcascade_frontalface_default.xml'
    assert not face.cascade().empty()


@pytest.mark.parametrize('photo', ['astronaut', 'hopper'])
def test_fast_detector_finds_the_face_the_paper_configuration_finds(photo, request):
    image = request.getfixturevalue(photo)
    paper = face.detect_paper(image)
    fast = face.detect(image)
    assert len(fast) == 1
    assert max(face.iou(fast[0], b) for b in paper) >= 0.6


@pytest.mark.parametrize('variant', [dict(), dict(flip=True), dict(scale=0.8)])
def test_fast_detector_on_640x480_frames(astronaut, hopper, variant, make_frame):
    for photo in (astronaut, hopper):
        frame = make_frame(photo, **variant)
        paper = face.detect_paper(frame, min_neighbors=5)
        fast = face.detect(frame)
        assert fast, 'no face found'
        # every fast box is one the paper's configuration finds too
        for box in fast:
            assert max(face.iou(box, b) for b in paper) >= 0.6


def test_no_face_in_photos_without_people(no_face_photos, make_frame):
    for name, image in no_face_photos.items():
        assert face.detect(image) == [], name
        assert face.detect(make_frame(image)) == [], name


def test_grey_bgr_and_bgra_give_the_same_boxes(astronaut):
    grey = cv2.cvtColor(astronaut, cv2.COLOR_BGR2GRAY)
    bgra = cv2.cvtColor(astronaut, cv2.COLOR_BGR2BGRA)
    assert face.detect(grey) == face.detect(astronaut) == face.detect(bgra)


def test_boxes_come_largest_first(astronaut, hopper):
    frame = np.full((480, 640, 3), 128, np.uint8)
    small = astronaut[0:300, 80:380]                  # face about 95 px
    big = cv2.resize(hopper, (320, 375), interpolation=cv2.INTER_AREA)   # about 140 px
    frame[90:390, 0:300] = small
    frame[50:425, 320:640] = big
    boxes = face.detect(frame)
    assert len(boxes) == 2
    assert boxes[0][2] > boxes[1][2]
    assert boxes[0][0] >= 320          # the larger face is the right-hand photo
    assert face.largest(boxes) == boxes[0]


def test_small_faces_below_min_face_px_are_out_of_scope(astronaut, make_frame):
    frame = make_frame(astronaut)
    box = face.detect(frame)[0]
    assert face.detect(frame, face.DetectorConfig(min_face_px=box[2] * 1.6)) == []


def test_a_photo_gets_a_second_look_for_a_smaller_face(astronaut):
    """A sitter further from the camera: the face shrunk to ~60 px, below min_face_px 80.
    detect() leaves it out of scope; detect_photo() finds it in its second look, and a
    photo in which the first look finds a face gets the same boxes as from detect()."""
    box = face.detect(astronaut)[0]
    k = 60.0 / box[2]
    small = cv2.resize(astronaut, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    canvas = np.full((480, 640, 3), 200, np.uint8)
    canvas[100:100 + small.shape[0], 200:200 + small.shape[1]] = small
    assert face.detect(canvas) == []
    found = face.detect_photo(canvas)
    assert len(found) == 1
    x, y, w, h = found[0]
    cx, cy = 200 + (box[0] + box[2] / 2) * k, 100 + (box[1] + box[3] / 2) * k
    assert abs(x + w / 2 - cx) < 0.3 * w and abs(y + h / 2 - cy) < 0.3 * h
    assert face.detect_photo(astronaut) == face.detect(astronaut)
    assert face.detect_photo(canvas, small_face_px=80.0) == []   # no second look


def test_largest_of_nothing_is_none():
    assert face.largest([]) is None


def test_crop_adds_the_margin_and_clips_to_the_image():
    image = np.zeros((100, 200), np.uint8)
    assert face.crop_box((50, 40, 20, 20), image.shape, 0.5) == (40, 30, 80, 70)
    assert face.crop_box((0, 0, 20, 20), image.shape, 0.5) == (0, 0, 30, 30)
    assert face.crop(image, (190, 90, 20, 20), 0.0).shape == (10, 10)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match='margin'):
        face.crop_box((0, 0, 10, 10), (100, 100), -0.1)
    with pytest.raises(ValueError, match='outside the image'):
        face.crop_box((500, 500, 10, 10), (100, 100), 0.1)
    with pytest.raises(ValueError, match='uint8'):
        face.detect(np.zeros((50, 50), np.float32))
    with pytest.raises(ValueError, match='min_face_px'):
        face.DetectorConfig(min_face_px=10)
    with pytest.raises(ValueError, match='scale_factor'):
        face.DetectorConfig(scale_factor=1.0)
    with pytest.raises(ValueError, match='min_neighbors'):
        face.DetectorConfig(min_neighbors=-1)
    with pytest.raises(ValueError, match='verify_face_px'):
        face.DetectorConfig(verify_face_px=40)
    with pytest.raises(ValueError, match='verify_pad'):
        face.DetectorConfig(verify_pad=-0.1)
    with pytest.raises(ValueError, match='verify_centre'):
        face.DetectorConfig(verify_centre=float('nan'))
    with pytest.raises(ValueError, match='verify_anywhere_threshold'):
        face.DetectorConfig(verify_anywhere_threshold=float('nan'))
    with pytest.raises(ValueError, match='full_res_max_px'):
        face.DetectorConfig(full_res_max_px=-1)


def test_tiny_image_has_no_face():
    assert face.detect(np.zeros((30, 30), np.uint8)) == []
