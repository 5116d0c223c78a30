"""68 facial landmarks (iBUG / 300-W order) from a face box: dlib's shape predictor.

The model is `shape_predictor_68_face_landmarks.dat` of the PyPI package
`face-recognition-models` (bundled, offline); dlib comes from `dlib-bin`. The face box may
come from any detector (the Haar cascade of `face` here): the predictor is run once on the
box, then again on the box that its own landmarks imply (dlib's HOG detector frames a face
from brows to chin; a Haar box sits higher and wider), which makes the points independent
of the detector that found the face.

Index ranges of the 68 points (the iBUG order, also in ../shared/faces/README.md):
jaw 0-16, right brow 17-21, left brow 22-26 (the sitter's right is the image's left), nose
bridge 27-30, nostrils 31-35, eyes 36-41 and 42-47, outer lips 48-59, inner lips 60-67.
Points are (x, y) pixels of the input image, float. Nothing here imports rclpy.
"""
from __future__ import annotations

import functools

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


def _rectangle(box):
    import dlib
    x, y, w, h = (int(round(v)) for v in box)
    return dlib.rectangle(x, y, x + w, y + h)


def _predict(gray: np.ndarray, box) -> np.ndarray:
    shape = _predictor()(gray, _rectangle(box))
    return np.array([(p.x, p.y) for p in shape.parts()], dtype=float)


def box_from_points(points: np.ndarray) -> tuple:
    """(68, 2) landmarks -> the (x, y, w, h) box dlib's detector would draw around them.

    dlib's HOG boxes are square, span the jaw's width and run from the brows to the chin.
    """
    points = np.asarray(points, dtype=float)
    x0, x1 = points[JAW, 0].min(), points[JAW, 0].max()
    y0 = min(points[BROW_R, 1].min(), points[BROW_L, 1].min())
    y1 = points[JAW, 1].max()
    side = max(x1 - x0, y1 - y0)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return (cx - 0.5 * side, cy - 0.5 * side, side, side)


def locate(gray: np.ndarray, box) -> np.ndarray:
    """(H, W) uint8 grey image and an (x, y, w, h) face box -> (68, 2) landmarks [px]."""
    gray = np.ascontiguousarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f'landmarks need an (H, W) uint8 grey image, got {gray.shape} '
                         f'{gray.dtype}')
    points = _predict(gray, box)
    return _predict(gray, box_from_points(points))


def eye_centres(points: np.ndarray) -> np.ndarray:
    """(68, 2) -> (2, 2) centres of the sitter's right and left eye [px]."""
    points = np.asarray(points, dtype=float)
    return np.stack([points[EYE_R].mean(axis=0), points[EYE_L].mean(axis=0)])


def face_width(points: np.ndarray) -> float:
    """Jaw width (point 0 to 16) [px]: the face's scale for everything drawn from it."""
    points = np.asarray(points, dtype=float)
    return float(np.linalg.norm(points[16] - points[0]))
