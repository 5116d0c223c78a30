"""Bench: betty_vision planner on 512x512 portraits and on the line art of the portrait bench's
photos, side by side with vpype's linesort; and the paper's Table 3 (point counts of the dots
mode per pixel distance PD).

    .venv/bin/python bench/planner.py [--repeats 7] [--out bench/results/planner.json]

One core (the process is pinned to one CPU). Portraits: the edge images (size_px = 512) of
the face crops of the bundled photos (betty_vision/data), as face_edge_node makes them.
For each portrait, in one run:
  * plan time of `planner.plan` in `strokes` mode (median of --repeats), with its stages;
  * pen-up travel [mm] of our order (greedy nearest neighbour with reversal + 2-opt) against
    vpype 1.15's `linesort` (greedy with flipping, its default) on the very same strokes,
    given to vpype in the traced order (`vpype_cli.execute('linesort', document)`), and
    `linesort --two-opt` for reference; every length is measured by vpype's own
    `LineCollection.pen_up_length()` (between consecutive strokes, no start move);
  * a lower bound of the pen-up travel of any order of those strokes: the minimum spanning
    tree over the strokes, an edge being the shortest distance between two strokes' ends
    (a drawing order is a path through all strokes, hence a spanning tree);
  * Table 3: dots after the pixel reduction of Fig. 11 for PD = 1, 2, 5, 10, 20, for the
    512 px portraits and the 256 px ones face_edge_node publishes by default.
The same measurements on the line art of every photo of bench/portraits/ (the portrait
pipeline's default style, as face_edge_node makes it; photos without a detected face are
listed as skipped).
Targets: plan time <= 100 ms (issue 4); pen-up <= 0.85 x vpype linesort's (issue 4) and
<= 0.85 x vpype `linesort --two-opt` (issue 18). Prints tables and writes the JSON.

What else could shorten the pen-up travel against `linesort --two-opt`, each measured on
the same strokes with vpype's own measure (second table):
  * free start: our ordering for vpype's objective (no move from start_mm; the plan itself
    starts from start_mm, which costs it travel vpype's measure does not count);
  * rotation: a closed stroke (ends within merge_tol_mm; a stroke whose gap is closed by
    ink the merge rule would draw anyway) may start at any of its points; the best start
    of each, given its neighbours, then the order improved again, three rounds;
  * joins: the travels shorter than the twin's ink width (0.5 mm) that the pen could draw
    instead of lifting, and their length;
  * LKH-3 (elkai 2.0.1): the best reordering with reversal that LKH-3 finds (open path,
    free start, each stroke a pair of end nodes joined by a forced edge): what any better
    tour (Or-opt, 2-opt with neighbour lists, ...) could reach at most, near enough;
  * the spanning-tree lower bound of the first table.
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
import cv2
import elkai
import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree
import vpype as vp
import vpype_cli

from betty_description import default
from betty_vision import data
from betty_vision import edges
from betty_vision import face
from betty_vision import metrics
from betty_vision import planner
from betty_vision import portrait as portrait_art

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'planner.json'
TARGET_PLAN_S = 0.100
TARGET_PEN_UP_RATIO = 0.85
TARGET_PEN_UP_RATIO_TWO_OPT = 0.85
PDS = (1, 2, 5, 10, 20)
PORTRAITS = REPO / 'bench' / 'portraits'


def portrait(name, size_px):
    image = data.load(name)
    box = face.detect(image)[0]
    return edges.face_edges(image, box, config=edges.EdgeConfig(size_px=size_px))


def photo_line_art(path):
    """A photo of bench/portraits -> the portrait pipeline's line art, or None (no face)."""
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        return None
    boxes = face.detect(image)
    if len(boxes) == 0:
        return None
    return portrait_art.make(image, face.largest(boxes)).line_art


def spanning_tree_bound_mm(strokes):
    """Lower bound of the pen-up travel of any order of `strokes` [mm]."""
    n = len(strokes)
    if n < 2:
        return 0.0
    ends = np.array([[s[0], s[-1]] for s in strokes])              # (n, 2, 2)
    d = np.linalg.norm(ends[:, None, :, None] - ends[None, :, None, :], axis=-1)
    gap = d.reshape(n, n, 4).min(axis=2)
    np.fill_diagonal(gap, 0.0)
    return float(minimum_spanning_tree(np.where(gap > 0, gap, 1e-12)).sum())


INK_WIDTH_MM = 0.5             # betty_sim.sheet: the twin's line width


def rotate_closed(strokes, close_mm, rounds=3):
    """Closed strokes (ends within close_mm) started at their best point, given their
    neighbours, the order improved again after each round (free start); the best round's
    order (or the order given, if no round shortens it)."""
    seq = [np.asarray(s, dtype=float) for s in strokes]
    closed = [len(s) >= 3 and np.linalg.norm(s[0] - s[-1]) <= close_mm
              and planner.polyline_length(s) > 2 * close_mm for s in seq]
    count = sum(closed)
    if count == 0:
        return seq, 0
    best, best_up = list(seq), planner.pen_up_mm(seq)
    for _ in range(rounds):
        for i, s in enumerate(seq):
            if not (len(s) >= 3 and np.linalg.norm(s[0] - s[-1]) <= close_mm
                    and planner.polyline_length(s) > 2 * close_mm):
                continue
            ring = s[:-1] if np.linalg.norm(s[0] - s[-1]) < 1e-12 else s
            cost = np.zeros(len(ring))
            if i > 0:
                cost += np.linalg.norm(ring - seq[i - 1][-1], axis=1)
            if i + 1 < len(seq):
                cost += np.linalg.norm(ring - seq[i + 1][0], axis=1)
            k = int(np.argmin(cost))
            seq[i] = np.vstack([ring[k:], ring[:k], ring[k:k + 1]])
        seq = planner.improve_order(seq, None)
        if planner.pen_up_mm(seq) < best_up:
            best, best_up = list(seq), planner.pen_up_mm(seq)
    return best, count


def lkh_pen_up_mm(strokes, runs=5):
    """Pen-up travel [mm] of the best open order with reversal that LKH-3 finds."""
    n = len(strokes)
    if n < 2:
        return 0.0
    ends = np.array([[s[0], s[-1]] for s in strokes], dtype=float).reshape(2 * n, 2)
    d = np.linalg.norm(ends[:, None] - ends[None], axis=-1)
    scale = 1000.0                                     # integer micrometres
    big = int(scale * d.max() * 4) + 1                 # each travel costs big more than a stroke
    m = np.full((2 * n + 1, 2 * n + 1), 0, dtype=np.int64)
    m[:2 * n, :2 * n] = np.rint(d * scale).astype(np.int64) + big
    m[2 * n, :] = m[:, 2 * n] = big                    # the free start and end node
    for i in range(n):
        m[2 * i, 2 * i + 1] = m[2 * i + 1, 2 * i] = 0  # the stroke itself
    np.fill_diagonal(m, 0)
    tour = elkai.DistanceMatrix(m.tolist()).solve_tsp(runs=runs)[:-1]
    k = tour.index(2 * n)
    path = tour[k + 1:] + tour[:k]
    pairs = [(path[j], path[j + 1]) for j in range(len(path) - 1)]
    if any(a // 2 != b // 2 for a, b in pairs[::2]):
        raise RuntimeError('LKH-3 tour does not keep every stroke whole')
    return float(sum(d[a, b] for a, b in pairs[1::2]))


def measure(label, edge, area, config, repeats):
    planner.plan(edge, area, config)                      # warm-up
    samples, cpu, plan = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        plan = planner.plan(edge, area, config)
        samples.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    ours_up = line_collection(plan.strokes).pen_up_length()[0]
    unordered_up = line_collection(plan.unordered).pen_up_length()[0]
    vp_lines, vp_time = vpype_sort(plan.unordered, 'linesort')
    vp2_lines, vp2_time = vpype_sort(plan.unordered, 'linesort --two-opt')
    vp_up, vp2_up = vp_lines.pen_up_length()[0], vp2_lines.pen_up_length()[0]
    summary = metrics.summary(plan.strokes)
    free = planner.order_strokes(plan.unordered, None, config.two_opt_passes)
    free_up = line_collection(free).pen_up_length()[0]
    rotated, closed = rotate_closed(free, config.merge_tol_mm)
    rotated_up = line_collection(rotated).pen_up_length()[0]
    gaps = np.array([np.linalg.norm(free[i + 1][0] - free[i][-1])
                     for i in range(len(free) - 1)])
    short = gaps[gaps < INK_WIDTH_MM]
    t0 = time.perf_counter()
    lkh_up = lkh_pen_up_mm(plan.unordered)
    lkh_time = time.perf_counter() - t0
    return {
        'portrait': label, 'edge_pixels': int((edge > 0).sum()),
        'strokes': len(plan.strokes), 'points': summary['points'],
        'pen_down_mm': summary['pen_down_mm'],
        'plan_time_median_s': statistics.median(samples),
        'plan_time_max_s': max(samples),
        'plan_cpu_median_s': statistics.median(cpu),
        'stages_s': {k: v for k, v in plan.stats.items() if k.startswith('time_')},
        'pen_up_unordered_mm': unordered_up, 'pen_up_greedy_mm':
            plan.stats['pen_up_greedy_mm'], 'pen_up_ours_mm': ours_up,
        'pen_up_vpype_linesort_mm': vp_up, 'pen_up_vpype_two_opt_mm': vp2_up,
        'pen_up_lower_bound_mm': spanning_tree_bound_mm(plan.unordered),
        'ratio_vs_linesort': ours_up / vp_up, 'ratio_vs_two_opt': ours_up / vp2_up,
        'vpype_linesort_time_s': vp_time, 'vpype_two_opt_time_s': vp2_time,
        'pen_up_free_start_mm': free_up, 'ratio_free_start_vs_two_opt': free_up / vp2_up,
        'closed_strokes': closed, 'pen_up_rotated_mm': rotated_up,
        'ratio_rotated_vs_two_opt': rotated_up / vp2_up,
        'travels_below_ink_width': int(short.size), 'travel_below_ink_width_mm':
            float(short.sum()), 'ratio_joined_vs_two_opt': (free_up - short.sum()) / vp2_up,
        'pen_up_lkh3_mm': lkh_up, 'ratio_lkh3_vs_two_opt': lkh_up / vp2_up,
        'lkh3_time_s': lkh_time,
        'ratio_bound_vs_two_opt': spanning_tree_bound_mm(plan.unordered) / vp2_up,
    }


def line_collection(strokes):
    return vp.LineCollection([s[:, 0] + 1j * s[:, 1] for s in strokes])


def vpype_sort(strokes, pipeline):
    doc = vp.Document()
    doc.add(line_collection(strokes), 1)
    t0 = time.perf_counter()
    out = vpype_cli.execute(pipeline, doc)
    elapsed = time.perf_counter() - t0
    return out.layers[1], elapsed


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=7)
    parser.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    benchlib.pin_one_core()
    benchlib.print_load()
    area = default().drawing_area
    config = planner.PlannerConfig()
    rows, table3 = [], []
    for name in (data.DEFAULT_FACE, data.SECOND_FACE):
        edge = portrait(name, 512)
        rows.append(measure(name, edge, area, config, args.repeats))
        for size in (512, 256):
            e = edge if size == 512 else portrait(name, 256)
            counts = {pd: len(planner.reduce_pixels(e, pd)[0]) for pd in PDS}
            table3.append({'portrait': name, 'size_px': size,
                           'edge_pixels': int((e > 0).sum()), 'dots': counts})

    art_rows, skipped = [], []
    for photo in sorted(PORTRAITS.glob('*')):
        if photo.suffix.lower() not in ('.jpg', '.png', '.gif', '.ppm'):
            continue
        art = photo_line_art(photo)
        if art is None:
            skipped.append(photo.name)
            continue
        art_rows.append(measure('art:' + photo.name, art, area, config, args.repeats))
    rows += art_rows

    print(f'{"portrait":26s} {"strokes":>7s} {"plan ms":>8s} {"cpu ms":>7s}'
          f' {"pen-up mm: traced":>18s}'
          f' {"greedy":>7s} {"ours":>7s} {"vpype linesort":>15s} {"ratio":>6s}'
          f' {"vpype 2-opt":>12s} {"ratio":>6s} {"bound":>6s}')
    for r in rows:
        print(f'{r["portrait"]:26s} {r["strokes"]:7d} {r["plan_time_median_s"] * 1e3:8.1f} '
              f'{r["plan_cpu_median_s"] * 1e3:7.1f} '
              f'{r["pen_up_unordered_mm"]:18.0f} {r["pen_up_greedy_mm"]:7.0f} '
              f'{r["pen_up_ours_mm"]:7.0f} {r["pen_up_vpype_linesort_mm"]:15.0f} '
              f'{r["ratio_vs_linesort"]:6.3f} {r["pen_up_vpype_two_opt_mm"]:12.0f} '
              f'{r["ratio_vs_two_opt"]:6.3f} {r["pen_up_lower_bound_mm"]:6.0f}')
    if skipped:
        print(f'skipped (no face found): {", ".join(skipped)}')
    print(f'\nagainst vpype linesort --two-opt (= 1), the same strokes, vpype\'s measure: what '
          f'each means reaches (target {TARGET_PEN_UP_RATIO_TWO_OPT})')
    print(f'{"portrait":26s} {"plan":>6s} {"free start":>10s} {"closed":>6s} {"rotated":>8s}'
          f' {"joins<0.5mm":>11s} {"joined":>7s} {"LKH-3":>6s} {"bound":>6s}')
    for r in rows:
        print(f'{r["portrait"]:26s} {r["ratio_vs_two_opt"]:6.3f} '
              f'{r["ratio_free_start_vs_two_opt"]:10.3f} {r["closed_strokes"]:6d} '
              f'{r["ratio_rotated_vs_two_opt"]:8.3f} {r["travels_below_ink_width"]:11d} '
              f'{r["ratio_joined_vs_two_opt"]:7.3f} {r["ratio_lkh3_vs_two_opt"]:6.3f} '
              f'{r["ratio_bound_vs_two_opt"]:6.3f}')
    reach = min(min(r['ratio_rotated_vs_two_opt'], r['ratio_joined_vs_two_opt'],
                    r['ratio_lkh3_vs_two_opt']) for r in rows)
    worst_lkh = max(r['ratio_lkh3_vs_two_opt'] for r in rows)
    print(f'best of any means on any portrait: {reach:.3f}; LKH-3 reordering on the worst '
          f'portrait: {worst_lkh:.3f} (0.85 needs every portrait <= 0.85)')
    print('\nTable 3: dots after pixel reduction (Fig. 11) per pixel distance PD')
    print(f'{"portrait":20s} {"size":>5s} {"edge px":>8s} ' +
          ' '.join(f'{"PD=" + str(pd):>7s}' for pd in PDS))
    for t in table3:
        print(f'{t["portrait"]:20s} {t["size_px"]:5d} {t["edge_pixels"]:8d} ' +
              ' '.join(f'{t["dots"][pd]:7d}' for pd in PDS))
    time_ok = all(r['plan_time_median_s'] <= TARGET_PLAN_S for r in rows)
    cpu_ok = all(r['plan_cpu_median_s'] <= TARGET_PLAN_S for r in rows)
    ratio_ok = all(r['ratio_vs_linesort'] <= TARGET_PEN_UP_RATIO for r in rows)
    two_opt_ok = all(r['ratio_vs_two_opt'] <= TARGET_PEN_UP_RATIO_TWO_OPT for r in rows)
    print(f'\nplan time <= {TARGET_PLAN_S * 1e3:.0f} ms: {"MET" if time_ok else "NOT MET"} (wall), '
          f'{"MET" if cpu_ok else "NOT MET"} (CPU time of the process: a free core); '
          f'pen-up <= {TARGET_PEN_UP_RATIO} x vpype linesort: '
          f'{"MET" if ratio_ok else "NOT MET"}; <= {TARGET_PEN_UP_RATIO_TWO_OPT} x vpype '
          f'linesort --two-opt: {"MET" if two_opt_ok else "NOT MET"}')
    out = {'bench': 'planner', 'targets': {'plan_time_s': TARGET_PLAN_S,
                                           'pen_up_ratio_vs_linesort': TARGET_PEN_UP_RATIO,
                                           'pen_up_ratio_vs_two_opt':
                                               TARGET_PEN_UP_RATIO_TWO_OPT},
           'plan_time_met': time_ok, 'plan_cpu_time_met': cpu_ok, 'pen_up_ratio_met': ratio_ok,
           'pen_up_ratio_vs_two_opt_met': two_opt_ok, 'portraits': rows,
           'ink_width_mm': INK_WIDTH_MM, 'elkai': '2.0.1',
           'skipped_photos': skipped,
           'table3': table3, 'planner_config': config.__dict__, 'repeats': args.repeats,
           'vpype': vp.__version__, 'numpy': np.__version__,
           'machine': platform.machine(), 'python': platform.python_version(),
           'load_average_1_5_15': os.getloadavg()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=str) + '\n')
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
