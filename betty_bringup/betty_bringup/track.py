"""`betty track`: the head keeps the sitter's face in view (visual servoing, paper §4.5).

    betty track [PHOTO] --out DIR [--duration-s 20] [--rate-hz 15]

Runs sim_node (the twin with the sitter: PHOTO on a board moving on the scripted path of
betty.yaml `sitter`, and the head camera on /camera/image_raw at --rate-hz of sim time, real
time factor 1) and head_tracker_node as their own processes, as `ros2 run` would. It resets
the twin once both are up (sim time 0: head at home, the face off centre), follows the
tracker's per-frame /diagnostics, /joint_states and the camera stream for --duration-s of sim
time, and writes to DIR:
  contact_sheet.png   frames of the head camera, face box, image centre and centre error
  track_plot.png      pan/tilt (commanded and measured) and the centre error over time
  track.json          settling time, steady error, loop rate, per-frame vision time, params
Exit codes: 0 tracked (the face stayed within `--bound` of the width after settling), 3 no
face was ever seen (the head stayed still; how still is in track.json), 1 anything else
(not settled, a node died, no frames).

The pure parts (metrics, pictures) are in track_analysis; the whole loop in one process
(no graph) is tests/track_loop.py.
"""
from __future__ import annotations

import collections
import pathlib
import time

import cv2
import numpy as np

from betty_bringup import job
from betty_bringup import report as rep
from betty_bringup import track_analysis
from betty_bringup.track_analysis import annotate
from betty_bringup.track_analysis import contact_sheet
from betty_bringup.track_analysis import metrics
from betty_bringup.track_analysis import pick_frames
from betty_bringup.track_analysis import plot

SETTLE_BAND = track_analysis.SETTLE_BAND


# -- the job (ROS) ----------------------------------------------------------------------------
def _num(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


OUTPUTS = ('contact_sheet.png', 'track_plot.png', 'track.json')


def run(args) -> tuple:
    """The `betty track` job; -> (exit code, one-line reason), printed by cli.py."""
    from betty_vision import data as vision_data
    from betty_vision import middleware
    photo = pathlib.Path(args.photo) if args.photo else vision_data.path()
    if cv2.imread(str(photo), cv2.IMREAD_COLOR) is None:
        return rep.EXIT_BAD_ARGUMENTS, f'cannot read a photo from {photo}'
    if not (args.duration_s > 0 and args.rate_hz > 0):
        return rep.EXIT_BAD_ARGUMENTS, (f'--duration-s and --rate-hz must be > 0, got '
                                        f'{args.duration_s}, {args.rate_hz}')
    out = pathlib.Path(args.out)
    tracker_params = {'gain_per_s': args.gain_per_s, 'deadband_frac': args.deadband_frac,
                      'max_rate_rad_s': args.max_rate_rad_s,
                      'lost_timeout_s': args.lost_timeout_s}
    specs = [('betty_sim', 'sim_node', {'real_time_factor': 1.0, 'sitter': str(photo),
                                        'camera_rate_hz': float(args.rate_hz),
                                        'viewer': getattr(args, 'viewer', False),
                                        'output_dir': str(out)}),
             ('betty_vision', 'head_tracker_node', tracker_params)]
    report = {'photo': str(photo), 'duration_s': args.duration_s, 'rate_hz': args.rate_hz,
              'tracker': tracker_params, 'real_time_factor': 1.0}
    t0 = time.monotonic()
    # camera-size frames between processes: the large-image profile, before the nodes start
    return job.run_job('track', out, report, 'track.json', OUTPUTS, specs,
                       lambda: _make_watcher(args),
                       lambda w, procs: _follow(args, w, procs, out, report, t0),
                       before_start=middleware.configure_large_images,
                       domain_id=getattr(args, 'ros_domain_id', None),
                       **job.observer_options(args))


def _make_watcher(args):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    class TrackWatcher(Node):
        """Listens to the tracker, the joints and the camera; resets the twin once."""

        def __init__(self):
            super().__init__('betty_track')
            self.recording = False
            self.rows, self.joints, self.frames = [], [], {}
            self.recent = collections.OrderedDict()     # stamp -> the last frames (2 s)
            self.camera_frames = 0
            self.keep_every_s = args.duration_s / (2 * track_analysis.SHEET_FRAMES)
            self.next_keep = 0.0
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
            self.create_subscription(JointState, '/joint_states', self._on_joints, 50)
            self.create_subscription(Image, '/camera/image_raw', self._on_frame,
                                     qos_profile_sensor_data)
            self.reset_client = self.create_client(Trigger, '/sim_node/reset')

        def _on_diag(self, msg):
            for status in msg.status:
                if status.name.startswith('head_tracker_node') and self.recording:
                    v = job.diagnostic_values(status)
                    if 'stamp_s' in v and 'mode' in v:
                        self.rows.append(v)
                        self._keep(round(float(v['stamp_s']), 4))

        def _keep(self, stamp):
            # the contact sheet shows frames the tracker processed, with its own box
            if stamp + 1e-9 >= self.next_keep and stamp in self.recent:
                from betty_vision import image_msg
                self.frames[stamp] = image_msg.to_bgr8(self.recent[stamp])
                self.next_keep = stamp + self.keep_every_s

        def _on_joints(self, msg):
            if not self.recording:
                return
            pos = dict(zip(msg.name, msg.position))
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            self.joints.append((t, pos.get('head_pan', 0.0), pos.get('head_tilt', 0.0)))

        def _on_frame(self, msg):
            self.camera_frames += 1
            if not self.recording:
                return
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            self.recent[round(t, 4)] = msg
            while len(self.recent) > 2 * max(1, int(args.rate_hz)):
                self.recent.popitem(last=False)

        def sim_time_s(self):
            return self.joints[-1][0] if self.joints else 0.0

        def missing(self):
            wanted = [('/camera/image_raw', 'pub', 'sim_node'),
                      ('/camera/image_raw', 'sub', 'head_tracker_node'),
                      ('/betty/joint_command', 'pub', 'head_tracker_node'),
                      ('/betty/joint_command', 'sub', 'sim_node')]
            out = []
            for topic, kind, node in wanted:
                infos = (self.get_subscriptions_info_by_topic(topic) if kind == 'sub'
                         else self.get_publishers_info_by_topic(topic))
                if node not in {i.node_name for i in infos}:
                    out.append(f'{node} {kind} {topic}')
            return out

    return TrackWatcher()


def _follow(args, w, procs, out, report, t0) -> tuple:
    from std_srvs.srv import Trigger
    try:
        if not job.spin_until(w, lambda: not w.missing() and w.camera_frames > 0
                           and w.reset_client.service_is_ready(), args.start_timeout_s, procs):
            return rep.EXIT_FAILED, (f'nodes not up after {args.start_timeout_s} s: waiting for '
                                 f'{w.missing() or "camera frames"}')
        report['start_wall_s'] = time.monotonic() - t0
        result = job.call(w, w.reset_client, Trigger.Request(), procs, per_try_s=3.0)
        if result is None or not result.success:
            return rep.EXIT_FAILED, 'sim_node did not reset'
        w.recording = True
        t_run = time.monotonic()
        budget_s = 3.0 * args.duration_s + 30.0
        if not job.spin_until(w, lambda: w.sim_time_s() >= args.duration_s, budget_s, procs):
            return rep.EXIT_FAILED, (f'the twin reached {w.sim_time_s():.1f} s of sim time in '
                                 f'{budget_s:.0f} s wall')
        run_wall_s = time.monotonic() - t_run
    except job.StageFailed as exc:
        return exc.code, str(exc)
    return _analyse(args, w, out, report, run_wall_s)


def _analyse(args, w, out, report, run_wall_s) -> tuple:
    """Metrics, pictures and the verdict from what the watcher recorded."""
    rows = sorted((r for r in w.rows if _num(r.get('stamp_s')) is not None
                   and _num(r['stamp_s']) <= args.duration_s),
                  key=lambda r: _num(r['stamp_s']))
    if not rows:
        return rep.EXIT_FAILED, 'head_tracker_node reported no frame'
    t = [_num(r['stamp_s']) for r in rows]
    err = [_num(r.get('error_frac')) for r in rows]
    m = metrics(t, err, args.bound)
    joints = np.array(w.joints) if w.joints else np.zeros((0, 3))
    sim_span_s = max(t[-1] - t[0], 1e-9)
    detect = np.array([_num(r.get('detect_s')) or 0.0 for r in rows])
    process = np.array([_num(r.get('process_s')) or 0.0 for r in rows])
    report['metrics'] = m
    report['loop'] = {
        'frames_processed': len(rows),
        'frames_processed_per_sim_s': (len(rows) - 1) / sim_span_s,
        'frames_processed_per_wall_s': len(rows) / run_wall_s,
        'camera_rate_hz': args.rate_hz,
        'measured_real_time_factor': w.sim_time_s() / run_wall_s,
        'detect_s_mean': float(detect.mean()), 'detect_s_p95': float(np.percentile(detect, 95)),
        'process_s_mean': float(process.mean())}
    pan_travel = float(np.ptp(joints[:, 1])) if len(joints) else 0.0
    tilt_travel = float(np.ptp(joints[:, 2])) if len(joints) else 0.0
    report['head_travel_rad'] = {'pan': pan_travel, 'tilt': tilt_travel}
    report['commands'] = sum(r.get('moved') == 'True' for r in rows)   # during the run

    # pictures
    boxes = {round(_num(r['stamp_s']), 4): r for r in rows}
    tiles = []
    for ts, bgr in pick_frames(sorted(w.frames.items())):
        r = boxes.get(ts)
        if r is None:
            continue
        box = tuple(int(v) for v in r['face'].split(',')) if r.get('face') else None
        ex, ey = _num(r.get('error_x_px')), _num(r.get('error_y_px'))
        tiles.append(annotate(bgr, box, (ex, ey) if box else None, _num(r.get('error_frac')),
                              ts, r.get('mode', '')))
    if tiles:
        cv2.imwrite(str(out / 'contact_sheet.png'), contact_sheet(tiles))
    plot({'t_s': t, 'error_frac': err,
          'pan_cmd': [_num(r['pan_cmd_rad']) for r in rows],
          'tilt_cmd': [_num(r['tilt_cmd_rad']) for r in rows],
          'joint_t_s': joints[:, 0], 'pan': joints[:, 1], 'tilt': joints[:, 2]},
         out / 'track_plot.png', args.bound, m['settling_time_s'],
         title=f'betty track: {pathlib.Path(report["photo"]).name}, camera {args.rate_hz:g} Hz,'
               f' gain {args.gain_per_s:g}/s')

    if m['frames_with_face'] == 0:
        return rep.EXIT_NOTHING, (f'no face seen in {len(rows)} frames: the head stayed still '
                              f'(pan moved {pan_travel:.4f} rad, tilt {tilt_travel:.4f} rad)')
    if m['settling_time_s'] is None:
        return rep.EXIT_FAILED, (f'not settled: the face was {100 * err[-1]:.1f} % of the width '
                             f'off centre at the end' if err[-1] is not None
                             else 'not settled: the face was lost at the end')
    return rep.EXIT_DONE, (f'settled in {m["settling_time_s"]:.2f} s; steady error mean '
                          f'{100 * m["steady_error_mean_frac"]:.1f} %, max '
                          f'{100 * m["steady_error_max_frac"]:.1f} % of the width; '
                          f'{report["loop"]["frames_processed_per_sim_s"]:.1f} frames/s')
