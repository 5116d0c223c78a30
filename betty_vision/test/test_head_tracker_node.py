"""head_tracker_node in-process (a face off centre turns the head toward it, a photo with no
face commands nothing, bad frames and parameters are refused) and as a process (exit 0 on
SIGINT)."""

from betty_vision.head_tracker_node import HeadTrackerNode
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState

from betty_ros import diagnostics
from betty_ros import testing
from betty_vision import face
from betty_vision import image_msg


@pytest.fixture(scope='module')
def private_context():
    """A context in a DDS domain of its own: the head commands of these tests must not reach
    a sim_node of another graph on this machine (it would cancel a drawing in progress)."""
    import os

    import rclpy

    from betty_vision import middleware
    middleware.configure_large_images()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=60 + (os.getpid() + 7) % 40)
    yield context
    context.try_shutdown()


def Rig(context, node):
    """The node under test and a probe node, spun by one executor."""
    return testing.Rig(node, context)


@pytest.fixture
def make_rig(private_context):
    rigs = []

    def make(node_class, **params):
        node = node_class(context=private_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        rigs.append(Rig(private_context, node))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


class Probe:
    def __init__(self, rig):
        self.rig = rig
        self.commands, self.diags = [], []
        p = rig.probe
        p.create_subscription(JointState, '/betty/joint_command', self.commands.append, 10)
        p.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 50)
        self.camera_pub = p.create_publisher(Image, '/camera/image_raw',
                                             qos_profile_sensor_data)
        assert rig.spin_until(lambda: self.camera_pub.get_subscription_count() > 0
                              and p.count_publishers('/betty/joint_command') > 0)

    def send(self, bgr, t_s):
        msg = image_msg.fill_message(Image(), bgr, 'bgr8')
        msg.header.stamp = Time(sec=int(t_s), nanosec=int(round((t_s % 1) * 1e9)))
        n = len(self.statuses())
        self.camera_pub.publish(msg)
        assert self.rig.spin_until(lambda: len(self.statuses()) > n)

    def statuses(self, level=None):
        out = [s for d in self.diags for s in d.status if s.name.startswith('head_tracker')]
        return [s for s in out if level is None or s.level == level]


def shifted(frame, dx):
    """The frame moved dx px to the right (grey fill)."""
    out = np.full_like(frame, 128)
    if dx >= 0:
        out[:, dx:] = frame[:, :frame.shape[1] - dx]
    else:
        out[:, :dx] = frame[:, -dx:]
    return out


def test_a_face_right_of_centre_pans_the_head_right(make_rig, astronaut, make_frame):
    rig = make_rig(HeadTrackerNode, gain_per_s=2.0, max_rate_rad_s=1.0)
    probe = Probe(rig)
    frame = shifted(make_frame(astronaut, scale=0.8), 150)
    box = face.largest(face.detect(frame))
    assert box is not None and box[0] + box[2] / 2 > 400         # the test's premise
    for k in range(4):
        probe.send(frame, 10.0 + 0.1 * k)
    assert rig.spin_until(lambda: len(probe.commands) >= 3)
    last = probe.commands[-1]
    assert list(last.name) == ['head_pan', 'head_tilt']
    pans = [c.position[0] for c in probe.commands]
    assert pans[-1] < pans[0] < 0.0                            # to the robot's right
    assert np.all(np.diff(pans) < 0)
    assert list(last.velocity) == [1.0, 1.0]
    values = {kv.key: kv.value for kv in probe.statuses(diagnostics.OK)[-1].values}
    assert values['mode'] == 'tracking' and float(values['error_x_px']) > 50


def test_a_camera_clock_reset_restarts_the_tracker(make_rig, astronaut, make_frame):
    rig = make_rig(HeadTrackerNode)
    probe = Probe(rig)
    frame = shifted(make_frame(astronaut, scale=0.8), 150)
    for t_s in (20.0, 20.1, 0.2, 0.3):                        # the twin was reset after 20.1
        probe.send(frame, t_s)
    modes = [kv.value for s in probe.statuses() for kv in s.values if kv.key == 'mode']
    assert modes[-2:] == ['tracking', 'tracking'] and 'ignored' not in modes
    assert rig.spin_until(lambda: len(probe.commands) >= 2)


def test_a_photo_without_a_face_leaves_the_head_still(make_rig, coffee, make_frame):
    rig = make_rig(HeadTrackerNode, lost_timeout_s=30.0)
    probe = Probe(rig)
    for k in range(5):
        probe.send(make_frame(coffee), 1.0 + 0.1 * k)
    rig.spin_for(0.3)
    assert probe.commands == []
    modes = {kv.value for s in probe.statuses() for kv in s.values if kv.key == 'mode'}
    assert modes <= {'hold', 'home'} and modes


def test_without_a_face_the_head_holds_then_returns_home(make_rig, coffee, make_frame):
    rig = make_rig(HeadTrackerNode, lost_timeout_s=1.0, max_rate_rad_s=0.5)
    probe = Probe(rig)
    states = rig.probe.create_publisher(JointState, '/joint_states', 10)
    assert rig.spin_until(lambda: states.get_subscription_count() > 0)
    states.publish(JointState(name=['head_pan', 'head_tilt'], position=[0.3, -0.2]))
    assert rig.spin_until(lambda: rig.node.measured_q == [0.3, -0.2])
    frame = make_frame(coffee)
    for k in range(10):                                   # 0.0 .. 0.9 s: inside the timeout
        probe.send(frame, 0.1 * k)
    assert probe.commands == []
    for k in range(10, 16):
        probe.send(frame, 0.1 * k)
    assert rig.spin_until(lambda: len(probe.commands) >= 5)
    pans = [c.position[0] for c in probe.commands]
    tilts = [c.position[1] for c in probe.commands]
    assert pans[0] == pytest.approx(0.3 - 0.05) and tilts[0] == pytest.approx(-0.2 + 0.05)
    assert np.all(np.diff(pans) < 0) and np.all(np.diff(tilts) >= 0)  # toward (0, 0)
    assert tilts[-1] == 0.0 and np.all(np.abs(np.diff(pans)) <= 0.05 + 1e-9)  # rate limit


def test_bad_frames_are_rejected_and_the_node_goes_on(make_rig, astronaut, make_frame):
    rig = make_rig(HeadTrackerNode)
    probe = Probe(rig)
    small = image_msg.fill_message(Image(), np.zeros((100, 120, 3), np.uint8), 'bgr8')
    short = image_msg.fill_message(Image(), make_frame(astronaut), 'bgr8')
    short.data = short.data[:500]
    for msg in (small, short):
        probe.camera_pub.publish(msg)
        rig.spin_for(0.2)
    assert rig.spin_until(lambda: len(probe.statuses(diagnostics.ERROR)) >= 2)
    texts = ' '.join(s.message for s in probe.statuses(diagnostics.ERROR))
    assert '120x100 px' in texts and 'fewer than step x height' in texts
    probe.send(make_frame(astronaut), 3.0)
    assert probe.statuses()[-1].level == diagnostics.OK


def test_parameters_are_validated(make_rig):
    rig = make_rig(HeadTrackerNode)
    node = rig.node
    for name, bad in (('gain_per_s', 0.0), ('deadband_frac', 0.7), ('max_rate_rad_s', -1.0),
                      ('min_face_px', 3.0)):
        result = node.set_parameters([Parameter(name, value=bad)])[0]
        assert not result.successful and name in result.reason
    assert node.set_parameters([Parameter('gain_per_s', value=5.0)])[0].successful
    assert node.tracker.config.gain_per_s == 5.0


def test_exits_0_within_5_s_of_sigint(interrupt_node):
    code, seconds, out = interrupt_node('betty_vision.head_tracker_node', 'head_tracker_node',
                                        second_sigint_s=0.05)
    assert code == 0, out
    assert seconds < 5.0
    assert 'Traceback' not in out
