"""Where the arm can draw: the drawing area on the sheet and the arm's clearance from
the board and the torso. Pure numpy, no rclpy.

The arm's solid parts are modelled as in betty.yaml `body`: the upper arm a capsule of
`upper_arm_radius_m` from the shoulder to the elbow, the forearm a capsule of
`forearm_radius_m` from the elbow to where the pen leaves it (`pen_length_m` short of the
tip); the board and the torso are boxes.
"""
from __future__ import annotations

import numpy as np

from betty_description import default as _default_model
from betty_kinematics.kinematics import elbow_position
from betty_kinematics.kinematics import fk

_SAMPLES_PER_LINK = 12


def area_to_torso(x_prime_m, z_prime_m, lift_m=0.0, model=None) -> np.ndarray:
    """Right-arm-frame sheet coordinates -> points in frame torso.

    x_prime_m, z_prime_m: (...,) coordinates in the right-arm frame (paper eq. 14-15, origin
    at the right shoulder) [m]; lift_m: height above the sheet [m] -> (..., 3) [m].
    """
    m = model if model is not None else _default_model()
    x, z = np.broadcast_arrays(np.asarray(x_prime_m, float), np.asarray(z_prime_m, float))
    shoulder = m.shoulder_offset_m('right')
    out = np.empty(x.shape + (3,))
    out[..., 0] = shoulder[0] + x
    out[..., 1] = m.board.top_y_m + lift_m
    out[..., 2] = shoulder[2] + z
    return out


def area_grid(n: int = 25, lift_m: float = 0.0, model=None) -> np.ndarray:
    """(n, n, 3) grid over the whole drawing area (edges included) at `lift_m`, frame torso."""
    m = model if model is not None else _default_model()
    a = m.drawing_area
    x = np.linspace(a.x_start_m, a.x_start_m + a.width_m, n)
    z = np.linspace(-a.z_end_m, a.height_m - a.z_end_m, n)
    xx, zz = np.meshgrid(x, z, indexing='ij')
    return area_to_torso(xx, zz, lift_m, m)


def box_distance(points, center, size) -> np.ndarray:
    """(..., 3) points -> (...,) signed distance to an axis-aligned box [m] (< 0 inside)."""
    d = np.abs(np.asarray(points) - np.asarray(center)) - 0.5 * np.asarray(size)
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=-1)
    return outside + np.minimum(d.max(axis=-1), 0.0)


def link_segments(q, arm: str = 'right', model=None):
    """(..., 3) joint angles -> dict link -> ((..., 3) start, (..., 3) end, radius [m])."""
    m = model if model is not None else _default_model()
    q = np.asarray(q, float)
    shoulder = np.broadcast_to(m.shoulder_offset_m(arm), q.shape)
    elbow = elbow_position(q, arm, model)
    tip = fk(q, arm, model)
    pen_start = tip - (tip - elbow) * (m.body['pen_length_m'] / m.l1_m)
    return {'upper_arm': (shoulder, elbow, m.body['upper_arm_radius_m']),
            'forearm': (elbow, pen_start, m.body['forearm_radius_m'])}


def clearance(q, arm: str = 'right', model=None) -> dict:
    """Smallest gap between the arm's links and the board / torso, per configuration.

    q: (..., 3) joint angles [rad] -> {'board': (...,), 'torso': (...,)} [m], negative =
    penetration.
    """
    m = model if model is not None else _default_model()
    board_c, board_s = m.board.center_m, m.board.size_m
    torso_c, torso_s = m.body['torso_center_m'], m.body['torso_size_m']
    t = np.linspace(0.0, 1.0, _SAMPLES_PER_LINK)
    gaps = {'board': None, 'torso': None}
    for a, b, radius in link_segments(q, arm, m).values():
        pts = a[..., None, :] + (b - a)[..., None, :] * t[:, None]
        g_board = box_distance(pts, board_c, board_s).min(axis=-1) - radius
        g_torso = box_distance(pts, torso_c, torso_s).min(axis=-1) - radius
        for key, g in (('board', g_board), ('torso', g_torso)):
            gaps[key] = g if gaps[key] is None else np.minimum(gaps[key], g)
    return gaps
