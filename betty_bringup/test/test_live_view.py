"""live_view: the URDF tree's transforms, the plan's lines, the diagnostics as log lines."""
import math

import numpy as np
import pytest

from betty_bringup import live_view
from betty_description import default
from betty_description import urdf
from betty_kinematics import kinematics

MODEL = default()
TREE = live_view.UrdfTree(urdf.urdf_string(MODEL))


@pytest.mark.parametrize('arm', ['right', 'left'])
def test_the_pen_tip_of_the_urdf_tree_is_the_dh_forward_kinematics(arm):
    rng = np.random.default_rng(7)
    names = MODEL.arm_joint_names(arm)
    lo, hi = np.array(MODEL.arm_limits_rad(arm)).T
    tip = f'{urdf.ARM_PREFIX[arm]}_pen_tip'
    for q in rng.uniform(lo, hi, size=(20, 3)):
        pose = TREE.link_pose(tip, dict(zip(names, q)))
        np.testing.assert_allclose(pose[:3, 3], kinematics.fk(q, arm), atol=1e-12)
        assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)


def test_every_joint_gives_one_transform_from_the_root_tree():
    assert TREE.root == 'torso'
    assert set(TREE.movable) == set(MODEL.joint_names)
    positions = dict(zip(MODEL.joint_names, np.linspace(-0.3, 0.3, len(MODEL.joint_names))))
    transforms = TREE.transforms(positions)
    assert [(p, c) for p, c, _, _ in transforms] == [(j.parent, j.child) for j in TREE.joints]
    for _, _, t, q in transforms:
        assert t.shape == (3,) and np.linalg.norm(q) == pytest.approx(1.0) and q[3] >= 0
    # a joint missing from the positions stands at 0
    assert np.allclose(TREE.transforms({})[0][3], [0, 0, 0, 1])


def test_head_pan_turns_about_y_as_betty_yaml_says():
    q = TREE.transforms({'head_pan': 0.5})[0][3]
    assert q == pytest.approx([0.0, math.sin(0.25), 0.0, math.cos(0.25)])


def test_quaternions_round_trip_rotations_including_half_turns():
    rng = np.random.default_rng(3)
    rotations = [live_view._axis_angle(a / np.linalg.norm(a), ang) for a, ang in
                 zip(rng.normal(size=(50, 3)), rng.uniform(-math.pi, math.pi, 50))]
    rotations += [np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
                  np.diag([-1.0, -1.0, 1.0])]
    for r in rotations:
        x, y, z, w = live_view.quaternion_xyzw(r)
        back = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(back, r, atol=1e-12)


@pytest.mark.parametrize('text, words', [
    ('not xml <', 'not XML'),
    ('<sdf/>', 'not <robot>'),
    ('<robot><joint name="j" type="fixed"><parent link="a"/></joint></robot>', 'no <parent>'),
    ('<robot><joint name="j" type="fixed"><parent link="a"/><child link="b"/>'
     '<origin xyz="1 2"/></joint></robot>', 'expected 3 numbers'),
    ('<robot><joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
     '<axis xyz="0 0 0"/></joint></robot>', 'zero axis'),
])
def test_a_description_it_cannot_read_is_refused_with_the_reason(text, words):
    with pytest.raises(live_view.UrdfError, match=words):
        live_view.UrdfTree(text)


def test_the_plan_splits_into_pen_down_and_pen_up_segments_by_height():
    top, lift = -0.29, 0.015
    path = [(0.10, top + lift, 0.20), (0.10, top, 0.20), (0.11, top, 0.20), (0.11, top, 0.21),
            (0.11, top + lift, 0.21), (0.15, top + lift, 0.25)]
    down, up = live_view.path_lines(path, top, lift)
    assert down.shape == (2, 2, 3) and up.shape == (3, 2, 3)
    np.testing.assert_allclose(down[0], [path[1], path[2]])
    assert live_view.path_lines(path[:1], top, lift)[0].shape == (0, 2, 3)


def test_a_diagnostic_status_becomes_a_log_line_with_its_level():
    assert live_view.diagnostic_log(1, 'sim/collisions', 'contact', [('pair', 'arm/board')]) \
        == ('Warning', 'sim/collisions', 'contact (pair=arm/board)')
    assert live_view.diagnostic_log(0, 'ik', '', [('points', '3')])[2] == 'points=3'
    assert [live_view.diagnostic_log(k, 'n', 'm', [])[0] for k in range(5)] == [
        'Info', 'Warning', 'Error', 'Warning', 'Unknown']


def test_the_foxglove_messages_encode():
    stamp = 1_700_000_000_123_456_789
    messages = [
        live_view.frame_transforms(TREE.transforms({}), stamp),
        live_view.raw_image(2, 1, 'mono8', 2, b'\x00\xff', stamp),
        live_view.scene_update([
            live_view.board_entity(MODEL.board.center_m, MODEL.board.size_m,
                                   MODEL.drawing_area_corners_m(), stamp),
            live_view.path_entity([(0.1, -0.29, 0.2), (0.11, -0.29, 0.2)], -0.29, 0.015,
                                  stamp)]),
        live_view.log_message('Error', 'sim/commands', 'refused', stamp)]
    for message in messages:
        assert len(message.encode()) > 0
    # the frame names and the text travel in the encoded message
    assert b'r_pen_tip' in messages[0].encode() and b'refused' in messages[3].encode()
