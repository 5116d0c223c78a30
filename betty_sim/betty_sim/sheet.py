"""The sheet on the drawing board: ink strokes in sheet millimetres and their raster. Pure.

Sheet frame (the drawing area of betty.yaml, paper eq. 14-15): origin at the corner of the
drawing area where the edge image's first pixel lands, i.e. torso
(t0 + x'_start, board top, t1 - z'_end); u [mm] along torso +x (forward; image columns),
v [mm] along torso +z (the robot's right; image rows). The raster is an image of the
drawing area, W' x H' at `px_per_mm`, column = u, row = v: the same orientation as the edge
image the planner drew from, so the two can be compared pixel for pixel after scaling.
Ink outside the drawing area is kept in the strokes and clipped in the raster.
"""
from __future__ import annotations

import cv2
import numpy as np

RASTER_SHIFT = 4          # cv2 sub-pixel bits for the polylines
PAPER = 255
INK = 0


class Sheet:
    """Strokes of ink, appended as the pen moves; `raster()` draws them."""

    def __init__(self, origin_torso_m, width_mm: float, height_mm: float,
                 px_per_mm: float = 4.0, line_width_mm: float = 0.5):
        self.origin_torso_m = np.asarray(origin_torso_m, dtype=float)
        self.width_mm = float(width_mm)
        self.height_mm = float(height_mm)
        self.px_per_mm = float(px_per_mm)
        self.line_width_mm = float(line_width_mm)
        self.strokes: list = []       # finished strokes, each (n, 2) [mm]
        self._current: list = []      # points of the stroke being drawn
        self.version = 0              # +1 whenever ink is added or cleared

    @classmethod
    def from_robot(cls, robot, px_per_mm: float = 4.0, line_width_mm: float = 0.5):
        a = robot.drawing_area
        return cls(robot.sheet_origin_m(), a.width_m * 1000.0, a.height_m * 1000.0, px_per_mm,
                   line_width_mm)

    @property
    def size_px(self) -> tuple:
        """(width, height) of the raster [px]."""
        return (int(round(self.width_mm * self.px_per_mm)),
                int(round(self.height_mm * self.px_per_mm)))

    # -- frames ---------------------------------------------------------------------------
    def torso_to_sheet_mm(self, p_torso_m) -> np.ndarray:
        """(..., 3) points in frame torso [m] -> (..., 2) (u, v) [mm] (height dropped)."""
        p = np.asarray(p_torso_m, dtype=float)
        d = p - self.origin_torso_m
        return np.stack([d[..., 0], d[..., 2]], axis=-1) * 1000.0

    def sheet_mm_to_torso(self, uv_mm) -> np.ndarray:
        """(..., 2) (u, v) [mm] -> (..., 3) points on the sheet in frame torso [m]."""
        uv = np.asarray(uv_mm, dtype=float) / 1000.0
        o = self.origin_torso_m
        return np.stack([o[0] + uv[..., 0], np.full(uv.shape[:-1], o[1]), o[2] + uv[..., 1]],
                        axis=-1)

    # -- ink ------------------------------------------------------------------------------
    def pen(self, p_torso_m, down: bool) -> None:
        """One sample of the pen tip: extend the current stroke when down, end it when up."""
        if down:
            o = self.origin_torso_m
            self._current.append(((float(p_torso_m[0]) - o[0]) * 1000.0,
                                  (float(p_torso_m[2]) - o[2]) * 1000.0))
            self.version += 1
        elif self._current:
            self._finish()

    def pen_samples(self, p_torso_m, down) -> None:
        """Samples in order, as `pen` one by one: p_torso_m (k, 3) [m], down (k,) bool."""
        p = np.asarray(p_torso_m, dtype=float)
        down = np.asarray(down, dtype=bool)
        o = self.origin_torso_m
        uv = ((p[:, [0, 2]] - o[[0, 2]]) * 1000.0).tolist()
        # runs of down samples; an up sample ends the stroke being drawn
        edges = np.flatnonzero(np.diff(np.concatenate([[False], down, [False]]).astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2]):
            if a > 0 and self._current:
                self._finish()
            self._current.extend(map(tuple, uv[a:b]))
            self.version += int(b - a)
        if not down[-1] and self._current:
            self._finish()

    def pen_up(self) -> None:
        if self._current:
            self._finish()

    def _finish(self) -> None:
        self.strokes.append(np.array(self._current))
        self._current = []

    def all_strokes(self) -> list:
        """Finished strokes plus the one being drawn, each (n, 2) [mm]."""
        out = list(self.strokes)
        if self._current:
            out.append(np.array(self._current))
        return out

    def clear(self) -> None:
        self.strokes, self._current = [], []
        self.version += 1

    def ink_length_mm(self) -> float:
        return float(sum(np.sum(np.linalg.norm(np.diff(s, axis=0), axis=1))
                         for s in self.all_strokes() if len(s) > 1))

    # -- raster ---------------------------------------------------------------------------
    def raster(self) -> np.ndarray:
        """(H, W) uint8 image of the drawing area: 255 paper, 0 ink; row = v, column = u."""
        w, h = self.size_px
        img = np.full((h, w), PAPER, np.uint8)
        scale = self.px_per_mm * (1 << RASTER_SHIFT)
        thickness = max(1, int(round(self.line_width_mm * self.px_per_mm)))
        for s in self.all_strokes():
            # pixel centres sit at (i + 0.5) / px_per_mm
            pts = np.rint(s * scale - 0.5 * (1 << RASTER_SHIFT)).astype(np.int32)
            if len(pts) == 1 or np.all(pts == pts[0]):
                cv2.circle(img, tuple(int(c) for c in pts[0]), (thickness << RASTER_SHIFT) // 2,
                           INK, -1, cv2.LINE_AA, RASTER_SHIFT)
            else:
                cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, INK, thickness, cv2.LINE_AA,
                              RASTER_SHIFT)
        return img
