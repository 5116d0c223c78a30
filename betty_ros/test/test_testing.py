"""testing: the rig's waits are bounded and see what the probe receives."""
import time

from std_msgs.msg import String

from betty_ros import testing


def test_spin_until_returns_at_the_deadline_and_on_the_state(ros_context):
    import rclpy
    node = rclpy.create_node('rig_subject', context=ros_context)
    rig = testing.Rig(node, ros_context)
    try:
        t0 = time.monotonic()
        assert not rig.spin_until(lambda: False, timeout_s=0.3)
        assert 0.25 < time.monotonic() - t0 < 2.0
        got = []
        rig.probe.create_subscription(String, '/rig_test', got.append, 10)
        pub = node.create_publisher(String, '/rig_test', 10)
        assert rig.spin_until(lambda: pub.get_subscription_count() > 0, timeout_s=10.0)
        pub.publish(String(data='x'))
        assert rig.spin_until(lambda: got, timeout_s=5.0) and got[0].data == 'x'
    finally:
        rig.close()
