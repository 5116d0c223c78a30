"""Plan and drawing metrics, pure (numpy, OpenCV, SciPy; no rclpy).

Strokes are lists of (N, 2) arrays of sheet (u, v) mm (a Plan's `strokes`; N == 1 is a dot).
Rasters are (H, W) arrays of a sheet at `px_per_mm`, nonzero = ink; pixel (row, col) covers
sheet v in [row, row + 1) / px_per_mm, u in [col, col + 1) / px_per_mm.

    pen_down_mm(strokes), pen_up_mm(strokes), stroke_count(strokes)
    drawing_time_s(strokes, pen_down_speed_mm_s, pen_up_speed_mm_s, lift_time_s)
    rasterize(strokes, sheet_size_mm, px_per_mm, line_width_mm)  -> uint8 0/255
    points_raster(points_mm, sheet_size_mm, px_per_mm)           -> uint8 0/255
    chamfer_mm(drawn, target, px_per_mm)                          -> symmetric, mm
    f1_score(drawn, target, px_per_mm, tolerance_mm=1.0)          -> (precision, recall, f1)
    fidelity(drawn, target, px_per_mm)                             -> dict of the above
    summary(strokes, ...)                                          -> dict for report.json
    sheet_mask(mask_px, mapping, sheet_size_mm, px_per_mm)        -> a line-art mask on the sheet
    background_ink_fraction(ink, mask_px, mapping, px_per_mm)     -> ink outside the sitter
"""
from __future__ import annotations

import math

import cv2
import numpy as np


def _strokes(strokes) -> list:
    return [np.asarray(s, dtype=float).reshape(-1, 2) for s in strokes]


def pen_down_mm(strokes) -> float:
    """Length drawn with the pen on the sheet [mm]."""
    total = 0.0
    for s in _strokes(strokes):
        if len(s) > 1:
            total += float(np.sum(np.hypot(*np.diff(s, axis=0).T)))
    return total


def pen_up_mm(strokes, start_mm=None, end_mm=None) -> float:
    """Travel with the pen lifted between consecutive strokes [mm]; with start_mm / end_mm
    also the moves from the start position and back to the end position (as vpype's
    pen_up_length when both are None)."""
    strokes = _strokes(strokes)
    if not strokes:
        return 0.0
    total = 0.0
    for prev, nxt in zip(strokes[:-1], strokes[1:]):
        total += math.dist(prev[-1], nxt[0])
    if start_mm is not None:
        total += math.dist(start_mm, strokes[0][0])
    if end_mm is not None:
        total += math.dist(strokes[-1][-1], end_mm)
    return total


def stroke_count(strokes) -> int:
    return len(strokes)


def drawing_time_s(strokes, pen_down_speed_mm_s: float = 20.0,
                   pen_up_speed_mm_s: float = 60.0, lift_time_s: float = 0.3,
                   start_mm=None) -> float:
    """Estimated time to draw [s]: pen-down length / pen-down speed + pen-up travel / pen-up
    speed + 2 x lift_time_s per stroke (one pen-down and one pen-up move each)."""
    if not pen_down_speed_mm_s > 0 or not pen_up_speed_mm_s > 0 or not lift_time_s >= 0:
        raise ValueError(f'speeds must be > 0 and lift time >= 0, got {pen_down_speed_mm_s!r}, '
                         f'{pen_up_speed_mm_s!r}, {lift_time_s!r}')
    return (pen_down_mm(strokes) / pen_down_speed_mm_s
            + pen_up_mm(strokes, start_mm) / pen_up_speed_mm_s
            + 2.0 * lift_time_s * stroke_count(strokes))


def _raster_shape(sheet_size_mm, px_per_mm) -> tuple:
    if not px_per_mm > 0:
        raise ValueError(f'px_per_mm must be > 0, got {px_per_mm!r}')
    width_mm, height_mm = sheet_size_mm
    return (max(1, int(math.ceil(height_mm * px_per_mm))),
            max(1, int(math.ceil(width_mm * px_per_mm))))


_SHIFT = 4          # cv2 fixed-point fraction bits for sub-pixel drawing


def rasterize(strokes, sheet_size_mm, px_per_mm: float = 4.0,
              line_width_mm: float = 0.5) -> np.ndarray:
    """Strokes in sheet mm -> (H, W) uint8 raster, 255 where the pen passes.

    Lines are line_width_mm wide (at least 1 px); dots are discs of that diameter.
    """
    shape = _raster_shape(sheet_size_mm, px_per_mm)
    image = np.zeros(shape, np.uint8)
    thickness = max(1, int(round(line_width_mm * px_per_mm)))
    for s in _strokes(strokes):
        # pixel centres sit at (col + 0.5) / px_per_mm
        pts = np.round((s * px_per_mm - 0.5) * (1 << _SHIFT)).astype(np.int32)
        if len(pts) == 1:
            radius = max(0, int(round(0.5 * line_width_mm * px_per_mm * (1 << _SHIFT))))
            cv2.circle(image, tuple(int(v) for v in pts[0]), radius, 255, -1,
                       lineType=cv2.LINE_8, shift=_SHIFT)
        else:
            cv2.polylines(image, [pts.reshape(-1, 1, 2)], False, 255, thickness,
                          lineType=cv2.LINE_8, shift=_SHIFT)
    return image


def points_raster(points_mm, sheet_size_mm, px_per_mm: float = 4.0) -> np.ndarray:
    """(N, 2) sheet (u, v) mm -> (H, W) uint8 raster with the pixel of each point set."""
    shape = _raster_shape(sheet_size_mm, px_per_mm)
    image = np.zeros(shape, np.uint8)
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    if len(pts):
        cols = np.floor(pts[:, 0] * px_per_mm).astype(int)
        rows = np.floor(pts[:, 1] * px_per_mm).astype(int)
        inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        image[rows[inside], cols[inside]] = 255
    return image


def _distance_to(mask: np.ndarray) -> np.ndarray:
    """Distance [px] from every pixel to the nearest nonzero pixel of mask (inf if none)."""
    if not mask.any():
        return np.full(mask.shape, np.inf, np.float32)
    return cv2.distanceTransform(np.where(mask, 0, 255).astype(np.uint8), cv2.DIST_L2,
                                 cv2.DIST_MASK_PRECISE)


def _check_pair(drawn, target):
    drawn = np.asarray(drawn) > 0
    target = np.asarray(target) > 0
    if drawn.shape != target.shape or drawn.ndim != 2:
        raise ValueError(f'rasters must be 2-D of one shape, got {drawn.shape} and '
                         f'{target.shape}')
    return drawn, target


def chamfer_mm(drawn, target, px_per_mm: float) -> float:
    """Symmetric chamfer distance [mm]: the mean over both directions of the mean distance
    from each ink pixel of one raster to the nearest ink pixel of the other.
    0 for identical rasters; inf if exactly one raster is empty; 0 if both are."""
    drawn, target = _check_pair(drawn, target)
    if not drawn.any() and not target.any():
        return 0.0
    if not drawn.any() or not target.any():
        return math.inf
    d_to_target = _distance_to(target)[drawn].mean()
    d_to_drawn = _distance_to(drawn)[target].mean()
    return float(0.5 * (d_to_target + d_to_drawn) / px_per_mm)


def f1_score(drawn, target, px_per_mm: float, tolerance_mm: float = 1.0) -> tuple:
    """(precision, recall, F1) at a distance tolerance: precision = share of drawn ink within
    tolerance_mm of the target, recall = share of target ink within tolerance_mm of the
    drawing. Empty rasters score 0 (both empty: 1, 1, 1)."""
    drawn, target = _check_pair(drawn, target)
    if not drawn.any() and not target.any():
        return 1.0, 1.0, 1.0
    if not drawn.any() or not target.any():
        return 0.0, 0.0, 0.0
    tol_px = tolerance_mm * px_per_mm
    precision = float(np.mean(_distance_to(target)[drawn] <= tol_px))
    recall = float(np.mean(_distance_to(drawn)[target] <= tol_px))
    f1 = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return precision, recall, float(f1)


def fidelity(drawn, target, px_per_mm: float, tolerance_mm: float = 1.0) -> dict:
    """Chamfer [mm] and precision / recall / F1 at tolerance_mm of a drawn raster vs target."""
    precision, recall, f1 = f1_score(drawn, target, px_per_mm, tolerance_mm)
    return {'chamfer_mm': chamfer_mm(drawn, target, px_per_mm), 'precision': precision,
            'recall': recall, 'f1': f1, 'tolerance_mm': tolerance_mm, 'px_per_mm': px_per_mm}


def summary(strokes, pen_down_speed_mm_s: float = 20.0, pen_up_speed_mm_s: float = 60.0,
            lift_time_s: float = 0.3, start_mm=None) -> dict:
    """Pen-down / pen-up length [mm], stroke and dot counts, estimated drawing time [s]."""
    strokes = _strokes(strokes)
    return {
        'strokes': stroke_count(strokes),
        'dots': sum(1 for s in strokes if len(s) == 1),
        'points': int(sum(len(s) for s in strokes)),
        'pen_down_mm': pen_down_mm(strokes),
        'pen_up_mm': pen_up_mm(strokes, start_mm),
        'drawing_time_s': drawing_time_s(strokes, pen_down_speed_mm_s, pen_up_speed_mm_s,
                                         lift_time_s, start_mm),
    }


def sheet_mask(mask_px: np.ndarray, mapping, sheet_size_mm, px_per_mm: float = 4.0
               ) -> np.ndarray:
    """A mask over the line-art pixels (e.g. the sitter) -> the same mask over a sheet raster.

    `mapping` is the planner's SheetMapping of that line art (pixel index -> sheet mm).
    """
    shape = _raster_shape(sheet_size_mm, px_per_mm)
    su, sv = mapping.mm_per_px_col, mapping.mm_per_px_row
    # raster pixel (x, y) has its centre at ((x + 0.5), (y + 0.5)) / px_per_mm in sheet mm
    m = np.array([[1.0 / (px_per_mm * su), 0.0, (0.5 / px_per_mm - mapping.offset_u_mm) / su],
                  [0.0, 1.0 / (px_per_mm * sv), (0.5 / px_per_mm - mapping.offset_v_mm) / sv]])
    src = np.asarray(mask_px).astype(np.uint8) * 255
    out = cv2.warpAffine(src, m, (shape[1], shape[0]), flags=cv2.INTER_NEAREST |
                         cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out > 0


def background_ink_fraction(ink: np.ndarray, mask_px: np.ndarray, mapping,
                            px_per_mm: float = 4.0, tolerance_mm: float = 1.0) -> float:
    """Share of the ink of a sheet raster lying more than tolerance_mm outside the sitter.

    ink: (H, W) sheet raster (nonzero = ink); mask_px: the sitter's mask over the line-art
    pixels that `mapping` maps onto the sheet. The tolerance lets the outline of the
    sitter, drawn on the mask's edge with a pen of finite width, count as the sitter's.
    No ink: 0.0.
    """
    ink = np.asarray(ink) > 0
    total = int(ink.sum())
    if total == 0:
        return 0.0
    sheet_size_mm = (ink.shape[1] / px_per_mm, ink.shape[0] / px_per_mm)
    subject = sheet_mask(mask_px, mapping, sheet_size_mm, px_per_mm)
    outside = _distance_to(subject) > tolerance_mm * px_per_mm
    return float((ink & outside).sum()) / total
