"""metrics: lengths, time, rasteriser, chamfer and F1 with known values."""
import math

import numpy as np
import pytest

from betty_vision import metrics

SQUARE = [np.array([[10.0, 10], [20, 10], [20, 20]]), np.array([[30.0, 20], [30, 30]])]


def test_lengths_and_counts():
    assert metrics.pen_down_mm(SQUARE) == pytest.approx(30.0)
    assert metrics.pen_up_mm(SQUARE) == pytest.approx(10.0)
    assert metrics.pen_up_mm(SQUARE, start_mm=(0, 0)) == pytest.approx(10 + math.hypot(10, 10))
    assert metrics.pen_up_mm(SQUARE, end_mm=(30, 40)) == pytest.approx(20.0)
    assert metrics.stroke_count(SQUARE) == 2
    assert metrics.pen_up_mm([]) == 0.0 and metrics.pen_down_mm([]) == 0.0


def test_drawing_time():
    t = metrics.drawing_time_s(SQUARE, pen_down_speed_mm_s=10, pen_up_speed_mm_s=5,
                               lift_time_s=0.5)
    assert t == pytest.approx(30 / 10 + 10 / 5 + 2 * 0.5 * 2)
    with pytest.raises(ValueError, match='speeds'):
        metrics.drawing_time_s(SQUARE, pen_down_speed_mm_s=0)


def test_rasterize_puts_ink_where_the_strokes_are():
    img = metrics.rasterize([np.array([[0.0, 5.0], [10.0, 5.0]])], (10, 10), px_per_mm=4,
                            line_width_mm=0.25)
    assert img.shape == (40, 40) and img.dtype == np.uint8
    rows = np.nonzero(img.any(axis=1))[0]
    assert rows.min() >= 18 and rows.max() <= 21       # v = 5 mm -> row 20 at 4 px/mm
    assert img[:, 0].any() and img[:, 39].any()


def test_rasterize_dots_and_points_raster():
    img = metrics.rasterize([np.array([[5.0, 5.0]])], (10, 10), 4, line_width_mm=1.0)
    assert img[20, 20] == 255 and img[0, 0] == 0
    pts = metrics.points_raster([[0.1, 0.1], [9.9, 9.9], [50, 50]], (10, 10), 4)
    assert pts[0, 0] == 255 and pts[39, 39] == 255 and int(pts.sum()) == 2 * 255


def test_chamfer_and_f1_known_values():
    target = np.zeros((100, 100), np.uint8)
    target[50, 10:90] = 255
    assert metrics.chamfer_mm(target, target, 4) == 0.0
    assert metrics.f1_score(target, target, 4) == (1.0, 1.0, 1.0)
    shifted = np.roll(target, 2, axis=0)                 # 2 px = 0.5 mm at 4 px/mm
    assert metrics.chamfer_mm(shifted, target, 4) == pytest.approx(0.5)
    assert metrics.f1_score(shifted, target, 4, tolerance_mm=1.0)[2] == 1.0
    far = np.roll(target, 12, axis=0)                    # 3 mm away
    assert metrics.f1_score(far, target, 4, tolerance_mm=1.0) == (0.0, 0.0, 0.0)
    half = target.copy()
    half[50, 50:90] = 0                                  # draws half of the target
    p, r, f1 = metrics.f1_score(half, target, 4, tolerance_mm=1.0)
    assert p == 1.0 and r == pytest.approx(44 / 80, abs=0.02)   # 4 px reach past the end
    assert f1 == pytest.approx(2 * p * r / (p + r))


def test_empty_rasters():
    empty = np.zeros((10, 10), np.uint8)
    full = np.full((10, 10), 255, np.uint8)
    assert metrics.chamfer_mm(empty, empty, 1) == 0.0
    assert metrics.chamfer_mm(empty, full, 1) == math.inf
    assert metrics.f1_score(empty, full, 1) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='one shape'):
        metrics.chamfer_mm(empty, np.zeros((5, 5)), 1)


def test_drawing_of_the_plan_matches_its_rasterised_plan():
    img = metrics.rasterize(SQUARE, (40, 40), 4, 0.5)
    fid = metrics.fidelity(img, img, 4)
    assert fid['chamfer_mm'] == 0.0 and fid['f1'] == 1.0


def test_summary():
    s = metrics.summary(SQUARE + [np.array([[1.0, 1.0]])])
    assert s['strokes'] == 3 and s['dots'] == 1 and s['points'] == 6
    assert s['pen_down_mm'] == pytest.approx(30.0) and s['drawing_time_s'] > 0


def test_background_ink_fraction_counts_ink_away_from_the_sitter():
    from betty_description import default
    from betty_vision import planner
    mapping = planner.SheetMapping.fit(default().drawing_area, (100, 100))
    subject = np.zeros((100, 100), bool)
    subject[:, :50] = True                                  # the sitter: the left half
    ink = np.zeros((480, 480), np.uint8)
    ink[100:110, 40:440] = 255                              # a line across the sheet
    share = metrics.background_ink_fraction(ink, subject, mapping, 4.0, tolerance_mm=0.0)
    assert share == pytest.approx(0.5, abs=0.01)
    tolerant = metrics.background_ink_fraction(ink, subject, mapping, 4.0, tolerance_mm=5.0)
    assert tolerant == pytest.approx((200 - 20) / 400, abs=0.01)
    assert metrics.background_ink_fraction(np.zeros_like(ink), subject, mapping) == 0.0
