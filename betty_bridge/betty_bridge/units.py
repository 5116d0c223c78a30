"""SI <-> Dynamixel units at the edge of the link, through betty.yaml. Pure: no rclpy.

Positions: `m.rad_to_position` / `m.position_to_rad` of betty_description (direction,
zero offset); goals are clamped to the joint limits before rounding.

Effort sign convention. Present Load is a raw 11-bit register: bits 0-9 the magnitude
(load_unit_fraction of the stall torque per unit), bit 10 the direction, 1 = CW. A Dynamixel
position rises when the horn turns CCW, so a CW load acts toward decreasing servo position:
in servo units the load is -magnitude when bit 10 is set and +magnitude when it is clear.
The joint sign follows through the joint's `direction` (+1: servo and joint angles rise
together; -1: mirrored), so

    effort_nm = direction * (-1 if bit 10 else +1) * magnitude * load_unit_fraction * stall

is the torque the servo exerts, positive toward increasing joint angle: the sign a
sensor_msgs/JointState effort has for a joint driven by its actuator.
"""
from __future__ import annotations

import numpy as np

from betty_bridge import protocol


def goal_positions(model, q_rad) -> np.ndarray:
    """(10,) joint angles [rad], servo-ID order -> (10,) int goal positions 0..1023.

    Each angle is clamped to its joint limits first, then converted, rounded and clipped
    to the register range. Non-finite input raises ValueError naming the joint.
    """
    q = np.asarray(q_rad, dtype=float)
    names = model.joint_names
    if q.shape != (len(names),):
        raise ValueError(f'expected {len(names)} joint angles, got shape {q.shape}')
    bad = ~np.isfinite(q)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f'joint {names[i]}: angle must be finite, got {q[i]!r}')
    lim = model.limits_rad()
    q = np.clip(q, lim[:, 0], lim[:, 1])
    pos = np.rint(model.rad_to_position(q))
    return np.clip(pos, 0, protocol.POSITION_MAX).astype(int)


def positions_to_rad(model, positions) -> np.ndarray:
    """(..., 10) servo positions -> (..., 10) joint angles [rad]."""
    return model.position_to_rad(np.asarray(positions, dtype=float))


def loads_to_effort_nm(model, loads) -> np.ndarray:
    """(..., 10) raw Present Load registers -> (..., 10) joint efforts [N*m].

    See the module docstring for the sign convention.
    """
    raw = np.asarray(loads, dtype=np.int64)
    magnitude = (raw & protocol.LOAD_MAGNITUDE_MASK).astype(float)
    servo_sign = np.where(raw & protocol.LOAD_CW_BIT, -1.0, 1.0)
    direction = np.array([j.direction for j in model.joints], dtype=float)
    return (direction * servo_sign * magnitude * model.dynamixel.load_unit_fraction
            * model.stall_torques_nm())


def effort_nm_to_loads(model, effort_nm) -> np.ndarray:
    """Inverse of `loads_to_effort_nm` (rounded, saturated): for tests and tools."""
    tau = np.asarray(effort_nm, dtype=float)
    direction = np.array([j.direction for j in model.joints], dtype=float)
    servo = direction * tau / (model.dynamixel.load_unit_fraction * model.stall_torques_nm())
    magnitude = np.clip(np.rint(np.abs(servo)), 0, protocol.LOAD_MAGNITUDE_MASK).astype(int)
    return np.where(servo < 0, magnitude | protocol.LOAD_CW_BIT, magnitude)


def speed_units(model, speed_rad_s) -> int:
    """A joint speed [rad/s] -> Moving Speed register 1..1023 (rounded up, never 0).

    Moving Speed 0 means "no limit" (the servo's fastest), so a requested speed never
    encodes as 0: the slowest it gets is one unit (0.0116 rad/s).
    """
    v = float(speed_rad_s)
    if not np.isfinite(v) or v < 0:
        raise ValueError(f'speed must be finite and >= 0 rad/s, got {speed_rad_s!r}')
    units = int(np.ceil(v / model.dynamixel.speed_unit_rad_s - 1e-9))
    return int(min(max(units, 1), protocol.SPEED_MAX))


def speed_rad_s(model, units) -> float:
    """Moving Speed register -> joint speed [rad/s] (0 = no limit, returned as inf)."""
    return float('inf') if units == 0 else units * model.dynamixel.speed_unit_rad_s
