"""68 facial landmarks (iBUG / 300-W order) from a face box: dlib's shape predictor.

The model is `shape_predictor_68_face_landmarks.dat` of the PyPI package
`face-recognition-models` (bundled, offline); dlib comes from `dlib-bin`. The predictor was
trained on the boxes of dlib's HOG face detector, and it is only as good as the box it
starts from: on a turned or tilted head, a box a tenth of a face off puts an eye on the
cheek. So the face box from any detector (the Haar cascade of `face` here) is only where to
look: dlib's HOG detector runs on the box's neighbourhood (scaled so that the face is about
`HOG_FACE_PX` wide) and the predictor starts from the box it finds there. When it finds
none (a face near profile, a face it cannot see), the predictor starts from the given box
mapped as HOG boxes sit against Haar ones (`HAAR_TO_HOG`).

Index ranges of the 68 points (the iBUG order, also in ../shared/faces/README.md):
jaw 0-16, right brow 17-21, left brow 22-26 (the sitter's right is the image's left), nose
bridge 27-30, nostrils 31-35, eyes 36-41 and 42-47, outer lips 48-59, inner lips 60-67.
Points are (x, y) pixels of the input image, float. Nothing here imports rclpy.
"""
from __future__ import annotations

import functools

import cv2
import numpy as np

JAW = np.arange(0, 17)
BROW_R = np.arange(17, 22)
BROW_L = np.arange(22, 27)
NOSE_BRIDGE = np.arange(27, 31)
NOSTRILS = np.arange(31, 36)
EYE_R = np.arange(36, 42)
EYE_L = np.arange(42, 48)
LIPS_OUTER = np.arange(48, 60)
LIPS_INNER = np.arange(60, 68)
REGIONS = {'jaw': JAW, 'brow_right': BROW_R, 'brow_left': BROW_L,
           'nose': np.concatenate([NOSE_BRIDGE, NOSTRILS]), 'eye_right': EYE_R,
           'eye_left': EYE_L, 'lips': LIPS_OUTER}


class LandmarkError(RuntimeError):
    """The landmark model cannot be loaded (dlib or face-recognition-models missing)."""


@functools.lru_cache(maxsize=1)
def _predictor():
    try:
        import dlib
        import face_recognition_models
    except ImportError as exc:        # pragma: no cover - both are pinned requirements
        raise LandmarkError(f'facial landmarks need dlib-bin and face-recognition-models '
                            f'(requirements.txt): {exc}') from exc
    return dlib.shape_predictor(face_recognition_models.pose_predictor_model_location())


def load() -> None:
    """Load the model now (about 1 s), so that the first face does not wait for it."""
    _predictor()
    _detector()


def _rectangle(box):
    import dlib
    x, y, w, h = (int(round(v)) for v in box)
    return dlib.rectangle(x, y, x + w, y + h)


def _predict(gray: np.ndarray, box) -> np.ndarray:
    shape = _predictor()(gray, _rectangle(box))
    return np.array([(p.x, p.y) for p in shape.parts()], dtype=float)


# where dlib's HOG box sits against the Haar cascade's box of the same face: its centre
# `dy` box heights lower, its side `scale` times as long (medians of 142 faces of the bench
# photos and bench/detector_set, both detectors finding the face)
HAAR_TO_HOG = {'dy': 0.07, 'scale': 0.94}
HOG_FACE_PX = 160                  # the box's side as the HOG detector sees it [px]


@functools.lru_cache(maxsize=1)
def _detector():
    import dlib
    return dlib.get_frontal_face_detector()


def hog_box(gray: np.ndarray, box) -> tuple | None:
    """dlib's HOG face detector on the neighbourhood of an (x, y, w, h) box (half its side
    around it) -> the box of the largest face it finds there whose centre lies inside `box`,
    in image pixels, or None."""
    x, y, w, h = (float(v) for v in box)
    side = max(w, h, 1.0)
    x0, y0 = max(0, int(x - 0.5 * side)), max(0, int(y - 0.5 * side))
    x1 = min(gray.shape[1], int(np.ceil(x + w + 0.5 * side)))
    y1 = min(gray.shape[0], int(np.ceil(y + h + 0.5 * side)))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    scale = HOG_FACE_PX / side
    small = cv2.resize(gray[y0:y1, x0:x1], None, fx=scale, fy=scale,
                       interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    best = None
    for r in _detector()(np.ascontiguousarray(small), 0):
        found = (x0 + r.left() / scale, y0 + r.top() / scale, r.width() / scale,
                 r.height() / scale)
        cx, cy = found[0] + 0.5 * found[2], found[1] + 0.5 * found[3]
        if x <= cx <= x + w and y <= cy <= y + h and (best is None or found[2] > best[2]):
            best = found
    return best


def locate(gray: np.ndarray, box) -> np.ndarray:
    """(H, W) uint8 grey image and an (x, y, w, h) face box -> (68, 2) landmarks [px]."""
    gray = np.ascontiguousarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f'landmarks need an (H, W) uint8 grey image, got {gray.shape} '
                         f'{gray.dtype}')
    start = hog_box(gray, box)
    if start is None:
        x, y, w, h = (float(v) for v in box)
        side = HAAR_TO_HOG['scale'] * max(w, h)
        cx, cy = x + 0.5 * w, y + 0.5 * h + HAAR_TO_HOG['dy'] * h
        start = (cx - 0.5 * side, cy - 0.5 * side, side, side)
    return _predict(gray, start)


def eye_centres(points: np.ndarray) -> np.ndarray:
    """(68, 2) -> (2, 2) centres of the sitter's right and left eye [px]."""
    points = np.asarray(points, dtype=float)
    return np.stack([points[EYE_R].mean(axis=0), points[EYE_L].mean(axis=0)])


def face_width(points: np.ndarray) -> float:
    """Jaw width (point 0 to 16) [px]: the face's scale for everything drawn from it."""
    points = np.asarray(points, dtype=float)
    return float(np.linalg.norm(points[16] - points[0]))
