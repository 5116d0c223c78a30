"""betty_description.streaming: goals and per-joint Moving Speeds, frame by frame."""
import dataclasses

import numpy as np
import pytest

from betty_description import command_params
from betty_description import commands
from betty_description import default
from betty_description import streaming

M = default()
NAMES = M.joint_names
PAN = NAMES.index('head_pan')
ARM = [NAMES.index(n) for n in ('r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow')]
HOME = M.pose('home')
S = command_params.CommandSettings()
FRAME_S = 1.0 / S.rate_hz
MAX = M.max_speeds_rad_s()


def arm_trajectory(start_q, duration_s=2.0):
    """The right arm from start_q to +0.4 / -0.3 / -0.5 rad away, linear."""
    end = start_q[ARM] + np.array([0.4, -0.3, -0.5])
    traj, _ = commands.check_trajectory(M, [NAMES[j] for j in ARM], [duration_s], [end], None,
                                        start_q)
    return traj


def test_a_command_ramps_at_its_own_speed_one_frame_ahead_and_stops_at_the_goal():
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    target = HOME.copy()
    target[PAN] += 0.05
    assert not s.command(target, [PAN], [0.1], 1.0, 'paper8')
    s.advance(1.0, S)
    assert s.goals_q[PAN] == pytest.approx(HOME[PAN] + 0.1 * FRAME_S)   # moves at once
    assert s.speeds_rad_s[PAN] == pytest.approx(0.1)
    for k in range(1, 30):
        s.advance(1.0 + k * FRAME_S, S)
        assert s.goals_q[PAN] == pytest.approx(min(HOME[PAN] + 0.1 * (k + 1) * FRAME_S,
                                                   target[PAN]))
    assert s.goals_q[PAN] == target[PAN] and not s.ramping[PAN]
    others = np.arange(10) != PAN
    assert np.array_equal(s.goals_q[others], HOME[others])


def test_a_head_command_runs_beside_an_arm_trajectory_each_at_its_speed():
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    traj = arm_trajectory(HOME)
    s.start_trajectory(traj, 0.0)
    s.advance(0.5, S)
    target = s.goals_q.copy()
    target[PAN] += 0.5
    assert not s.command(target, [PAN], [0.1], 0.5, 'full10')     # other joints: no cancel
    for t in np.arange(0.52, 1.9, FRAME_S):
        s.advance(float(t), S)
        q, qd = traj.sample(float(t))
        np.testing.assert_allclose(s.goals_q[ARM], q[ARM])
        want = np.maximum(np.abs(qd[ARM]) * S.speed_margin, S.min_speed_rad_s)   # linear
        np.testing.assert_allclose(s.speeds_rad_s[ARM], np.minimum(want, MAX[ARM]))
        assert s.speeds_rad_s[PAN] == pytest.approx(0.1)
        assert s.goals_q[PAN] == pytest.approx(HOME[PAN] + 0.1 * (t - 0.5 + FRAME_S))
        full10 = s.frame_speeds_rad_s('full10')
        paper8 = s.frame_speeds_rad_s('paper8')
        assert full10[PAN] == pytest.approx(0.1)
        assert np.all(paper8 == np.max(full10[ARM + [PAN]]))    # the fastest in motion
    assert s.trajectory is not None


def test_under_full10_without_a_trajectory_the_goal_is_the_command_at_once():
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    target = HOME.copy()
    target[PAN] += 0.3
    s.command(target, [PAN], [0.1], 0.0, 'full10')
    s.advance(0.0, S)
    assert s.goals_q[PAN] == target[PAN]
    assert s.frame_speeds_rad_s('full10')[PAN] == pytest.approx(0.1)    # the servo's limit
    assert not s.ramping.any()


def test_a_joint_braking_to_a_stop_gets_the_speed_of_the_frames_around_it():
    # cubic Hermite ending at rest: at the last sample the velocity is 0, but the servo
    # still has the last frames' way to go; and a joint about to speed up gets the speed
    # of the frame ahead
    j = ARM[0]
    traj, _ = commands.check_trajectory(M, [NAMES[j]], [0.5, 1.0], [[HOME[j] + 0.4],
                                                                    [HOME[j] + 0.8]],
                                        [[1.2], [0.0]], HOME)
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    s.start_trajectory(traj, 0.0)
    s.advance(1.0 - FRAME_S - 1e-9, S)           # the frame before
    s.advance(1.0 - 1e-9, S)
    q, qd = traj.sample(1.0 - 1e-9)
    frames = [traj.sample(1.0 - k * FRAME_S)[0][j] for k in range(3)]
    before = max(abs(a - b) for a, b in zip(frames, frames[1:])) / FRAME_S
    assert abs(qd[j]) < 0.01 < before
    assert s.speeds_rad_s[j] == pytest.approx(max(before * S.speed_margin,
                                                  S.min_speed_rad_s))
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    s.start_trajectory(traj, 0.0)
    s.advance(0.0, S)                            # at rest now, moving within a frame
    assert s.speeds_rad_s[j] >= abs(traj.sample(FRAME_S)[1][j]) * S.speed_margin


def test_a_command_naming_a_trajectory_joint_stops_the_trajectory():
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    s.start_trajectory(arm_trajectory(HOME), 0.0)
    s.advance(1.0, S)
    held = s.goals_q.copy()
    target = held.copy()
    target[ARM[2]] -= 0.2
    assert s.command(target, [ARM[2]], [0.5], 1.0, 'paper8')
    assert s.trajectory is None
    s.advance(1.2, S)
    np.testing.assert_allclose(s.goals_q[ARM[:2]], held[ARM[:2]])      # hold where they were
    assert s.goals_q[ARM[2]] == pytest.approx(held[ARM[2]] - 0.5 * (0.2 + FRAME_S))


def test_a_trajectory_takes_its_joints_over_from_a_ramp_and_reports_its_end():
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    target = HOME.copy()
    target[ARM[0]] += 1.0
    s.command(target, [ARM[0]], [0.2], 0.0, 'paper8')
    s.advance(0.5, S)
    traj = arm_trajectory(s.goals_q, duration_s=1.0)
    s.start_trajectory(traj, 0.5)
    assert not s.ramping[ARM[0]]
    assert not s.advance(1.0, S)
    assert s.advance(1.5, S)                     # the last goal went out
    assert s.trajectory is None
    np.testing.assert_allclose(s.goals_q[ARM], traj.q_rad[-1][ARM])
    assert not s.advance(2.0, S)                 # and they hold
    np.testing.assert_allclose(s.goals_q[ARM], traj.q_rad[-1][ARM])


def test_a_fixed_speed_overrides_and_every_speed_is_capped_at_the_joints_own_max():
    fixed = dataclasses.replace(S, moving_speed_rad_s=2.0)
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    s.start_trajectory(arm_trajectory(HOME), 0.0)
    s.advance(0.5, fixed)
    assert np.all(s.speeds_rad_s[ARM] == 2.0)
    speeds = commands.command_speeds_rad_s([50.0, 0.0], 0.7, 0.0, MAX[[PAN, ARM[0]]])
    assert list(speeds) == [MAX[PAN], 0.7]       # capped; a velocity 0: the command's speed
    assert list(commands.command_speeds_rad_s([], 0.7, 3.0, MAX[:2])) == [3.0, 3.0]
    qd = np.array([0.0, 10.0] + [0.0] * 8)
    got = commands.joint_speeds_rad_s(qd, 1.5, 0.3, 0.0, MAX)
    assert got[0] == 0.3 and got[1] == MAX[1]


def test_under_paper8_a_slow_joint_still_averages_its_own_speed():
    # paper8: positions in steps of 4 units and one (the arm's) speed per frame; the head's
    # quantised goal never gains more than 0.1 rad/s x time + one step on its start
    s = streaming.GoalStream(M, HOME, S.min_speed_rad_s)
    s.start_trajectory(arm_trajectory(HOME, duration_s=3.0), 0.0)
    target = HOME.copy()
    target[PAN] += 0.3
    s.command(target, [PAN], [0.1], 0.0, 'paper8')
    enc = commands.Encoder(M)
    step_rad = 4 * M.dynamixel.position_unit_rad
    t = np.arange(0.0, 2.9, FRAME_S)
    pan = []
    for tk in t:
        s.advance(float(tk), S)
        assert s.shared_speed_rad_s >= S.min_speed_rad_s   # the arm's, not the head's
        q_applied, _, _, _ = enc.quantise('paper8', s.goals_q, s.shared_speed_rad_s)
        pan.append(q_applied[PAN])
    pan = np.array(pan)
    for a in range(len(t)):
        gained = np.abs(pan[a:] - pan[a])
        assert np.all(gained <= 0.1 * (t[a:] - t[a] + FRAME_S) + step_rad + 1e-9)
    assert abs(pan[-1] - pan[0]) == pytest.approx(0.1 * 2.9, abs=step_rad)


def test_the_frame_table_streams_what_frame_by_frame_sampling_streams():
    rng = np.random.default_rng(5)
    times = np.cumsum(rng.uniform(0.05, 0.2, 20))
    # back and forth along arm_trajectory's safe line, with velocities (cubic Hermite)
    ends = HOME[ARM] + rng.uniform(0.0, 1.0, size=(20, 1)) * np.array([0.4, -0.3, -0.5])
    traj, _ = commands.check_trajectory(M, [NAMES[j] for j in ARM], times, ends,
                                        np.zeros((20, 3)), HOME)
    plain, table = (streaming.GoalStream(M, HOME, S.min_speed_rad_s, frame_table=f)
                    for f in (False, True))
    for s in (plain, table):
        s.start_trajectory(traj, 0.37)
    # frames on the clock (with the drift of a summed time step), then some off it
    clock = 0.37 + np.cumsum(np.full(int(times[-1] / FRAME_S) + 5, FRAME_S)) - FRAME_S
    frames = np.sort(np.concatenate([clock, clock[::7] + 0.003]))
    for now in frames:
        done = [s.advance(float(now), S) for s in (plain, table)]
        assert done[0] == done[1]
        np.testing.assert_allclose(table.goals_q, plain.goals_q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(table.speeds_rad_s, plain.speeds_rad_s, rtol=0, atol=1e-9)
    assert table._table is not None and plain._table is None
