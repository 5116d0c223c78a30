"""MJCF of Betty (robot file + scene file), generated from betty.yaml; never kept by hand.

Two documents, both strings built here from the robot table:

* `robot_xml(m)` -> ``betty.xml``: the robot. Bodies are the DH frames of paper Table 2
  composed with T_R / T_L: the body of joint i has the frame F_(i-1) of the DH chain, its hinge
  turns about that frame's z axis (the DH z axis), and the next body sits at the constant part
  Tz(d_i) Tx(a_i) Rx(alpha_i) of D_i. The site ``r_hand`` / ``l_hand`` is the chain's end
  point F_3 origin, which for the right arm IS the pen tip (l1 includes the pen).
* `scene_xml(m)` -> ``scene.xml``: includes ``betty.xml`` and adds the floor, the table, the
  horizontal drawing board (betty.yaml `board`), the sheet (the drawing area, a textured plane
  the twin paints its ink into), light and an overview camera.

Loading: `load_model()` compiles both on the fly with ``mujoco.MjModel.from_xml_string`` (the
robot file is handed to MuJoCo as an in-memory asset, so nothing is written to disk and
nothing can go stale). `write(out_dir)` writes both files for viewers (``mujoco-studio``);
``python -m betty_description.mjcf OUT_DIR`` does the same from the shell.

Conventions: angle="radian" (MuJoCo camera ``fovy`` is always degrees: converted here),
gravity along -y (frame torso is y up), default classes ``visual`` (group 2, no contacts, no
mass), ``collision`` (group 3, invisible) and one per servo model (``AX-12``, ``RX-64``) that
sets joint damping/armature/friction and the position actuator (kp, kv, forcerange = stall
torque). Twin-only numbers come from the `twin` section of betty.yaml; the reasoning behind
them is in betty_sim/README.md.
Nothing here imports rclpy; mujoco is imported only by `load_model`.
"""
from __future__ import annotations

import math
import pathlib
import sys
from xml.sax.saxutils import quoteattr

import numpy as np

from betty_description.model import ModelError
from betty_description.model import RobotModel
from betty_description.model import default

ROBOT_FILE = 'betty.xml'
SCENE_FILE = 'scene.xml'

# Body names of each arm's three links, joint order (DH rows 1..3).
ARM_LINKS = ('shoulder', 'upper_arm', 'forearm')
HEAD_LINKS = {'head_pan': 'neck', 'head_tilt': 'head_tilt_link', 'head_swing': 'head',
              'mouth': 'jaw'}

# Servo case sizes [m] (Robotis manuals), for the visual boxes.
SERVO_BOX_M = {'AX-12': (0.032, 0.050, 0.040), 'RX-64': (0.0402, 0.0611, 0.041)}

SHEET_TEXTURE = 'sheet_texture'
SHEET_GEOM = 'sheet'
SITTER_BODY = 'sitter'
SITTER_TEXTURE = 'sitter_texture'


def _twin(m: RobotModel) -> dict:
    """The validated `twin` section of betty.yaml."""
    node = m.raw.get('twin')
    if not isinstance(node, dict):
        raise ModelError(f'{m.path}: twin: missing key (twin-only numbers of the MJCF)')

    def num(parent, key, path):
        value = parent.get(key) if isinstance(parent, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelError(f'{path}.{key}: expected a number, got {value!r}')
        if not math.isfinite(value) or value < 0:
            raise ModelError(f'{path}.{key}: must be finite and >= 0, got {value!r}')
        return float(value)

    twin = {k: num(node, k, 'twin') for k in ('timestep_s', 'bridge_rate_hz', 'pen_friction',
                                              'pen_tip_radius_m', 'ink_tolerance_m',
                                              'sheet_px_per_mm')}
    if twin['timestep_s'] <= 0:
        raise ModelError(f"twin.timestep_s: must be > 0, got {twin['timestep_s']}")
    classes = node.get('servo_classes')
    if not isinstance(classes, dict):
        raise ModelError('twin.servo_classes: expected a mapping of servo model name')
    twin['servo_classes'] = {}
    for name in m.servo_models:
        if name not in classes:
            raise ModelError(f'twin.servo_classes.{name}: missing key')
        p = f'twin.servo_classes.{name}'
        twin['servo_classes'][name] = {
            k: num(classes[name], k, p) for k in ('compliance_slope_units', 'kv_nm_s_rad',
                                                  'armature_kgm2', 'frictionloss_nm')}
        if twin['servo_classes'][name]['compliance_slope_units'] <= 0:
            raise ModelError(f'{p}.compliance_slope_units: must be > 0')
    masses = node.get('link_mass_kg')
    twin['link_mass_kg'] = {k: num(masses, k, 'twin.link_mass_kg')
                            for k in ('torso', 'head', 'shoulder_bracket', 'upper_arm',
                                      'forearm', 'pen')}
    return twin


def servo_class_numbers(m: RobotModel | None = None) -> dict:
    """Per servo model: the numbers the MJCF uses (kp [N*m/rad], kv, damping, armature,
    frictionloss, forcerange [N*m]).

    kp = stall torque / (compliance slope [units] * unit [rad]): the drive saturates at
    stall once the position error reaches the slope. damping = stall torque / no-load speed:
    with the drive clamped to stall, torque - damping * speed is the DC motor's torque-speed
    line, so the servo's top speed comes out of the physics.
    """
    m = m or default()
    twin = _twin(m)
    out = {}
    for name, servo in m.servo_models.items():
        c = twin['servo_classes'][name]
        out[name] = {
            'kp_nm_rad': servo.stall_torque_nm
            / (c['compliance_slope_units'] * m.dynamixel.position_unit_rad),
            'kv_nm_s_rad': c['kv_nm_s_rad'],
            'damping_nm_s_rad': servo.stall_torque_nm / servo.max_speed_rad_s,
            'armature_kgm2': c['armature_kgm2'],
            'frictionloss_nm': c['frictionloss_nm'],
            'forcerange_nm': servo.stall_torque_nm,
        }
    return out


def _f(x) -> str:
    """A number as MJCF text: repr precision (round trip exact)."""
    x = float(x)
    if x == 0.0:
        return '0'
    return repr(x)


def _v(values) -> str:
    return ' '.join(_f(v) for v in values)


def _quat_rx(alpha_rad: float) -> tuple:
    return (math.cos(0.5 * alpha_rad), math.sin(0.5 * alpha_rad), 0.0, 0.0)


def _attrs(**kw) -> str:
    return ' '.join(f'{k}={quoteattr(str(v))}' for k, v in kw.items() if v is not None)


def _arm_xml(m: RobotModel, arm: str, twin: dict, indent: str) -> list:
    """Nested bodies of one arm, DH-composed. Returns XML lines."""
    p = arm[0]
    rows = m.dh[arm]
    body = m.body
    masses = twin['link_mass_kg']
    lines = []
    shoulder = m.shoulder_offset_m(arm)
    depth = 0
    for i, row in enumerate(rows):
        joint = m.joint(row.joint)
        servo = joint.model
        name = f'{p}_{ARM_LINKS[i]}'
        ind = indent + '  ' * depth
        if i == 0:
            pos, quat = shoulder, (1.0, 0.0, 0.0, 0.0)
        else:
            prev = rows[i - 1]
            pos, quat = (prev.a_m, 0.0, prev.d_m), _quat_rx(prev.alpha_rad)
        lines.append(f'{ind}<body {_attrs(name=name, pos=_v(pos), quat=_v(quat))}>')
        ji = ind + '  '
        lines.append(f'{ji}<joint {_attrs(name=joint.name, axis="0 0 1", range=_v((joint.min_rad, joint.max_rad)), **{"class": servo.name})}/>')  # noqa: E501
        # The link reaches from this frame's origin to the next frame's origin, (a, 0, d).
        end = np.array([row.a_m, 0.0, row.d_m])
        length = float(np.linalg.norm(end))
        if i == 0:
            # Zero-length link: the shoulder bracket carrying the shoulder-lateral servo.
            box = SERVO_BOX_M[m.joint(rows[1].joint).model.name]
            mass = masses['shoulder_bracket'] + m.joint(rows[1].joint).model.mass_kg
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_servo", type="box", size=_v(0.5 * np.array(box)), mass=_f(mass), material="servo", **{"class": "visual"})}/>')  # noqa: E501
        elif i == 1:
            radius = body['upper_arm_radius_m']
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_visual", type="capsule", fromto=_v((0, 0, 0, *end)), size=_f(radius), mass=_f(masses["upper_arm"]), material="bracket", **{"class": "visual"})}/>')  # noqa: E501
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_collision", type="capsule", fromto=_v((0, 0, 0, *end)), size=_f(radius), **{"class": "collision"})}/>')  # noqa: E501
            # The elbow servo sits at the far end of the upper arm.
            elbow_servo = m.joint(rows[2].joint).model
            box = SERVO_BOX_M[elbow_servo.name]
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_elbow_servo", type="box", pos=_v(end), size=_v(0.5 * np.array(box)), mass=_f(elbow_servo.mass_kg), material="servo", **{"class": "visual"})}/>')  # noqa: E501
        else:
            radius = body['forearm_radius_m']
            pen_len = body['pen_length_m']
            pen_r = body['pen_radius_m']
            if not 0 < pen_len + pen_r < length:
                raise ModelError(f'body.pen_length_m: {pen_len} does not fit the last link '
                                 f'of length {length} (a_3 + pen radius)')
            unit = end / length
            arm_end = unit * (length - pen_len)
            if p == 'r':
                forearm_end = arm_end
            else:
                forearm_end = end - unit * radius  # the left hand has no pen
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_visual", type="capsule", fromto=_v((0, 0, 0, *forearm_end)), size=_f(radius), mass=_f(masses["forearm"]), material="bracket", **{"class": "visual"})}/>')  # noqa: E501
            lines.append(f'{ji}<geom {_attrs(name=f"{name}_collision", type="capsule", fromto=_v((0, 0, 0, *forearm_end)), size=_f(radius), **{"class": "collision"})}/>')  # noqa: E501
            if p == 'r':
                # The pen: a shaft (pen_radius_m) and a nib; its collision tip is a small
                # sphere whose surface reaches exactly the DH end point, so the point that
                # touches the sheet is the tip whatever the pen's tilt (within the radius).
                tip_r = twin['pen_tip_radius_m']
                nib = unit * (pen_r + 0.01)
                shaft_to = end - nib
                lines.append(f'{ji}<geom {_attrs(name="pen_shaft_visual", type="capsule", fromto=_v((*arm_end, *shaft_to)), size=_f(pen_r), material="pen", **{"class": "visual"})}/>')  # noqa: E501
                lines.append(f'{ji}<geom {_attrs(name="pen_shaft", type="capsule", fromto=_v((*arm_end, *shaft_to)), size=_f(pen_r), **{"class": "collision"})}/>')  # noqa: E501
                lines.append(f'{ji}<geom {_attrs(name="pen_nib_visual", type="cylinder", fromto=_v((*shaft_to, *(end - unit * tip_r))), size=_f(max(2 * tip_r, 0.3 * pen_r)), material="nib", **{"class": "visual"})}/>')  # noqa: E501
                lines.append(f'{ji}<geom {_attrs(name="pen", type="sphere", pos=_v(end - unit * tip_r), size=_f(tip_r), mass=_f(masses["pen"]), friction=_v((twin["pen_friction"], 0.005, 0.0001)), material="nib", **{"class": "pen"})}/>')  # noqa: E501
            lines.append(f'{ji}<site {_attrs(name=f"{p}_hand", pos=_v(end), size="0.004", rgba="1 0.2 0.2 1", group="5")}/>')  # noqa: E501
        depth += 1
    for i in reversed(range(len(rows))):
        lines.append(indent + '  ' * i + '</body>')
    return lines


def _head_xml(m: RobotModel, twin: dict, indent: str) -> list:
    """Pan (about y), tilt (about z, + = look up), swing (about x, roll), mouth (about z)."""
    mass = twin['link_mass_kg']['head']
    h = m.body['head_height_m']
    cam = m.camera
    ax = m.joint('head_pan').model
    box = 0.5 * np.array(SERVO_BOX_M[ax.name])
    j = {n: m.joint(n) for n in HEAD_LINKS}

    def joint(name, axis, ind):
        jt = j[name]
        return f'{ind}<joint {_attrs(name=name, axis=axis, range=_v((jt.min_rad, jt.max_rad)), **{"class": jt.model.name})}/>'  # noqa: E501

    i0, i1, i2, i3 = (indent + '  ' * k for k in range(4))
    fovy_deg = math.degrees(cam.fovy_rad)
    return [
        f'{i0}<body name="neck" pos="0 0 0">',
        joint('head_pan', '0 1 0', i1),
        f'{i1}<geom {_attrs(name="neck_visual", type="cylinder", fromto=_v((0, 0, 0, 0, h - 0.045, 0)), size="0.015", material="bracket", **{"class": "visual"})}/>',  # noqa: E501
        f'{i1}<geom {_attrs(name="neck_tilt_servo", type="box", pos=_v((0, h - 0.06, 0)), size=_v(box), mass=_f(m.joint("head_tilt").model.mass_kg), material="servo", **{"class": "visual"})}/>',  # noqa: E501
        f'{i1}<body name="head_tilt_link" pos="{_v((0, h, 0))}">',
        joint('head_tilt', '0 0 1', i2),
        f'{i2}<geom {_attrs(name="head_swing_servo", type="box", size=_v(box), mass=_f(m.joint("head_swing").model.mass_kg), material="servo", **{"class": "visual"})}/>',  # noqa: E501
        f'{i2}<body name="head" pos="0 0 0">',
        joint('head_swing', '1 0 0', i3),
        f'{i3}<geom {_attrs(name="head_visual", type="box", pos="0 0.01 0", size="0.045 0.04 0.055", mass=_f(mass), material="head", **{"class": "visual"})}/>',  # noqa: E501
        f'{i3}<geom {_attrs(name="head_collision", type="box", pos="0 0.01 0", size="0.045 0.04 0.055", **{"class": "collision"})}/>',  # noqa: E501
        f'{i3}<geom {_attrs(name="eye_r", type="sphere", pos="0.045 0.025 0.025", size="0.012", material="eye", **{"class": "visual"})}/>',  # noqa: E501
        f'{i3}<geom {_attrs(name="eye_l", type="sphere", pos="0.045 0.025 -0.025", size="0.012", material="eye", **{"class": "visual"})}/>',  # noqa: E501
        # The camera looks along +x of the head (MuJoCo cameras look along their -z; image
        # right = robot's right = +z, image up = +y).
        f'{i3}<camera {_attrs(name="head_camera", pos="0.05 0.04 0", xyaxes="0 0 1 0 1 0", fovy=_f(fovy_deg), resolution=f"{cam.width_px} {cam.height_px}")}/>',  # noqa: E501
        f'{i3}<body name="jaw" pos="0.03 -0.03 0">',
        joint('mouth', '0 0 1', i3 + '  '),
        f'{i3}  <geom {_attrs(name="jaw_visual", type="box", pos="0.012 -0.008 0", size="0.012 0.006 0.03", mass=_f(m.joint("mouth").model.mass_kg), material="servo", **{"class": "visual"})}/>',  # noqa: E501
        f'{i3}</body>',
        f'{i2}</body>',
        f'{i1}</body>',
        f'{i0}</body>',
    ]


def robot_xml(m: RobotModel | None = None) -> str:
    """The robot MJCF (``betty.xml``) generated from the robot table `m` (default: packaged)."""
    m = m or default()
    twin = _twin(m)
    servo = servo_class_numbers(m)
    order = m.joint_names
    if order[:4] != list(HEAD_LINKS) or order[4:7] != m.arm_joint_names('right') \
            or order[7:] != m.arm_joint_names('left'):
        raise ModelError(f'joints: the generator expects head (pan, tilt, swing, mouth), right '
                         f'arm, left arm in servo-ID order; got {order}')
    body = m.body
    tsize = 0.5 * np.array(body['torso_size_m'])
    tcenter = np.array(body['torso_center_m'])
    lines = [
        '<!-- Generated from betty.yaml by betty_description/mjcf.py: do not edit. -->',
        '<mujoco model="betty">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(twin["timestep_s"])}" gravity="0 -9.81 0" '
        'integrator="implicitfast"/>',
        '  <default>',
        '    <default class="visual">',
        '      <geom contype="0" conaffinity="0" group="2" density="0"/>',
        '    </default>',
        '    <default class="collision">',
        '      <geom contype="1" conaffinity="1" group="3" density="0" rgba="0.8 0.3 0.3 0.5"/>',
        '    </default>',
        '    <default class="pen">',
        '      <geom contype="1" conaffinity="1" group="2" condim="3"/>',
        '    </default>',
    ]
    for name, s in servo.items():
        lines += [
            f'    <default class="{name}">',
            f'      <joint damping="{_f(s["damping_nm_s_rad"])}" '
            f'armature="{_f(s["armature_kgm2"])}" frictionloss="{_f(s["frictionloss_nm"])}"/>',
            f'      <position kp="{_f(s["kp_nm_rad"])}" kv="{_f(s["kv_nm_s_rad"])}" '
            f'forcerange="{_v((-s["forcerange_nm"], s["forcerange_nm"]))}"/>',
            '    </default>',
        ]
    lines += [
        '  </default>',
        '  <asset>',
        '    <material name="torso" rgba="0.55 0.57 0.62 1"/>',
        '    <material name="bracket" rgba="0.78 0.78 0.8 1" specular="0.5"/>',
        '    <material name="servo" rgba="0.12 0.12 0.13 1"/>',
        '    <material name="head" rgba="0.25 0.45 0.75 1"/>',
        '    <material name="eye" rgba="0.95 0.95 0.95 1"/>',
        '    <material name="pen" rgba="0.1 0.2 0.8 1"/>',
        '    <material name="nib" rgba="0.05 0.05 0.05 1"/>',
        '  </asset>',
        '  <worldbody>',
        '    <body name="torso">',
        f'      <geom {_attrs(name="torso_visual", type="box", pos=_v(tcenter), size=_v(tsize), mass=_f(twin["link_mass_kg"]["torso"]), material="torso", **{"class": "visual"})}/>',  # noqa: E501
        f'      <geom {_attrs(name="torso_collision", type="box", pos=_v(tcenter), size=_v(tsize), **{"class": "collision"})}/>',  # noqa: E501
        f'      <geom {_attrs(name="stand_visual", type="cylinder", pos=_v((tcenter[0], tcenter[1] - tsize[1] - 0.1, 0)), quat="0.7071067811865476 0.7071067811865476 0 0", size="0.03 0.1", material="servo", **{"class": "visual"})}/>',  # noqa: E501
    ]
    lines += _head_xml(m, twin, '      ')
    lines += _arm_xml(m, 'right', twin, '      ')
    lines += _arm_xml(m, 'left', twin, '      ')
    lines += ['    </body>', '  </worldbody>', '  <actuator>']
    for jt in m.joints:
        lines.append(f'    <position {_attrs(name=jt.name, joint=jt.name, ctrlrange=_v((jt.min_rad, jt.max_rad)), **{"class": jt.model.name})}/>')  # noqa: E501
    lines += ['  </actuator>', '  <sensor>']
    for jt in m.joints:
        lines.append(f'    <actuatorfrc name="{jt.name}_force" actuator="{jt.name}"/>')
    home = m.pose('home')
    lines += [
        '  </sensor>',
        '  <keyframe>',
        f'    <key name="home" qpos="{_v(home)}" ctrl="{_v(home)}"/>',
        '  </keyframe>',
        '</mujoco>',
    ]
    return '\n'.join(lines) + '\n'


def sheet_size_px(m: RobotModel | None = None) -> tuple:
    """(width, height) of the sheet raster [px]: drawing area W' x H' at twin.sheet_px_per_mm."""
    m = m or default()
    ppmm = _twin(m)['sheet_px_per_mm']
    a = m.drawing_area
    return (int(round(a.width_m * 1000 * ppmm)), int(round(a.height_m * 1000 * ppmm)))


def drawing_area_torso_m(m: RobotModel | None = None) -> tuple:
    """(x0, x1, z0, z1) of the drawing area in frame torso [m] (eq. 14-15 with image (0, 0)
    at x0, z0; columns grow along +x, rows along +z)."""
    m = m or default()
    a = m.drawing_area
    sh = m.shoulder_offset_m('right')
    x0 = sh[0] + a.x_start_m
    z0 = sh[2] - a.z_end_m
    return (x0, x0 + a.width_m, z0, z0 + a.height_m)


def _look_at(pos, target) -> str:
    """pos and xyaxes attributes of a camera at `pos` looking at `target`, y up."""
    pos = np.asarray(pos, float)
    back = pos - np.asarray(target, float)
    back /= np.linalg.norm(back)                      # camera z (it looks along -z)
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    return f'pos="{_v(pos)}" xyaxes="{_v(np.round(np.r_[right, up], 6))}"'


def sitter_numbers(m: RobotModel | None = None) -> dict:
    """The validated `sitter` section of betty.yaml (center_m (3,), photo_size_m (2,),
    texture_px, path amplitude_m (3,) and period_s (3,))."""
    m = m or default()
    node = m.raw.get('sitter')
    if not isinstance(node, dict):
        raise ModelError(f'{m.path}: sitter: missing section (the twin\'s face-photo board)')
    path = node.get('path') if isinstance(node.get('path'), dict) else {}

    def vec(parent, key, n, where):
        value = parent.get(key)
        if not (isinstance(value, list) and len(value) == n and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in value)):
            raise ModelError(f'{where}.{key}: expected {n} finite numbers, got {value!r}')
        return [float(v) for v in value]

    out = {'center_m': vec(node, 'center_m', 3, 'sitter'),
           'photo_size_m': vec(node, 'photo_size_m', 2, 'sitter'),
           'amplitude_m': vec(path, 'amplitude_m', 3, 'sitter.path'),
           'period_s': vec(path, 'period_s', 3, 'sitter.path')}
    px = node.get('texture_px')
    if isinstance(px, bool) or not isinstance(px, int) or not 16 <= px <= 2048:
        raise ModelError(f'sitter.texture_px: expected an integer in 16..2048, got {px!r}')
    out['texture_px'] = px
    if min(out['photo_size_m']) <= 0 or min(out['period_s']) < 0:
        raise ModelError('sitter: photo_size_m must be > 0 and period_s >= 0, got '
                         f"{out['photo_size_m']}, {out['period_s']}")
    return out


def _sitter_xml(m: RobotModel) -> tuple:
    """(asset lines, worldbody lines) of the sitter: a mocap body holding a photo plane that
    faces the robot (-x) on a thin board. Texture row 0 is the photo's top (+y), column 0
    its left as the head camera sees it (-z); the twin paints the photo in."""
    s = sitter_numbers(m)
    w, h = 0.5 * np.array(s['photo_size_m'])
    px = s['texture_px']
    assets = [
        f'    <texture name="{SITTER_TEXTURE}" type="2d" builtin="flat" width="{px}" '
        f'height="{px}" rgb1="0.5 0.5 0.5" rgb2="0.5 0.5 0.5"/>',
        f'    <material name="sitter_photo" texture="{SITTER_TEXTURE}" texrepeat="1 1" '
        'texuniform="false" emission="0.5" specular="0"/>',
        '    <material name="sitter_board" rgba="0.3 0.3 0.32 1"/>',
    ]
    body = [
        f'    <body name="{SITTER_BODY}" mocap="true" pos="{_v(s["center_m"])}">',
        f'      <geom name="sitter_photo" type="plane" xyaxes="0 0 1 0 1 0" '
        f'size="{_v((w, h, 0.01))}" material="sitter_photo" contype="0" conaffinity="0" '
        'group="2"/>',
        f'      <geom name="sitter_board" type="box" pos="0.006 0 0" '
        f'size="{_v((0.005, h + 0.01, w + 0.01))}" material="sitter_board" contype="0" '
        'conaffinity="0" group="2"/>',
        '    </body>',
    ]
    return assets, body


DRUM_PAD_PREFIX = 'pad_'
_PAD_RGBA = ('0.75 0.15 0.15 1', '0.15 0.35 0.8 1', '0.85 0.7 0.1 1', '0.15 0.6 0.25 1')


def drum_pad_geom(pad_name: str) -> str:
    """Name of the contact geom of a drum pad in the drum scene."""
    return DRUM_PAD_PREFIX + pad_name


def _drums_xml(m: RobotModel, table_top_y: float) -> tuple:
    """(asset lines, worldbody lines) of the drum kit (betty.yaml `drum_kit`): each pad a
    flat contact cylinder, face up, its top at top_y_m, on a visual riser from the table."""
    kit = m.drum_kit()
    assets, body = [], []
    for i, pad in enumerate(kit.pads):
        x, z = pad.center_xz_m
        half = 0.5 * pad.thickness_m
        assets.append(f'    <material name="pad_{pad.name}" rgba="{_PAD_RGBA[i % 4]}"/>')
        body.append(f'    <geom name="{drum_pad_geom(pad.name)}" type="cylinder" '
                    f'pos="{_v((x, pad.top_y_m - half, z))}" zaxis="0 1 0" '
                    f'size="{_v((pad.radius_m, half))}" material="pad_{pad.name}" '
                    'contype="1" conaffinity="1"/>')
        riser = 0.5 * (pad.top_y_m - pad.thickness_m - table_top_y)
        if riser > 1e-4:
            body.append(f'    <geom name="{pad.name}_riser" type="cylinder" '
                        f'pos="{_v((x, table_top_y + riser, z))}" zaxis="0 1 0" '
                        f'size="{_v((0.6 * pad.radius_m, riser))}" material="servo" '
                        'contype="0" conaffinity="0" group="2"/>')
    return assets, body


def scene_xml(m: RobotModel | None = None, robot_file: str = ROBOT_FILE,
              sitter: bool = False, drums: bool = False) -> str:
    """The scene MJCF (``scene.xml``): includes `robot_file` and adds board, sheet, table,
    floor, light and an overview camera; with `sitter`, also the sitter's photo board
    (betty.yaml `sitter`); with `drums`, also the drum pads (betty.yaml `drum_kit`)."""
    m = m or default()
    sitter_assets, sitter_body = _sitter_xml(m) if sitter else ([], [])
    b = m.board
    bc = np.array(b.center_m)
    bs = 0.5 * np.array(b.size_m)
    top = b.top_y_m
    table_top = bc[1] - bs[1]
    # the table: under the board, from just in front of the torso, wide enough for both arms
    torso_front = m.body['torso_center_m'][0] + 0.5 * m.body['torso_size_m'][0]
    tx0, tx1 = torso_front + 0.005, max(bc[0] + bs[0], torso_front) + 0.15
    tz1 = max(abs(bc[2]) + bs[2], m.t1_m) + 0.05
    table_half = np.array([0.5 * (tx1 - tx0), 0.015, tz1])
    table_center = np.array([0.5 * (tx0 + tx1), table_top - table_half[1], 0.0])
    floor_y = -0.95
    drum_assets, drum_body = _drums_xml(m, table_top) if drums else ([], [])
    x0, x1, z0, z1 = drawing_area_torso_m(m)
    w_px, h_px = sheet_size_px(m)
    # The sheet: a visual plane over the drawing area, 0.2 mm above the board top, facing up
    # (xyaxes x = +x, y = -z, normal +y). MuJoCo maps texture row 0 to the plane's +y edge,
    # i.e. the -z side: the raster's row 0 (v = 0, the drawing area's first image row) lands
    # on the first row of the drawing area, column 0 on its near (-x) edge (tested in
    # betty_sim/test/test_render.py through the sheet_top camera).
    sheet_center = (0.5 * (x0 + x1), top + 0.0002, 0.5 * (z0 + z1))
    cam = m.camera
    return '\n'.join([
        '<!-- Generated from betty.yaml by betty_description/mjcf.py: do not edit. -->',
        '<mujoco model="betty_scene">',
        f'  <include file="{robot_file}"/>',
        '  <visual>',
        f'    <global offwidth="{max(1280, cam.width_px)}" offheight="{max(960, cam.height_px)}" '
        'azimuth="-130" elevation="-25"/>',
        '    <quality shadowsize="2048"/>',
        '    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>',
        '  </visual>',
        '  <asset>',
        '    <texture name="sky" type="skybox" builtin="flat" rgb1="0.58 0.65 0.75" '
        'rgb2="0.58 0.65 0.75" width="256" height="256"/>',
        '    <texture name="floor_grid" type="2d" builtin="checker" width="256" height="256" '
        'rgb1="0.32 0.34 0.38" rgb2="0.28 0.30 0.34"/>',
        '    <material name="floor" texture="floor_grid" texrepeat="8 8" reflectance="0.1"/>',
        '    <material name="table" rgba="0.55 0.4 0.28 1"/>',
        '    <material name="board" rgba="0.85 0.8 0.7 1"/>',
        f'    <texture name="{SHEET_TEXTURE}" type="2d" builtin="flat" width="{w_px}" '
        f'height="{h_px}" rgb1="1 1 1" rgb2="1 1 1"/>',
        f'    <material name="sheet" texture="{SHEET_TEXTURE}" texrepeat="1 1" '
        'texuniform="false" emission="0.3"/>',
        *sitter_assets,
        *drum_assets,
        '  </asset>',
        '  <worldbody>',
        '    <light name="key" pos="0.6 1.2 0.8" dir="-0.4 -1 -0.5" diffuse="0.7 0.7 0.7" '
        'castshadow="true"/>',
        '    <light name="fill" pos="-0.8 0.8 -0.6" dir="0.6 -0.6 0.4" diffuse="0.3 0.3 0.3" '
        'castshadow="false"/>',
        f'    <geom name="floor" type="plane" pos="0 {_f(floor_y)} 0" zaxis="0 1 0" '
        'size="6 6 0.1" material="floor" contype="1" conaffinity="1"/>',
        f'    <geom name="table" type="box" pos="{_v(table_center)}" size="{_v(table_half)}" '
        'material="table" contype="1" conaffinity="1"/>',
        f'    <geom name="board" type="box" pos="{_v(bc)}" size="{_v(bs)}" material="board" '
        'contype="1" conaffinity="1"/>',
        f'    <geom name="{SHEET_GEOM}" type="plane" pos="{_v(sheet_center)}" '
        f'xyaxes="1 0 0 0 0 -1" size="{_v((0.5 * (x1 - x0), 0.5 * (z1 - z0), 0.01))}" '
        'material="sheet" contype="0" conaffinity="0" group="2"/>',
        f'    <camera name="overview" {_look_at((0.66, 0.2, 0.7), (0.12, -0.09, 0.08))} '
        'fovy="45"/>',
        # Straight down onto the sheet; image right = +x (u), image down = +z (v): the view
        # has the orientation of the sheet raster and of the edge image.
        f'    <camera name="sheet_top" pos="{_v((sheet_center[0], top + 0.25, sheet_center[2]))}" '
        f'xyaxes="1 0 0 0 0 -1" fovy="{_f(math.degrees(2 * math.atan(0.6 * (z1 - z0) / 0.25)))}"/>',
        *sitter_body,
        *drum_body,
        '  </worldbody>',
        '</mujoco>',
    ]) + '\n'


def assets(m: RobotModel | None = None) -> dict:
    """{file name: bytes} of the generated robot file, for MjModel.from_xml_string."""
    return {ROBOT_FILE: robot_xml(m).encode()}


def load_model(m: RobotModel | None = None, sitter: bool = False, drums: bool = False):
    """Compile the scene (robot included; the sitter, the drum pads if asked) from `m` in
    memory -> mujoco.MjModel."""
    import mujoco
    m = m or default()
    return mujoco.MjModel.from_xml_string(scene_xml(m, sitter=sitter, drums=drums), assets(m))


def write(out_dir, m: RobotModel | None = None) -> pathlib.Path:
    """Write betty.xml and scene.xml into `out_dir` (created); returns the scene path."""
    m = m or default()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / ROBOT_FILE).write_text(robot_xml(m))
    scene = out / SCENE_FILE
    scene.write_text(scene_xml(m))
    return scene


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m betty_description.mjcf OUT_DIR', file=sys.stderr)
        return 2
    print(write(argv[0]))
    return 0


if __name__ == '__main__':
    sys.exit(main())
