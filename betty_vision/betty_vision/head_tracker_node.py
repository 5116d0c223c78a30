"""head_tracker_node: the pan/tilt head keeps the face in view (visual servoing, paper §4.5).

Subscribes /camera/image_raw (SensorData QoS, keep the newest frame only: a frame that waited
behind a slow detection is stale) and /joint_states (the head's measured position, taken as
the start of the command until the node has commanded once). For every frame it finds the
faces (betty_vision.face.detect), follows the one nearest the face it followed (else the
largest: head_tracker.choose_face) and runs the IBVS law of betty_vision.head_tracker on
the frame's stamp (the camera's clock: sim time in the twin). When the command changes it
publishes sensor_msgs/JointState on /betty/joint_command with only head_pan and head_tilt
(velocity = the rate limit, the servos' Moving Speed), reliable, depth 10.
/diagnostics: one status `head_tracker_node: tracking` per frame (mode, face box, centre
error, command, detection time), and a summary every second while no frame comes.
Parameters (validated on set): gain_per_s, deadband_frac, max_rate_rad_s, lost_timeout_s,
max_dt_s (head_tracker.TrackerConfig) and min_face_px (face.DetectorConfig).
A malformed image is rejected (ERROR on /diagnostics) and the node keeps running.
"""
import dataclasses
import time

import cv2
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState

from betty_description import default
from betty_ros import diagnostics
from betty_ros import node_main
from betty_vision import face
from betty_vision import head_tracker
from betty_vision import image_msg
from betty_vision import middleware

DIAG_NAME = 'head_tracker_node: tracking'
CLOCK_JUMP_S = 0.0          # a frame older than the last: the camera's clock was reset
CONFIG = head_tracker.TrackerConfig()
PARAMS = {
    'gain_per_s': (CONFIG.gain_per_s, 'IBVS gain [1/s]: joint speed per rad of image error'),
    'deadband_frac': (CONFIG.deadband_frac,
                      'no motion on an axis while |error| < this fraction of the image width'),
    'max_rate_rad_s': (CONFIG.max_rate_rad_s, 'rate limit of head pan and tilt [rad/s]'),
    'lost_timeout_s': (CONFIG.lost_timeout_s, 'no face this long [s]: return home'),
    'max_dt_s': (CONFIG.max_dt_s, 'longest frame interval integrated at once [s]'),
    'min_face_px': (face.DEFAULT_CONFIG.min_face_px, 'smallest face found [px]'),
}
TRACKER_KEYS = ('gain_per_s', 'deadband_frac', 'max_rate_rad_s', 'lost_timeout_s', 'max_dt_s')


def configs(values: dict):
    """Parameter values -> (TrackerConfig, DetectorConfig); ValueError naming the bad one."""
    tracker = head_tracker.TrackerConfig(**{k: values[k] for k in TRACKER_KEYS})
    detector = dataclasses.replace(face.DEFAULT_CONFIG, min_face_px=values['min_face_px'])
    return tracker, detector


class HeadTrackerNode(Node):

    def __init__(self, **kwargs):
        super().__init__('head_tracker_node', **kwargs)
        for name, (value, text) in PARAMS.items():
            self.declare_parameter(name, value, ParameterDescriptor(description=text))
        tracker_cfg, self.detector = configs(self._values())
        self.robot = default()
        self.tracker = head_tracker.HeadTracker.from_robot(self.robot, tracker_cfg)
        face.load()              # the detector's first run (~0.7 s): not on the first frame
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)

        self.counts = {'frames': 0, 'faces': 0, 'commands': 0, 'rejected': 0}
        self.commanded = False
        self.measured_q = None
        self.last_box = None            # the face followed (kept while holding)
        self.last_frame_wall = None
        self.last_status = (diagnostics.OK, 'waiting for images on /camera/image_raw', {})
        self.command_pub = self.create_publisher(JointState, '/betty/joint_command', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        newest = QoSProfile(depth=1, reliability=qos_profile_sensor_data.reliability,
                            durability=qos_profile_sensor_data.durability,
                            history=qos_profile_sensor_data.history)
        self.create_subscription(Image, '/camera/image_raw', self._on_image, newest)
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 10)
        self.create_timer(1.0, self._summary)

    # -- parameters -----------------------------------------------------------------------
    def _values(self, changed=()) -> dict:
        values = {name: self.get_parameter(name).value for name in PARAMS}
        for p in changed:
            values[p.name] = p.value
        return values

    def _validate(self, changed):
        try:
            configs(self._values(changed))
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply(self, changed):
        tracker_cfg, self.detector = configs(self._values())
        self.tracker.config = tracker_cfg

    # -- inputs ---------------------------------------------------------------------------
    def _on_joint_states(self, msg):
        pos = dict(zip(msg.name, msg.position))
        if all(n in pos for n in head_tracker.JOINTS):
            self.measured_q = [pos[n] for n in head_tracker.JOINTS]
            if not self.commanded:
                self.tracker.set_position(self.measured_q)

    def _on_image(self, msg):
        self.counts['frames'] += 1
        self.last_frame_wall = time.monotonic()
        stamp_s = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        last = self.tracker.last_t_s
        if last is not None and stamp_s < last - CLOCK_JUMP_S:
            # the camera's clock went back (a twin reset): start over from where the head is
            self.get_logger().info(f'camera clock jumped back from {last:.3f} s to '
                                   f'{stamp_s:.3f} s: tracker restarted')
            self.tracker.reset(self.measured_q if self.measured_q is not None
                               else self.tracker.home_rad)
            self.commanded = False
        try:
            gray = image_msg.to_gray8(msg)
            cam = self.tracker.camera
            if gray.shape != (cam.height_px, cam.width_px):
                raise ValueError(f'frame is {gray.shape[1]}x{gray.shape[0]} px, the camera '
                                 f'model (betty.yaml camera) is {cam.width_px}x{cam.height_px}')
            t0 = time.perf_counter()
            boxes = face.detect(gray, self.detector)
            detect_s = time.perf_counter() - t0
            box = head_tracker.choose_face(boxes, self.last_box)
            step = self.tracker.update(stamp_s, box)
        except (ValueError, cv2.error) as exc:
            self.counts['rejected'] += 1
            text = f'rejected frame on /camera/image_raw: {exc}'
            self.get_logger().error(text)
            self._report(diagnostics.ERROR, text, {'stamp_s': f'{stamp_s:.4f}'})
            return
        self.last_box = box if box is not None else (
            None if step.mode != head_tracker.HOLD else self.last_box)
        if box is not None:
            self.counts['faces'] += 1
        if step.moved:
            self._command(step.q_rad)
        values = {'stamp_s': f'{stamp_s:.4f}', 'mode': step.mode,
                  'face': '' if box is None else ','.join(str(v) for v in box),
                  'error_x_px': '' if step.error_px is None else f'{step.error_px[0]:.2f}',
                  'error_y_px': '' if step.error_px is None else f'{step.error_px[1]:.2f}',
                  'error_frac': '' if step.error_frac is None else f'{step.error_frac:.4f}',
                  'pan_cmd_rad': f'{step.q_rad[0]:.5f}', 'tilt_cmd_rad': f'{step.q_rad[1]:.5f}',
                  'moved': step.moved, 'at_limit': step.at_limit, 'detect_s': f'{detect_s:.4f}',
                  'process_s': f'{time.monotonic() - self.last_frame_wall:.4f}'}
        text = (f'{step.mode}: face {box} error {step.error_frac:.3f} of the width'
                if step.error_frac is not None else f'{step.mode}: no face')
        self._report(diagnostics.OK, text, values)

    def _command(self, q_rad):
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = list(head_tracker.JOINTS)
        msg.position = [float(v) for v in q_rad]
        rate = float(self.tracker.config.max_rate_rad_s)
        msg.velocity = [rate, rate]
        self.command_pub.publish(msg)
        self.commanded = True
        self.counts['commands'] += 1

    # -- diagnostics ----------------------------------------------------------------------
    def _report(self, level, text, values):
        self.last_status = (level, text, values)
        status = diagnostics.status(DIAG_NAME, level, text, {**values, **self.counts})
        self.diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))

    def _summary(self):
        if self.last_frame_wall is None or time.monotonic() - self.last_frame_wall > 1.0:
            level, text, values = self.last_status
            if self.last_frame_wall is not None:
                text = f'no frame for {time.monotonic() - self.last_frame_wall:.1f} s; ' + text
            status = diagnostics.status(DIAG_NAME, level, text, {**values, **self.counts})
            self.diag_pub.publish(diagnostics.array(self.get_clock().now().to_msg(), [status]))


def main(args=None):
    node_main.run(HeadTrackerNode, args, before_init=middleware.configure_large_images)


if __name__ == '__main__':
    main()
