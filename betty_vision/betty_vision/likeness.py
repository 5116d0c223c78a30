"""Likeness of a drawing to its sitter: dlib's ResNet face descriptor (a measuring instrument).

dlib's `dlib_face_recognition_resnet_model_v1` (PyPI `face-recognition-models`, bundled,
offline) maps an aligned face to a 128-D descriptor; two faces closer than 0.6 (Euclidean)
are the same person by dlib's threshold (99.38 % on LFW). The portrait pipeline never calls
this module: the benchmark and the tests use it to ask whether a drawing still looks like
the person in the photo.

A drawing is measured where its face is: `describe(image, points)` aligns on landmarks that
the caller gives (for a drawing, the photo's landmarks mapped through the same pixel mapping
as the strokes, `portrait.Portrait.points` then `planner.SheetMapping`), so that a line
drawing that dlib's own detector might not find is still measured, and measured at the
place where the face really is. Nothing here imports rclpy.
"""
from __future__ import annotations

import functools

import numpy as np

SAME_PERSON = 0.6      # dlib's threshold on the descriptor distance


@functools.lru_cache(maxsize=1)
def _models():
    import dlib
    import face_recognition_models as frm
    return (dlib.face_recognition_model_v1(frm.face_recognition_model_location()),
            dlib.shape_predictor(frm.pose_predictor_model_location()))


def _rgb(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f'expected a uint8 image, got {image.dtype}')
    if image.ndim == 2:
        return np.ascontiguousarray(np.stack([image] * 3, axis=-1))
    if image.ndim == 3 and image.shape[2] in (3, 4):
        return np.ascontiguousarray(image[:, :, 2::-1])      # BGR(A) -> RGB
    raise ValueError(f'expected an (H, W), (H, W, 3) or (H, W, 4) image, got {image.shape}')


def describe(image: np.ndarray, points: np.ndarray, jitter: int = 0) -> np.ndarray:
    """uint8 image (grey or BGR) and its (68, 2) landmarks [px] -> (128,) descriptor."""
    import dlib
    recognizer, _ = _models()
    points = np.asarray(points, dtype=float)
    if points.shape != (68, 2) or not np.all(np.isfinite(points)):
        raise ValueError(f'describe needs (68, 2) finite landmarks, got {points.shape}')
    x0, y0 = points.min(axis=0)
    x1, y1 = points.max(axis=0)
    rect = dlib.rectangle(int(x0), int(y0), int(np.ceil(x1)), int(np.ceil(y1)))
    parts = [dlib.point(int(round(x)), int(round(y))) for x, y in points]
    shape = dlib.full_object_detection(rect, parts)
    return np.array(recognizer.compute_face_descriptor(_rgb(image), shape, jitter))


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """Euclidean distance of two descriptors (< SAME_PERSON: the same person)."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def rank(query: np.ndarray, gallery: dict, true_key) -> int:
    """1-based rank of `true_key` among gallery {key: descriptor} by distance to query."""
    if true_key not in gallery:
        raise KeyError(f'{true_key!r} is not in the gallery {sorted(gallery)}')
    dists = {k: distance(query, v) for k, v in gallery.items()}
    ordered = sorted(dists, key=lambda k: (dists[k], str(k)))
    return ordered.index(true_key) + 1
