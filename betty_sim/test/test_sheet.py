"""The sheet: frame of eq. 14-15, strokes, raster orientation."""
from betty_sim.sheet import Sheet
import numpy as np
import pytest

from betty_description import default


@pytest.fixture
def sheet():
    return Sheet.from_robot(default(), px_per_mm=4.0)


def test_origin_is_the_drawing_areas_first_pixel_corner(sheet):
    r = default()
    a = r.drawing_area
    o = sheet.origin_torso_m
    assert o[0] == pytest.approx(r.t0_m + a.x_start_m)        # eq. 14 at image column 0
    assert o[2] == pytest.approx(r.t1_m - a.z_end_m)          # eq. 15 at image row 0
    assert o[1] == pytest.approx(r.board.top_y_m)
    assert sheet.size_px == (round(a.width_m * 4000), round(a.height_m * 4000))


def test_frames_round_trip(sheet):
    uv = np.random.default_rng(2).uniform(0, 120, size=(50, 2))
    np.testing.assert_allclose(sheet.torso_to_sheet_mm(sheet.sheet_mm_to_torso(uv)), uv,
                               atol=1e-9)
    # u along +x (forward), v along +z (the robot's right)
    d = sheet.sheet_mm_to_torso([[10.0, 0.0]]) - sheet.sheet_mm_to_torso([[0.0, 0.0]])
    np.testing.assert_allclose(d[0], [0.01, 0, 0])
    d = sheet.sheet_mm_to_torso([[0.0, 10.0]]) - sheet.sheet_mm_to_torso([[0.0, 0.0]])
    np.testing.assert_allclose(d[0], [0, 0, 0.01])


def test_a_stroke_along_u_is_a_row_of_the_raster(sheet):
    for u in np.linspace(10, 50, 41):
        sheet.pen(sheet.sheet_mm_to_torso(np.array([u, 20.0])), True)
    sheet.pen(None, False)
    img = sheet.raster()
    rows, cols = np.nonzero(img < 128)
    assert img.dtype == np.uint8 and img.max() == 255
    assert rows.min() >= 20 * 4 - 2 and rows.max() <= 20 * 4 + 2     # v = 20 mm -> row 80
    assert cols.min() == pytest.approx(40, abs=2) and cols.max() == pytest.approx(200, abs=2)


def test_strokes_split_at_pen_up_and_length_is_measured(sheet):
    p = sheet.sheet_mm_to_torso
    for u in (0.0, 10.0):
        sheet.pen(p(np.array([u, 5.0])), True)
    sheet.pen(p(np.array([10.0, 5.0])), False)
    sheet.pen(p(np.array([30.0, 5.0])), True)
    assert len(sheet.strokes) == 1 and len(sheet.all_strokes()) == 2
    assert sheet.ink_length_mm() == pytest.approx(10.0)
    img = sheet.raster()
    assert (img[20, 118:123] < 128).any()                # the dot at u = 30 mm is drawn
    v = sheet.version
    sheet.clear()
    assert sheet.all_strokes() == [] and sheet.version > v
    assert (sheet.raster() == 255).all()


def test_ink_outside_the_area_is_kept_and_clipped(sheet):
    p = sheet.sheet_mm_to_torso
    sheet.pen(p(np.array([-20.0, 60.0])), True)
    sheet.pen(p(np.array([-10.0, 60.0])), True)
    sheet.pen_up()
    assert sheet.ink_length_mm() == pytest.approx(10.0)
    assert (sheet.raster() == 255).all()


def test_samples_in_one_go_are_the_samples_one_by_one(sheet):
    rng = np.random.default_rng(3)
    p = sheet.sheet_mm_to_torso(rng.uniform(0, 120, size=(400, 2)))
    down = rng.uniform(size=400) < 0.7
    one_by_one = Sheet.from_robot(default())
    for pk, dk in zip(p, down):
        one_by_one.pen(pk, dk)
    for a, b in ((0, 1), (1, 57), (57, 58), (58, 300), (300, 400)):   # batches of any size
        sheet.pen_samples(p[a:b], down[a:b])
    assert sheet.version == one_by_one.version
    got, want = sheet.all_strokes(), one_by_one.all_strokes()
    assert len(got) == len(want) > 10
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
