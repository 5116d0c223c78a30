"""The command path: checks (NaN, inf, limits, speed; reject or clamp), sampling, Moving
Speed, servo units (the Encoder), protocol quantisation."""
import numpy as np
import pytest

from betty_description import commands as cmd
from betty_description import default

M = default()
HOME = M.pose('home')
NAMES = M.joint_names
RIGHT = ['r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow']
CAP = float(np.min(M.max_speeds_rad_s()))


def traj(names, times, rows, vel=None, policy='reject', start=HOME):
    return cmd.check_trajectory(M, names, times, rows, vel, start, policy)


# -- trajectories: sampling ------------------------------------------------------------------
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
    assert t.joint_indices == (j,)


def test_trajectory_starts_at_the_goals_and_interpolates():
    q1 = HOME[4:7] + [0.2, 0.1, -0.1]
    t, fixes = traj(RIGHT, [1.0], [q1])
    assert fixes == []
    np.testing.assert_allclose(t.times_s, [0.0, 1.0])
    q, qd = t.sample(0.5)
    np.testing.assert_allclose(q[4:7], 0.5 * (HOME[4:7] + q1))
    np.testing.assert_allclose(qd[4:7], q1 - HOME[4:7])
    np.testing.assert_allclose(q[[0, 1, 2, 3, 7, 8, 9]], HOME[[0, 1, 2, 3, 7, 8, 9]])
    np.testing.assert_allclose(t.sample(5.0)[0][4:7], q1)


def test_hermite_with_velocities_hits_points_and_velocities():
    j = NAMES.index('r_elbow')
    t = traj(['r_elbow'], [1.0, 2.0], [[-1.2], [-1.0]], [[0.3], [0.0]]).value
    assert t.qd_rad_s is not None
    q, qd = t.sample(1.0)
    assert q[j] == pytest.approx(-1.2) and qd[j] == pytest.approx(0.3)
    q, qd = t.sample(2.0 - 1e-9)
    assert q[j] == pytest.approx(-1.0, abs=1e-6)
    # approached from below, the cubic reaches point 0 with its velocity too
    q1 = HOME[4:7] + [0.2, 0.1, -0.1]
    v1 = [0.1, 0.0, 0.0]
    t, _ = traj(RIGHT, [1.0, 2.0], [q1, q1 + 0.1], [v1, [0, 0, 0]])
    q, qd = t.sample(1.0 - 1e-9)
    np.testing.assert_allclose(q[4:7], q1, atol=1e-6)
    np.testing.assert_allclose(qd[4:7], v1, atol=1e-6)


@pytest.mark.parametrize('with_velocities', [True, False])
def test_samples_at_many_times_are_sample_at_each(with_velocities):
    rng = np.random.default_rng(4)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.1, 29))])
    q = rng.normal(size=(30, 10))
    t = cmd.Trajectory(times, q, rng.normal(size=(30, 10)) if with_velocities else None)
    at = np.concatenate([[-1.0, 0.0, times[7], times[-1], times[-1] + 1.0],
                         rng.uniform(-0.1, times[-1] + 0.1, 100)])
    q_many, qd_many = t.samples(at)
    for k, tk in enumerate(at):
        q_one, qd_one = t.sample(float(tk))
        np.testing.assert_allclose(q_many[k], q_one, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qd_many[k], qd_one, rtol=0, atol=1e-9)
    assert cmd.Trajectory(times[:1], q[:1], None).samples([0.0, 1.0])[0].shape == (2, 10)


@pytest.mark.parametrize('protocol', ['full10', 'paper8'])
def test_link_speeds_is_link_speed_of_each(protocol):
    unit = default().dynamixel.speed_unit_rad_s
    v = np.array([-1.0, 0.0, 1e-6, unit, 1.5 * unit, 2 * unit, 0.5, 3.3, 11.0, 1e3])
    assert cmd.link_speeds(v, unit, protocol).tolist() == [
        cmd.link_speed(x, unit, protocol) for x in v]


def test_empty_velocity_rows_mean_linear():
    t = traj(['head_pan'], [1.0, 2.0], [[0.4], [0.0]], [[], []]).value
    assert t.qd_rad_s is None


def test_point_zero_at_time_zero_at_the_start_is_the_start():
    t = traj(NAMES, [0.0, 1.0], [HOME, HOME + 0.01]).value
    assert list(t.times_s) == [0.0, 1.0]


def test_a_trajectory_naming_no_joints_is_a_wait():
    t, fixes = traj([], [1.0, 2.5], [[], []])
    assert fixes == [] and t.duration_s == 2.5 and t.joint_indices == ()
    np.testing.assert_array_equal(t.sample(1.7)[0], HOME)


def test_checked_is_a_pair_and_has_names():
    checked = traj(['head_pan'], [1.0], [[0.1]])
    t, fixes = checked
    assert t is checked.value and fixes is checked.fixes


# -- trajectories: checks ---------------------------------------------------------------------
@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
@pytest.mark.parametrize('policy', ['reject', 'clamp'])
def test_non_finite_is_rejected_under_both_policies(bad, policy):
    with pytest.raises(cmd.InvalidCommand, match=r'r_elbow.*not finite'):
        traj(['r_elbow'], [1.0], [[bad]], policy=policy)
    with pytest.raises(cmd.InvalidCommand, match=r'r_elbow.*velocity.*not finite'):
        traj(['r_elbow'], [1.0], [[-1.0]], [[bad]], policy=policy)
    with pytest.raises(cmd.InvalidCommand, match=r'head_tilt.*not finite'):
        cmd.check_joint_command(M, ['head_tilt'], [bad], [], HOME, policy, 1.0)


def test_out_of_limit_rejected_naming_joint_and_value():
    with pytest.raises(cmd.InvalidCommand) as err:
        traj(['head_pan', 'r_elbow'], [2.0, 4.0], [[0.1, -1.0], [2.0, 0.5]])
    text = str(err.value)
    assert 'head_pan: position 2 rad at point 1 above max 1.4' in text
    assert 'r_elbow: position 0.5 rad at point 1 above max 0.1' in text
    assert len(err.value.problems) == 2


def test_out_of_limit_clamped_and_reported():
    checked = traj(['head_pan'], [2.0], [[-3.0]], policy='clamp')
    assert checked.value.q_rad[-1][NAMES.index('head_pan')] == -1.4
    assert any('head_pan' in f and 'clamped to -1.4' in f for f in checked.fixes)


def test_too_fast_segment_rejected_or_slowed():
    # head pan 0 -> 1.2 rad in 0.1 s is 12 rad/s, the AX-12 does 5.34
    with pytest.raises(cmd.InvalidCommand, match=r'head_pan: 12 rad/s.*max speed 5.34'):
        traj(['head_pan'], [0.1], [[1.2]])
    checked = traj(['head_pan'], [0.1, 1.1], [[1.2], [1.0]], policy='clamp')
    t = checked.value
    assert t.times_s[1] == pytest.approx(1.2 / 5.34)
    assert t.times_s[2] == pytest.approx(1.2 / 5.34 + 1.0)   # later points shifted
    assert any('slowed' in f for f in checked.fixes)
    # every segment of the result is within the max speed
    dq = np.abs(np.diff(t.q_rad, axis=0)) / np.diff(t.times_s)[:, None]
    assert np.all(dq <= M.max_speeds_rad_s() * cmd.SPEED_SLACK)


def test_every_too_fast_segment_is_named():
    with pytest.raises(cmd.InvalidCommand) as err:
        traj(['head_pan'], [0.1, 1.0, 1.1], [[1.2], [1.0], [-1.0]])
    assert [p.split('needed to reach ')[1][:7] for p in err.value.problems] == \
        ['point 0', 'point 2']


def test_clamp_policy_fixes_and_reports():
    t, fixes = traj(['r_elbow'], [0.01], [[-2.6]], policy='clamp')
    assert any('clamped to -2.3' in f for f in fixes)
    assert any('segment slowed' in f for f in fixes)
    assert t.q_rad[-1][6] == pytest.approx(-2.3)
    need = (HOME[6] + 2.3) / M.joint('r_elbow').model.max_speed_rad_s
    assert t.duration_s == pytest.approx(need)


def test_retiming_drops_the_velocities():
    t, fixes = traj(['head_pan'], [0.1, 1.1], [[1.2], [1.0]], [[0.0], [0.0]], policy='clamp')
    assert t.qd_rad_s is None
    assert fixes[-1] == 'velocities dropped after retiming; interpolating linearly'


def test_jump_at_time_zero():
    with pytest.raises(cmd.InvalidCommand, match='at time 0'):
        traj(['head_pan'], [0.0], [[1.0]])
    t = traj(['head_pan'], [0.0], [[1.0]], policy='clamp').value
    assert t.duration_s == pytest.approx(1.0 / 5.34)


def test_jump_tolerance():
    j = NAMES.index('head_pan')
    q0 = [[HOME[j] + 0.03]]
    with pytest.raises(cmd.InvalidCommand, match='a jump'):
        cmd.check_trajectory(M, ['head_pan'], [0.0], q0, None, HOME, 'reject', 0.02)
    t, _ = cmd.check_trajectory(M, ['head_pan'], [0.0], q0, None, HOME, 'reject', 0.05)
    assert list(t.times_s) == [0.0] and t.q_rad[0][j] == pytest.approx(HOME[j] + 0.03)


def test_structural_problems_reject_under_clamp_too():
    for names, times, rows, match in [
            (['nose'], [1.0], [[0.0]], 'unknown joint'),
            (['head_pan', 'head_pan'], [1.0], [[0.0, 0.0]], 'twice'),
            (['head_pan'], [1.0, 1.0], [[0.0], [0.1]], 'does not increase'),
            (['head_pan'], [1.0], [[0.0, 0.1]], '2 positions for 1 joints'),
            (['head_pan'], [-1.0], [[0.0]], 'finite and >= 0'),
            (['head_pan'], [], [], 'no points'),
            (['head_pan'], [1.0, 2.0], [[0.0]], '2 times but 1 position rows')]:
        with pytest.raises(cmd.InvalidCommand, match=match):
            traj(names, times, rows, policy='clamp')
    with pytest.raises(cmd.InvalidCommand, match='1 velocities for 2 joints'):
        traj(['head_pan', 'head_tilt'], [1.0], [[0.0, 0.0]], [[0.0]], policy='clamp')


@pytest.mark.parametrize('names,times,positions,match', [
    (['r_wrist'], [1.0], [[0.0]], "unknown joint 'r_wrist'"),
    (['r_elbow', 'r_elbow'], [1.0], [[0.0, 0.0]], 'given twice'),
    (['r_elbow'], [1.0, 0.5], [[-1.0], [-1.1]], 'does not increase'),
    (['r_elbow'], [1.0], [[-1.0, 2.0]], '2 positions for 1 joints'),
    (['r_elbow'], [float('nan')], [[-1.0]], 'must be finite'),
    (['r_elbow'], [1.0], [[float('inf')]], 'not finite'),
    (['r_elbow'], [1.0], [[0.5]], 'above max'),
    (['r_elbow'], [0.01], [[-0.3]], 'needed to reach point'),
    (['r_elbow'], [0.0], [[-1.0]], 'a jump'),
])
def test_bad_trajectories_are_rejected_naming_the_problem(names, times, positions, match):
    with pytest.raises(cmd.InvalidCommand, match=match):
        traj(names, times, positions)


def test_too_fast_velocity():
    with pytest.raises(cmd.InvalidCommand, match='velocity 9 rad/s'):
        traj(['r_elbow'], [1.0], [[-1.2]], [[9.0]])
    t = traj(['r_elbow'], [1.0], [[-1.2]], [[9.0]], policy='clamp').value
    assert t.qd_rad_s[-1][NAMES.index('r_elbow')] == pytest.approx(6.67)


def test_unknown_policy():
    with pytest.raises(ValueError, match='on_invalid'):
        traj(['head_pan'], [1.0], [[0.0]], policy='ignore')


# -- direct commands ------------------------------------------------------------------------
def test_joint_command():
    c = cmd.check_joint_command(M, ['head_pan'], [0.5], [], HOME, 'reject', 0.8)
    (q, speed), fixes = c.value, c.fixes
    assert q[0] == 0.5 and speed == 0.8 and fixes == []
    q, speed = cmd.check_joint_command(M, ['head_pan'], [0.5], [2.0], HOME, 'reject',
                                       0.8).value
    assert speed == 2.0
    with pytest.raises(cmd.InvalidCommand, match='above its max speed'):
        cmd.check_joint_command(M, ['head_pan'], [0.5], [20.0], HOME, 'reject', 0.8)
    c = cmd.check_joint_command(M, ['head_pan'], [9.0], [20.0], HOME, 'clamp', 0.8)
    (q, speed), fixes = c.value, c.fixes
    assert q[0] == 1.4 and speed == 5.34 and len(fixes) == 2
    with pytest.raises(cmd.InvalidCommand, match='names but'):
        cmd.check_joint_command(M, ['head_pan'], [], [], HOME, 'reject', 0.8)
    with pytest.raises(cmd.InvalidCommand, match='no joint names'):
        cmd.check_joint_command(M, [], [], [], HOME, 'clamp', 0.8)
    with pytest.raises(ValueError, match='on_invalid'):
        cmd.check_joint_command(M, ['head_pan'], [0.0], [], HOME, 'ignore', 0.8)


def test_joint_command_speed_is_its_largest_velocity_else_the_default():
    (q, v), _ = cmd.check_joint_command(M, ['r_elbow'], [-1.0], [], HOME, 'reject', 1.0)
    assert v == 1.0 and q[6] == -1.0 and q[5] == HOME[5]
    (q, v), _ = cmd.check_joint_command(M, RIGHT, [-1, 0, -1], [0.2, -0.7, 0.1], HOME)
    assert v == pytest.approx(0.7)
    with pytest.raises(cmd.InvalidCommand, match='above its max speed'):
        cmd.check_joint_command(M, ['r_elbow'], [-1.0], [9.0], HOME)


# -- Moving Speed ---------------------------------------------------------------------------
def test_moving_speed_fixed_overrides_and_is_capped():
    assert cmd.moving_speed_rad_s(0.7, 0.0, CAP) == 0.7
    assert cmd.moving_speed_rad_s(0.7, 2.0, CAP) == 2.0
    assert cmd.moving_speed_rad_s(99.0, 0.0, CAP) == CAP
    assert cmd.moving_speed_rad_s(0.0, 0.0, CAP) == cmd.MIN_SPEED_RAD_S


def test_trajectory_speed_follows_the_motion_within_bounds():
    qd = np.zeros(10)
    assert cmd.trajectory_speed_rad_s(qd, 1.5, 0.3, 0.0, CAP) == 0.3
    qd[5] = -1.0
    assert cmd.trajectory_speed_rad_s(qd, 1.5, 0.3, 0.0, CAP) == pytest.approx(1.5)
    qd[5] = 100.0
    assert cmd.trajectory_speed_rad_s(qd, 1.5, 0.3, 0.0, CAP) == CAP
    assert cmd.trajectory_speed_rad_s(qd, 1.5, 0.3, 2.0, CAP) == 2.0


# -- quantisation ---------------------------------------------------------------------------
def test_full10_round_trips_every_unit_and_rounds_to_nearest():
    enc = cmd.Encoder(M)
    lim = M.limits_rad()
    units = np.clip(np.rint(M.rad_to_position(0.5 * (lim[:, 0] + lim[:, 1]))), 0, 1023)
    q = M.position_to_rad(units)
    q_out, _, pos, _ = enc.quantise('full10', q + 0.3 * M.dynamixel.position_unit_rad, 1.0)
    np.testing.assert_array_equal(pos, units)
    np.testing.assert_allclose(q_out, q, atol=1e-12)
    # the Encoder and the model's own conversion agree everywhere in the limits
    rng = np.random.default_rng(1)
    qs = rng.uniform(lim[:, 0], lim[:, 1], size=(200, 10))
    for qq in qs:
        want = np.clip(np.rint(M.rad_to_position(qq)), 0, 1023)
        np.testing.assert_array_equal(enc.quantise('full10', qq, 1.0)[2], want)


def _inside(units: float) -> np.ndarray:
    """Joints for which `units` lies within the limits."""
    q = M.position_to_rad(np.full(10, units))
    lim = M.limits_rad()
    return (q >= lim[:, 0]) & (q <= lim[:, 1])


def test_paper8_carries_multiples_of_four_rounded_to_nearest():
    q = M.position_to_rad(np.full(10, 649.0))      # 649 / 4 = 162.25 -> 162 -> 648
    _, _, pos, _ = cmd.quantise(M, 'paper8', q, 1.0)
    inside = _inside(648.0)
    assert inside.sum() >= 5
    assert np.all(pos % 4 == 0)
    assert np.all(pos[inside] == 648)
    q = M.position_to_rad(np.full(10, 651.0))      # 162.75 -> 163 -> 652
    assert np.all(cmd.quantise(M, 'paper8', q, 1.0)[2][inside] == 652)


def test_paper8_rounds_half_up_as_the_bridge_encodes():
    unit = M.dynamixel.speed_unit_rad_s
    q = M.position_to_rad(np.full(10, 650.0))      # 162.5 -> 163 -> 652 (not 648)
    inside = _inside(652.0) & _inside(650.0)
    assert inside.sum() >= 5
    _, _, pos, s = cmd.quantise(M, 'paper8', q, 10 * unit)    # speed 10 / 4 = 2.5 -> 3
    assert np.all(pos[inside] == 652) and s == 12
    _, _, _, s = cmd.quantise(M, 'paper8', q, 6 * unit)      # 1.5 -> 2
    assert s == 8


def test_speed_units_round_up_never_zero_and_paper8_steps_of_four():
    unit = M.dynamixel.speed_unit_rad_s
    _, v, _, s = cmd.quantise(M, 'full10', HOME, 1e-6)
    assert s == 1 and v == pytest.approx(unit)
    _, v, _, s = cmd.quantise(M, 'full10', HOME, 10 * unit + 1e-4)
    assert s == 11
    _, v, _, s = cmd.quantise(M, 'paper8', HOME, 1e-6)
    assert s == 4                                   # SS = 1, never 0 (= no limit)
    _, v, _, s = cmd.quantise(M, 'paper8', HOME, 101 * unit)
    assert s == 100 and v == pytest.approx(100 * unit)
    _, v, _, s = cmd.quantise(M, 'full10', HOME, 0.0)
    assert s == 0 and v == float('inf')
    _, _, _, s = cmd.quantise(M, 'full10', HOME, 1e3)
    assert s == cmd.SPEED_MAX
    _, _, _, s = cmd.quantise(M, 'paper8', HOME, 1e3)
    assert s == 4 * cmd.PAPER8_BYTE_MAX


def test_goals_are_clamped_to_the_joint_limits():
    lim = M.limits_rad()
    q_out, _, _, _ = cmd.quantise(M, 'paper8', lim[:, 1] + 1.0, 1.0)
    assert np.all(q_out <= lim[:, 1] + 1e-12) and np.all(q_out >= lim[:, 0] - 1e-12)
    q_out, _, pos, _ = cmd.quantise(M, 'full10', lim[:, 0] - 1.0, 1.0)
    np.testing.assert_array_equal(pos, np.rint(M.rad_to_position(lim[:, 0])))
    with pytest.raises(ValueError, match="protocol must be one of"):
        cmd.quantise(M, 'paper9', lim[:, 0], 1.0)


def test_link_positions_and_speed_any_shape():
    pos = cmd.link_positions([[649.0, 650.0, 651.4], [-3.0, 1030.0, 1015.0]], 'paper8')
    np.testing.assert_array_equal(pos, [[648, 652, 652], [0, 1016, 1016]])
    pos = cmd.link_positions([649.4, 649.6, -3.0, 1030.0], 'full10')
    np.testing.assert_array_equal(pos, [649, 650, 0, 1023])
    unit = M.dynamixel.speed_unit_rad_s
    assert cmd.link_speed(10 * unit, unit, 'paper8') == 12
    assert cmd.link_speed(10 * unit, unit, 'full10') == 10
    assert cmd.link_speed(-1.0, unit, 'paper8') == 0
    with pytest.raises(ValueError, match='protocol must be one of'):
        cmd.link_positions([512.0], 'paper9')


# -- servo units (the Encoder both ends use) -------------------------------------------------
ENC = cmd.Encoder(M)


def test_goal_positions_clamp_to_limits_and_round_trip():
    pos = ENC.goal_positions(HOME)
    assert np.allclose(ENC.positions_to_rad(pos), HOME, atol=M.dynamixel.position_unit_rad)
    np.testing.assert_array_equal(ENC.positions_to_rad(pos), M.position_to_rad(pos))
    lim = M.limits_rad()
    far = ENC.goal_positions(lim[:, 1] + 1.0)
    assert np.array_equal(far, ENC.goal_positions(lim[:, 1]))
    # mirrored left arm: raising the joint angle lowers the servo position
    i = NAMES.index('l_elbow')
    up = HOME.copy()
    up[i] += 0.1
    assert ENC.goal_positions(up)[i] < pos[i]
    # the same units the twin's quantise gives at full resolution
    np.testing.assert_array_equal(pos, ENC.quantise('full10', HOME, 1.0)[2])
    with pytest.raises(ValueError, match='r_elbow'):
        bad = HOME.copy()
        bad[NAMES.index('r_elbow')] = float('inf')
        ENC.goal_positions(bad)
    with pytest.raises(ValueError, match='expected 10 joint angles'):
        ENC.goal_positions(HOME[:3])


def test_effort_sign_and_scale():
    loads = [0] * 10
    r, left = NAMES.index('r_elbow'), NAMES.index('l_elbow')
    loads[r] = 1023                      # CCW full load on a +1 joint: +stall torque
    loads[left] = 1023                   # CCW on a mirrored joint: -stall torque
    loads[0] = 512 | cmd.LOAD_CW_BIT     # CW on the head pan (AX-12): negative
    tau = ENC.effort_nm(loads)
    assert tau[r] == pytest.approx(5.3)
    assert tau[left] == pytest.approx(-5.3)
    assert tau[0] == pytest.approx(-512 / 1023 * 1.5)
    assert np.array_equal(ENC.loads(tau), loads)


def test_moving_speed_register_never_zero():
    assert ENC.speed_units(0.0) == 1
    assert ENC.speed_units(1.0) == 87         # ceil(1 / 0.011624)
    assert ENC.speed_units(100.0) == cmd.SPEED_MAX
    assert ENC.speed_rad_s(87) == pytest.approx(87 * M.dynamixel.speed_unit_rad_s)
    assert ENC.speed_rad_s(0) == float('inf')
    with pytest.raises(ValueError, match='nan'):
        ENC.speed_units(float('nan'))


def test_frame_lengths_per_protocol():
    assert cmd.frame_bytes('paper8') == 14      # paper Table 1
    assert cmd.frame_bytes('full10') == 45      # 0x07: ten positions and speeds, CRC-16
    with pytest.raises(ValueError, match='protocol must be one of'):
        cmd.frame_bytes('paper9')
