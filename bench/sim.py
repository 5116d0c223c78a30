"""Bench: real-time factor of the twin (betty_sim), side by side with plain mj_step.

    .venv/bin/python bench/sim.py [--strokes 30] [--repeats 3] [--node]
                                  [--out bench/results/sim.json]

One core (the process is pinned to one CPU). Workload: a portrait-like drawing, random-walk
strokes over the drawing area timed by betty_kinematics.trajectory.plan (pen-down speed
limit, trapezoidal), played through the twin as sim_node plays it. Measured, same model,
same run:
  * anchor: plain `mujoco.mj_step` on the generated scene, control held (no Python per step);
  * twin, physics only: bridge path + servo profile, ink and contacts off, no kernel model;
  * twin, ink + contacts: the pen and collision checks every physics step;
  * twin, full: ink + contacts + the kernel timing model with the firmware's PID (ctypes),
    which is what sim_node runs;
  real-time factor = simulated s / wall s (best of --repeats; the median is in the JSON).
  Drawing fidelity of the full twin: symmetric chamfer [mm] between the ink and the planned
  pen-down path, for `full10` and `paper8` (what the paper's /4 costs).
  --node: the main job's path: sim_node as a process at real_time_factor 0, the trajectory
  published on /betty/joint_trajectory, wait for sim/trajectory done, call ~/save (EGL
  render); wall seconds of each phase.
Target (issue 7): the full twin >= 20x real time on one core; a portrait in well under 30 s.
Prints a table and writes the JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import sys
import time

import benchlib
from betty_sim.sheet import Sheet
from betty_sim.twin import Twin
import mujoco
import numpy as np

from betty_description import commands as shared_commands
from betty_description import default
from betty_description import mjcf
from betty_kinematics import trajectory
from betty_sim import commands
from betty_sim import kernel_timing
from betty_sim import pid as firmware_pid

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'sim.json'
TARGET_RTF = 20.0



def portrait_path(robot, sheet, rng, n_strokes, poses_per_stroke=40, step_mm=1.5):
    """(N, 3) poses [m]: random-walk strokes on the sheet, pen up between them."""
    lift = np.array([0.0, robot.board.pen_lift_m, 0.0])
    lo, hi = np.array([6.0, 6.0]), np.array([sheet.width_mm - 6.0, sheet.height_mm - 6.0])
    poses, strokes_mm = [], []
    for _ in range(n_strokes):
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.3, poses_per_stroke))
        uv = rng.uniform(lo, hi) + np.cumsum(
            step_mm * np.stack([np.cos(heading), np.sin(heading)], 1), 0)
        uv = np.clip(uv, lo, hi)
        p = sheet.sheet_mm_to_torso(uv)
        poses += [p[:1] + lift, p, p[-1:] + lift]
        strokes_mm.append(uv)
    return np.vstack(poses), strokes_mm


def chamfer_mm(drawn, target, px_per_mm):
    from scipy import ndimage
    if not drawn.any() or not target.any():
        return float('inf')
    dt = ndimage.distance_transform_edt(~target)
    dd = ndimage.distance_transform_edt(~drawn)
    return float(0.5 * (dt[drawn].mean() + dd[target].mean()) / px_per_mm)


def plain_mj_step(seconds: float) -> tuple:
    """-> real-time factors of plain mj_step over `seconds`: (by wall, by CPU time)."""
    m = mjcf.load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key('home').id)
    n = int(round(seconds / m.opt.timestep))
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(m, d, nstep=n)
    return d.time / (time.perf_counter() - t0), d.time / (time.process_time() - c0)


def make_twin(kind: str, protocol: str = 'full10') -> Twin:
    settings = commands.BridgeSettings(protocol=protocol)
    if kind == 'physics':
        return Twin(settings=settings, ink=False, contacts=False)
    if kind == 'ink':
        return Twin(settings=settings)
    params = kernel_timing.KernelParams(pc_frame_bytes=shared_commands.frame_bytes(protocol))
    try:      # the firmware's own PID: without it this section measures something else
        pid = firmware_pid.Pid.load()
    except firmware_pid.PidUnavailable as exc:
        raise SystemExit(f'bench/sim.py: the kernel section cannot run: {exc} '
                         '(run `make firmware`)') from None
    return Twin(settings=settings, kernel=kernel_timing.KernelModel(10, params, pid=pid))


def play(twin: Twin, traj) -> tuple:
    """Run the whole trajectory to done; -> (sim s, wall s, CPU s of this process)."""
    twin.on_trajectory(list(traj.joint_names), traj.t_s, traj.q_rad, traj.qd_rad_s)
    t0, c0 = time.perf_counter(), time.process_time()
    while not twin.progress()['done']:
        twin.advance(0.02)           # sim_node's chunk at 50 Hz joint states
    return twin.time_s, time.perf_counter() - t0, time.process_time() - c0


def cpu_s(pid: int) -> float:
    """CPU seconds (user + system) process `pid` has used so far (Linux /proc)."""
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run_node(traj, out_dir: pathlib.Path) -> dict:
    """The main job's path through the graph; wall seconds of each phase."""
    import signal
    import subprocess

    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import JointTrajectory
    from trajectory_msgs.msg import JointTrajectoryPoint

    env = dict(os.environ, ROS_DOMAIN_ID=os.environ.get('ROS_DOMAIN_ID', '91'),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MUJOCO_GL='egl')
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    t_start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, '-m', 'betty_sim.sim_node', '--ros-args',
                             '-p', 'real_time_factor:=0.0', '-p', f'output_dir:={out_dir}'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_sim_probe')
    state = {}

    def on_diag(msg):
        for s in msg.status:
            if s.name == 'sim/trajectory':
                state.update({kv.key: kv.value for kv in s.values})

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
    pub = node.create_publisher(JointTrajectory, '/betty/joint_trajectory', 10)
    result = {}
    try:
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        result['startup_s'] = time.perf_counter() - t_start
        msg = JointTrajectory()
        msg.joint_names = list(traj.joint_names)
        for t, q, qd in zip(traj.t_s, traj.q_rad, traj.qd_rad_s):
            ns = int(round(t * 1e9))
            msg.points.append(JointTrajectoryPoint(
                positions=q.tolist(), velocities=qd.tolist(),
                time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
        t0, c0 = time.perf_counter(), cpu_s(proc.pid)
        pub.publish(msg)
        deadline = time.monotonic() + 300
        while state.get('done') != 'true' and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        result['trajectory_wall_s'] = time.perf_counter() - t0
        result['trajectory_node_cpu_s'] = cpu_s(proc.pid) - c0
        result['done'] = state.get('done') == 'true'
        result['sim_time_s'] = float(state.get('sim_time_s', 'nan'))
        cli = node.create_client(Trigger, '/sim_node/save')
        cli.wait_for_service(timeout_sec=10)
        t0 = time.perf_counter()
        fut = cli.call_async(Trigger.Request())
        deadline = time.monotonic() + 60
        while not fut.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        result['save_wall_s'] = time.perf_counter() - t0
        result['save_ok'] = bool(fut.done() and fut.result().success)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        try:
            result['node_exit_code'] = proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            result['node_exit_code'] = None
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--strokes', type=int, default=30)
    ap.add_argument('--repeats', type=int, default=3)
    ap.add_argument('--node', action='store_true', help='also time the sim_node process path')
    ap.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = ap.parse_args(argv)

    cpu = benchlib.pin_one_core(last=True)
    load = os.getloadavg()[0]
    robot = default()
    sheet = Sheet.from_robot(robot)
    path, strokes_mm = portrait_path(robot, sheet, np.random.default_rng(7), args.strokes)
    traj = trajectory.plan(path)
    dur = traj.duration_s

    labels = {'anchor': 'plain mj_step (anchor)', 'physics': 'twin, physics only',
              'ink': 'twin, ink + contacts', 'full': 'twin, ink + contacts + kernel model'}
    rows = {label: {'rtf': [], 'rtf_cpu': [], 'wall_s': []} for label in labels.values()}
    for _ in range(args.repeats):     # the kinds in turn, so a load change hits each alike
        for kind, label in labels.items():
            r = rows[label]
            if kind == 'anchor':
                wall_x, cpu_x = plain_mj_step(dur)
                r['rtf'].append(wall_x)
                r['rtf_cpu'].append(cpu_x)
                continue
            tw = make_twin(kind)
            sim_s, wall_s, cpu_used_s = play(tw, traj)
            r['rtf'].append(sim_s / wall_s)
            r['rtf_cpu'].append(sim_s / cpu_used_s)
            r['wall_s'].append(wall_s)
            r['sim_s'] = sim_s
            if kind == 'full':
                full_twin = tw

    target = Sheet(sheet.origin_torso_m, sheet.width_mm, sheet.height_mm, sheet.px_per_mm)
    target.strokes = list(strokes_mm)
    target_mask = target.raster() < 128
    fidelity = {'full10': chamfer_mm(full_twin.sheet.raster() < 128, target_mask,
                                     sheet.px_per_mm)}
    tw8 = make_twin('full', 'paper8')
    play(tw8, traj)
    fidelity['paper8'] = chamfer_mm(tw8.sheet.raster() < 128, target_mask, sheet.px_per_mm)
    kernel = full_twin.kernel.stats() if full_twin.kernel is not None else {}

    node = None
    if args.node:
        import tempfile
        out_dir = pathlib.Path(tempfile.mkdtemp(prefix='bench_sim_'))
        node = run_node(traj, out_dir)
        node['output_dir'] = str(out_dir)

    print(f'Twin real-time factor, one core (cpu {cpu}), load {load:.2f}; workload: '
          f'{len(path)} poses, {args.strokes} strokes, {dur:.1f} s of robot time')
    anchor_cpu = statistics.median(rows[labels['anchor']]['rtf_cpu'])
    print(f'{"":40s} {"best x":>8s} {"median x":>9s} {"wall s":>8s} {"CPU x":>7s} '
          f'{"/ anchor":>9s}')
    for label, r in rows.items():
        wall = f'{min(r["wall_s"]):8.2f}' if r['wall_s'] else f'{"":8s}'
        cpu_x = statistics.median(r['rtf_cpu'])
        r['over_anchor_cpu'] = cpu_x / anchor_cpu
        print(f'{label:40s} {max(r["rtf"]):8.1f} {statistics.median(r["rtf"]):9.1f} {wall} '
              f'{cpu_x:7.1f} {cpu_x / anchor_cpu:9.3f}')
    print('CPU x: simulated s per CPU s of this process (median); / anchor: of the anchor\'s')
    best_full = max(rows['twin, ink + contacts + kernel model']['rtf'])
    print(f'target >= {TARGET_RTF:.0f}x: {"met" if best_full >= TARGET_RTF else "NOT met"}')
    print(f'ink vs planned path, chamfer: full10 {fidelity["full10"]:.3f} mm, '
          f'paper8 {fidelity["paper8"]:.3f} mm; strokes drawn '
          f'{len(full_twin.sheet.all_strokes())} of {args.strokes}; collisions '
          f'{full_twin.collision_count}')
    if kernel:
        print(f'kernel model: tick {kernel["tick_hz"]} Hz, latency mean '
              f'{kernel.get("latency_mean_us", float("nan")):.0f} us, jitter mean '
              f'{kernel.get("jitter_mean_us", float("nan")):.0f} us')
    if node:
        print(f'sim_node path: startup {node["startup_s"]:.1f} s, trajectory '
              f'{node["trajectory_wall_s"]:.1f} s wall for {node["sim_time_s"]:.1f} s sim, '
              f'~/save {node["save_wall_s"]:.1f} s, exit code {node["node_exit_code"]}; '
              f'the node used {node["trajectory_node_cpu_s"]:.2f} CPU s for the trajectory '
              f'({node["sim_time_s"] / max(node["trajectory_node_cpu_s"], 1e-9):.1f} sim s '
              f'per CPU s)')

    out = {
        'host': platform.node(), 'cpu': cpu, 'load_avg_1min': load,
        'mujoco': mujoco.__version__, 'timestep_s': float(full_twin.model.opt.timestep),
        'workload': {'poses': len(path), 'strokes': args.strokes,
                     'robot_time_s': dur, 'pen_down_length_m': traj.pen_down_length_m},
        'real_time_factor': {k: {'best': max(v['rtf']), 'median': statistics.median(v['rtf']),
                                 'runs': v['rtf'], 'wall_s': v['wall_s'],
                                 'by_cpu_median': statistics.median(v['rtf_cpu']),
                                 'by_cpu_over_anchor': v['over_anchor_cpu']}
                             for k, v in rows.items()},
        'target_rtf': TARGET_RTF, 'target_met': best_full >= TARGET_RTF,
        'chamfer_mm': fidelity,
        'strokes_drawn': len(full_twin.sheet.all_strokes()),
        'collisions': full_twin.collision_count,
        'kernel': kernel,
        'node_path': node,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
