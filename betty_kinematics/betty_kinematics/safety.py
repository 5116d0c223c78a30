"""The safety envelope of a drawing: pure checks ik_node runs before it publishes anything.

Two rules, from the geometry of betty.yaml (the capsules and boxes the MJCF is built from,
betty_kinematics.workspace):
- only the pen may touch the sheet, and only inside the drawing area: every pen-down pose
  of a path lies in the area (`off_area`);
- on every sample of the trajectory the right arm's links (upper arm, forearm) keep
  `clearance_m` from the board and the torso, and the pen keeps it from the torso
  (`collision`).
Each check returns None, or (index, reason, text) naming the first offending pose or sample
and what it would hit. Nothing here imports rclpy.
"""
from __future__ import annotations

import numpy as np

from betty_description import default as _default_model
from betty_kinematics import workspace
from betty_kinematics.trajectory import pen_up_mask

AREA_TOLERANCE_M = 0.0005     # a pen-down pose this far outside the area still counts as in
DEFAULT_CLEARANCE_M = 0.005


def off_area(points_m, model=None, tolerance_m: float = AREA_TOLERANCE_M):
    """(N, 3) path poses, frame torso -> None, or (index, 'OFF_AREA', text) of the first
    pen-down pose outside the drawing area."""
    m = model if model is not None else _default_model()
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    a = m.drawing_area
    shoulder = m.shoulder_offset_m('right')
    x, z = pts[:, 0] - shoulder[0], pts[:, 2] - shoulder[2]
    inside = ((x >= a.x_start_m - tolerance_m) & (x <= a.x_start_m + a.width_m + tolerance_m)
              & (z >= -a.z_end_m - tolerance_m) & (z <= a.height_m - a.z_end_m + tolerance_m))
    bad = np.flatnonzero(~pen_up_mask(pts, m) & ~inside & np.isfinite(pts).all(axis=1))
    if bad.size == 0:
        return None
    i = int(bad[0])
    return i, 'OFF_AREA', (f'pose {i} {tuple(round(float(v), 4) for v in pts[i])} puts the pen '
                           f'down outside the drawing area (x\' {a.x_start_m:g}..'
                           f'{a.x_start_m + a.width_m:g} m, z\' {-a.z_end_m:g}..'
                           f'{a.height_m - a.z_end_m:g} m in the right-arm frame)')


def collision(q_rad, model=None, clearance_m: float = DEFAULT_CLEARANCE_M):
    """(K, 3) right-arm joint samples -> None, or (sample, 'COLLISION', text) of the first
    sample whose links come closer than clearance_m to the board or the torso."""
    m = model if model is not None else _default_model()
    q = np.asarray(q_rad, dtype=float).reshape(-1, 3)
    gaps = workspace.clearance(q, 'right', m)
    pen_a, pen_b, pen_r = workspace.link_segments(q, 'right', m, pen=True)['pen']
    t = np.linspace(0.0, 1.0, 5)
    pen_pts = pen_a[:, None, :] + (pen_b - pen_a)[:, None, :] * t[:, None]
    gaps['torso'] = np.minimum(gaps['torso'], workspace.box_distance(
        pen_pts, m.body['torso_center_m'], m.body['torso_size_m']).min(axis=-1) - pen_r)
    for what in ('torso', 'board'):
        near = np.flatnonzero(gaps[what] < clearance_m)
        if near.size:
            k = int(near[0])
            gap_mm = gaps[what][k] * 1e3
            return k, 'COLLISION', (f'trajectory sample {k} brings the arm {gap_mm:.1f} mm from '
                                    f'the {what} (clearance {clearance_m * 1e3:g} mm; '
                                    'negative: into it)')
    return None
