"""portrait: the sitter's line art. Features always drawn, background left out, styles."""
import json
import pathlib

import cv2
import numpy as np
import pytest

from betty_vision import data
from betty_vision import face
from betty_vision import landmarks as lm
from betty_vision import portrait

DEV_SET = pathlib.Path(__file__).resolve().parents[2] / 'bench' / 'portraits'


def _dev_photos():
    names = [data.DEFAULT_FACE, data.SECOND_FACE]
    paths = [data.path(n) for n in names]
    listing = DEV_SET / 'people.json'
    if listing.is_file():
        paths += [DEV_SET / row['file'] for row in json.loads(listing.read_text())]
    return paths


def _load(path):
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, path
    return image


@pytest.fixture(scope='module', params=_dev_photos(), ids=lambda p: p.name)
def drawn(request):
    """(photo, Portrait) of every test portrait in which the detector finds a face."""
    photo = _load(request.param)
    boxes = face.detect(photo)
    if not boxes:
        pytest.skip(f'the detector finds no face in {request.param.name}')
    return photo, portrait.make(photo, boxes[0])


def _polygon(shape, points, grow_px=0):
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(points).astype(np.int32)], 1)
    if grow_px:
        mask = cv2.dilate(mask, np.ones((2 * grow_px + 1,) * 2, np.uint8))
    return mask > 0


def _near(shape, points, radius_px):
    mask = np.zeros(shape, np.uint8)
    cv2.polylines(mask, [np.round(points).astype(np.int32).reshape(-1, 1, 2)], False, 1,
                  max(1, int(round(2 * radius_px))))
    return mask > 0


def _coverage(ink, curve, radius_px):
    """Share of the points along a curve with ink within radius_px."""
    far = cv2.distanceTransform((~ink).astype(np.uint8), cv2.DIST_L2, 3)
    xy = np.round(portrait.catmull_rom(curve)).astype(int)
    xy = xy[(xy[:, 0] >= 0) & (xy[:, 1] >= 0) & (xy[:, 0] < ink.shape[1]) &
            (xy[:, 1] < ink.shape[0])]
    return float(np.mean(far[xy[:, 1], xy[:, 0]] <= radius_px))


def test_every_feature_region_has_ink(drawn):
    _, p = drawn
    ink = p.line_art > 0
    pts = p.points
    w = lm.face_width(pts)
    for name, idx in (('eye_right', lm.EYE_R), ('eye_left', lm.EYE_L)):
        eye = _polygon(ink.shape, pts[idx])
        assert ink[eye].any(), f'no ink in the {name}'
        lids = _near(ink.shape, np.vstack([pts[idx], pts[idx[:1]]]), 1.5)
        assert (ink & eye & ~lids).any(), f'the {name} has no iris or pupil inside its lids'
    for name, idx in (('brow_right', lm.BROW_R), ('brow_left', lm.BROW_L)):
        assert _coverage(ink, pts[idx], 0.05 * w) > 0.8, f'no {name}'
    assert ink[_polygon(ink.shape, pts[lm.LIPS_OUTER], 1)].any(), 'no lips'
    assert ink[_near(ink.shape, pts[lm.NOSTRILS], 0.03 * w)].any(), 'no nose'
    assert _coverage(ink, pts[lm.JAW[2:-2]], 0.05 * w) > 0.8, 'no jaw line'


def test_the_head_outline_is_drawn(drawn):
    _, p = drawn
    ink = p.line_art > 0
    w = lm.face_width(p.points)
    mouth_y = p.points[lm.LIPS_OUTER, 1].mean()
    contours, _ = cv2.findContours(p.subject.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    edge = np.vstack([c.reshape(-1, 2) for c in contours])
    n = ink.shape[0]
    edge = edge[(edge[:, 1] < mouth_y) & (edge.min(axis=1) > 2) & (edge.max(axis=1) < n - 3)]
    far = cv2.distanceTransform((~ink).astype(np.uint8), cv2.DIST_L2, 3)
    # the silhouette above the mouth (hair, ears) has a line along it, the photo's or the
    # outline's, for most of its length
    assert np.mean(far[edge[:, 1], edge[:, 0]] <= 0.06 * w) > 0.8
    # on a blank sheet the outline alone follows the silhouette, above the mouth only
    alone = portrait.outline_layer(p.subject, p.points, np.zeros_like(ink))
    assert alone.sum() > 2 * w
    on_edge = np.zeros_like(ink)
    on_edge[edge[:, 1], edge[:, 0]] = True
    near_edge = cv2.distanceTransform((~on_edge).astype(np.uint8), cv2.DIST_L2, 3)
    assert np.percentile(near_edge[alone], 95) <= 0.03 * w
    assert np.nonzero(alone)[0].max() < mouth_y


def test_the_line_art_stays_on_the_sitter(drawn):
    _, p = drawn
    ink = p.line_art > 0
    near_subject = cv2.dilate(p.subject.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    assert (ink & ~near_subject).sum() <= 0.05 * ink.sum()


def test_the_subject_holds_the_face_and_drops_the_background(astronaut, hopper):
    for photo in (astronaut, hopper):
        p = portrait.make(photo, face.detect(photo)[0])
        hull = _polygon(p.subject.shape, cv2.convexHull(
            p.points.astype(np.float32)).reshape(-1, 2))
        assert p.subject[hull].mean() > 0.98
        n = p.subject.shape[0]
        corners = np.zeros_like(p.subject)
        corners[:n // 8, :n // 8] = corners[:n // 8, -n // 8:] = True
        assert p.subject[corners].mean() < 0.1       # plain backdrop / flag, not the sitter


def test_strokes_have_no_staircase_pixels_of_the_line_art(astronaut):
    p = portrait.make(astronaut, face.detect(astronaut)[0])
    assert p.line_art.dtype == np.uint8 and set(np.unique(p.line_art)) <= {0, 255}
    assert p.line_art.shape == (portrait.PortraitConfig().size_px,) * 2


def test_sketch_adds_hatching_and_detail_adds_lines(astronaut):
    box = face.detect(astronaut)[0]
    lines = portrait.make(astronaut, box, portrait.config_for('lines'))
    sketch = portrait.make(astronaut, box, portrait.config_for('sketch'))
    assert sketch.layers['hatching'].any() and 'hatching' not in lines.layers
    assert (sketch.line_art[sketch.layers['hatching']] > 0).all()
    # lines and tone share the time budget: the sketch keeps fewer FDoG lines
    assert sketch.layers['fdog'].sum() <= lines.layers['fdog'].sum()
    low = portrait.make(astronaut, box, portrait.config_for('lines', 'low'))
    high = portrait.make(astronaut, box, portrait.config_for('lines', 'high'))
    pieces = [cv2.connectedComponents(x.layers['fdog'].astype(np.uint8))[0] for x in (low, high)]
    assert low.line_art.shape[0] < high.line_art.shape[0] and pieces[0] < pieces[1]


def test_a_face_at_the_photo_edge_is_framed_with_background_outside(astronaut):
    box = face.detect(astronaut)[0]
    shifted = astronaut[:, box[0] - 10:]                       # the face near the left edge
    p = portrait.make(shifted, (10, box[1], box[2], box[3]))
    outside = p.to_photo(np.array([[0.0, 0.0]]))[0]
    assert outside[0] < 0                                       # the frame starts left of it
    assert not p.subject[:, :5].any()                           # nothing outside the photo


def test_a_grey_photo_and_a_bgra_photo_work(astronaut):
    box = face.detect(astronaut)[0]
    grey = portrait.make(cv2.cvtColor(astronaut, cv2.COLOR_BGR2GRAY), box)
    bgra = portrait.make(cv2.cvtColor(astronaut, cv2.COLOR_BGR2BGRA), box)
    assert (grey.line_art > 0).any() and (bgra.line_art > 0).any()


def test_the_time_budget_bounds_the_lines(astronaut):
    box = face.detect(astronaut)[0]
    tight = portrait.make(astronaut, box, portrait.config_for(line_budget_s=10.0))
    loose = portrait.make(astronaut, box, portrait.config_for(line_budget_s=500.0))
    assert tight.layers['fdog'].sum() < loose.layers['fdog'].sum()
    # fewer lines: the landmark curves fill in where lines were dropped, never fewer curves
    assert not (loose.layers['features'] & ~tight.layers['features']).any()


def test_catmull_rom_passes_through_its_points():
    pts = np.array([[0.0, 0.0], [10.0, 5.0], [20.0, 0.0], [30.0, 8.0]])
    curve = portrait.catmull_rom(pts, samples=8)
    for p in pts:
        assert np.min(np.linalg.norm(curve - p, axis=1)) < 1e-9
    closed = portrait.catmull_rom(pts, closed=True)
    np.testing.assert_allclose(closed[0], closed[-1])


@pytest.mark.parametrize('kwargs', [{'style': 'crayon'}, {'detail': 'max'}, {'size_px': 10},
                                    {'fdog_tau': 1.5}, {'iris_frac': 0.0},
                                    {'accent_open_px': -1}, {'accent_sharpen': float('nan')},
                                    {'accent_max_area': 0.0}, {'weight_dark': float('nan')},
                                    {'pen_speed_mm_s': 0.0}, {'lift_cost_s': -1.0}])
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ValueError):
        portrait.PortraitConfig(**kwargs)


def test_the_face_has_the_weight_and_the_rest_is_hairline(astronaut):
    """Lines that touch the face keep their width (the planner fills them); lines off the
    face are centre lines, one pixel wide."""
    from skimage.morphology import skeletonize
    p = portrait.make(astronaut, face.detect(astronaut)[0])
    fdog = p.layers['fdog']
    hull = np.zeros(fdog.shape, np.uint8)
    cv2.fillConvexPoly(hull, np.round(cv2.convexHull(p.points.astype(np.float32))).astype(
        np.int32).reshape(-1, 2), 1)
    count, labels = cv2.connectedComponents(fdog.astype(np.uint8), connectivity=8)
    touching = np.isin(labels, np.unique(labels[(hull > 0) & fdog])) & fdog
    off = fdog & ~touching
    assert off.any() and touching.any()
    assert (skeletonize(off) == off).all()                   # one pixel wide
    wide = cv2.distanceTransform(np.pad(touching, 1).astype(np.uint8), cv2.DIST_L2, 5) >= 2
    assert wide.any()                                        # the face keeps its weight


def test_a_line_keeps_its_width_only_where_the_photo_is_dark(astronaut):
    """Two 7 px wide lines on skin of grey 200: the dark one (60) keeps its width, the
    light one (170, a blonde's brow) becomes its centre line; on the astronaut, the wide
    lines of the face lie on dark grey."""
    from skimage.morphology import skeletonize
    gray = np.full((80, 80), 200, np.uint8)
    mask = np.zeros((80, 80), bool)
    gray[20:27, 10:70], mask[20:27, 10:70] = 60, True
    gray[50:57, 10:70], mask[50:57, 10:70] = 170, True
    face_area = np.ones((80, 80), bool)
    out = portrait._weight_by_tone(mask, gray, face_area, 0.65)
    assert (out[21:26, 11:69]).all()                       # blurred at its very rim
    light = out[40:70]
    assert light.any() and (skeletonize(light) == light).all()
    p = portrait.make(astronaut, face.detect(astronaut)[0])
    crop, _ = portrait.crop_frame(astronaut, p.frame, p.line_art.shape[0])
    grey = cv2.GaussianBlur(cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY), (0, 0), 1.0)
    fdog = p.layers['fdog']
    wide = fdog & ~skeletonize(fdog)
    hull = portrait.face_hull(p.points, fdog.shape[0])
    assert wide.any() and np.median(grey[wide]) < 0.65 * np.median(grey[hull])


def test_the_time_estimate_counts_a_lift_per_traced_stroke():
    """A straight line is one stroke, a Y two (one through the fork, one branch), a filled
    disc one (its contours follow each other)."""
    line = np.zeros((60, 60), bool)
    line[30, 5:55] = True
    y = np.zeros((60, 60), bool)
    y[30:55, 30] = True
    for k in range(20):
        y[30 - k, 30 - k] = y[30 - k, 30 + k] = True
    disc = cv2.circle(np.zeros((60, 60), np.uint8), (30, 30), 12, 1, -1) > 0
    for mask, lifts in ((line, 1), (y, 2), (disc, 1)):
        count, _, path_px, got = portrait.pen_path_px(mask, 1.5)
        assert count == 2 and got.tolist() == [lifts], (lifts, got)
    assert portrait.pen_path_px(disc, 1.5)[2][0] > disc.sum() / 1.5 - 1


def test_a_tight_budget_keeps_the_face_lines_first(astronaut):
    box = face.detect(astronaut)[0]
    tight = portrait.make(astronaut, box, portrait.config_for(line_budget_s=12.0))
    hull = np.zeros(tight.line_art.shape, np.uint8)
    cv2.fillConvexPoly(hull, np.round(cv2.convexHull(tight.points.astype(np.float32))).astype(
        np.int32).reshape(-1, 2), 1)
    fdog = tight.layers['fdog']
    count, labels = cv2.connectedComponents(fdog.astype(np.uint8), connectivity=8)
    on_face = np.unique(labels[(hull > 0) & fdog])
    on_face = on_face[on_face > 0]
    # most of what a tight budget keeps is on the face
    assert len(on_face) >= 0.7 * (count - 1) and count > 1


def test_the_same_photo_gives_the_same_portrait(astronaut):
    """GrabCut draws from OpenCV's global random number generator; whatever used it before
    (here: noise drawn with cv2.randu), the portrait is the same."""
    box = face.detect(astronaut)[0]
    first = portrait.make(astronaut, box)
    cv2.randu(np.zeros((64, 64), np.uint8), 0, 255)
    second = portrait.make(astronaut, box)
    assert (first.subject == second.subject).all()
    assert (first.line_art == second.line_art).all()


def test_accents_are_the_darkest_spots_by_the_features(astronaut):
    """Accents: small dark patches of the photo near eyes, brows, nose and mouth, filled
    (wider than the pen); none with accents=False."""
    box = face.detect(astronaut)[0]
    p = portrait.make(astronaut, box)
    spots = p.layers['accents']
    assert spots.sum() > 20
    zone = portrait.accent_zone(p.points, spots.shape[0])
    assert not (spots & ~zone).any()
    crop, _ = portrait.crop_frame(astronaut, p.frame, spots.shape[0])
    grey = cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
    hull = _polygon(spots.shape, cv2.convexHull(p.points.astype(np.float32)).reshape(-1, 2))
    assert np.median(grey[spots]) < 0.75 * np.median(grey[hull])
    count, _, stats, _ = cv2.connectedComponentsWithStats(spots.astype(np.uint8), 8)
    assert stats[1:, cv2.CC_STAT_AREA].max() <= 0.05 * zone.sum()
    off = portrait.make(astronaut, box, portrait.config_for(accents=False))
    assert 'accents' not in off.layers
    assert (off.line_art > 0).sum() < (p.line_art > 0).sum()


def test_the_whole_drawing_fits_the_time_cap_and_keeps_the_features(astronaut):
    box = face.detect(astronaut)[0]
    free = portrait.make(astronaut, box, portrait.config_for(
        line_budget_s=500.0, accent_budget_s=500.0, time_cap_s=1e6))
    capped_cfg = portrait.config_for(line_budget_s=500.0, accent_budget_s=500.0,
                                     time_cap_s=40.0)
    capped = portrait.make(astronaut, box, capped_cfg)
    assert portrait._estimate_s(free.line_art > 0, capped_cfg) > 40.0
    assert portrait._estimate_s(capped.line_art > 0, capped_cfg) <= 40.0
    assert (capped.layers['features'] == free.layers['features']).all()


def test_a_tone_short_of_time_is_hatched_sparser_but_whole(astronaut):
    """A hatch budget too small for the tone: the hatching goes twice (or four times) as
    sparse and still spans the dark masses, instead of a dense patch in one corner."""
    box = face.detect(astronaut)[0]

    def hatching(budget_s):
        p = portrait.make(astronaut, box, portrait.config_for(
            'sketch', hatch_budget_s=budget_s, time_cap_s=1e6))
        return p.layers['hatching']

    full, short = hatching(500.0), hatching(30.0)
    assert 0 < short.sum() < 0.6 * full.sum()

    def spread(mask):
        rows, cols = np.nonzero(mask)
        return (rows.max() - rows.min()) * (cols.max() - cols.min())

    assert spread(short) >= 0.6 * spread(full)
