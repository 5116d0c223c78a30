"""live_view_node: the running graph in the Foxglove app, over a WebSocket on this machine.

    ros2 run betty_bringup live_view_node --ros-args -p port:=8765
    (then in the Foxglove app: Open connection -> Foxglove WebSocket -> ws://localhost:8765)

A Foxglove WebSocket server (foxglove-sdk), bound to 127.0.0.1 only, with these channels
(all made before the server starts, so every client is told of them at once: a channel made
while a client is connected is advertised before foxglove-sdk 0.30's server knows it, and a
subscription sent back at once gets "Unknown channel ID" and never data):
  /robot_description   std_msgs/String (ros2msg schema, CDR): the URDF, for a URDF layer
  /tf                  foxglove.FrameTransforms of every URDF joint from /joint_states
  /betty/face_image    foxglove.RawImage: the photo being drawn
  /betty/face_edges    foxglove.RawImage mono8: its line art (255 = ink)
  /camera/image_raw    foxglove.RawImage: the camera stream (betty track, draw --camera)
  /betty/sheet_image   foxglove.RawImage mono8: the ink on the twin's sheet as it appears
  /betty/scene         foxglove.SceneUpdate: the board, the drawing area and the planned
                       path of /betty/drawing_path (pen-down dark, pen-up blue), frame torso
  /diagnostics         foxglove.Log: one line per DiagnosticStatus, with its level
Parameters:
  port            the server's TCP port on 127.0.0.1 (default 8765; 0 = any free one)
  tf_rate_hz      /tf at most this often (the twin publishes /joint_states at ~200 Hz)
  image_rate_hz   each image channel at most this often
  backlog         messages queued per client; a client that reads slower loses the oldest
  nice            added to the nice value of the node's threads once it is up (default 10;
                  0: none): the view runs behind the graph's nodes (betty_bringup.background)
A client that subscribes gets the last photo, line art, sheet, plan and URDF at once
(they are published once), and once more a second later (`Resends`). The server never
waits for a client: each has its own bounded queue in the server's thread, and a full queue
drops its oldest messages, so a busy or vanished client cannot hold up this node or the
graph. Subscriptions are polled
(betty_bringup.polled): one wake-up per tf period, however fast the topics are.
"""
from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import foxglove
from foxglove import channels
from nav_msgs.msg import Path
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from betty_bringup import background
from betty_bringup import live_view
from betty_bringup import polled
from betty_description import default as default_model
from betty_ros import description
from betty_ros import node_main
from betty_ros import parameters

HOST = '127.0.0.1'             # this machine only: the view carries the photo
IMAGE_TOPICS = {'/betty/face_image': QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE),
                '/betty/face_edges': QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                                durability=DurabilityPolicy.TRANSIENT_LOCAL),
                '/camera/image_raw': qos_profile_sensor_data,
                '/betty/sheet_image': qos_profile_sensor_data}
LATCHED = ('/robot_description', '/betty/face_image', '/betty/face_edges',
           '/betty/sheet_image', '/betty/scene')
SCENE = '/betty/scene'
CHANNELS = ('/robot_description', '/tf', *IMAGE_TOPICS, SCENE, '/diagnostics')
STRING_SCHEMA = b'string data\n'
STOP_WAIT_S = 1.0              # for the clients to take the server's close, at most
RESEND_AFTER_S = (0.0, 1.0)    # a new subscriber's latched message: at once and once more


def _check(name, value):
    if name == 'port' and not 0 <= value <= 65535:
        return f'port must be 0..65535, got {value}'
    if name in ('tf_rate_hz', 'image_rate_hz') and not 0.1 <= value <= 1000.0:
        return f'{name} must be within 0.1..1000 Hz, got {value}'
    if name == 'backlog' and value < 1:
        return f'backlog must be >= 1 message, got {value}'
    return ''


class _Subscribed:
    """The server's listener (called on its own thread): which channels gained a client."""

    def __init__(self):
        self.lock = threading.Lock()
        self.channel_ids = set()

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.channel_ids.add(channel.id)

    def on_unsubscribe(self, client, channel) -> None:
        pass

    def take(self) -> set:
        with self.lock:
            ids, self.channel_ids = self.channel_ids, set()
        return ids


class Resends:
    """When to send a channel's latched message again: on each new subscription, at the
    next tick and once more `RESEND_AFTER_S` later. foxglove-sdk's server calls
    on_subscribe before the subscription reaches the channel (foxglove-sdk pull request
    533: latched messages dropped in a few per cent of subscriptions), and a one-off message
    (the photo, the line art) lost then would never reach the client."""

    def __init__(self, after_s=RESEND_AFTER_S):
        self.after_s = tuple(after_s)
        self.due = []                        # (time [s], channel id)

    def subscribed(self, channel_ids, now_s: float) -> None:
        self.due += [(now_s + a, cid) for cid in channel_ids for a in self.after_s]

    def take(self, now_s: float) -> set:
        """-> the channel ids whose latched message is due now (each once)."""
        ready = {cid for t, cid in self.due if t <= now_s}
        self.due = [(t, cid) for t, cid in self.due if t > now_s]
        return ready


class LiveViewNode(Node):
    def __init__(self, **kwargs):
        super().__init__('live_view_node', **kwargs)
        self.declare_parameter('port', 8765, ParameterDescriptor(
            description='TCP port of the Foxglove WebSocket server on 127.0.0.1 (0: any)'))
        self.declare_parameter('tf_rate_hz', 30.0)
        self.declare_parameter('image_rate_hz', 5.0)
        self.declare_parameter('backlog', 256)
        self.declare_parameter('nice', 10)
        for name in ('port', 'tf_rate_hz', 'image_rate_hz', 'backlog'):
            error = _check(name, self.get_parameter(name).value)
            if error:
                raise ValueError(error)
        self.add_on_set_parameters_callback(parameters.parameter_guard(_check))
        self.context_fx = foxglove.Context()
        self.listener = _Subscribed()
        self.resends = Resends()
        self.channels = {}
        for topic in CHANNELS:
            self._channel(topic)
        self.server = foxglove.start_server(
            name='betty', host=HOST, port=int(self.get_parameter('port').value),
            server_listener=self.listener, context=self.context_fx,
            message_backlog_size=int(self.get_parameter('backlog').value))
        self.url = f'ws://localhost:{self.server.port}'
        model = default_model()
        self.board_top_y_m = model.board.center_m[1] + 0.5 * model.board.size_m[1]
        self.pen_lift_m = model.board.pen_lift_m
        self.board = live_view.board_entity(model.board.center_m, model.board.size_m,
                                            model.drawing_area_corners_m(), time.time_ns())
        self.plan = None
        self.tree = None
        self.latest = {}                       # channel topic -> the last message logged
        self.image_period_s = 1.0 / float(self.get_parameter('image_rate_hz').value)
        self.image_sent_s = {}
        self.joint_positions = {}
        self.joints_changed = False
        group = polled.PolledGroup()
        self.subs = {
            '/robot_description': polled.subscribe(self, String, description.TOPIC,
                                                   description.QOS, group),
            '/joint_states': polled.subscribe(self, JointState, '/joint_states',
                                              qos_profile_sensor_data, group),
            '/betty/drawing_path': polled.subscribe(self, Path, '/betty/drawing_path',
                                                    QoSProfile(depth=10), group),
            '/diagnostics': polled.subscribe(self, DiagnosticArray, '/diagnostics',
                                             QoSProfile(depth=100), group)}
        for topic, qos in IMAGE_TOPICS.items():
            self.subs[topic] = polled.subscribe(self, Image, topic, qos, group)
        self._log(SCENE, live_view.scene_update([self.board]))
        self.create_timer(1.0 / float(self.get_parameter('tf_rate_hz').value), self._tick)
        background.lower_priority(int(self.get_parameter('nice').value))
        self.get_logger().info(f'live view on {self.url} (Foxglove WebSocket)')

    # -- channels --------------------------------------------------------------------------

    def _channel(self, topic: str):
        if topic not in self.channels:
            if topic == '/robot_description':
                self.channels[topic] = foxglove.Channel(
                    topic, message_encoding='cdr', context=self.context_fx,
                    schema=foxglove.Schema(name='std_msgs/msg/String', encoding='ros2msg',
                                     data=STRING_SCHEMA))
            elif topic == '/tf':
                self.channels[topic] = channels.FrameTransformsChannel(topic,
                                                                       context=self.context_fx)
            elif topic == SCENE:
                self.channels[topic] = channels.SceneUpdateChannel(topic, context=self.context_fx)
            elif topic == '/diagnostics':
                self.channels[topic] = channels.LogChannel(topic, context=self.context_fx)
            else:
                self.channels[topic] = channels.RawImageChannel(topic, context=self.context_fx)
        return self.channels[topic]

    def _log(self, topic: str, message, stamp_ns: int | None = None) -> None:
        stamp_ns = stamp_ns or time.time_ns()
        self._channel(topic).log(message, log_time=stamp_ns)
        if topic in LATCHED:
            self.latest[topic] = message

    def _resend_latched(self) -> None:
        now_s = time.monotonic()
        self.resends.subscribed(self.listener.take(), now_s)
        ids = self.resends.take(now_s)
        for topic, channel in self.channels.items():
            if channel.id() in ids and topic in self.latest:
                channel.log(self.latest[topic], log_time=time.time_ns())
                self.get_logger().debug(f'{topic}: the last message sent again')

    # -- the graph -------------------------------------------------------------------------

    def _tick(self) -> None:
        self._resend_latched()
        for msg, info in polled.drain(self.subs['/robot_description']):
            self._on_description(msg, info['received_timestamp'])
        for msg, _ in polled.drain(self.subs['/joint_states']):
            self.joint_positions.update(zip(msg.name, msg.position))
            self.joints_changed = True
        if self.tree is not None and self.joints_changed:
            self.joints_changed = False
            now_ns = time.time_ns()
            self._log('/tf', live_view.frame_transforms(
                self.tree.transforms(self.joint_positions), now_ns), now_ns)
        for msg, info in polled.drain(self.subs['/betty/drawing_path']):
            self._on_path(msg, info['received_timestamp'])
        for msg, info in polled.drain(self.subs['/diagnostics']):
            for status in msg.status:
                level = int.from_bytes(status.level, 'little') if isinstance(
                    status.level, bytes) else int(status.level)
                line = live_view.diagnostic_log(level, status.name, status.message,
                                                [(kv.key, kv.value) for kv in status.values])
                self._log('/diagnostics', live_view.log_message(*line,
                                                                info['received_timestamp']))
        for topic in IMAGE_TOPICS:
            taken = polled.drain(self.subs[topic])
            if taken:
                self._on_image(topic, *taken[-1])      # the newest only

    def _on_description(self, msg, stamp_ns: int) -> None:
        try:
            tree = live_view.UrdfTree(msg.data)
        except live_view.UrdfError as exc:
            self.get_logger().warn(f'/robot_description not shown: {exc}')
            return
        self.tree = tree
        self.joints_changed = True
        self._log('/robot_description', serialize_message(msg), stamp_ns)

    def _on_path(self, msg, stamp_ns: int) -> None:
        points = [(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in msg.poses]
        frame = msg.header.frame_id or live_view.ROOT_FRAME
        self.plan = live_view.path_entity(points, self.board_top_y_m, self.pen_lift_m,
                                          stamp_ns, frame)
        self._log(SCENE, live_view.scene_update([self.board, self.plan]), stamp_ns)

    def _on_image(self, topic: str, msg, info) -> None:
        now_s = time.monotonic()
        if topic not in LATCHED and now_s - self.image_sent_s.get(topic, -1e9) < \
                self.image_period_s:
            return
        self.image_sent_s[topic] = now_s
        stamp_ns = info['received_timestamp']
        self._log(topic, live_view.raw_image(msg.width, msg.height, msg.encoding, msg.step,
                                             msg.data, stamp_ns, msg.header.frame_id),
                  stamp_ns)

    def destroy_node(self):
        # server.stop() waits until every client has taken its close frame, which a stalled
        # client never does: wait a moment only, the process exit ends the server anyway
        stopping = threading.Thread(target=self.server.stop, daemon=True)
        stopping.start()
        stopping.join(STOP_WAIT_S)
        if stopping.is_alive():
            self.get_logger().warn(f'a client did not take the close within {STOP_WAIT_S} s; '
                                   'the server is dropped with the process')
        return super().destroy_node()


def main(args=None):
    node_main.run(LiveViewNode, args)


if __name__ == '__main__':
    main()
