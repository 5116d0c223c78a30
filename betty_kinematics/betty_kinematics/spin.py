"""Running a betty_kinematics node as its own process, as `ros2 run` does: one start-up and one
clean exit for every node of the package.

Jazzy's rclpy.init() is not a context manager, so init and shutdown are explicit.
"""
import signal

import rclpy
from rclpy.executors import ExternalShutdownException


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
