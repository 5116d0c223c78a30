"""Serialized ROS 2 messages (CDR) <-> numpy for the two large messages of the drawing graph:
nav_msgs/Path (the drawing path, ~800 poses) and trajectory_msgs/JointTrajectory (~3000
points). rclpy turns every pose or point into Python objects, which costs tens of ms each
way; these functions write and read the bytes directly. Pure: numpy and struct only.

    raw = path_cdr(points_m, stamp=(sec, nanosec), frame_id='torso')   # publisher.publish(raw)
    stamp, frame_id, points_m = path_from_cdr(raw)                    # raw=True subscription
    raw = trajectory_cdr(joint_names, t_s, q_rad, qd_rad_s)
    names, t_s, q_rad, qd_rad_s = trajectory_from_cdr(raw)

The encoding is what rmw_fastrtps writes (XCDR1, little endian): a 4-byte encapsulation
header (00 01 00 00), then every value aligned to its size (at most 8) counted from the end
of that header; a sequence is a uint32 count followed by its elements; a string is a uint32
length including the NUL, its bytes, a NUL; an empty sequence of doubles is not aligned.
Padding is written as zeros. A decoder returns None for bytes it does not read (big endian,
truncated, implausible counts): the caller then falls back to rclpy's deserializer, which
names the fault.
"""
from __future__ import annotations

import struct

import numpy as np

_HEADER = b'\x00\x01\x00\x00'          # CDR, little endian
_U32 = struct.Struct('<I')
_I32U32 = struct.Struct('<iI')


def _pad(pos: int, size: int) -> int:
    return (-pos) % size


class _Writer:
    """Appends CDR values; pos counts from the end of the encapsulation header."""

    def __init__(self):
        self.parts = [_HEADER]
        self.pos = 0

    def raw(self, data: bytes):
        self.parts.append(data)
        self.pos += len(data)

    def align(self, size: int):
        pad = _pad(self.pos, size)
        if pad:
            self.raw(b'\x00' * pad)

    def u32(self, value: int):
        self.align(4)
        self.raw(_U32.pack(value))

    def stamp(self, sec: int, nanosec: int):
        self.align(4)
        self.raw(_I32U32.pack(sec, nanosec))

    def string(self, text: str):
        data = text.encode() + b'\x00'
        self.u32(len(data))
        self.raw(data)

    def records(self, templates, fields):
        """Append K records. templates[phase]: (bytes, {name: offset}) of one record that
        starts at pos % 8 == 4 * phase (every record starts 4-aligned); fields: [(name,
        (K, width) uint8 values)], each written over the template at the field's offset."""
        count = fields[0][1].shape[0]
        lengths = [len(t[0]) for t in templates]
        starts, phases = _record_starts(self.pos, lengths, count)
        pos = int(starts[-1]) + lengths[int(phases[-1])]
        buf = np.zeros(pos - self.pos, dtype=np.uint8)
        rel = starts - self.pos
        for phase, (template, offsets) in enumerate(templates):
            mine = rel[phases == phase]
            if mine.size == 0:
                continue
            size = len(template)
            buf[mine[:, None] + np.arange(size)] = np.frombuffer(template, np.uint8)
            for name, values in fields:
                if values.shape[1]:
                    buf[(mine + offsets[name])[:, None] + np.arange(values.shape[1])] = \
                        values[phases == phase]
        self.raw(buf.tobytes())

    def bytes(self) -> bytes:
        return b''.join(self.parts)


def _as_bytes(values, dtype) -> np.ndarray:
    """(K, n) values -> (K, n * itemsize) uint8, little endian."""
    a = np.ascontiguousarray(values, dtype=dtype)
    return a.view(np.uint8).reshape(a.shape[0], a.shape[1] * a.itemsize)


def _template(phase: int, build) -> tuple:
    """One record laid out from pos % 8 == 4 * phase by build(writer) -> (bytes, offsets)."""
    w = _Writer()
    w.parts, w.pos = [], 4 * phase
    offsets = build(w)
    return b''.join(w.parts), {k: v - 4 * phase for k, v in offsets.items()}


def _doubles(w: _Writer, n: int) -> int:
    """A sequence of n doubles (zeros): its count, then -> offset of the first double."""
    w.u32(n)
    if n:
        w.align(8)
    at = w.pos
    w.raw(b'\x00' * (8 * n))
    return at


def path_cdr(points_m, stamp=(0, 0), frame_id: str = 'torso') -> bytes:
    """(N, 3) positions [m] -> serialized nav_msgs/Path: header (stamp, frame_id), and one
    PoseStamped per point with the same header and the identity orientation."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    sec, nanosec = int(stamp[0]), int(stamp[1])
    w = _Writer()
    w.stamp(sec, nanosec)
    w.string(frame_id)
    w.u32(pts.shape[0])
    if pts.shape[0] == 0:
        return w.bytes()

    def pose(t):
        t.stamp(sec, nanosec)
        t.string(frame_id)
        t.align(8)
        at = t.pos
        t.raw(struct.pack('<7d', 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        return {'position': at}

    w.records([_template(p, pose) for p in (0, 1)], [('position', _as_bytes(pts, '<f8'))])
    return w.bytes()


def _point_templates(n_q: int, n_v: int) -> list:
    """The two layouts (start pos % 8 = 0, 4) of a JointTrajectoryPoint with n_q positions,
    n_v velocities and no accelerations or effort."""
    def point(t):
        offsets = {'n_positions': t.pos}
        offsets['positions'] = _doubles(t, n_q)
        offsets['n_velocities'] = t.pos
        offsets['velocities'] = _doubles(t, n_v)
        offsets['n_accelerations'] = t.pos
        t.u32(0)
        offsets['n_effort'] = t.pos
        t.u32(0)
        offsets['time'] = t.pos
        t.raw(b'\x00' * 8)
        return offsets

    return [_template(p, point) for p in (0, 1)]


def _record_starts(pos: int, lengths, count: int) -> tuple:
    """Starts and phases of `count` records laid one after the other from `pos`, the record
    of phase p (start pos % 8 == 4 p) being lengths[p] long -> ((K,) starts, (K,) phases)."""
    starts = np.empty(count, dtype=np.int64)
    phases = np.empty(count, dtype=np.int64)
    first = (pos % 8) // 4
    if lengths[first] % 8 == 0:                 # every record in the phase of the first
        phases[:] = first
        starts[:] = pos + lengths[first] * np.arange(count)
    elif lengths[1 - first] % 8 == 0:           # one record to switch, then the other's
        phases[0], starts[0] = first, pos
        phases[1:] = 1 - first
        starts[1:] = pos + lengths[first] + lengths[1 - first] * np.arange(count - 1)
    else:                                       # both shift by 4: they alternate
        pair = lengths[0] + lengths[1]
        k = np.arange(count)
        phases[:] = (first + k) % 2
        starts[:] = pos + (k // 2) * pair + np.where(k % 2 == 1, lengths[first], 0)
    return starts, phases


def trajectory_cdr(joint_names, t_s, q_rad, qd_rad_s=None, frame_id: str = 'torso',
                   stamp=(0, 0)) -> bytes:
    """(K,) times from start [s], (K, N) positions [rad], optional (K, N) velocities ->
    serialized trajectory_msgs/JointTrajectory (times rounded to whole nanoseconds)."""
    q = np.asarray(q_rad, dtype=float)
    ns = np.round(np.asarray(t_s, dtype=float).reshape(-1) * 1e9).astype(np.int64)
    if q.ndim != 2 or ns.shape[0] != q.shape[0]:
        raise ValueError(f'{ns.shape[0]} times for positions of shape {q.shape}: need (K,) '
                         'times and (K, N) positions')
    qd = (np.zeros((q.shape[0], 0)) if qd_rad_s is None
          else np.asarray(qd_rad_s, dtype=float).reshape(q.shape))
    w = _Writer()
    w.stamp(int(stamp[0]), int(stamp[1]))
    w.string(frame_id)
    w.u32(len(joint_names))
    for name in joint_names:
        w.string(name)
    w.u32(q.shape[0])
    if q.shape[0] == 0:
        return w.bytes()

    sec, nanosec = np.divmod(ns, 1_000_000_000)
    time = np.empty(q.shape[0], dtype=[('sec', '<i4'), ('nanosec', '<u4')])
    time['sec'], time['nanosec'] = sec, nanosec
    w.records(_point_templates(q.shape[1], qd.shape[1]),
              [('positions', _as_bytes(q, '<f8')), ('velocities', _as_bytes(qd, '<f8')),
               ('time', time.view(np.uint8).reshape(q.shape[0], 8))])
    return w.bytes()


class _Reader:
    """Reads CDR values from a little-endian buffer; raises IndexError past its end."""

    def __init__(self, raw):
        if len(raw) < 4 or raw[0] != 0 or raw[1] != 1:
            raise IndexError('not little-endian CDR')
        self.raw = memoryview(raw)[4:]
        self.pos = 0

    def take(self, size: int, align: int = 1) -> memoryview:
        self.pos += _pad(self.pos, align)
        end = self.pos + size
        if end > len(self.raw):
            raise IndexError('truncated')
        out = self.raw[self.pos:end]
        self.pos = end
        return out

    def u32(self) -> int:
        return _U32.unpack(self.take(4, 4))[0]

    def stamp(self) -> tuple:
        return _I32U32.unpack(self.take(8, 4))

    def string(self) -> str:
        n = self.u32()
        data = bytes(self.take(n))
        if n == 0 or data[-1] != 0:
            raise IndexError('bad string')
        return data[:-1].decode()

    def count(self, least_bytes: int) -> int:
        n = self.u32()
        if n * least_bytes > len(self.raw) - self.pos:
            raise IndexError('count beyond the buffer')
        return n

    def doubles_at(self, n: int) -> int:
        """Skip a sequence of n doubles -> the offset of its first double."""
        if n:
            self.take(0, 8)
        at = self.pos
        self.take(8 * n)
        return at


def _uniform_points(r: _Reader, count: int):
    """Fast path of trajectory_from_cdr: every point with the first one's numbers of
    positions and velocities and no accelerations or effort, read at once -> ((K,) t_s,
    (K, N) q, (K, N) qd or None), or None (then the points are walked one by one)."""
    if count == 0 or r.pos + 4 > len(r.raw):
        return None
    body = np.frombuffer(r.raw, dtype=np.uint8)
    n_q = _U32.unpack(r.raw[r.pos:r.pos + 4])[0]
    if n_q > 64:
        return None
    pos = r.pos + 4 + (_pad(r.pos + 4, 8) if n_q else 0) + 8 * n_q
    if pos + 4 > len(r.raw):
        return None
    n_v = _U32.unpack(r.raw[pos:pos + 4])[0]
    if n_v not in (0, n_q):
        return None
    templates = _point_templates(n_q, n_v)
    starts, phases = _record_starts(r.pos, [len(t[0]) for t in templates], count)
    if starts[-1] + len(templates[int(phases[-1])][0]) > len(r.raw):
        return None
    at = {}
    for name in templates[0][1]:
        at[name] = starts + np.where(phases == 0, templates[0][1][name], templates[1][1][name])
    counts = {'n_positions': n_q, 'n_velocities': n_v, 'n_accelerations': 0, 'n_effort': 0}
    for name, want in counts.items():
        got = body[at[name][:, None] + np.arange(4)].view('<u4').reshape(-1)
        if (got != want).any():
            return None
    q = body[at['positions'][:, None] + np.arange(8 * n_q)].view('<f8').reshape(count, n_q)
    qd = (body[at['velocities'][:, None] + np.arange(8 * n_v)].view('<f8').reshape(count, n_v)
          if n_v else None)
    time = body[at['time'][:, None] + np.arange(8)]
    sec = time[:, :4].copy().view('<i4').reshape(-1).astype(np.int64)
    nanosec = time[:, 4:].copy().view('<u4').reshape(-1).astype(np.int64)
    return (sec + 1e-9 * nanosec, q.astype(float),
            None if qd is None else qd.astype(float))


def path_from_cdr(raw):
    """Serialized nav_msgs/Path -> ((sec, nanosec), frame_id, (N, 3) positions [m]), or None
    if the bytes are not a little-endian Path this reader follows."""
    try:
        r = _Reader(raw)
        stamp = r.stamp()
        frame_id = r.string()
        n = r.count(8 + 4 + 56)
        at = np.empty(n, dtype=np.int64)
        for k in range(n):
            r.stamp()
            r.take(r.u32())                # the pose's frame_id
            at[k] = r.doubles_at(7)
    except (IndexError, UnicodeDecodeError, struct.error):
        return None
    body = np.frombuffer(r.raw, dtype=np.uint8)
    points = body[at[:, None] + np.arange(24)].view('<f8').reshape(n, 3).astype(float)
    return stamp, frame_id, points


def trajectory_from_cdr(raw):
    """Serialized trajectory_msgs/JointTrajectory -> (joint names, (K,) times from start
    [s], (K, N) positions, (K, N) velocities or None), or None if the bytes are not a
    little-endian JointTrajectory this reader follows or its points differ in length."""
    try:
        r = _Reader(raw)
        r.stamp()
        r.string()
        names = [r.string() for _ in range(r.count(5))]
        k_points = r.count(4 * 4 + 8)
        fast = _uniform_points(r, k_points)
        if fast is not None:
            return (names,) + fast
        n_q = n_v = None
        at = np.empty((k_points, 3), dtype=np.int64)
        for k in range(k_points):
            nq = r.u32()
            at[k, 0] = r.doubles_at(nq)
            nv = r.u32()
            at[k, 1] = r.doubles_at(nv)
            r.doubles_at(r.u32())              # accelerations
            r.doubles_at(r.u32())              # effort
            r.take(0, 4)
            at[k, 2] = r.pos
            r.take(8)                          # time_from_start
            if n_q is None:
                n_q, n_v = nq, nv
            elif (nq, nv) != (n_q, n_v):
                return None
    except (IndexError, UnicodeDecodeError, struct.error):
        return None
    body = np.frombuffer(r.raw, dtype=np.uint8)
    if n_q is None:                         # no points: one column per joint name
        n_q, n_v = len(names), 0
    q = body[at[:, :1] + np.arange(8 * n_q)].view('<f8').reshape(k_points, n_q).astype(float)
    qd = (body[at[:, 1:2] + np.arange(8 * n_v)].view('<f8').reshape(k_points, n_v)
          .astype(float) if n_v else None)
    time = body[at[:, 2:3] + np.arange(8)]
    sec = time[:, :4].copy().view('<i4').reshape(-1).astype(np.int64)
    nanosec = time[:, 4:].copy().view('<u4').reshape(-1).astype(np.int64)
    return names, sec + 1e-9 * nanosec, q, qd
