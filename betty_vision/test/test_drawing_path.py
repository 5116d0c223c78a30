"""drawing_path: sheet mm <-> torso m, the pen-up/pen-down contract, round trip."""
import numpy as np
import pytest

from betty_description import default
from betty_vision import drawing_path


@pytest.fixture(scope='module')
def model():
    return default()


def test_sheet_origin_is_the_drawing_area_corner(model):
    origin = drawing_path.sheet_origin_m(model)
    area = model.drawing_area
    assert origin[0] == pytest.approx(model.t0_m + area.x_start_m)
    assert origin[1] == pytest.approx(model.board.top_y_m)
    assert origin[2] == pytest.approx(model.t1_m - area.z_end_m)


def test_image_axes_map_forward_and_to_the_right(model):
    p = drawing_path.sheet_to_torso([[0, 0], [10, 0], [0, 10]], model)
    assert p[1, 0] - p[0, 0] == pytest.approx(0.010) and p[1, 2] == p[0, 2]   # u -> +x
    assert p[2, 2] - p[0, 2] == pytest.approx(0.010) and p[2, 0] == p[0, 0]   # v -> +z


def test_drawing_area_lies_on_the_board(model):
    area = model.drawing_area
    corners = drawing_path.sheet_to_torso(
        [[0, 0], [1000 * area.width_m, 1000 * area.height_m]], model)
    c, s = np.array(model.board.center_m), np.array(model.board.size_m)
    assert (corners[:, 0] >= c[0] - s[0] / 2).all() and (corners[:, 0] <= c[0] + s[0] / 2).all()
    assert (corners[:, 2] >= c[2] - s[2] / 2).all() and (corners[:, 2] <= c[2] + s[2] / 2).all()


def test_each_stroke_is_up_down_up(model):
    strokes = [np.array([[0.0, 0], [10, 0], [10, 10]]), np.array([[50.0, 50]])]
    points, down = drawing_path.plan_points(strokes, model)
    assert down.tolist() == [False, True, True, True, False, False, True, False]
    top, lift = model.board.top_y_m, model.board.pen_lift_m
    assert np.allclose(points[down, 1], top) and np.allclose(points[~down, 1], top + lift)
    np.testing.assert_array_equal(drawing_path.pen_is_down(points, model), down)
    assert np.allclose(points[0, [0, 2]], points[1, [0, 2]])     # lift straight above
    back = drawing_path.strokes_from_points(points, model)
    assert len(back) == 2
    for a, b in zip(back, strokes):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_empty_plan(model):
    points, down = drawing_path.plan_points([], model)
    assert points.shape == (0, 3) and down.shape == (0,)
    assert drawing_path.strokes_from_points(points, model) == []
