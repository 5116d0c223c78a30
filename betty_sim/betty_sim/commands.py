"""What the bridge and firmware do to a command before a servo sees it. Pure: no rclpy.

The twin stands in for bridge_node + firmware + servos, so a command takes the same path as
on the robot (betty_bridge/README.md, firmware/PROTOCOL.md):

1. Checking (as bridge_node): unknown or repeated joint names, size mismatches, non-finite
   numbers and times that do not increase reject the message whole. Out-of-limit positions
   and segments faster than a servo's max speed reject it under `on_invalid='reject'`
   (default) and are clamped / slowed down under `'clamp'`. Joints a message does not name
   hold their current goal. A trajectory starts at the current goals at time 0 and reaches
   its point 0 at point 0's time_from_start (a point 0 at time 0 may lie at most
   `jump_tolerance_rad` from the goals).
2. Sampling at the bridge rate: at each tick the goal is the trajectory at that time (linear
   between points; cubic Hermite when velocities are given), and the Moving Speed is the
   fastest joint velocity needed right now x `speed_margin`, at least `min_speed_rad_s`,
   capped at the slowest servo's max speed (one speed field for all ten servos).
3. Encoding (`quantise`): goal [rad] -> Dynamixel position (clamp to limits, round, 0..1023);
   speed -> Moving Speed units (rounded up, never 0). `paper8` (the 14-byte frame) carries
   value / 4 rounded to nearest, so positions move in steps of 4 units and the speed in steps
   of 4 units; `full10` carries the servo's own 0.29 deg unit.
4. Firmware: goals clamped to the joint limits compiled in from betty.yaml.
Back in radians, the goal is the servo's target, the speed its Moving Speed limit.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional
from typing import Sequence

import numpy as np

PROTOCOLS = ('paper8', 'full10')
POLICIES = ('reject', 'clamp')
SPEED_SLACK = 1.01          # a segment may be 1 % over max speed (rounding)
POSITION_MAX = 1023
SPEED_MAX = 1023
PAPER8_BYTE_MAX = 0xFE


class InvalidCommand(ValueError):
    """A command that breaks a rule; `problems` lists each one, naming joint and value."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        super().__init__('; '.join(self.problems))


@dataclasses.dataclass(frozen=True)
class BridgeSettings:
    """The bridge_node parameters that shape a command (same names and defaults)."""
    protocol: str = 'full10'
    on_invalid: str = 'reject'
    rate_hz: float = 50.0
    moving_speed_rad_s: float = 0.0     # > 0: fixed; 0: from the motion
    speed_margin: float = 1.5
    min_speed_rad_s: float = 0.3
    command_speed_rad_s: float = 1.0
    jump_tolerance_rad: float = 0.02

    def check(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f'protocol must be one of {PROTOCOLS}, got {self.protocol!r}')
        if self.on_invalid not in POLICIES:
            raise ValueError(f'on_invalid must be one of {POLICIES}, got {self.on_invalid!r}')
        for key in ('rate_hz', 'speed_margin', 'min_speed_rad_s', 'command_speed_rad_s'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{key} must be finite and > 0, got {v!r}')
        for key in ('moving_speed_rad_s', 'jump_tolerance_rad'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f'{key} must be finite and >= 0, got {v!r}')


@dataclasses.dataclass
class Trajectory:
    """A checked trajectory over all ten joints; time 0 = its start.

    times_s (k,) increasing from 0; q_rad (k, 10); qd_rad_s (k, 10) or None (linear).
    """
    times_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: Optional[np.ndarray]

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def sample(self, t_s: float):
        """(10,) position [rad] and (10,) velocity [rad/s] at t_s (held outside the span)."""
        t = self.times_s
        n = self.q_rad.shape[1]
        if t_s <= t[0] or len(t) == 1:
            return self.q_rad[0].copy(), np.zeros(n)
        if t_s >= t[-1]:
            return self.q_rad[-1].copy(), np.zeros(n)
        k = int(np.searchsorted(t, t_s, side='right')) - 1
        h = t[k + 1] - t[k]
        s = (t_s - t[k]) / h
        q0, q1 = self.q_rad[k], self.q_rad[k + 1]
        if self.qd_rad_s is None:
            return q0 + s * (q1 - q0), (q1 - q0) / h
        v0, v1 = self.qd_rad_s[k] * h, self.qd_rad_s[k + 1] * h
        s2, s3 = s * s, s * s * s
        q = ((2 * s3 - 3 * s2 + 1) * q0 + (s3 - 2 * s2 + s) * v0
             + (-2 * s3 + 3 * s2) * q1 + (s3 - s2) * v1)
        dq = ((6 * s2 - 6 * s) * q0 + (3 * s2 - 4 * s + 1) * v0
              + (-6 * s2 + 6 * s) * q1 + (3 * s2 - 2 * s) * v1) / h
        return q, dq


def _fmt(x: float) -> str:
    return f'{x:.4g}'


def _indices(robot, names, problems) -> list:
    known = robot.joint_names
    idx, seen = [], set()
    for name in names:
        if name not in known:
            problems.append(f'unknown joint {name!r} (known: {", ".join(known)})')
        elif name in seen:
            problems.append(f'joint {name} given twice')
        else:
            idx.append(known.index(name))
        seen.add(name)
    return idx


def _limit(robot, idx, q, where, problems, fixes, clamp) -> np.ndarray:
    q = np.array(q, dtype=float)
    lim = robot.limits_rad()
    for k, j in enumerate(idx):
        name = robot.joint_names[j]
        lo, hi = lim[j]
        if not math.isfinite(q[k]):
            problems.append(f'joint {name}: position {q[k]!r}{where} is not finite')
        elif q[k] < lo or q[k] > hi:
            side = f'below min {_fmt(lo)}' if q[k] < lo else f'above max {_fmt(hi)}'
            msg = f'joint {name}: position {_fmt(q[k])} rad{where} {side} rad'
            if clamp:
                q[k] = min(max(q[k], lo), hi)
                fixes.append(f'{msg}, clamped to {_fmt(q[k])}')
            else:
                problems.append(msg)
    return q


def check_joint_command(robot, names, positions, velocities, held_q,
                        settings: BridgeSettings):
    """A direct command (JointState fields) -> (((10,) goal q, speed [rad/s]), fixes)."""
    clamp = settings.on_invalid == 'clamp'
    problems, fixes = [], []
    names, positions, velocities = list(names), list(positions), list(velocities)
    if not names:
        problems.append('no joint names')
    if len(positions) != len(names):
        problems.append(f'{len(names)} names but {len(positions)} positions')
    if velocities and len(velocities) != len(names):
        problems.append(f'{len(names)} names but {len(velocities)} velocities '
                        '(give none or one per joint)')
    idx = _indices(robot, names, problems)
    if problems:
        raise InvalidCommand(problems)
    q = _limit(robot, idx, positions, '', problems, fixes, clamp)
    vmax = robot.max_speeds_rad_s()
    speed = 0.0
    for k, v in enumerate(velocities):
        name = robot.joint_names[idx[k]]
        if not math.isfinite(v):
            problems.append(f'joint {name}: velocity {v!r} is not finite')
            continue
        v = abs(v)
        if v > vmax[idx[k]]:
            msg = (f'joint {name}: velocity {_fmt(v)} rad/s above its max speed '
                   f'{_fmt(vmax[idx[k]])} rad/s')
            if clamp:
                v = vmax[idx[k]]
                fixes.append(f'{msg}, capped')
            else:
                problems.append(msg)
        speed = max(speed, v)
    if problems:
        raise InvalidCommand(problems)
    full = np.array(held_q, dtype=float)
    full[idx] = q
    return (full, speed if speed > 0 else settings.command_speed_rad_s), fixes


def check_trajectory(robot, names, times_s, positions, velocities, start_q,
                     settings: BridgeSettings):
    """JointTrajectory fields -> (Trajectory, fixes); InvalidCommand if refused.

    names (n,); times_s (k,) time_from_start [s]; positions (k, n) [rad]; velocities (k, n),
    or None / empty rows for linear interpolation; start_q (10,) the goals now.
    """
    clamp = settings.on_invalid == 'clamp'
    problems, fixes = [], []
    names = list(names)
    idx = _indices(robot, names, problems)
    times = np.asarray(times_s, dtype=float).reshape(-1)
    k = times.size
    if k == 0:
        problems.append('no points')
    rows = [list(p) for p in positions]
    if len(rows) != k:
        problems.append(f'{k} times but {len(rows)} position rows')
    for i, row in enumerate(rows):
        if len(row) != len(names):
            problems.append(f'point {i}: {len(row)} positions for {len(names)} joints')
    vel_rows = None if velocities is None else [list(v) for v in velocities]
    if vel_rows is not None and all(len(v) == 0 for v in vel_rows):
        vel_rows = None
    if vel_rows is not None:
        for i, row in enumerate(vel_rows):
            if len(row) != len(names):
                problems.append(f'point {i}: {len(row)} velocities for {len(names)} joints '
                                '(give none or one per joint at every point)')
    for i, t in enumerate(times):
        if not math.isfinite(t) or t < 0:
            problems.append(f'point {i}: time_from_start {t!r} s must be finite and >= 0')
        elif i and t <= times[i - 1]:
            problems.append(f'point {i}: time_from_start {_fmt(t)} s does not increase '
                            f'(point {i - 1} at {_fmt(times[i - 1])} s)')
    if problems:
        raise InvalidCommand(problems)

    q_named = np.array([_limit(robot, idx, row, f' at point {i}', problems, fixes, clamp)
                        for i, row in enumerate(rows)])
    vmax = robot.max_speeds_rad_s()[idx]
    qd_named = None
    if vel_rows is not None:
        qd_named = np.array(vel_rows, dtype=float)
        for i, j in zip(*np.nonzero(~np.isfinite(qd_named))):
            problems.append(f'joint {names[j]}: velocity {qd_named[i, j]!r} at point {i} '
                            'is not finite')
        over = np.abs(np.nan_to_num(qd_named)) > vmax * SPEED_SLACK
        for i, j in zip(*np.nonzero(over)):
            msg = (f'joint {names[j]}: velocity {_fmt(qd_named[i, j])} rad/s at point {i} '
                   f'above its max speed {_fmt(vmax[j])} rad/s')
            if clamp:
                qd_named[i, j] = math.copysign(vmax[j], qd_named[i, j])
                fixes.append(f'{msg}, capped')
            else:
                problems.append(msg)
    if problems:
        raise InvalidCommand(problems)

    start = np.asarray(start_q, dtype=float)[idx]
    all_t = np.concatenate([[0.0], times])
    all_q = np.vstack([start, q_named])
    all_qd = None if qd_named is None else np.vstack([np.zeros(len(idx)), qd_named])
    if times[0] == 0.0:
        jump = np.abs(q_named[0] - start)
        if np.all(jump <= settings.jump_tolerance_rad):
            all_t, all_q, all_qd = times, q_named, qd_named
        else:
            j = int(np.argmax(jump))
            msg = (f'joint {names[j]}: point 0 at time 0 lies {_fmt(jump[j])} rad from the '
                   f'current goal {_fmt(start[j])} rad (a jump; give point 0 time to get '
                   'there)')
            if not clamp:
                raise InvalidCommand([msg])

    dt = np.diff(all_t)
    dq = np.abs(np.diff(all_q, axis=0))
    need = np.max(dq / vmax, axis=1) if len(idx) else np.zeros_like(dt)
    slow = need > dt * SPEED_SLACK
    if slow.any():
        for s in np.nonzero(slow)[0]:
            j = int(np.argmax(dq[s] / vmax))
            speed = f'{_fmt(dq[s, j] / dt[s])} rad/s' if dt[s] > 0 else 'a jump'
            msg = (f'joint {names[j]}: {speed} needed to reach point {s} '
                   f'(max speed {_fmt(vmax[j])} rad/s)')
            if clamp:
                fixes.append(f'{msg}, segment slowed from {_fmt(dt[s])} s to '
                             f'{_fmt(need[s])} s')
            else:
                problems.append(msg)
        if problems:
            raise InvalidCommand(problems)
        dt = np.where(slow, need, dt)
        if all_qd is not None:
            all_qd = None
            fixes.append('velocities dropped after retiming; interpolating linearly')
    new_t = np.concatenate([[all_t[0]], all_t[0] + np.cumsum(dt)])

    full_q = np.tile(np.asarray(start_q, dtype=float), (len(new_t), 1))
    full_q[:, idx] = all_q
    full_qd = None
    if all_qd is not None:
        full_qd = np.zeros_like(full_q)
        full_qd[:, idx] = all_qd
    return Trajectory(new_t, full_q, full_qd), fixes


def bridge_speed_rad_s(qd_rad_s, settings: BridgeSettings, cap_rad_s: float) -> float:
    """The one Moving Speed of a frame while a trajectory runs [rad/s]."""
    if settings.moving_speed_rad_s > 0:
        v = settings.moving_speed_rad_s
    else:
        v = max(float(np.max(np.abs(qd_rad_s))) * settings.speed_margin,
                settings.min_speed_rad_s)
    return float(min(max(v, 1e-6), cap_rad_s))


class Encoder:
    """The bridge's encoding and the firmware's clamp for one robot (arrays precomputed)."""

    def __init__(self, robot):
        js = robot.joints
        self.direction = np.array([j.direction for j in js], dtype=float)
        self.offset_rad = np.array([j.zero_offset_rad for j in js])
        self.unit_rad = robot.dynamixel.position_unit_rad
        self.center = robot.dynamixel.center
        self.speed_unit_rad_s = robot.dynamixel.speed_unit_rad_s
        lim = robot.limits_rad()
        self.lo, self.hi = lim[:, 0].copy(), lim[:, 1].copy()

    def quantise(self, protocol: str, q_goal_rad, speed_rad_s: float):
        """Goals [rad] and speed [rad/s] as the servos receive them through `protocol`.

        Returns ((10,) goal [rad], Moving Speed [rad/s] (inf = register 0 = no limit),
        (10,) goal positions [units], Moving Speed [units]).
        """
        if protocol not in PROTOCOLS:
            raise ValueError(f'protocol must be one of {PROTOCOLS}, got {protocol!r}')
        q = np.minimum(np.maximum(np.asarray(q_goal_rad, dtype=float), self.lo), self.hi)
        pos = self.center + self.direction * (q - self.offset_rad) / self.unit_rad
        pos = np.clip(np.rint(pos), 0, POSITION_MAX)
        v = float(speed_rad_s)
        speed = 0 if v <= 0 else int(min(max(math.ceil(v / self.speed_unit_rad_s - 1e-9), 1),
                                         SPEED_MAX))
        if protocol == 'paper8':
            pos = np.clip(np.rint(pos / 4.0), 0, PAPER8_BYTE_MAX) * 4
            ss = int(min(max(round(speed / 4.0), 0), PAPER8_BYTE_MAX))
            if ss == 0 and speed > 0:
                ss = 1
            speed = 4 * ss
        # the firmware clamps goals to the compiled-in joint limits
        q_applied = self.offset_rad + self.direction * (pos - self.center) * self.unit_rad
        q_applied = np.minimum(np.maximum(q_applied, self.lo), self.hi)
        speed_applied = math.inf if speed == 0 else speed * self.speed_unit_rad_s
        return q_applied, speed_applied, pos.astype(int), speed


def quantise(robot, protocol: str, q_goal_rad, speed_rad_s: float):
    """`Encoder(robot).quantise(...)`: see there."""
    return Encoder(robot).quantise(protocol, q_goal_rad, speed_rad_s)
