"""face: the paper's cascade on real photos, the fast detector against it, crops."""
import cv2
import numpy as np
import pytest

from betty_vision import face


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
    with pytest.raises(ValueError, match='coarse_scale_factor'):
        face.DetectorConfig(coarse_scale_factor=1.0)


def test_tiny_image_has_no_face():
    assert face.detect(np.zeros((30, 30), np.uint8)) == []
