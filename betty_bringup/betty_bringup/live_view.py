"""The live view's pure core: what the graph says, as the Foxglove app shows it. No rclpy.

live_view_node (the thin ROS adapter) feeds it message contents and logs what it returns on
the Foxglove WebSocket server (foxglove-sdk). The pieces:
- `UrdfTree`: the joints of /robot_description; `transforms(positions)` is every joint's
  parent -> child transform at the given joint angles, as robot_state_publisher computes
  /tf (origin, then the rotation about the axis; fixed joints at their origin);
- `frame_transforms`, `raw_image`, `scene_update`, `log_message`: the Foxglove messages
  (foxglove.FrameTransforms, RawImage, SceneUpdate, Log) built from plain numbers;
- `path_lines`: /betty/drawing_path (frame torso) as pen-down and pen-up line segments,
  the pen state read from the height as drawing_path does; `board_entity`: the drawing
  board and the drawing area of betty.yaml;
- `diagnostic_log`: a DiagnosticStatus as a log line with its level.
Every stamp is the wall time the node received the message [ns]: the twin's clock runs
faster than the wall clock, and the live view shows the graph as it is now.
"""
from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

from foxglove.messages import Color
from foxglove.messages import CubePrimitive
from foxglove.messages import FrameTransform
from foxglove.messages import FrameTransforms
from foxglove.messages import LinePrimitive
from foxglove.messages import LinePrimitiveLineType
from foxglove.messages import Log
from foxglove.messages import LogLevel
from foxglove.messages import Point3
from foxglove.messages import Pose
from foxglove.messages import Quaternion
from foxglove.messages import RawImage
from foxglove.messages import SceneEntity
from foxglove.messages import SceneUpdate
from foxglove.messages import Timestamp
from foxglove.messages import Vector3
import numpy as np

ROOT_FRAME = 'torso'
DIAGNOSTIC_LEVELS = {0: 'Info', 1: 'Warning', 2: 'Error', 3: 'Warning'}   # OK WARN ERROR STALE
PEN_DOWN_RGBA = (0.05, 0.05, 0.05, 1.0)
PEN_UP_RGBA = (0.2, 0.5, 1.0, 0.35)
BOARD_RGBA = (0.93, 0.9, 0.82, 1.0)
AREA_RGBA = (0.9, 0.3, 0.1, 1.0)


class UrdfError(ValueError):
    """A robot description this view cannot read."""


@dataclasses.dataclass(frozen=True)
class Joint:
    name: str
    kind: str                   # 'revolute', 'continuous', 'prismatic' or 'fixed'
    parent: str
    child: str
    origin: np.ndarray          # (4, 4) T_parent_jointframe
    axis: np.ndarray            # (3,) unit axis in the joint frame


def _rpy_matrix(roll, pitch, yaw) -> np.ndarray:
    """URDF rpy [rad] -> (3, 3): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_angle(axis, angle_rad) -> np.ndarray:
    """(3,) unit axis, angle [rad] -> (3, 3) rotation (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


def quaternion_xyzw(rotation) -> np.ndarray:
    """(3, 3) rotation -> (4,) unit quaternion (x, y, z, w), w >= 0."""
    m = np.asarray(rotation, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def _floats(text, n, what) -> list:
    values = [float(v) for v in (text or ' '.join(['0'] * n)).split()]
    if len(values) != n:
        raise UrdfError(f'{what}: expected {n} numbers, got {text!r}')
    return values


class UrdfTree:
    """The kinematic tree of a URDF text (the links' names and the joints between them)."""

    def __init__(self, urdf_text: str):
        try:
            robot = ET.fromstring(urdf_text)
        except ET.ParseError as exc:
            raise UrdfError(f'/robot_description is not XML: {exc}') from exc
        if robot.tag != 'robot':
            raise UrdfError(f'/robot_description: the root element is <{robot.tag}>, not '
                            '<robot>')
        joints = []
        for el in robot.findall('joint'):
            name, kind = el.get('name'), el.get('type')
            parent, child = el.find('parent'), el.find('child')
            if parent is None or child is None:
                raise UrdfError(f'joint {name}: no <parent> or <child>')
            origin = el.find('origin')
            xyz = _floats(origin.get('xyz') if origin is not None else None, 3, f'{name} xyz')
            rpy = _floats(origin.get('rpy') if origin is not None else None, 3, f'{name} rpy')
            axis_el = el.find('axis')
            axis = np.array(_floats(axis_el.get('xyz') if axis_el is not None else '1 0 0', 3,
                                    f'{name} axis'))
            if kind != 'fixed' and np.linalg.norm(axis) == 0:
                raise UrdfError(f'joint {name}: zero axis')
            t = np.eye(4)
            t[:3, :3] = _rpy_matrix(*rpy)
            t[:3, 3] = xyz
            joints.append(Joint(name, kind, parent.get('link'), child.get('link'), t,
                                axis / (np.linalg.norm(axis) or 1.0)))
        self.joints = joints
        self.links = [el.get('name') for el in robot.findall('link')]
        children = {j.child for j in joints}
        roots = [link for link in self.links if link not in children]
        self.root = roots[0] if roots else ROOT_FRAME
        self.movable = [j.name for j in joints if j.kind != 'fixed']

    def joint_transform(self, joint: Joint, position: float) -> np.ndarray:
        """(4, 4) T_parent_child of `joint` at `position` [rad or m]."""
        motion = np.eye(4)
        if joint.kind in ('revolute', 'continuous'):
            motion[:3, :3] = _axis_angle(joint.axis, position)
        elif joint.kind == 'prismatic':
            motion[:3, 3] = joint.axis * position
        return joint.origin @ motion

    def transforms(self, positions: dict) -> list:
        """{joint name: position} -> [(parent, child, (3,) translation [m], (4,) xyzw)] of every
        joint; a joint missing from `positions` stands at 0."""
        out = []
        for joint in self.joints:
            t = self.joint_transform(joint, float(positions.get(joint.name, 0.0)))
            out.append((joint.parent, joint.child, t[:3, 3].copy(), quaternion_xyzw(t[:3, :3])))
        return out

    def link_pose(self, link: str, positions: dict) -> np.ndarray:
        """(4, 4) T_root_link at the given joint positions."""
        by_child = {j.child: j for j in self.joints}
        t = np.eye(4)
        while link in by_child:
            joint = by_child[link]
            t = self.joint_transform(joint, float(positions.get(joint.name, 0.0))) @ t
            link = joint.parent
        if link != self.root:
            raise UrdfError(f'link {link} is not in the tree of {self.root}')
        return t


def pen_down_mask(points_m, board_top_y_m: float, pen_lift_m: float) -> np.ndarray:
    """(N, 3) poses, frame torso -> (N,) True where the pen is down (drawing_path's rule: a
    pose higher than board top + pen_lift_m / 2 is pen-up)."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    return pts[:, 1] <= board_top_y_m + 0.5 * pen_lift_m


def path_lines(points_m, board_top_y_m: float, pen_lift_m: float) -> tuple:
    """(N, 3) poses -> ((K, 2, 3) pen-down segments, (L, 2, 3) pen-up segments) [m]."""
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if len(pts) < 2:
        return np.empty((0, 2, 3)), np.empty((0, 2, 3))
    down = pen_down_mask(pts, board_top_y_m, pen_lift_m)
    segments = np.stack([pts[:-1], pts[1:]], axis=1)
    drawn = down[:-1] & down[1:]
    return segments[drawn], segments[~drawn]


def diagnostic_log(level: int, name: str, message: str, values) -> tuple:
    """A DiagnosticStatus -> (Foxglove log level name, name, text): the message, then the
    key=value pairs."""
    pairs = ', '.join(f'{k}={v}' for k, v in values)
    text = f'{message} ({pairs})' if pairs and message else (message or pairs)
    return DIAGNOSTIC_LEVELS.get(int(level), 'Unknown'), name, text


# -- the Foxglove messages -------------------------------------------------------------------

def _stamp(stamp_ns: int):
    return Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))


def _vector(v):
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _color(rgba):
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def frame_transforms(transforms, stamp_ns: int):
    """UrdfTree.transforms(...) -> foxglove.FrameTransforms."""
    stamp = _stamp(stamp_ns)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                       translation=_vector(t),
                       rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                           w=float(q[3])))
        for parent, child, t, q in transforms])


def raw_image(width: int, height: int, encoding: str, step: int, data: bytes, stamp_ns: int,
              frame_id: str = ''):
    """A sensor_msgs/Image's fields -> foxglove.RawImage (mono8, rgb8, bgr8, ... as they are)."""
    return RawImage(timestamp=_stamp(stamp_ns), frame_id=frame_id, width=int(width),
                    height=int(height), encoding=encoding, step=int(step), data=bytes(data))


def _line_list(segments, rgba, thickness_px: float):
    points = [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
              for p in np.asarray(segments).reshape(-1, 3)]
    return LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=thickness_px,
                         scale_invariant=True, points=points, color=_color(rgba))


def path_entity(points_m, board_top_y_m: float, pen_lift_m: float, stamp_ns: int,
                frame_id: str = ROOT_FRAME):
    """/betty/drawing_path poses -> a SceneEntity 'plan': pen-down lines dark, pen-up blue."""
    down, up = path_lines(points_m, board_top_y_m, pen_lift_m)
    lines = [_line_list(s, c, w) for s, c, w in ((down, PEN_DOWN_RGBA, 2.0),
                                                 (up, PEN_UP_RGBA, 1.0)) if len(s)]
    return SceneEntity(timestamp=_stamp(stamp_ns), frame_id=frame_id, id='plan', lines=lines)


def board_entity(center_m, size_m, area_corners_m, stamp_ns: int, frame_id: str = ROOT_FRAME):
    """The drawing board (a box, frame torso) and the drawing area's outline on its top."""
    corners = np.asarray(area_corners_m, dtype=float).reshape(-1, 3) + [0.0, 0.0005, 0.0]
    outline = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
    cube = CubePrimitive(pose=Pose(position=_vector(center_m),
                                   orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                         size=_vector(size_m), color=_color(BOARD_RGBA))
    return SceneEntity(timestamp=_stamp(stamp_ns), frame_id=frame_id, id='board',
                       cubes=[cube], lines=[_line_list(outline, AREA_RGBA, 2.0)])


def scene_update(entities):
    return SceneUpdate(entities=list(entities))


def log_message(level_name: str, name: str, text: str, stamp_ns: int):
    """diagnostic_log(...) -> foxglove.Log."""
    return Log(timestamp=_stamp(stamp_ns), level=getattr(LogLevel, level_name), message=text,
               name=name)
