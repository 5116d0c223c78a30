"""Face detection as in the paper (§4.5): OpenCV's Haar cascade, largest face, crop.

The paper runs `haarcascade_frontalface_default.xml` with CV_HAAR_DO_CANNY_PRUNING on the
full frame. `detect_paper()` does exactly that (scaleFactor 1.1, minNeighbors 3, full
resolution); it is the reference, and costs about 170 ms for a 640x480 frame on one core.

`detect()` (the default) finds nearly every face that the paper's configuration finds, with
fewer false ones, eight or more times faster (`bench/vision.py`), in two steps:
1. scan: the frame is downscaled (area averaging) so that the smallest face of interest
   (`min_face_px`) fills the cascade's 24 px window, then scanned with the paper's pyramid
   step (scaleFactor 1.1). That skips the paper's pyramid levels for faces smaller than
   `min_face_px`, which cost most of its time (they are its largest images). The scan of a
   downscaled frame puts fewer windows on a face than the paper's scan (OpenCV steps 2 px
   on levels below a factor of 2, 1 px above), so a face collects fewer neighbours: the scan
   keeps every box with one (`min_neighbors` 1, recall first) and leaves precision to
   step 2. An image whose short side is at most `full_res_max_px` (a face crop, a profile
   picture) is scanned at its own resolution, faces from `min_face_px` up: shrunk, a 200 px
   crop would be 60 px, and that coarse grid missed faces the paper's scan finds, while on
   a 640x480 frame the same faces are found; at that size the full scan costs a few ms;
2. verify: a second, independent detector, dlib's HOG frontal-face detector, looks at each
   box (grown by `verify_pad`, resampled so that the face spans `verify_face_px`) with the
   lenient score threshold `verify_threshold`. Boxes it sees no face in are dropped: the
   Haar cascade fires on regular textures (knitwear, foliage, cells) that HOG does not.
   A weak HOG face (score below `verify_anywhere_threshold`) verifies the box only if it
   is the box's own: its centre within `verify_centre` x w of the box's centre on each
   axis. At the lenient threshold HOG also finds weak faces (scores -0.65 to -1) in the
   grown region of a false box: in the twin's head camera the cascade fires on the space
   shuttle beside Eileen Collins in 1 frame of 20, with a box larger than her face, and
   HOG "verified" it with a face 0.3-0.5 w off its centre. On true faces the centre of
   HOG's face lies within 0.12 w (x) and 0.15 w (y) of the box's (99 % of 617 boxes of
   bench/detector_set, LFW and twin frames); the exception is a tilted head whose Haar box
   sits on the brow (einstein: 0.41 w lower, score -0.28), which the stronger score keeps.
Faces smaller than `min_face_px` are out of scope by design (a sitter in front of the
robot's camera fills far more than 1/6 of the frame height).

Boxes are (x, y, w, h) in pixels of the input image, largest first. Nothing here imports
rclpy.
"""
from __future__ import annotations

import dataclasses
import functools

import cv2
import numpy as np

CASCADE_FILE = 'haarcascade_frontalface_default.xml'
CASCADE_WINDOW_PX = 24           # the cascade's training window (24 x 24)
PAPER_SCALE_FACTOR = 1.1
PAPER_MIN_NEIGHBORS = 3
DEFAULT_MARGIN = 0.35            # crop margin, fraction of the face box on each side
HOG_WINDOW_PX = 80               # dlib's frontal HOG detector's window (80 x 80)


@dataclasses.dataclass(frozen=True)
class DetectorConfig:
    """Tuning of the fast detector (see the module docstring)."""
    min_face_px: float = 80.0          # smallest face found, full-resolution pixels
    scale_factor: float = PAPER_SCALE_FACTOR
    min_neighbors: int = 1             # the scan's; the paper's 3 loses faces here (above)
    verify: bool = True                # drop boxes in which dlib's HOG detector sees no face
    verify_face_px: float = 80.0       # face size at which HOG looks (its window is 80 px)
    verify_pad: float = 0.3            # HOG's region: the box grown by this x w each side
    verify_threshold: float = -1.0     # HOG score threshold (dlib's own default is 0)
    verify_centre: float = 0.25        # a weak HOG face's centre this x w of the box's
    verify_anywhere_threshold: float = -0.5  # HOG faces this strong verify off centre too
    full_res_max_px: int = 240         # images this small (short side) are not downscaled

    def __post_init__(self):
        if not self.min_face_px >= CASCADE_WINDOW_PX:
            raise ValueError(f'min_face_px must be >= {CASCADE_WINDOW_PX}, '
                             f'got {self.min_face_px!r}')
        if not self.scale_factor > 1.0:
            raise ValueError(f'scale_factor must be > 1, got {self.scale_factor!r}')
        value = self.min_neighbors
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f'min_neighbors must be an integer >= 0, got {value!r}')
        if not self.verify_face_px >= HOG_WINDOW_PX:
            raise ValueError(f'verify_face_px must be >= {HOG_WINDOW_PX}, '
                             f'got {self.verify_face_px!r}')
        if not self.verify_pad >= 0:
            raise ValueError(f'verify_pad must be >= 0, got {self.verify_pad!r}')
        if not self.verify_centre >= 0:
            raise ValueError(f'verify_centre must be >= 0, got {self.verify_centre!r}')
        if self.verify_anywhere_threshold != self.verify_anywhere_threshold:
            raise ValueError('verify_anywhere_threshold must be a number, got nan')
        value = self.full_res_max_px
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f'full_res_max_px must be an integer >= 0, got {value!r}')


DEFAULT_CONFIG = DetectorConfig()
PHOTO_MIN_FACE_PX = 48.0        # a still photo: the second look goes down to faces this small


@functools.lru_cache(maxsize=1)
def cascade() -> cv2.CascadeClassifier:
    """The paper's cascade from opencv-python's bundled data (loaded once)."""
    path = cv2.data.haarcascades + CASCADE_FILE
    classifier = cv2.CascadeClassifier(path)
    if classifier.empty():
        raise RuntimeError(f'cannot load the Haar cascade {path}')
    return classifier


@functools.lru_cache(maxsize=1)
def hog_detector():
    """dlib's HOG frontal-face detector (built into dlib, no model file; made once)."""
    import dlib
    return dlib.get_frontal_face_detector()


def load() -> None:
    """Make the detector ready now: the cascade loaded, and dlib's HOG detector run once
    (its first run builds its tables, ~0.7 s), so that the first photo does not wait."""
    cascade()
    hog_detector()(np.zeros((HOG_WINDOW_PX + 8,) * 2, np.uint8), 0)


def to_gray(image: np.ndarray) -> np.ndarray:
    """(H, W) grey, (H, W, 3) BGR or (H, W, 4) BGRA uint8 -> (H, W) uint8 grey."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f'expected a uint8 image, got dtype {image.dtype}')
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f'expected an (H, W), (H, W, 3) or (H, W, 4) image, got {image.shape}')


def _boxes(found) -> list:
    return [tuple(int(v) for v in box) for box in found]


def _largest_first(boxes) -> list:
    return sorted(boxes, key=lambda b: (-b[2] * b[3], b[1], b[0]))


def detect_paper(image: np.ndarray, scale_factor: float = PAPER_SCALE_FACTOR,
                 min_neighbors: int = PAPER_MIN_NEIGHBORS) -> list:
    """The paper's configuration: full resolution, Canny pruning -> boxes, largest first."""
    gray = to_gray(image)
    found = cascade().detectMultiScale(gray, scaleFactor=scale_factor,
                                       minNeighbors=min_neighbors,
                                       flags=cv2.CASCADE_DO_CANNY_PRUNING)
    return _largest_first(_boxes(found))


def iou(a, b) -> float:
    """Intersection over union of two (x, y, w, h) boxes."""
    ix = max(0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0


def detect(image: np.ndarray, config: DetectorConfig = DEFAULT_CONFIG) -> list:
    """Faces in a uint8 image (grey, BGR or BGRA) -> [(x, y, w, h), ...], largest first."""
    gray = to_gray(image)
    height, width = gray.shape
    down = max(1.0, config.min_face_px / CASCADE_WINDOW_PX)
    if min(height, width) <= config.full_res_max_px:
        down = 1.0                     # a small image: its own pixels, scanned in full
    window = max(CASCADE_WINDOW_PX, int(round(config.min_face_px / down)))
    small_size = (max(1, int(round(width / down))), max(1, int(round(height / down))))
    if min(small_size) < CASCADE_WINDOW_PX:
        return []
    small = cv2.resize(gray, small_size, interpolation=cv2.INTER_AREA) if down > 1 else gray
    sx, sy = width / small_size[0], height / small_size[1]
    found, neighbours = cascade().detectMultiScale2(
        small, scaleFactor=config.scale_factor, minNeighbors=config.min_neighbors,
        flags=cv2.CASCADE_DO_CANNY_PRUNING, minSize=(window, window))
    boxes = [((int(round(x * sx)), int(round(y * sy)), int(round(w * sx)), int(round(h * sy))),
              int(n)) for (x, y, w, h), n in zip(_boxes(found), np.ravel(neighbours))]
    if config.verify:
        boxes = [(box, n) for box, n in boxes if hog_sees_a_face(gray, box, config)]
    # weak boxes of the scan can overlap a face's own box (a looser frame around it): of
    # overlapping boxes keep the one with the most neighbours, the cascade's best frame
    result = []
    for box, _ in sorted(boxes, key=lambda bn: (-bn[1], -bn[0][2])):
        if all(iou(box, kept) < 0.3 and not _inside(box, kept) and not _inside(kept, box)
               for kept in result):
            result.append(box)
    return _largest_first(result)


def detect_photo(image: np.ndarray, config: DetectorConfig = DEFAULT_CONFIG,
                 small_face_px: float = PHOTO_MIN_FACE_PX) -> list:
    """Faces in a still photo -> boxes, largest first: `detect`, and if it finds none, a
    second look down to faces of `small_face_px` (a portrait photo is looked at once, so
    the smaller scan's ~3x cost buys the face of a sitter further from the camera)."""
    boxes = detect(image, config)
    if boxes or not small_face_px < config.min_face_px:
        return boxes
    return detect(image, dataclasses.replace(config, min_face_px=float(small_face_px)))


def _inside(a, b) -> bool:
    """Whether box a lies inside box b."""
    return (a[0] >= b[0] and a[1] >= b[1]
            and a[0] + a[2] <= b[0] + b[2] and a[1] + a[3] <= b[1] + b[3])


def hog_sees_a_face(gray: np.ndarray, box, config: DetectorConfig = DEFAULT_CONFIG) -> bool:
    """Whether dlib's HOG detector finds a face around `box` (x, y, w, h) of a grey image:
    a face of score `verify_anywhere_threshold` or more, or a weaker one centred on the box
    (`verify_centre`)."""
    height, width = gray.shape
    x, y, w, h = box
    pad_x, pad_y = config.verify_pad * w, config.verify_pad * h
    x0, y0 = int(max(0, x - pad_x)), int(max(0, y - pad_y))
    x1, y1 = int(min(width, x + w + pad_x)), int(min(height, y + h + pad_y))
    k = config.verify_face_px / max(w, 1)
    size = (max(1, int(round((x1 - x0) * k))), max(1, int(round((y1 - y0) * k))))
    if min(size) < HOG_WINDOW_PX:
        return False
    roi = cv2.resize(gray[y0:y1, x0:x1], size,
                     interpolation=cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR)
    rects, scores, _ = hog_detector().run(roi, 0, config.verify_threshold)
    # the box's centre in the region's resampled pixels: a weak face must sit on it
    cx, cy, reach = (x + 0.5 * w - x0) * k, (y + 0.5 * h - y0) * k, config.verify_centre * w * k
    return any(score >= config.verify_anywhere_threshold
               or (abs(0.5 * (r.left() + r.right()) - cx) <= reach
                   and abs(0.5 * (r.top() + r.bottom()) - cy) <= reach)
               for r, score in zip(rects, scores))


def largest(boxes):
    """The box of largest area, or None if there is none."""
    boxes = list(boxes)
    return _largest_first(boxes)[0] if boxes else None


def crop_box(box, image_shape, margin: float = DEFAULT_MARGIN) -> tuple:
    """(x, y, w, h) face box grown by `margin` x size on each side, clipped to the image.

    -> (x0, y0, x1, y1) pixel bounds (x1, y1 exclusive). margin >= 0.
    """
    if not margin >= 0:
        raise ValueError(f'margin must be >= 0, got {margin!r}')
    x, y, w, h = box
    height, width = image_shape[:2]
    px, py = margin * w, margin * h
    x0, y0 = max(0, int(round(x - px))), max(0, int(round(y - py)))
    x1, y1 = min(width, int(round(x + w + px))), min(height, int(round(y + h + py)))
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f'face box {box} lies outside the image of shape {image_shape}')
    return x0, y0, x1, y1


def crop(image: np.ndarray, box, margin: float = DEFAULT_MARGIN) -> np.ndarray:
    """The face region of `image` (a view), the box grown by `margin` on each side."""
    x0, y0, x1, y1 = crop_box(box, image.shape, margin)
    return image[y0:y1, x0:x1]
