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
    p = np.asarray(points, dtype=float)
    center = np.asarray(center, dtype=float)
    half = 0.5 * np.asarray(size, dtype=float)
    # one array per axis: reductions over a last axis of 3 are slow in numpy
    dx, dy, dz = (np.abs(p[..., i] - center[i]) - half[i] for i in range(3))
    ox, oy, oz = np.maximum(dx, 0.0), np.maximum(dy, 0.0), np.maximum(dz, 0.0)
    outside = np.sqrt(ox * ox + oy * oy + oz * oz)
    return outside + np.minimum(np.maximum(np.maximum(dx, dy), dz), 0.0)


def link_segments(q, arm: str = 'right', model=None, pen: bool = False):
    """(..., 3) joint angles -> dict link -> ((..., 3) start, (..., 3) end, radius [m]).

    As the generated scene (betty_description/mjcf.py): the right forearm ends where the pen
    leaves it (`pen_length_m` short of the tip; with pen=True the pen shaft follows to the
    tip), the left forearm, which has no pen, ends one radius short of the tip (its rounded
    end touches the DH end point).
    """
    m = model if model is not None else _default_model()
    q = np.asarray(q, float)
    shoulder = np.broadcast_to(m.shoulder_offset_m(arm), q.shape)
    elbow = elbow_position(q, arm, model)
    tip = fk(q, arm, model)
    radius = m.body['forearm_radius_m']
    short = m.body['pen_length_m'] if arm == 'right' else radius
    forearm_end = tip - (tip - elbow) * (short / m.l1_m)
    links = {'upper_arm': (shoulder, elbow, m.body['upper_arm_radius_m']),
             'forearm': (elbow, forearm_end, radius)}
    if pen and arm == 'right':
        links['pen'] = (forearm_end, tip, m.body['pen_radius_m'])
    return links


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


def _segment_distance(a0, a1, b0, b1) -> np.ndarray:
    """Closest distance between segments a0-a1 and b0-b1, each (..., 3) -> (...,) [m]."""
    u, v, w = a1 - a0, b1 - b0, a0 - b0
    uu = np.einsum('...i,...i', u, u)
    vv = np.einsum('...i,...i', v, v)
    uv = np.einsum('...i,...i', u, v)
    uw = np.einsum('...i,...i', u, w)
    vw = np.einsum('...i,...i', v, w)
    den = uu * vv - uv * uv
    safe = np.where(den > 1e-12, den, 1.0)
    s = np.where(den > 1e-12, np.clip((uv * vw - vv * uw) / safe, 0.0, 1.0), 0.0)
    t = np.clip((uv * s + vw) / np.where(vv > 1e-12, vv, 1.0), 0.0, 1.0)
    s = np.clip((uv * t - uw) / np.where(uu > 1e-12, uu, 1.0), 0.0, 1.0)
    d = (a0 + u * s[..., None]) - (b0 + v * t[..., None])
    return np.linalg.norm(d, axis=-1)


def arms_gap(q_right, q_left, model=None) -> np.ndarray:
    """Smallest gap between the right arm's links and the left arm's, per configuration.

    q_right, q_left: (..., 3) joint angles [rad] -> (...,) [m], negative = the capsules
    overlap (the arms would collide).
    """
    m = model if model is not None else _default_model()
    right = link_segments(q_right, 'right', m, pen=True).values()
    left = link_segments(q_left, 'left', m).values()
    gap = None
    for a0, a1, ra in right:
        for b0, b1, rb in left:
            g = _segment_distance(a0, a1, b0, b1) - ra - rb
            gap = g if gap is None else np.minimum(gap, g)
    return gap
