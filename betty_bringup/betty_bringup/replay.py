"""`betty replay RUN.mcap`: a recording back onto a graph, or its drawing made again.

    betty replay out/run.mcap [--rate 2.0] [--delay-s 1.0]   # every message, its pace x rate
    betty replay out/run.mcap --draw [--out DIR]     # its trajectory on a fresh twin

Without --draw the recorded messages go out on their topics with their recorded gaps
(divided by --rate), as published: the CDR bytes themselves, with the QoS the recorder took
them with (reliable where every publisher was, latched for /robot_description). /clock is
replayed with the rest; ROS's own /rosout and /parameter_events are not. The first message
goes out --delay-s after the publishers are made (as `ros2 bag play --delay`), and once
each publisher has matched every reader the graph shows on its topic (at most MATCH_WAIT_S
more): discovery is pairwise, and a reliable volatile message sent before a reader has
matched never reaches it. Each publisher keeps PUBLISHER_DEPTH messages for readers that
fall behind.
With --draw the last recorded /betty/joint_trajectory goes to a fresh sim_node, which draws
it; DIR gets drawing.png, render.png and report.json, whose `chamfer_vs_recorded_mm`
compares the new drawing with the recorded one (the last /betty/sheet_image of the run).
"""
from __future__ import annotations

import pathlib
import time

import numpy as np

from betty_bringup import job
from betty_bringup import report as rep
from betty_bringup.job import StageFailed

SKIPPED = ('/rosout', '/parameter_events')
TRAJECTORY = '/betty/joint_trajectory'
SHEET = '/betty/sheet_image'
ACK_WAIT_S = 5.0       # at the end: how long reliable readers may take to acknowledge
MATCH_WAIT_S = 10.0    # at the start: how long the graph's readers may take to match
PUBLISHER_DEPTH = 1000  # ~1 s of the twin's /joint_states at --rate 5, for a slow reader
OUTPUTS = ('drawing.png', 'render.png', 'head_camera.png', 'report.json')


class RecordingError(ValueError):
    """A file that is not a readable MCAP recording of a run."""


def read(path) -> tuple:
    """-> ({topic: type name}, [(log_time_ns, topic, CDR bytes)] in time order)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    path = pathlib.Path(path)
    if not path.is_file():
        raise RecordingError(f'{path}: no such file')
    try:
        with open(path, 'rb') as f:
            reader = make_reader(f)
            types, messages = {}, []
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                if schema is None or channel.message_encoding != 'cdr':
                    continue
                types[channel.topic] = schema.name
                messages.append((message.log_time, channel.topic, bytes(message.data)))
    except (McapError, ValueError, EOFError, OSError) as exc:
        raise RecordingError(f'{path}: not a readable MCAP recording ({exc})') from exc
    return types, messages


def last_of(messages, topic: str):
    """The CDR bytes of the last message on `topic`, or None."""
    found = [data for _, t, data in messages if t == topic]
    return found[-1] if found else None


def schedule(messages, rate: float) -> list:
    """[(seconds after the first, topic, data)] at `rate` times the recorded pace."""
    if not messages:
        return []
    t0 = messages[0][0]
    return [((t - t0) * 1e-9 / rate, topic, data) for t, topic, data in messages
            if topic not in SKIPPED]


def run(args) -> tuple:
    try:
        types, messages = read(args.recording)
    except RecordingError as exc:
        return rep.EXIT_BAD_ARGUMENTS, str(exc)
    if args.rate <= 0:
        return rep.EXIT_BAD_ARGUMENTS, f'--rate must be > 0, got {args.rate:g}'
    if getattr(args, 'delay_s', 0.0) < 0:
        return rep.EXIT_BAD_ARGUMENTS, f'--delay-s must be >= 0, got {args.delay_s:g}'
    if args.draw:
        return _draw_again(args, types, messages)
    return _publish(args, types, messages)


def _publish(args, types, messages) -> tuple:
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy

    from betty_bringup.recorder_node import message_class
    rclpy.init()
    node = rclpy.create_node('betty_replay')
    try:
        pubs = {}
        for topic, type_name in types.items():
            if topic in SKIPPED:
                continue
            latched = topic == '/robot_description'
            qos = QoSProfile(depth=PUBLISHER_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            pubs[topic] = node.create_publisher(message_class(type_name), topic, qos)
        plan = schedule(messages, args.rate)
        time.sleep(max(0.0, getattr(args, 'delay_s', 0.0)))     # readers match meanwhile
        _wait_for_matches(node, pubs, MATCH_WAIT_S)
        start = time.monotonic()
        for offset_s, topic, data in plan:
            wait_s = offset_s - (time.monotonic() - start)
            if wait_s > 0:
                time.sleep(wait_s)             # publishers need no spinning
            pubs[topic].publish(data)
        for pub in pubs.values():              # reliable readers have what was sent
            pub.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
        return rep.EXIT_DONE, (f'replayed {len(plan)} messages on {len(pubs)} topics in '
                               f'{time.monotonic() - start:.1f} s')
    except KeyboardInterrupt:
        return rep.EXIT_INTERRUPTED, rep.exit_reason('replay', rep.EXIT_INTERRUPTED)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait_for_matches(node, pubs, timeout_s: float) -> None:
    """Until each publisher has matched every reader the graph shows on its topic (at most
    timeout_s): the graph knows a reader as soon as its participant is discovered, the
    publisher only once the pair has matched, and a message sent between the two is lost."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if all(pub.get_subscription_count() >= len(node.get_subscriptions_info_by_topic(t))
               for t, pub in pubs.items()):
            return
        time.sleep(0.05)


def _draw_again(args, types, messages) -> tuple:
    trajectory = last_of(messages, TRAJECTORY)
    if trajectory is None:
        return rep.EXIT_NOTHING, f'{args.recording}: no {TRAJECTORY} in the recording'
    out = pathlib.Path(args.out)
    report = {'recording': str(args.recording), 'topics': len(types)}
    specs = [('betty_sim', 'sim_node', {'real_time_factor': 0.0, 'output_dir': str(out)})]

    def body(watcher, procs):
        return _execute(watcher, procs, trajectory, last_of(messages, SHEET), out, report,
                        args)

    return job.run_job('replay', out, report, 'report.json', OUTPUTS, specs,
                       _make_watcher, body, job.Progress(), record=False,
                       domain_id=getattr(args, 'ros_domain_id', None))


def _make_watcher():
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import JointTrajectory

    class Watcher(Node):
        def __init__(self):
            super().__init__('betty_replay')
            self.progress = {}
            reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self.traj_pub = self.create_publisher(JointTrajectory, TRAJECTORY, reliable)
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
            self.save_client = self.create_client(Trigger, '/sim_node/save')

        def _on_diag(self, msg):
            for status in msg.status:
                if status.name == 'sim/trajectory':
                    self.progress = job.diagnostic_values(status)

    return Watcher()


def _execute(w, procs, trajectory, recorded_sheet, out, report, args) -> tuple:
    from std_srvs.srv import Trigger
    if not job.spin_until(w, lambda: w.traj_pub.get_subscription_count() > 0, 60.0, procs):
        raise StageFailed(rep.EXIT_FAILED, 'sim_node did not subscribe to the trajectory')
    settle = time.monotonic() + 1.5
    job.spin_until(w, lambda: time.monotonic() > settle, 3.0, procs)
    w.traj_pub.publish(trajectory)            # the recorded CDR bytes

    def finished():
        p = w.progress
        return (float(p.get('trajectories', 0)) >= 1
                and p.get('done') in (True, 1.0, 'True', 'true'))

    if not job.spin_until(w, finished, args.execute_timeout_s, procs):
        raise StageFailed(rep.EXIT_FAILED, f'the trajectory did not finish within '
                          f'{args.execute_timeout_s:g} s')
    result = job.call(w, w.save_client, Trigger.Request(), procs)
    if result is None or not result.success:
        raise StageFailed(rep.EXIT_FAILED, 'sim_node could not save the drawing')
    report['chamfer_vs_recorded_mm'] = _compare(out / 'drawing.png', recorded_sheet)
    return rep.EXIT_DONE, rep.exit_reason('replay', rep.EXIT_DONE)


def _compare(drawing_path, recorded_sheet) -> float | None:
    """Chamfer [mm] between the new drawing and the recorded sheet, or None without one."""
    import cv2
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Image

    from betty_vision import image_msg
    from betty_vision import metrics
    if recorded_sheet is None:
        return None
    old = image_msg.to_gray8(deserialize_message(recorded_sheet, Image))
    new = cv2.imread(str(drawing_path), cv2.IMREAD_GRAYSCALE)
    if new is None or new.shape != old.shape:
        return None
    from betty_description import default
    px_per_mm = float(default().raw['twin']['sheet_px_per_mm'])
    return float(metrics.chamfer_mm(new < 128, old < 128, px_per_mm)) if np.any(old < 128) \
        else None

