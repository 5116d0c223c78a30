"""image_publisher in-process (file at a rate, once, bad source) and as a process."""
from betty_vision.image_publisher import ImagePublisher
import cv2
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from betty_ros import diagnostics
from betty_vision import image_msg


def listen(rig, topic):
    got, diags = [], []
    rig.probe.create_subscription(Image, topic, got.append, qos_profile_sensor_data)
    rig.probe.create_subscription(DiagnosticArray, '/diagnostics', diags.append, 10)
    return got, diags


def test_publishes_a_file_at_the_rate(make_rig, tmp_path, hopper):
    path = tmp_path / 'hopper.png'
    cv2.imwrite(str(path), hopper)
    rig = make_rig(ImagePublisher, source=str(path), rate_hz=10.0, topic='/test/images')
    got, _ = listen(rig, '/test/images')
    assert rig.spin_until(lambda: len(got) >= 3)
    msg = got[0]
    assert msg.encoding == 'bgr8' and msg.header.frame_id == 'camera'
    assert (image_msg.to_array(msg) == hopper).all()


def test_once_publishes_one_image(make_rig):
    rig = make_rig(ImagePublisher, rate_hz=20.0, topic='/betty/face_image_test', once=True)
    got, _ = listen(rig, '/betty/face_image_test')
    assert rig.spin_until(lambda: bool(got))
    rig.spin_for(0.5)
    assert len(got) == 1 and got[0].width == 512          # the bundled face photo


def test_bad_source_is_reported_and_the_node_keeps_running(make_rig, tmp_path):
    rig = make_rig(ImagePublisher, source=str(tmp_path / 'missing.jpg'), topic='/test/none')
    assert rig.node.source is None
    _, diags = listen(rig, '/test/none')
    assert rig.spin_until(lambda: any(s.level == diagnostics.ERROR and 'missing.jpg' in s.message
                                      for d in diags for s in d.status), 4.0)
    rig.spin_for(0.3)                 # ticks on without a source, no exception


def test_exits_0_within_5_s_of_sigint(interrupt_node):
    rc, seconds, out = interrupt_node('betty_vision.image_publisher', 'image_publisher',
                                      '-p', 'rate_hz:=5.0')
    assert rc == 0, out
    assert seconds < 5.0
