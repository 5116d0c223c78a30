"""MJCF of Betty (robot file + scene file), generated from betty.yaml; never kept by hand.

Two documents, both built here as ``xml.etree.ElementTree`` trees from the robot table:

* `robot_xml(m)` -> ``betty.xml``: the robot. Bodies are the DH frames of paper Table 2
  composed with T_R / T_L: the body of joint i has the frame F_(i-1) of the DH chain, its hinge
  turns about that frame's z axis (the DH z axis), and the next body sits at the constant part
  Tz(d_i) Tx(a_i) Rx(alpha_i) of D_i. The site ``r_hand`` / ``l_hand`` is the chain's end
  point F_3 origin, which for the right arm IS the pen tip (l1 includes the pen).
* `scene_xml(m)` -> ``scene.xml``: includes ``betty.xml`` and adds the floor, the table, the
  horizontal drawing board (betty.yaml `board`), the sheet (the drawing area, a textured plane
  the twin paints its ink into), light and an overview camera.

Every length and pose comes from betty.yaml: `body` (links, pen, stand, `body.head`),
`servo_models.*.case_size_m` (servo boxes), `camera` (the head camera's pose), `twin` (the
twin's physics numbers and, under `twin.scene`, floor, table, sheet, cameras and lights) and
`sitter`. What stays here is what is not geometry: colours, texture sizes, and the axes that
tie a texture's rows and columns to the sheet raster and the sitter's photo.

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
import xml.etree.ElementTree as ET

import numpy as np

from betty_description.model import ARMS
from betty_description.model import ModelError
from betty_description.model import RobotModel
from betty_description.model import _get
from betty_description.model import _num
from betty_description.model import _pos
from betty_description.model import _vec
from betty_description.model import default

ROBOT_FILE = 'betty.xml'
SCENE_FILE = 'scene.xml'

# Body names of each arm's three links, joint order (DH rows 1..3).
ARM_LINKS = ('shoulder', 'upper_arm', 'forearm')
HEAD_LINKS = {'head_pan': 'neck', 'head_tilt': 'head_tilt_link', 'head_swing': 'head',
              'mouth': 'jaw'}

SHEET_TEXTURE = 'sheet_texture'
SHEET_GEOM = 'sheet'
SITTER_BODY = 'sitter'
SITTER_TEXTURE = 'sitter_texture'
DRUM_PAD_PREFIX = 'pad_'

GRAVITY_M_S2 = 9.81
GENERATED = '<!-- Generated from betty.yaml by betty_description/mjcf.py: do not edit. -->'

# Plane axes: the sheet faces up with plane x = +x, plane y = -z (so texture row 0, the
# plane's +y edge, is the drawing area's first image row); the sitter's photo faces the
# robot (-x) with plane x = +z (image right) and plane y = +y (image up).
SHEET_XYAXES = (1, 0, 0, 0, 0, -1)
PHOTO_XYAXES = (0, 0, 1, 0, 1, 0)
FLOOR_GRID_M = 0.1          # a plane's third size: the spacing of its rendered grid lines
PLANE_GRID_M = 0.01
MIN_RISER_M = 1e-4          # a pad less than this above the table gets no riser
OFFSCREEN_MIN_PX = (1280, 960)

ROBOT_MATERIALS = {
    'torso': {'rgba': '0.55 0.57 0.62 1'},
    'bracket': {'rgba': '0.78 0.78 0.8 1', 'specular': '0.5'},
    'servo': {'rgba': '0.12 0.12 0.13 1'},
    'head': {'rgba': '0.25 0.45 0.75 1'},
    'eye': {'rgba': '0.95 0.95 0.95 1'},
    'pen': {'rgba': '0.1 0.2 0.8 1'},
    'nib': {'rgba': '0.05 0.05 0.05 1'},
}
SCENE_MATERIALS = {
    'floor': {'texture': 'floor_grid', 'texrepeat': '8 8', 'reflectance': '0.1'},
    'table': {'rgba': '0.55 0.4 0.28 1'},
    'board': {'rgba': '0.85 0.8 0.7 1'},
}
OBSTACLE_RGBA = '0.72 0.74 0.7 0.4'    # see-through: the arm behind it stays in view
_PAD_RGBA = ('0.75 0.15 0.15 1', '0.15 0.35 0.8 1', '0.85 0.7 0.1 1', '0.15 0.6 0.25 1')
_NO_CONTACT = {'contype': 0, 'conaffinity': 0}
_CONTACT = {'contype': 1, 'conaffinity': 1}


# -- the yaml sections only the MJCF reads --------------------------------------------------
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
                                              'sheet_px_per_mm', 'hand_site_radius_m')}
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


def _servo_boxes(m: RobotModel) -> dict:
    """{servo model: (3,) case size [m]} from `servo_models.<name>.case_size_m`."""
    models = _get(m.raw, 'servo_models', 'betty')
    return {name: _vec(_get(models, name, 'servo_models'), 'case_size_m',
                       f'servo_models.{name}') for name in m.servo_models}


def _body_shapes(m: RobotModel) -> dict:
    """The `body` entries of the MJCF's visual shapes (`body.head`, stand, nib) and the head
    camera's pose in frame head (`camera`), validated."""
    body = m.body
    out = {k: _pos(body, k, 'body') for k in ('pen_nib_length_m', 'pen_nib_radius_m',
                                              'stand_radius_m', 'stand_length_m')}
    head = _get(body, 'head', 'body')
    out.update({k: _pos(head, k, 'body.head') for k in (
        'neck_radius_m', 'neck_top_below_tilt_m', 'tilt_servo_below_tilt_m', 'eye_radius_m')})
    out.update({k: _vec(head, k, 'body.head') for k in (
        'box_center_m', 'box_size_m', 'eye_center_m', 'jaw_hinge_m', 'jaw_box_center_m',
        'jaw_box_size_m')})
    camera = _get(m.raw, 'camera', 'betty')
    out['camera_pos_m'] = _vec(camera, 'pos_in_head_m', 'camera')
    out['camera_xyaxes'] = _vec(camera, 'xyaxes_in_head', 'camera', n=6)
    return out


def _scene_numbers(m: RobotModel) -> dict:
    """The validated `twin.scene` section (floor, table, sheet, cameras, lights)."""
    node = _get(_get(m.raw, 'twin', 'betty'), 'scene', 'twin')
    p = 'twin.scene'
    out = {k: _pos(node, k, p) for k in (
        'floor_half_size_m', 'table_thickness_m', 'table_gap_m', 'table_margin_front_m',
        'table_margin_side_m', 'sheet_lift_m', 'sheet_camera_height_m', 'sheet_camera_margin',
        'drum_riser_radius_fraction')}
    out.update({k: _num(node, k, p) for k in (
        'floor_y_m', 'viewer_azimuth_rad', 'viewer_elevation_rad')})
    cam = _get(node, 'overview_camera', p)
    out['overview_camera'] = {'pos_m': _vec(cam, 'pos_m', f'{p}.overview_camera'),
                              'target_m': _vec(cam, 'target_m', f'{p}.overview_camera'),
                              'fovy_rad': _pos(cam, 'fovy_rad', f'{p}.overview_camera')}
    for light in ('key_light', 'fill_light'):
        lp = _get(node, light, p)
        out[light] = {k: _vec(lp, k, f'{p}.{light}') for k in ('pos_m', 'dir')}
    return out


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


# -- element building ---------------------------------------------------------------------
def _f(x) -> str:
    """A number as MJCF text: repr precision (round trip exact)."""
    x = float(x)
    if x == 0.0:
        return '0'
    return repr(x)


def _text(value) -> str:
    """An attribute value as MJCF text: strings as they are, integers as integers, floats
    by _f, vectors element by element."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return _f(value)
    return ' '.join(_text(v) for v in value)


def _el(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    """A child element; None attributes are left out, `class_` is written ``class``."""
    return ET.SubElement(parent, tag, {k.rstrip('_'): _text(v) for k, v in attrs.items()
                                       if v is not None})


def _document(root: ET.Element) -> str:
    ET.indent(root, space='  ')
    return f'{GENERATED}\n{ET.tostring(root, encoding="unicode")}\n'


def _visual(parent, name, material, mass=None, **shape) -> ET.Element:
    return _el(parent, 'geom', name=name, **shape, mass=mass, material=material,
               class_='visual')


def _collision(parent, name, **shape) -> ET.Element:
    return _el(parent, 'geom', name=name, **shape, class_='collision')


def _solid(parent, name, material, mass=None, **shape):
    """`name`_visual and `name`_collision of one shape."""
    _visual(parent, f'{name}_visual', material, mass, **shape)
    _collision(parent, f'{name}_collision', **shape)


def _hinge(parent, m: RobotModel, name: str, axis) -> ET.Element:
    """The hinge of joint `name` about `axis`, its range and its servo model's class."""
    jt = m.joint(name)
    return _el(parent, 'joint', name=name, axis=axis, range=(jt.min_rad, jt.max_rad),
               class_=jt.model.name)


def _half(size) -> np.ndarray:
    return 0.5 * np.asarray(size, dtype=float)


def _quat_rx(alpha_rad: float) -> tuple:
    return (math.cos(0.5 * alpha_rad), math.sin(0.5 * alpha_rad), 0.0, 0.0)


# -- the robot ------------------------------------------------------------------------------
def _defaults(root: ET.Element, m: RobotModel) -> None:
    """Default classes: visual, collision, pen, and one per servo model."""
    defaults = _el(root, 'default')
    _el(_el(defaults, 'default', class_='visual'), 'geom', **_NO_CONTACT, group=2, density=0)
    _el(_el(defaults, 'default', class_='collision'), 'geom', **_CONTACT, group=3, density=0,
        rgba='0.8 0.3 0.3 0.5')
    _el(_el(defaults, 'default', class_='pen'), 'geom', **_CONTACT, group=2, condim=3)
    for name, s in servo_class_numbers(m).items():
        servo = _el(defaults, 'default', class_=name)
        _el(servo, 'joint', damping=s['damping_nm_s_rad'], armature=s['armature_kgm2'],
            frictionloss=s['frictionloss_nm'])
        _el(servo, 'position', kp=s['kp_nm_rad'], kv=s['kv_nm_s_rad'],
            forcerange=(-s['forcerange_nm'], s['forcerange_nm']))


def _materials(asset: ET.Element, materials: dict) -> None:
    for name, attrs in materials.items():
        _el(asset, 'material', name=name, **attrs)


def _torso(world: ET.Element, m: RobotModel, twin: dict, shapes: dict) -> ET.Element:
    """The torso body: its box and the stand below it (a cylinder along -y)."""
    torso = _el(world, 'body', name='torso')
    center = np.array(m.body['torso_center_m'])
    half = _half(m.body['torso_size_m'])
    _solid(torso, 'torso', 'torso', twin['link_mass_kg']['torso'], type='box', pos=center,
           size=half)
    stand_half = 0.5 * shapes['stand_length_m']
    _visual(torso, 'stand_visual', 'servo', type='cylinder',
            pos=(center[0], center[1] - half[1] - stand_half, 0),
            quat=_quat_rx(0.5 * math.pi), size=(shapes['stand_radius_m'], stand_half))
    return torso


def _head(torso: ET.Element, m: RobotModel, twin: dict, shapes: dict, boxes: dict) -> None:
    """Pan (about y), tilt (about z, + = look up), swing (about x, roll), mouth (about z)."""
    h = m.body['head_height_m']
    model = {name: m.joint(name).model for name in HEAD_LINKS}
    neck = _el(torso, 'body', name='neck', pos=(0, 0, 0))
    _hinge(neck, m, 'head_pan', (0, 1, 0))
    _visual(neck, 'neck_visual', 'bracket', type='cylinder',
            fromto=(0, 0, 0, 0, h - shapes['neck_top_below_tilt_m'], 0),
            size=shapes['neck_radius_m'])
    _visual(neck, 'neck_tilt_servo', 'servo', model['head_tilt'].mass_kg, type='box',
            pos=(0, h - shapes['tilt_servo_below_tilt_m'], 0),
            size=_half(boxes[model['head_tilt'].name]))
    tilt = _el(neck, 'body', name='head_tilt_link', pos=(0, h, 0))
    _hinge(tilt, m, 'head_tilt', (0, 0, 1))
    _visual(tilt, 'head_swing_servo', 'servo', model['head_swing'].mass_kg, type='box',
            size=_half(boxes[model['head_swing'].name]))
    head = _el(tilt, 'body', name='head', pos=(0, 0, 0))
    _hinge(head, m, 'head_swing', (1, 0, 0))
    _visual(head, 'head_visual', 'head', twin['link_mass_kg']['head'], type='box',
            pos=shapes['box_center_m'], size=_half(shapes['box_size_m']))
    _collision(head, 'head_collision', type='box', pos=shapes['box_center_m'],
               size=_half(shapes['box_size_m']))
    eye = np.array(shapes['eye_center_m'])
    for name, side in (('eye_r', 1.0), ('eye_l', -1.0)):
        _visual(head, name, 'eye', type='sphere', pos=eye * (1.0, 1.0, side),
                size=shapes['eye_radius_m'])
    cam = m.camera
    _el(head, 'camera', name='head_camera', pos=shapes['camera_pos_m'],
        xyaxes=shapes['camera_xyaxes'], fovy=math.degrees(cam.fovy_rad),
        resolution=(cam.width_px, cam.height_px))
    jaw = _el(head, 'body', name='jaw', pos=shapes['jaw_hinge_m'])
    _hinge(jaw, m, 'mouth', (0, 0, 1))
    _visual(jaw, 'jaw_visual', 'servo', model['mouth'].mass_kg, type='box',
            pos=shapes['jaw_box_center_m'], size=_half(shapes['jaw_box_size_m']))


def _upper_arm(body: ET.Element, m: RobotModel, arm: str, twin: dict, boxes: dict) -> None:
    """Capsule from the shoulder to the elbow (a_2, 0, d_2), the elbow servo at its end."""
    row = m.dh[arm][1]
    end = (row.a_m, 0.0, row.d_m)
    name = f'{arm[0]}_{ARM_LINKS[1]}'
    _solid(body, name, 'bracket', twin['link_mass_kg']['upper_arm'], type='capsule',
           fromto=(0, 0, 0, *end), size=m.body['upper_arm_radius_m'])
    elbow_servo = m.joint(m.dh[arm][2].joint).model
    _visual(body, f'{name}_elbow_servo', 'servo', elbow_servo.mass_kg, type='box', pos=end,
            size=_half(boxes[elbow_servo.name]))


def _forearm(body: ET.Element, m: RobotModel, arm: str, twin: dict, shapes: dict) -> None:
    """Capsule from the elbow towards the DH end point (a_3, 0, d_3), the pen on the right
    arm, and the hand site at the end point."""
    row = m.dh[arm][2]
    end = np.array([row.a_m, 0.0, row.d_m])
    length = float(np.linalg.norm(end))
    radius = m.body['forearm_radius_m']
    pen_len, pen_r = m.body['pen_length_m'], m.body['pen_radius_m']
    if not 0 < pen_len + pen_r < length:
        raise ModelError(f'body.pen_length_m: {pen_len} does not fit the last link '
                         f'of length {length} (a_3 + pen radius)')
    unit = end / length
    pen_start = unit * (length - pen_len)
    forearm_end = pen_start if arm == 'right' else end - unit * radius  # no pen on the left
    _solid(body, f'{arm[0]}_{ARM_LINKS[2]}', 'bracket', twin['link_mass_kg']['forearm'],
           type='capsule', fromto=(0, 0, 0, *forearm_end), size=radius)
    if arm == 'right':
        _pen(body, end, unit, pen_start, m, twin, shapes)
    _el(body, 'site', name=f'{arm[0]}_hand', pos=end, size=twin['hand_site_radius_m'],
        rgba='1 0.2 0.2 1', group=5)


def _pen(body, end, unit, start, m: RobotModel, twin: dict, shapes: dict) -> None:
    """The pen: a shaft (pen_radius_m) and a nib; its collision tip is a small sphere whose
    surface reaches exactly the DH end point `end`, so the point that touches the sheet is
    the tip whatever the pen's tilt (within the radius)."""
    tip_r = twin['pen_tip_radius_m']
    pen_r = m.body['pen_radius_m']
    shaft_to = end - unit * (pen_r + shapes['pen_nib_length_m'])
    shaft = {'type': 'capsule', 'fromto': (*start, *shaft_to), 'size': pen_r}
    _visual(body, 'pen_shaft_visual', 'pen', **shaft)
    _collision(body, 'pen_shaft', **shaft)
    _visual(body, 'pen_nib_visual', 'nib', type='cylinder',
            fromto=(*shaft_to, *(end - unit * tip_r)), size=shapes['pen_nib_radius_m'])
    # priority 1: a contact takes the pen's friction; without it MuJoCo takes the larger of
    # the two geoms' (the board's default 1.0, five times pen_friction)
    _el(body, 'geom', name='pen', type='sphere', pos=end - unit * tip_r, size=tip_r,
        mass=twin['link_mass_kg']['pen'], friction=(twin['pen_friction'], 0.005, 0.0001),
        priority=1, material='nib', class_='pen')


def _arm(torso: ET.Element, m: RobotModel, arm: str, twin: dict, shapes: dict,
         boxes: dict) -> None:
    """Nested bodies of one arm, DH-composed: body i at the constant part of D_(i-1)."""
    rows = m.dh[arm]
    parent = torso
    for i, row in enumerate(rows):
        if i == 0:
            pos, quat = m.shoulder_offset_m(arm), (1.0, 0.0, 0.0, 0.0)
        else:
            pos, quat = (rows[i - 1].a_m, 0.0, rows[i - 1].d_m), _quat_rx(rows[i - 1].alpha_rad)
        name = f'{arm[0]}_{ARM_LINKS[i]}'
        parent = _el(parent, 'body', name=name, pos=pos, quat=quat)
        _hinge(parent, m, row.joint, (0, 0, 1))
        if i == 0:
            # Zero-length link: the shoulder bracket carrying the shoulder-lateral servo.
            servo = m.joint(rows[1].joint).model
            _visual(parent, f'{name}_servo', 'servo',
                    twin['link_mass_kg']['shoulder_bracket'] + servo.mass_kg, type='box',
                    size=_half(boxes[servo.name]))
        elif i == 1:
            _upper_arm(parent, m, arm, twin, boxes)
        else:
            _forearm(parent, m, arm, twin, shapes)


def _check_joint_order(m: RobotModel) -> None:
    order = m.joint_names
    if order[:4] != list(HEAD_LINKS) or order[4:7] != m.arm_joint_names('right') \
            or order[7:] != m.arm_joint_names('left'):
        raise ModelError(f'joints: the generator expects head (pan, tilt, swing, mouth), right '
                         f'arm, left arm in servo-ID order; got {order}')


def _robot_root(m: RobotModel) -> ET.Element:
    twin = _twin(m)
    _check_joint_order(m)
    shapes = _body_shapes(m)
    boxes = _servo_boxes(m)
    root = ET.Element('mujoco', model='betty')
    _el(root, 'compiler', angle='radian', autolimits='true')
    _el(root, 'option', timestep=twin['timestep_s'], gravity=(0, -GRAVITY_M_S2, 0),
        integrator='implicitfast')
    _defaults(root, m)
    _materials(_el(root, 'asset'), ROBOT_MATERIALS)
    torso = _torso(_el(root, 'worldbody'), m, twin, shapes)
    _head(torso, m, twin, shapes, boxes)
    for arm in ARMS:
        _arm(torso, m, arm, twin, shapes, boxes)
    actuator = _el(root, 'actuator')
    sensor = _el(root, 'sensor')
    for jt in m.joints:
        _el(actuator, 'position', name=jt.name, joint=jt.name, ctrlrange=(jt.min_rad, jt.max_rad),
            class_=jt.model.name)
        _el(sensor, 'actuatorfrc', name=f'{jt.name}_force', actuator=jt.name)
    home = m.pose('home')
    _el(_el(root, 'keyframe'), 'key', name='home', qpos=home, ctrl=home)
    return root


def robot_xml(m: RobotModel | None = None) -> str:
    """The robot MJCF (``betty.xml``) generated from the robot table `m` (default: packaged)."""
    return _document(_robot_root(m or default()))


# -- the scene ------------------------------------------------------------------------------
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


def _look_at(pos, target) -> dict:
    """pos and xyaxes attributes of a camera at `pos` looking at `target`, y up."""
    pos = np.asarray(pos, float)
    back = pos - np.asarray(target, float)
    back /= np.linalg.norm(back)                      # camera z (it looks along -z)
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    return {'pos': pos, 'xyaxes': np.round(np.r_[right, up], 6)}


def sitter_numbers(m: RobotModel | None = None) -> dict:
    """The validated `sitter` section of betty.yaml (center_m (3,), photo_size_m (2,),
    texture_px, path amplitude_m (3,) and period_s (3,), the board behind the photo:
    board_gap_m, board_thickness_m, board_margin_m)."""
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
    out.update({k: _pos(node, k, 'sitter')
                for k in ('board_gap_m', 'board_thickness_m', 'board_margin_m')})
    return out


def _sitter(asset: ET.Element, world: ET.Element, m: RobotModel) -> None:
    """The sitter: a mocap body holding a photo plane that faces the robot (-x) on a thin
    board. Texture row 0 is the photo's top (+y), column 0 its left as the head camera sees
    it (-z); the twin paints the photo in."""
    s = sitter_numbers(m)
    w, h = _half(s['photo_size_m'])
    px = s['texture_px']
    _el(asset, 'texture', name=SITTER_TEXTURE, type='2d', builtin='flat', width=px, height=px,
        rgb1='0.5 0.5 0.5', rgb2='0.5 0.5 0.5')
    _el(asset, 'material', name='sitter_photo', texture=SITTER_TEXTURE, texrepeat='1 1',
        texuniform='false', emission='0.5', specular='0')
    _el(asset, 'material', name='sitter_board', rgba='0.3 0.3 0.32 1')
    body = _el(world, 'body', name=SITTER_BODY, mocap='true', pos=s['center_m'])
    _el(body, 'geom', name='sitter_photo', type='plane', xyaxes=PHOTO_XYAXES,
        size=(w, h, PLANE_GRID_M), material='sitter_photo', **_NO_CONTACT, group=2)
    margin, thickness = s['board_margin_m'], s['board_thickness_m']
    _el(body, 'geom', name='sitter_board', type='box',
        pos=(s['board_gap_m'] + 0.5 * thickness, 0, 0),
        size=(0.5 * thickness, h + margin, w + margin), material='sitter_board',
        **_NO_CONTACT, group=2)


def drum_pad_geom(pad_name: str) -> str:
    """Name of the contact geom of a drum pad in the drum scene."""
    return DRUM_PAD_PREFIX + pad_name


def _drums(asset: ET.Element, world: ET.Element, m: RobotModel, table_top_y: float,
           riser_radius_fraction: float) -> None:
    """The drum kit (betty.yaml `drum_kit`): each pad a flat contact cylinder, face up, its
    top at top_y_m, on a visual riser from the table."""
    kit = m.drum_kit()
    for i, pad in enumerate(kit.pads):
        _el(asset, 'material', name=f'pad_{pad.name}', rgba=_PAD_RGBA[i % len(_PAD_RGBA)])
    for pad in kit.pads:
        x, z = pad.center_xz_m
        half = 0.5 * pad.thickness_m
        _el(world, 'geom', name=drum_pad_geom(pad.name), type='cylinder',
            pos=(x, pad.top_y_m - half, z), zaxis='0 1 0', size=(pad.radius_m, half),
            material=f'pad_{pad.name}', **_CONTACT)
        riser = 0.5 * (pad.top_y_m - pad.thickness_m - table_top_y)
        if riser > MIN_RISER_M:
            _el(world, 'geom', name=f'{pad.name}_riser', type='cylinder',
                pos=(x, table_top_y + riser, z), zaxis='0 1 0',
                size=(riser_radius_fraction * pad.radius_m, riser), material='servo',
                **_NO_CONTACT, group=2)


def _obstacles(asset: ET.Element, world: ET.Element, m: RobotModel) -> None:
    """The obstacle boxes of the model's scene (betty_description.scenes): each a static
    body of its name holding one contact box of the same name."""
    _el(asset, 'material', name='obstacle', rgba=OBSTACLE_RGBA)
    for o in m.obstacles:
        body = _el(world, 'body', name=o.name, pos=o.center_m)
        _el(body, 'geom', name=o.name, type='box', size=_half(o.size_m), material='obstacle',
            **_CONTACT)


def _table(m: RobotModel, scene: dict) -> tuple:
    """(center (3,), half size (3,)) of the table: under the board, from just in front of
    the torso, wide enough for both arms."""
    bc, bs = np.array(m.board.center_m), _half(m.board.size_m)
    table_top = bc[1] - bs[1]
    torso_front = m.body['torso_center_m'][0] + 0.5 * m.body['torso_size_m'][0]
    x0 = torso_front + scene['table_gap_m']
    x1 = max(bc[0] + bs[0], torso_front) + scene['table_margin_front_m']
    half_z = max(abs(bc[2]) + bs[2], m.t1_m) + scene['table_margin_side_m']
    half = np.array([0.5 * (x1 - x0), 0.5 * scene['table_thickness_m'], half_z])
    return np.array([0.5 * (x0 + x1), table_top - half[1], 0.0]), half


def _scene_visual(root: ET.Element, m: RobotModel, scene: dict) -> None:
    visual = _el(root, 'visual')
    _el(visual, 'global', offwidth=max(OFFSCREEN_MIN_PX[0], m.camera.width_px),
        offheight=max(OFFSCREEN_MIN_PX[1], m.camera.height_px),
        azimuth=math.degrees(scene['viewer_azimuth_rad']),
        elevation=math.degrees(scene['viewer_elevation_rad']))
    _el(visual, 'quality', shadowsize=2048)
    _el(visual, 'headlight', ambient='0.35 0.35 0.35', diffuse='0.5 0.5 0.5',
        specular='0.1 0.1 0.1')


def _scene_assets(asset: ET.Element, m: RobotModel) -> None:
    _el(asset, 'texture', name='sky', type='skybox', builtin='flat', rgb1='0.58 0.65 0.75',
        rgb2='0.58 0.65 0.75', width=256, height=256)
    _el(asset, 'texture', name='floor_grid', type='2d', builtin='checker', width=256,
        height=256, rgb1='0.32 0.34 0.38', rgb2='0.28 0.30 0.34')
    _materials(asset, SCENE_MATERIALS)
    w_px, h_px = sheet_size_px(m)
    _el(asset, 'texture', name=SHEET_TEXTURE, type='2d', builtin='flat', width=w_px,
        height=h_px, rgb1='1 1 1', rgb2='1 1 1')
    _el(asset, 'material', name='sheet', texture=SHEET_TEXTURE, texrepeat='1 1',
        texuniform='false', emission='0.3')


def _scene_world(world: ET.Element, m: RobotModel, scene: dict) -> None:
    """Lights, floor, table, board, sheet and the cameras overview and sheet_top."""
    for name, diffuse, shadow in (('key', '0.7 0.7 0.7', 'true'),
                                  ('fill', '0.3 0.3 0.3', 'false')):
        light = scene[f'{name}_light']
        _el(world, 'light', name=name, pos=light['pos_m'], dir=light['dir'], diffuse=diffuse,
            castshadow=shadow)
    _el(world, 'geom', name='floor', type='plane', pos=(0, scene['floor_y_m'], 0),
        zaxis='0 1 0', size=(scene['floor_half_size_m'],) * 2 + (FLOOR_GRID_M,),
        material='floor', **_CONTACT)
    table_center, table_half = _table(m, scene)
    _el(world, 'geom', name='table', type='box', pos=table_center, size=table_half,
        material='table', **_CONTACT)
    _el(world, 'geom', name='board', type='box', pos=m.board.center_m,
        size=_half(m.board.size_m), material='board', **_CONTACT)
    # The sheet: a visual plane over the drawing area, just above the board top, facing up.
    # MuJoCo maps texture row 0 to the plane's +y edge, i.e. the -z side: the raster's row 0
    # (v = 0, the drawing area's first image row) lands on the first row of the drawing
    # area, column 0 on its near (-x) edge (tested in betty_sim/test/test_render.py through
    # the sheet_top camera).
    x0, x1, z0, z1 = drawing_area_torso_m(m)
    top = m.board.top_y_m
    sheet_center = (0.5 * (x0 + x1), top + scene['sheet_lift_m'], 0.5 * (z0 + z1))
    _el(world, 'geom', name=SHEET_GEOM, type='plane', pos=sheet_center, xyaxes=SHEET_XYAXES,
        size=(0.5 * (x1 - x0), 0.5 * (z1 - z0), PLANE_GRID_M), material='sheet',
        **_NO_CONTACT, group=2)
    overview = scene['overview_camera']
    _el(world, 'camera', name='overview', **_look_at(overview['pos_m'], overview['target_m']),
        fovy=math.degrees(overview['fovy_rad']))
    # Straight down onto the sheet; image right = +x (u), image down = +z (v): the view
    # has the orientation of the sheet raster and of the edge image.
    height = scene['sheet_camera_height_m']
    half_view = scene['sheet_camera_margin'] * 0.5 * (z1 - z0)
    _el(world, 'camera', name='sheet_top', pos=(sheet_center[0], top + height, sheet_center[2]),
        xyaxes=SHEET_XYAXES, fovy=math.degrees(2 * math.atan(half_view / height)))


def scene_xml(m: RobotModel | None = None, robot_file: str = ROBOT_FILE,
              sitter: bool = False, drums: bool = False) -> str:
    """The scene MJCF (``scene.xml``): includes `robot_file` and adds board, sheet, table,
    floor, light and an overview camera; with `sitter`, also the sitter's photo board
    (betty.yaml `sitter`); with `drums`, also the drum pads (betty.yaml `drum_kit`); and the
    obstacle boxes of `m`'s scene (`m.obstacles`, scenes.with_scene)."""
    m = m or default()
    scene = _scene_numbers(m)
    root = ET.Element('mujoco', model='betty_scene')
    _el(root, 'include', file=robot_file)
    _scene_visual(root, m, scene)
    asset = _el(root, 'asset')
    _scene_assets(asset, m)
    world = _el(root, 'worldbody')
    _scene_world(world, m, scene)
    if sitter:
        _sitter(asset, world, m)
    if drums:
        table_top = m.board.center_m[1] - 0.5 * m.board.size_m[1]
        _drums(asset, world, m, table_top, scene['drum_riser_radius_fraction'])
    if m.obstacles:
        _obstacles(asset, world, m)
    return _document(root)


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
