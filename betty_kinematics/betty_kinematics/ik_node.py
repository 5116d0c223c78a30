"""ik_node: drawing path -> timed joint trajectory of the right arm.

Subscribes /betty/drawing_path (nav_msgs/Path, frame torso, reliable) and /joint_states
(the start pose); publishes /betty/joint_trajectory (trajectory_msgs/JointTrajectory,
reliable: the right-arm joints of betty.yaml, positions and velocities, header stamp 0 =
start on receipt) and /diagnostics. A path with any pose that cannot be drawn is rejected
whole: an error log line and an ERROR DiagnosticStatus naming the first bad pose (index,
coordinates, reason); nothing is published for it. A path with the same (non-zero) header
stamp, frame and length as the one before is a copy of it and is ignored.
Thin ROS adapter: the maths is betty_kinematics.trajectory.
"""
import dataclasses
import math

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from betty_description import default
from betty_kinematics import safety
from betty_kinematics import trajectory
from betty_ros import cdr
from betty_ros import diagnostics
from betty_ros import messages
from betty_ros import node_main
from betty_ros import parameters

ARM = 'right'
STATUS_NAME = 'ik_node: drawing path'
HARDWARE_ID = 'betty_right_arm'
# parameter -> (description, lower bound (exclusive), upper bound (inclusive))
PARAMETERS = {
    'pen_speed_m_s': ('pen-tip speed cap on the sheet [m/s]', 0.0, 0.5),
    'travel_speed_m_s': ('pen-tip speed cap off the sheet [m/s]', 0.0, 2.0),
    'speed_fraction': ("fraction of each servo's no-load speed to use", 0.0, 1.0),
    'accel_m_s2': ('pen-tip acceleration on the sheet, along and across the path [m/s^2]',
                   0.0, 20.0),
    'travel_accel_m_s2': ('pen-tip acceleration off the sheet [m/s^2]', 0.0, 20.0),
    'max_step_m': ('sample spacing on the sheet [m]', 0.0, 0.01),
    'travel_step_m': ('sample spacing off the sheet [m]', 0.0, 0.05),
    'junction_deviation_m': ('corner rounding allowed by the corner-speed rule [m]', 0.0, 0.01),
    'max_joint_step_rad': ('largest joint step between samples [rad]', 0.0, 1.0),
    'joint_accel_rad_s2': ('joint acceleration limit of the path and of the move from the '
                           'start pose to home [rad/s^2]', 0.0, 100.0),
    'travel_blend_m': ('pen-up corners are cut by a blend from this far on each side [m]',
                       0.0, 0.02),
}


# bounds on what one path may ask for: beyond them the path is refused at once (ERROR), so a
# huge or endless input cannot block the node or make a trajectory of hours
LIMITS = {
    'max_poses': (20000, 'most poses in one path', 1, 1_000_000),
    'max_duration_s': (600.0, 'longest trajectory [s]', 1.0, 36000.0),
    'clearance_m': (safety.DEFAULT_CLEARANCE_M, 'least gap of the arm from the board and '
                    'the torso on every trajectory sample [m]', 0.0, 0.05),
}


def check_parameter(name, value):
    """None if `value` is fine for parameter `name`, else the reason (no side effects)."""
    if name in LIMITS:
        _, _, lo, hi = LIMITS[name]
        kind = int if name == 'max_poses' else float
        if isinstance(value, bool) or not isinstance(value, kind) \
                or not math.isfinite(value) or not (lo <= value <= hi):
            return f'{name} must be a number in [{lo}, {hi}], got {value!r}'
        return None
    if name == 'start_from_joint_states':
        return None if isinstance(value, bool) else f'{name} must be a bool, got {value!r}'
    if name not in PARAMETERS:
        return None
    _, lo, hi = PARAMETERS[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or not (lo < value <= hi):
        return f'{name} must be a number in ({lo}, {hi}], got {value!r}'
    return None


class IkNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('ik_node', **node_kwargs)
        defaults = trajectory.TimingParams()
        for name, (text, _, _) in PARAMETERS.items():
            self.declare_parameter(name, float(getattr(defaults, name)),
                                   ParameterDescriptor(description=text))
        self.declare_parameter('start_from_joint_states', True, ParameterDescriptor(
            description='start from the last /joint_states pose (else from pose home)'))
        for name, (default_value, text, _, _) in LIMITS.items():
            self.declare_parameter(name, default_value, ParameterDescriptor(description=text))
        for name in list(PARAMETERS) + list(LIMITS) + ['start_from_joint_states']:
            error = check_parameter(name, self.get_parameter(name).value)
            if error:
                raise ValueError(error)
        self.add_on_set_parameters_callback(parameters.parameter_guard(check_parameter))

        self.model = default()
        self.joint_names = self.model.arm_joint_names(ARM)
        self._q_now = None
        self._last_path_key = None
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.traj_pub = self.create_publisher(JointTrajectory, '/betty/joint_trajectory',
                                              reliable)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # raw: a path's size is checked before it is turned into Python objects
        self.create_subscription(Path, '/betty/drawing_path', self._on_raw_path, reliable,
                                 raw=True)
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 10)
        self.get_logger().info(f'ready: /betty/drawing_path -> /betty/joint_trajectory '
                               f'({", ".join(self.joint_names)})')

    # -- parameters ------------------------------------------------------------------------
    def timing_params(self) -> trajectory.TimingParams:
        return trajectory.TimingParams(**{
            f.name: float(self.get_parameter(f.name).value)
            for f in dataclasses.fields(trajectory.TimingParams)})

    # -- callbacks ---------------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState):
        q = messages.joint_positions(msg, self.joint_names)
        if q is not None:
            self._q_now = q

    def _on_raw_path(self, raw: bytes):
        count = messages.path_pose_count(raw)
        limit = self.get_parameter('max_poses').value
        if count is not None and count > limit:
            self._reject(-1, (math.nan,) * 3, 'TOO_MANY_POSES',
                         f'{count} poses, more than max_poses {limit}: split the drawing or '
                         'raise max_poses')
            return
        # the poses straight from the bytes (rclpy would make ~10 Python objects of each);
        # bytes that reader does not follow go to rclpy, which names the fault
        decoded = cdr.path_from_cdr(raw)
        if decoded is None:
            try:
                msg = deserialize_message(raw, Path)
            except Exception as exc:    # noqa: BLE001 - any bad bytes: an ERROR, not a crash
                self._reject(-1, (math.nan,) * 3, 'MALFORMED', f'not a nav_msgs/Path: {exc}')
                return
            decoded = ((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.header.frame_id,
                       np.array([[ps.pose.position.x, ps.pose.position.y, ps.pose.position.z]
                                 for ps in msg.poses], dtype=float).reshape(-1, 3))
        self._on_path(*decoded)

    def _on_path(self, stamp, frame_id: str, points):
        """A path's header stamp (sec, nanosec), frame and (N, 3) poses [m]."""
        key = (tuple(stamp), frame_id, len(points))
        if tuple(stamp) != (0, 0) and key == self._last_path_key:
            # a copy of the path just planned (a sender that asks again when it saw no
            # trajectory): planning it twice would draw it twice
            self.get_logger().info('path with the stamp of the last one: already planned, '
                                   'ignored')
            return
        self._last_path_key = key
        if frame_id not in ('', 'torso'):
            self._reject(-1, (math.nan,) * 3, 'WRONG_FRAME',
                         f"path frame {frame_id!r}, expected 'torso'")
            return
        limit = self.get_parameter('max_poses').value
        if len(points) > limit:
            self._reject(-1, (math.nan,) * 3, 'TOO_MANY_POSES',
                         f'{len(points)} poses, more than max_poses {limit}: split the '
                         'drawing or raise max_poses')
            return
        if self._too_long(points):
            return
        refused = safety.off_area(points, self.model)
        if refused is not None:
            index, reason, text = refused
            self._reject(index, points[index], reason, text)
            return
        q_start = self._q_now if self.get_parameter('start_from_joint_states').value else None
        try:
            traj = trajectory.plan(points, q_start=q_start, params=self.timing_params(),
                                   arm=ARM, model=self.model)
        except trajectory.PlanError as err:
            self._reject(err.index, err.point_m, err.reason, str(err))
            return
        refused = safety.collision(traj.q_rad, self.model,
                                   self.get_parameter('clearance_m').value)
        if refused is not None:                   # nothing moves into the body or the board
            sample, reason, text = refused
            self._reject(sample, traj.p_m[sample], reason, text)
            return
        cap_s = self.get_parameter('max_duration_s').value
        if traj.duration_s > cap_s:
            self._reject(-1, (math.nan,) * 3, 'TOO_LONG',
                         f'the trajectory would take {traj.duration_s:.0f} s, more than '
                         f'max_duration_s {cap_s:g}: nothing sent')
            return
        self.traj_pub.publish(self._to_msg(traj))
        self._q_now = traj.q_rad[-1].copy()
        self.get_logger().info(
            f'path of {len(points)} poses -> trajectory of {len(traj)} points, '
            f'{traj.duration_s:.1f} s (pen down {traj.pen_down_length_m:.3f} m, '
            f'pen up {traj.pen_up_length_m:.3f} m)')
        self._diagnose(DiagnosticStatus.OK, f'trajectory of {len(traj)} points published', {
            'poses': len(points), 'points': len(traj), 'duration_s': f'{traj.duration_s:.3f}',
            'pen_down_length_m': f'{traj.pen_down_length_m:.4f}',
            'pen_up_length_m': f'{traj.pen_up_length_m:.4f}'})

    def _too_long(self, points) -> bool:
        """Refuse at once a path no trajectory could draw within max_duration_s: its length
        at the fastest allowed pen speed is a lower bound on the time (True: refused)."""
        finite = points[np.isfinite(points).all(axis=1)]
        length_m = float(np.linalg.norm(np.diff(finite, axis=0), axis=1).sum())
        fastest = max(self.get_parameter('pen_speed_m_s').value,
                      self.get_parameter('travel_speed_m_s').value)
        cap_s = self.get_parameter('max_duration_s').value
        if length_m / fastest <= cap_s:
            return False
        self._reject(-1, (math.nan,) * 3, 'TOO_LONG',
                     f'the path is {length_m:.1f} m long: at least {length_m / fastest:.0f} s '
                     f'to draw, more than max_duration_s {cap_s:g}: nothing sent')
        return True

    def _reject(self, index, point, reason, text):
        x, y, z = (float(v) for v in point)
        self.get_logger().error(f'drawing path rejected, nothing published: {text}')
        self._diagnose(DiagnosticStatus.ERROR, f'drawing path rejected: {text}', {
            'index': index, 'x_m': f'{x:.6f}', 'y_m': f'{y:.6f}', 'z_m': f'{z:.6f}',
            'reason': reason})

    def _diagnose(self, level, message, values):
        self.diag_pub.publish(diagnostics.node_array(self, level, STATUS_NAME, HARDWARE_ID,
                                                    message, values))

    def _to_msg(self, traj) -> bytes:
        """The serialized JointTrajectory (the message of messages.trajectory_msg, written
        without a Python object per point)."""
        return cdr.trajectory_cdr(self.joint_names, traj.t_s, traj.q_rad, traj.qd_rad_s)


def main(args=None):
    node_main.run(IkNode, args)


if __name__ == '__main__':
    main()
