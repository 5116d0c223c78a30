"""Bench: the visual-servoing loop (issue 10): frames processed per second and tracking error,
next to the vision pipeline's own per-frame time, measured in the same run.

    .venv/bin/python bench/track.py [--duration-s 15] [--rates 15,30] [--out FILE.json]

Rows:
  * graph @ R Hz: `betty track --duration-s D --rate-hz R` (sim_node with the sitter and the
    head camera at R Hz of sim time, real-time factor 1, and head_tracker_node, as
    processes): frames the tracker processed per sim second and per wall second, settling
    time and steady centre error (fraction of the image width) from its track.json, and the
    tracker's own face.detect time per frame.
  * in-process @ R Hz: tests/track_loop.simulate (twin, head camera, face.detect and the
    IBVS controller in one process, each command applied after its own measured vision
    time): the same error figures, and the wall time per frame split into render, detect
    and the rest (physics, controller).
  * anchors, on head-camera frames of the same scene (the frames the in-process run kept):
    face.detect (the pipeline's detector, fast two-pass) and face.detect_paper (the paper's
    full-resolution configuration) per frame, interleaved, the process on one core; and
    one HeadTracker.update.
Prints a table and writes JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import benchlib  # noqa: E402

os.environ.setdefault('MUJOCO_GL', 'egl')
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'tests'))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import track_loop  # noqa: E402

from betty_bringup import track_analysis  # noqa: E402
from betty_vision import data  # noqa: E402
from betty_vision import face  # noqa: E402
from betty_vision import head_tracker  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'track.json'
BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'
# a DDS domain of its own: the head commands must not reach another sim_node on this machine
PRIVATE_DOMAIN = str(60 + os.getpid() % 40)


def graph_run(duration_s: float, rate_hz: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        res = subprocess.run([str(BETTY), 'track', '--out', tmp, '--duration-s',
                              str(duration_s), '--rate-hz', str(rate_hz)],
                             capture_output=True, text=True, timeout=10 * duration_s + 120,
                             env=dict(os.environ, ROS_DOMAIN_ID=PRIVATE_DOMAIN))
        wall = time.monotonic() - t0
        report = json.loads((pathlib.Path(tmp) / 'track.json').read_text())
    m, loop = report.get('metrics', {}), report.get('loop', {})
    return {'exit_code': res.returncode, 'reason': report['exit']['reason'],
            'wall_s': wall, 'rate_hz': rate_hz,
            'frames_per_sim_s': loop.get('frames_processed_per_sim_s'),
            'frames_per_wall_s': loop.get('frames_processed_per_wall_s'),
            'measured_real_time_factor': loop.get('measured_real_time_factor'),
            'detect_ms_mean': 1000 * loop.get('detect_s_mean', float('nan')),
            'detect_ms_p95': 1000 * loop.get('detect_s_p95', float('nan')),
            'settling_time_s': m.get('settling_time_s'),
            'steady_error_mean_frac': m.get('steady_error_mean_frac'),
            'steady_error_max_frac': m.get('steady_error_max_frac'),
            'steady_missed_frames': m.get('steady_missed_frames'),
            'frames': m.get('frames')}


def in_process_run(duration_s: float, rate_hz: float):
    t0 = time.monotonic()
    samples, frames = track_loop.simulate(data.path(), duration_s, rate_hz, keep_every_s=0.5)
    wall = time.monotonic() - t0
    m = track_analysis.metrics([s.t_s for s in samples], [s.error_frac for s in samples])
    detect = np.array([s.detect_s for s in samples])
    row = {'rate_hz': rate_hz, 'wall_s': wall, 'frames': len(samples),
           'frames_per_sim_s': (len(samples) - 1) / (samples[-1].t_s - samples[0].t_s),
           'frames_per_wall_s': len(samples) / wall,
           'wall_ms_per_frame': 1000 * wall / len(samples),
           'detect_ms_mean': 1000 * float(detect.mean()),
           'detect_ms_p95': 1000 * float(np.percentile(detect, 95)),
           'settling_time_s': m['settling_time_s'],
           'steady_error_mean_frac': m.get('steady_error_mean_frac'),
           'steady_error_max_frac': m.get('steady_error_max_frac'),
           'steady_missed_frames': m.get('steady_missed_frames')}
    return row, [bgr for _, bgr in frames]


def render_ms(repeats: int = 30) -> float:
    from betty_sim.camera_stream import HeadCameraStream
    from betty_sim.sitter import Sitter
    from betty_sim.twin import Twin
    twin = Twin(sitter=Sitter.from_file(data.path()), ink=False, contacts=False)
    stream = HeadCameraStream(twin, 15.0)
    twin.advance(0.1)
    stream.renderer.render()
    t0 = time.perf_counter()
    for _ in range(repeats):
        stream.renderer.render()
    out = 1000 * (time.perf_counter() - t0) / repeats
    stream.close()
    return out


def anchors(frames, repeats: int) -> dict:
    fast, paper = [], []
    for _ in range(repeats):
        for f in frames:
            t0 = time.perf_counter()
            face.detect(f)
            fast.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            face.detect_paper(f)
            paper.append(time.perf_counter() - t0)
    ctl = head_tracker.HeadTracker.from_robot(__import__('betty_description').default())
    t0 = time.perf_counter()
    for k in range(2000):
        ctl.update(0.01 * k, (300 + k % 40, 200, 110, 110))
    update_us = 1e6 * (time.perf_counter() - t0) / 2000
    return {'frames': len(frames), 'repeats': repeats,
            'detect_fast_ms_median': 1000 * statistics.median(fast),
            'detect_fast_ms_p90': 1000 * float(np.percentile(fast, 90)),
            'detect_paper_ms_median': 1000 * statistics.median(paper),
            'detect_paper_ms_p90': 1000 * float(np.percentile(paper, 90)),
            'controller_update_us': update_us}


def pct(v):
    return '-' if v is None else f'{100 * v:.1f}'


def num(v, fmt='.1f'):
    return '-' if v is None else format(v, fmt)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration-s', type=float, default=15.0)
    ap.add_argument('--rates', default='15,30', help='camera rates [Hz], comma separated')
    ap.add_argument('--repeats', type=int, default=2, help='anchor passes over the frames')
    ap.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(',') if r]

    rows = {}
    frames = []
    for rate in rates:
        rows[f'graph @ {rate:g} Hz'] = graph_run(args.duration_s, rate)
    for rate in rates:
        row, kept = in_process_run(args.duration_s, rate)
        rows[f'in-process @ {rate:g} Hz'] = row
        frames = frames or kept
    render = render_ms()            # as the twin renders: unpinned (llvmpipe uses threads)
    cv2.setNumThreads(1)
    benchlib.pin_one_core()
    anchor = anchors(frames, args.repeats)
    anchor['render_ms'] = render

    print(f"\nvisual servoing, {args.duration_s:g} s of sim time per run, sitter on the "
          'betty.yaml path, bound 10 % of the width')
    head = (f"{'loop':<20} {'frames/s sim':>12} {'frames/s wall':>13} {'settle s':>9} "
            f"{'steady mean %':>13} {'steady max %':>12} {'missed':>6} {'detect ms':>9}")
    print(head)
    print('-' * len(head))
    for name, r in rows.items():
        print(f"{name:<20} {num(r['frames_per_sim_s']):>12} {num(r['frames_per_wall_s']):>13} "
              f"{num(r['settling_time_s'], '.2f'):>9} {pct(r['steady_error_mean_frac']):>13} "
              f"{pct(r['steady_error_max_frac']):>12} {num(r['steady_missed_frames'], 'd'):>6} "
              f"{num(r['detect_ms_mean']):>9}")
    print(f"\nanchors on {anchor['frames']} head-camera frames x {anchor['repeats']} (one core):")
    print(f"  face.detect (pipeline)     median {anchor['detect_fast_ms_median']:.1f} ms, "
          f"p90 {anchor['detect_fast_ms_p90']:.1f} ms per frame")
    print(f"  face.detect_paper (paper)  median {anchor['detect_paper_ms_median']:.1f} ms, "
          f"p90 {anchor['detect_paper_ms_p90']:.1f} ms per frame")
    print(f"  head camera render         {anchor['render_ms']:.1f} ms per frame (unpinned)")
    print(f"  HeadTracker.update         {anchor['controller_update_us']:.1f} us")
    out = {'machine': {'platform': platform.platform(), 'cpus': os.cpu_count(),
                       'loadavg_at_end': os.getloadavg()},
           'duration_s': args.duration_s, 'loops': rows, 'anchors': anchor,
           'when': time.strftime('%Y-%m-%d %H:%M:%S')}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=str) + '\n')
    print(f'\nwrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
