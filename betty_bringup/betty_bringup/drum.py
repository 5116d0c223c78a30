"""`betty drum PATTERN --out DIR`: Betty plays a drum pattern on the twin (or the robot).

Runs drum_node and sim_node (drums:=true; or bridge_node with --robot) as their own
processes, as `ros2 run` would; sends the pattern file's path on /betty/drum_pattern;
follows /betty/drum_plan, /betty/drum_hits and /diagnostics (sim/trajectory progress);
writes to the output folder:

* hits.json: every planned note (time, pad, arm), its actual hit on the twin (time, pad,
  arm, speed) and the timing error; hits no note explains (extra) and notes without a hit
  (missed); the summary (median / max |error|);
* timing.png: timing error of every note over the pattern, per pad, and a lane view of
  planned vs actual hits;
* hits.wav: the actual hits rendered as drum sounds (numpy synthesis per pad: kick, snare,
  tom, hi-hat), 44.1 kHz 16-bit mono, written with the stdlib `wave` module.

A pattern with notes too close together is reported (every such note, the time it needs and
the time it has) and nothing is played: exit code 3. On the robot (--robot) no pad reports
to Betty (the paper's Wii kit spoke to Hydrogen), so the hits are found in the servos' own
Present Position reports (/joint_states, FK, betty_kinematics.drum_sensing): a hit is the
hand's striking point crossing a pad's surface going down, timed from the trajectory's
arrival. Exit codes: EXIT_REASONS below.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import sys
import time
import wave

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from betty_bringup import graph
from betty_bringup import job
from betty_bringup import report as rep
from betty_bringup.job import StageFailed

EXIT_PLAYED = 0
EXIT_UNPLAYABLE = 3
EXIT_REASONS = {
    EXIT_PLAYED: 'played',
    rep.EXIT_BAD_ARGUMENTS: 'bad arguments, unreadable or invalid pattern',
    EXIT_UNPLAYABLE: 'notes too close together for the arm that must play them: nothing '
                     'played',
    rep.EXIT_LINK_FAILURE: 'robot link failure',
    rep.EXIT_FAILED: 'failed',
    rep.EXIT_INTERRUPTED: 'interrupted (Ctrl-C): every node stopped',
}
MATCH_WINDOW_S = 0.15      # a hit this close to a planned note (same pad) can be its hit
START_WAIT_S = 8.0         # the hardware reports a trajectory it took within ~1 s
SAMPLE_RATE_HZ = 44100
OUTPUTS = ('hits.json', 'timing.png', 'hits.wav')


# -- pure parts: scoring, sound, plot --------------------------------------------------------
def score(plan: dict, hits: list, window_s: float = MATCH_WINDOW_S) -> dict:
    """Match planned notes to actual hits; plan: /betty/drum_plan JSON, hits: the
    /betty/drum_hits records. Times on the trajectory's clock.

    Each note takes the nearest unused hit on its pad within `window_s` (notes in time
    order). Returns {'notes': [...], 'extra': [...], 'summary': {...}}; timing error =
    actual - planned [s].
    """
    unused = list(range(len(hits)))
    rows = []
    for note in sorted(plan['notes'], key=lambda n: n['t_s']):
        best = None
        for i in unused:
            h = hits[i]
            if h['pad'] != note['pad']:
                continue
            err = h['trajectory_t_s'] - note['t_s']
            if abs(err) <= window_s and (best is None or abs(err) < abs(best[1])):
                best = (i, err)
        row = {'planned': {k: note[k] for k in ('index', 't_s', 'pattern_t_s', 'pad', 'arm',
                                                 'speed_m_s', 'velocity', 'source')},
               'actual': None, 'error_s': None, 'right_pad': False}
        if best is not None:
            i, err = best
            unused.remove(i)
            h = hits[i]
            row['actual'] = {'t_s': h['trajectory_t_s'], 'pad': h['pad'], 'arm': h['arm'],
                             'speed_m_s': h['speed_m_s'], 'sim_time_s': h['t_s']}
            row['error_s'] = round(err, 6)
            row['right_pad'] = h['pad'] == note['pad'] and h['arm'] == note['arm']
        rows.append(row)
    extra = [{'t_s': hits[i]['trajectory_t_s'], 'pad': hits[i]['pad'],
              'arm': hits[i]['arm'], 'speed_m_s': hits[i]['speed_m_s']} for i in unused]
    errors = np.array([r['error_s'] for r in rows if r['error_s'] is not None])
    summary = {'planned': len(rows), 'hit': int(len(errors)),
               'missed': sum(r['actual'] is None for r in rows),
               'extra': len(extra),
               'wrong_pad_or_arm': sum(r['actual'] is not None and not r['right_pad']
                                       for r in rows)}
    if len(errors):
        summary.update({'median_error_ms': round(1000 * float(np.median(errors)), 3),
                        'median_abs_error_ms': round(1000 * float(np.median(np.abs(errors))),
                                                     3),
                        'max_abs_error_ms': round(1000 * float(np.max(np.abs(errors))), 3),
                        'mean_speed_m_s': round(float(np.mean(
                            [r['actual']['speed_m_s'] for r in rows if r['actual']])), 4)})
    return {'notes': rows, 'extra': extra, 'summary': summary}


def robot_hits(seen) -> list:
    """Hits in the robot's /joint_states (Seen.joint_samples), on the trajectory's clock:
    the records score() takes."""
    from betty_kinematics import drum_sensing
    if seen.trajectory_t_s is None or len(seen.joint_samples) < 2:
        return []
    samples = sorted(seen.joint_samples)
    t = np.array([s for s, _ in samples])
    keep = np.concatenate([[True], np.diff(t) > 0])
    t = t[keep]
    q = np.array([p for _, p in samples], float)[keep]
    hits = drum_sensing.hits_from_positions(t, q, seen.joint_names)
    t0 = seen.trajectory_t_s
    return [dict(h, t_s=round(h['t_s'] - t0, 6), trajectory_t_s=round(h['t_s'] - t0, 6))
            for h in hits]


def _voice(pad: str, rate: int, rng) -> np.ndarray:
    """One drum sound, unit peak: kick (falling sine), snare (tone + noise), tom (sine),
    hi-hat (differentiated noise, short); anything else: a click."""
    def t(dur):
        return np.arange(int(dur * rate)) / rate
    name = pad.lower()
    if 'kick' in name or 'bass' in name:
        x = t(0.35)
        phase = 2 * np.pi * (45 * x + (110 / 18.0) * (1 - np.exp(-18 * x)))
        s = np.sin(phase) * np.exp(-x / 0.12)
    elif 'snare' in name:
        x = t(0.25)
        s = 0.45 * np.sin(2 * np.pi * 190 * x) * np.exp(-x / 0.05) \
            + 0.8 * rng.standard_normal(len(x)) * np.exp(-x / 0.07)
    elif 'tom' in name:
        x = t(0.4)
        s = np.sin(2 * np.pi * (110 * x - 20 * x * x)) * np.exp(-x / 0.15)
    elif 'hat' in name or 'hh' in name or 'ride' in name or 'crash' in name:
        x = t(0.12)
        noise = np.diff(rng.standard_normal(len(x) + 1))
        s = noise * np.exp(-x / 0.025)
    else:
        x = t(0.05)
        s = rng.standard_normal(len(x)) * np.exp(-x / 0.01)
    return s / max(1e-9, float(np.max(np.abs(s))))


def render_wav(path, events, rate: int = SAMPLE_RATE_HZ, tail_s: float = 0.6,
               seed: int = 0) -> float:
    """events: [(t_s, pad, gain 0..1)] -> a 16-bit mono WAV at `path`; returns its length
    [s]. Times are shifted so the first event sounds 0.2 s into the file."""
    rng = np.random.default_rng(seed)
    events = sorted(events)
    t0 = (events[0][0] - 0.2) if events else 0.0
    length = ((events[-1][0] - t0) if events else 0.0) + tail_s
    out = np.zeros(int(length * rate) + 1)
    voices = {}
    for t_s, pad, gain in events:
        v = voices.setdefault(pad, _voice(pad, rate, rng))
        start = int(round((t_s - t0) * rate))
        end = min(len(out), start + len(v))
        out[start:end] += gain * v[:end - start]
    peak = float(np.max(np.abs(out))) if len(out) else 0.0
    if peak > 0:
        out *= 0.9 / peak
    pcm = np.round(out * 32767).astype('<i2')
    with wave.open(str(path), 'wb') as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return len(out) / rate


def plot_timing(path, scored: dict, pads: list, title: str) -> None:
    """timing.png: error per note over time (per pad, the +-20 ms band) and the lanes."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    rows = scored['notes']
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True,
                                   gridspec_kw={'height_ratios': [3, 2]})
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    ax1.axhspan(-20, 20, color='0.9', label='+-20 ms')
    ax1.axhline(0, color='0.5', lw=0.8)
    lane = {p: i for i, p in enumerate(pads)}
    for k, pad in enumerate(pads):
        c = colors[k % len(colors)]
        mine = [r for r in rows if r['planned']['pad'] == pad and r['error_s'] is not None]
        if mine:
            ax1.plot([r['planned']['pattern_t_s'] for r in mine],
                     [1000 * r['error_s'] for r in mine], 'o', color=c, ms=5, label=pad)
        planned = [r['planned']['pattern_t_s'] for r in rows if r['planned']['pad'] == pad]
        ax2.plot(planned, [lane[pad]] * len(planned), '|', color='0.3', ms=16, mew=1.5)
        actual = [r['planned']['pattern_t_s'] + r['error_s'] for r in mine]
        ax2.plot(actual, [lane[pad]] * len(actual), 'o', color=c, ms=5)
    missed = [r for r in rows if r['actual'] is None]
    if missed:
        ax2.plot([r['planned']['pattern_t_s'] for r in missed],
                 [lane.get(r['planned']['pad'], -1) for r in missed], 'x', color='red',
                 ms=9, mew=2, label='missed')
    offset = (rows[0]['planned']['t_s'] - rows[0]['planned']['pattern_t_s']) if rows else 0.0
    extra = scored['extra']
    if extra:
        ax2.plot([e['t_s'] - offset for e in extra], [lane.get(e['pad'], -1) for e in extra],
                 '*', color='red', ms=10, label='extra hit')
    s = scored['summary']
    ax1.set_ylabel('timing error [ms] (actual - planned)')
    lim = max(30.0, 1.2 * s.get('max_abs_error_ms', 0.0))
    ax1.set_ylim(-lim, lim)
    ax1.legend(loc='upper right', ncol=len(pads) + 1, fontsize=8)
    ax1.set_title(f'{title}\n{s["hit"]}/{s["planned"]} notes hit, {s["missed"]} missed, '
                  f'{s["extra"]} extra; median error {s.get("median_error_ms", "-")} ms, '
                  f'max |error| {s.get("max_abs_error_ms", "-")} ms', fontsize=10)
    ax2.set_yticks(range(len(pads)))
    ax2.set_yticklabels(pads)
    ax2.set_ylim(-0.7, len(pads) - 0.3)
    ax2.set_xlabel('pattern time [s]')
    ax2.set_ylabel('planned | / actual o')
    if missed or extra:
        ax2.legend(loc='upper right', fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3, axis='x')
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)


# -- the graph -------------------------------------------------------------------------------
@dataclasses.dataclass
class Seen:
    plan: dict | None = None
    plan_t: float | None = None
    rejected: str | None = None
    hits: list = dataclasses.field(default_factory=list)
    progress: dict = dataclasses.field(default_factory=dict)
    progress_t: float | None = None
    link: dict = dataclasses.field(default_factory=dict)
    collisions: dict = dataclasses.field(default_factory=dict)
    trajectory: object = None               # drum_node's JointTrajectory
    trajectory_t_s: float | None = None     # robot: ROS time the trajectory arrived [s]
    joint_names: list = dataclasses.field(default_factory=list)
    joint_samples: list = dataclasses.field(default_factory=list)   # (stamp [s], positions)


class DrumWatcher(Node):
    """In-process observer: publishes the pattern, listens to plan, hits and diagnostics."""

    def __init__(self, hardware: str):
        super().__init__('betty_drum')
        self.hardware = hardware
        self.seen = Seen()
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pattern_pub = self.create_publisher(String, '/betty/drum_pattern', reliable)
        self.create_subscription(String, '/betty/drum_plan', self._on_plan, reliable)
        self.create_subscription(String, '/betty/drum_hits', self._on_hit, 100)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 50)
        self.create_subscription(JointTrajectory, '/betty/joint_trajectory',
                                 self._on_trajectory, reliable)
        # to send the trajectory again if the hardware did not take it (job.AskAgain)
        self.traj_pub = self.create_publisher(JointTrajectory, '/betty/joint_trajectory',
                                              reliable)
        if hardware == 'bridge':
            self.create_subscription(JointState, '/joint_states', self._on_joint_states, 200)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_trajectory(self, msg):
        if self.seen.trajectory is not None:
            return                          # this node's own copy (send_again)
        self.seen.trajectory = msg
        # drum_node stamps 0: bridge_node starts it on arrival, as this node sees it
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.seen.trajectory_t_s = stamp if stamp > 0 else self._now_s()

    def send_again(self):
        """Publish the trajectory again; the robot's clock of it starts now."""
        if self.seen.trajectory is not None:
            self.traj_pub.publish(self.seen.trajectory)
            self.seen.trajectory_t_s = self._now_s()

    def _on_joint_states(self, msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if not self.seen.joint_names:
            self.seen.joint_names = list(msg.name)
        if list(msg.name) == self.seen.joint_names and len(msg.position) == len(msg.name):
            self.seen.joint_samples.append((stamp if stamp > 0 else self._now_s(),
                                            list(msg.position)))

    def _on_plan(self, msg):
        self.seen.plan, self.seen.plan_t = json.loads(msg.data), time.monotonic()

    def _on_hit(self, msg):
        self.seen.hits.append(json.loads(msg.data))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            level = job.diagnostic_level(status)
            if status.name.startswith('drum_node') and level >= 2:
                self.seen.rejected = status.message
            elif status.name == f'{self.hardware}/trajectory':
                self.seen.progress = job.diagnostic_values(status)
                self.seen.progress_t = time.monotonic()
            elif status.name == f'{self.hardware}/collisions':
                self.seen.collisions = dict(job.diagnostic_values(status), message=status.message)
            elif status.name.startswith(self.hardware) and 'link' in status.name:
                self.seen.link = dict(job.diagnostic_values(status), level=level,
                                      message=status.message)

    def endpoints_missing(self) -> list:
        hw = f'{self.hardware}_node'
        wanted = [('/betty/drum_pattern', 'sub', 'drum_node'),
                  ('/betty/drum_plan', 'pub', 'drum_node'),
                  ('/betty/joint_trajectory', 'pub', 'drum_node'),
                  ('/betty/joint_trajectory', 'sub', hw)]
        if self.hardware == 'sim':
            wanted.append(('/betty/drum_hits', 'pub', hw))
        else:
            wanted.append(('/joint_states', 'pub', hw))
        return job.endpoints_missing(self, wanted)


def _start_nodes(args, out, hardware):
    logs = out / 'logs'
    specs = [('betty_kinematics', 'drum_node', {})]
    if hardware == 'sim':
        specs.append(('betty_sim', 'sim_node', {'real_time_factor': float(args.real_time_factor),
                                                'drums': True, 'output_dir': str(out)}))
    else:
        specs.append(('betty_bridge', 'bridge_node', {'port': args.port}))
    procs = [graph.NodeProcess(pkg, name, params=params, log_dir=logs)
             for pkg, name, params in specs]
    for p in procs:
        p.start()
    return procs


def run(args):
    """The whole job; returns (exit code, one-line reason)."""
    from betty_kinematics import drum_pattern
    pattern_path = pathlib.Path(args.pattern).expanduser().resolve()
    try:
        pattern = drum_pattern.load(pattern_path)
    except drum_pattern.PatternError as exc:
        raise StageFailed(rep.EXIT_BAD_ARGUMENTS, str(exc)) from None
    out = pathlib.Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StageFailed(rep.EXIT_BAD_ARGUMENTS, f'cannot create --out {out}: {exc}')
    for stale in OUTPUTS:
        (out / stale).unlink(missing_ok=True)
    os.environ.setdefault('MUJOCO_GL', 'egl')
    hardware = 'bridge' if args.robot else 'sim'
    progress = job.Progress()
    procs = _start_nodes(args, out, hardware)
    rclpy.init()
    watcher = DrumWatcher(hardware)
    result = {'pattern': str(pattern_path), 'hardware': hardware, 'bpm': pattern.bpm,
              'swing': pattern.swing, 'notes_in_pattern': len(pattern.notes)}
    code, reason = rep.EXIT_FAILED, ''
    try:
        code, reason = _play(args, watcher, procs, pattern_path, out, result, progress)
    except StageFailed as exc:
        code, reason = exc.code, str(exc)
    except KeyboardInterrupt:
        code, reason = rep.EXIT_INTERRUPTED, 'interrupted'
    finally:
        progress.done()
        watcher.destroy_node()
        rclpy.try_shutdown()
        result['node_exit_codes'] = graph.stop_all(procs)
        result['exit'] = {'code': code, 'reason': reason}
        (out / 'hits.json').write_text(json.dumps(result, indent=1) + '\n')
    return code, reason


def _play(args, w, procs, pattern_path, out, result, progress):
    seen = w.seen
    progress.show('start', 0.0)
    if not job.spin_until(w, lambda: not w.endpoints_missing(), args.start_timeout_s, procs):
        raise StageFailed(rep.EXIT_FAILED, f'nodes not up after {args.start_timeout_s} s: '
                          f'waiting for {w.endpoints_missing()}')
    settle = time.monotonic() + args.discovery_settle_s
    job.spin_until(w, lambda: time.monotonic() > settle, args.discovery_settle_s + 1, procs)

    progress.show('plan', 0.0)
    w.pattern_pub.publish(String(data=str(pattern_path)))
    if not job.spin_until(w, lambda: seen.plan is not None or seen.rejected, 60.0, procs):
        raise StageFailed(rep.EXIT_FAILED, 'drum_node sent no plan within 60 s')
    job.spin_until(w, lambda: seen.plan is not None, 1.0, procs)
    if seen.plan is not None:
        result['plan'] = {k: seen.plan[k] for k in ('offset_s', 'lead_s', 'duration_s')}
    if seen.plan is None or not seen.plan['ok']:
        if seen.plan is not None:
            result['infeasible'] = seen.plan['infeasible']
            lines = [b['message'] for b in seen.plan['infeasible']]
            print('betty drum: cannot play this pattern, nothing was sent to the arms:\n  '
                  + '\n  '.join(lines), file=sys.stderr)
            return EXIT_UNPLAYABLE, (f'{len(lines)} notes too close together (first: '
                                     f'{lines[0]})')
        raise StageFailed(rep.EXIT_BAD_ARGUMENTS, f'drum_node rejected the pattern: '
                          f'{seen.rejected}')
    plan = seen.plan
    duration_s = float(plan['duration_s'])
    t_plan = seen.plan_t

    ask = job.AskAgain(w.send_again, START_WAIT_S,
                       what=f'{w.hardware}_node taking the trajectory')

    def taken():
        # sim_node and bridge_node count the trajectories they have taken
        return (seen.progress_t is not None and seen.progress_t > t_plan
                and float(seen.progress.get('trajectories', 0)) >= 1)

    def tick():
        p = seen.progress
        progress.show('play', float(p.get('progress', 0.0)), p.get('eta_s'))
        up = job.link_up(seen.link)
        ask.tick(taken() or seen.trajectory is None, allowed=up)

    def finished():
        p = seen.progress
        return (p.get('done') in (True, 1.0, 'True', 'true') and seen.progress_t is not None
                and seen.progress_t > t_plan and float(p.get('trajectories', 0)) >= 1)

    budget_s = args.execute_timeout_s or max(60.0, 3.0 * duration_s + 30.0)
    # sim_node and bridge_node both report sim|bridge/trajectory (progress, done, eta_s)
    if not job.spin_until(w, finished, budget_s, procs, on_tick=tick):
        code = rep.EXIT_LINK_FAILURE if w.hardware == 'bridge' else rep.EXIT_FAILED
        raise StageFailed(code, f'the pattern did not finish within {budget_s:.0f} s '
                          f'(progress {seen.progress.get("progress", 0.0)})')
    result['trajectory_sent_again'] = ask.sent - 1
    # the last hits may still be in flight
    job.spin_until(w, lambda: False, 0.3, procs)
    progress.show('play', 1.0, 0.0)

    progress.show('save', 0.0)
    if w.hardware == 'bridge':
        hits = robot_hits(seen)
        result['hit_source'] = ('servo Present Position reports (FK of /joint_states, '
                                f'{len(seen.joint_samples)} samples)')
    else:
        hits = [h for h in seen.hits if h.get('trajectories', 1) >= 1]
        result['hit_source'] = 'twin pad contacts (/betty/drum_hits)'
    scored = score(plan, hits)
    result.update(scored)
    result['hits_received'] = len(hits)
    if seen.collisions:
        result['collisions'] = {'count': seen.collisions.get('count'),
                                'events': seen.collisions.get('events', '')}
    from betty_description import default
    used = {n['pad'] for n in plan['notes']} | {h['pad'] for h in hits}
    order = default().drum_kit().pad_names
    pads = [p for p in order if p in used] + sorted(used - set(order))
    where = 'on the twin' if w.hardware == 'sim' else 'on the robot (from position reports)'
    plot_timing(out / 'timing.png', scored, pads,
                f'{pattern_path.name}: {result["bpm"]:g} bpm, {where}')
    # loudness: impact speed against the hardest planned strike
    speed = max([float(n['speed_m_s']) for n in plan['notes']] + [1e-6])
    events = [(h['trajectory_t_s'] - plan['offset_s'], h['pad'],
               float(np.clip(h['speed_m_s'] / speed, 0.1, 1.0)))
              for h in hits]
    result['wav_s'] = render_wav(out / 'hits.wav', events)
    progress.show('save', 1.0)
    s = scored['summary']
    return EXIT_PLAYED, (f'{s["hit"]}/{s["planned"]} notes hit, {s["missed"]} missed, '
                         f'{s["extra"]} extra, median timing error '
                         f'{s.get("median_error_ms", math.nan)} ms')
