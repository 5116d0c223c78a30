"""URDF of Betty, generated from betty.yaml (never kept by hand).

    .venv/bin/python -m betty_description.urdf [--out FILE] [--model betty.yaml]

writes the URDF to FILE (default: standard output). In Python: `urdf_string(model)`.

Frames: the root link is `torso` (frame torso of DESIGN.md: x forward, y up, z right).
Each arm is its DH chain (paper Table 2) written as URDF joints: a fixed joint puts the
shoulder base link at T_R / T_L; revolute joint i turns about the z-axis of DH frame i-1
(origin identity for the first joint), and the constant part Tz(d) Tx(a) Rx(alpha) of DH row
i becomes the origin (xyz = (a, 0, d), rpy = (alpha, 0, 0)) of joint i+1, or of the fixed
joint to the pen-tip link `<r|l>_pen_tip` after row 3. So link `<arm>_pen_tip` is exactly
T_R D1 D2 D3 of the paper (eq. 7-8) and every link frame is a DH frame. The head follows the
twin's layout: pan about y at O, tilt about z at head_height_m, swing about x, mouth about z.
Limits: the joint range of betty.yaml, velocity = the servo's no-load speed, effort = its
stall torque. Geometry: boxes and cylinders from betty.yaml `body` (visual = collision).
"""
from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET

from betty_description.model import RobotModel
from betty_description.model import default
from betty_description.model import load

ARM_PREFIX = {'right': 'r', 'left': 'l'}
LINK_NAMES = ('shoulder_link', 'upper_arm', 'forearm')
HEAD_AXES = {'head_pan': (0, 1, 0), 'head_tilt': (0, 0, 1), 'head_swing': (1, 0, 0),
             'mouth': (0, 0, 1)}


def _f(x) -> str:
    return repr(float(x)) if x != 0 else '0'


def _v(values) -> str:
    return ' '.join(_f(x) for x in values)


def _link(robot, name, visuals=(), mass_kg=None):
    link = ET.SubElement(robot, 'link', name=name)
    if mass_kg:
        inertial = ET.SubElement(link, 'inertial')
        ET.SubElement(inertial, 'mass', value=_f(mass_kg))
        i = 1e-5 + 1e-3 * mass_kg          # small diagonal inertia: RViz/TF only
        ET.SubElement(inertial, 'inertia', ixx=_f(i), ixy='0', ixz='0', iyy=_f(i), iyz='0',
                      izz=_f(i))
    for kind in ('visual', 'collision'):
        for origin_xyz, origin_rpy, geometry, attrs in visuals:
            el = ET.SubElement(link, kind)
            ET.SubElement(el, 'origin', xyz=_v(origin_xyz), rpy=_v(origin_rpy))
            ET.SubElement(ET.SubElement(el, 'geometry'), geometry, **attrs)
    return link


def _joint(robot, name, kind, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None,
           model_joint=None):
    joint = ET.SubElement(robot, 'joint', name=name, type=kind)
    ET.SubElement(joint, 'parent', link=parent)
    ET.SubElement(joint, 'child', link=child)
    ET.SubElement(joint, 'origin', xyz=_v(xyz), rpy=_v(rpy))
    if axis is not None:
        ET.SubElement(joint, 'axis', xyz=_v(axis))
    if model_joint is not None:
        ET.SubElement(joint, 'limit', lower=_f(model_joint.min_rad), upper=_f(model_joint.max_rad),
                      velocity=_f(model_joint.model.max_speed_rad_s),
                      effort=_f(model_joint.model.stall_torque_nm))
    return joint


def _cylinder_along_x(length_m, radius_m):
    """A cylinder from the link origin along +x (URDF cylinders run along their z)."""
    return ((0.5 * length_m, 0, 0), (0, 0.5 * math.pi, 0), 'cylinder',
            {'radius': _f(radius_m), 'length': _f(length_m)})


def _arm(robot, m: RobotModel, arm):
    p = ARM_PREFIX[arm]
    body = m.body
    base = f'{p}_shoulder_base'
    _link(robot, base)
    _joint(robot, f'{p}_shoulder_mount', 'fixed', 'torso', base, xyz=m.shoulder_offset_m(arm))
    rows = m.dh[arm]
    parent = base
    xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    radii = {0: None, 1: body['upper_arm_radius_m'], 2: body['forearm_radius_m']}
    for i, row in enumerate(rows):
        child = f'{p}_{LINK_NAMES[i]}'
        joint = m.joint(row.joint)
        # link i+1 (child of joint i) carries the segment of DH row i: along its x, length a_i
        visuals = []
        if radii[i] is not None and row.a_m > 0:
            length = row.a_m - (body['pen_length_m'] if i == 2 else 0.0)
            visuals.append(_cylinder_along_x(length, radii[i]))
        _link(robot, child, visuals, mass_kg=joint.model.mass_kg)
        _joint(robot, row.joint, 'revolute', parent, child, xyz=xyz, rpy=rpy, axis=(0, 0, 1),
               model_joint=joint)
        xyz = (row.a_m, 0.0, row.d_m)
        rpy = (row.alpha_rad, 0.0, 0.0)
        parent = child
    tip = f'{p}_pen_tip'
    pen = body['pen_length_m']
    _link(robot, tip, [((-0.5 * pen, 0, 0), (0, 0.5 * math.pi, 0), 'cylinder',
                        {'radius': _f(body['pen_radius_m']), 'length': _f(pen)})])
    # the pen-tip frame: DH frame 3 (x along the forearm)
    _joint(robot, f'{p}_pen_tip_fixed', 'fixed', parent, tip, xyz=xyz, rpy=rpy)


def _head(robot, m: RobotModel):
    h = m.body['head_height_m']
    head = m.body['head']              # the same head parts as the twin's (mjcf.py)
    chain = [('head_pan', 'torso', 'neck', (0, 0, 0)),
             ('head_tilt', 'neck', 'head_tilt_link', (0, h, 0)),
             ('head_swing', 'head_tilt_link', 'head', (0, 0, 0)),
             ('mouth', 'head', 'jaw', tuple(head['jaw_hinge_m']))]
    for name, parent, child, xyz in chain:
        visuals = [(tuple(head['box_center_m']), (0, 0, 0), 'box',
                    {'size': _v(head['box_size_m'])})] if child == 'head' else []
        _link(robot, child, visuals, mass_kg=m.joint(name).model.mass_kg)
        _joint(robot, name, 'revolute', parent, child, xyz=xyz, axis=HEAD_AXES[name],
               model_joint=m.joint(name))


def urdf_tree(model: RobotModel = None) -> ET.Element:
    """The <robot> element generated from `model` (default: the packaged betty.yaml)."""
    m = model if model is not None else default()
    names = set(m.joint_names)
    missing = [n for n in HEAD_AXES if n not in names]
    if missing:
        raise ValueError(f'joints: the URDF generator needs the head joints {missing}')
    robot = ET.Element('robot', name='betty')
    robot.append(ET.Comment(f' generated by betty_description.urdf from {m.path.name}; '
                            'do not edit '))
    body = m.body
    _link(robot, 'torso', [(body['torso_center_m'], (0, 0, 0), 'box',
                            {'size': _v(body['torso_size_m'])})])
    _head(robot, m)
    for arm in ('right', 'left'):
        _arm(robot, m, arm)
    return robot


def urdf_string(model: RobotModel = None) -> str:
    """The URDF text generated from `model` (default: the packaged betty.yaml)."""
    robot = urdf_tree(model)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


def main(argv=None):
    ap = argparse.ArgumentParser(description='Write the URDF generated from betty.yaml.')
    ap.add_argument('--out', help='output file (default: standard output)')
    ap.add_argument('--model', help='robot table (default: the packaged betty.yaml)')
    args = ap.parse_args(argv)
    text = urdf_string(load(args.model) if args.model else None)
    if args.out:
        with open(args.out, 'w') as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
