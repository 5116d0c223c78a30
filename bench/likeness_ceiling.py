"""Bench: how close to its sitter can a drawing get? The likeness instrument's ceiling.

    .venv/bin/python bench/likeness_ceiling.py [--out bench/results]

The same photos, faces and instrument as bench/portrait.py (dlib's descriptor against the
sitter's photo, rank among one photo per person). Per photo, five renderings of the same
frame, from the photo itself down to what Betty draws:
  * photo_grey: the frame's grey inside the subject mask, white around it (not a drawing:
    what the instrument gives a perfect tonal rendering);
  * xdog: Winnemoeller's XDoG (2012; sigma 1 px, k 1.6, p 20, eps 0, phi 10) of the frame,
    soft grey, inside the subject mask, not drawn: the classical line art that issue 14
    took as its reference;
  * line_art: the portrait's line art (style lines, detail medium), not drawn;
  * drawing: that line art planned and rasterised as the twin draws it (bench/portrait.py);
  * tonal: the line art plus tone over the whole subject, the face included, hatched in
    bands by the smoothed grey / the skin's median grey (< TONE_LEVELS, spacings
    TONE_SPACING_PX, back and forth: `portrait.hatch_layer`), planned and rasterised; with
    its robot time, it shows what tone buys and what it costs.
Prints a table and writes <out>/likeness_ceiling.json.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import sys

import benchlib
import cv2
import numpy as np
import portrait as bench_portrait

from betty_description import default
from betty_vision import face
from betty_vision import likeness
from betty_vision import planner
from betty_vision import portrait

REPO = pathlib.Path(__file__).resolve().parents[1]
TONE_LEVELS = (0.85, 0.65, 0.45)        # tone where the smoothed grey < level x skin grey
TONE_SPACING_PX = (6.0, 3.0, 2.0)       # ... hatched at these spacings [line-art px]
RENDERINGS = ('photo_grey', 'xdog', 'line_art', 'drawing', 'tonal')


def xdog(gray01: np.ndarray, sigma=1.0, k=1.6, p=20.0, eps=0.0, phi=10.0) -> np.ndarray:
    """Winnemoeller's XDoG, soft: (N, N) float in [0, 1] -> (N, N) float in [0, 1]."""
    s = ((1 + p) * cv2.GaussianBlur(gray01, (0, 0), sigma)
         - p * cv2.GaussianBlur(gray01, (0, 0), sigma * k))
    return np.where(s >= eps, 1.0, 1.0 + np.tanh(phi * (s - eps)))


def tone_bands(norm: np.ndarray, subject: np.ndarray, points: np.ndarray) -> list:
    """-> [(region, spacing_px, angle_rad)], darkest first, bands that do not overlap."""
    smooth = cv2.GaussianBlur(norm, (0, 0), 2.0).astype(float)
    skin = float(np.median(smooth[portrait.face_hull(points, norm.shape[0])]))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    out, darker = [], np.zeros(norm.shape, bool)
    for level, spacing in sorted(zip(TONE_LEVELS, TONE_SPACING_PX)):
        dark = cv2.morphologyEx(((smooth < level * skin) & subject).astype(np.uint8),
                                cv2.MORPH_OPEN, kernel) > 0
        grown = cv2.dilate(darker.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        out.append((dark & ~grown, spacing, np.pi / 4))
        darker |= dark
    return out


def run_photo(path, person, model):
    photo = bench_portrait.read(path)
    boxes = face.detect_photo(photo)
    if not boxes or not bench_portrait.dlib_confirms(photo, boxes[0]):
        return None
    config = portrait.config_for('lines', 'medium')
    art = portrait.make(photo, boxes[0], config)
    photo_desc = likeness.describe(photo, art.to_photo(art.points))
    crop, _ = portrait.crop_frame(photo, art.frame, config.size_px)
    gray = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    undrawn = {
        'photo_grey': np.where(art.subject, gray, 255).astype(np.uint8),
        'xdog': np.where(art.subject, 255 * xdog(gray.astype(np.float32) / 255), 255
                         ).clip(0, 255).astype(np.uint8),
        'line_art': 255 - art.line_art}
    row = {'file': path.name, 'person': person, 'renderings': {}}
    descs = {'photo': photo_desc}
    for name, image in undrawn.items():
        descs[name] = likeness.describe(image, art.points)
        row['renderings'][name] = {'distance': likeness.distance(descs[name], photo_desc)}
    norm = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(4, 4)).apply(gray)
    keep_out = cv2.dilate(art.line_art, np.ones((3, 3), np.uint8)) > 0
    hatching = portrait.hatch_layer(tone_bands(norm, art.subject, art.points), keep_out, config)
    strokes_config = planner.PlannerConfig(pixel_distance=10)
    for name, mask in (('drawing', art.line_art > 0), ('tonal', (art.line_art > 0) | hatching)):
        plan = planner.plan(np.where(mask, 255, 0).astype(np.uint8), model.drawing_area,
                            strokes_config)
        _, descs[name], m = bench_portrait.measure(plan, art.points, photo_desc, model)
        row['renderings'][name] = {k: m[k] for k in ('distance', 'robot_time_s', 'pen_down_mm')}
    return row, descs


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=pathlib.Path, default=REPO / 'bench' / 'results')
    args = parser.parse_args()
    cv2.setNumThreads(1)
    benchlib.pin_one_core()
    load = os.getloadavg()
    print('load average (1, 5, 15 min) at start: %.2f %.2f %.2f' % load)
    model = default()
    rows, descs = [], []
    for path, person, _ in bench_portrait.photo_set():
        got = run_photo(path, person, model)
        if got is None:
            print(f'{path.name:22s} no face found (or a false one): not measured')
            continue
        rows.append(got[0])
        descs.append(got[1])
    gallery = {}
    for row, desc in zip(rows, descs):
        gallery.setdefault(row['person'], desc['photo'])
    for row, desc in zip(rows, descs):
        for name, m in row['renderings'].items():
            m['rank'] = likeness.rank(desc[name], gallery, row['person'])
    print(f'\n{"photo":22s} ' + ' '.join(f'{n:>10s}' for n in RENDERINGS)
          + f' {"drawing s":>9s} {"tonal s":>8s}')
    for row in rows:
        r = row['renderings']
        print(f'{row["file"]:22s} ' + ' '.join(f'{r[n]["distance"]:10.3f}' for n in RENDERINGS)
              + f' {r["drawing"]["robot_time_s"]:9.1f} {r["tonal"]["robot_time_s"]:8.1f}')
    summary = {}
    for name in RENDERINGS:
        dist = [row['renderings'][name]['distance'] for row in rows]
        summary[name] = {
            'distance_mean': statistics.mean(dist), 'distance_max': max(dist),
            'within_same_person': sum(d <= likeness.SAME_PERSON for d in dist),
            'rank1': sum(row['renderings'][name]['rank'] == 1 for row in rows)}
        if name in ('drawing', 'tonal'):
            times = [row['renderings'][name]['robot_time_s'] for row in rows]
            summary[name].update(robot_time_median_s=statistics.median(times),
                                 robot_time_max_s=max(times))
    print(f'\n{"summary (" + str(len(rows)) + " photos)":22s} '
          + ' '.join(f'{n:>10s}' for n in RENDERINGS))
    for key, label, fmt in (('distance_mean', 'mean distance', '10.3f'),
                            ('distance_max', 'max distance', '10.3f'),
                            ('within_same_person', 'distance <= 0.6', '10d'),
                            ('rank1', 'sitter ranked first', '10d')):
        print(f'{label:22s} ' + ' '.join(format(summary[n][key], fmt) for n in RENDERINGS))
    print(f'{"robot time median s":22s} {"":>32s}'
          + ' '.join(f'{summary[n]["robot_time_median_s"]:10.1f}' for n in ('drawing', 'tonal')))
    print(f'{"robot time max s":22s} {"":>32s}'
          + ' '.join(f'{summary[n]["robot_time_max_s"]:10.1f}' for n in ('drawing', 'tonal')))
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / 'likeness_ceiling.json'
    out.write_text(json.dumps({'load_average_start': load, 'tone_levels': TONE_LEVELS,
                               'tone_spacing_px': TONE_SPACING_PX, 'summary': summary,
                               'rows': rows}, indent=1))
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
