"""Node plumbing shared by the betty_kinematics nodes: running one as its own process, as
`ros2 run` does (one start-up, one clean exit), validating parameters on set, reading the
arm's pose from /joint_states, and building their /diagnostics and trajectory messages.

Jazzy's rclpy.init() is not a context manager, so init and shutdown are explicit.
"""
import signal

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint


def parameter_guard(check):
    """An on-set-parameters callback refusing the first value `check(name, value)` objects
    to (check returns an error text, or '' / None if the value is fine)."""
    def on_set(params):
        for p in params:
            error = check(p.name, p.value)
            if error:
                return SetParametersResult(successful=False, reason=error)
        return SetParametersResult(successful=True)
    return on_set


def joint_positions(msg, names):
    """(len(names),) positions [rad] of `names` from a JointState, or None if the message
    lacks one of them, is malformed or holds a non-finite value."""
    index = {n: i for i, n in enumerate(msg.name)}
    if not all(n in index for n in names) or len(msg.position) != len(msg.name):
        return None
    q = np.array([msg.position[index[n]] for n in names], dtype=float)
    return q if np.isfinite(q).all() else None


def diagnostic_array(node, level, name, hardware_id, message, values) -> DiagnosticArray:
    """One DiagnosticStatus, stamped with node's clock; values: {key: value} (str())."""
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.status = [DiagnosticStatus(
        level=level, name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
    return arr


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


def run(node_class, args=None) -> None:
    """Spin node_class() until Ctrl-C or an external shutdown; exit cleanly (code 0)."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # a second SIGINT (Ctrl-C twice, or a supervisor that signals again) must not
        # interrupt the clean-up and turn a clean exit into a traceback
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
