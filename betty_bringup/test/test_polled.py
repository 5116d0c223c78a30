"""polled: subscriptions the executor never wakes for, read in batches by drain()."""
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from betty_bringup import polled
from betty_ros import testing

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture(scope='module')
def ros_context():
    yield from testing.ros_context()


@pytest.fixture
def node(ros_context):
    n = rclpy.create_node('polled_test', context=ros_context)
    yield n
    n.destroy_node()


def _matched(executor, pub, timeout_s=10.0):
    return testing.spin_until(executor, lambda: pub.get_subscription_count() > 0, timeout_s)


@pytest.mark.parametrize('raw', [True, False])
def test_drain_takes_every_queued_message_in_order_and_spinning_takes_none(node, raw):
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    group = polled.PolledGroup()
    sub = polled.subscribe(node, String, '/polled_test', RELIABLE, group, raw=raw)
    pub = node.create_publisher(String, '/polled_test', RELIABLE)
    assert _matched(executor, pub)
    t0_ns = time.time_ns()
    for k in range(50):
        pub.publish(String(data=f'm{k}'))
    got = []
    deadline = time.monotonic() + 10.0
    while len(got) < 50 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)      # would run a callback (and raise) if any
        got += polled.drain(sub)
    texts = [(deserialize_message(m, String) if raw else m).data for m, _ in got]
    assert texts == [f'm{k}' for k in range(50)]
    assert all(isinstance(m, bytes) == raw for m, _ in got)
    stamps = [info['received_timestamp'] for _, info in got]
    assert stamps == sorted(stamps) and stamps[0] >= t0_ns - 1_000_000
    assert polled.drain(sub) == []
    executor.remove_node(node)


def test_drain_of_a_destroyed_subscription_is_empty(node):
    group = polled.PolledGroup()
    sub = polled.subscribe(node, String, '/polled_gone', RELIABLE, group)
    node.destroy_subscription(sub)
    assert polled.drain(sub) == []


def test_the_group_never_lets_the_executor_run_a_callback():
    group = polled.PolledGroup()
    assert not group.can_execute(object()) and not group.beginning_execution(object())
    with pytest.raises(RuntimeError, match='drained'):
        polled._never(None)
