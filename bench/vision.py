"""Bench: betty_vision face detection + edges per 640x480 frame, side by side with the paper's
configuration.

    .venv/bin/python bench/vision.py [--repeats 5] [--out bench/results/vision.json]

One core (cv2.setNumThreads(1), the process pinned to one CPU). Frames: the bundled photos
(betty_vision/data) and two no-face photos of scikit-image, fitted to 640x480 (scaled to
480 rows x a factor, centred on grey, optionally mirrored), plus a frame with two faces.
The true face box of every frame is known exactly: the box that the paper's detector finds
on the original photo at full resolution, carried through the same scaling, offset and
mirroring.

Per frame, interleaved in one run:
  * anchor = the paper: detectMultiScale on the full-resolution frame, scaleFactor 1.1,
    minNeighbors 3 (and 5), CASCADE_DO_CANNY_PRUNING; then Canny (50, 150) of the largest
    face's grey crop (the paper's manual thresholds);
  * ours = `betty_vision.face.detect` (two passes, see face.py) then
    `betty_vision.edges.face_edges` (CLAHE, bilateral, automatic Canny, cleanup).
Reported: median / p90 time of detection + edges per frame over all frames x repeats, the
same for detection alone, and per frame the boxes, whether the largest box is the true face,
and false detections. "Same detections" = on every frame, our boxes are exactly the paper
boxes (minNeighbors 3) that are true faces (IoU >= 0.5): ours finds every true face the
paper finds and nothing else.
Target (issue 4): median <= 15 ms with the same detections.

Recall and false positives (issue 18): both detectors on every image of the evaluation set
bench/detector_set (face crops and non-face images from public data, see its README), per
split ('tune', 'held_out'). A face counts as found when a box has its centre inside the true
face box and a width of 0.6 to 2.5 times it (the detectors frame faces differently); every
box on a non-face image is a false positive. Target: ours finds every face that the paper's
configuration finds, with no more false positives, and detects >= 8x faster on the frames.
For reference, the same on scikit-image's `lfw_subset` (100 LFW faces, 100 non-faces, 25 px;
upscaled to 160 px with a 16 px replicated border; its licence is unstated, so it is read
from the installed package and not kept here).
Prints tables, writes JSON.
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
import numpy as np
import skimage.data

from betty_vision import data
from betty_vision import edges
from betty_vision import face

REPO = pathlib.Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results' / 'vision.json'
TARGET_MEDIAN_S = 0.015
TARGET_DETECT_SPEEDUP = 8.0
DETECTOR_SET = REPO / 'bench' / 'detector_set'
W, H = 640, 480


def fit_frame(image, scale=1.0, flip=False):
    """-> (frame, transform (s, x0, y0, flip)) mapping photo pixels to frame pixels."""
    h, w = image.shape[:2]
    s = H / h * scale
    resized = cv2.resize(image, (int(round(w * s)), int(round(h * s))),
                         interpolation=cv2.INTER_AREA)
    if flip:
        resized = resized[:, ::-1]
    frame = np.full((H, W, 3), 128, np.uint8)
    y0, x0 = (H - resized.shape[0]) // 2, (W - resized.shape[1]) // 2
    src = resized[max(-y0, 0):max(-y0, 0) + H, max(-x0, 0):max(-x0, 0) + W]
    frame[max(y0, 0):max(y0, 0) + src.shape[0], max(x0, 0):max(x0, 0) + src.shape[1]] = src
    return frame, (s, x0, y0, flip, resized.shape[1])


def carry_box(box, transform):
    s, x0, y0, flip, width = transform
    x, y, w, h = (v * s for v in box)
    if flip:
        x = width - x - w
    return (int(round(x + x0)), int(round(y + y0)), int(round(w)), int(round(h)))


def make_frames():
    photos = {'astronaut': data.load(data.DEFAULT_FACE), 'hopper': data.load(data.SECOND_FACE)}
    truth_photo = {name: face.detect_paper(img)[0] for name, img in photos.items()}
    frames = []
    for name, img in photos.items():
        for scale, flip in ((1.0, False), (1.0, True), (0.85, False), (1.2, False)):
            frame, tr = fit_frame(img, scale, flip)
            label = f'{name} x{scale}{" mirrored" if flip else ""}'
            frames.append((label, frame, [carry_box(truth_photo[name], tr)]))
    # two faces side by side: the astronaut's head region and the hopper photo
    two = np.full((H, W, 3), 128, np.uint8)
    two[90:390, 0:300] = photos['astronaut'][0:300, 80:380]
    small = cv2.resize(photos['hopper'], (320, 375), interpolation=cv2.INTER_AREA)
    two[50:425, 320:640] = small
    ax, ay, aw, ah = truth_photo['astronaut']
    hx, hy, hw, hh = (v * 320 / 512 for v in truth_photo['hopper'])
    frames.append(('two faces', two, [(ax - 80, ay + 90, aw, ah),
                                      (int(round(hx)) + 320, int(round(hy)) + 50,
                                       int(round(hw)), int(round(hh)))]))
    no_face = {'coffee': data.load(data.NO_FACE),
               'cat (chelsea)': skimage.data.chelsea()[:, :, ::-1].copy(),
               'rocket': skimage.data.rocket()[:, :, ::-1].copy()}
    for name, img in no_face.items():
        frames.append((f'{name} (no face)', fit_frame(img)[0], []))
    return frames


def paper_pipeline(gray, min_neighbors=3):
    boxes = face.detect_paper(gray, min_neighbors=min_neighbors)
    edge = cv2.Canny(face.crop(gray, boxes[0]), 50, 150) if boxes else None
    return boxes, edge


def our_pipeline(gray):
    boxes = face.detect(gray)
    edge = edges.face_edges(gray, boxes[0]) if boxes else None
    return boxes, edge


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def match(boxes, truth, min_iou=0.5):
    """-> (true faces found [bool per truth box], false boxes)"""
    found = [any(face.iou(b, t) >= min_iou for b in boxes) for t in truth]
    false = [b for b in boxes if all(face.iou(b, t) < min_iou for t in truth)]
    return found, false


def face_found(box, truth) -> bool:
    """A box finds the true face: centre inside it, width 0.6 to 2.5 times its width."""
    cx, cy = box[0] + box[2] / 2, box[1] + box[3] / 2
    return (truth[0] <= cx <= truth[0] + truth[2] and truth[1] <= cy <= truth[1] + truth[3]
            and 0.6 * truth[2] <= box[2] <= 2.5 * truth[2])


def detector_set_images():
    """-> [(name, grey image, true face box or None, split)] of bench/detector_set."""
    manifest = json.loads((DETECTOR_SET / 'set.json').read_text())
    return [(e['file'], cv2.imread(str(DETECTOR_SET / e['file']), cv2.IMREAD_GRAYSCALE),
             e.get('face_box'), e['split']) for e in manifest['files']]


def lfw_images():
    """-> [(name, grey image, face box or None, 'reference')] from skimage's lfw_subset."""
    out = []
    for i, crop in enumerate(skimage.data.lfw_subset()):
        big = cv2.resize((crop * 255).astype(np.uint8), (160, 160), interpolation=cv2.INTER_CUBIC)
        big = cv2.copyMakeBorder(big, 16, 16, 16, 16, cv2.BORDER_REPLICATE)
        truth = [16, 16, 160, 160] if i < 100 else None
        out.append((f'lfw_subset[{i}]', big, truth, 'reference'))
    return out


def recall_and_false(images):
    """Both detectors on `images` -> per split: faces, found, missed, false positives."""
    per = {}
    for name, gray, truth, split in images:
        row = per.setdefault(split, {'faces': 0, 'non_faces': 0, 'paper_found': 0,
                                     'ours_found': 0, 'paper_false': 0, 'ours_false': 0,
                                     'found_by_paper_missed_by_ours': [],
                                     'false_paper': [], 'false_ours': []})
        boxes = {'paper': face.detect_paper(gray), 'ours': face.detect(gray)}
        if truth is None:
            row['non_faces'] += 1
            for who, b in boxes.items():
                row[f'{who}_false'] += len(b)
                if b:
                    row[f'false_{who}'].append(name)
            continue
        row['faces'] += 1
        hit = {who: any(face_found(x, truth) for x in b) for who, b in boxes.items()}
        row['paper_found'] += hit['paper']
        row['ours_found'] += hit['ours']
        if hit['paper'] and not hit['ours']:
            row['found_by_paper_missed_by_ours'].append(name)
    return per


def print_recall(title, per):
    print(f'\n{title}')
    print(f'{"split":10s} {"faces":>6s} {"paper found":>12s} {"ours found":>11s} '
          f'{"paper-only":>11s} {"non-faces":>10s} {"paper false":>12s} {"ours false":>11s}')
    for split, r in per.items():
        print(f'{split:10s} {r["faces"]:6d} {r["paper_found"]:12d} {r["ours_found"]:11d} '
              f'{len(r["found_by_paper_missed_by_ours"]):11d} {r["non_faces"]:10d} '
              f'{r["paper_false"]:12d} {r["ours_false"]:11d}')
        if r['found_by_paper_missed_by_ours']:
            print(f'  found by the paper only: {", ".join(r["found_by_paper_missed_by_ours"])}')
        if r['false_ours']:
            print(f'  ours false on: {", ".join(r["false_ours"])}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--out', type=pathlib.Path, default=RESULTS)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    benchlib.pin_one_core()
    benchlib.print_load()
    frames = make_frames()
    grays = [(label, cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), truth) for label, f, truth in frames]
    for _, g, _ in grays:                       # warm up the cascade and caches
        our_pipeline(g)
        paper_pipeline(g)

    times = {k: [] for k in ('paper3_total', 'paper5_total', 'ours_total', 'paper3_detect',
                             'ours_detect')}
    results = {}
    for _ in range(args.repeats):
        for label, g, truth in grays:
            t, (pb3, _) = timed(paper_pipeline, g, 3)
            times['paper3_total'].append(t)
            t, (pb5, _) = timed(paper_pipeline, g, 5)
            times['paper5_total'].append(t)
            t, (ob, _) = timed(our_pipeline, g)
            times['ours_total'].append(t)
            t, _ = timed(face.detect_paper, g)
            times['paper3_detect'].append(t)
            t, _ = timed(face.detect, g)
            times['ours_detect'].append(t)
            results[label] = (truth, pb3, pb5, ob)

    rows = []
    all_same = True
    for label, (truth, pb3, pb5, ob) in results.items():
        p_found, p_false = match(pb3, truth)
        o_found, o_false = match(ob, truth)
        p5_found, p5_false = match(pb5, truth)
        paper_true = [b for b in pb3 if b not in p_false]
        same = (len(ob) == len(paper_true) and not o_false
                and all(any(face.iou(o, p) >= 0.5 for o in ob) for p in paper_true))
        all_same &= same
        largest_ok = (bool(ob) and bool(truth)
                      and max(face.iou(ob[0], t) for t in truth) >= 0.5) or (not truth
                                                                              and not ob)
        paper_largest_ok = (bool(pb3) and bool(truth)
                            and max(face.iou(pb3[0], t) for t in truth) >= 0.5) or (
            not truth and not pb3)
        rows.append({
            'frame': label, 'true_faces': truth,
            'paper_mn3_boxes': pb3, 'paper_mn5_boxes': pb5, 'ours_boxes': ob,
            'paper_mn3_true_found': sum(p_found), 'paper_mn3_false': len(p_false),
            'paper_mn5_true_found': sum(p5_found), 'paper_mn5_false': len(p5_false),
            'ours_true_found': sum(o_found), 'ours_false': len(o_false),
            'ours_largest_is_a_true_face': bool(largest_ok),
            'paper_largest_is_a_true_face': bool(paper_largest_ok),
            'same_detections': bool(same),
            'iou_ours_vs_truth': [round(max((face.iou(o, t) for t in truth), default=0), 3)
                                  for o in ob],
        })

    def stats(values):
        values = sorted(values)
        return {'median_s': statistics.median(values),
                'p90_s': values[int(0.9 * (len(values) - 1))], 'n': len(values)}

    summary = {k: stats(v) for k, v in times.items()}
    speedup = summary['paper3_total']['median_s'] / summary['ours_total']['median_s']
    target_met = summary['ours_total']['median_s'] <= TARGET_MEDIAN_S and all_same
    print(f'{"frame":24s} {"truth":>5s} {"paper mn3 (true/false)":>22s} '
          f'{"paper mn5":>10s} {"ours":>10s} {"same":>5s} {"largest ok (paper/ours)":>24s}')
    for r in rows:
        print(f'{r["frame"]:24s} {len(r["true_faces"]):5d} '
              f'{r["paper_mn3_true_found"]:>13d} / {r["paper_mn3_false"]:<6d} '
              f'{r["paper_mn5_true_found"]:>4d} / {r["paper_mn5_false"]:<3d} '
              f'{r["ours_true_found"]:>4d} / {r["ours_false"]:<3d} '
              f'{"yes" if r["same_detections"] else "NO":>5s} '
              f'{str(r["paper_largest_is_a_true_face"]):>12s} / '
              f'{str(r["ours_largest_is_a_true_face"]):<8s}')
    print()
    print(f'{"per 640x480 frame, one core":40s} {"median ms":>10s} {"p90 ms":>8s}')
    names = {'paper3_total': 'paper (mn 3): detect + Canny',
             'paper5_total': 'paper (mn 5): detect + Canny',
             'ours_total': 'ours: detect + edges',
             'paper3_detect': 'paper (mn 3): detect only',
             'ours_detect': 'ours: detect only'}
    for key, name in names.items():
        print(f'{name:40s} {summary[key]["median_s"] * 1e3:10.1f} '
              f'{summary[key]["p90_s"] * 1e3:8.1f}')
    detect_speedup = summary['paper3_detect']['median_s'] / summary['ours_detect']['median_s']
    on_set = recall_and_false(detector_set_images())
    print_recall('evaluation set bench/detector_set (faces found, false positives on non-faces)',
                 on_set)
    on_lfw = recall_and_false(lfw_images())
    print_recall('reference: skimage lfw_subset', on_lfw)
    recall_met = (all(not r['found_by_paper_missed_by_ours'] and r['ours_false'] <= r['paper_false']
                      for r in on_set.values()) and detect_speedup >= TARGET_DETECT_SPEEDUP)
    print(f'\nissue 18 target (every paper face of the set found, no more false positives, '
          f'detection >= {TARGET_DETECT_SPEEDUP:.0f}x faster): detect speed-up '
          f'{detect_speedup:.1f}x: {"MET" if recall_met else "NOT MET"}')
    print(f'\nspeed-up (median, detect + edges): {speedup:.1f}x; same detections on every '
          f'frame: {all_same}; target median <= {TARGET_MEDIAN_S * 1e3:.0f} ms with the same '
          f'detections: {"MET" if target_met else "NOT MET"}')

    out = {'bench': 'vision', 'target_median_s': TARGET_MEDIAN_S, 'target_met': target_met,
           'same_detections_all_frames': all_same, 'speedup_median': speedup,
           'detect_speedup_median': detect_speedup,
           'target_detect_speedup': TARGET_DETECT_SPEEDUP, 'recall_target_met': recall_met,
           'detector_set': on_set, 'lfw_subset_reference': on_lfw,
           'times': summary, 'frames': rows, 'repeats': args.repeats,
           'detector_config': face.DEFAULT_CONFIG.__dict__,
           'edge_config': edges.DEFAULT_CONFIG.__dict__,
           'opencv': cv2.__version__, 'machine': platform.machine(),
           'load_average_1_5_15': os.getloadavg(),
           'python': platform.python_version()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=str) + '\n')
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
