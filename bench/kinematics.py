"""Bench: betty_kinematics batch IK and FK, side by side with roboticstoolbox-python.

    .venv/bin/python bench/kinematics.py [--points 1000000] [--rtb-points 300] [--repeats 20]
                                         [--out bench/results/kinematics.json]

Measures on one core (the process is pinned to one CPU), both arms:
  * batch IK (`betty_kinematics.ik`, closed form, every solution, choice by limits and
    closeness): points/s over --points seeded random reachable targets (FK of random joint
    angles within the limits), and the max |FK(IK(p)) - p| over all of them;
  * batch FK (`betty_kinematics.fk`): points/s;
  * the anchor in the same run: roboticstoolbox-python's DHRobot built from the same DH table,
    `ikine_LM` (position only, mask [1,1,1,0,0,0], tol 1e-10 — rtb's tolerance is on
    1/2 |e|^2, i.e. about 1.4e-5 m — from pose home, joint limits set) on --rtb-points of the
    same targets, and `fkine` (one vectorised call) on the same targets: points/s, success
    rate, max error;
  * trajectory timing (`betty_kinematics.trajectory.plan`) of a portrait-sized path.
Targets (issue 3): batch IK >= 1000 x ikine_LM's points/s and >= 5 M points/s, max error
<= 1e-9 m. Throughputs are the best of --repeats runs (the median is in the JSON): the
machine is shared, and the best run is the one least disturbed by other processes; the
load average at the start is recorded. Prints a table and writes the JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import time

import benchlib
import numpy as np

from betty_description import default
import betty_kinematics as bk
from betty_kinematics import trajectory
from betty_kinematics import workspace

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'kinematics.json'
TARGET_IK_POINTS_S = 5e6
TARGET_SPEEDUP = 1000.0
TARGET_ERROR_M = 1e-9



def best_rate(fn, n, repeats):
    """points/s of fn() on n points: best and median of `repeats` runs (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return n / min(times), n / statistics.median(times)


def rtb_robot(m, arm):
    import roboticstoolbox as rtb
    from spatialmath import SE3
    links = [rtb.RevoluteDH(a=row.a_m, alpha=row.alpha_rad, d=row.d_m) for row in m.dh[arm]]
    robot = rtb.DHRobot(links, base=SE3(*m.shoulder_offset_m(arm)), name=f'betty_{arm}')
    robot.qlim = bk.chain(arm).limits_rad.T
    return robot


def bench_arm(m, arm, n, n_rtb, repeats, rng):
    from spatialmath import SE3
    c = bk.chain(arm)
    q = rng.uniform(c.limits_rad[:, 0], c.limits_rad[:, 1], size=(n, 3))
    p = bk.fk(q, arm)
    ik_best, ik_median = best_rate(lambda: bk.ik(p, arm), n, repeats)
    fk_best, fk_median = best_rate(lambda: bk.fk(q, arm), n, repeats)
    r = bk.ik(p, arm)
    err = np.linalg.norm(bk.fk(r.q, arm) - p, axis=-1)
    row = {'arm': arm, 'points': n,
           'ik_points_s': ik_best, 'ik_points_s_median': ik_median,
           'fk_points_s': fk_best, 'fk_points_s_median': fk_median,
           'ik_ok_fraction': float(r.ok.mean()),
           'ik_max_error_m': float(err[r.ok].max())}

    robot = rtb_robot(m, arm)
    targets = p[:n_rtb]
    q0 = c.home_rad
    errors, ok = [], 0
    t0 = time.perf_counter()
    for target in targets:
        sol = robot.ikine_LM(SE3(*target), q0=q0, mask=[1, 1, 1, 0, 0, 0], tol=1e-10)
        reached = robot.fkine(sol.q).t
        errors.append(float(np.linalg.norm(reached - target)))
        ok += bool(sol.success)
    rtb_ik_s = time.perf_counter() - t0
    n_fk = min(n, 20000)
    rtb_fk_best, _ = best_rate(lambda: robot.fkine(q[:n_fk]), n_fk, max(1, repeats // 2))
    fk_diff = np.abs(robot.fkine(q[:n_fk]).t - p[:n_fk]).max()
    row.update({'rtb_points': n_rtb, 'rtb_ikine_LM_points_s': n_rtb / rtb_ik_s,
                'rtb_ikine_LM_success_fraction': ok / n_rtb,
                'rtb_ikine_LM_max_error_m': max(errors),
                'rtb_ikine_LM_median_error_m': statistics.median(errors),
                'rtb_fkine_points_s': rtb_fk_best, 'rtb_fkine_points': n_fk,
                'fk_vs_rtb_fkine_max_diff_m': float(fk_diff)})
    row['ik_speedup_vs_ikine_LM'] = row['ik_points_s'] / row['rtb_ikine_LM_points_s']
    row['fk_speedup_vs_fkine'] = row['fk_points_s'] / row['rtb_fkine_points_s']
    return row


def portrait_path(m, rng, n_strokes=80, poses_per_stroke=50, step_m=0.0015):
    """Random-walk strokes in the drawing area (~4k pen-down poses, like a traced portrait)."""
    a = m.drawing_area
    lo = np.array([a.x_start_m, -a.z_end_m]) + 0.005
    hi = lo + [a.width_m - 0.01, a.height_m - 0.01]
    lift = np.array([0.0, m.board.pen_lift_m, 0.0])
    poses = []
    for _ in range(n_strokes):
        heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rng.normal(0, 0.3, poses_per_stroke))
        xz = rng.uniform(lo, hi) + np.cumsum(step_m * np.stack([np.cos(heading),
                                                                np.sin(heading)], 1), 0)
        xz = np.clip(xz, lo, hi)
        sheet = workspace.area_to_torso(xz[:, 0], xz[:, 1], model=m)
        poses += [sheet[:1] + lift, sheet, sheet[-1:] + lift]
    return np.vstack(poses)


def bench_trajectory(m, rng, repeats):
    path = portrait_path(m, rng)
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        traj = trajectory.plan(path)
        times.append(time.perf_counter() - t0)
    return {'poses': len(path), 'pen_down_poses': int((~trajectory.pen_up_mask(path)).sum()),
            'trajectory_points': len(traj), 'plan_s': min(times),
            'drawing_duration_s': traj.duration_s,
            'pen_down_length_m': traj.pen_down_length_m,
            'pen_up_length_m': traj.pen_up_length_m}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--points', type=int, default=1_000_000)
    ap.add_argument('--rtb-points', type=int, default=300)
    ap.add_argument('--repeats', type=int, default=20)
    ap.add_argument('--seed', type=int, default=3)
    ap.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = ap.parse_args()
    load_1min = os.getloadavg()[0]
    cpu = benchlib.pin_one_core(last=True)
    m = default()
    rng = np.random.default_rng(args.seed)
    rows = [bench_arm(m, arm, args.points, args.rtb_points, args.repeats, rng)
            for arm in ('right', 'left')]
    traj = bench_trajectory(m, rng, args.repeats)

    print(f'\nbetty_kinematics vs roboticstoolbox-python, one core (cpu {cpu}), '
          f'{args.points} targets, rtb on {args.rtb_points}, best of {args.repeats}, '
          f'load average {load_1min:.2f} at start')
    head = f'{"arm":6} {"what":24} {"betty [pt/s]":>14} {"rtb [pt/s]":>12} {"ratio":>9} ' \
           f'{"max err betty [m]":>18} {"max err rtb [m]":>16}'
    print(head)
    print('-' * len(head))
    for r in rows:
        print(f'{r["arm"]:6} {"IK (ik vs ikine_LM)":24} {r["ik_points_s"]:14.4g} '
              f'{r["rtb_ikine_LM_points_s"]:12.4g} {r["ik_speedup_vs_ikine_LM"]:9.0f} '
              f'{r["ik_max_error_m"]:18.3g} {r["rtb_ikine_LM_max_error_m"]:16.3g}')
        print(f'{r["arm"]:6} {"FK (fk vs fkine)":24} {r["fk_points_s"]:14.4g} '
              f'{r["rtb_fkine_points_s"]:12.4g} {r["fk_speedup_vs_fkine"]:9.0f} '
              f'{r["fk_vs_rtb_fkine_max_diff_m"]:18.3g} {"(fk - fkine)":>16}')
    print(f'\ntrajectory.plan: {traj["poses"]} poses ({traj["pen_down_poses"]} pen down) -> '
          f'{traj["trajectory_points"]} points in {traj["plan_s"] * 1e3:.0f} ms; drawing '
          f'{traj["drawing_duration_s"]:.1f} s, pen down {traj["pen_down_length_m"]:.2f} m, '
          f'pen up {traj["pen_up_length_m"]:.2f} m')
    checks = {
        'ik_points_s >= 5e6': all(r['ik_points_s'] >= TARGET_IK_POINTS_S for r in rows),
        'ik >= 1000 x ikine_LM': all(r['ik_speedup_vs_ikine_LM'] >= TARGET_SPEEDUP
                                     for r in rows),
        'ik max error <= 1e-9 m': all(r['ik_max_error_m'] <= TARGET_ERROR_M for r in rows),
    }
    for name, ok in checks.items():
        print(f'  target {name}: {"met" if ok else "NOT met"}')
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({
        'bench': 'kinematics', 'cpu': cpu, 'load_average_1min_at_start': load_1min,
        'repeats': args.repeats, 'python': platform.python_version(),
        'numpy': np.__version__, 'machine': platform.machine(),
        'targets': {'ik_points_s': TARGET_IK_POINTS_S, 'ik_speedup_vs_ikine_LM': TARGET_SPEEDUP,
                    'ik_max_error_m': TARGET_ERROR_M},
        'arms': rows, 'trajectory': traj, 'targets_met': checks}, indent=2) + '\n')
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
