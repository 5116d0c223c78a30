"""Bench: `betty draw` end to end on the twin, wall time per stage and in total.

    .venv/bin/python bench/e2e.py [--image PATH] [--runs 1] [--out bench/results/e2e.json]

Runs the real main job (every node its own process, MuJoCo twin at real_time_factor 0) and
reads the stage wall times it records in report.json. Targets (issue 8): photo to
trajectory ready <= 0.5 s; the whole portrait simulated in <= 30 s wall; robot drawing time
of the default portrait <= 90 s (published portrait robots: about 80 s to 25 min). The
anchor for the robot time is that published range; the wall-time targets are ratios of
this run's own stages, so a loaded machine shows up as a slower run, not a wrong one.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'e2e.json'
BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'
STAGES = ('start', 'face', 'plan', 'ik', 'photo_to_trajectory', 'execute', 'save', 'total')
TARGETS = {'photo_to_trajectory': 0.5, 'execute': 30.0}
ROBOT_TIME_TARGET_S = 90.0
PUBLISHED_ROBOTS_S = (80.0, 25 * 60.0)


def one_run(image, out):
    cmd = [str(BETTY), 'draw', '--out', str(out)] + ([str(image)] if image else [])
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    report = json.loads((pathlib.Path(out) / 'report.json').read_text())
    if result.returncode != 0:
        raise SystemExit(f'betty draw failed ({result.returncode}): {result.stderr[-2000:]}')
    return report


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--image', default=None)
    parser.add_argument('--runs', type=int, default=1)
    parser.add_argument('--out', default=str(RESULTS))
    args = parser.parse_args(argv)
    reports = []
    for _ in range(args.runs):
        with tempfile.TemporaryDirectory() as tmp:
            reports.append(one_run(args.image, tmp))
    stages = {s: statistics.median(r['stage_wall_s'].get(s, float('nan')) for r in reports)
              for s in STAGES}
    robot_s = statistics.median(r['robot_drawing_time_s'] for r in reports)
    rows = [(s, stages[s], TARGETS.get(s)) for s in STAGES]
    print(f'{"stage":<22}{"wall s":>10}{"target s":>10}  ok')
    for name, value, target in rows:
        ok = '' if target is None else ('yes' if value <= target else 'NO')
        print(f'{name:<22}{value:>10.3f}{"" if target is None else f"{target:>10.1f}":>10}  {ok}')
    print(f'{"robot drawing time":<22}{robot_s:>10.1f}{ROBOT_TIME_TARGET_S:>10.1f}  '
          f'{"yes" if robot_s <= ROBOT_TIME_TARGET_S else "NO"}'
          f'   (published robots {PUBLISHED_ROBOTS_S[0]:.0f}-{PUBLISHED_ROBOTS_S[1]:.0f} s)')
    sim_rtf = robot_s / stages['execute'] if stages['execute'] else float('nan')
    print(f'{"twin speed":<22}{sim_rtf:>10.1f}x real time while drawing')
    last = reports[-1]
    summary = {'runs': args.runs, 'image': last['image'], 'stage_wall_s': stages,
               'targets_s': TARGETS, 'robot_drawing_time_s': robot_s,
               'robot_time_target_s': ROBOT_TIME_TARGET_S,
               'published_portrait_robots_s': PUBLISHED_ROBOTS_S,
               'twin_real_time_factor_while_drawing': sim_rtf,
               'plan': last.get('plan'), 'fidelity_vs_plan': last.get('fidelity_vs_plan'),
               'fidelity_vs_edges': last.get('fidelity_vs_edges'),
               'paper8_cost': last.get('paper8_cost')}
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=2) + '\n')
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
