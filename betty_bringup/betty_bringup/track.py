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

The pure parts (metrics, in-process closed loop, pictures) import no rclpy, so
tests/test_track.py and bench/track.py use them directly.
"""
from __future__ import annotations

import collections
import dataclasses
import math
import os
import pathlib
import time

import cv2
import numpy as np

from betty_bringup import job
from betty_bringup import report as rep

SETTLE_BAND = 0.10          # the bound: |face centre - image centre| / image width
TIGHT_BAND = 0.05           # a second, tighter settling time for the report
SHEET_FRAMES = 12           # frames on the contact sheet
EXIT_TRACKED, EXIT_FAILED, EXIT_NO_FACE = 0, 1, 3


# -- metrics (pure) -------------------------------------------------------------------------
def settling_time_s(times_s, error_frac, band: float):
    """The first frame time from which every frame WITH a face has error < band (frames
    without a face are skipped: a missed detection is not the face leaving); None if the
    last face frame is outside the band or no face was seen."""
    t = np.asarray(times_s, float)
    e = np.array([np.nan if v is None else v for v in error_frac], float)
    seen = ~np.isnan(e)
    if not seen.any():
        return None
    outside = np.nonzero(seen & (e >= band))[0]
    if outside.size == 0:
        return float(t[np.nonzero(seen)[0][0]])
    after = np.nonzero(seen & (np.arange(t.size) > outside[-1]))[0]
    return float(t[after[0]]) if after.size else None


def metrics(times_s, error_frac, band: float = SETTLE_BAND) -> dict:
    """Per-frame (time [s], |error| / width or None) -> settling time and steady error."""
    t = np.asarray(times_s, float)
    e = np.array([np.nan if v is None else v for v in error_frac], float)
    settled = settling_time_s(t, e, band)
    out = {'frames': int(t.size), 'frames_with_face': int(np.sum(~np.isnan(e))),
           'band_frac': band, 'settling_time_s': settled,
           'settling_time_5pct_s': settling_time_s(t, e, TIGHT_BAND),
           'start_s': float(t[0]) if t.size else None,
           'initial_error_frac': None}
    first = np.nonzero(~np.isnan(e))[0]
    if first.size:
        out['initial_error_frac'] = float(e[first[0]])
    if settled is not None:
        after = t >= settled
        steady = e[after & ~np.isnan(e)]
        out.update({
            'steady_frames': int(after.sum()),
            'steady_missed_frames': int(np.sum(after & np.isnan(e))),
            'steady_error_mean_frac': float(steady.mean()),
            'steady_error_rms_frac': float(np.sqrt(np.mean(steady ** 2))),
            'steady_error_p95_frac': float(np.percentile(steady, 95)),
            'steady_error_max_frac': float(steady.max())})
    return out


# -- the loop in one process (pure) ---------------------------------------------------------
@dataclasses.dataclass
class LoopSample:
    t_s: float                       # the frame's sim time
    error_frac: float | None
    error_px: tuple | None
    box: tuple | None
    mode: str
    pan_cmd_rad: float
    tilt_cmd_rad: float
    pan_rad: float                   # measured at the frame
    tilt_rad: float
    detect_s: float                  # wall time of face.detect on this frame
    moved: bool                      # a command was sent for this frame


def simulate(photo, duration_s: float = 20.0, rate_hz: float = 15.0, config=None,
             keep_every_s: float = 0.0, still: bool = False):
    """The twin, its head camera, face.detect and the IBVS controller in one process, on sim
    time. A command takes effect `detect_s` (its own measured wall time) after its frame, so
    the loop pays for its vision as the node graph does; the sim waits meanwhile.

    -> (samples: [LoopSample], frames: [(t_s, bgr)] every keep_every_s (0 = none))."""
    os.environ.setdefault('MUJOCO_GL', 'egl')
    from betty_sim.camera_stream import HeadCameraStream
    from betty_sim.sitter import Sitter
    from betty_sim.sitter import SitterPath
    from betty_sim.twin import Twin

    from betty_vision import face
    from betty_vision import head_tracker
    sitter = Sitter.from_file(photo)
    if still:
        sitter.path = SitterPath.from_robot(sitter.robot).still()
    twin = Twin(sitter=sitter, ink=False, contacts=False)
    ctl = head_tracker.HeadTracker.from_robot(twin.robot,
                                              config or head_tracker.TrackerConfig())
    stream = HeadCameraStream(twin, rate_hz)
    chunk_s = 1.0 / twin.settings.rate_hz
    pending = []                                 # (apply at sim time, q)
    samples, frames = [], []
    next_keep = 0.0
    last_box = None
    try:
        while twin.time_s < duration_s:
            twin.advance(chunk_s)
            while pending and pending[0][0] <= twin.time_s + 1e-9:
                _, q = pending.pop(0)
                twin.on_joint_command(list(head_tracker.JOINTS), list(q),
                                      [ctl.config.max_rate_rad_s] * 2)
            if not stream.due():
                continue
            t_s, rgb = stream.grab()
            bgr = np.ascontiguousarray(rgb[:, :, ::-1])
            t0 = time.perf_counter()
            box = head_tracker.choose_face(face.detect(bgr), last_box)
            detect_s = time.perf_counter() - t0
            step = ctl.update(t_s, box)
            last_box = box if box is not None else (
                None if step.mode != head_tracker.HOLD else last_box)
            if step.moved:
                pending.append((t_s + detect_s, step.q_rad.copy()))
            q = twin.joint_state()[0]
            samples.append(LoopSample(
                t_s, step.error_frac,
                None if step.error_px is None else tuple(float(v) for v in step.error_px),
                box, step.mode, float(step.q_rad[0]), float(step.q_rad[1]), float(q[0]),
                float(q[1]), detect_s, step.moved))
            if keep_every_s and t_s + 1e-9 >= next_keep:
                frames.append((t_s, bgr))
                next_keep = t_s + keep_every_s
    finally:
        stream.close()
    return samples, frames


# -- pictures (pure) ------------------------------------------------------------------------
def annotate(bgr, box, error_px, error_frac, t_s, mode) -> np.ndarray:
    """A frame with the image centre (cyan cross), the face box (green) and the centre error
    (arrow from the image centre to the face centre, red) and a caption."""
    img = bgr.copy()
    h, w = img.shape[:2]
    c = (w // 2, h // 2)
    cv2.drawMarker(img, c, (255, 255, 0), cv2.MARKER_CROSS, 30, 2)
    band_px = int(round(SETTLE_BAND * w))
    cv2.circle(img, c, band_px, (255, 255, 0), 1, cv2.LINE_AA)
    if box is not None:
        x, y, bw, bh = (int(v) for v in box)
        cv2.rectangle(img, (x, y), (x + bw, y + bh), (0, 220, 0), 3)
        fc = (int(round(x + bw / 2)), int(round(y + bh / 2)))
        cv2.arrowedLine(img, c, fc, (0, 0, 255), 2, cv2.LINE_AA, tipLength=0.15)
        text = (f't={t_s:5.2f}s err {100 * error_frac:4.1f}% '
                f'({error_px[0]:+.0f},{error_px[1]:+.0f})px')
    else:
        text = f't={t_s:5.2f}s no face ({mode})'
    cv2.rectangle(img, (0, h - 34), (w, h), (0, 0, 0), -1)
    cv2.putText(img, text, (8, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.75, (255, 255, 255), 2,
                cv2.LINE_AA)
    return img


def contact_sheet(tiles, columns: int = 4, tile_width_px: int = 320) -> np.ndarray:
    """Annotated frames -> one grid image (row-major, in time order)."""
    if not tiles:
        raise ValueError('contact sheet: no frames')
    h, w = tiles[0].shape[:2]
    th = int(round(h * tile_width_px / w))
    small = [cv2.resize(t, (tile_width_px, th), interpolation=cv2.INTER_AREA) for t in tiles]
    rows = math.ceil(len(small) / columns)
    sheet = np.full((rows * (th + 4) + 4, columns * (tile_width_px + 4) + 4, 3), 40, np.uint8)
    for k, tile in enumerate(small):
        r, col = divmod(k, columns)
        y, x = 4 + r * (th + 4), 4 + col * (tile_width_px + 4)
        sheet[y:y + th, x:x + tile_width_px] = tile
    return sheet


def plot(rows: dict, path, band: float = SETTLE_BAND, settled_s=None, title: str = ''):
    """rows: t_s, error_frac (None = no face), pan_cmd, tilt_cmd [rad] per frame, and
    joint_t_s, pan, tilt [rad] measured -> a two-panel PNG at `path`."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    t = np.asarray(rows['t_s'], float)
    e = np.array([np.nan if v is None else 100 * v for v in rows['error_frac']], float)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax1.plot(rows['joint_t_s'], rows['pan'], color='tab:blue', label='pan measured')
    ax1.plot(rows['joint_t_s'], rows['tilt'], color='tab:orange', label='tilt measured')
    ax1.plot(t, rows['pan_cmd'], '--', color='tab:blue', lw=1, label='pan command / hold')
    ax1.plot(t, rows['tilt_cmd'], '--', color='tab:orange', lw=1, label='tilt command / hold')
    ax1.set_ylabel('head joint [rad]')
    ax1.legend(loc='upper right', fontsize=8, ncol=2)
    ax1.grid(alpha=0.3)
    ax2.plot(t, e, '.-', ms=3, lw=0.8, color='tab:red', label='|face centre - image centre|')
    missed = np.isnan(e)
    if missed.any():
        ax2.plot(t[missed], np.zeros(missed.sum()), 'x', color='gray', ms=4,
                 label='no face detected')
    ax2.axhline(100 * band, color='k', ls=':', label=f'{100 * band:.0f} % of the width')
    if settled_s is not None:
        ax2.axvline(settled_s, color='tab:green', ls='--',
                    label=f'settled at {settled_s:.2f} s')
    ax2.set_xlabel('sim time [s]')
    ax2.set_ylabel('centre error [% of image width]')
    ax2.set_ylim(bottom=0)
    ax2.legend(loc='upper right', fontsize=8)
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(str(path), dpi=100)
    plt.close(fig)


def pick_frames(frames: list, count: int = SHEET_FRAMES) -> list:
    """`count` frames (t_s, ...) spread evenly over the run (first and last included)."""
    if len(frames) <= count:
        return list(frames)
    idx = np.unique(np.round(np.linspace(0, len(frames) - 1, count)).astype(int))
    return [frames[i] for i in idx]


# -- the job (ROS) ----------------------------------------------------------------------------
def _num(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def run(args) -> tuple:
    """The `betty track` job; -> (exit code, one-line reason)."""
    import rclpy

    from betty_bringup import graph
    from betty_vision import data as vision_data
    from betty_vision import middleware
    photo = pathlib.Path(args.photo) if args.photo else vision_data.path()
    if cv2.imread(str(photo), cv2.IMREAD_COLOR) is None:
        return 2, f'cannot read a photo from {photo}'
    if not (args.duration_s > 0 and args.rate_hz > 0):
        return 2, (f'--duration-s and --rate-hz must be > 0, got {args.duration_s}, '
                   f'{args.rate_hz}')
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return 2, f'cannot create --out {out}: {exc}'
    for stale in ('contact_sheet.png', 'track_plot.png', 'track.json'):
        (out / stale).unlink(missing_ok=True)
    middleware.configure_large_images()         # camera-size frames between processes
    os.environ.setdefault('MUJOCO_GL', 'egl')
    tracker_params = {'gain_per_s': args.gain_per_s, 'deadband_frac': args.deadband_frac,
                      'max_rate_rad_s': args.max_rate_rad_s,
                      'lost_timeout_s': args.lost_timeout_s}
    specs = [('betty_sim', 'sim_node', {'real_time_factor': 1.0, 'sitter': str(photo),
                                        'camera_rate_hz': float(args.rate_hz),
                                        'output_dir': str(out)}),
             ('betty_vision', 'head_tracker_node', tracker_params)]
    procs = [graph.NodeProcess(pkg, name, params=params, log_dir=out / 'logs')
             for pkg, name, params in specs]
    report = {'photo': str(photo), 'duration_s': args.duration_s, 'rate_hz': args.rate_hz,
              'tracker': tracker_params, 'real_time_factor': 1.0}
    t0 = time.monotonic()
    for p in procs:
        p.start()
    rclpy.init()
    watcher = None
    code, reason = EXIT_FAILED, 'not run'
    try:
        watcher = _make_watcher(args)
        code, reason = _follow(args, watcher, procs, out, report, t0)
    except KeyboardInterrupt:
        code, reason = 130, 'interrupted'
    finally:
        if watcher is not None:
            watcher.destroy_node()
        rclpy.try_shutdown()
        report['node_exit_codes'] = graph.stop_all(procs)
        report['exit'] = {'code': code, 'reason': reason}
        report['wall_s'] = time.monotonic() - t0
        rep.write_report(out / 'track.json', report)
    return code, reason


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
            self.keep_every_s = args.duration_s / (2 * SHEET_FRAMES)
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
            return EXIT_FAILED, (f'nodes not up after {args.start_timeout_s} s: waiting for '
                                 f'{w.missing() or "camera frames"}')
        report['start_wall_s'] = time.monotonic() - t0
        result = job.call(w, w.reset_client, Trigger.Request(), procs, per_try_s=3.0)
        if result is None or not result.success:
            return EXIT_FAILED, 'sim_node did not reset'
        w.recording = True
        t_run = time.monotonic()
        budget_s = 3.0 * args.duration_s + 30.0
        if not job.spin_until(w, lambda: w.sim_time_s() >= args.duration_s, budget_s, procs):
            return EXIT_FAILED, (f'the twin reached {w.sim_time_s():.1f} s of sim time in '
                                 f'{budget_s:.0f} s wall')
        run_wall_s = time.monotonic() - t_run
    except job.StageFailed as exc:
        return exc.code, str(exc)
    rows = sorted((r for r in w.rows if _num(r.get('stamp_s')) is not None
                   and _num(r['stamp_s']) <= args.duration_s),
                  key=lambda r: _num(r['stamp_s']))
    if not rows:
        return EXIT_FAILED, 'head_tracker_node reported no frame'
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
        return EXIT_NO_FACE, (f'no face seen in {len(rows)} frames: the head stayed still '
                              f'(pan moved {pan_travel:.4f} rad, tilt {tilt_travel:.4f} rad)')
    if m['settling_time_s'] is None:
        return EXIT_FAILED, (f'not settled: the face was {100 * err[-1]:.1f} % of the width '
                             f'off centre at the end' if err[-1] is not None
                             else 'not settled: the face was lost at the end')
    return EXIT_TRACKED, (f'settled in {m["settling_time_s"]:.2f} s; steady error mean '
                          f'{100 * m["steady_error_mean_frac"]:.1f} %, max '
                          f'{100 * m["steady_error_max_frac"]:.1f} % of the width; '
                          f'{report["loop"]["frames_processed_per_sim_s"]:.1f} frames/s')
