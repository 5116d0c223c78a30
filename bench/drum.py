"""Bench: drumming timing on the twin, with and without the planner's lag compensation.

    .venv/bin/python bench/drum.py [--pattern betty_kinematics/patterns/rock_beat_100.h2song]
                                   [--out bench/results/drum.json]

Plans the pattern with `drum_planner.plan` and plays it on `betty_sim.twin.Twin(drums=True)`
(no ROS: the same bridge sampling, quantisation and servo model as sim_node), then matches
every planned note to its hit (`betty_bringup.drum.score`). Side by side in the same run:
  * the anchor: lead_s = 0 (the goal crosses the pad at the beat; no compensation of the
    bridge tick and servo lag);
  * the default StrikeParams (lead_s = 0.05 s);
  * both protocols (full10, paper8) for the default.
Reports hits / missed / extra, median and max |timing error|, mean impact speed, plan time
and simulation wall time. Prints a table and writes the JSON.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import platform
import time

from betty_bringup.drum_scoring import score
from betty_sim.twin import Twin

from betty_kinematics import drum_pattern
from betty_kinematics import drum_planner
from betty_sim import commands

REPO = pathlib.Path(__file__).resolve().parents[1]
PATTERN = REPO / 'betty_kinematics' / 'patterns' / 'rock_beat_100.h2song'
RESULTS = REPO / 'bench' / 'results' / 'drum.json'


def play(pattern, params, protocol):
    t0 = time.perf_counter()
    plan = drum_planner.plan(pattern, params=params)
    plan_s = time.perf_counter() - t0
    twin = Twin(settings=commands.BridgeSettings(protocol=protocol), drums=True, ink=False)
    twin.on_trajectory(list(plan.joint_names), plan.t_s.tolist(), plan.q_rad.tolist())
    start = twin.traj_start_s
    t0 = time.perf_counter()
    twin.advance(plan.duration_s + 0.5)
    sim_s = time.perf_counter() - t0
    hits = [dict(e.as_dict(), trajectory_t_s=e.t_s - start) for e in twin.drum_hits.events]
    notes = [{'index': s.index, 't_s': s.t_s, 'pattern_t_s': s.note.t_s, 'pad': s.pad,
              'arm': s.arm, 'speed_m_s': s.speed_m_s, 'velocity': s.note.velocity,
              'source': s.note.source} for s in plan.strikes]
    summary = score({'notes': notes}, hits)['summary']
    return dict(summary, plan_s=round(plan_s, 4), sim_wall_s=round(sim_s, 3),
                pattern_s=round(plan.duration_s, 3), collisions=twin.collision_count)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--pattern', default=str(PATTERN))
    ap.add_argument('--out', default=str(RESULTS))
    args = ap.parse_args(argv)
    pattern = drum_pattern.load(args.pattern)
    default = drum_planner.StrikeParams()
    runs = {
        'anchor lead_s=0, full10': play(pattern, dataclasses.replace(default, lead_s=0.0),
                                        'full10'),
        f'default lead_s={default.lead_s:g}, full10': play(pattern, default, 'full10'),
        f'default lead_s={default.lead_s:g}, paper8': play(pattern, default, 'paper8'),
    }
    cols = ('planned', 'hit', 'missed', 'extra', 'median_error_ms', 'max_abs_error_ms',
            'mean_speed_m_s', 'collisions', 'plan_s', 'sim_wall_s')
    print(f'{"run":32s} ' + ' '.join(f'{c:>16s}' for c in cols))
    for name, r in runs.items():
        print(f'{name:32s} ' + ' '.join(f'{str(r.get(c, "-")):>16s}' for c in cols))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({'pattern': str(pathlib.Path(args.pattern).relative_to(REPO))
                               if str(args.pattern).startswith(str(REPO)) else args.pattern,
                               'machine': platform.platform(), 'load_avg': os.getloadavg(),
                               'runs': runs}, indent=1) + '\n')
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
