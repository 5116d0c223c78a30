"""The drawing area of betty.yaml is drawable: every point reachable within the joint limits,
pen down and pen up, with the arm clear of the sheet, the board and the torso."""
import numpy as np
import pytest

from betty_description import default
import betty_kinematics as bk
from betty_kinematics import workspace

M = default()
LIFT = M.board.pen_lift_m
MIN_GAP_M = 0.010            # smallest allowed gap between an arm link and board / torso
MIN_FOREARM_ANGLE_DEG = 25.0


@pytest.mark.parametrize('lift_m', [0.0, LIFT], ids=['pen_down', 'pen_up'])
def test_whole_drawing_area_is_reachable_within_limits(lift_m):
    grid = workspace.area_grid(61, lift_m)             # 1 mm grid from edge to edge
    r = bk.ik(grid)
    assert r.ok.all(), np.bincount(r.reason.ravel())
    lim = bk.chain().limits_rad
    assert ((r.q >= lim[:, 0]) & (r.q <= lim[:, 1])).all()
    np.testing.assert_allclose(bk.fk(r.q), grid, atol=1e-9)
    # one solution branch over the whole area: strokes never need a branch switch
    assert len(np.unique(r.branch)) == 1


@pytest.mark.parametrize('lift_m', [0.0, LIFT], ids=['pen_down', 'pen_up'])
def test_arm_clears_sheet_board_and_torso_over_the_area(lift_m):
    grid = workspace.area_grid(41, lift_m)
    q = bk.ik(grid).q
    gaps = workspace.clearance(q)
    assert gaps['board'].min() >= MIN_GAP_M
    assert gaps['torso'].min() >= MIN_GAP_M
    # the forearm comes down onto the sheet, it does not lie in it
    elbow, tip = bk.elbow_position(q), bk.fk(q)
    assert (elbow[..., 1] > M.board.top_y_m + 0.05).all()
    down = np.degrees(np.arcsin((elbow[..., 1] - tip[..., 1]) / M.l1_m))
    assert down.min() >= MIN_FOREARM_ANGLE_DEG


def test_approach_from_home_to_any_pen_up_pose_is_clear():
    home = bk.fk(bk.chain().home_rad)
    ends = workspace.area_grid(9, LIFT).reshape(-1, 3)
    t = np.linspace(0.0, 1.0, 60)[:, None, None]
    lines = home + t * (ends - home)
    r = bk.ik(lines)
    assert r.ok.all()
    gaps = workspace.clearance(r.q)
    assert gaps['board'].min() >= MIN_GAP_M and gaps['torso'].min() >= MIN_GAP_M


def test_clearance_sees_a_collision():
    """The check can fail: reaching 5 cm under the sheet puts the forearm through the board,
    an upper arm swung in towards the body goes through the torso."""
    s = M.shoulder_offset_m('right')
    board = np.array(M.board.center_m)
    r = bk.ik(np.array([board[0], M.board.top_y_m - 0.05, board[2]]))
    assert r.ok and workspace.clearance(r.q)['board'] < 0
    q_body = np.array([-1.5707963, -0.5, -0.3])
    assert bk.elbow_position(q_body)[2] < s[2]
    assert workspace.clearance(q_body)['torso'] < 0


def test_area_corners_match_the_model_mapping():
    corners = workspace.area_grid(2)
    expected = M.drawing_area_corners_m()
    got = {tuple(np.round(c, 12)) for c in corners.reshape(-1, 3)}
    assert got == {tuple(np.round(c, 12)) for c in expected}


def test_arms_gap_is_the_distance_between_the_arms_capsules():
    home = np.array([M.arm_pose('home', 'right'), M.arm_pose('home', 'left')])
    gap = workspace.arms_gap(home[0], home[1])
    # at home both arms hang beside the torso, forearms forward: the arms are parallel,
    # 2 * t1 apart, the upper arms the thickest links
    expected = 2 * M.t1_m - 2 * M.body['upper_arm_radius_m']
    assert gap == pytest.approx(expected, abs=1e-9)
    # both hands on one point in front of the chest: the left forearm's rounded end touches
    # the point, which lies on the right pen's axis, so they overlap by at least the pen's
    # radius
    p = np.array([0.27, -0.22, 0.0])
    qr, ql = bk.ik(p, arm='right').q, bk.ik(p, arm='left').q
    assert workspace.arms_gap(qr, ql) <= -M.body['pen_radius_m'] + 1e-9
    # vectorised over configurations
    both = workspace.arms_gap(np.stack([home[0], qr]), np.stack([home[1], ql]))
    assert both.shape == (2,) and both[0] == pytest.approx(expected, abs=1e-9)


def test_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(3)
    a0, a1, b0, b1 = rng.uniform(-1, 1, (4, 100, 3))
    b1[:20] = b0[:20] + (a1[:20] - a0[:20])          # parallel pairs
    got = workspace._segment_distance(a0, a1, b0, b1)
    t = np.linspace(0, 1, 401)
    pa = a0[:, None, :] + (a1 - a0)[:, None, :] * t[:, None]
    pb = b0[:, None, :] + (b1 - b0)[:, None, :] * t[:, None]
    brute = np.linalg.norm(pa[:, :, None] - pb[:, None, :], axis=-1).min(axis=(1, 2))
    assert np.all(got <= brute + 1e-12)
    np.testing.assert_allclose(got, brute, atol=1e-2)
