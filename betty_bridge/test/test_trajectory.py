"""Command checks (NaN, inf, limits, speed; reject or clamp) and trajectory interpolation."""
import numpy as np
import pytest

from betty_bridge import trajectory as tr
from betty_description import default

M = default()
HOME = M.pose('home')
NAMES = M.joint_names


def traj(names, times, rows, vel=None, policy='reject', start=HOME):
    return tr.check_trajectory(M, names, times, rows, vel, start, policy)


def test_linear_interpolation_from_the_current_goal():
    j = NAMES.index('head_pan')
    t = traj(['head_pan'], [1.0, 2.0], [[0.4], [0.0]]).value
    assert t.duration_s == 2.0
    q, qd = t.sample(0.5)
    assert q[j] == pytest.approx(0.2) and qd[j] == pytest.approx(0.4)
    q, _ = t.sample(1.5)
    assert q[j] == pytest.approx(0.2)
    # joints not named hold the start
    others = np.arange(10) != j
    assert np.allclose(q[others], HOME[others])
    assert np.allclose(t.sample(5.0)[0][j], 0.0) and np.allclose(t.sample(-1)[0], HOME)


def test_hermite_with_velocities_hits_points_and_velocities():
    j = NAMES.index('r_elbow')
    start = HOME.copy()
    t = traj(['r_elbow'], [1.0, 2.0], [[-1.2], [-1.0]], [[0.3], [0.0]], start=start).value
    assert t.qd_rad_s is not None
    q, qd = t.sample(1.0)
    assert q[j] == pytest.approx(-1.2) and qd[j] == pytest.approx(0.3)
    q, qd = t.sample(2.0 - 1e-9)
    assert q[j] == pytest.approx(-1.0, abs=1e-6)


def test_point_zero_at_time_zero_at_the_start_is_the_start():
    t = traj(NAMES, [0.0, 1.0], [HOME, HOME + 0.01]).value
    assert list(t.times_s) == [0.0, 1.0]


@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
@pytest.mark.parametrize('policy', ['reject', 'clamp'])
def test_non_finite_is_rejected_under_both_policies(bad, policy):
    with pytest.raises(tr.InvalidCommand, match=r'r_elbow.*not finite'):
        traj(['r_elbow'], [1.0], [[bad]], policy=policy)
    with pytest.raises(tr.InvalidCommand, match=r'head_tilt.*not finite'):
        tr.check_joint_command(M, ['head_tilt'], [bad], [], HOME, policy, 1.0)


def test_out_of_limit_rejected_naming_joint_and_value():
    with pytest.raises(tr.InvalidCommand) as err:
        traj(['head_pan', 'r_elbow'], [2.0, 4.0], [[0.1, -1.0], [2.0, 0.5]])
    text = str(err.value)
    assert 'head_pan: position 2 rad at point 1 above max 1.4' in text
    assert 'r_elbow: position 0.5 rad at point 1 above max 0.1' in text


def test_out_of_limit_clamped_and_reported():
    checked = traj(['head_pan'], [2.0], [[-3.0]], policy='clamp')
    assert checked.value.q_rad[-1][NAMES.index('head_pan')] == -1.4
    assert any('head_pan' in f and 'clamped to -1.4' in f for f in checked.fixes)


def test_too_fast_segment_rejected_or_slowed():
    # head pan 0 -> 1.2 rad in 0.1 s is 12 rad/s, the AX-12 does 5.34
    with pytest.raises(tr.InvalidCommand, match=r'head_pan: 12 rad/s.*max speed 5.34'):
        traj(['head_pan'], [0.1], [[1.2]])
    checked = traj(['head_pan'], [0.1, 1.1], [[1.2], [1.0]], policy='clamp')
    t = checked.value
    assert t.times_s[1] == pytest.approx(1.2 / 5.34)
    assert t.times_s[2] == pytest.approx(1.2 / 5.34 + 1.0)   # later points shifted
    assert any('slowed' in f for f in checked.fixes)
    # every segment of the result is within the max speed
    dq = np.abs(np.diff(t.q_rad, axis=0)) / np.diff(t.times_s)[:, None]
    assert np.all(dq <= M.max_speeds_rad_s() * tr.SPEED_SLACK)


def test_jump_at_time_zero():
    with pytest.raises(tr.InvalidCommand, match='at time 0'):
        traj(['head_pan'], [0.0], [[1.0]])
    t = traj(['head_pan'], [0.0], [[1.0]], policy='clamp').value
    assert t.duration_s == pytest.approx(1.0 / 5.34)


def test_structural_problems_reject_under_clamp_too():
    for names, times, rows, match in [
            (['nose'], [1.0], [[0.0]], 'unknown joint'),
            (['head_pan', 'head_pan'], [1.0], [[0.0, 0.0]], 'twice'),
            (['head_pan'], [1.0, 1.0], [[0.0], [0.1]], 'does not increase'),
            (['head_pan'], [1.0], [[0.0, 0.1]], '2 positions for 1 joints'),
            (['head_pan'], [-1.0], [[0.0]], 'finite and >= 0')]:
        with pytest.raises(tr.InvalidCommand, match=match):
            traj(names, times, rows, policy='clamp')


def test_too_fast_velocity():
    with pytest.raises(tr.InvalidCommand, match='velocity 9 rad/s'):
        traj(['r_elbow'], [1.0], [[-1.2]], [[9.0]])
    t = traj(['r_elbow'], [1.0], [[-1.2]], [[9.0]], policy='clamp').value
    assert t.qd_rad_s[-1][NAMES.index('r_elbow')] == pytest.approx(6.67)


def test_joint_command():
    c = tr.check_joint_command(M, ['head_pan'], [0.5], [], HOME, 'reject', 0.8)
    (q, speed), fixes = c.value, c.fixes
    assert q[0] == 0.5 and speed == 0.8 and fixes == []
    q, speed = tr.check_joint_command(M, ['head_pan'], [0.5], [2.0], HOME, 'reject',
                                      0.8).value
    assert speed == 2.0
    with pytest.raises(tr.InvalidCommand, match='above its max speed'):
        tr.check_joint_command(M, ['head_pan'], [0.5], [20.0], HOME, 'reject', 0.8)
    c = tr.check_joint_command(M, ['head_pan'], [9.0], [20.0], HOME, 'clamp', 0.8)
    (q, speed), fixes = c.value, c.fixes
    assert q[0] == 1.4 and speed == 5.34 and len(fixes) == 2
    with pytest.raises(tr.InvalidCommand, match='names but'):
        tr.check_joint_command(M, ['head_pan'], [], [], HOME, 'reject', 0.8)
    with pytest.raises(ValueError, match='on_invalid'):
        tr.check_joint_command(M, ['head_pan'], [0.0], [], HOME, 'ignore', 0.8)
