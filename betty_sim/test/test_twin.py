"""The twin core: tracking, effort, speed limit, protocol resolution, ink, collisions, reset."""
import dataclasses

from betty_description.commands import InvalidCommand
from betty_sim.sheet import Sheet
from betty_sim.twin import Twin
import mujoco
import numpy as np
import pytest
from scipy import ndimage

from betty_description import mjcf
import betty_kinematics as bk

RIGHT = ['r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow']


@pytest.fixture
def twin():
    return Twin()


def run_until_done(tw, limit_s=60.0):
    while not tw.progress()['done']:
        assert tw.time_s < limit_s, f'trajectory not done after {limit_s} s'
        tw.advance(0.1)


def chamfer_mm(drawn, target, px_per_mm):
    """Symmetric chamfer [mm] between two ink masks (scipy distance transforms)."""
    d_target = ndimage.distance_transform_edt(~target)
    d_drawn = ndimage.distance_transform_edt(~drawn)
    return 0.5 * (d_target[drawn].mean() + d_drawn[target].mean()) / px_per_mm


def test_trajectory_is_tracked_within_0_02_rad_once_settled(twin):
    r = twin.robot
    rng = np.random.default_rng(5)
    # all ten joints to a pose well inside the limits, clear of board, table and torso
    home = r.pose('home')
    lim = r.limits_rad()
    goal = home.copy()
    goal[:4] = rng.uniform(0.5 * lim[:4, 0], 0.5 * lim[:4, 1])
    goal[4:7] = [-0.9, 0.6, -1.2]
    goal[7:10] = [-1.2, -0.3, -1.0]
    fixes = twin.on_trajectory(r.joint_names, [1.0, 3.0], [0.5 * (home + goal), goal])
    assert fixes == []
    assert twin.settings.protocol == 'full10'
    run_until_done(twin)
    twin.advance(1.0)
    q, qd, _ = twin.joint_state()
    err = np.abs(q - goal)
    assert err.max() < 0.02, dict(zip(r.joint_names, err.round(4)))
    assert np.abs(qd).max() < 0.01
    assert twin.collisions() == []


def test_effort_under_gravity_is_the_holding_torque(twin):
    r = twin.robot
    # right arm straight out forward: the shoulder-frontal servo holds the whole arm up
    twin.on_joint_command(RIGHT, [0.0, 0.0, 0.0], [2.0, 2.0, 2.0])
    twin.advance(2.0)
    _, _, tau = twin.joint_state()
    j = r.joint_names.index('r_shoulder_frontal')
    # rotation about +z lifts the arm (+x toward +y): holding it against gravity is positive
    assert tau[j] > 0.2
    # it balances gravity: MuJoCo's bias force at rest (no velocity) equals the gravity term
    bias = twin.data.qfrc_bias[twin.dof_adr[j]]
    assert tau[j] == pytest.approx(bias, rel=0.1, abs=0.05)
    assert abs(tau[j]) <= r.joint('r_shoulder_frontal').model.stall_torque_nm


def test_moving_speed_limits_the_joint_speed(twin):
    j = twin.robot.joint_names.index('r_shoulder_lateral')
    q0 = twin.joint_state()[0][j]
    twin.on_joint_command(['r_shoulder_lateral'], [q0 + 0.6], [0.5])
    speeds, t = [], []
    for _ in range(200):
        twin.advance(0.01)
        speeds.append(twin.joint_state()[1][j])
        t.append(twin.time_s)
    speeds = np.array(speeds)
    unit = twin.robot.dynamixel.speed_unit_rad_s
    assert twin.speed_units[j] == int(np.ceil(0.5 / unit - 1e-9))
    assert np.max(np.abs(speeds)) < 0.5 * 1.15          # the servo's profile, + overshoot
    moving = np.array(t)[np.abs(speeds) > 0.05]
    assert moving[-1] - moving[0] == pytest.approx(0.6 / 0.5, abs=0.25)


def test_paper8_goals_move_in_steps_of_four_units(twin):
    r = twin.robot
    twin.set_settings(dataclasses.replace(twin.settings, protocol='paper8'))
    j = r.joint_names.index('r_shoulder_lateral')
    target = r.position_to_rad(np.full(10, 650.0))[j] + 0.4 * r.dynamixel.position_unit_rad
    twin.on_joint_command(['r_shoulder_lateral'], [target])
    twin.advance(2.0)
    assert twin.goal_units[j] % 4 == 0
    assert twin.goal_units[j] == 648 or twin.goal_units[j] == 652
    q = twin.joint_state()[0][j]
    want = r.position_to_rad(twin.goal_units.astype(float))[j]
    assert abs(q - want) < 0.02
    # full10 reaches the nearest unit instead
    twin.set_settings(dataclasses.replace(twin.settings, protocol='full10'))
    twin.on_joint_command(['r_shoulder_lateral'], [target])
    twin.advance(0.1)
    assert twin.goal_units[j] == 650


def square_trajectory(robot, sheet, centre_mm=(60.0, 60.0), side_mm=60.0, speed_mm_s=30.0):
    """A pen-down square on the sheet, with pen-up approach and retreat, via the IK."""
    c, s = np.array(centre_mm), 0.5 * side_mm
    corners = np.array([c + [-s, -s], c + [s, -s], c + [s, s], c + [-s, s], c + [-s, -s]])
    pts = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:]):
        n = int(np.ceil(np.linalg.norm(b - a) / 2.0))
        pts += [a + (b - a) * (k + 1) / n for k in range(n)]
    uv = np.array(pts)
    down = sheet.sheet_mm_to_torso(uv)
    lift = np.array([0.0, robot.board.pen_lift_m, 0.0])
    path = np.vstack([down[0] + lift, down, down[-1] + lift])
    res = bk.ik(path, 'right')
    assert res.ok.all(), res.first_failure()
    times = [2.0]
    for k in range(1, len(path)):
        times.append(times[-1] + max(np.linalg.norm(path[k] - path[k - 1]) * 1000 / speed_mm_s,
                                     0.5 if k in (1, len(path) - 1) else 0.02))
    return uv, times, res.q


def test_the_pen_draws_a_commanded_square(twin):
    r, sheet = twin.robot, twin.sheet
    uv, times, q = square_trajectory(r, sheet)
    twin.on_trajectory(RIGHT, times, q)
    run_until_done(twin)
    assert twin.collision_count == 0, [e.pair for e in twin.collision_events]
    assert len(sheet.all_strokes()) == 1                  # one pen-down stroke, no skips
    assert sheet.ink_length_mm() == pytest.approx(240.0, rel=0.05)
    target = Sheet(sheet.origin_torso_m, sheet.width_mm, sheet.height_mm, sheet.px_per_mm)
    target.strokes = [uv]
    drawn_mask, target_mask = sheet.raster() < 128, target.raster() < 128
    chamfer = chamfer_mm(drawn_mask, target_mask, sheet.px_per_mm)
    assert chamfer <= 1.0, chamfer
    # the ink lies where the square is: its bounding box within 1.5 mm of the corners'
    rows, cols = np.nonzero(drawn_mask)
    box_mm = np.array([cols.min(), rows.min(), cols.max(), rows.max()]) / sheet.px_per_mm
    np.testing.assert_allclose(box_mm, [30, 30, 90, 90], atol=1.5)


def past_the_command_path(twin, q_right, speed_rad_s=1.0):
    """Right-arm goals straight to the twin's servos, as a bridge without the safety envelope
    would send them: what the physics does then is what is tested."""
    q = twin.goal_q.copy()
    q[4:7] = q_right
    twin.stream.hold(q, speed_rad_s)


def test_a_hand_pushed_into_the_board_is_refused_before_it_moves(twin):
    # arm hanging straight and abducted over the board's inner edge
    with pytest.raises(InvalidCommand, match='COLLISION'):
        twin.on_joint_command(RIGHT, [-1.6, 0.5, 0.0], [1.0, 1.0, 1.0])
    twin.advance(1.0)
    assert twin.rejected == 1 and twin.collision_count == 0
    np.testing.assert_allclose(twin.goal_q, twin.robot.pose('home'))


def test_the_physics_reports_a_forearm_driven_into_the_board(twin):
    # the same pose past the envelope: the pen lands, then the forearm (its pen shaft) is
    # driven into the board, and the twin's contact check names the bodies
    past_the_command_path(twin, [-1.6, 0.5, 0.0])
    twin.advance(3.0)
    events = twin.collision_events
    assert events, 'no collision reported'
    assert {(e.body_a, e.body_b) for e in events} == {('r_forearm', 'board')}
    assert {e.geom_b for e in events} == {'board'}
    assert twin.collision_count == len(events)
    assert all('r_forearm against board' == e.pair for e in events)


def test_the_pen_on_the_board_is_ink_not_a_collision(twin):
    r = twin.robot
    p = twin.sheet.sheet_mm_to_torso(np.array([[60.0, 60.0]]))[0]
    res = bk.ik(p, 'right')
    twin.on_joint_command(RIGHT, list(res.q), [1.0, 1.0, 1.0])
    twin.advance(4.0)
    assert twin.pen_down
    assert twin.collisions() == []
    assert abs(twin.pen_tip_m()[1] - r.board.top_y_m) < 1e-3

def test_the_pen_on_the_paper_slides_with_the_pens_friction(twin):
    # the tip 0.3 mm into the board: the contact takes the pen's friction, not the larger
    # of the two geoms' (the board's default is 1.0)
    p = twin.sheet.sheet_mm_to_torso(np.array([[60.0, 60.0]]))[0] - [0.0, 0.0003, 0.0]
    d = twin.data
    d.qpos[twin.qpos_adr[4:7]] = bk.ik(p, 'right').q
    mujoco.mj_forward(twin.model, d)
    pen_contacts = [d.contact.friction[i][0] for i in range(d.ncon)
                    if twin.pen_geom in d.contact.geom[i]]
    assert pen_contacts == [pytest.approx(mjcf._twin(twin.robot)['pen_friction'])]


def test_reset_to_the_home_keyframe(twin):
    r = twin.robot
    past_the_command_path(twin, [-1.6, 0.5, 0.0])
    twin.advance(3.0)
    assert twin.collision_count and twin.time_s > 2.9 and twin.sheet.all_strokes()
    twin.reset()
    q, qd, _ = twin.joint_state()
    np.testing.assert_allclose(q, r.pose('home'), atol=1e-12)
    assert twin.time_s == 0.0 and not qd.any()
    assert twin.collision_count == 0 and twin.collisions() == []
    assert twin.sheet.all_strokes() == [] and twin.traj_state == 'idle'
    home_key = twin.model.key('home')
    np.testing.assert_allclose(twin.data.qpos, home_key.qpos)
    # and it holds still there
    twin.advance(1.0)
    assert np.abs(twin.joint_state()[0] - r.pose('home')).max() < 0.02


def test_progress_runs_from_0_to_done(twin):
    r = twin.robot
    q0 = r.pose('home')[4:7]
    twin.on_trajectory(RIGHT, [1.0, 2.0], [q0 + [0.1, 0.1, 0.0], q0])
    p = twin.progress()
    assert p['state'] == 'running' and p['progress'] == 0.0 and not p['done']
    assert p['eta_s'] == pytest.approx(2.3)
    twin.advance(1.0)
    assert twin.progress()['progress'] == pytest.approx(0.5, abs=0.01)
    run_until_done(twin)
    p = twin.progress()
    assert p['done'] and p['progress'] == 1.0 and p['eta_s'] == 0.0
    assert 2.3 <= p['sim_time_s'] <= 2.3 + 0.1 + 1e-9     # found within one 0.1 s advance


def test_bad_commands_are_refused_naming_the_problem(twin):
    before = twin.goal_q.copy()
    with pytest.raises(InvalidCommand, match='unknown joint'):
        twin.on_trajectory(['r_wrist'], [1.0], [[0.0]])
    with pytest.raises(InvalidCommand, match='above max'):
        twin.on_joint_command(['r_elbow'], [1.0])
    with pytest.raises(InvalidCommand, match='not finite'):
        twin.on_joint_command(['r_elbow'], [float('nan')])
    assert twin.rejected == 3
    np.testing.assert_array_equal(twin.goal_q, before)
    twin.advance(0.1)                                 # and the twin goes on


def test_no_mujoco_warning_over_a_drawing(twin):
    uv, times, q = square_trajectory(twin.robot, twin.sheet, side_mm=30.0, speed_mm_s=50.0)
    twin.on_trajectory(RIGHT, times, q)
    run_until_done(twin)
    counts = [twin.data.warning[i].number for i in range(len(twin.data.warning))]
    assert not any(counts), {mujoco.mjtWarning(i).name: c for i, c in enumerate(counts) if c}


def test_the_wall_scene_stands_a_wall_the_envelope_knows():
    walled, plain = Twin(scene='wall'), Twin()
    wall = walled.model.geom('wall')
    assert walled.model.geom_contype[wall.id] == 1 and walled.robot.obstacles
    with pytest.raises(InvalidCommand, match='COLLISION.*from the wall'):
        walled.on_joint_command(['r_shoulder_lateral'], [0.9])
    assert walled.rejected == 1
    plain.on_joint_command(['r_shoulder_lateral'], [0.9])      # no wall: the same move is fine
    plain.advance(1.5)
    assert plain.joint_state()[0][plain.robot.joint_names.index('r_shoulder_lateral')] \
        == pytest.approx(0.9, abs=0.02)
    assert plain.collisions() == []
