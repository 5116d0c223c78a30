"""The drawing-path contract (/betty/drawing_path, nav_msgs/Path in frame torso), pure.

Sheet (u, v) mm -> torso (x, y, z) m: x = t0 + x'_start + u, z = t1 - z'_end + v (the right
shoulder offset T_R = (t0, 0, t1) plus the drawing area of betty.yaml, paper eq. 14-15), y =
board top for pen-down poses and board top + pen_lift_m for pen-up poses.
Each stroke becomes: a pen-up pose above its start, pen-down poses along it, a pen-up pose
above its end (a dot: up, down, up). The pen state is read back from the height: a pose
higher than board top + pen_lift_m / 2 is pen-up.

    points_m, pen_down = plan_points(plan.strokes, model)     # (M, 3), (M,) bool
    strokes_mm = strokes_from_points(points_m, model)          # the inverse, sheet mm
The node packs points_m into PoseStamped messages (identity orientation).
"""
from __future__ import annotations

import numpy as np


def sheet_origin_m(model) -> np.ndarray:
    """(3,) torso position of sheet (u, v) = (0, 0) on the board top."""
    return model.sheet_origin_m()


def sheet_to_torso(points_mm, model, lifted: bool = False) -> np.ndarray:
    """(N, 2) sheet (u, v) mm -> (N, 3) torso m on the sheet (or pen_lift_m above it)."""
    pts = np.asarray(points_mm, dtype=float).reshape(-1, 2)
    origin = sheet_origin_m(model)
    out = np.empty((len(pts), 3))
    out[:, 0] = origin[0] + pts[:, 0] / 1000.0
    out[:, 1] = origin[1] + (model.board.pen_lift_m if lifted else 0.0)
    out[:, 2] = origin[2] + pts[:, 1] / 1000.0
    return out


def torso_to_sheet(points_m, model) -> np.ndarray:
    """(N, 3) torso m -> (N, 2) sheet (u, v) mm (the height is ignored)."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    origin = sheet_origin_m(model)
    return np.stack([(pts[:, 0] - origin[0]) * 1000.0, (pts[:, 2] - origin[2]) * 1000.0], 1)


def pen_is_down(points_m, model) -> np.ndarray:
    """(N, 3) torso m -> (N,) bool: below board top + pen_lift_m / 2."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    return pts[:, 1] < model.board.top_y_m + 0.5 * model.board.pen_lift_m


def plan_points(strokes, model) -> tuple:
    """Strokes in sheet mm -> ((M, 3) torso m, (M,) bool pen down), M = sum(N_i + 2)."""
    points, down = [], []
    for stroke in strokes:
        stroke = np.asarray(stroke, dtype=float).reshape(-1, 2)
        if len(stroke) == 0:
            continue
        points.append(sheet_to_torso(stroke[:1], model, lifted=True))
        points.append(sheet_to_torso(stroke, model))
        points.append(sheet_to_torso(stroke[-1:], model, lifted=True))
        down.extend([False] + [True] * len(stroke) + [False])
    if not points:
        return np.zeros((0, 3)), np.zeros(0, bool)
    return np.concatenate(points), np.array(down)


def strokes_from_points(points_m, model) -> list:
    """(M, 3) torso poses -> the pen-down runs as strokes of (N, 2) sheet mm."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    down = pen_is_down(pts, model)
    strokes = []
    start = None
    for k, d in enumerate(np.append(down, False)):
        if d and start is None:
            start = k
        elif not d and start is not None:
            strokes.append(torso_to_sheet(pts[start:k], model))
            start = None
    return strokes
