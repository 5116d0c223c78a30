"""planner: eq. 14-15 mapping, Fig. 11 pixel reduction, stroke tracing, merging, ordering."""
import itertools

import numpy as np
import pytest

from betty_description import default
from betty_vision import edges
from betty_vision import face
from betty_vision import planner


@pytest.fixture(scope='module')
def area():
    return default().drawing_area


@pytest.fixture(scope='module')
def portrait_edges(astronaut):
    return edges.face_edges(astronaut, face.detect(astronaut)[0])


def test_mapping_without_keep_aspect_is_eq_14_15(area):
    m = planner.SheetMapping.fit(area, (200, 100), keep_aspect=False)
    # x' = x W'/W + x'_start, z' = z H'/H - z'_end: u = x' - x'_start, v = z' + z'_end
    uv = m.pixels_to_sheet([0, 199, 50], [0, 99, 10])
    w_mm, h_mm = 1000 * area.width_m, 1000 * area.height_m
    np.testing.assert_allclose(uv, [[0, 0], [99 * w_mm / 100, 199 * h_mm / 200],
                                    [10 * w_mm / 100, 50 * h_mm / 200]])


def test_keep_aspect_fits_and_centres(area):
    m = planner.SheetMapping.fit(area, (200, 100), keep_aspect=True)
    assert m.mm_per_px_col == m.mm_per_px_row == pytest.approx(1000 * area.height_m / 200)
    corners = m.pixels_to_sheet([0, 200], [0, 100])
    assert corners[0, 1] == pytest.approx(0) and corners[1, 1] == pytest.approx(120)
    assert corners[0, 0] == pytest.approx(120 - corners[1, 0])          # centred in u


def test_pixel_reduction_fig_11():
    image = np.zeros((4, 12), np.uint8)
    image[3, :] = 255                      # a run of 12 consecutive pixels
    image[1, [0, 1, 5]] = 255
    rows, cols = planner.reduce_pixels(image, 3)
    assert list(zip(rows, cols)) == [(1, 0), (1, 5), (3, 0), (3, 3), (3, 6), (3, 9)]
    # with PD = 3 a run keeps one pixel, then omits two ("not more than two")
    rows, cols = planner.reduce_pixels(image, 1)
    assert len(rows) == int((image > 0).sum())


def test_pixel_counts_fall_with_pd(portrait_edges):
    counts = [len(planner.reduce_pixels(portrait_edges, pd)[0]) for pd in (1, 2, 5, 10, 20)]
    assert counts[0] == int((portrait_edges > 0).sum())
    assert all(a > b for a, b in zip(counts, counts[1:]))


def test_dots_plan_is_one_point_per_kept_pixel(portrait_edges, area):
    plan = planner.plan(portrait_edges, area, planner.PlannerConfig(mode='dots',
                                                                   pixel_distance=5))
    assert plan.mode == 'dots'
    assert len(plan.strokes) == len(planner.reduce_pixels(portrait_edges, 5)[0])
    assert all(s.shape == (1, 2) for s in plan.strokes)


def test_trace_a_line_a_loop_and_a_junction():
    image = np.zeros((30, 30), bool)
    image[5, 2:20] = True                  # a line
    rr, cc = np.nonzero(np.ones((8, 8), bool))
    ring = (np.maximum(np.abs(rr - 3.5), np.abs(cc - 3.5)) > 3)
    image[15 + rr[ring], 15 + cc[ring]] = True          # a square loop
    image[20:29, 5] = True                 # a T junction
    image[24, 6:12] = True
    lines = planner.trace(image)
    covered = set(map(tuple, np.concatenate(lines)))
    assert covered == set(zip(*np.nonzero(image)))
    for line in lines:                     # 8-connected steps only
        assert np.abs(np.diff(line, axis=0)).max() <= 1
    assert len(lines) == 4                 # line, loop, two pieces of the T (stem + branch)


def test_simplify_keeps_shape_within_tolerance():
    t = np.linspace(0, np.pi, 200)
    arc = np.stack([50 * np.cos(t), 50 * np.sin(t)], 1)
    out = planner.simplify(arc, 0.2)
    assert 5 < len(out) < 60
    assert np.allclose(out[0], arc[0]) and np.allclose(out[-1], arc[-1])
    # every original point lies within the tolerance of the simplified polyline
    seg_a, seg_b = out[:-1], out[1:]
    d = seg_b - seg_a
    rel = arc[:, None, :] - seg_a[None]
    s = np.clip(np.einsum('nkj,kj->nk', rel, d) / np.einsum('kj,kj->k', d, d), 0, 1)
    dist = np.linalg.norm(rel - s[..., None] * d[None], axis=2).min(axis=1)
    assert dist.max() <= 0.2 + 1e-9
    straight = np.stack([np.arange(10.0), np.zeros(10)], 1)
    assert len(planner.simplify(straight, 0.0)) == 2        # collinear points are exact


def _douglas_peucker_one_span_at_a_time(points, tol):
    """The textbook recursion, span by span (the reference of simplify_all)."""
    keep = np.zeros(len(points), bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        seg, rel = points[j] - points[i], points[i + 1:j] - points[i]
        length = np.hypot(seg[0], seg[1])
        dist = (np.abs(rel[:, 0] * seg[1] - rel[:, 1] * seg[0]) / length if length > 1e-12
                else np.hypot(rel[:, 0], rel[:, 1]))
        k = int(np.argmax(dist))
        if dist[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def test_simplify_all_is_the_span_by_span_recursion_on_many_polylines():
    rng = np.random.default_rng(3)
    lines = [np.cumsum(rng.normal(size=(n, 2)), axis=0) for n in (1, 2, 3, 7, 50, 400)]
    lines.append(np.array([[0.0, 0], [1, 1], [2, 0], [1, -1], [0, 0]]))   # closed: ends equal
    lines.append(np.round(lines[4] * 2) / 2)                              # ties in distance
    got = planner.simplify_all(lines, 0.3)
    for line, out in zip(lines, got):
        line = planner._drop_collinear(line)
        want = line if len(line) < 3 else _douglas_peucker_one_span_at_a_time(line, 0.3)
        np.testing.assert_array_equal(out, want)


def test_merge_joins_close_ends_and_not_far_ones():
    a = np.array([[0.0, 0], [10, 0]])
    b = np.array([[20.0, 0], [10.3, 0]])      # its end meets a's end
    c = np.array([[50.0, 50], [60, 50]])
    merged = planner.merge_strokes([a, b, c], 0.5)
    assert len(merged) == 2
    joined = max(merged, key=len)
    assert planner.polyline_length(joined) == pytest.approx(20.0 - 0.3 + 0.3, abs=1e-9)
    assert {tuple(joined[0]), tuple(joined[-1])} == {(0.0, 0.0), (20.0, 0.0)}


def brute_force_pen_up(strokes, start):
    best = np.inf
    for perm in itertools.permutations(range(len(strokes))):
        for flips in itertools.product([False, True], repeat=len(strokes)):
            seq = [strokes[i][::-1] if f else strokes[i] for i, f in zip(perm, flips)]
            best = min(best, planner.pen_up_mm(seq, start))
    return best


def test_greedy_plus_two_opt_is_near_optimal_on_small_cases():
    rng = np.random.default_rng(7)
    for _ in range(5):
        strokes = [rng.uniform(0, 100, (2, 2)) for _ in range(5)]
        ordered = planner.order_strokes(strokes, (0, 0))
        got = planner.pen_up_mm(ordered, (0, 0))
        assert got <= 1.1 * brute_force_pen_up(strokes, (0, 0)) + 1e-9
        # the same strokes, each once, possibly reversed
        key = sorted(tuple(sorted(map(tuple, s))) for s in ordered)
        assert key == sorted(tuple(sorted(map(tuple, s))) for s in strokes)


def same_strokes(a, b):
    key = sorted(tuple(sorted(map(tuple, s))) for s in a)
    return key == sorted(tuple(sorted(map(tuple, s))) for s in b)


@pytest.mark.parametrize('improve', [planner.two_opt, planner.or_opt])
def test_local_search_never_lengthens_and_keeps_the_strokes(improve):
    rng = np.random.default_rng(3)
    strokes = [rng.uniform(0, 100, (3, 2)) for _ in range(40)]
    greedy = planner.order_greedy(strokes, (0, 0))
    better = improve(greedy, (0, 0))
    assert planner.pen_up_mm(better, (0, 0)) <= planner.pen_up_mm(greedy, (0, 0)) + 1e-9
    assert same_strokes(better, strokes)


def test_free_start_orders_for_the_travel_between_strokes_only():
    rng = np.random.default_rng(5)
    for _ in range(4):
        strokes = [rng.uniform(0, 100, (2, 2)) for _ in range(5)]
        greedy = planner.order_greedy(strokes, None)
        assert greedy[0] is strokes[0]                     # vpype's start: the first as given
        ordered = planner.order_strokes(strokes, None)
        assert same_strokes(ordered, strokes)
        got = planner.pen_up_mm(ordered)
        assert got <= planner.pen_up_mm(greedy) + 1e-9
        # a local search: within 15 % of the best order on these cases (the fixed start of
        # the test above: 10 %)
        assert got <= 1.15 * brute_force_pen_up(strokes, None) + 1e-9
    # a start far from every stroke costs nothing when the start is free
    far = [s + 1000.0 for s in strokes]
    assert planner.pen_up_mm(planner.two_opt(far, None)) == pytest.approx(
        planner.pen_up_mm(planner.two_opt(strokes, None)))


def test_a_closed_stroke_starts_where_its_neighbours_are():
    """A ring between two open strokes: entered at its point nearest to them, it costs no
    detour; the ring is drawn whole (the same points), and never a longer travel."""
    t = np.linspace(0, 2 * np.pi, 33)
    ring = np.c_[50 + 10 * np.cos(t), 10 * np.sin(t)]         # from (60, 0), closed
    ring[-1] = ring[0]
    left = np.array([[0.0, -10.0], [38.0, -10.0]])           # ends near (40, -10) ... (50, -10)
    right = np.array([[52.0, -12.0], [100.0, -12.0]])
    seq = [left, ring, right]
    before = planner.pen_up_mm(seq, (0.0, -10.0))
    out = planner.rotate_loops(seq, 1.2, (0.0, -10.0), rounds=2)
    after = planner.pen_up_mm(out, (0.0, -10.0))
    assert after < 0.5 * before
    drawn = [s for s in out if len(s) == len(ring)][0]
    assert np.allclose(drawn[0], drawn[-1])
    assert sorted(map(tuple, np.round(drawn[:-1], 9))) == sorted(map(tuple, np.round(ring[:-1], 9)))
    assert planner.pen_up_mm(planner.rotate_loops(seq, 1.2, (0.0, -10.0), rounds=0),
                             (0.0, -10.0)) == pytest.approx(before)


def test_or_opt_moves_a_stroke_out_of_the_way():
    # a far stroke sits in the middle of a row of strokes: moving it to the end pays
    row = [np.array([[10.0 * k, 0], [10.0 * k + 5, 0]]) for k in range(6)]
    far = np.array([[100.0, 100], [105, 100]])
    seq = row[:3] + [far] + row[3:]
    out = planner.or_opt(seq, (0, 0))
    assert planner.pen_up_mm(out, (0, 0)) < planner.pen_up_mm(seq, (0, 0)) - 100
    assert out[-1] is far or np.array_equal(out[-1], far[::-1])


def test_strokes_plan_of_a_portrait(portrait_edges, area):
    plan = planner.plan(portrait_edges, area)
    assert plan.mode == 'strokes' and not plan.is_empty and plan.message == ''
    pts = np.concatenate(plan.strokes)
    assert pts.min() >= 0 and pts[:, 0].max() <= 120 and pts[:, 1].max() <= 120
    assert all(planner.polyline_length(s) >= 1.5 for s in plan.strokes)
    assert plan.stats['pen_up_mm'] < planner.pen_up_mm(plan.unordered)
    assert plan.stats['pen_up_mm'] <= plan.stats['pen_up_greedy_mm'] + 1e-9


@pytest.mark.parametrize('mode', planner.MODES)
def test_empty_edge_image_gives_an_empty_plan(mode, area):
    plan = planner.plan(np.zeros((64, 64), np.uint8), area, planner.PlannerConfig(mode=mode))
    assert plan.is_empty and 'empty edge image' in plan.message


def test_only_tiny_pieces_say_so(area):
    image = np.zeros((256, 256), np.uint8)
    image[10, 10:12] = 255
    plan = planner.plan(image, area)
    assert plan.is_empty and 'shorter than min_stroke_mm' in plan.message


@pytest.mark.parametrize('kwargs', [dict(mode='spiral'), dict(pixel_distance=0),
                                    dict(simplify_tol_mm=-1.0), dict(start_mm=(1.0,)),
                                    dict(loop_rounds=-1), dict(loop_rounds=1.5)])
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ValueError):
        planner.PlannerConfig(**kwargs)


def test_bad_edge_image_is_rejected(area):
    with pytest.raises(ValueError, match='2-D'):
        planner.plan(np.zeros((4, 4, 3)), area)


def _staircase_share(strokes, step_mm=1.0):
    """Share of the turns of a plan that zigzag: two turns of 20 deg or more in opposite
    directions around a segment shorter than step_mm, the signature of a pixel chain."""
    zigzags = turns = 0
    for s in strokes:
        if len(s) < 4:
            continue
        d = np.diff(s, axis=0)
        length = np.linalg.norm(d, axis=1)
        turn = (np.diff(np.arctan2(d[:, 1], d[:, 0])) + np.pi) % (2 * np.pi) - np.pi
        sharp = np.abs(turn) > np.radians(20)
        zigzags += int((sharp[:-1] & sharp[1:] & (np.sign(turn[:-1]) != np.sign(turn[1:]))
                        & (length[1:-1] < step_mm)).sum())
        turns += len(turn)
    return zigzags / max(1, turns)


def test_smoothing_removes_the_pixel_staircase(astronaut, area):
    from betty_vision import portrait
    art = portrait.make(astronaut, face.detect(astronaut)[0]).line_art
    raw = planner.plan(art, area, planner.PlannerConfig(smooth_mm=0.0))
    smooth = planner.plan(art, area)
    raw_share = _staircase_share(raw.strokes)
    assert raw_share > 0.1                               # traced pixels: ~25 % of the turns
    # what is left is the tight turns of small loops (an iris, a filled blob's contour), not
    # steps: 0.13 of the raw share at smooth_mm 0.5, 0.17 at 0.3, 0.30 at 0.2
    assert _staircase_share(smooth.strokes) < 0.15 * raw_share


def test_smoothing_keeps_the_ends_and_the_shape():
    rng = np.random.default_rng(3)
    t = np.linspace(0, np.pi, 200)
    curve = np.stack([30 * np.cos(t), 30 * np.sin(t)], axis=1)
    stair = np.round(curve / 0.4) * 0.4 + rng.normal(0, 0.01, curve.shape)
    out = planner.smooth(stair, 0.5)
    np.testing.assert_allclose(out[[0, -1]], stair[[0, -1]])
    radius = np.linalg.norm(out, axis=1)
    assert np.abs(radius - 30).max() < 0.4
    loop = np.vstack([curve, curve[::-1][1:]])[:-1]
    loop = np.vstack([loop, loop[:1]])
    closed = planner.smooth(loop, 0.5)
    np.testing.assert_allclose(closed[0], closed[-1])


def _band_image():
    """A 128 px image with a wide bar (9 px) and a hairline (1 px), both 80 px long."""
    image = np.zeros((128, 128), np.uint8)
    image[30:39, 20:100] = 255
    image[90, 20:100] = 255
    return image


def test_bands_fill_lines_wider_than_the_pen_and_leave_thin_ones(area):
    from betty_vision import metrics
    image = _band_image()
    filled = planner.plan(image, area)
    thin = planner.plan(image, area, planner.PlannerConfig(fill_bands=False))
    mm_per_px = filled.mapping.mm_per_px_col
    px_per_mm = 1.0 / mm_per_px              # rasterise at the line art's own pixels
    bar = np.zeros_like(image, bool)
    bar[30:39, 20:100] = True
    for plan, low, high in ((filled, 0.9, 1.01), (thin, 0.0, 0.5)):
        ink = metrics.rasterize(plan.strokes, plan.sheet_size_mm, px_per_mm, 0.5) > 0
        oy = int(round(plan.mapping.offset_v_mm * px_per_mm))
        ox = int(round(plan.mapping.offset_u_mm * px_per_mm))
        crop = ink[oy:oy + 128, ox:ox + 128]
        share = crop[bar].mean()
        assert low <= share <= high, share
        assert crop[90, 30:90].mean() > 0.9                  # the hairline is drawn either way
    # the hairline is one stroke in both; the bar is contours instead of one centre line
    contours, covered = planner.bands(image, 0.5 / mm_per_px)
    assert len(contours) >= 2 and covered[30:39, 20:100].any() and not covered[90].any()
    assert all((c[0] == c[-1]).all() for c in contours)      # closed


def test_bands_of_nothing_and_of_hairlines_only():
    contours, covered = planner.bands(np.zeros((16, 16), np.uint8), 1.3)
    assert contours == [] and not covered.any()
    lines = np.zeros((32, 32), np.uint8)
    lines[5, :] = lines[:, 7] = 255
    contours, covered = planner.bands(lines, 1.3)
    assert contours == [] and not covered.any()
