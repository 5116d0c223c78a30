"""Shared fixtures of the betty_vision tests: the bundled photos and 640x480 frames of them."""
import cv2
import numpy as np
import pytest
import skimage.data

from betty_vision import data


def frame_640x480(image: np.ndarray, scale: float = 1.0, flip: bool = False) -> np.ndarray:
    """A photo fitted to 480 rows (x scale), centred on a grey 640x480 frame (cut if wider)."""
    h, w = image.shape[:2]
    s = 480.0 / h * scale
    resized = cv2.resize(image, (int(round(w * s)), int(round(h * s))),
                         interpolation=cv2.INTER_AREA)
    if flip:
        resized = resized[:, ::-1]
    out = np.full((480, 640, 3), 128, np.uint8)
    y0, x0 = (480 - resized.shape[0]) // 2, (640 - resized.shape[1]) // 2
    src = resized[max(-y0, 0):max(-y0, 0) + 480, max(-x0, 0):max(-x0, 0) + 640]
    out[max(y0, 0):max(y0, 0) + src.shape[0], max(x0, 0):max(x0, 0) + src.shape[1]] = src
    return out


@pytest.fixture(scope='session')
def astronaut():
    return data.load(data.DEFAULT_FACE)


@pytest.fixture(scope='session')
def hopper():
    return data.load(data.SECOND_FACE)


@pytest.fixture(scope='session')
def coffee():
    return data.load(data.NO_FACE)


@pytest.fixture(scope='session')
def no_face_photos(coffee):
    """Real photos without a human face: a coffee cup, a cat, a rocket launch (skimage)."""
    return {'coffee': coffee, 'chelsea': skimage.data.chelsea()[:, :, ::-1].copy(),
            'rocket': skimage.data.rocket()[:, :, ::-1].copy()}


@pytest.fixture(scope='session')
def make_frame():
    """frame_640x480 as a fixture (test modules cannot import conftest under importlib)."""
    return frame_640x480


# -- ROS rig for the node tests ---------------------------------------------------------------
@pytest.fixture(scope='session')
def ros_context():
    """A private rclpy context for this package's node tests (other packages' tests may
    init the default context; a private one never collides with them)."""
    import rclpy

    from betty_vision import middleware
    middleware.configure_large_images()
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


class Rig:
    """The node under test plus a probe node, spun together by one executor."""

    def __init__(self, context, node):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.node = node
        self.probe = rclpy.create_node(f'probe_{node.get_name()}', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)

    def spin_until(self, condition, timeout_s=5.0) -> bool:
        import time
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return condition()

    def spin_for(self, duration_s):
        self.spin_until(lambda: False, duration_s)

    def close(self):
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def make_rig(ros_context):
    rigs = []

    def make(node_class, **params):
        from rclpy.parameter import Parameter
        node = node_class(context=ros_context,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        rig = Rig(ros_context, node)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()


def run_node_and_interrupt(context, module: str, node_name: str, *ros_args,
                           startup_timeout_s: float = 30.0, second_sigint_s=None):
    """Start `python -m module`, wait until `node_name` is in the ROS graph, SIGINT it
    (and again after second_sigint_s, as a supervisor that signals twice does);
    -> (return code or None if it hung, seconds from SIGINT to exit, output)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    import rclpy
    cmd = [sys.executable, '-m', module]
    if ros_args:
        cmd += ['--ros-args', *ros_args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=dict(os.environ), text=True)
    probe = rclpy.create_node(f'sigint_probe_{node_name}', context=context)
    try:
        deadline = time.monotonic() + startup_timeout_s
        while time.monotonic() < deadline and proc.poll() is None:
            if node_name in probe.get_node_names():
                break
            time.sleep(0.1)
        else:
            proc.kill()
            return proc.wait(), 0.0, f'{node_name} did not come up: ' + proc.communicate()[0]
    finally:
        probe.destroy_node()
    time.sleep(0.5)                    # let it spin a little
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    if second_sigint_s is not None:
        time.sleep(second_sigint_s)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return None, time.monotonic() - t0, out
    return proc.returncode, time.monotonic() - t0, out


@pytest.fixture(scope='session')
def interrupt_node(ros_context):
    def run(module, node_name, *ros_args, second_sigint_s=None):
        return run_node_and_interrupt(ros_context, module, node_name, *ros_args,
                                      second_sigint_s=second_sigint_s)
    return run
