"""What every command must satisfy before a servo sees it, and how it reaches the servo.

Pure: numpy only (no rclpy). The one implementation of the command path for both ends of
it: betty_bridge (bridge_node -> serial link -> firmware -> servos) and betty_sim (the twin,
which stands in for all of those). Both take the same parameters, `command_params.PARAMETERS`,
and the same conversion between SI and servo units, `Encoder`. A command takes the same path
through either, so the twin moves as the robot would.

1. Checking. Unknown or repeated joint names, sizes that do not match, non-finite numbers and
   times that do not increase reject the message whole under either policy: they have no
   nearest valid value. Out-of-limit positions, velocities above a joint's max speed and
   trajectory segments faster than a servo can go follow the `on_invalid` policy:

     reject  the whole message is refused (InvalidCommand lists every problem, naming the
             joint and the value); nothing of it is applied.
     clamp   positions are clamped to the limit, velocities capped at the max speed, and
             too-fast segments slowed down (their duration stretched until every joint is
             within its max speed; later points shifted). Each fix is reported.

   Joints a message does not name hold their current goal. A trajectory starts at the
   current goals at time 0 and reaches its point 0 at point 0's time_from_start; a point 0
   at time 0 may lie at most `jump_tolerance_rad` from the goals (under `clamp` a larger
   jump becomes a segment slowed to the max speed).
2. Sampling (`Trajectory.sample`): linear between points, cubic Hermite when every point
   gives velocities; held before the start and after the end.
3. Moving Speed, one per joint (`joint_speeds_rad_s`, `command_speeds_rad_s`; the frame by
   frame streaming of goals and speeds is `betty_description.streaming.GoalStream`). A fixed
   speed > 0 overrides; else a joint following a trajectory gets the speed it needs now (its
   own, over the frames around now: GoalStream) x a margin, at least a minimum; a joint of a
   direct command its own |velocity|, else
   the command's largest, else a default. Always within (0, the joint's own max speed].
   `full10` carries each servo's own speed; `paper8` one for all (the fastest).
4. Units and quantisation (`Encoder`; `link_positions`, `link_speed` on servo units): goal
   [rad] -> clamp to the joint limits -> Dynamixel position (rounded to nearest, 0..1023);
   speed -> Moving Speed units (rounded up, never 0 for a speed > 0); Present Position and
   Present Load back to rad and N*m. `paper8` (the 14-byte frame) carries value / 4 rounded
   half up and clamped to 0..0xFE, as betty_bridge.protocol encodes it, so positions move in
   steps of 4 units and so does the speed (never 0); `full10` (45 bytes) carries the servo's
   own 0.29 deg unit. Then the firmware's clamp to the compiled-in joint limits, and back to
   radians (`Encoder.quantise`, what the twin's servos get).

Where the bridge's and the twin's former copies differed, this module does:
* Arguments, not a settings object: `on_invalid`, `jump_tolerance_rad`,
  `default_speed_rad_s` (the bridge's signatures), from the one parameter table.
* Results are `Checked(value, fixes)`, a named tuple: `.value` / `.fixes` (the bridge's
  use) and `traj, fixes = ...` (the twin's) both work.
* `Trajectory.joint_indices`, the joints the message named (the bridge's settle check uses
  it), is kept; it defaults to () so a Trajectory can be built from three arrays.
* Segment retiming is the twin's vectorised form (the same durations and messages as the
  bridge's loop). A trajectory that names no joints is accepted as a wait (the loop raised
  a bare ValueError from a maximum over no joints).
* `paper8` rounds value / 4 half up, as the bridge's encoder does (the twin rounded half to
  even: a goal of 650 units reached the twin's servos as 648 and the robot's as 652).
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple
from typing import Optional
from typing import Sequence

import numpy as np

from betty_description import envelope

POLICIES = ('reject', 'clamp')
PROTOCOLS = ('paper8', 'full10')
SPEED_SLACK = 1.01        # a segment may be 1 % over max speed (rounding of times and angles)
MIN_SPEED_RAD_S = 1e-6    # the slowest Moving Speed asked for (it encodes as one unit)
POSITION_MAX = 1023       # Goal Position and Moving Speed register range
SPEED_MAX = 1023
PAPER8_BYTE_MAX = 0xFE    # 0xFF only ever starts a frame
LOAD_CW_BIT = 1 << 10     # Present Load bit 10: direction CW
LOAD_MAGNITUDE_MASK = 0x3FF
COLLISION = 'COLLISION'    # the word that starts a refusal by the safety envelope
SYNC_WRITE_BYTES = {'paper8': 14, 'full10': 45}   # frame length per protocol, FF and CK included


class InvalidCommand(ValueError):
    """A command that breaks a rule; `problems` lists each one, naming joint and value."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        super().__init__('; '.join(self.problems))


class Checked(NamedTuple):
    """What a check produced: the command to apply and the fixes made under `clamp`."""
    value: object
    fixes: list


def check_policy(on_invalid: str) -> None:
    """ValueError unless `on_invalid` is one of POLICIES."""
    if on_invalid not in POLICIES:
        raise ValueError(f'on_invalid must be one of {POLICIES}, got {on_invalid!r}')


def check_protocol(protocol: str) -> None:
    """ValueError unless `protocol` is one of PROTOCOLS."""
    if protocol not in PROTOCOLS:
        raise ValueError(f'protocol must be one of {PROTOCOLS}, got {protocol!r}')


def _fmt(x: float) -> str:
    return f'{x:.4g}'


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
        elif q[k] < lo or q[k] > hi:
            side = f'below min {_fmt(lo)}' if q[k] < lo else f'above max {_fmt(hi)}'
            msg = f'joint {name}: position {_fmt(q[k])} rad{where} {side} rad'
            if clamp:
                q[k] = min(max(q[k], lo), hi)
                fixes.append(f'{msg}, clamped to {_fmt(q[k])}')
            else:
                problems.append(msg)
    return q


# -- checking -------------------------------------------------------------------------------
def _check_envelope(model, q_samples, clearance_m: float, where) -> None:
    """InvalidCommand naming where and what, if the samples leave the safety envelope
    (betty_description.envelope) under either policy: a collision has no nearest valid
    value. where(sample index) -> text."""
    hit = envelope.first_hit(model, q_samples, clearance_m, leave_unsafe_start=True)
    if hit is not None:
        raise InvalidCommand([f'{COLLISION} {where(hit.sample)}: {hit.describe(clearance_m)}'])


def check_joint_command(model, names, positions, velocities, held_q, on_invalid: str = 'reject',
                        default_speed_rad_s: float = 1.0,
                        clearance_m: float = envelope.DEFAULT_CLEARANCE_M) -> Checked:
    """A direct command (sensor_msgs/JointState fields) -> Checked(((10,) q, speed), fixes).

    Joints not named keep `held_q`. The speed [rad/s] is the largest |velocity| given
    (non-zero), else `default_speed_rad_s`; a velocity above the joint's max speed is too
    fast. InvalidCommand if refused.
    """
    check_policy(on_invalid)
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
    speed = speed if speed > 0 else float(default_speed_rad_s)
    path = envelope.move_samples(held_q, full, speed)
    _check_envelope(model, path, clearance_m, lambda k: (
        'at the commanded pose' if k == len(path) - 1
        else f'{100.0 * k / max(len(path) - 1, 1):.0f} % of the way to the commanded pose'))
    return Checked((full, speed), fixes)


@dataclasses.dataclass
class Trajectory:
    """A checked trajectory over all ten joints, time 0 = its start.

    times_s (k,) strictly increasing from 0; q_rad (k, 10) (joints the message did not name
    hold their start value); qd_rad_s (k, 10) or None: cubic Hermite with velocities,
    linear interpolation without; joint_indices: the joints the message named.
    """
    times_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: Optional[np.ndarray]
    joint_indices: tuple = ()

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

    def samples(self, times_s):
        """`sample` at each of times_s (m,) -> (m, 10) positions, (m, 10) velocities, in one
        pass (the same curve as `sample`, to rounding: its polynomial per segment)."""
        ts = np.asarray(times_s, dtype=float).reshape(-1)
        t = self.times_s
        if len(t) == 1:
            n = self.q_rad.shape[1]
            return np.repeat(self.q_rad[:1], len(ts), axis=0), np.zeros((len(ts), n))
        coef = self.__dict__.get('_coef')
        if coef is None:
            coef = self.__dict__['_coef'] = _segment_polynomials(t, self.q_rad, self.qd_rad_s)
        held = np.clip(ts, t[0], t[-1])
        k = np.clip(np.searchsorted(t, held, side='right') - 1, 0, len(t) - 2)
        h = (t[k + 1] - t[k])[:, None]
        s = (held[:, None] - t[k][:, None]) / h
        c = coef[:, k]                               # (4, m, 10): q = c0 + c1 s + c2 s^2 + c3 s^3
        q = c[0] + s * (c[1] + s * (c[2] + s * c[3]))
        dq = (c[1] + s * (2.0 * c[2] + s * (3.0 * c[3]))) / h
        dq[(ts <= t[0]) | (ts >= t[-1])] = 0.0
        return q, dq


def _segment_polynomials(t, q, qd) -> np.ndarray:
    """(4, k-1, n) coefficients of each segment's position in s = (t - t_k) / h_k: the cubic
    Hermite of `Trajectory.sample` (linear without velocities)."""
    h = np.diff(t)[:, None]
    q0, q1 = q[:-1], q[1:]
    if qd is None:
        zero = np.zeros_like(q0)
        return np.stack([q0, q1 - q0, zero, zero])
    v0, v1 = qd[:-1] * h, qd[1:] * h
    return np.stack([q0, v0, 3 * (q1 - q0) - 2 * v0 - v1, 2 * (q0 - q1) + v0 + v1])


def _structure(names, times, rows, vel_rows, problems: list) -> None:
    """The problems no policy can fix: sizes and times."""
    k = times.size
    if k == 0:
        problems.append('no points')
    if len(rows) != k:
        problems.append(f'{k} times but {len(rows)} position rows')
    for i, row in enumerate(rows):
        if len(row) != len(names):
            problems.append(f'point {i}: {len(row)} positions for {len(names)} joints')
    for i, row in enumerate(vel_rows or ()):
        if len(row) != len(names):
            problems.append(f'point {i}: {len(row)} velocities for {len(names)} joints '
                            '(give none or one per joint at every point)')
    for i, t in enumerate(times):
        if not math.isfinite(t) or t < 0:
            problems.append(f'point {i}: time_from_start {t!r} s must be finite and >= 0')
        elif i and t <= times[i - 1]:
            problems.append(f'point {i}: time_from_start {_fmt(t)} s does not increase '
                            f'(point {i - 1} at {_fmt(times[i - 1])} s)')


def _check_velocities(names, vel_rows, vmax, problems: list, fixes: list,
                      clamp: bool) -> np.ndarray:
    qd = np.array(vel_rows, dtype=float)
    for i, j in zip(*np.nonzero(~np.isfinite(qd))):
        problems.append(f'joint {names[j]}: velocity {qd[i, j]!r} at point {i} is not finite')
    over = np.abs(np.nan_to_num(qd)) > vmax * SPEED_SLACK
    for i, j in zip(*np.nonzero(over)):
        msg = (f'joint {names[j]}: velocity {_fmt(qd[i, j])} rad/s at point {i} '
               f'above its max speed {_fmt(vmax[j])} rad/s')
        if clamp:
            qd[i, j] = math.copysign(vmax[j], qd[i, j])
            fixes.append(f'{msg}, capped')
        else:
            problems.append(msg)
    return qd


def _retime(names, all_t, all_q, vmax, problems: list, fixes: list, clamp: bool):
    """Segment durations within the max speeds -> (new times, retimed?)."""
    dt = np.diff(all_t)
    dq = np.abs(np.diff(all_q, axis=0))
    need = np.max(dq / vmax, axis=1) if len(names) else np.zeros_like(dt)
    slow = need > dt * SPEED_SLACK
    for s in np.nonzero(slow)[0]:
        j = int(np.argmax(dq[s] / vmax))
        speed = f'{_fmt(dq[s, j] / dt[s])} rad/s' if dt[s] > 0 else 'a jump'
        msg = (f'joint {names[j]}: {speed} needed to reach point {s} '
               f'(max speed {_fmt(vmax[j])} rad/s)')
        if clamp:
            fixes.append(f'{msg}, segment slowed from {_fmt(dt[s])} s to {_fmt(need[s])} s')
        else:
            problems.append(msg)
    dt = np.where(slow, need, dt)
    return np.concatenate([[all_t[0]], all_t[0] + np.cumsum(dt)]), bool(slow.any())


def check_trajectory(model, names, times_s, positions, velocities, start_q,
                     on_invalid: str = 'reject', jump_tolerance_rad: float = 0.02,
                     clearance_m: float = envelope.DEFAULT_CLEARANCE_M) -> Checked:
    """A JointTrajectory's fields -> Checked(Trajectory, fixes); InvalidCommand if refused.

    names (n,); times_s (k,) time_from_start of each point [s]; positions (k, n) [rad];
    velocities (k, n), or None / empty rows for linear interpolation. start_q (10,) is
    where the goals stand now: the trajectory starts there at time 0 and reaches point 0 at
    times_s[0] (a point 0 at time 0 may lie at most `jump_tolerance_rad` away from
    start_q). Every segment is checked against the joints' max speeds, and the motion,
    densely sampled, against the safety envelope with `clearance_m` (envelope.first_hit).
    """
    check_policy(on_invalid)
    clamp = on_invalid == 'clamp'
    problems, fixes = [], []
    names = list(names)
    idx = _joint_indices(model, names, problems)
    times = np.asarray(times_s, dtype=float).reshape(-1)
    rows = [list(p) for p in positions]
    vel_rows = None if velocities is None else [list(v) for v in velocities]
    if vel_rows is not None and all(len(v) == 0 for v in vel_rows):
        vel_rows = None
    _structure(names, times, rows, vel_rows, problems)
    if problems:
        raise InvalidCommand(problems)

    q_named = np.array([_limit_positions(model, idx, row, f' at point {i}', problems, fixes,
                                         clamp) for i, row in enumerate(rows)])
    vmax = model.max_speeds_rad_s()[idx]
    qd_named = None
    if vel_rows is not None:
        qd_named = _check_velocities(names, vel_rows, vmax, problems, fixes, clamp)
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
            all_t, all_q, all_qd = times, q_named, qd_named
        else:
            j = int(np.argmax(jump))
            msg = (f'joint {names[j]}: point 0 at time 0 lies {_fmt(jump[j])} rad from the '
                   f'current goal {_fmt(start[j])} rad (a jump; give point 0 time to get '
                   'there)')
            if not clamp:
                raise InvalidCommand([msg])
            # the segment check below stretches the zero-length first segment

    new_t, retimed = _retime(names, all_t, all_q, vmax, problems, fixes, clamp)
    if problems:
        raise InvalidCommand(problems)
    if retimed and all_qd is not None:
        all_qd = None      # the given velocities belong to the old timing: go linear
        fixes.append('velocities dropped after retiming; interpolating linearly')

    full_q = np.tile(np.asarray(start_q, dtype=float), (len(new_t), 1))
    full_q[:, idx] = all_q
    full_qd = None
    if all_qd is not None:
        full_qd = np.zeros_like(full_q)
        full_qd[:, idx] = all_qd
    sample_t, sample_q = envelope.trajectory_samples(new_t, full_q, full_qd)
    offset = 0 if len(new_t) == len(times) else 1       # the start counts as no point

    def where(k):
        point = int(np.searchsorted(new_t, sample_t[k], side='left')) - offset
        return (f'at t = {_fmt(sample_t[k])} s (near point {max(point, 0)}, '
                f'{_joint_text(model, sample_q[k])})')
    _check_envelope(model, sample_q, clearance_m, where)
    return Checked(Trajectory(new_t, full_q, full_qd, tuple(idx)), fixes)


def _joint_text(model, q) -> str:
    """The right and left arm's joints of a (10,) pose, as text [rad]."""
    names = model.joint_names
    arms = [n for arm in ('right', 'left') for n in model.arm_joint_names(arm)]
    return ', '.join(f'{n} {q[names.index(n)]:.3f}' for n in arms)


# -- Moving Speed ---------------------------------------------------------------------------
def moving_speed_rad_s(speed_rad_s: float, fixed_rad_s: float, cap_rad_s: float) -> float:
    """The one Moving Speed of a frame [rad/s]: `fixed_rad_s` if > 0, else `speed_rad_s`;
    at least MIN_SPEED_RAD_S, at most `cap_rad_s` (the slowest servo's max speed)."""
    v = fixed_rad_s if fixed_rad_s > 0 else speed_rad_s
    return float(min(max(v, MIN_SPEED_RAD_S), cap_rad_s))


def trajectory_speed_rad_s(qd_rad_s, speed_margin: float, min_speed_rad_s: float,
                           fixed_rad_s: float, cap_rad_s: float) -> float:
    """The Moving Speed while a trajectory runs [rad/s]: the fastest |joint velocity| of
    the sample x `speed_margin`, at least `min_speed_rad_s` (see moving_speed_rad_s)."""
    need = float(np.max(np.abs(qd_rad_s))) * speed_margin
    return moving_speed_rad_s(max(need, min_speed_rad_s), fixed_rad_s, cap_rad_s)


def joint_speeds_rad_s(qd_rad_s, speed_margin: float, min_speed_rad_s: float,
                       fixed_rad_s: float, caps_rad_s) -> np.ndarray:
    """(n,) sampled joint velocities [rad/s] -> (n,) Moving Speed of each joint [rad/s]:
    its own |velocity| x `speed_margin`, at least `min_speed_rad_s`; `fixed_rad_s` if > 0;
    always within [MIN_SPEED_RAD_S, its cap] (caps_rad_s (n,): each joint's max speed)."""
    need = np.maximum(np.abs(np.asarray(qd_rad_s, dtype=float)) * speed_margin,
                      min_speed_rad_s)
    if fixed_rad_s > 0:
        need = np.full(need.shape, float(fixed_rad_s))
    return np.minimum(np.maximum(need, MIN_SPEED_RAD_S), np.asarray(caps_rad_s, dtype=float))


def command_speeds_rad_s(velocities, speed_rad_s: float, fixed_rad_s: float,
                         caps_rad_s) -> np.ndarray:
    """The Moving Speed of each joint of a direct command [rad/s], in the command's order.

    velocities: the command's (checked) velocities, one per joint, or empty; speed_rad_s:
    the command's one speed (check_joint_command: its largest |velocity|, else the default).
    A joint with a velocity != 0 gets |velocity|, the others `speed_rad_s`; `fixed_rad_s`
    if > 0; within [MIN_SPEED_RAD_S, its cap] (caps_rad_s: each named joint's max speed).
    """
    caps = np.asarray(caps_rad_s, dtype=float)
    v = np.abs(np.asarray(velocities, dtype=float)) if len(velocities) else np.zeros(caps.shape)
    own = np.where(v > 0, v, float(speed_rad_s))
    if fixed_rad_s > 0:
        own = np.full(caps.shape, float(fixed_rad_s))
    return np.minimum(np.maximum(own, MIN_SPEED_RAD_S), caps)


# -- quantisation ---------------------------------------------------------------------------
def _half_up(x):
    """Round half up, as the bridge's encoder (and C's (x + 2) / 4) do."""
    return np.floor(np.asarray(x, dtype=float) + 0.5)


def link_positions(position, protocol: str) -> np.ndarray:
    """Dynamixel goal positions (float, any shape) -> what the servos get through `protocol`.

    Rounded to whole units and clipped to 0..1023; `paper8` then carries position / 4
    rounded half up, the byte clamped to 0..0xFE, times 4 (0..1016 in steps of 4).
    """
    check_protocol(protocol)
    pos = np.clip(np.rint(np.asarray(position, dtype=float)), 0, POSITION_MAX)
    if protocol == 'paper8':
        pos = np.clip(_half_up(pos / 4.0), 0, PAPER8_BYTE_MAX) * 4
    return pos


def link_speed(speed_rad_s: float, speed_unit_rad_s: float, protocol: str) -> int:
    """A Moving Speed [rad/s] -> the register value the servos get through `protocol`.

    Rounded up to whole units (1..1023; a speed <= 0 is 0 = no limit); `paper8` carries
    speed / 4 rounded half up (0..0xFE, never 0 for a speed > 0), times 4.
    """
    check_protocol(protocol)
    v = float(speed_rad_s)
    if v <= 0:
        return 0
    speed = int(min(max(math.ceil(v / speed_unit_rad_s - 1e-9), 1), SPEED_MAX))
    if protocol == 'paper8':
        speed = 4 * max(int(min(_half_up(speed / 4.0), PAPER8_BYTE_MAX)), 1)
    return speed


def link_speeds(speeds_rad_s, speed_unit_rad_s: float, protocol: str) -> np.ndarray:
    """`link_speed` of each of speeds_rad_s (n,) -> (n,) int register values."""
    check_protocol(protocol)
    v = np.asarray(speeds_rad_s, dtype=float)
    speed = np.clip(np.ceil(v / speed_unit_rad_s - 1e-9), 1, SPEED_MAX)
    if protocol == 'paper8':
        speed = 4 * np.maximum(np.minimum(_half_up(speed / 4.0), PAPER8_BYTE_MAX), 1)
    return np.where(v > 0, speed, 0).astype(int)


def frame_bytes(protocol: str) -> int:
    """Length of one SYNC_WRITE frame of `protocol` [bytes], header and checksum included."""
    check_protocol(protocol)
    return SYNC_WRITE_BYTES[protocol]


class Encoder:
    """SI <-> Dynamixel units for one robot (servo-ID order, arrays precomputed).

    The one conversion of both ends: the bridge builds its frames with `goal_positions` and
    `speed_units` and reads the torque reports with `positions_to_rad` and `effort_nm`; the
    twin applies what `quantise` says the servos get. Effort sign: Present Load bits 0-9 are
    the magnitude (load_unit_fraction of the stall torque per unit), bit 10 the direction,
    1 = CW; a position rises when the horn turns CCW, so in servo units the load is
    -magnitude with bit 10 set, and the joint's `direction` carries that to the joint:
    effort_nm = direction * (-1 if bit 10 else +1) * magnitude * load_unit_fraction * stall,
    positive toward increasing joint angle (the sensor_msgs/JointState convention).
    """

    def __init__(self, model):
        js = model.joints
        self.joint_names = list(model.joint_names)
        self.direction = np.array([j.direction for j in js], dtype=float)
        self.offset_rad = np.array([j.zero_offset_rad for j in js])
        self.unit_rad = model.dynamixel.position_unit_rad
        self.center = model.dynamixel.center
        self.speed_unit_rad_s = model.dynamixel.speed_unit_rad_s
        self.load_unit_nm = model.dynamixel.load_unit_fraction * model.stall_torques_nm()
        lim = model.limits_rad()
        self.lo, self.hi = lim[:, 0].copy(), lim[:, 1].copy()

    def _units(self, q_rad) -> np.ndarray:
        """(..., 10) angles [rad] -> (..., 10) positions [units], unrounded, unclamped."""
        return self.center + self.direction * (q_rad - self.offset_rad) / self.unit_rad

    def positions_to_rad(self, positions) -> np.ndarray:
        """(..., 10) servo positions [units] -> (..., 10) joint angles [rad]."""
        p = np.asarray(positions, dtype=float)
        return self.offset_rad + self.direction * (p - self.center) * self.unit_rad

    def goal_positions(self, q_rad) -> np.ndarray:
        """(10,) joint angles [rad] -> (10,) int Goal Positions 0..1023 (full resolution).

        Each angle is clamped to its joint limits, converted, rounded to nearest and clipped
        to the register range. ValueError for a wrong shape or a non-finite angle (naming
        the joint).
        """
        q = np.asarray(q_rad, dtype=float)
        if q.shape != self.lo.shape:
            raise ValueError(f'expected {self.lo.size} joint angles, got shape {q.shape}')
        bad = ~np.isfinite(q)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f'joint {self.joint_names[i]}: angle must be finite, got {q[i]!r}')
        q = np.minimum(np.maximum(q, self.lo), self.hi)
        return link_positions(self._units(q), 'full10').astype(int)

    def speed_units(self, speed_rad_s) -> int:
        """A requested speed [rad/s] -> Moving Speed register 1..1023 (rounded up).

        Never 0, which a Dynamixel reads as "no limit": the slowest is one unit.
        """
        v = float(speed_rad_s)
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f'speed must be finite and >= 0 rad/s, got {speed_rad_s!r}')
        return max(link_speed(v, self.speed_unit_rad_s, 'full10'), 1)

    def speeds_units(self, speeds_rad_s) -> np.ndarray:
        """(10,) speeds [rad/s] -> (10,) int Moving Speed registers (see speed_units)."""
        return np.array([self.speed_units(v) for v in np.asarray(speeds_rad_s, dtype=float)])

    def speed_rad_s(self, units: int) -> float:
        """Moving Speed register -> speed [rad/s] (0 = no limit, returned as inf)."""
        return math.inf if units == 0 else units * self.speed_unit_rad_s

    def effort_nm(self, loads) -> np.ndarray:
        """(..., 10) raw Present Load registers -> (..., 10) joint efforts [N*m]."""
        raw = np.asarray(loads, dtype=np.int64)
        magnitude = (raw & LOAD_MAGNITUDE_MASK).astype(float)
        servo_sign = np.where(raw & LOAD_CW_BIT, -1.0, 1.0)
        return self.direction * servo_sign * magnitude * self.load_unit_nm

    def loads(self, effort_nm) -> np.ndarray:
        """Inverse of `effort_nm` (rounded, saturated): for tests and tools."""
        servo = self.direction * np.asarray(effort_nm, dtype=float) / self.load_unit_nm
        magnitude = np.clip(np.rint(np.abs(servo)), 0, LOAD_MAGNITUDE_MASK).astype(int)
        return np.where(servo < 0, magnitude | LOAD_CW_BIT, magnitude)

    def quantise(self, protocol: str, q_goal_rad, speed_rad_s):
        """Goals [rad] and speeds [rad/s] as the servos receive them through `protocol`.

        speed_rad_s: one speed, or (10,), one per servo (`full10` carries each; for `paper8`
        pass the frame's one speed, e.g. GoalStream.frame_speeds_rad_s()). Returns ((10,)
        goal [rad], Moving Speed [rad/s] (inf = register 0 = no limit), (10,) goal positions
        [units], Moving Speed [units]); the speeds as scalars or (10,) arrays, as given. A
        speed <= 0 is register 0.
        """
        q = np.minimum(np.maximum(np.asarray(q_goal_rad, dtype=float), self.lo), self.hi)
        pos = link_positions(self._units(q), protocol)
        # the firmware clamps goals to the compiled-in joint limits
        q_applied = np.minimum(np.maximum(self.positions_to_rad(pos), self.lo), self.hi)
        if np.ndim(speed_rad_s) == 0:
            speed = link_speed(speed_rad_s, self.speed_unit_rad_s, protocol)
            return q_applied, self.speed_rad_s(speed), pos.astype(int), speed
        units = link_speeds(speed_rad_s, self.speed_unit_rad_s, protocol)
        speeds = np.where(units == 0, math.inf, units * self.speed_unit_rad_s)
        return q_applied, speeds, pos.astype(int), units


def quantise(model, protocol: str, q_goal_rad, speed_rad_s: float):
    """`Encoder(model).quantise(...)`: see there."""
    return Encoder(model).quantise(protocol, q_goal_rad, speed_rad_s)
