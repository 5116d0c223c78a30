"""Bench: likeness of Betty's drawings to the sitter, the portrait pipeline vs the old Canny one.

    .venv/bin/python bench/portrait.py [--styles lines,sketch] [--detail medium] [--repeats 3]
                                       [--quick] [--out bench/results]

One core (cv2.setNumThreads(1), the process pinned to one CPU). Photos: bench/portraits
(people.json), the two bundled ones (betty_vision/data) and, if ../shared/faces exists,
einstein, tongue (also Einstein), takeo and breakingbad (two faces: the largest is used).
Per photo (largest face of `face.detect_photo`, as face_edge_node looks at a photo; none:
a "no face found" row) and pipeline (the
portrait pipeline per style, and the anchor "canny": `edges.face_edges` + strokes plan):
  * photo_to_path_s: photo array to the plan's strokes (median of --repeats);
  * strokes, pen-down / pen-up mm, robot time (betty_kinematics.trajectory), the share of
    ink off the sitter (portrait pipeline only);
  * likeness: dlib's descriptor of the drawing (the plan rasterised as the twin draws it,
    0.5 mm pen at 4 px/mm, ink dark on white, aligned on the photo's landmarks mapped onto
    the sheet) against the photo's; rank of the true person among one photo per person.
Writes <out>/portrait.json and <out>/portraits.png (photo frame, line art, drawing per row).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import platform
import statistics
import sys
import time

import benchlib
import cv2
import numpy as np
from PIL import Image

from betty_description import default
from betty_kinematics import trajectory
from betty_vision import data
from betty_vision import drawing_path
from betty_vision import edges
from betty_vision import face
from betty_vision import likeness
from betty_vision import metrics
from betty_vision import planner
from betty_vision import portrait

REPO = pathlib.Path(__file__).resolve().parents[1]
SHARED = REPO.parent / 'shared' / 'faces'
PX_PER_MM, PEN_MM, PANEL, LABEL_PX, MAX_HEIGHT_PX = 4.0, 0.5, 240, 18, 2000
SHARED_PHOTOS = (('einstein.jpg', 'einstein', 1), ('tongue.jpg', 'einstein', 1),
                 ('takeo.ppm', 'takeo_kanade', 1), ('breakingbad.jpg', 'breakingbad_left', 2))
TARGETS = {'distance_max': likeness.SAME_PERSON, 'rank1_share': 0.9, 'background_ink_max': 0.05,
           'robot_time_max_s': 90.0, 'photo_to_path_median_s': 1.0}


def photo_set():
    people = json.loads((REPO / 'bench' / 'portraits' / 'people.json').read_text())
    items = [(REPO / 'bench' / 'portraits' / p['file'], p['person'], p['faces']) for p in people]
    items += [(data.path(data.DEFAULT_FACE), 'eileen_collins', 1),
              (data.path(data.SECOND_FACE), 'grace_hopper', 1)]
    if SHARED.is_dir():
        items += [(SHARED / name, person, n) for name, person, n in SHARED_PHOTOS]
    return items


def read(path):
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:                                   # e.g. GIF on an older OpenCV
        image = cv2.cvtColor(np.array(Image.open(path).convert('RGB')), cv2.COLOR_RGB2BGR)
    return image


def timed_median(fn, repeats):
    samples, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples), out


def new_pipeline(photo, box, style, detail, area):
    art = portrait.make(photo, box, portrait.config_for(style, detail))
    config = planner.PlannerConfig(mode='dots' if style == 'dots' else 'strokes',
                                   pixel_distance=10)
    return art, planner.plan(art.line_art, area, config)


def canny_pipeline(photo, box, area):
    edge = edges.face_edges(photo, box)
    return edge, planner.plan(edge, area, planner.PlannerConfig(mode='strokes'))


def measure(plan, pts_art, photo_desc, model):
    """Plan and landmarks in its pixels (x, y) -> (raster, drawing descriptor, metrics)."""
    raster = metrics.rasterize(plan.strokes, plan.sheet_size_mm, PX_PER_MM, PEN_MM)
    pts = plan.mapping.pixels_to_sheet(pts_art[:, 1], pts_art[:, 0]) * PX_PER_MM
    desc = likeness.describe(np.where(raster > 0, 0, 255).astype(np.uint8), pts)
    s = metrics.summary(plan.strokes)
    points_m = drawing_path.plan_points(plan.strokes, model)[0]
    return raster, desc, {'strokes': s['strokes'], 'pen_down_mm': s['pen_down_mm'],
                          'pen_up_mm': s['pen_up_mm'],
                          'robot_time_s': trajectory.estimate_duration_s(points_m, model=model),
                          'distance': likeness.distance(desc, photo_desc)}


def dlib_confirms(photo, box) -> bool:
    """Does dlib's HOG face detector (independent of the Haar cascade) see a face centred
    in `box`? A box without one is a false detection: its row measures no face."""
    import dlib
    scale = min(1.0, 1000.0 / max(photo.shape[:2]))
    small = cv2.resize(photo, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    x, y, w, h = box
    for r in dlib.get_frontal_face_detector()(np.ascontiguousarray(small[:, :, ::-1]), 1):
        cx, cy = 0.5 * (r.left() + r.right()) / scale, 0.5 * (r.top() + r.bottom()) / scale
        if x <= cx <= x + w and y <= cy <= y + h:
            return True
    return False


def run_photo(path, person, faces, args, model):
    """-> (row, descriptors {pipeline: drawing descriptor, 'photo': ...}, picture panels)."""
    photo = read(path)
    boxes = face.detect_photo(photo)
    row = {'file': path.name, 'person': person, 'faces': faces, 'size_px': photo.shape[1::-1],
           'boxes': boxes, 'status': 'ok' if boxes else 'no face found', 'pipelines': {}}
    if boxes and not dlib_confirms(photo, boxes[0]):
        row['status'] = f'false face: no face in the detected box {boxes[0]}'
    if row['status'] != 'ok':
        return row, {}, None
    box, area, descs, panels = boxes[0], model.drawing_area, {}, None
    for style in args.styles:
        t, (art, plan) = timed_median(
            lambda: new_pipeline(photo, box, style, args.detail, area), args.repeats)
        if 'photo' not in descs:                       # one set of photo landmarks per photo
            photo_pts = art.to_photo(art.points)
            descs['photo'] = likeness.describe(photo, photo_pts)
        raster, descs[style], m = measure(plan, art.points, descs['photo'], model)
        m['background_ink_fraction'] = metrics.background_ink_fraction(
            raster, art.subject, plan.mapping, PX_PER_MM, 1.0)
        row['pipelines'][style] = {'photo_to_path_s': t, **m}
        if panels is None:
            panels = (portrait.crop_frame(photo, art.frame, PANEL)[0], 255 - art.line_art,
                      255 - raster)
    t, (edge, plan) = timed_median(lambda: canny_pipeline(photo, box, area), args.repeats)
    x0, y0, x1, y1 = face.crop_box(box, photo.shape, face.DEFAULT_MARGIN)
    pts_crop = (photo_pts - (x0, y0)) * (edges.DEFAULT_CONFIG.size_px / max(x1 - x0, y1 - y0))
    _, descs['canny'], m = measure(plan, pts_crop, descs['photo'], model)
    row['pipelines']['canny'] = {'photo_to_path_s': t, **m, 'background_ink_fraction': None}
    return row, descs, panels


def summarise(rows, name):
    got = [r['pipelines'][name] for r in rows if name in r['pipelines']]
    if not got:
        return {'photos': 0}
    dist = [g['distance'] for g in got]
    ink = [g['background_ink_fraction'] for g in got if g['background_ink_fraction'] is not None]
    out = {'photos': len(got), 'distance_mean': statistics.mean(dist), 'distance_max': max(dist),
           'same_person_share': sum(d <= likeness.SAME_PERSON for d in dist) / len(got),
           'rank1_share': sum(g['rank'] == 1 for g in got) / len(got),
           'background_ink_max': max(ink) if ink else None,
           'robot_time_max_s': max(g['robot_time_s'] for g in got),
           'photo_to_path_median_s': statistics.median(g['photo_to_path_s'] for g in got)}
    out['met'] = {k: None if out[k] is None else
                  (out[k] >= v if k == 'rank1_share' else out[k] <= v)
                  for k, v in TARGETS.items()}
    return out


def row_label(row, names):
    return row['file'] + ''.join(f'  {n}: d {row["pipelines"][n]["distance"]:.2f} rank '
                                 f'{row["pipelines"][n]["rank"]}' for n in names)


def picture(tiles, path):
    """tiles: [(label, (photo crop, line art, drawing))] -> one row each, in columns."""
    row_h, row_w = PANEL + LABEL_PX, 3 * PANEL
    rows = []
    for label, images in tiles:
        row = np.full((row_h, row_w, 3), 255, np.uint8)
        for k, img in enumerate(images):
            img = cv2.resize(img, (PANEL, PANEL), interpolation=cv2.INTER_AREA)
            row[LABEL_PX:, k * PANEL:(k + 1) * PANEL] = (
                img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
        cv2.putText(row, label, (3, LABEL_PX - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1,
                    cv2.LINE_AA)
        rows.append(row)
    cols = max(1, math.ceil(len(rows) * row_h / MAX_HEIGHT_PX))
    per_col = math.ceil(len(rows) / cols)
    sheet = np.full((per_col * row_h, cols * (row_w + 12) - 12, 3), 255, np.uint8)
    for i, row in enumerate(rows):
        c, r = divmod(i, per_col)
        sheet[r * row_h:(r + 1) * row_h, c * (row_w + 12):c * (row_w + 12) + row_w] = row
    cv2.imwrite(str(path), sheet)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--styles', default='lines,sketch', help='comma-separated')
    parser.add_argument('--detail', default='medium', choices=portrait.DETAILS)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--quick', action='store_true', help='repeats 1')
    parser.add_argument('--out', type=pathlib.Path, default=REPO / 'bench' / 'results')
    args = parser.parse_args()
    args.styles = [s for s in args.styles.split(',') if s]
    args.repeats = 1 if args.quick else args.repeats
    cv2.setNumThreads(1)
    benchlib.pin_one_core()
    load_start = os.getloadavg()
    print('load average (1, 5, 15 min) at start: %.2f %.2f %.2f' % load_start)
    model = default()
    warm = data.load(data.DEFAULT_FACE)                # load dlib's models outside the timing
    warm_art = new_pipeline(warm, face.detect(warm)[0], args.styles[0], args.detail,
                            model.drawing_area)[0]
    likeness.describe(warm, warm_art.to_photo(warm_art.points))
    rows, descs, tiles = [], [], []
    for path, person, faces in photo_set():
        try:
            row, desc, panels = run_photo(path, person, faces, args, model)
        except Exception as exc:                       # a crash is a result, not the end
            row, desc, panels = {'file': path.name, 'person': person, 'faces': faces,
                                 'status': f'error: {exc!r}', 'pipelines': {}}, {}, None
        rows.append(row)
        descs.append(desc)
        tiles.append(panels)
    gallery = {}
    for row, desc in zip(rows, descs):                 # the first photo of each person
        if 'photo' in desc:
            gallery.setdefault(row['person'], desc['photo'])
    for row, desc in zip(rows, descs):
        for name, m in row['pipelines'].items():
            m['rank'] = likeness.rank(desc[name], gallery, row['person'])
    pipelines = args.styles + ['canny']
    print(f'\n{"photo":22s} {"pipeline":8s} {"path s":>7s} {"strokes":>7s} {"down mm":>8s} '
          f'{"up mm":>7s} {"robot s":>7s} {"bg ink":>7s} {"dist":>6s} {"rank":>4s}')
    for row in rows:
        if row['status'] != 'ok':
            print(f'{row["file"]:22s} {row["status"]}')
        for name, m in row['pipelines'].items():
            ink = m['background_ink_fraction']
            print(f'{row["file"]:22s} {name:8s} {m["photo_to_path_s"]:7.3f} {m["strokes"]:7d} '
                  f'{m["pen_down_mm"]:8.0f} {m["pen_up_mm"]:7.0f} {m["robot_time_s"]:7.1f} '
                  f'{"-" if ink is None else f"{ink:.3f}":>7s} {m["distance"]:6.3f} '
                  f'{m["rank"]:4d}')
    summary = {name: summarise(rows, name) for name in pipelines}
    counts = {s: sum(r['status'].startswith(s) for r in rows)
              for s in ('ok', 'no face', 'false face', 'error')}
    print(f'\n{len(rows)} photos: {counts["ok"]} with a face, {counts["no face"]} no face found, '
          f'{counts["false face"]} false faces, {counts["error"]} errors; gallery of '
          f'{len(gallery)} persons')
    print(f'{"summary":24s} ' + ' '.join(f'{p:>8s}' for p in pipelines) + '   target')
    for key, label, target in (
            ('distance_mean', 'mean distance', ''),
            ('distance_max', 'max distance', f'<= {TARGETS["distance_max"]}'),
            ('same_person_share', 'share distance <= 0.6', '1.0'),
            ('rank1_share', 'share rank 1', f'>= {TARGETS["rank1_share"]}'),
            ('background_ink_max', 'max background ink', f'<= {TARGETS["background_ink_max"]}'),
            ('robot_time_max_s', 'max robot time s', f'<= {TARGETS["robot_time_max_s"]:.0f}'),
            ('photo_to_path_median_s', 'median photo to path s',
             f'<= {TARGETS["photo_to_path_median_s"]}')):
        cells = [summary[p].get(key) for p in pipelines]
        print(f'{label:24s} ' + ' '.join('       -' if v is None else f'{v:8.3f}' for v in cells)
              + f'   {target}')
    args.out.mkdir(parents=True, exist_ok=True)
    shown = (args.styles[0], 'canny')
    picture([(row_label(r, shown), t) for r, t in zip(rows, tiles) if t is not None],
            args.out / 'portraits.png')
    out = {'bench': 'portrait', 'targets': TARGETS, 'summary': summary, 'counts': counts,
           'gallery': sorted(gallery), 'photos': rows,
           'config': {'styles': args.styles, 'detail': args.detail, 'repeats': args.repeats,
                      'portrait': {s: portrait.config_for(s, args.detail).__dict__
                                   for s in args.styles},
                      'edges': edges.DEFAULT_CONFIG.__dict__, 'px_per_mm': PX_PER_MM,
                      'pen_mm': PEN_MM, 'shared_faces': SHARED.is_dir()},
           'opencv': cv2.__version__, 'numpy': np.__version__, 'machine': platform.machine(),
           'python': platform.python_version(), 'load_average_1_5_15_start': load_start,
           'load_average_1_5_15': os.getloadavg()}
    (args.out / 'portrait.json').write_text(json.dumps(out, indent=1, default=str) + '\n')
    print(f'wrote {args.out / "portrait.json"} and {args.out / "portraits.png"}')
    if counts['error']:          # a photo the pipeline crashed on fails the bench, loudly
        print(f'bench/portrait.py: {counts["error"]} photos failed with an error',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
