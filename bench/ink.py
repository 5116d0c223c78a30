"""Bench: how much of each planned stroke the twin inks, against the stroke's size.

    MUJOCO_GL=egl .venv/bin/python bench/ink.py [--protocol full10] [--quick]
                                               [--out bench/results/ink.json]

Coverage of a planned stroke = the share of its length (sampled every 0.05 mm) that has ink
within `--tolerance-mm` (0.5) on the twin's sheet. Two workloads, each one trajectory timed by
betty_kinematics.trajectory.plan as ik_node times it:
  * the default portrait (the bundled photo, the job's own vision and planner): coverage per
    stroke, summarised by stroke size (the larger side of its bounding box);
  * rings: closed circles of diameter 1..12 mm at 6 places over the drawing area, vertices
    0.8 mm apart as the planner spaces an iris. The smallest diameter whose rings get >= 90 %
    of their length inked (median and worst place) is what the vision side can size features to.
What each limit costs, the same workloads side by side:
  * `twin`: sim_node's twin as it runs (servos, pen, sheet);
  * `servo resolution only`: no physics; the goals the servos get (whole units through the
    protocol) held exactly, inked where FK of them is within the ink tolerance of the sheet.
    No robot does better: it is the ink of a perfect servo at the real resolution;
  * what-ifs, each one change to the twin and none of them a robot: `no quantisation`
    (servo goals unrounded), `no pen friction`, `ink tolerance 3 mm` (a pen that keeps
    contact over 3 mm of hand height, as a spring-loaded one would), `compliance slope 32`
    (the servos' factory slope: half the stiffness of betty.yaml's 16), `pen friction 1.0`
    (the board's, which MuJoCo takes when the pen geom has no priority);
  * the rings again with ik_node's `pen_speed_m_s` at 20 and 10 mm/s (default 50): the
    servos' lag (about 45 ms) against the time a small ring takes.
Prints tables and writes the JSON.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import platform
import sys
import time

from betty_sim.twin import Twin
import mujoco
import numpy as np
from scipy.spatial import cKDTree

from betty_description import commands as shared_commands
from betty_description import default
from betty_description import mjcf
from betty_kinematics import kinematics
from betty_kinematics import trajectory
from betty_sim import commands
from betty_vision import drawing_path

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'ink.json'
SAMPLE_MM = 0.05
RING_DIAMETERS_MM = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 12.0)
RING_VERTEX_MM = 0.8            # the planner's vertex spacing on an iris ring
SLOWER_PEN_M_S = (0.02, 0.01)  # ik_node pen_speed_m_s for the rings again (default 0.05)
COVERED = 0.9                   # a feature is drawn when this share of it is inked
SIZE_BINS_MM = (0.0, 3.0, 6.0, 12.0, 25.0, 1000.0)


def portrait_strokes(model) -> list:
    """The default portrait's planned strokes, each (N, 2) sheet mm (the job's pipeline)."""
    from betty_vision import data
    from betty_vision import face
    from betty_vision import planner
    from betty_vision import portrait
    photo = data.load(data.DEFAULT_FACE)
    box = face.largest(face.detect(photo))
    art = portrait.make(photo, box, portrait.config_for('lines', 'medium'))
    plan = planner.plan(art.line_art, model.drawing_area, planner.PlannerConfig())
    return [np.asarray(s, dtype=float).reshape(-1, 2) for s in plan.strokes]


def ring_strokes(model, diameters_mm=RING_DIAMETERS_MM, rows: int = 6) -> tuple:
    """Rings on a grid: one column per diameter, `rows` places -> (strokes, diameters)."""
    a = model.drawing_area
    w_mm, h_mm = a.width_m * 1000.0, a.height_m * 1000.0
    cols = len(diameters_mm)
    strokes, diam = [], []
    for r in range(rows):
        for c, d in enumerate(diameters_mm):
            centre = np.array([w_mm * (c + 0.5) / cols, h_mm * (r + 0.5) / rows])
            n = max(8, int(math.ceil(math.pi * d / RING_VERTEX_MM)))
            phi = 2.0 * math.pi * np.arange(n + 1) / n
            strokes.append(centre + 0.5 * d * np.stack([np.cos(phi), np.sin(phi)], 1))
            diam.append(d)
    return strokes, np.array(diam)


def densify(stroke_mm, step_mm: float = SAMPLE_MM) -> np.ndarray:
    s = np.asarray(stroke_mm, dtype=float).reshape(-1, 2)
    if len(s) < 2:
        return s
    seg = np.linalg.norm(np.diff(s, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.linspace(0.0, cum[-1], max(2, int(math.ceil(cum[-1] / step_mm)) + 1))
    return np.stack([np.interp(at, cum, s[:, 0]), np.interp(at, cum, s[:, 1])], 1)


def coverage(planned, ink, tolerance_mm: float) -> np.ndarray:
    """(len(planned),) share of each planned stroke with ink within tolerance_mm."""
    pts = [densify(s) for s in ink if len(s)]
    if not pts:
        return np.zeros(len(planned))
    tree = cKDTree(np.vstack(pts))
    out = []
    for s in planned:
        d, _ = tree.query(densify(s), distance_upper_bound=tolerance_mm + 1e-9)
        out.append(float(np.mean(d <= tolerance_mm)))
    return np.array(out)


def plan_trajectory(model, strokes, pen_speed_m_s=None):
    points_m, _ = drawing_path.plan_points(strokes, model)
    params = trajectory.TimingParams()
    if pen_speed_m_s is not None:
        params = dataclasses.replace(params, pen_speed_m_s=pen_speed_m_s)
    return trajectory.plan(points_m, params=params)


# -- the ways of drawing a trajectory ------------------------------------------------------
def _unquantised(twin: Twin) -> None:
    quantise = twin._encoder.quantise
    lo, hi = twin._encoder.lo, twin._encoder.hi

    def exact(protocol, q_goal_rad, speed_rad_s):
        _, speeds, pos, units = quantise(protocol, q_goal_rad, speed_rad_s)
        return np.clip(np.asarray(q_goal_rad, dtype=float), lo, hi), speeds, pos, units
    twin._encoder.quantise = exact


def _frictionless(twin: Twin) -> None:
    twin.model.geom_friction[twin.pen_geom] = 0.0


def _tolerant(twin: Twin) -> None:
    twin.ink_tolerance_m = 0.003


def _board_friction(twin: Twin) -> None:
    # without the pen's priority MuJoCo takes the larger friction of the two: the board's 1.0
    twin.model.geom_priority[twin.pen_geom] = 0


def _factory_slope(twin: Twin) -> None:
    # compliance slope 32 units (the servos' factory value; betty.yaml has 16): kp halved
    twin.model.actuator_gainprm[twin.act_ids, 0] /= 2.0
    twin.model.actuator_biasprm[twin.act_ids, 1] /= 2.0


VARIANTS = {'twin': None, 'no quantisation': _unquantised, 'no pen friction': _frictionless,
            'ink tolerance 3 mm': _tolerant, 'compliance slope 32': _factory_slope,
            'pen friction 1.0': _board_friction}


def draw_twin(traj, protocol: str, variant=None) -> tuple:
    """The trajectory on the twin -> (ink strokes [mm], wall s)."""
    twin = Twin(settings=commands.BridgeSettings(protocol=protocol))
    if variant is not None:
        variant(twin)
    twin.on_trajectory(list(traj.joint_names), traj.t_s, traj.q_rad, traj.qd_rad_s)
    t0 = time.perf_counter()
    while not twin.progress()['done']:
        twin.advance(0.02)
    return twin.sheet.all_strokes(), time.perf_counter() - t0


def draw_resolution_only(model, traj, protocol: str, dt_s: float = 0.002) -> list:
    """Ink of perfect servos at the protocol's resolution: the goals sampled every dt_s,
    rounded as the servos get them, held exactly; ink where FK is within the tolerance."""
    encoder = shared_commands.Encoder(model)
    names = list(model.joint_names)
    arm = [names.index(n) for n in traj.joint_names]
    t = np.arange(0.0, traj.duration_s, dt_s)
    q_arm = np.stack([np.interp(t, traj.t_s, traj.q_rad[:, k]) for k in range(3)], 1)
    q = np.tile(model.pose('home'), (len(t), 1))
    q[:, arm] = q_arm
    units = shared_commands.link_positions(encoder._units(q), protocol)
    q_held = encoder.positions_to_rad(units)[:, arm]
    tip = kinematics.fk(q_held, 'right', model=model)
    tol = mjcf._twin(model)['ink_tolerance_m']
    down = tip[:, 1] - model.board.top_y_m <= tol
    origin = np.asarray(model.sheet_origin_m())
    uv = (tip[:, [0, 2]] - origin[[0, 2]]) * 1000.0
    edges = np.diff(np.concatenate([[0], down.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [uv[a:b] for a, b in zip(starts, ends)]


def by_size(cov, sizes_mm, lengths_mm) -> list:
    rows = []
    for lo, hi in zip(SIZE_BINS_MM[:-1], SIZE_BINS_MM[1:]):
        m = (sizes_mm >= lo) & (sizes_mm < hi)
        if not m.any():
            continue
        w = lengths_mm[m]
        rows.append({'size_mm': [lo, hi], 'strokes': int(m.sum()),
                     'coverage_mean': float(cov[m].mean()),
                     'coverage_length_weighted': float((cov[m] * w).sum() / w.sum()),
                     'share_covered': float(np.mean(cov[m] >= COVERED))})
    return rows


def by_diameter(cov, diam) -> list:
    return [{'diameter_mm': float(d), 'rings': int((diam == d).sum()),
             'coverage_median': float(np.median(cov[diam == d])),
             'coverage_min': float(cov[diam == d].min())} for d in np.unique(diam)]


def smallest_drawn(rows, key: str):
    """The smallest diameter from which on every larger ring row has key >= COVERED."""
    ok = None
    for r in sorted(rows, key=lambda r: -r['diameter_mm']):
        if r[key] < COVERED:
            break
        ok = r['diameter_mm']
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--protocol', default='full10', choices=shared_commands.PROTOCOLS)
    ap.add_argument('--tolerance-mm', type=float, default=0.5)
    ap.add_argument('--quick', action='store_true', help='the twin only (no what-ifs)')
    ap.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = ap.parse_args(argv)
    model = default()
    portrait = portrait_strokes(model)
    rings, diam = ring_strokes(model)
    workloads = {'portrait': (portrait, plan_trajectory(model, portrait)),
                 'rings': (rings, plan_trajectory(model, rings))}
    lengths = np.array([np.linalg.norm(np.diff(s, axis=0), axis=1).sum() for s in portrait])
    sizes = np.array([np.ptp(s, axis=0).max() for s in portrait])

    variants = {'twin': None} if args.quick else dict(VARIANTS)
    slower = () if args.quick else SLOWER_PEN_M_S
    results = {}
    for name in ['servo resolution only'] + list(variants):
        results[name] = {}
        for wl, (strokes, traj) in workloads.items():
            if name == 'servo resolution only':
                ink, wall = draw_resolution_only(model, traj, args.protocol), 0.0
            else:
                ink, wall = draw_twin(traj, args.protocol, variants[name])
            results[name][wl] = {'coverage': coverage(strokes, ink, args.tolerance_mm),
                                 'wall_s': wall}
    for v in slower:
        traj = plan_trajectory(model, rings, v)
        ink, wall = draw_twin(traj, args.protocol)
        results[f'twin, pen {v * 1e3:.0f} mm/s'] = {'rings': {
            'coverage': coverage(rings, ink, args.tolerance_mm), 'wall_s': wall,
            'robot_time_s': traj.duration_s}}

    print(f'Ink coverage: share of each planned stroke with ink within {args.tolerance_mm} mm '
          f'({args.protocol}); default portrait, {len(portrait)} strokes, '
          f'{workloads["portrait"][1].duration_s:.1f} s of robot time')
    head = ''.join(f'{lo:>5.0f}-{hi:<4.0f}' for lo, hi in zip(SIZE_BINS_MM[:-1],
                                                              SIZE_BINS_MM[1:]))
    print(f'{"stroke size [mm]":<24}{head}  all (length-weighted)')
    summary = {}
    for name, res in results.items():
        if 'portrait' not in res:
            continue
        cov = res['portrait']['coverage']
        rows = by_size(cov, sizes, lengths)
        allw = float((cov * lengths).sum() / lengths.sum())
        summary[name] = {'portrait_by_size': rows, 'portrait_length_weighted': allw}
        print(f'{name:<24}' + ''.join(f'{r["coverage_length_weighted"]:>10.2f}' for r in rows)
              + f'{allw:>10.2f}')
    print(f'{"strokes per bin":<24}' + ''.join(f'{r["strokes"]:>10d}' for r in
                                               summary['twin']['portrait_by_size']))
    print(f'\nRings, {len(rings) // len(RING_DIAMETERS_MM)} places each; coverage median '
          f'(worst place)')
    print(f'{"diameter [mm]":<24}' + ''.join(f'{d:>10.1f}' for d in RING_DIAMETERS_MM)
          + '   >= 90 % from')
    for name, res in results.items():
        rows = by_diameter(res['rings']['coverage'], diam)
        summary.setdefault(name, {})['rings'] = rows
        summary[name]['smallest_ring_mm'] = {
            'median': smallest_drawn(rows, 'coverage_median'),
            'worst': smallest_drawn(rows, 'coverage_min')}
        sm = summary[name]['smallest_ring_mm']
        print(f'{name:<24}' + ''.join(f'{r["coverage_median"]:>5.2f}({r["coverage_min"]:.2f})'
                                      for r in rows)
              + f'   {sm["median"]} mm ({sm["worst"]} mm)')
    out = {'host': platform.node(), 'mujoco': mujoco.__version__, 'protocol': args.protocol,
           'tolerance_mm': args.tolerance_mm, 'covered': COVERED,
           'ring_diameters_mm': list(RING_DIAMETERS_MM), 'summary': summary,
           'portrait_strokes': [{'points': len(s), 'length_mm': float(ln), 'size_mm': float(z),
                                 **{n: float(r['portrait']['coverage'][i])
                                    for n, r in results.items() if 'portrait' in r}}
                                for i, (s, ln, z) in enumerate(zip(portrait, lengths, sizes))],
           'wall_s': {n: {w: r[w]['wall_s'] for w in r} for n, r in results.items()}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + '\n')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
