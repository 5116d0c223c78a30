"""Joint messages <-> numpy: JointState positions by name, JointTrajectory from arrays."""
from builtin_interfaces.msg import Duration
import numpy as np
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint


def joint_positions(msg, names):
    """(len(names),) positions [rad] of `names` from a JointState, or None if the message
    lacks one of them, is malformed or holds a non-finite value."""
    index = {n: i for i, n in enumerate(msg.name)}
    if not all(n in index for n in names) or len(msg.position) != len(msg.name):
        return None
    q = np.array([msg.position[index[n]] for n in names], dtype=float)
    return q if np.isfinite(q).all() else None


def trajectory_msg(joint_names, t_s, q_rad, qd_rad_s=None) -> JointTrajectory:
    """(K,) times from start [s], (K, N) positions [rad] and optionally velocities [rad/s]
    -> JointTrajectory in frame torso, header stamp 0 (start on receipt)."""
    msg = JointTrajectory()
    msg.header.frame_id = 'torso'
    msg.joint_names = list(joint_names)
    ns = np.round(np.asarray(t_s) * 1e9).astype(np.int64)
    positions = np.asarray(q_rad, float).tolist()
    velocities = None if qd_rad_s is None else np.asarray(qd_rad_s, float).tolist()
    points = []
    for k in range(len(ns)):
        sec, nanosec = divmod(int(ns[k]), 1_000_000_000)
        point = JointTrajectoryPoint(positions=positions[k],
                                     time_from_start=Duration(sec=sec, nanosec=nanosec))
        if velocities is not None:
            point.velocities = velocities[k]
        points.append(point)
    msg.points = points
    return msg


def path_pose_count(raw: bytes):
    """The number of poses of a serialized nav_msgs/Path (CDR), read without deserializing
    it (a 100 000-pose path takes seconds to turn into Python objects); None if `raw` is
    not a plausible Path (the caller then deserializes and lets that fail)."""
    if len(raw) < 16 or raw[1] not in (0, 1):       # encapsulation: CDR big / little endian
        return None
    order = 'little' if raw[1] == 1 else 'big'
    body = raw[4:]                                   # stamp (8 bytes), then frame_id
    length = int.from_bytes(body[8:12], order)
    offset = 12 + length
    offset += (-offset) % 4                          # the sequence length is 4-aligned
    if offset + 4 > len(body):
        return None
    return int.from_bytes(body[offset:offset + 4], order)
