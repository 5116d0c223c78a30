"""Drum hits from joint positions, where no pad senses them: on the robot, from the servos'
Present Position reports (/joint_states). Pure numpy, no rclpy.

    hits = drum_sensing.hits_from_positions(t_s, q_rad, joint_names)
    # [{'t_s', 'pad', 'arm', 'speed_m_s'}], in time order

A hit is the moment a hand's striking point (its lowest point, as the planner aims it:
drum_planner's module docstring) crosses a pad's surface going down, inside the pad's disc.
The crossing time is interpolated between the two samples around it, the speed is the
downward speed between them. After a hit the hand must rise `rearm_m` above the surface
before it can hit that pad again, so noise around the surface is one hit.
"""
from __future__ import annotations

import numpy as np

from betty_description import default as _default_model
from betty_kinematics.kinematics import elbow_position
from betty_kinematics.kinematics import fk

ARMS = ('right', 'left')
REARM_M = 0.005


def hand_radius_m(model, arm: str) -> float:
    """Radius of the hand's contact geometry at the DH end point: the pen's nib sphere on the
    right arm, the forearm capsule's rounded end on the left (betty_description/mjcf)."""
    twin = model.raw.get('twin') or {}
    if arm == 'right':
        return float(twin.get('pen_tip_radius_m', 0.0))
    return float(model.body['forearm_radius_m'])


def lowest_point_m(q, arm: str, model=None) -> np.ndarray:
    """(..., 3) joint angles -> (..., 3) the hand's lowest point [m], frame torso: the DH end
    point lowered by r (1 - sin(declination)) of its rounded end."""
    m = model if model is not None else _default_model()
    tip = fk(q, arm, m)
    d = tip - elbow_position(q, arm, m)
    sin_dec = np.clip(-d[..., 1] / np.linalg.norm(d, axis=-1), 0.0, 1.0)
    out = tip.copy()
    out[..., 1] -= hand_radius_m(m, arm) * (1.0 - sin_dec)
    return out


def hits_from_positions(t_s, q_rad, joint_names, model=None,
                        rearm_m: float = REARM_M) -> list:
    """Samples of joint positions -> hits on the model's drum kit.

    t_s: (K,) sample times [s], increasing; q_rad: (K, N) joint angles [rad] named by
    joint_names (N,); both arms' joints must be among them. Returns [{'t_s', 'pad', 'arm',
    'speed_m_s'}] sorted by time.
    """
    m = model if model is not None else _default_model()
    t = np.asarray(t_s, float)
    q = np.asarray(q_rad, float)
    names = list(joint_names)
    if q.ndim != 2 or q.shape != (len(t), len(names)):
        raise ValueError(f'q_rad must be (len(t_s), len(joint_names)) = '
                         f'({len(t)}, {len(names)}), got {q.shape}')
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise ValueError('t_s must be increasing')
    hits = []
    if len(t) < 2:
        return hits
    pads = m.drum_kit().pads
    for arm in ARMS:
        missing = [j for j in m.arm_joint_names(arm) if j not in names]
        if missing:
            raise ValueError(f'joint_names lacks {missing}')
        cols = [names.index(j) for j in m.arm_joint_names(arm)]
        qa = q[:, cols]
        good = np.all(np.isfinite(qa), axis=1)
        low = np.full((len(t), 3), np.nan)
        low[good] = lowest_point_m(qa[good], arm, m)
        for pad in pads:
            h = low[:, 1] - pad.top_y_m
            inside = np.hypot(low[:, 0] - pad.center_xz_m[0],
                              low[:, 2] - pad.center_xz_m[1]) <= pad.radius_m
            armed = True
            for k in range(1, len(t)):
                if h[k] >= rearm_m:
                    armed = True
                if not (np.isfinite(h[k]) and np.isfinite(h[k - 1])):
                    continue
                if armed and h[k - 1] > 0.0 >= h[k] and inside[k]:
                    frac = h[k - 1] / (h[k - 1] - h[k])
                    hits.append({'t_s': float(t[k - 1] + frac * (t[k] - t[k - 1])),
                                 'pad': pad.name, 'arm': arm,
                                 'speed_m_s': float((h[k - 1] - h[k]) / (t[k] - t[k - 1]))})
                    armed = False
    hits.sort(key=lambda hit: hit['t_s'])
    return hits
