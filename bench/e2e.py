"""Bench: `betty draw` end to end on the twin, wall time per stage and in total.

    .venv/bin/python bench/e2e.py [--image PATH] [--runs 1] [--out bench/results/e2e.json]
                                  [--against REF] [--stages-only] [--twin-only]
    .venv/bin/python bench/e2e.py --recording-only --runs 4   # -> e2e_recording.json

Runs the real main job (every node its own process, MuJoCo twin at real_time_factor 0) and
reads the stage wall times it records in report.json. Targets (issue 8): photo to
trajectory ready <= 0.5 s; the whole portrait simulated in <= 30 s wall; robot drawing time
of the default portrait <= 90 s (published portrait robots: about 80 s to 25 min). The
anchor for the robot time is that published range; the wall-time targets are ratios of
this run's own stages, so a loaded machine shows up as a slower run, not a wrong one.

The twin's speed while drawing (robot s / execute wall s) is set beside an anchor measured
right after each run in this process: plain `mujoco.mj_step` on the twin's scene for 20 s of
simulated time (real-time factor by wall and by CPU time), so a loaded machine shows as a
lower anchor too; `--twin-only` stops there (no timing comparison, no recording pairs).

Then the same plan (rebuilt in this process by the job's own pipeline and checked against
the job's report: strokes, poses, pen-down length) is timed three ways side by side
(issue 18: <= 0.6 x the old time, <= 42 s): `trajectory.plan` as ik_node runs it
(time-optimal under joint and pen-tip limits, blended lifts), the corner-rule profile with
the defaults of before (`profile='junction'`, 0.5 m/s^2, 4 rad/s^2), and toppra 0.6 (TOPP-RA)
on the very same samples with the same joint speed and acceleration limits and the pen-tip
speed and acceleration along the path, each stretch between two rests on its own.

--against REF also runs the job with the packages of the photo-to-trajectory stages
(betty_kinematics, betty_vision, betty_ros) as they are at git REF, in turns with the
working tree's (run k: this tree first when k is even, REF first when odd), and prints
the stage times of both with their ratio: the anchor of the stage timing, in the same run
on the same machine load. --stages-only leaves out the timing of the same plan and the
recording pairs.

Wall times on this shared 2-core machine follow the load of everything else on it, so the
same comparison is also made in CPU time, which the load hardly changes: the callbacks of
path_planner_node (edge image -> path published) and ik_node (path bytes -> trajectory
published) run in this process on the job's photo, with their real publishers, and the
job's own reading of the path and the trajectory (rclpy's deserializer, in betty_bringup);
the median CPU time of --cpu-repeats runs each, for the tree and for REF (in a process of
its own with REF's packages first on PYTHONPATH).

Last, what the recording costs (issue 19: <= 1.10 x): the job with its recording and with
`--no-record`, in pairs of alternating order: the median wall times, their ratio, the size of
run.mcap, and the CPU seconds of every process of the job (sampled from /proc), which a
loaded machine blurs less than the wall time.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'e2e.json'
RECORDING_RESULTS = REPO / 'bench' / 'results' / 'e2e_recording.json'
TWIN_RESULTS = REPO / 'bench' / 'results' / 'e2e_twin.json'
BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'
STAGES = ('start', 'face', 'plan', 'ik', 'photo_to_trajectory', 'execute', 'save', 'total')
TARGETS = {'photo_to_trajectory': 0.5, 'execute': 30.0}
ROBOT_TIME_TARGET_S = 90.0
PUBLISHED_ROBOTS_S = (80.0, 25 * 60.0)
FAST_TARGET_S = 42.0            # issue 18: the default portrait's plan, robot time
FAST_TARGET_RATIO = 0.6         # of the old timing of the same plan
RECORDING_TARGET_RATIO = 1.10   # issue 19: the job's wall time with its recording / without


def default_plan_points(image):
    """The job's plan of `image` (None: the bundled default photo), rebuilt in process with
    the nodes' defaults -> ((M, 3) poses, frame torso; summary of the plan)."""
    from betty_description import default
    from betty_vision import data
    from betty_vision import drawing_path
    from betty_vision import face
    from betty_vision import metrics
    from betty_vision import planner
    from betty_vision import portrait
    model = default()
    photo = data.load(data.DEFAULT_FACE) if image is None else _read(image)
    box = face.largest(face.detect(photo))
    art = portrait.make(photo, box, portrait.config_for('lines', 'medium'))
    plan = planner.plan(art.line_art, model.drawing_area, planner.PlannerConfig())
    points_m, _ = drawing_path.plan_points(plan.strokes, model)
    summary = metrics.summary(plan.strokes)
    return points_m, {'strokes': len(plan.strokes), 'poses': int(points_m.shape[0]),
                      'pen_down_mm': summary['pen_down_mm']}


def _read(image):
    import cv2
    photo = cv2.imread(str(image), cv2.IMREAD_COLOR)
    if photo is None:
        raise SystemExit(f'cannot read {image}')
    return photo


def toppra_duration_s(traj, params, qd_max):
    """TOPP-RA on the samples of `traj`: each stretch between two rests (speed 0) on its
    own, from rest to rest; the path is [q, s] (s: arc length of the pen tip), so the
    pen-tip speed cap and acceleration along the path are the limits of s."""
    import toppra
    import toppra.algorithm as algorithm
    import toppra.constraint as constraint
    logging.getLogger('toppra').setLevel(logging.ERROR)
    rest = np.flatnonzero(traj.speed_m_s == 0.0)
    total = 0.0
    a_joint = params.joint_accel_rad_s2
    for a, b in zip(rest[:-1], rest[1:]):
        p, q = traj.p_m[a:b + 1], traj.q_rad[a:b + 1]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        keep = np.concatenate([[True], np.diff(s) > 1e-9])
        s, q = s[keep], q[keep]
        if s.size < 2:
            continue
        down = bool(traj.pen_down[a:b + 1].all())
        cap = params.pen_speed_m_s if down else params.travel_speed_m_s
        acc = params.accel_m_s2 if down else params.travel_accel_m_s2
        path = toppra.SplineInterpolator(s, np.column_stack([q, s]))
        vlim = np.vstack([np.column_stack([-qd_max, qd_max]), [[-cap, cap]]])
        alim = np.vstack([np.tile([-a_joint, a_joint], (3, 1)), [[-acc, acc]]])
        solver = algorithm.TOPPRA([constraint.JointVelocityConstraint(vlim),
                                   constraint.JointAccelerationConstraint(alim)], path,
                                  gridpoints=s, parametrizer='ParametrizeConstAccel')
        result = solver.compute_trajectory(0.0, 0.0)
        if result is None:
            raise SystemExit(f'toppra found no parameterization for samples {a}..{b}')
        total += float(result.duration)
    return total


def timing_side_by_side(image, report_plan):
    """New, old and toppra timing of the job's plan -> dict."""
    from betty_description import default
    from betty_kinematics import trajectory
    points_m, plan = default_plan_points(image)
    same = report_plan is None or (
        plan['strokes'] == report_plan.get('strokes') and plan['poses'] ==
        report_plan.get('poses') and abs(plan['pen_down_mm'] - report_plan.get(
            'pen_down_mm', np.nan)) < 1e-6)
    new_params = trajectory.TimingParams()
    old_params = dataclasses.replace(new_params, accel_m_s2=0.5, joint_accel_rad_s2=4.0)
    model = default()
    qd_max = new_params.speed_fraction * model.max_speeds_rad_s(model.arm_joint_names('right'))
    rows = {}
    for name, params, profile in (('new', new_params, 'topp'),
                                  ('old', old_params, 'junction')):
        trajectory.plan(points_m, params=params, profile=profile)           # warm-up
        t0 = time.perf_counter()
        traj = trajectory.plan(points_m, params=params, profile=profile)
        elapsed = time.perf_counter() - t0
        dt = np.diff(traj.t_s)
        drawing = traj.pen_down[:-1] & traj.pen_down[1:]
        ds = np.linalg.norm(np.diff(traj.p_m, axis=0), axis=1)
        rows[name] = {'robot_time_s': traj.duration_s, 'pen_down_s': float(dt[drawing].sum()),
                      'pen_up_s': float(dt[~drawing].sum()), 'samples': len(traj),
                      'plan_wall_s': elapsed,
                      'max_pen_speed_m_s': float((ds / dt)[drawing].max())}
        if name == 'new':
            t0 = time.perf_counter()
            rows['toppra'] = {'robot_time_s': toppra_duration_s(traj, params, qd_max),
                              'plan_wall_s': time.perf_counter() - t0,
                              'samples': len(traj)}
    return {'plan': plan, 'same_plan_as_the_job': same, 'profiles': rows,
            'new_over_old': rows['new']['robot_time_s'] / rows['old']['robot_time_s'],
            'target_s': FAST_TARGET_S, 'target_ratio': FAST_TARGET_RATIO}


AGAINST_PACKAGES = ('betty_kinematics', 'betty_vision', 'betty_ros')


def export_packages(ref, into):
    """The AGAINST_PACKAGES of git `ref` under `into` -> PYTHONPATH that puts them first."""
    import io
    import tarfile
    tar = subprocess.run(['git', '-C', str(REPO), 'archive', ref, *AGAINST_PACKAGES],
                         capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as archive:
        archive.extractall(into, filter='data')
    return ':'.join(str(pathlib.Path(into) / p) for p in AGAINST_PACKAGES)


def node_cpu_s(image, repeats):
    """CPU time [s] of the plan and ik stages' node callbacks on the plan of `image` (median
    of `repeats`), with the modules this process imports -> dict."""
    from nav_msgs.msg import Path
    import rclpy
    from rclpy.serialization import deserialize_message
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image
    from trajectory_msgs.msg import JointTrajectory

    from betty_kinematics import ik_node
    from betty_ros import messages
    from betty_vision import data
    from betty_vision import face
    from betty_vision import image_msg
    from betty_vision import path_planner_node
    from betty_vision import portrait
    photo = data.load(data.DEFAULT_FACE) if image is None else _read(image)
    art = portrait.make(photo, face.largest(face.detect(photo)),
                        portrait.config_for('lines', 'medium')).line_art
    edges_msg = image_msg.fill_message(Image(), art, 'mono8')
    rclpy.init()
    try:
        planner_node = path_planner_node.PathPlannerNode()
        ik = ik_node.IkNode()
        sent = {}

        def keep(publisher, key):
            """The publisher publishes as before and keeps the bytes of what it sent."""
            real = publisher.publish

            def publish(msg):
                sent[key] = msg if isinstance(msg, bytes) else serialize_message(msg)
                real(msg)
            publisher.publish = publish

        keep(planner_node.path_pub, 'path')
        keep(ik.traj_pub, 'trajectory')

        def cpu(fn):
            times = []
            for _ in range(repeats + 1):                   # the first run warms up
                t0 = time.process_time()
                fn()
                times.append(time.process_time() - t0)
            return statistics.median(times[1:])

        out = {'plan: path_planner_node': cpu(lambda: planner_node._on_edges(edges_msg))}
        # stamp 0: ik_node plans every copy (it skips a repeated non-zero stamp)
        raw_path = bytearray(sent['path'])
        raw_path[4:12] = bytes(8)
        raw_path = bytes(raw_path)
        out['plan: the job reads the path'] = cpu(lambda: deserialize_message(raw_path, Path))
        out['ik: ik_node'] = cpu(lambda: ik._on_raw_path(raw_path))
        raw_traj = sent['trajectory']
        out['ik: the job reads the trajectory'] = cpu(
            lambda: deserialize_message(raw_traj, JointTrajectory))
        out['poses'] = messages.path_pose_count(raw_path)
        planner_node.destroy_node()
        ik.destroy_node()
    finally:
        rclpy.try_shutdown()
    return out


def cpu_side_by_side(image, repeats, old_path):
    """node_cpu_s of this tree and, if old_path, of REF (own processes) -> (new, old)."""
    import os
    results = []
    for path in (None, old_path) if old_path else (None,):
        env = dict(os.environ)
        if path:
            env['PYTHONPATH'] = path + (':' + env['PYTHONPATH'] if env.get('PYTHONPATH')
                                        else '')
        cmd = [sys.executable, __file__, '--node-cpu', '--cpu-repeats', str(repeats)]
        cmd += ['--image', str(image)] if image else []
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        if done.returncode != 0:
            raise SystemExit(f'node CPU run failed: {done.stderr[-2000:]}')
        results.append(json.loads(done.stdout.strip().splitlines()[-1]))
    return results[0], (results[1] if old_path else None)


def anchor_rtf(seconds: float = 20.0) -> dict:
    """Plain mj_step on the twin's scene, control held: real-time factor by wall and CPU."""
    import mujoco

    from betty_description import mjcf
    m = mjcf.load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key('home').id)
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(m, d, nstep=int(round(seconds / m.opt.timestep)))
    return {'wall': d.time / (time.perf_counter() - t0), 'cpu': d.time / (time.process_time() - c0)}


def _cpu_s_by_node(pid: int, seen: dict) -> None:
    """Add the CPU seconds (user + system) so far of `pid` and its descendants to `seen`,
    {pid: (name, cpu_s)}; a node's name is its executable (recorder_node, sim_node, ...)."""
    tick_hz = os.sysconf('SC_CLK_TCK')
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            fields = pathlib.Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
            for task in pathlib.Path(f'/proc/{p}/task').iterdir():
                todo += [int(c) for c in (task / 'children').read_text().split()]
            args = pathlib.Path(f'/proc/{p}/cmdline').read_bytes().split(b'\0')
            exe = next((a for a in args if b'/lib/betty_' in a or a.endswith(b'/betty')),
                       args[0])
            # read each time (a node's fork is renamed by its exec), kept once it has exited
            name = os.path.basename(exe.decode()) or seen.get(p, ('', 0))[0]
        except (OSError, ValueError, IndexError):
            continue                                     # gone meanwhile
        seen[p] = (name, (int(fields[11]) + int(fields[12])) / tick_hz)


def one_run(image, out, record=True, pythonpath=None):
    """One `betty draw` -> its report, with the run.mcap size and the CPU seconds of each
    process of the job (sampled every 0.2 s: a node's last 0.2 s may be missed)."""
    cmd = [str(BETTY), 'draw', '--out', str(out)] + ([str(image)] if image else [])
    cmd += [] if record else ['--no-record']
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = pythonpath + (':' + env['PYTHONPATH'] if env.get('PYTHONPATH')
                                          else '')
    seen = {}
    with tempfile.TemporaryFile('w+') as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, text=True,
                                env=env)
        deadline = time.monotonic() + 900
        while proc.poll() is None and time.monotonic() < deadline:
            _cpu_s_by_node(proc.pid, seen)
            time.sleep(0.2)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        err.seek(0)
        stderr = err.read()
    report = json.loads((pathlib.Path(out) / 'report.json').read_text())
    if proc.returncode != 0:
        raise SystemExit(f'betty draw failed ({proc.returncode}): {stderr[-2000:]}')
    mcap = pathlib.Path(out) / 'run.mcap'
    report['_mcap_bytes'] = mcap.stat().st_size if mcap.is_file() else 0
    cpu = {}
    for name, cpu_s in seen.values():
        cpu[name] = cpu.get(name, 0.0) + cpu_s
    report['_cpu_s'] = cpu
    return report


def recording_cost(image, pairs):
    """The job's wall time with and without the recording, in pairs (order alternating)."""
    walls = {True: [], False: []}
    cpu = {True: [], False: []}
    stages = {True: [], False: []}
    size = 0
    for k in range(pairs):
        for record in ((True, False) if k % 2 == 0 else (False, True)):
            with tempfile.TemporaryDirectory() as tmp:
                r = one_run(image, tmp, record)
                walls[record].append(r['wall_s'])
                cpu[record].append(r['_cpu_s'])
                stages[record].append(r['stage_wall_s'])
                size = max(size, r['_mcap_bytes'])
    with_s, without_s = statistics.median(walls[True]), statistics.median(walls[False])
    recorder_s = statistics.median(c.get('recorder_node', 0.0) for c in cpu[True])
    total_with_s = statistics.median(sum(c.values()) for c in cpu[True])
    total_without_s = statistics.median(sum(c.values()) for c in cpu[False])
    return {'pairs': pairs, 'with_recording_wall_s': with_s,
            'without_recording_wall_s': without_s, 'ratio': with_s / without_s,
            'run_mcap_bytes': size, 'walls_s': {'with': walls[True], 'without': walls[False]},
            'recorder_cpu_s': recorder_s, 'job_cpu_s_with': total_with_s,
            'job_cpu_s_without': total_without_s, 'cpu_ratio': total_with_s / total_without_s,
            'cpu_s_by_process': {'with': cpu[True], 'without': cpu[False]},
            'stage_wall_s': {'with': stages[True], 'without': stages[False]}}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--image', default=None)
    parser.add_argument('--runs', type=int, default=1)
    parser.add_argument('--twin-only', action='store_true',
                        help="the runs and the twin's speed only (no timing, no recording)")
    parser.add_argument('--out', default=None,
                        help=f'JSON (default {RESULTS.name}, with --recording-only '
                             f'{RECORDING_RESULTS.name}, with --twin-only '
                             f'{TWIN_RESULTS.name}, in bench/results)')
    parser.add_argument('--recording-only', action='store_true', dest='recording_only',
                        help="only the recording's cost: --runs pairs with and without it")
    parser.add_argument('--against', default=None, metavar='REF',
                        help='also run the photo-to-trajectory packages of git REF, in turns')
    parser.add_argument('--stages-only', action='store_true',
                        help='stage times only: no timing of the same plan, no recording pairs')
    parser.add_argument('--cpu-repeats', type=int, default=5)
    parser.add_argument('--node-cpu', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.node_cpu:               # the child of cpu_side_by_side: one JSON line
        logging.getLogger().setLevel(logging.ERROR)
        print(json.dumps(node_cpu_s(args.image, args.cpu_repeats)))
        return
    if args.recording_only:
        cost = recording_cost(args.image, max(1, args.runs))
        print_recording_cost(cost)
        write(args.out or RECORDING_RESULTS, {'image': args.image, 'recording_cost': cost})
        return
    reports, anchor, anchors = [], [], []
    with tempfile.TemporaryDirectory() as old_tree:
        old_path = export_packages(args.against, old_tree) if args.against else None
        for k in range(args.runs):
            order = (None, old_path) if k % 2 == 0 else (old_path, None)
            for path in order if old_path else (None,):
                with tempfile.TemporaryDirectory() as tmp:
                    (anchor if path else reports).append(one_run(args.image, tmp,
                                                                 pythonpath=path))
            anchors.append(anchor_rtf())
    stages = {s: statistics.median(r['stage_wall_s'].get(s, float('nan')) for r in reports)
              for s in STAGES}
    anchor_stages = ({s: statistics.median(r['stage_wall_s'].get(s, float('nan'))
                                           for r in anchor) for s in STAGES} if anchor else None)
    robot_s = statistics.median(r['robot_drawing_time_s'] for r in reports)
    rows = [(s, stages[s], TARGETS.get(s)) for s in STAGES]
    against = f'{args.against} s' if anchor_stages else ''
    print(f'{"stage":<22}{"wall s":>10}{"target s":>10}  ok' +
          (f'{against:>14}{"ratio":>8}' if anchor_stages else ''))
    for name, value, target in rows:
        ok = '' if target is None else ('yes' if value <= target else 'NO')
        line = f'{name:<22}{value:>10.3f}{"" if target is None else f"{target:>10.1f}":>10}  {ok}'
        if anchor_stages:
            line = f'{line:<44}{anchor_stages[name]:>14.3f}{value / anchor_stages[name]:>8.2f}'
        print(line)
    if anchor_stages:
        print(f'(median of {args.runs} run(s) each, in turns; {args.against}: the packages '
              f'{", ".join(AGAINST_PACKAGES)} at that commit)')
    print(f'{"robot drawing time":<22}{robot_s:>10.1f}{ROBOT_TIME_TARGET_S:>10.1f}  '
          f'{"yes" if robot_s <= ROBOT_TIME_TARGET_S else "NO"}'
          f'   (published robots {PUBLISHED_ROBOTS_S[0]:.0f}-{PUBLISHED_ROBOTS_S[1]:.0f} s)')
    sim_rtf = robot_s / stages['execute'] if stages['execute'] else float('nan')
    per_run = [r['robot_drawing_time_s'] / r['stage_wall_s']['execute'] for r in reports]
    anchor_wall = statistics.median(a['wall'] for a in anchors)
    anchor_cpu = statistics.median(a['cpu'] for a in anchors)
    over_anchor = statistics.median(x / a['wall'] for x, a in zip(per_run, anchors))
    print(f'{"twin speed":<22}{sim_rtf:>10.1f}x real time while drawing (runs: '
          + ', '.join(f'{x:.1f}x' for x in per_run) + ')')
    print(f'{"anchor":<22}{anchor_wall:>10.1f}x plain mj_step after each run (by CPU time '
          f'{anchor_cpu:.1f}x); twin / anchor {over_anchor:.3f}')
    twin = {'twin_real_time_factor_while_drawing': sim_rtf, 'runs_real_time_factor': per_run,
            'anchor_mj_step_real_time_factor': anchors, 'twin_over_anchor': over_anchor}
    last = reports[-1]
    if args.twin_only:
        write(args.out or TWIN_RESULTS, {'runs': args.runs, 'stage_wall_s': stages,
                                    'robot_drawing_time_s': robot_s, **twin,
                                    'fidelity_vs_plan': last.get('fidelity_vs_plan')})
        return
    cpu_new, cpu_old = cpu_side_by_side(args.image, args.cpu_repeats, old_path_for(args))
    print(f'\nCPU time of the stages\' work (median of {args.cpu_repeats}; '
          f'{cpu_new["poses"]} poses):')
    print(f'{"":<36}{"ms":>8}' + (f'{args.against + " ms":>14}{"ratio":>8}' if cpu_old else ''))
    for key, value in cpu_new.items():
        if key == 'poses':
            continue
        line = f'{key:<36}{1e3 * value:>8.1f}'
        if cpu_old:
            line += f'{1e3 * cpu_old[key]:>14.1f}{value / cpu_old[key]:>8.2f}'
        print(line)
    summary = {'runs': args.runs, 'image': last['image'], 'stage_wall_s': stages,
               'stage_wall_s_each_run': [r['stage_wall_s'] for r in reports],
               'against': args.against, 'against_stage_wall_s': anchor_stages,
               'stage_cpu_s': cpu_new, 'against_stage_cpu_s': cpu_old,
               'cpu_repeats': args.cpu_repeats,
               'against_stage_wall_s_each_run': [r['stage_wall_s'] for r in anchor],
               'targets_s': TARGETS, 'robot_drawing_time_s': robot_s,
               'plan': last.get('plan'), **twin}
    if args.stages_only:
        write(args.out or RESULTS, summary)
        return
    side = timing_side_by_side(args.image, last.get('plan'))
    print(f'\nthe same plan ({side["plan"]["strokes"]} strokes, {side["plan"]["poses"]} poses, '
          f'{side["plan"]["pen_down_mm"]:.0f} mm pen-down; same as the job: '
          f'{"yes" if side["same_plan_as_the_job"] else "NO"}), robot time:')
    print(f'{"timing":<34}{"robot s":>9}{"pen-down s":>11}{"pen-up s":>10}{"plan ms":>9}')
    for name, label in (('new', 'new: trajectory.plan (ik_node)'),
                        ('old', "old: profile='junction', before"),
                        ('toppra', 'toppra 0.6 on the same samples')):
        r = side['profiles'][name]
        print(f'{label:<34}{r["robot_time_s"]:>9.1f}{r.get("pen_down_s", float("nan")):>11.1f}'
              f'{r.get("pen_up_s", float("nan")):>10.1f}{1e3 * r["plan_wall_s"]:>9.0f}')
    new_s = side['profiles']['new']['robot_time_s']
    met = new_s <= FAST_TARGET_S and side['new_over_old'] <= FAST_TARGET_RATIO
    top_mm_s = side['profiles']['new']['max_pen_speed_m_s'] * 1e3
    print(f'new / old {side["new_over_old"]:.3f} (target <= {FAST_TARGET_RATIO}), new '
          f'{new_s:.1f} s (target <= {FAST_TARGET_S:.0f} s): {"MET" if met else "NOT MET"}; '
          f'pen speed on the sheet <= {top_mm_s:.1f} mm/s')
    cost = recording_cost(args.image, max(1, args.runs))
    print_recording_cost(cost)
    summary.update({'recording_cost': cost,
                    'robot_time_target_s': ROBOT_TIME_TARGET_S,
                    'published_portrait_robots_s': PUBLISHED_ROBOTS_S,
                    'fidelity_vs_plan': last.get('fidelity_vs_plan'),
                    'fidelity_vs_edges': last.get('fidelity_vs_edges'),
                    'paper8_cost': last.get('paper8_cost'),
                    'timing_of_the_same_plan': side})
    write(args.out or RESULTS, summary)


def old_path_for(args):
    """PYTHONPATH of REF's packages for the CPU runs (exported again: the runs' copy is gone)."""
    if not args.against:
        return None
    into = tempfile.mkdtemp(prefix='e2e-against-')
    return export_packages(args.against, into)


def print_recording_cost(cost) -> None:
    print(f'\nrecording (run.mcap, {cost["run_mcap_bytes"] / 1e6:.1f} MB): job wall '
          f'{cost["with_recording_wall_s"]:.1f} s with, {cost["without_recording_wall_s"]:.1f} s'
          f' without (--no-record): {cost["ratio"]:.2f}x, median of {cost["pairs"]} pair(s) '
          f'(target <= {RECORDING_TARGET_RATIO:.2f}: '
          f'{"met" if cost["ratio"] <= RECORDING_TARGET_RATIO else "NOT MET"})')
    print(f'  CPU of the whole job: {cost["job_cpu_s_with"]:.1f} s with, '
          f'{cost["job_cpu_s_without"]:.1f} s without ({cost["cpu_ratio"]:.2f}x); '
          f'recorder_node itself {cost["recorder_cpu_s"]:.2f} s (start-up included)')


def write(path, summary) -> None:
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2) + '\n')
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
