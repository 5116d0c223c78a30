"""live_view_node: a real node and a real WebSocket client (the `websockets` package).

The node runs in this process on a free port; a probe node publishes what the graph would.
A client that connects late still gets the photo and the URDF (published once), a client that
vanishes changes nothing for the others, and the server listens on 127.0.0.1 only.
"""
import pathlib
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from betty_bringup import live_view_node
from betty_description import urdf
from betty_ros import description
from betty_ros import testing

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / 'tests'))
from foxglove_client import ViewClient  # noqa: E402


@pytest.fixture(scope='module')
def ros_context():
    yield from testing.ros_context()


@pytest.fixture
def rig(ros_context):
    node = live_view_node.LiveViewNode(context=ros_context,
                                       parameter_overrides=[Parameter('port', value=0)])
    probe = rclpy.create_node('live_view_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    yield node, probe, executor
    executor.shutdown()
    probe.destroy_node()
    node.destroy_node()


def _listening_addresses(port: int) -> set:
    """The local addresses of the TCP sockets listening on `port` (/proc/net/tcp, tcp6)."""
    found = set()
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        for line in pathlib.Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, port_hex = local.split(':')
            if state == '0A' and int(port_hex, 16) == port:
                found.add(address)
    return found


def _photo(width=8, height=4):
    img = Image(width=width, height=height, encoding='mono8', step=width)
    img.data = bytes(range(width * height))
    return img


def test_a_late_client_gets_the_photo_and_robot_then_the_live_transforms(rig):
    node, probe, executor = rig
    assert _listening_addresses(node.server.port) == {'0100007F'}      # 127.0.0.1 only
    description.publish(probe, urdf.urdf_string())
    photo_pub = probe.create_publisher(Image, '/betty/face_image',
                                       QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE))
    joints_pub = probe.create_publisher(JointState, '/joint_states', 10)
    path_pub = probe.create_publisher(Path, '/betty/drawing_path', 10)
    diag_pub = probe.create_publisher(DiagnosticArray, '/diagnostics', 10)
    assert testing.spin_until(executor, lambda: photo_pub.get_subscription_count() > 0
                              and path_pub.get_subscription_count() > 0, 10.0)
    photo_pub.publish(_photo())
    path = Path()
    path.header.frame_id = 'torso'
    for x, y in ((0.1, -0.275), (0.1, -0.29), (0.12, -0.29), (0.12, -0.275)):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, 0.2
        path.poses.append(pose)
    path_pub.publish(path)
    assert testing.spin_until(executor, lambda: {'/betty/face_image', '/robot_description'}
                              <= set(node.latest), 10.0), node.latest.keys()

    # a client that subscribes and vanishes at once
    gone = ViewClient(node.server.port).start()
    assert testing.spin_until(executor, lambda: gone.channels, 10.0)
    gone.stop()

    client = ViewClient(node.server.port).start()
    wanted = {'/betty/face_image', '/robot_description', '/tf', '/betty/scene', '/diagnostics'}

    def publish_and_check():
        joints_pub.publish(JointState(name=['r_elbow'], position=[-1.0]))
        diag_pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN, name='sim/collisions', message='contact',
            values=[KeyValue(key='pair', value='arm/board')])]))
        return wanted <= set(client.counts)

    deadline = time.monotonic() + 20.0
    while not publish_and_check() and time.monotonic() < deadline:
        testing.spin_until(executor, lambda: False, 0.1)
    client.stop()
    assert client.error is None, client.error
    assert wanted <= set(client.counts), client.counts
    urdf_text = deserialize_message(client.first['/robot_description'], String).data
    assert urdf_text == urdf.urdf_string()
    assert bytes(range(32)) in client.first['/betty/face_image']     # the photo's pixels
    assert b'r_pen_tip' in client.first['/tf']


def test_a_bad_port_parameter_is_refused(ros_context):
    with pytest.raises(ValueError, match='port must be'):
        live_view_node.LiveViewNode(context=ros_context,
                                    parameter_overrides=[Parameter('port', value=70000)])


def test_a_new_subscription_gets_the_latched_message_at_once_and_once_more():
    resends = live_view_node.Resends(after_s=(0.0, 1.0))
    resends.subscribed({3, 5}, now_s=10.0)
    assert resends.take(10.0) == {3, 5}
    assert resends.take(10.5) == set()
    resends.subscribed({5}, now_s=10.6)            # a second client on channel 5
    assert resends.take(10.6) == {5}
    assert resends.take(11.0) == {3, 5}
    assert resends.take(11.6) == {5}
    assert resends.take(99.0) == set() and resends.due == []
