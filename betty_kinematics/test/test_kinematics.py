"""fk / jacobian / ik of betty_kinematics.kinematics: known poses, round trips, boundaries,
singular poses, bad input, and a cross-check against roboticstoolbox-python's DHRobot."""
import copy
import math
import warnings

from betty_description.model import parse
import numpy as np
import pytest

from betty_description import default
import betty_kinematics as bk
from betty_kinematics import IkReason

ARMS = ('right', 'left')
M = default()
L0, L1 = M.l0_m, M.l1_m
REACH = L0 + L1


def wide_model():
    """The packaged model with the arm joints opened to the servos' full +-150 deg, so that
    both elbow solutions (and the flipped shoulder) are inside the limits for most targets."""
    raw = copy.deepcopy(M.raw)
    half = 0.5 * M.dynamixel.position_range_rad - 1e-6
    for j in raw['joints']:
        if j['name'][:2] in ('r_', 'l_'):
            j['zero_offset_rad'], j['min_rad'], j['max_rad'] = 0.0, -half, half
    return parse(raw)


WIDE = wide_model()


def random_q(rng, n, arm, model=M):
    lim = bk.chain(arm, model).limits_rad
    return rng.uniform(lim[:, 0], lim[:, 1], size=(n, 3))


@pytest.fixture
def strict_numpy():
    """Any numpy floating-point warning (invalid, divide, overflow) raises."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with np.errstate(all='raise'):
            yield


# -- forward kinematics ---------------------------------------------------------------------
@pytest.mark.parametrize('arm', ARMS)
def test_fk_known_poses(arm):
    s = M.shoulder_offset_m(arm)
    side = 1.0 if arm == 'right' else -1.0
    cases = {
        (0.0, 0.0, 0.0): s + [REACH, 0, 0],                       # straight forward
        (-math.pi / 2, 0.0, 0.0): s + [0, -REACH, 0],              # hanging down
        (0.0, math.pi / 2, 0.0): s + [0, 0, REACH],                # along +z
        (0.0, 0.0, -math.pi / 2): s + [L0, L1, 0],                 # forearm flexed up
        (-math.pi / 2, 0.0, -math.pi / 2): s + [L1, -L0, 0],       # home: forearm forward
    }
    for q, expected in cases.items():
        np.testing.assert_allclose(bk.fk(q, arm), expected, atol=1e-15)
    assert side * bk.fk((0.0, 0.0, 0.0), arm)[2] == pytest.approx(M.t1_m)


def test_fk_home_pose_matches_model():
    home = M.pose('home')
    names = M.joint_names
    q = home[[names.index(n) for n in M.arm_joint_names('right')]]
    np.testing.assert_allclose(bk.fk(q), M.shoulder_offset_m('right') + [L1, -L0, 0],
                               atol=1e-15)
    np.testing.assert_array_equal(bk.chain('right').home_rad, q)


@pytest.mark.parametrize('arm', ARMS)
def test_fk_vectorised_over_leading_dims(arm):
    q = random_q(np.random.default_rng(1), 24, arm).reshape(2, 3, 4, 3)
    p = bk.fk(q, arm)
    assert p.shape == (2, 3, 4, 3)
    np.testing.assert_array_equal(p[1, 2, 3], bk.fk(q[1, 2, 3], arm))
    assert bk.jacobian(q, arm).shape == (2, 3, 4, 3, 3)


@pytest.mark.parametrize('arm', ARMS)
def test_fk_equals_plain_dh_matrix_product(arm):
    q = random_q(np.random.default_rng(2), 500, arm)
    frames = bk.dh_transforms(q, arm)
    np.testing.assert_allclose(frames[:, 3, :3, 3], bk.fk(q, arm), atol=1e-15)
    np.testing.assert_allclose(frames[:, 2, :3, 3], bk.elbow_position(q, arm), atol=1e-15)
    rot = frames[:, 3, :3, :3]
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)


@pytest.mark.parametrize('arm', ARMS)
def test_fk_agrees_with_roboticstoolbox_dhrobot(arm):
    rtb = pytest.importorskip('roboticstoolbox')
    sm = pytest.importorskip('spatialmath')
    links = [rtb.RevoluteDH(a=row.a_m, alpha=row.alpha_rad, d=row.d_m) for row in M.dh[arm]]
    robot = rtb.DHRobot(links, base=sm.SE3(*M.shoulder_offset_m(arm)))
    q = random_q(np.random.default_rng(3), 300, arm)
    expected = robot.fkine(q).t
    np.testing.assert_allclose(bk.fk(q, arm), expected, atol=1e-12)


@pytest.mark.parametrize('arm', ARMS)
def test_jacobian_matches_central_differences(arm):
    q = random_q(np.random.default_rng(4), 200, arm)
    eps = 1e-6
    numeric = np.stack([(bk.fk(q + eps * e, arm) - bk.fk(q - eps * e, arm)) / (2 * eps)
                        for e in np.eye(3)], axis=-1)
    np.testing.assert_allclose(bk.jacobian(q, arm), numeric, atol=1e-9)


def test_jacobian_is_singular_when_stretched():
    j = bk.jacobian([-0.4, 0.3, 0.0])
    assert abs(np.linalg.det(j)) < 1e-15
    assert abs(np.linalg.det(bk.jacobian([-0.4, 0.3, -1.0]))) > 1e-4


# -- inverse kinematics: round trips ---------------------------------------------------------
@pytest.mark.parametrize('arm', ARMS)
def test_fk_ik_fk_round_trip_100k(arm, strict_numpy):
    rng = np.random.default_rng(10 + ARMS.index(arm))
    q = random_q(rng, 100_000, arm)
    p = bk.fk(q, arm)
    r = bk.ik(p, arm)
    assert r.ok.all(), np.bincount(r.reason)
    assert (r.reason == IkReason.OK).all()
    err = np.linalg.norm(bk.fk(r.q, arm) - p, axis=-1)
    assert err.max() < 1e-9
    lim = bk.chain(arm).limits_rad
    assert ((r.q >= lim[:, 0]) & (r.q <= lim[:, 1])).all()
    # every solution flagged valid reaches the target, whichever branch it is
    err_all = np.linalg.norm(bk.fk(r.solutions, arm) - p[:, None, :], axis=-1)
    assert err_all[r.solutions_ok].max() < 1e-9


@pytest.mark.parametrize('arm', ARMS)
def test_both_elbow_solutions_round_trip_100k(arm, strict_numpy):
    """With joint limits wide enough for both elbows, both solutions reach every target,
    have opposite elbow signs, and q_prev selects between them."""
    rng = np.random.default_rng(20 + ARMS.index(arm))
    q = random_q(rng, 100_000, arm, WIDE)
    p = bk.fk(q, arm, WIDE)
    r = bk.ik(p, arm, model=WIDE)
    assert r.ok.all()
    both = r.solutions_ok[:, 0] & r.solutions_ok[:, 1]
    assert both.mean() > 0.5           # most targets have both elbows in these limits
    for k in (0, 1):
        err = np.linalg.norm(bk.fk(r.solutions[:, k], arm, WIDE) - p, axis=-1)
        assert err[r.solutions_ok[:, k]].max() < 1e-9
    assert (r.elbow_neg[both, 2] <= 0).all() and (r.elbow_pos[both, 2] >= 0).all()
    # the generating configuration is among the solutions, and q_prev = it picks it back
    # (up to the conditioning of near-singular poses)
    r2 = bk.ik(p, arm, q_prev=q, model=WIDE)
    assert (np.abs(r2.q - q).max(axis=-1) < 1e-6).mean() > 0.999
    # q_prev near the other elbow picks the other elbow
    r_pos = bk.ik(p[both], arm, q_prev=r.elbow_pos[both], model=WIDE)
    np.testing.assert_array_equal(r_pos.branch, 1)


def test_ik_chooses_within_limits_then_nearest():
    q_true = np.array([-1.9, 0.3, -0.9])
    p = bk.fk(q_true)
    r = bk.ik(p)
    assert r.ok and r.branch == 0
    np.testing.assert_allclose(r.q, q_true, atol=1e-12)
    assert not r.solutions_ok[1]        # elbow_pos is hyperextension: out of limits
    # in the wide model both are in limits, q_prev decides
    rw = bk.ik(p, model=WIDE, q_prev=r.elbow_pos.copy())
    assert rw.branch == 1
    rw = bk.ik(p, model=WIDE, q_prev=q_true)
    assert rw.branch == 0


def test_ik_shapes_and_broadcasting():
    p = bk.fk(random_q(np.random.default_rng(5), 12, 'right')).reshape(3, 4, 3)
    r = bk.ik(p, q_prev=np.zeros(3))
    assert r.q.shape == (3, 4, 3) and r.ok.shape == (3, 4) and r.reason.shape == (3, 4)
    assert r.solutions.shape == (3, 4, 4, 3) and r.solutions_ok.shape == (3, 4, 4)
    single = bk.ik(p[1, 2])
    assert single.q.shape == (3,) and single.ok.shape == ()
    np.testing.assert_array_equal(single.q, r.q[1, 2])
    with pytest.raises(ValueError, match='shape'):
        bk.ik(np.zeros((4, 2)))
    with pytest.raises(ValueError, match='q_prev'):
        bk.ik(p, q_prev=np.zeros((5, 3)))
    with pytest.raises(ValueError, match='arm'):
        bk.ik(p, arm='middle')


# -- boundaries, singular poses, failures ------------------------------------------------------
@pytest.mark.parametrize('arm', ARMS)
def test_workspace_outer_boundary(arm, strict_numpy):
    s = M.shoulder_offset_m(arm)
    rng = np.random.default_rng(6)
    q = random_q(rng, 2000, arm)
    q[:, 2] = 0.0                                   # stretched: on the outer sphere
    p = bk.fk(q, arm)
    r = bk.ik(p, arm)
    assert r.ok.all()
    assert np.linalg.norm(bk.fk(r.q, arm) - p, axis=-1).max() < 1e-9
    np.testing.assert_allclose(r.q[:, 2], 0.0, atol=1e-6)   # both elbows meet at q3 = 0
    direction = (p - s) / REACH
    beyond = bk.ik(s + direction * (REACH + 1e-6), arm)
    assert not beyond.ok.any() and (beyond.reason == IkReason.TOO_FAR).all()
    within_tol = bk.ik(s + direction * (REACH + 5e-10), arm)
    assert within_tol.ok.all()


@pytest.mark.parametrize('arm', ARMS)
def test_workspace_inner_boundary(arm, strict_numpy):
    s = M.shoulder_offset_m(arm)
    inner = abs(L0 - L1)
    r = bk.ik(np.array([s, s + [0.5 * inner, 0, 0], s + [0, -0.9 * inner, 0]]), arm)
    assert (r.reason == IkReason.TOO_CLOSE).all() and not r.ok.any()
    # just outside the folded arm: geometrically fine, but needs |q3| ~ pi
    r = bk.ik(s + [0.0, -(inner + 1e-4), 0.0], arm)
    assert r.reason == IkReason.JOINT_LIMITS
    assert np.isfinite(r.solutions).all()


@pytest.mark.parametrize('arm', ARMS)
def test_target_on_shoulder_frontal_axis(arm, strict_numpy):
    """On the q1 axis q1 is free: stretched along it is reachable (q1 from q_prev); closer
    points on the axis lie in the unreachable cone around it."""
    s = M.shoulder_offset_m(arm)
    side = 1.0 if arm == 'right' else -1.0
    target = s + [0.0, 0.0, side * REACH]
    q_prev = np.array([-1.0, side * 1.2, -0.5])
    r = bk.ik(target, arm, q_prev=q_prev)
    assert r.ok
    assert r.q[0] == pytest.approx(-1.0)
    assert r.q[1] == pytest.approx(side * math.pi / 2)
    assert np.linalg.norm(bk.fk(r.q, arm) - target) < 1e-9
    cone = bk.ik(np.array([s + [0, 0, side * 0.25], s + [1e-3, 0, side * 0.3]]), arm)
    assert (cone.reason == IkReason.SHOULDER_AXIS).all()
    assert np.isfinite(cone.q).all() and np.isfinite(cone.solutions).all()


def test_target_on_shoulder_lateral_axis(strict_numpy):
    """rho = 0 (tip folded onto the q2 axis) leaves q2 free; it is taken from q_prev."""
    q = np.array([-0.7, 0.0, -math.acos(-L0 / L1)])
    p = bk.fk(q, model=WIDE)
    r = bk.ik(p, model=WIDE, q_prev=[-0.7, 0.4, -2.5])
    assert r.ok
    assert r.q[1] == pytest.approx(0.4)
    assert np.linalg.norm(bk.fk(r.q, model=WIDE) - p) < 1e-9
    assert bk.ik(p).reason == IkReason.JOINT_LIMITS       # |q3| = 2.59 > the elbow's 2.3


def test_out_of_limit_target():
    s = M.shoulder_offset_m('right')
    behind = s + [-0.25, -0.1, 0.0]       # behind the shoulder: needs q1 ~ +-pi
    r = bk.ik(behind)
    assert not r.ok and r.reason == IkReason.JOINT_LIMITS and r.branch == -1
    np.testing.assert_array_equal(r.q, bk.chain('right').home_rad)    # reference pose


def test_nan_and_inf_give_per_point_failures(strict_numpy):
    good = bk.fk(np.array([[-1.9, 0.3, -0.9], [-1.5, 0.2, -1.2]]))
    p = np.vstack([good[0], [np.nan, 0, 0], [0, np.inf, 0], [-np.inf, np.nan, 1], good[1]])
    r = bk.ik(p)
    np.testing.assert_array_equal(r.ok, [True, False, False, False, True])
    assert list(r.reason[1:4]) == [IkReason.NOT_FINITE] * 3
    assert np.isfinite(r.q).all() and np.isfinite(r.solutions).all()
    np.testing.assert_allclose(bk.fk(r.q[[0, 4]]), good, atol=1e-12)
    assert r.first_failure() == (1, IkReason.NOT_FINITE)
    huge = bk.ik(np.array([[1e200, 0, 0], [0, -1e300, 1e300], good[0]]),
                 q_prev=[[0, 0, 0], [0, 0, 0], [1e308, -1e308, 1e308]])
    assert list(huge.reason) == [IkReason.TOO_FAR, IkReason.TOO_FAR, IkReason.OK]
    assert np.linalg.norm(bk.fk(huge.q[2]) - good[0]) < 1e-9
    q_prev = np.zeros((5, 3))
    q_prev[4] = np.nan
    r = bk.ik(p, q_prev=q_prev)
    assert r.reason[4] == IkReason.NOT_FINITE and r.ok[0]


def test_first_failure_none_when_all_ok():
    r = bk.ik(bk.fk(random_q(np.random.default_rng(7), 10, 'right')))
    assert r.all_ok and r.first_failure() is None


def test_chain_rejects_an_unsupported_table():
    raw = copy.deepcopy(M.raw)
    raw['dh']['right'][2]['alpha_rad'] = 0.3
    with pytest.raises(ValueError, match=r'dh\.right\[2\]\.alpha_rad'):
        bk.chain('right', parse(raw))
