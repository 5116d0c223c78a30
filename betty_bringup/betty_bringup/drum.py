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
arrival. Exit codes: report.JOB_REASONS['drum'] and report.COMMON_REASONS.
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from betty_bringup import job
from betty_bringup import report as rep
from betty_bringup.drum_scoring import plot_timing
from betty_bringup.drum_scoring import render_wav
from betty_bringup.drum_scoring import robot_hits
from betty_bringup.drum_scoring import score
from betty_bringup.job import StageFailed

START_WAIT_S = 8.0         # the hardware reports a trajectory it took within ~1 s
OUTPUTS = ('hits.json', 'timing.png', 'hits.wav')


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


def _node_specs(args, out, hardware) -> list:
    specs = [('betty_kinematics', 'drum_node', {})]
    if hardware == 'sim':
        specs.append(('betty_sim', 'sim_node', {'real_time_factor': float(args.real_time_factor),
                                                'viewer': getattr(args, 'viewer', False),
                                                'drums': True, 'output_dir': str(out)}))
    else:
        specs.append(('betty_bridge', 'bridge_node', {'port': args.port}))
    return specs


def run(args) -> tuple:
    """The whole job; -> (exit code, one-line reason), printed by cli.py."""
    from betty_kinematics import drum_pattern
    pattern_path = pathlib.Path(args.pattern).expanduser().resolve()
    try:
        pattern = drum_pattern.load(pattern_path)
    except drum_pattern.PatternError as exc:
        return rep.EXIT_BAD_ARGUMENTS, str(exc)
    hardware = 'bridge' if args.robot else 'sim'
    port_problem = job.serial_port_problem(args.port) if args.robot else ''
    if port_problem:                                          # before any stage runs
        return rep.EXIT_LINK_FAILURE, port_problem
    out = pathlib.Path(args.out)
    progress = job.Progress()
    result = {'pattern': str(pattern_path), 'hardware': hardware, 'bpm': pattern.bpm,
              'swing': pattern.swing, 'notes_in_pattern': len(pattern.notes)}
    return job.run_job('drum', out, result, 'hits.json', OUTPUTS,
                       _node_specs(args, out, hardware), lambda: DrumWatcher(hardware),
                       lambda w, procs: _play(args, w, procs, pattern_path, out, result,
                                              progress), progress,
                       domain_id=getattr(args, 'ros_domain_id', None),
                       **job.observer_options(args))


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
            return rep.EXIT_NOTHING, (f'{len(lines)} notes too close together (first: '
                                     f'{lines[0]})')
        raise StageFailed(rep.EXIT_BAD_ARGUMENTS, f'drum_node rejected the pattern: '
                          f'{seen.rejected}')
    _execute(args, w, procs, seen.plan, seen.plan_t, result, progress)
    return _save(w, seen.plan, pattern_path, out, result, progress)


def _execute(args, w, procs, plan, t_plan, result, progress):
    """The hardware plays the planned trajectory to its end."""
    seen = w.seen
    duration_s = float(plan['duration_s'])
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


def _save(w, plan, pattern_path, out, result, progress):
    """Score the hits; timing.png and hits.wav; -> (exit code, reason)."""
    seen = w.seen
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
    return rep.EXIT_DONE, (f'{s["hit"]}/{s["planned"]} notes hit, {s["missed"]} missed, '
                         f'{s["extra"]} extra, median timing error '
                         f'{s.get("median_error_ms", math.nan)} ms')
