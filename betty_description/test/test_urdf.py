"""The URDF generated from betty.yaml, composed joint by joint, agrees with DH forward
kinematics (paper eq. 6-8); it carries the table's joints and limits and is a tree."""
import copy
import math
import subprocess
import sys
import xml.etree.ElementTree as ET

from betty_description.model import parse
import numpy as np
import pytest

from betty_description import default
from betty_description import urdf

M = default()
ARMS = {'right': 'r', 'left': 'l'}


def dh_fk(m, q, arm):
    """(n, 3) joint angles -> (n, 3) pen tip: T_R/T_L D1 D2 D3 origin, D = Rz Tz Tx Rx."""
    n = q.shape[0]
    t = np.tile(np.eye(4), (n, 1, 1))
    t[:, :3, 3] = m.shoulder_offset_m(arm)
    for i, row in enumerate(m.dh[arm]):
        c, s = np.cos(q[:, i]), np.sin(q[:, i])
        ca, sa = math.cos(row.alpha_rad), math.sin(row.alpha_rad)
        d = np.zeros((n, 4, 4))
        d[:, 0, :] = np.stack([c, -s * ca, s * sa, row.a_m * c], axis=1)
        d[:, 1, :] = np.stack([s, c * ca, -c * sa, row.a_m * s], axis=1)
        d[:, 2, 1:] = [sa, ca, row.d_m]
        d[:, 3, 3] = 1.0
        t = t @ d
    return t[:, :3, 3]


def origin_matrix(el):
    """<origin xyz rpy> -> 4x4 Trans(xyz) Rz(yaw) Ry(pitch) Rx(roll) (URDF convention)."""
    o = el.find('origin')
    xyz = [float(v) for v in o.get('xyz', '0 0 0').split()]
    r, p, y = (float(v) for v in o.get('rpy', '0 0 0').split())
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    t = np.eye(4)
    t[:3, :3] = rz @ ry @ rx
    t[:3, 3] = xyz
    return t


def axis_rotation(axis, angles):
    """(3,) unit axis, (n,) angles -> (n, 4, 4) rotations (Rodrigues)."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    out = np.tile(np.eye(4), (len(angles), 1, 1))
    out[:, :3, :3] = np.eye(3) + s * kx + (1 - c) * (kx @ kx)
    return out


def compose(robot, tip_link, q_by_joint, n):
    """Walk from `tip_link` to the root, then chain origin and joint rotation downwards."""
    joints = {j.find('child').get('link'): j for j in robot.findall('joint')}
    path = []
    link = tip_link
    while link in joints:
        path.append(joints[link])
        link = joints[link].find('parent').get('link')
    assert link == 'torso'
    t = np.tile(np.eye(4), (n, 1, 1))
    for j in reversed(path):
        t = t @ origin_matrix(j)
        if j.get('type') == 'revolute':
            axis = [float(v) for v in j.find('axis').get('xyz').split()]
            t = t @ axis_rotation(axis, q_by_joint[j.get('name')])
        else:
            assert j.get('type') == 'fixed'
    return t


@pytest.fixture(scope='module')
def robot():
    return ET.fromstring(urdf.urdf_string())


@pytest.mark.parametrize('arm', ARMS)
def test_urdf_composed_joint_by_joint_equals_dh_fk(robot, arm):
    rng = np.random.default_rng(7 + len(arm))
    lim = M.limits_rad(M.arm_joint_names(arm))
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(1000, 3))
    names = M.arm_joint_names(arm)
    t = compose(robot, f'{ARMS[arm]}_pen_tip', {n: q[:, i] for i, n in enumerate(names)},
                len(q))
    err = np.linalg.norm(t[:, :3, 3] - dh_fk(M, q, arm), axis=1)
    assert err.max() < 1e-6
    assert err.max() < 1e-12          # in fact exact up to rounding


def test_urdf_follows_the_table_not_a_copy():
    """Change the table: the generated URDF changes with it and still agrees."""
    raw = copy.deepcopy(M.raw)
    raw['geometry'].update(l0_m=0.21, l1_m=0.16, t0_m=0.04, t1_m=0.16)
    m = parse(raw)
    robot = ET.fromstring(urdf.urdf_string(m))
    q = np.random.default_rng(3).uniform(-1, 0, size=(50, 3))
    names = m.arm_joint_names('left')
    t = compose(robot, 'l_pen_tip', {n: q[:, i] for i, n in enumerate(names)}, len(q))
    np.testing.assert_allclose(t[:, :3, 3], dh_fk(m, q, 'left'), atol=1e-12)


def test_every_joint_with_its_limits(robot):
    revolute = {j.get('name'): j for j in robot.findall('joint') if j.get('type') == 'revolute'}
    assert set(revolute) == set(M.joint_names)
    for j in M.joints:
        lim = revolute[j.name].find('limit')
        assert float(lim.get('lower')) == j.min_rad and float(lim.get('upper')) == j.max_rad
        assert float(lim.get('velocity')) == j.model.max_speed_rad_s
        assert float(lim.get('effort')) == j.model.stall_torque_nm


def test_urdf_is_a_tree_rooted_at_torso(robot):
    links = {link.get('name') for link in robot.findall('link')}
    children = [j.find('child').get('link') for j in robot.findall('joint')]
    parents = {j.find('parent').get('link') for j in robot.findall('joint')}
    assert len(children) == len(set(children))          # one parent per link
    assert set(children) | {'torso'} == links
    assert parents <= links and 'torso' not in children


def test_cli_writes_the_file(tmp_path):
    out = tmp_path / 'betty.urdf'
    subprocess.run([sys.executable, '-m', 'betty_description.urdf', '--out', str(out)],
                   check=True, timeout=60)
    assert out.read_text() == urdf.urdf_string()
