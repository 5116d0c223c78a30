"""The bridge path of a command: checks, sampling, Moving Speed, protocol quantisation."""
import dataclasses

import numpy as np
import pytest

from betty_description import default
from betty_sim import commands

ROBOT = default()
S = commands.BridgeSettings()
RIGHT = ['r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow']


def test_full10_round_trips_every_unit_and_rounds_to_nearest():
    r = ROBOT
    enc = commands.Encoder(r)
    lim = r.limits_rad()
    units = np.clip(np.rint(r.rad_to_position(0.5 * (lim[:, 0] + lim[:, 1]))), 0, 1023)
    q = r.position_to_rad(units)
    q_out, _, pos, _ = enc.quantise('full10', q + 0.3 * r.dynamixel.position_unit_rad, 1.0)
    np.testing.assert_array_equal(pos, units)
    np.testing.assert_allclose(q_out, q, atol=1e-12)
    # the Encoder and the model's own conversion agree everywhere in the limits
    rng = np.random.default_rng(1)
    qs = rng.uniform(lim[:, 0], lim[:, 1], size=(200, 10))
    for qq in qs:
        want = np.clip(np.rint(r.rad_to_position(qq)), 0, 1023)
        np.testing.assert_array_equal(enc.quantise('full10', qq, 1.0)[2], want)


def test_paper8_carries_multiples_of_four_rounded_to_nearest():
    r = ROBOT
    q = r.position_to_rad(np.full(10, 649.0))      # 649 / 4 = 162.25 -> 162 -> 648
    q_out, _, pos, _ = commands.quantise(r, 'paper8', q, 1.0)
    lim = r.limits_rad()
    inside = (r.position_to_rad(np.full(10, 648.0)) >= lim[:, 0]) & \
        (r.position_to_rad(np.full(10, 648.0)) <= lim[:, 1])
    assert np.all(pos % 4 == 0)
    assert np.all(pos[inside] == 648)
    q = r.position_to_rad(np.full(10, 651.0))      # 162.75 -> 163 -> 652
    assert np.all(commands.quantise(r, 'paper8', q, 1.0)[2][inside] == 652)


def test_speed_units_round_up_never_zero_and_paper8_steps_of_four():
    r = ROBOT
    unit = r.dynamixel.speed_unit_rad_s
    q = r.pose('home')
    _, v, _, s = commands.quantise(r, 'full10', q, 1e-6)
    assert s == 1 and v == pytest.approx(unit)
    _, v, _, s = commands.quantise(r, 'full10', q, 10 * unit + 1e-4)
    assert s == 11
    _, v, _, s = commands.quantise(r, 'paper8', q, 1e-6)
    assert s == 4                                   # SS = 1, never 0 (= no limit)
    _, v, _, s = commands.quantise(r, 'paper8', q, 101 * unit)
    assert s == 100 and v == pytest.approx(100 * unit)
    _, v, _, s = commands.quantise(r, 'full10', q, 0.0)
    assert s == 0 and v == float('inf')


def test_goals_are_clamped_to_the_joint_limits():
    r = ROBOT
    lim = r.limits_rad()
    q_out, _, _, _ = commands.quantise(r, 'paper8', lim[:, 1] + 1.0, 1.0)
    assert np.all(q_out <= lim[:, 1] + 1e-12) and np.all(q_out >= lim[:, 0] - 1e-12)
    with pytest.raises(ValueError, match="protocol must be one of"):
        commands.quantise(r, 'paper9', lim[:, 0], 1.0)


def test_trajectory_starts_at_the_goals_and_interpolates():
    start = ROBOT.pose('home')
    q1 = start[4:7] + [0.2, 0.1, -0.1]
    traj, fixes = commands.check_trajectory(ROBOT, RIGHT, [1.0], [q1], None, start, S)
    assert fixes == []
    np.testing.assert_allclose(traj.times_s, [0.0, 1.0])
    q, qd = traj.sample(0.5)
    np.testing.assert_allclose(q[4:7], 0.5 * (start[4:7] + q1))
    np.testing.assert_allclose(qd[4:7], q1 - start[4:7])
    np.testing.assert_allclose(q[[0, 1, 2, 3, 7, 8, 9]], start[[0, 1, 2, 3, 7, 8, 9]])
    np.testing.assert_allclose(traj.sample(5.0)[0][4:7], q1)


def test_hermite_with_velocities_hits_points_and_velocities():
    start = ROBOT.pose('home')
    q1 = start[4:7] + [0.2, 0.1, -0.1]
    v1 = [0.1, 0.0, 0.0]
    traj, _ = commands.check_trajectory(ROBOT, RIGHT, [1.0, 2.0], [q1, q1 + 0.1],
                                        [v1, [0, 0, 0]], start, S)
    q, qd = traj.sample(1.0 - 1e-9)
    np.testing.assert_allclose(q[4:7], q1, atol=1e-6)
    np.testing.assert_allclose(qd[4:7], v1, atol=1e-6)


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
    with pytest.raises(commands.InvalidCommand, match=match):
        commands.check_trajectory(ROBOT, names, times, positions, None, ROBOT.pose('home'), S)


def test_clamp_policy_fixes_and_reports():
    clamp = dataclasses.replace(S, on_invalid='clamp')
    start = ROBOT.pose('home')
    traj, fixes = commands.check_trajectory(ROBOT, ['r_elbow'], [0.01], [[0.5]], None, start,
                                            clamp)
    assert any('clamped to 0.1' in f for f in fixes)
    assert any('segment slowed' in f for f in fixes)
    assert traj.q_rad[-1][6] == pytest.approx(0.1)
    need = (0.1 - start[6]) / ROBOT.joint('r_elbow').model.max_speed_rad_s
    assert traj.duration_s == pytest.approx(need)


def test_joint_command_speed_is_its_largest_velocity_else_the_default():
    held = ROBOT.pose('home')
    (q, v), _ = commands.check_joint_command(ROBOT, ['r_elbow'], [-1.0], [], held, S)
    assert v == S.command_speed_rad_s and q[6] == -1.0 and q[5] == held[5]
    (q, v), _ = commands.check_joint_command(ROBOT, RIGHT, [-1, 0, -1], [0.2, -0.7, 0.1],
                                             held, S)
    assert v == pytest.approx(0.7)
    with pytest.raises(commands.InvalidCommand, match='above its max speed'):
        commands.check_joint_command(ROBOT, ['r_elbow'], [-1.0], [9.0], held, S)


def test_bridge_speed_follows_the_motion_within_bounds():
    cap = float(np.min(ROBOT.max_speeds_rad_s()))
    assert commands.bridge_speed_rad_s(np.zeros(10), S, cap) == S.min_speed_rad_s
    qd = np.zeros(10)
    qd[5] = -1.0
    assert commands.bridge_speed_rad_s(qd, S, cap) == pytest.approx(1.5)
    qd[5] = 100.0
    assert commands.bridge_speed_rad_s(qd, S, cap) == cap
    fixed = dataclasses.replace(S, moving_speed_rad_s=2.0)
    assert commands.bridge_speed_rad_s(qd, fixed, cap) == 2.0


def test_settings_are_checked():
    with pytest.raises(ValueError, match='protocol'):
        dataclasses.replace(S, protocol='x').check()
    with pytest.raises(ValueError, match='rate_hz'):
        dataclasses.replace(S, rate_hz=0.0).check()
