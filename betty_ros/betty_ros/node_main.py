"""The main of every Betty node: one start-up, one clean exit, as `ros2 run` expects.

    def main(args=None):
        node_main.run(MyNode, args)

Jazzy's rclpy.init() is not a context manager, so init and shutdown are explicit in
try/finally. Ctrl-C (KeyboardInterrupt) and an external shutdown are a clean exit (code 0);
a second SIGINT during the clean-up (Ctrl-C twice, or a supervisor that signals again) is
ignored, so it cannot turn a clean exit into a traceback. The signal shuts the context
down at once, also in the middle of a callback: the RCLError that the callback's publish or
the executor's next wait then raises is part of that clean exit (`stopped`).
"""
import signal

import rclpy
from rclpy.executors import ExternalShutdownException


def stopped(context=None) -> bool:
    """Whether rclpy's context (default: the global one) has been shut down: an error
    raised after that is the shutdown's, not the node's."""
    return not rclpy.ok(context=context)


def run(node_class, args=None, before_init=None) -> None:
    """Spin node_class() until Ctrl-C or an external shutdown, then exit cleanly.

    before_init: a callable run before rclpy.init (e.g. setting the middleware profile,
    which Fast DDS reads once, at init).
    """
    if before_init is not None:
        before_init()
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if not stopped():
            raise                   # the node's own failure
        # the context was shut down (Ctrl-C, a supervisor's SIGINT) while a callback ran:
        # its publish, or the executor's next wait, raises RCLError; that is the clean exit
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
