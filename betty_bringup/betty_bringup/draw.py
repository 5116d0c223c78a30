"""`betty draw`: from a photo to a drawn portrait, on the twin or on the robot.

Runs face_edge_node, path_planner_node, ik_node and sim_node (or bridge_node) as their own
processes, as `ros2 run` would; clears the twin's sheet; sends the photo on
/betty/face_image; follows the graph through its topics and /diagnostics; writes faces.png,
edges.png, subject.png, plan.svg, drawing.png, render.png and report.json to the output
folder. `--plan-only` runs the vision and planning nodes only and reports the robot time
the plan would take (betty_kinematics.trajectory, the timing ik_node uses). A folder as
IMAGE draws each of its photos in turn (batch.py). `--camera DEVICE|twin` draws from a
camera stream instead: image_publisher (an OpenCV camera index or a video file) or the twin's
head camera looking at the sitter board with IMAGE on it feeds face_edge_node and
head_tracker_node, and face_edge_node's stream gate (three detections 1 s apart) triggers
each of `--count` drawings. Exit codes: report.JOB_REASONS and COMMON_REASONS.
"""
from __future__ import annotations

import collections
import dataclasses
import os
import pathlib
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from betty_bringup import job
from betty_bringup import report as rep
from betty_bringup.job import StageFailed

STAGES = ('start', 'face', 'plan', 'ik', 'execute', 'save')
PLAN_ONLY_STAGES = ('start', 'face', 'plan', 'estimate')
OUTPUTS = ('faces.png', 'edges.png', 'subject.png', 'plan.svg', 'drawing.png', 'render.png',
           'head_camera.png', 'report.json')
PLAN_ONLY_OUTPUTS = ('faces.png', 'edges.png', 'subject.png', 'plan.svg', 'report.json')
IK_WAIT_S = 10.0       # ik_node answers a path in well under a second
IK_ASKS = 6
START_WAIT_S = 8.0     # the hardware reports a trajectory it took within ~1 s
# --style dots: the pixel distance PD of the paper's reduction (Fig. 11) per --detail
DOTS_PIXEL_DISTANCE = {'low': 14, 'medium': 10, 'high': 7}
FRAME_WAIT_S = 5.0     # --camera: a frame for faces.png after the trigger
RECENT_FRAMES = 45     # --camera: frames kept to find the one drawn (3 s at 15 Hz)
CAMERA_RATE_HZ = 15.0  # --camera: frames per second of the stream (the twin's: sim time)
SHEET_WAIT_S = 2.5      # sim_node sends its sheet once a second while the ink changes
INK_TOLERANCE_MM = 1.0  # ink this close to the sitter's mask counts as the sitter's outline


@dataclasses.dataclass
class Observed:
    """What the job saw on the graph, with the wall time it arrived."""
    edges: np.ndarray | None = None
    edges_t: float | None = None
    subject: np.ndarray | None = None
    path: bytes | None = None              # serialized nav_msgs/Path
    path_points: np.ndarray | None = None
    path_t: float | None = None
    trajectory: bytes | None = None        # serialized trajectory_msgs/JointTrajectory
    trajectory_duration_s: float = 0.0
    trajectory_t: float | None = None
    no_face: str | None = None
    no_such_face: str | None = None        # face_edge_node: fewer faces than --face asks
    boxes: list | None = None              # every face box, largest first
    face_values: dict = dataclasses.field(default_factory=dict)   # with the last line art
    published: float = 0.0                 # face_edge_node's count of line art sent
    recent_frames: collections.deque = dataclasses.field(     # --camera: the last frames
        default_factory=lambda: collections.deque(maxlen=RECENT_FRAMES))
    edges_stamp: tuple | None = None       # (sec, nanosec) of the line art's frame
    rejected: str | None = None
    refused: str | None = None             # the hardware's command path refused a command
    refused_t: float | None = None
    sheet: Image | None = None             # a remote twin's last /betty/sheet_image
    progress: dict = dataclasses.field(default_factory=dict)
    progress_t: float | None = None
    hardware_time_s: list = dataclasses.field(default_factory=list)  # (state, sim/robot s)
    link: dict = dataclasses.field(default_factory=dict)
    kernel: dict = dataclasses.field(default_factory=dict)
    collisions: list = dataclasses.field(default_factory=list)
    efforts: dict = dataclasses.field(default_factory=dict)
    joint_samples: list = dataclasses.field(default_factory=list)

    @property
    def frame(self) -> Image | None:
        """--camera: the last camera frame."""
        return self.recent_frames[-1] if self.recent_frames else None


class DrawWatcher(Node):
    """In-process observer of the graph; it only listens, publishes the photo and calls save."""

    def __init__(self, hardware: str, plan_only: bool = False, camera: str | None = None,
                 remote_sheet: bool = False):
        super().__init__('betty_draw')
        self.hardware = hardware            # 'sim' or 'bridge'
        self.plan_only = plan_only          # no ik_node, no hardware node
        self.camera = camera                # None, 'twin' or image_publisher's source
        self.seen = Observed()
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.face_pub = self.create_publisher(Image, '/betty/face_image', reliable)
        self.edges_sub = self.create_subscription(Image, '/betty/face_edges', self._on_edges,
                                 qos_profile_sensor_data)
        self.create_subscription(Image, '/betty/face_subject', self._on_subject,
                                 qos_profile_sensor_data)
        # raw: the path and the trajectory are read from their bytes (betty_ros.cdr), not
        # turned into a Python object per pose and per point
        self.path_sub = self.create_subscription(Path, '/betty/drawing_path', self._on_path, 10,
                                                 raw=True)
        # to send again what a node did not take (job.AskAgain): a path ik_node did not
        # answer (it ignores a copy by stamp), a trajectory the hardware did not start
        self.path_pub = self.create_publisher(Path, '/betty/drawing_path', reliable)
        self.traj_pub = self.create_publisher(JointTrajectory, '/betty/joint_trajectory',
                                              reliable)
        self.create_subscription(JointTrajectory, '/betty/joint_trajectory',
                                 self._on_trajectory, 10, raw=True)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 50)
        self.save_client = self.create_client(Trigger, '/sim_node/save')
        self.clear_client = self.create_client(Trigger, '/sim_node/clear')
        if remote_sheet:        # a twin on another machine saves there: keep its sheet here
            self.create_subscription(Image, '/betty/sheet_image', self._on_sheet,
                                     qos_profile_sensor_data)
        self._frame_sub = None

    def _on_sheet(self, msg):
        self.seen.sheet = msg

    def watch_camera(self, on: bool) -> None:
        """Keep the last camera frame (for faces.png) while waiting for a trigger only: the
        stream runs fast while the twin draws and would crowd out the job's other readers."""
        if on and self._frame_sub is None:
            self._frame_sub = self.create_subscription(Image, '/camera/image_raw',
                                                       self._on_frame, qos_profile_sensor_data)
        elif not on and self._frame_sub is not None:
            self.destroy_subscription(self._frame_sub)
            self._frame_sub = None

    def _on_frame(self, msg):
        self.seen.recent_frames.append(msg)

    def _on_edges(self, msg):
        from betty_vision import image_msg
        try:
            self.seen.edges = image_msg.to_gray8(msg)
            self.seen.edges_t = time.monotonic()
            self.seen.edges_stamp = _stamp(msg)
        except ValueError as exc:
            self.get_logger().error(f'bad edge image: {exc}')

    def _on_subject(self, msg):
        from betty_vision import image_msg
        try:
            self.seen.subject = image_msg.to_gray8(msg) > 0
        except ValueError as exc:
            self.get_logger().error(f'bad subject mask: {exc}')

    def _on_path(self, raw):
        self.seen.path_points = _path_points(raw)
        self.seen.path, self.seen.path_t = raw, time.monotonic()

    def _on_trajectory(self, raw):
        self.seen.trajectory_duration_s = _duration_s(raw)
        self.seen.trajectory, self.seen.trajectory_t = raw, time.monotonic()

    def _on_diagnostics(self, msg):
        for status in msg.status:
            name, text = status.name, status.message
            level = job.diagnostic_level(status)
            values = job.diagnostic_values(status)
            if name.startswith('face_edge_node') and 'boxes' in values:
                # the status of a new line art (its `published` count went up), not the
                # 1 Hz summary repeating the last one
                published = values.get('published', 0.0)
                if values.get('reason') == 'NO_SUCH_FACE' or (
                        isinstance(published, float) and published > self.seen.published):
                    self.seen.published = max(self.seen.published, float(published or 0.0))
                    self.seen.boxes = _parse_boxes(values['boxes'])
                    self.seen.face_values = values
            if name.startswith('face_edge_node') and values.get('reason') == 'NO_SUCH_FACE':
                self.seen.no_such_face = text
            elif name.startswith('face_edge_node') and 'no face' in text.lower():
                self.seen.no_face = text
            elif name.startswith('ik_node') and level >= 2:
                self.seen.rejected = text
            elif name.endswith('/trajectory') and name.startswith(self.hardware):
                self.seen.progress = values
                self.seen.progress_t = time.monotonic()
                if self.seen.trajectory is not None and 'sim_time_s' in values:
                    self.seen.hardware_time_s.append((values.get('state'),
                                                      values['sim_time_s']))
            elif name == f'{self.hardware}/commands' and level >= 2:
                self.seen.refused, self.seen.refused_t = text, time.monotonic()
            elif name.startswith(self.hardware) and 'kernel' in name:
                self.seen.kernel = values
            elif name.startswith(self.hardware) and 'link' in name:
                self.seen.link = dict(values, level=level, message=text)
            if 'collision' in name.lower() and level >= 1:
                entry = {'name': name, 'message': text}
                if entry not in self.seen.collisions:
                    self.seen.collisions.append(entry)

    def _on_joint_states(self, msg):
        for name, effort in zip(msg.name, msg.effort):
            self.seen.efforts.setdefault(name, []).append(float(effort))
        if self.hardware == 'bridge':
            self.seen.joint_samples.append(dict(zip(msg.name, msg.position)))

    def endpoints_missing(self) -> list:
        """Which endpoints of the drawing pipeline are not discovered yet (empty = all)."""
        hw = f'{self.hardware}_node'
        vision = [('/betty/face_image', 'sub', 'face_edge_node'),
                  ('/betty/face_edges', 'pub', 'face_edge_node'),
                  ('/betty/face_edges', 'sub', 'path_planner_node'),
                  ('/betty/drawing_path', 'pub', 'path_planner_node')]
        if self.plan_only:
            return job.endpoints_missing(self, vision)
        if self.camera:
            source = 'sim_node' if self.camera == 'twin' else 'image_publisher'
            vision += [('/camera/image_raw', 'pub', source),
                       ('/camera/image_raw', 'sub', 'face_edge_node'),
                       ('/camera/image_raw', 'sub', 'head_tracker_node')]
        return job.endpoints_missing(self, vision + [
            ('/betty/drawing_path', 'sub', 'ik_node'),
            ('/betty/joint_trajectory', 'pub', 'ik_node'),
            ('/betty/joint_trajectory', 'sub', hw),
            ('/joint_states', 'pub', hw)])


def _parse_boxes(text) -> list:
    """face_edge_node's 'x,y,w,h x,y,w,h' -> [(x, y, w, h), ...] (largest first)."""
    try:
        return [tuple(int(v) for v in b.split(',')) for b in str(text).split()]
    except ValueError:
        return []


def run(args) -> tuple:
    """The whole job; -> (exit code, one-line reason), printed by cli.py."""
    from betty_vision import data as vision_data
    image_path = pathlib.Path(args.image) if args.image else vision_data.path()
    if image_path.is_dir() and getattr(args, 'camera', None):
        return rep.EXIT_BAD_ARGUMENTS, (f'{image_path} is a folder: --camera twin puts one '
                                        'photo on the sitter board')
    if image_path.is_dir():
        from betty_bringup import batch
        return batch.run(args, image_path, run_one)
    return run_one(args, image_path)


def run_one(args, image_path) -> tuple:
    """One photo drawn into args.out; -> (exit code, one-line reason)."""
    from betty_bringup import photo_input
    from betty_vision import middleware
    photo, problem = photo_input.read(image_path)
    if photo is None:
        return rep.EXIT_BAD_ARGUMENTS, problem
    plan_only = bool(getattr(args, 'plan_only', False))
    camera = getattr(args, 'camera', None)
    if camera and camera != 'twin':
        problem = photo_input.camera_problem(camera)
        if problem:
            return rep.EXIT_BAD_ARGUMENTS, problem
    if camera and plan_only:
        return rep.EXIT_BAD_ARGUMENTS, '--plan-only plans a photo: leave out --camera'
    if camera == 'twin' and args.robot:
        return rep.EXIT_BAD_ARGUMENTS, '--camera twin needs the twin: leave out --robot'
    running = tuple(getattr(args, 'use_running', ()) or ())
    hardware = 'bridge' if args.robot or 'bridge_node' in running else 'sim'
    if 'sim_node' in running and hardware == 'bridge':
        return rep.EXIT_BAD_ARGUMENTS, '--use-running sim_node draws on the twin: leave out --robot'
    port_problem = (job.serial_port_problem(args.port)
                    if hardware == 'bridge' and 'bridge_node' not in running else '')
    if port_problem:                                          # before any stage runs
        return rep.EXIT_LINK_FAILURE, port_problem
    out = pathlib.Path(args.out)
    report = {'image': str(image_path), 'hardware': None if plan_only else hardware,
              'protocol': args.protocol, 'style': args.style, 'detail': args.detail,
              'face': args.face, 'plan_only': plan_only}
    if camera:
        report.update({'camera': camera, 'count': args.count, 'triggers': []})
    timings = {}
    report['stage_wall_s'] = timings
    progress = job.Progress()
    t0 = time.monotonic()

    def body(watcher, procs):
        code = _draw(args, watcher, procs, photo, out, report, timings, progress, t0)
        if plan_only and code == rep.EXIT_DONE:
            return code, (f'planned, nothing moved: {report["plan"]["strokes"]} strokes, '
                          f'{report["estimated_robot_time_s"]:.0f} s of robot time to draw')
        return code, rep.exit_reason('draw', code)

    # Fast DDS moves camera-size images through shared memory only with a larger segment;
    # set before the nodes start so they and this process share it.
    specs = [s for s in _node_specs(args, out, hardware, image_path) if s[1] not in running]
    domain_id = getattr(args, 'ros_domain_id', None)
    if running:
        # the nodes elsewhere are on the network's domain, not on one of this job's own
        report['use_running'] = list(running)
        domain_id = domain_id if domain_id is not None else int(
            os.environ.get('ROS_DOMAIN_ID') or 0)
    remote_sheet = 'sim_node' in running
    return job.run_job('draw', out, report, 'report.json', OUTPUTS, specs,
                       lambda: DrawWatcher(hardware, plan_only, camera, remote_sheet), body,
                       progress, before_start=middleware.configure_large_images,
                       domain_id=domain_id,
                       **job.observer_options(args))


def _node_specs(args, out, hardware, image_path=None) -> list:
    planner = {'svg_path': str(out / 'plan.svg'),
               'mode': 'dots' if args.style == 'dots' else 'strokes',
               'pixel_distance': DOTS_PIXEL_DISTANCE[args.detail]}
    vision = {'style': args.style, 'detail': args.detail, 'face_index': args.face - 1}
    camera = getattr(args, 'camera', None)
    if camera:          # --count N: the same sitter is drawn again once a drawing is over
        vision['rearm_after_drawing'] = args.count > 1
    specs = [('betty_vision', 'face_edge_node', vision),
             ('betty_vision', 'path_planner_node', planner)]
    if getattr(args, 'plan_only', False):
        return specs
    if camera:
        specs.append(('betty_vision', 'head_tracker_node', {}))
    if camera and camera != 'twin':
        specs.append(('betty_vision', 'image_publisher', {'source': camera,
                                                          'topic': '/camera/image_raw',
                                                          'rate_hz': CAMERA_RATE_HZ}))
    # the paper's dots take far longer than lines (one pen lift per dot): the user chose
    # them, so the trajectory cap is an hour instead of ik_node's 600 s
    specs.append(('betty_kinematics', 'ik_node',
                  {'max_duration_s': 3600.0} if args.style == 'dots' else {}))
    if hardware == 'sim':
        sim = {'real_time_factor': 0.0, 'protocol': args.protocol, 'output_dir': str(out),
               'viewer': getattr(args, 'viewer', False)}
        if camera == 'twin':      # the head camera, looking at the board with the photo
            sim.update({'camera_rate_hz': CAMERA_RATE_HZ, 'sitter': str(image_path)})
        specs.append(('betty_sim', 'sim_node', sim))
    else:
        specs.append(('betty_bridge', 'bridge_node', {'port': args.port,
                                                      'protocol': args.protocol}))
    return specs


@dataclasses.dataclass
class _Run:
    """What the stages of one drawing share."""
    args: object
    w: DrawWatcher
    procs: list
    out: pathlib.Path
    report: dict
    timings: dict
    progress: job.Progress
    t0: float
    trajectories_before: float = 0.0     # the hardware's trajectory count before this one


def _draw(args, w, procs, photo, out, report, timings, progress, t0):
    """The stages in order; -> rep.EXIT_DRAWN, or StageFailed with the stage's exit code."""
    r = _Run(args, w, procs, out, report, timings, progress, t0)
    if w.camera:
        return _draw_from_camera(r)
    _stage_start(r)
    t_photo = _stage_face(r, photo)
    _stage_plan(r)
    if w.plan_only:
        _stage_estimate(r)
        return rep.EXIT_DRAWN
    duration_s = _stage_ik(r, t_photo)
    _stage_execute(r, duration_s)
    _stage_save(r, duration_s)
    return rep.EXIT_DRAWN


def _draw_from_camera(r):
    """--camera: each of --count drawings triggered by face_edge_node's stream gate."""
    import shutil
    count = r.args.count
    _stage_start(r)
    for k in range(1, count + 1):
        if k > 1:
            _forget_drawing(r.w.seen)
            _call_trigger(r.w, r.w.clear_client, 'clear', r.procs)
        r.trajectories_before = float(r.w.seen.progress.get('trajectories', 0))
        if k > 1:
            _start_head_tracker(r, k)
            _twin_camera(r, CAMERA_RATE_HZ)
        t_trigger = _stage_trigger(r, k)
        # a head command cancels the arm's trajectory on the twin and the robot: the head
        # holds still while the arm draws
        _stop_head_tracker(r)
        _twin_camera(r, 0.0)     # no frames while drawing: the twin draws at full speed
        _stage_plan(r)
        duration_s = _stage_ik(r, t_trigger)
        _stage_execute(r, duration_s)
        _stage_save(r, duration_s)
        if count > 1:                # each drawing in a folder of its own
            folder = r.out / str(k)
            folder.mkdir(exist_ok=True)
            for name in OUTPUTS[:-1]:
                if (r.out / name).is_file():
                    shutil.move(str(r.out / name), str(folder / name))
            drawing_report = {key: r.report[key] for key in DRAWING_KEYS if key in r.report}
            rep.write_report(folder / 'report.json', drawing_report)
            r.report.setdefault('drawings', []).append(
                {'drawing': k, 'out': str(folder),
                 'robot_drawing_time_s': r.report.get('robot_drawing_time_s')})
    return rep.EXIT_DRAWN


def _twin_camera(r, rate_hz):
    """The twin's head camera on (rate_hz > 0) or off, through sim_node's parameter."""
    if r.w.camera != 'twin':
        return
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(r.w, 'sim_node')
    if not job.spin_until(r.w, client.services_are_ready, 10.0, r.procs):
        raise StageFailed(rep.EXIT_FAILED, 'sim_node offers no parameter services')
    future = client.set_parameters([Parameter('camera_rate_hz', value=float(rate_hz))])
    if not job.spin_until(r.w, future.done, 10.0, r.procs) or not all(
            res.successful for res in future.result().results):
        raise StageFailed(rep.EXIT_FAILED, f'sim_node did not set camera_rate_hz {rate_hz:g}')


def _stop_head_tracker(r):
    for p in [p for p in r.procs if p.name == 'head_tracker_node']:
        r.report.setdefault('head_tracker_exit_codes', []).append(p.stop())
        r.procs.remove(p)


def _start_head_tracker(r, k):
    from betty_bringup import graph
    p = graph.NodeProcess('betty_vision', 'head_tracker_node',
                          log_dir=r.out / 'logs' / f'drawing_{k}')
    r.procs.append(p.start())


# the keys of report.json that belong to one drawing (--count N: OUT/<k>/report.json)
DRAWING_KEYS = ('faces', 'face_box', 'plan', 'robot_drawing_time_s', 'simulated_execution_s',
                'fidelity_vs_edges', 'fidelity_vs_plan', 'background_ink_fraction',
                'paper8_cost', 'peak_torque', 'collisions')


def _forget_drawing(seen):
    """What one drawing saw, cleared before the next (the stream and the link stay)."""
    seen.edges = seen.edges_t = seen.subject = seen.path = seen.path_t = None
    seen.edges_stamp = None
    seen.path_points, seen.trajectory_duration_s = None, 0.0
    seen.trajectory = seen.trajectory_t = seen.boxes = seen.rejected = None
    seen.hardware_time_s = []


def _stage_trigger(r, k) -> float:
    """--camera: face_edge_node's stream gate sends the line art of drawing k; -> the wall
    time it arrived."""
    w, procs, out, report, progress = r.w, r.procs, r.out, r.report, r.progress
    seen = w.seen
    progress.show(f'camera: waiting for a face (drawing {k} of {r.args.count})', 0.0)
    t_wait = time.monotonic()
    w.watch_camera(True)
    triggered = job.spin_until(w, lambda: seen.edges is not None, r.args.trigger_timeout_s,
                               procs)
    w.watch_camera(False)
    if not triggered:
        where = 'the twin\'s head camera' if w.camera == 'twin' else f'camera {w.camera}'
        frames = 'frames arrived' if seen.frame is not None else 'no frame arrived'
        raise StageFailed(rep.EXIT_NO_FACE, f'{where} saw no face in {r.args.trigger_timeout_s:g}'
                          f' s ({frames}; a face in 3 checks 1 s apart triggers a drawing)')
    job.spin_until(w, lambda: seen.boxes is not None and seen.subject is not None, 2.0, procs)
    report['triggers'].append({
        'drawing': k, 'wall_s': round(seen.edges_t - r.t0, 3),
        'waited_s': round(seen.edges_t - t_wait, 3),
        'stream_checks': seen.face_values.get('stream_checks'),
        'faces_found': seen.face_values.get('faces_found')})
    r.timings[f'trigger_{k}'] = seen.edges_t - t_wait
    progress.stage_done(f'camera: drawing {k} triggered', seen.edges_t - t_wait)
    cv2.imwrite(str(out / 'edges.png'), seen.edges)
    if seen.subject is not None:
        cv2.imwrite(str(out / 'subject.png'), seen.subject.astype(np.uint8) * 255)
    # faces.png: the frame the line art was made of (same stamp), if this job got it too
    frame = next((f for f in reversed(seen.recent_frames)
                  if _stamp(f) == seen.edges_stamp), None)
    report['triggers'][-1]['faces_png'] = ('the frame drawn' if frame is not None
                                           else 'a later frame')
    if frame is None and seen.frame is None:  # a busy machine drops best-effort frames
        w.watch_camera(True)
        job.spin_until(w, lambda: seen.frame is not None, FRAME_WAIT_S, procs)
        w.watch_camera(False)
    frame = frame if frame is not None else seen.frame
    if frame is not None:
        from betty_vision import image_msg
        try:
            _write_faces(r, image_msg.to_bgr8(frame))
        except image_msg.ImageMessageError:
            pass
    return seen.edges_t


def _stamp(msg) -> tuple:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def _stage_start(r):
    """Every node up and matched."""
    args, w, procs, timings, progress = r.args, r.w, r.procs, r.timings, r.progress
    progress.show('start', 0.0)
    # the photo goes out once, best effort: face_edge_node must have matched this publisher
    # what this job only watches must have matched too: a plan published before the
    # planner matched this job's reader is not delivered to it
    # (matched pairwise: face_edge_node and every observer, recorder and live view)
    readers = 1 + len(job.observer_names(args))
    if not job.spin_until(w, lambda: not w.endpoints_missing()
                          and w.face_pub.get_subscription_count() >= readers
                          and w.edges_sub.get_publisher_count() > 0
                          and w.path_sub.get_publisher_count() > 1    # the planner and this job
                          and not job.endpoints_missing(w, [
                              ('/betty/face_image', 'sub', n) for n in job.observer_names(args)]),
                          args.start_timeout_s, procs):
        missing = w.endpoints_missing() or ['/betty/face_image match']
        running = tuple(getattr(args, 'use_running', ()) or ())
        remote = [n for n in running if any(m.startswith(f'{n} ') for m in missing)]
        if remote:
            raise StageFailed(rep.EXIT_LINK_FAILURE, (
                f'--use-running: no answer from {", ".join(remote)} on ROS domain '
                f'{os.environ.get("ROS_DOMAIN_ID", "0")} after {args.start_timeout_s:g} s '
                '(is it running, on the same ROS_DOMAIN_ID, with ROS_AUTOMATIC_DISCOVERY_RANGE '
                'SUBNET on both machines?)'))
        raise StageFailed(rep.EXIT_FAILED, f'nodes not up after {args.start_timeout_s} s: '
                          f'waiting for {missing}')
    # Discovery is pairwise: this process seeing every endpoint does not mean the nodes
    # have matched each other yet, and a reliable volatile message sent before that is lost.
    settle_until = time.monotonic() + args.discovery_settle_s
    job.spin_until(w, lambda: time.monotonic() > settle_until, args.discovery_settle_s + 1, procs)
    if w.hardware == 'sim' and not w.plan_only:
        _call_trigger(w, w.clear_client, 'clear', procs)    # a clean sheet for this drawing
    timings['start'] = time.monotonic() - r.t0
    progress.stage_done('start', timings['start'])


def _stage_face(r, photo) -> float:
    """One photo triggers one drawing: -> the wall time it was sent."""
    from betty_vision import image_msg
    w, procs, out, report, timings, progress = r.w, r.procs, r.out, r.report, r.timings, r.progress
    seen = w.seen
    msg = image_msg.fill_message(Image(), photo, 'bgr8')
    msg.header.frame_id = 'camera'
    t_photo = time.monotonic()
    w.face_pub.publish(msg)
    progress.show('face', 0.0)
    answered = job.spin_until(w, lambda: seen.edges is not None or seen.no_face
                              or seen.no_such_face, 30.0, procs)
    # the face boxes come in face_edge_node's status, next to the line art
    job.spin_until(w, lambda: seen.boxes is not None or seen.no_face, 2.0, procs)
    _write_faces(r, photo)
    if seen.no_such_face:
        count = len(seen.boxes or [])
        raise StageFailed(rep.EXIT_NO_FACE, f'no face {r.args.face} in {report["image"]}: it '
                          f'has {count} face{"" if count == 1 else "s"} (faces.png numbers '
                          'them; --face 1 is the largest)')
    if seen.no_face:
        raise StageFailed(rep.EXIT_NO_FACE, f'no face found in {report["image"]}: '
                          f'{seen.no_face}')
    if not answered:
        raise StageFailed(rep.EXIT_FAILED, 'face_edge_node did not answer within 30 s')
    timings['face'] = seen.edges_t - t_photo
    progress.stage_done('face', timings['face'])
    cv2.imwrite(str(out / 'edges.png'), seen.edges)
    # the sitter's mask goes out with the line art; give it a moment to arrive
    job.spin_until(w, lambda: seen.subject is not None, 2.0, procs)
    if seen.subject is not None:
        cv2.imwrite(str(out / 'subject.png'), seen.subject.astype(np.uint8) * 255)
    return t_photo


def _stage_plan(r):
    """The planner's path, not empty."""
    w, procs, timings, progress = r.w, r.procs, r.timings, r.progress
    seen = w.seen
    progress.show('plan', 0.0)
    if not job.spin_until(w, lambda: seen.path is not None, 30.0, procs):
        raise StageFailed(rep.EXIT_FAILED, 'path_planner_node sent no plan within 30 s')
    timings['plan'] = seen.path_t - seen.edges_t
    r.progress.stage_done('plan', timings['plan'])
    if not len(seen.path_points):
        raise StageFailed(rep.EXIT_FAILED, 'the edge image gave an empty plan: nothing to draw')


def _stage_ik(r, t_photo) -> float:
    """ik_node's trajectory for the path: -> its duration [s]."""
    w, procs, report, timings, progress = r.w, r.procs, r.report, r.timings, r.progress
    seen = w.seen
    progress.show('ik', 0.0)
    # under load ik_node may not have matched the planner yet when the path goes out (it
    # then reaches this node only): unanswered, it is sent again
    ask_ik = job.AskAgain(lambda: w.path_pub.publish(seen.path), IK_WAIT_S, IK_ASKS,
                          what='a trajectory from ik_node for the path')
    report['sent_again'] = {'path': 0, 'trajectory': 0}

    def answered():
        return seen.trajectory is not None or seen.rejected

    if not job.spin_until(w, answered, IK_WAIT_S * IK_ASKS, procs,
                          on_tick=lambda: ask_ik.tick(answered())):
        raise StageFailed(rep.EXIT_FAILED, f'ik_node sent no trajectory within '
                          f'{IK_ASKS * IK_WAIT_S:.0f} s')
    report['sent_again']['path'] = ask_ik.sent - 1
    if seen.rejected:
        raise StageFailed(rep.EXIT_FAILED, f'ik_node rejected the plan: {seen.rejected}')
    timings['ik'] = seen.trajectory_t - seen.path_t
    progress.stage_done('ik', timings['ik'])
    timings['photo_to_trajectory'] = seen.trajectory_t - t_photo
    duration_s = seen.trajectory_duration_s
    return duration_s


def _stage_execute(r, duration_s):
    """The hardware runs the trajectory to its end."""
    args, w, procs, report, timings, progress = (r.args, r.w, r.procs,
                                                 r.report, r.timings, r.progress)
    seen = w.seen
    t_exec = time.monotonic()
    link_lost = {'since': None}
    ask_hw = job.AskAgain(lambda: w.traj_pub.publish(seen.trajectory), START_WAIT_S,
                          what=f'{w.hardware}_node taking the trajectory')

    def taken():
        # sim_node and bridge_node count the trajectories they have taken
        return (float(seen.progress.get('trajectories', 0)) > r.trajectories_before
                and seen.progress_t is not None and seen.progress_t > seen.trajectory_t)

    def tick():
        if seen.refused and seen.refused_t > seen.trajectory_t and not taken():
            raise StageFailed(rep.EXIT_FAILED, f'{w.hardware}_node refused the trajectory: '
                              f'{seen.refused}')
        p = seen.progress
        fraction = float(p.get('progress', 0.0)) if taken() else 0.0
        robot_left_s = p.get('eta_s') if taken() else duration_s
        robot_left_s = robot_left_s if isinstance(robot_left_s, float) else None
        wall_left = (rep.wall_left_s(duration_s - robot_left_s, robot_left_s,
                                     time.monotonic() - t_exec)
                     if robot_left_s is not None else None)
        progress.show('execute', fraction, robot_left_s, wall_left)
        up = job.link_up(seen.link)
        ask_hw.tick(taken(), allowed=up)
        if w.hardware == 'bridge':
            if not up:
                link_lost['since'] = link_lost['since'] or time.monotonic()
                if time.monotonic() - link_lost['since'] > args.link_timeout_s:
                    raise StageFailed(rep.EXIT_LINK_FAILURE,
                                      f'serial link to {args.port} down for more than '
                                      f'{args.link_timeout_s} s: {seen.link.get("message")}')
            else:
                link_lost['since'] = None

    def finished():
        p = seen.progress
        done = p.get('done') in (True, 1.0, 'True', 'true')
        started = float(p.get('trajectories', 1)) > r.trajectories_before   # counted: taken
        return done and started and seen.progress_t > seen.trajectory_t

    budget_s = args.execute_timeout_s or max(120.0, 3.0 * duration_s + 60.0)
    if not job.spin_until(w, finished, budget_s, procs, on_tick=tick):
        raise StageFailed(rep.EXIT_LINK_FAILURE if w.hardware == 'bridge' else rep.EXIT_FAILED,
                          f'trajectory not finished within {budget_s:.0f} s '
                          f'(progress {seen.progress.get("progress", 0.0)})')
    progress.show('execute', 1.0, 0.0, 0.0)
    timings['execute'] = time.monotonic() - t_exec
    progress.stage_done('execute', timings['execute'])
    report['sent_again']['trajectory'] = ask_hw.sent - 1


def _stage_save(r, duration_s):
    """The twin saves its sheet; the report is filled in."""
    args, w, procs, out, report, timings, progress = (r.args, r.w, r.procs,
                                                      r.out, r.report, r.timings, r.progress)
    seen = w.seen
    t_save = time.monotonic()
    progress.show('save', 0.0)
    if w.hardware == 'sim':
        _call_save(w, procs)
    if 'sim_node' in (getattr(args, 'use_running', ()) or ()):
        _write_remote_sheet(w, procs, out, report)
    timings['save'] = time.monotonic() - t_save
    timings['total'] = time.monotonic() - r.t0
    _fill_report(report, seen, out, duration_s, args)
    progress.stage_done('save', timings['save'])


def _write_remote_sheet(w, procs, out, report):
    """A twin on another machine wrote its pictures there: drawing.png here is its last
    /betty/sheet_image (sent within SHEET_WAIT_S of the last ink), the same raster."""
    from betty_vision import image_msg
    t_done = time.monotonic()
    job.spin_until(w, lambda: time.monotonic() - t_done > SHEET_WAIT_S, SHEET_WAIT_S + 1, procs)
    if w.seen.sheet is None:
        raise StageFailed(rep.EXIT_FAILED, 'the remote sim_node sent no /betty/sheet_image')
    cv2.imwrite(str(out / 'drawing.png'), image_msg.to_gray8(w.seen.sheet))
    report['drawing_source'] = '/betty/sheet_image of the remote sim_node'


def _stage_estimate(r):
    """--plan-only: the robot time of the plan, timed as ik_node times it (from pose home,
    where the twin and the robot start), and the plan's numbers in the report."""
    from betty_kinematics import trajectory
    w, procs, out, report, timings = r.w, r.procs, r.out, r.report, r.timings
    t0 = time.monotonic()
    points = w.seen.path_points
    try:
        report['estimated_robot_time_s'] = trajectory.estimate_duration_s(points)
    except trajectory.PlanError as exc:
        raise StageFailed(rep.EXIT_FAILED, f'ik_node would refuse this plan: {exc}') from exc
    report['plan'] = _plan_summary(points)
    # the planner writes plan.svg right after it sends the path
    job.spin_until(w, (out / 'plan.svg').is_file, 5.0, procs)
    timings['estimate'] = time.monotonic() - t0
    timings['total'] = time.monotonic() - r.t0
    r.progress.stage_done('estimate', timings['estimate'])


def _write_faces(r, photo):
    """faces.png: the photo with every face box numbered, the one drawn in green."""
    boxes = r.w.seen.boxes or []
    chosen = r.args.face - 1 if r.args.face - 1 < len(boxes) else None
    cv2.imwrite(str(r.out / 'faces.png'), rep.faces_picture(photo, boxes, chosen))
    r.report['faces'] = [list(b) for b in boxes]
    r.report['face_box'] = list(boxes[chosen]) if chosen is not None else None


def _path_points(raw) -> np.ndarray:
    """A serialized Path -> (N, 3) poses [m]."""
    from rclpy.serialization import deserialize_message

    from betty_ros import cdr
    decoded = cdr.path_from_cdr(raw)
    if decoded is not None:
        return decoded[2]
    path = deserialize_message(raw, Path)
    return np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                     for p in path.poses], dtype=float).reshape(-1, 3)


def _plan_summary(points) -> dict:
    from betty_description import default
    from betty_vision import drawing_path
    from betty_vision import metrics
    strokes = drawing_path.strokes_from_points(points, default())
    summary = metrics.summary(strokes)
    return {'strokes': len(strokes), 'pen_down_mm': summary.get('pen_down_mm'),
            'pen_up_mm': summary.get('pen_up_mm'), 'poses': len(points)}


def _duration_s(raw) -> float:
    """A serialized JointTrajectory -> the time_from_start of its last point [s]."""
    from rclpy.serialization import deserialize_message

    from betty_ros import cdr
    decoded = cdr.trajectory_from_cdr(raw)
    if decoded is not None:
        return float(decoded[1][-1]) if len(decoded[1]) else 0.0
    trajectory = deserialize_message(raw, JointTrajectory)
    if not trajectory.points:
        return 0.0
    t = trajectory.points[-1].time_from_start
    return t.sec + 1e-9 * t.nanosec


def _call_save(w, procs):
    _call_trigger(w, w.save_client, 'save', procs)


def _call_trigger(w, client, what, procs):
    """Call sim_node's ~/save or ~/clear; StageFailed if it is missing or fails."""
    if not job.spin_until(w, client.service_is_ready, 10.0, procs):
        raise StageFailed(rep.EXIT_FAILED, f'sim_node offers no /sim_node/{what} service')
    result = job.call(w, client, Trigger.Request(), procs)
    if result is None or not result.success:
        message = result.message if result is not None else 'no answer in 60 s'
        raise StageFailed(rep.EXIT_FAILED, f'sim_node could not {what} the sheet: {message}')


def _fill_report(report, seen, out, duration_s, args):
    from betty_description import default
    from betty_kinematics import fk
    from betty_kinematics import ik
    from betty_vision import drawing_path
    from betty_vision import metrics
    from betty_vision import planner
    model = default()
    points = seen.path_points
    strokes = drawing_path.strokes_from_points(points, model)
    report['plan'] = _plan_summary(points)
    report['robot_drawing_time_s'] = duration_s          # the trajectory's own length
    running = [t for state, t in seen.hardware_time_s if state == 'running']
    if running:   # what the twin took, settling included (simulated seconds)
        report['simulated_execution_s'] = seen.hardware_time_s[-1][1] - running[0]
    px_per_mm = args.px_per_mm
    area = model.drawing_area
    sheet_mm = (1000.0 * area.width_m, 1000.0 * area.height_m)
    plan_raster = metrics.rasterize(strokes, sheet_mm, px_per_mm)
    mapping = planner.SheetMapping.fit(area, seen.edges.shape)
    edge_raster = metrics.points_raster(planner.edge_points_mm(seen.edges, mapping), sheet_mm,
                                        px_per_mm)
    if seen.joint_samples:
        # the robot has no eye on the sheet: draw what its servos report the pen did
        names = model.arm_joint_names('right')
        q = np.array([[s[n] for n in names] for s in seen.joint_samples
                      if all(n in s for n in names)])
        ink = rep.ink_from_joint_samples(q, model, fk, drawing_path.torso_to_sheet)
        cv2.imwrite(str(out / 'drawing.png'),
                    255 - metrics.rasterize(ink, sheet_mm, px_per_mm))
        report['drawing_source'] = 'servo Present Position reports (FK of /joint_states)'
    drawing_file = out / 'drawing.png'
    drawing = (cv2.imread(str(drawing_file), cv2.IMREAD_GRAYSCALE)
               if drawing_file.is_file() else None)
    if drawing is not None:
        ink = _ink_mask(drawing, plan_raster.shape)
        report['fidelity_vs_edges'] = metrics.fidelity(ink, edge_raster, px_per_mm)
        report['fidelity_vs_plan'] = metrics.fidelity(ink, plan_raster, px_per_mm)
        if seen.subject is not None and seen.subject.shape == seen.edges.shape:
            report['background_ink_fraction'] = metrics.background_ink_fraction(
                ink, seen.subject, mapping, px_per_mm, INK_TOLERANCE_MM)
    report['paper8_cost'] = {}
    for protocol in ('full10', 'paper8'):
        q_strokes = rep.quantised_strokes(strokes, model, protocol, drawing_path.sheet_to_torso,
                                          drawing_path.torso_to_sheet, fk, ik)
        raster = metrics.rasterize(q_strokes, sheet_mm, px_per_mm)
        report['paper8_cost'][protocol] = {
            'chamfer_vs_plan_mm': metrics.chamfer_mm(raster, plan_raster, px_per_mm)}
    report['peak_torque'] = rep.peak_torques(seen.efforts, model)
    report['collisions'] = seen.collisions
    report['kernel'] = seen.kernel


def _ink_mask(drawing, shape):
    """drawing.png (dark ink on white, or white ink on black) -> bool ink mask of `shape`."""
    if drawing.shape != shape:
        drawing = cv2.resize(drawing, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    dark_ink = np.median(drawing) > 127
    return drawing < 128 if dark_ink else drawing >= 128
