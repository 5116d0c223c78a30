"""recorder_node: every topic of the graph into one MCAP file, as `ros2 bag record -a` would.

    ros2 run betty_bringup recorder_node --ros-args -p path:=run.mcap -p image_rate_hz:=2.0

Parameters:
  path            the MCAP file (default run.mcap); written as rosbag2's MCAP storage writes
                  (betty_bringup.recording), finished when the node stops (Ctrl-C)
  image_rate_hz   sensor_msgs/Image topics are kept at most this often each (0: every one)
  discover_period_s  how often the graph is looked at for new topics [s]
  drain_period_s  how often the queued messages are written [s]
  nice            added to the nice value of the node's threads once it records
                  /joint_states (default 10; 0: none): the graph is up, and from then on it
                  records behind the graph's nodes (betty_bringup.background)
Every topic is taken as its publishers offer it: reliable if they all are (else best effort),
transient local if one is (the robot's /robot_description), so nothing is refused for QoS.
The messages stay serialized (raw subscriptions: the CDR bytes go into the file as they came)
and are taken in batches every drain_period_s (betty_bringup.polled), each with its own
receive time, so the node wakes 20 times a second, not once per message.
"""
from __future__ import annotations

import importlib
import time

from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy

from betty_bringup import background
from betty_bringup import polled
from betty_bringup import recording
from betty_ros import node_main

IMAGE_TYPE = 'sensor_msgs/msg/Image'
JOINT_STATES = '/joint_states'
QUEUE_DEPTH = 1000        # messages held per topic between two drains (~200 Hz topics)
IMAGE_QUEUE_DEPTH = 10    # camera-size images are rate limited anyway


def message_class(type_name: str):
    """'pkg/msg/Type' -> the Python message class."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def qos_for(publishers, depth: int = 1000) -> QoSProfile:
    """The subscription QoS that matches every publisher in `publishers` (endpoint infos)."""
    reliable = bool(publishers) and all(
        p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = any(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                  for p in publishers)
    return QoSProfile(depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__('recorder_node', **kwargs)
        self.declare_parameter('path', 'run.mcap')
        self.declare_parameter('image_rate_hz', 2.0)
        self.declare_parameter('discover_period_s', 0.5)
        self.declare_parameter('drain_period_s', 0.05)
        self.declare_parameter('nice', 10)
        rate = float(self.get_parameter('image_rate_hz').value)
        self.images = recording.RateLimit(1.0 / rate if rate > 0 else 0.0)
        self.recorder = recording.Recorder(str(self.get_parameter('path').value))
        self.types = {}
        self._subs = {}
        self._polled = polled.PolledGroup()
        self._nice = int(self.get_parameter('nice').value)
        self._discover()
        self.create_timer(float(self.get_parameter('discover_period_s').value), self._discover)
        self.create_timer(float(self.get_parameter('drain_period_s').value), self._drain)
        self.get_logger().info(f'recording to {self.recorder.path}')

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.types or len(types) != 1:
                continue
            publishers = [p for p in self.get_publishers_info_by_topic(topic)
                          if p.node_name != self.get_name()]
            if not publishers:
                continue
            type_name = types[0]
            try:
                cls = message_class(type_name)
                self.recorder.channel(topic, type_name)
            except (ImportError, AttributeError, recording.DefinitionError) as exc:
                self.get_logger().warn(f'{topic} ({type_name}) not recorded: {exc}')
                self.types[topic] = None
                continue
            self.types[topic] = type_name
            depth = IMAGE_QUEUE_DEPTH if type_name == IMAGE_TYPE else QUEUE_DEPTH
            self._subs[topic] = polled.subscribe(self, cls, topic, qos_for(publishers, depth),
                                                 self._polled, raw=True)
        if self._nice and JOINT_STATES in self._subs:
            # the jobs wait for this subscription before they start: up to here at full speed
            background.lower_priority(self._nice)
            self._nice = 0

    def _drain(self) -> None:
        batch = [(info.get('received_timestamp') or time.time_ns(), topic, data,
                  info.get('source_timestamp'))
                 for topic, sub in self._subs.items() for data, info in polled.drain(sub)]
        for received_ns, topic, data, sent_ns in sorted(batch, key=lambda m: m[0]):
            self._on_message(topic, data, received_ns, sent_ns)

    def _on_message(self, topic: str, data: bytes, received_ns: int,
                    sent_ns: int | None = None) -> None:
        type_name = self.types[topic]
        if type_name == IMAGE_TYPE and not self.images.take(
                topic, received_ns * 1e-9, (topic, type_name, data, received_ns, sent_ns)):
            return
        self.recorder.add(topic, type_name, data, received_ns, sent_ns)

    def destroy_node(self):
        try:
            self._drain()                   # what arrived since the last drain
        except RCLError as exc:             # the context is gone (external shutdown)
            self.get_logger().warn(f'the last messages were not taken: {exc}')
        for held in self.images.held():     # each image topic ends with its last message
            self.recorder.add(*held)
        self.recorder.close()
        counts = ', '.join(f'{t} {n}' for t, n in sorted(self.recorder.counts.items()))
        self.get_logger().info(f'wrote {self.recorder.path}: {counts}')
        return super().destroy_node()


def main(args=None):
    node_main.run(RecorderNode, args)


if __name__ == '__main__':
    main()
