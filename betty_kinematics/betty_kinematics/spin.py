"""Node plumbing shared by the betty_kinematics nodes: running one as its own process, as
`ros2 run` does (one start-up, one clean exit), validating parameters on set, and reading the
arm's pose from /joint_states.

Jazzy's rclpy.init() is not a context manager, so init and shutdown are explicit.
"""
import signal

import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException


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
