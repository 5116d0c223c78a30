"""safety: the envelope ik_node checks before it publishes (pen on the area, arm clear)."""
import numpy as np
import pytest

from betty_description import default
from betty_kinematics import safety
from betty_kinematics import trajectory
from betty_kinematics import workspace

M = default()
LIFT = M.board.pen_lift_m


def square():
    a = M.drawing_area
    x = np.array([0.2, 0.8, 0.8, 0.2, 0.2]) * a.width_m + a.x_start_m
    z = np.array([0.2, 0.2, 0.8, 0.8, 0.2]) * a.height_m - a.z_end_m
    sheet = workspace.area_to_torso(x, z)
    return np.vstack([sheet[0] + [0, LIFT, 0], sheet, sheet[-1] + [0, LIFT, 0]])


def test_a_drawing_on_the_area_passes_both_checks():
    path = square()
    assert safety.off_area(path) is None
    assert safety.collision(trajectory.plan(path).q_rad) is None


def test_the_whole_area_is_drawable_with_the_clearance():
    grid = workspace.area_grid(9).reshape(-1, 3)
    path = np.vstack([grid[0] + [0, LIFT, 0], grid, grid[-1] + [0, LIFT, 0]])
    assert safety.collision(trajectory.plan(path).q_rad) is None


@pytest.mark.parametrize('pose', [(0.0, -0.28, 0.04), (0.02, -0.28, 0.08)])
def test_pen_up_poses_at_the_torso_are_a_collision(pose):
    refused = safety.collision(trajectory.plan(np.array([pose])).q_rad)
    assert refused is not None and refused[1] == 'COLLISION' and 'torso' in refused[2]


def test_the_pen_down_off_the_area_is_refused_naming_the_pose():
    path = np.array([(0.15, -0.275, 0.05), (0.15, -0.29, 0.05), (0.15, -0.29, 0.13),
                     (0.15, -0.275, 0.13)])
    index, reason, text = safety.off_area(path)
    assert (index, reason) == (1, 'OFF_AREA') and 'pose 1' in text


def test_pen_up_travel_outside_the_area_is_allowed():
    path = square()
    path[0] += [0.0, 0.0, -0.06]                         # lifted, beside the area
    assert safety.off_area(path) is None


def test_a_larger_clearance_refuses_more():
    q = trajectory.plan(square()).q_rad
    gaps = workspace.clearance(q, 'right')
    least = min(gaps['board'].min(), gaps['torso'].min())
    assert safety.collision(q, clearance_m=least - 1e-4) is None
    assert safety.collision(q, clearance_m=least + 1e-4) is not None
