"""Checking and interpolating commands before they reach the link. Pure: no rclpy.

Nothing leaves the bridge that is NaN, inf, outside the joint limits of betty.yaml or
faster than the servo model's max speed. What to do with a message that breaks a rule is
the `on_invalid` policy:

  reject  the whole message is refused (InvalidCommand lists every problem); nothing of it
          is applied.
  clamp   out-of-limit positions are clamped to the limit, too-fast segments of a
          trajectory are slowed down (their duration stretched until every joint is within
          its max speed, later points shifted), too-fast velocities are capped. Each fix
          is reported (joint, value, what was done).

Some problems have no nearest valid value and reject the message under either policy:
a non-finite number, an unknown or repeated joint name, sizes that do not match, times that
do not increase.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional
from typing import Sequence

import numpy as np

POLICIES = ('reject', 'clamp')
SPEED_SLACK = 1.01   # a segment may be 1 % over max speed (rounding of times and angles)


class InvalidCommand(ValueError):
    """A command that breaks a rule; `problems` lists each one, naming joint and value."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        super().__init__('; '.join(self.problems))


@dataclasses.dataclass
class Checked:
    """What a check produced: the command to apply and the fixes made under `clamp`."""
    value: object
    fixes: list


def _check_policy(on_invalid: str) -> None:
    if on_invalid not in POLICIES:
        raise ValueError(f'on_invalid must be one of {POLICIES}, got {on_invalid!r}')


def _joint_indices(model, names: Sequence[str], problems: list) -> list:
    known = model.joint_names
    idx = []
    seen = set()
    for name in names:
        if name not in known:
            problems.append(f'unknown joint {name!r} (known: {", ".join(known)})')
        elif name in seen:
            problems.append(f'joint {name} given twice')
        else:
            idx.append(known.index(name))
        seen.add(name)
    return idx


def _fmt(x: float) -> str:
    return f'{x:.4g}'


def _limit_positions(model, idx, q, where: str, problems: list, fixes: list,
                     clamp: bool) -> np.ndarray:
    """Check q (len(idx),) against the limits; clamp or record a problem per joint."""
    q = np.array(q, dtype=float)
    lim = model.limits_rad()
    for k, j in enumerate(idx):
        name = model.joint_names[j]
        lo, hi = lim[j]
        if not math.isfinite(q[k]):
            problems.append(f'joint {name}: position {q[k]!r}{where} is not finite')
            continue
        if q[k] < lo or q[k] > hi:
            side = f'below min {_fmt(lo)}' if q[k] < lo else f'above max {_fmt(hi)}'
            msg = f'joint {name}: position {_fmt(q[k])} rad{where} {side} rad'
            if clamp:
                q[k] = min(max(q[k], lo), hi)
                fixes.append(f'{msg}, clamped to {_fmt(q[k])}')
            else:
                problems.append(msg)
    return q


def check_joint_command(model, names, positions, velocities, held_q, on_invalid: str,
                        default_speed_rad_s: float) -> Checked:
    """A direct command (sensor_msgs/JointState fields) -> Checked(((10,) q, speed), fixes).

    Joints not named keep `held_q`. The speed [rad/s] for the Moving Speed field is the
    largest |velocity| given (non-zero), else `default_speed_rad_s`; a velocity above the
    joint's max speed is too fast.
    """
    _check_policy(on_invalid)
    clamp = on_invalid == 'clamp'
    problems, fixes = [], []
    names = list(names)
    positions = list(positions)
    velocities = list(velocities)
    if not names:
        problems.append('no joint names')
    if len(positions) != len(names):
        problems.append(f'{len(names)} names but {len(positions)} positions')
    if velocities and len(velocities) != len(names):
        problems.append(f'{len(names)} names but {len(velocities)} velocities '
                        '(give none or one per joint)')
    idx = _joint_indices(model, names, problems)
    if problems:
        raise InvalidCommand(problems)
    q = _limit_positions(model, idx, positions, '', problems, fixes, clamp)
    speed = 0.0
    vmax = model.max_speeds_rad_s()
    for k, v in enumerate(velocities):
        name = model.joint_names[idx[k]]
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
    return Checked((full, speed if speed > 0 else float(default_speed_rad_s)), fixes)


@dataclasses.dataclass
class Trajectory:
    """A checked trajectory over all ten joints, time 0 = its start.

    times_s (k,) strictly increasing from 0; q_rad (k, 10) (joints the message did not name
    hold their start value); qd_rad_s (k, 10) or None: cubic Hermite with velocities,
    linear interpolation without.
    """
    times_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: Optional[np.ndarray]
    joint_indices: tuple

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def sample(self, t_s: float):
        """(10,) position [rad] and (10,) velocity [rad/s] at time t_s (held outside)."""
        t = self.times_s
        if t_s <= t[0] or len(t) == 1:
            return self.q_rad[0].copy(), np.zeros(self.q_rad.shape[1])
        if t_s >= t[-1]:
            return self.q_rad[-1].copy(), np.zeros(self.q_rad.shape[1])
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


def check_trajectory(model, names, times_s, positions, velocities, start_q, on_invalid: str,
                     jump_tolerance_rad: float = 0.02) -> Checked:
    """A JointTrajectory's fields -> Checked(Trajectory, fixes); InvalidCommand if refused.

    names (n,); times_s (k,) time_from_start of each point; positions (k, n) [rad];
    velocities (k, n) or None. start_q (10,) is where the goals stand now: the trajectory
    starts there at time 0 and reaches point 0 at times_s[0] (a point 0 at time 0 may lie
    at most `jump_tolerance_rad` away from start_q). Every segment is checked against the
    joints' max speeds.
    """
    _check_policy(on_invalid)
    clamp = on_invalid == 'clamp'
    problems, fixes = [], []
    names = list(names)
    idx = _joint_indices(model, names, problems)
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

    q_named = np.array([_limit_positions(model, idx, row, f' at point {i}', problems, fixes,
                                         clamp) for i, row in enumerate(rows)])
    vmax = model.max_speeds_rad_s()[idx]
    qd_named = None
    if vel_rows is not None:
        qd_named = np.array(vel_rows, dtype=float)
        for i, j in zip(*np.nonzero(~np.isfinite(qd_named))):
            problems.append(f'joint {names[j]}: velocity {qd_named[i, j]!r} at point {i} '
                            'is not finite')
        for i, j in zip(*np.nonzero(np.abs(np.nan_to_num(qd_named)) > vmax * SPEED_SLACK)):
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
        if np.all(jump <= jump_tolerance_rad):
            # point 0 is where the goals stand: it is the start
            all_t, all_q = times, q_named
            all_qd = qd_named
        else:
            j = int(np.argmax(jump))
            msg = (f'joint {names[j]}: point 0 at time 0 lies {_fmt(jump[j])} rad from the '
                   f'current goal {_fmt(start[j])} rad (a jump; give point 0 time to get '
                   'there)')
            if not clamp:
                raise InvalidCommand([msg])
            # the segment check below stretches the zero-length first segment

    # speed of each segment: linear slope per joint vs. max speed
    retimed = False
    new_t = [0.0]
    for s in range(1, len(all_t)):
        dt = all_t[s] - all_t[s - 1]
        dq = np.abs(all_q[s] - all_q[s - 1])
        need_s = float(np.max(dq / vmax))       # shortest duration within max speeds
        if need_s > dt * SPEED_SLACK:
            j = int(np.argmax(dq / vmax))
            speed = f'{_fmt(dq[j] / dt)} rad/s' if dt > 0 else 'a jump'
            msg = (f'joint {names[j]}: {speed} needed to reach point {s - 1} '
                   f'(max speed {_fmt(vmax[j])} rad/s)')
            if not clamp:
                problems.append(msg)
            else:
                fixes.append(f'{msg}, segment slowed from {_fmt(dt)} s to {_fmt(need_s)} s')
                dt = need_s
                retimed = True
        new_t.append(new_t[-1] + dt)
    if problems:
        raise InvalidCommand(problems)
    if retimed and all_qd is not None:
        all_qd = None      # the given velocities belong to the old timing: go linear
        fixes.append('velocities dropped after retiming; interpolating linearly')

    full_q = np.tile(np.asarray(start_q, dtype=float), (len(all_t), 1))
    full_q[:, idx] = all_q
    full_qd = None
    if all_qd is not None:
        full_qd = np.zeros_like(full_q)
        full_qd[:, idx] = all_qd
    return Checked(Trajectory(np.array(new_t), full_q, full_qd, tuple(idx)), fixes)
