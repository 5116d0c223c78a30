"""Face detection as in the paper (§4.5): OpenCV's Haar cascade, largest face, crop.

The paper runs `haarcascade_frontalface_default.xml` with CV_HAAR_DO_CANNY_PRUNING on the
full frame. `detect_paper()` does exactly that (scaleFactor 1.1, minNeighbors 3, full
resolution); it is the reference, and costs about 170 ms for a 640x480 frame on one core.

`detect()` (the default) finds the same faces about ten times faster with the same cascade,
in two passes:
1. coarse: the frame is downscaled so that the smallest face of interest (`min_face_px`)
   fills the cascade's 24 px window, then scanned with a coarse pyramid
   (`coarse_scale_factor`) and a permissive `coarse_min_neighbors` (recall first);
2. verify: each candidate is re-detected in a small region around it, at a resolution where
   the face spans `refine_face_px`, over a narrow scale range (`refine_span`) with the
   paper's scaleFactor 1.1 and `min_neighbors` 3. Candidates that the cascade does not
   confirm are dropped; confirmed boxes are mapped back to full-resolution pixels.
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


@dataclasses.dataclass(frozen=True)
class DetectorConfig:
    """Tuning of the fast two-pass detector (see the module docstring)."""
    min_face_px: float = 80.0          # smallest face found, full-resolution pixels
    coarse_scale_factor: float = 1.25
    coarse_min_neighbors: int = 1
    refine_face_px: float = 40.0       # face size at which candidates are verified
    refine_scale_factor: float = PAPER_SCALE_FACTOR
    min_neighbors: int = PAPER_MIN_NEIGHBORS
    refine_pad: float = 0.4            # verify region: candidate grown by this x w each side
    refine_span: float = 1.35          # verify sizes within [w / span, w * span]

    def __post_init__(self):
        if not self.min_face_px >= CASCADE_WINDOW_PX:
            raise ValueError(f'min_face_px must be >= {CASCADE_WINDOW_PX}, '
                             f'got {self.min_face_px!r}')
        for name in ('coarse_scale_factor', 'refine_scale_factor', 'refine_span'):
            if not getattr(self, name) > 1.0:
                raise ValueError(f'{name} must be > 1, got {getattr(self, name)!r}')
        if not self.refine_face_px >= CASCADE_WINDOW_PX:
            raise ValueError(f'refine_face_px must be >= {CASCADE_WINDOW_PX}, '
                             f'got {self.refine_face_px!r}')
        for name in ('coarse_min_neighbors', 'min_neighbors'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
        if not self.refine_pad >= 0:
            raise ValueError(f'refine_pad must be >= 0, got {self.refine_pad!r}')


DEFAULT_CONFIG = DetectorConfig()


@functools.lru_cache(maxsize=1)
def cascade() -> cv2.CascadeClassifier:
    """The paper's cascade from opencv-python's bundled data (loaded once)."""
    path = cv2.data.haarcascades + CASCADE_FILE
    classifier = cv2.CascadeClassifier(path)
    if classifier.empty():
        raise RuntimeError(f'cannot load the Haar cascade {path}')
    return classifier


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
    classifier = cascade()
    down = max(1.0, config.min_face_px / CASCADE_WINDOW_PX)
    small_size = (max(1, int(round(width / down))), max(1, int(round(height / down))))
    if min(small_size) < CASCADE_WINDOW_PX:
        return []
    small = cv2.resize(gray, small_size, interpolation=cv2.INTER_AREA) if down > 1 else gray
    sx, sy = width / small_size[0], height / small_size[1]
    candidates = classifier.detectMultiScale(
        small, scaleFactor=config.coarse_scale_factor, minNeighbors=config.coarse_min_neighbors,
        flags=cv2.CASCADE_DO_CANNY_PRUNING,
        minSize=(CASCADE_WINDOW_PX, CASCADE_WINDOW_PX))
    confirmed = []
    for (cx, cy, cw, _) in _boxes(candidates):
        x, y, w = cx * sx, cy * sy, cw * 0.5 * (sx + sy)
        box = _verify(gray, classifier, x, y, w, config)
        if box is not None:
            confirmed.append(box)
    # candidates of one face confirm the same face: keep the largest of overlapping boxes
    result = []
    for box in _largest_first(confirmed):
        if all(iou(box, kept) < 0.3 for kept in result):
            result.append(box)
    return result


def _verify(gray, classifier, x, y, w, config):
    height, width = gray.shape
    pad = config.refine_pad * w
    x0, y0 = int(max(0, x - pad)), int(max(0, y - pad))
    x1, y1 = int(min(width, x + w + pad)), int(min(height, y + w + pad))
    k = max(1.0, w / config.refine_face_px)
    roi = gray[y0:y1, x0:x1]
    if k > 1.0:
        size = (max(1, int(round((x1 - x0) / k))), max(1, int(round((y1 - y0) / k))))
        roi = cv2.resize(roi, size, interpolation=cv2.INTER_AREA)
    lo = max(CASCADE_WINDOW_PX, int(w / k / config.refine_span))
    hi = int(w / k * config.refine_span) + 1
    if min(roi.shape) < lo:
        return None
    found = classifier.detectMultiScale(
        roi, scaleFactor=config.refine_scale_factor, minNeighbors=config.min_neighbors,
        flags=cv2.CASCADE_DO_CANNY_PRUNING, minSize=(lo, lo), maxSize=(hi, hi))
    if len(found) == 0:
        return None
    bx, by, bw, bh = max(_boxes(found), key=lambda b: b[2])
    return (int(round(bx * k + x0)), int(round(by * k + y0)),
            int(round(bw * k)), int(round(bh * k)))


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
