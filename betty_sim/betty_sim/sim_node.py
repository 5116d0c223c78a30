"""sim_node: the MuJoCo digital twin, standing in for bridge_node + firmware + servos.

Thin ROS adapter over betty_sim.twin.Twin (no maths here). Topics (as bridge_node):
  sub /betty/joint_trajectory  trajectory_msgs/JointTrajectory (reliable, depth 10)
  sub /betty/joint_command     sensor_msgs/JointState, direct control
  pub /joint_states            position, velocity, effort [N*m] (actuator force), sim time
  pub /clock                   rosgraph_msgs/Clock, sim time
  pub /diagnostics             sim/trajectory, sim/collisions, sim/kernel, sim/commands,
                               sim/twin (see betty_sim/README.md)
  pub /betty/sheet_image       sensor_msgs/Image mono8 of the sheet (SensorData QoS)
  pub /betty/drum_hits         std_msgs/String JSON per drum hit (parameter drums:=true)
  pub /camera/image_raw        sensor_msgs/Image rgb8 of the head camera, stamped with sim
                               time, at camera_rate_hz of sim time (0 = off, the default)
Services:
  ~/save   std_srvs/Trigger: write drawing.png, render.png, head_camera.png to output_dir
  ~/reset  std_srvs/Trigger: back to the home keyframe, sheet and counters cleared
  ~/clear  std_srvs/Trigger: a clean sheet (the ink only; the arm and sim time stay)
The command parameters (and their defaults and bounds) are bridge_node's:
betty_description.command_params. viewer:=true opens MuJoCo's viewer on the twin
(betty_sim.viewer; its sliders become /betty/joint_command); scene:=wall adds the wall of
betty.yaml scenes to the model and the safety envelope.
"""
from __future__ import annotations

import array
import dataclasses
import json
import math
import pathlib
import time

from betty_description.commands import COLLISION
from betty_description.commands import InvalidCommand
import cv2
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from betty_description import command_params
from betty_description import commands as command_path
from betty_description import urdf
from betty_ros import description
from betty_ros import diagnostics
from betty_ros import node_main
from betty_ros import parameters
from betty_sim import commands
from betty_sim import kernel_timing
from betty_sim import pid as firmware_pid
from betty_sim.twin import Twin

TIMER_PERIOD_S = 0.02          # the simulation timer (50 Hz: one joint-state chunk)
SLICE_WALL_S = 0.04            # most wall time one timer callback simulates (rtf 0)
DIAG_PERIOD_S = 0.5            # /diagnostics in wall time (and at once on events)
SHEET_PERIOD_S = 1.0           # /betty/sheet_image when the ink changed
NS_PER_S = 1_000_000_000

BRIDGE_PARAMS = tuple(command_params.PARAMETERS)


def _stamp(t_s: float):
    from builtin_interfaces.msg import Time
    ns = int(round(t_s * NS_PER_S))
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


class SimNode(Node):

    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        parameters.declare_table(self, command_params.PARAMETERS)     # as the other side
        self.declare_parameter('real_time_factor', 1.0, ParameterDescriptor(
            description='1.0 = wall clock; 0 = as fast as possible while a trajectory runs'))
        self.declare_parameter('joint_state_rate_hz', 50.0, ParameterDescriptor(
            description='/joint_states and /clock rate in sim time [Hz]'))
        self.declare_parameter('joint_state_wall_max_hz', 0.0, ParameterDescriptor(
            description='at real_time_factor 0: /joint_states at most this often in wall '
                        'time (0 = every sample, as the bridge publishes every report)'))
        self.declare_parameter('output_dir', '.', ParameterDescriptor(
            description='folder ~/save writes drawing.png, render.png, head_camera.png to'))
        self.declare_parameter('render_width', 800)
        self.declare_parameter('render_height', 600)
        self.declare_parameter('kernel_start_hz', 10, ParameterDescriptor(
            description='tick rate the kernel model boots with (the firmware: 10 Hz)'))
        self.declare_parameter('camera_rate_hz', 0.0, ParameterDescriptor(
            description='head camera on /camera/image_raw, frames per sim second (0 = off)'))
        self.declare_parameter('sitter', '', ParameterDescriptor(
            description="photo on the sitter board in front of the head ('' = no sitter)",
            read_only=True))
        self.declare_parameter('drums', False, ParameterDescriptor(
            description='drum scene: the pads of betty.yaml drum_kit; hand-pad contacts are '
                        'hits on /betty/drum_hits and /diagnostics sim/drum_hits',
            read_only=True))
        self.declare_parameter('scene', '', ParameterDescriptor(
            description="betty.yaml scenes: 'wall' = a wall beside the right hand (paper "
                        "Fig. 7), in the MJCF and in the safety envelope ('' = none)",
            read_only=True))
        self.declare_parameter('viewer', False, ParameterDescriptor(
            description="MuJoCo's interactive viewer on the twin (needs a display; "
                        'MUJOCO_GL=glfw); its sliders send /betty/joint_command',
            read_only=True))
        self.add_on_set_parameters_callback(parameters.parameter_guard(_check))

        self.twin = Twin(settings=self._bridge_settings(), kernel=self._make_kernel(),
                         sitter=self._make_sitter(),
                         drums=bool(self.get_parameter('drums').value),
                         scene=str(self.get_parameter('scene').value))
        self._hits_sent = 0
        self.hits_pub = (self.create_publisher(String, '/betty/drum_hits', 100)
                         if self.twin.drum_hits is not None else None)
        self._camera = None             # camera_stream.HeadCameraStream, made on first use
        self.camera_pub = None
        self.add_post_set_parameters_callback(self._apply_params)

        self._cache_params()
        self._joint_msg = JointState(name=list(self.twin.robot.joint_names))
        self._clock_msg = Clock()
        self.joint_pub = self.create_publisher(JointState, '/joint_states', 10)
        self.description_pub = description.publish(self, urdf.urdf_string(self.twin.robot))
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.sheet_pub = self.create_publisher(Image, '/betty/sheet_image',
                                               qos_profile_sensor_data)
        self.create_subscription(JointTrajectory, '/betty/joint_trajectory',
                                 self._on_trajectory, 10)
        self.create_subscription(JointState, '/betty/joint_command', self._on_command, 10)
        self.create_service(Trigger, '~/save', self._on_save)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/clear', self._on_clear)

        self._renderer = None
        self._last_error = ''
        self._wall0 = time.monotonic()
        self._sim0 = self.twin.time_s
        self._last_pub_wall = 0.0
        self._last_diag_wall = 0.0
        self._last_sheet_wall = 0.0
        self._sheet_version = -1
        self._prev_state = self.twin.traj_state
        self._prev_collisions = 0
        self._rtf_meter = (time.monotonic(), self.twin.time_s)
        self._rtf_measured = 0.0
        self._viewer = None
        if self.get_parameter('viewer').value:
            from betty_sim.viewer import TwinViewer
            self._viewer = TwinViewer(self.twin)
            self._viewer_pub = self.create_publisher(JointState, '/betty/joint_command', 10)
        self.timer = self.create_timer(TIMER_PERIOD_S, self._on_timer)
        self.get_logger().info(
            f'twin ready: protocol {self.twin.settings.protocol}, real_time_factor '
            f'{self._rtf()}, kernel PID {self._pid_source}')

    # -- parameters -----------------------------------------------------------------------
    def _bridge_settings(self) -> commands.BridgeSettings:
        return commands.BridgeSettings(**{k: self.get_parameter(k).value for k in BRIDGE_PARAMS})

    def _rtf(self) -> float:
        return float(self.get_parameter('real_time_factor').value)

    def _cache_params(self) -> None:
        """The parameters read at every simulated chunk, read once per change."""
        self._chunk_s = 1.0 / float(self.get_parameter('joint_state_rate_hz').value)
        self._wall_cap_hz = float(self.get_parameter('joint_state_wall_max_hz').value)
        self._camera_rate_hz = float(self.get_parameter('camera_rate_hz').value)

    def _make_sitter(self):
        photo = str(self.get_parameter('sitter').value)
        if not photo:
            return None
        from betty_sim.sitter import Sitter
        return Sitter.from_file(photo)       # ValueError naming the file if unreadable

    def _make_kernel(self):
        s = self._bridge_settings()
        params = kernel_timing.KernelParams(
            pc_frame_period_s=1.0 / s.rate_hz,
            pc_frame_bytes=command_path.frame_bytes(s.protocol))
        start = int(self.get_parameter('kernel_start_hz').value)
        try:
            pid = firmware_pid.Pid.load(start_hz=start)
            self._pid_source = str(pid.path)
        except firmware_pid.PidUnavailable as exc:
            pid = None
            self._pid_source = f'unavailable ({exc}); tick fixed at {start} Hz'
            self.get_logger().warn(f'kernel model without the firmware PID: {exc}')
        return kernel_timing.KernelModel(start, params, pid=pid)

    def _apply_params(self, params) -> None:
        names = {p.name for p in params}
        self._cache_params()
        if names & set(BRIDGE_PARAMS):
            s = self._bridge_settings()
            self.twin.set_settings(s)
            if self.twin.kernel is not None:     # the PC stream the kernel model sees
                self.twin.kernel.params = dataclasses.replace(
                    self.twin.kernel.params, pc_frame_period_s=1.0 / s.rate_hz,
                    pc_frame_bytes=command_path.frame_bytes(s.protocol))
        if 'real_time_factor' in names:
            self._wall0, self._sim0 = time.monotonic(), self.twin.time_s
        if 'camera_rate_hz' in names and self._camera is not None:
            self._camera.close()
            self._camera = None

    # -- commands -------------------------------------------------------------------------
    def _on_trajectory(self, msg: JointTrajectory) -> None:
        times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
        positions = [list(p.positions) for p in msg.points]
        velocities = [list(p.velocities) for p in msg.points]
        try:
            fixes = self.twin.on_trajectory(list(msg.joint_names), times, positions, velocities)
        except InvalidCommand as exc:
            self._last_error = f'trajectory rejected: {exc}'
            self.get_logger().error(self._last_error)
            self._publish_diagnostics()
            return
        self._last_error = ''
        for f in fixes:
            self.get_logger().warn(f'trajectory: {f}')
        traj = self.twin.trajectory
        self.get_logger().info(f'trajectory of {len(times)} points, '
                               f'{traj.duration_s if traj else 0.0:.2f} s')
        self._wall0, self._sim0 = time.monotonic(), self.twin.time_s
        self._publish_diagnostics()

    def _on_command(self, msg: JointState) -> None:
        try:
            fixes = self.twin.on_joint_command(list(msg.name), list(msg.position),
                                               list(msg.velocity))
        except InvalidCommand as exc:
            self._last_error = f'joint command rejected: {exc}'
            self.get_logger().error(self._last_error)
            self._publish_diagnostics()
            return
        self._last_error = ''
        for f in fixes:
            self.get_logger().warn(f'joint command: {f}')

    def _on_reset(self, request, response):
        self.twin.reset()
        if self._camera is not None:
            self._camera.restart()
        self._wall0, self._sim0 = time.monotonic(), self.twin.time_s
        self._last_error = ''
        response.success = True
        response.message = 'reset to keyframe home; sheet cleared'
        self._publish_diagnostics()
        return response

    def _on_clear(self, request, response):
        self.twin.sheet.clear()
        self._publish_sheet()
        self.get_logger().info('sheet cleared')
        response.success = True
        response.message = 'sheet cleared'
        return response

    def _on_save(self, request, response):
        out = pathlib.Path(str(self.get_parameter('output_dir').value)).expanduser()
        try:
            out.mkdir(parents=True, exist_ok=True)
            raster = self.twin.sheet.raster()
            files = {'drawing.png': raster}
            if self._renderer is None:
                from betty_sim.render import TwinRenderer
                self._renderer = TwinRenderer(self.twin.model, self.twin.data)
            self._renderer.paint_sheet(raster)
            w = int(self.get_parameter('render_width').value)
            h = int(self.get_parameter('render_height').value)
            cam = self.twin.robot.camera
            files['render.png'] = cv2.cvtColor(self._renderer.render('overview', w, h),
                                               cv2.COLOR_RGB2BGR)
            files['head_camera.png'] = cv2.cvtColor(
                self._renderer.render('head_camera', cam.width_px, cam.height_px),
                cv2.COLOR_RGB2BGR)
            for name, img in files.items():
                if not cv2.imwrite(str(out / name), img):
                    raise OSError(f'cv2.imwrite could not write {out / name}')
        except Exception as exc:  # noqa: BLE001 - a failed save is reported, never fatal
            response.success = False
            response.message = f'save to {out} failed: {exc}'
            self.get_logger().error(response.message)
            return response
        response.success = True
        response.message = ', '.join(str(out / n) for n in files)
        self.get_logger().info(f'saved {response.message}')
        return response

    # -- simulation -----------------------------------------------------------------------
    def _busy(self) -> bool:
        return self.twin.traj_state in ('running', 'settling')

    def _on_timer(self) -> None:
        tw = self.twin
        rtf = self._rtf()
        chunk_s = self._chunk_s
        wall_start = time.monotonic()
        if rtf == 0.0 and self._busy():
            while self._busy() and time.monotonic() - wall_start < SLICE_WALL_S:
                tw.advance(chunk_s)
                self._after_chunk(fast=True)
            self._wall0, self._sim0 = time.monotonic(), tw.time_s
        else:
            pace = rtf if rtf > 0 else 1.0
            target = self._sim0 + pace * (time.monotonic() - self._wall0)
            if target - tw.time_s > 1.0:          # fell behind by a second: do not catch up
                self._wall0, self._sim0 = time.monotonic(), tw.time_s
                target = tw.time_s + chunk_s
            while tw.time_s + 0.5 * chunk_s <= target \
                    and time.monotonic() - wall_start < SLICE_WALL_S:
                tw.advance(chunk_s)
                self._after_chunk(fast=False)
        now = time.monotonic()
        if now - self._last_diag_wall >= DIAG_PERIOD_S:
            self._publish_diagnostics()
        if now - self._last_sheet_wall >= SHEET_PERIOD_S:
            self._publish_sheet()
        if self._viewer is not None:
            self._sync_viewer()

    # -- the viewer (betty_sim.viewer): shows the state, never steps it -------------------
    def _sync_viewer(self) -> None:
        if not self._viewer.running:
            self._viewer.close()
            self._viewer = None
            self.get_logger().info('viewer closed; the twin runs on')
            return
        moved = self._viewer.sync(refusal=self._last_error)
        if moved:                     # the viewer's sliders: a joint command like any other
            msg = JointState(name=list(moved), position=list(moved.values()))
            msg.header.stamp = _stamp(self.twin.time_s)
            self._viewer_pub.publish(msg)

    def destroy_node(self):
        if getattr(self, '_viewer', None) is not None:     # the window before any GL context
            self._viewer.close()
            self._viewer = None
        if getattr(self, '_renderer', None) is not None:
            self._renderer.close()
        return super().destroy_node()

    def _publish_camera(self) -> None:
        rate = self._camera_rate_hz
        if rate <= 0:
            return
        if self._camera is None:
            from betty_sim.camera_stream import HeadCameraStream
            self._camera = HeadCameraStream(self.twin, rate)
            self.camera_pub = self.camera_pub or self.create_publisher(
                Image, '/camera/image_raw', qos_profile_sensor_data)
        if not self._camera.due():
            return
        from betty_sim.camera_stream import image_fields
        t_s, rgb = self._camera.grab()
        msg = Image(**image_fields(rgb))
        msg.header.stamp = _stamp(t_s)
        msg.header.frame_id = 'head_camera'
        self.camera_pub.publish(msg)

    def _after_chunk(self, fast: bool) -> None:
        self._publish_camera()
        if self.hits_pub is not None:
            self._publish_hits()
        now = time.monotonic()
        cap = self._wall_cap_hz
        if not fast or cap == 0.0 or now - self._last_pub_wall >= 1.0 / cap:
            self._publish_state()
            self._last_pub_wall = now
        state = self.twin.traj_state
        if state != self._prev_state or self.twin.collision_count != self._prev_collisions:
            new = self.twin.collision_count - self._prev_collisions
            for ev in self.twin.collision_events[-new:] if new > 0 else []:
                self.get_logger().warn(f'collision at t={ev.t_s:.3f} s: {ev.pair} '
                                       f'({ev.geom_a} / {ev.geom_b})')
            self._prev_state = state
            self._prev_collisions = self.twin.collision_count
            self._publish_state()
            self._publish_diagnostics()
            if state == 'done':
                self._publish_sheet()

    def _publish_hits(self) -> None:
        """Each new drum hit as one JSON message (time, pad, arm, speed, trajectory clock)."""
        tw = self.twin
        events = tw.drum_hits.events
        if len(events) < self._hits_sent:         # the twin was reset
            self._hits_sent = 0
        for ev in events[self._hits_sent:]:
            record = dict(ev.as_dict(), trajectory_start_s=round(tw.traj_start_s, 6),
                          trajectory_t_s=round(ev.t_s - tw.traj_start_s, 6),
                          trajectories=tw.traj_count)
            self.hits_pub.publish(String(data=json.dumps(record)))
        self._hits_sent = len(events)

    def _publish_state(self) -> None:
        tw = self.twin
        q, qd, tau = tw.joint_state()
        ns = int(round(tw.time_s * NS_PER_S))
        msg = self._joint_msg             # one message, refilled: no per-sample conversions
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // NS_PER_S, ns % NS_PER_S
        msg.position = array.array('d', q.tobytes())
        msg.velocity = array.array('d', qd.tobytes())
        msg.effort = array.array('d', tau.tobytes())
        self.joint_pub.publish(msg)
        self._clock_msg.clock = msg.header.stamp
        self.clock_pub.publish(self._clock_msg)

    def _publish_sheet(self) -> None:
        self._last_sheet_wall = time.monotonic()
        sheet = self.twin.sheet
        if sheet.version == self._sheet_version:
            return
        self._sheet_version = sheet.version
        img = sheet.raster()
        msg = Image()
        msg.header.stamp = _stamp(self.twin.time_s)
        msg.header.frame_id = 'sheet'
        msg.height, msg.width = img.shape
        msg.encoding = 'mono8'
        msg.step = img.shape[1]
        msg.data = img.tobytes()
        self.sheet_pub.publish(msg)

    def _status(self, name, level, message, values):
        return diagnostics.status(name, level, message, values, hardware_id='betty_twin')

    def _publish_diagnostics(self) -> None:
        tw = self.twin
        now = time.monotonic()
        self._last_diag_wall = now
        w0, s0 = self._rtf_meter
        if now - w0 >= 1.0:
            self._rtf_measured = (tw.time_s - s0) / (now - w0)
            self._rtf_meter = (now, tw.time_s)
        prog = tw.progress()
        out = DiagnosticArray()
        out.header.stamp = _stamp(tw.time_s)
        st = []
        st.append(self._status('sim/trajectory', 0, prog['state'], {
            'progress': round(prog['progress'], 4), 'done': prog['done'],
            'state': prog['state'], 'sim_time_s': round(prog['sim_time_s'], 4),
            'eta_s': round(prog['eta_s'], 3), 'trajectories': tw.traj_count}))
        active = tw.collisions()
        if active:
            msg = 'collision: ' + '; '.join(ev.pair for ev in active)
        elif tw.collision_count:
            msg = f'no contact now; {tw.collision_count} collisions so far'
        else:
            msg = 'no collision'
        st.append(self._status('sim/collisions', 1 if active else 0, msg, {
            'active': '; '.join(f'{e.pair} ({e.geom_a}/{e.geom_b})' for e in active),
            'count': tw.collision_count,
            'events': '; '.join(f'{e.t_s:.3f} s {e.pair}'
                                for e in tw.collision_events[-10:])}))
        k = tw.kernel.stats() if tw.kernel is not None else {}
        st.append(self._status('sim/kernel', 0 if k.get('reports') else 1,
                               'kernel timing model' + (', no report yet'
                                                        if not k.get('reports') else ''), {
            'tick_hz': k.get('tick_hz', ''), 'latency_us': k.get('latency_us', ''),
            'latency_mean_us': round(k['latency_mean_us'], 1) if 'latency_mean_us' in k else '',
            'jitter_us': k.get('jitter_us', ''),
            'jitter_mean_us': round(k['jitter_mean_us'], 1) if 'jitter_mean_us' in k else '',
            'report_rate_hz': round(k['report_rate_hz'], 2) if 'report_rate_hz' in k else '',
            'reports': k.get('reports', 0), 'pid': self._pid_source}))
        bad = tw.rejected + tw.clamped
        # the safety envelope's refusal is an ERROR until the next command is taken
        level = 2 if COLLISION in self._last_error else (1 if bad else 0)
        st.append(self._status('sim/commands', level,
                               self._last_error or 'all commands valid', {
            'rejected_messages': tw.rejected, 'clamped_values': tw.clamped,
            'on_invalid': tw.settings.on_invalid, 'last_error': self._last_error}))
        st.append(self._status('sim/twin', 0, 'running', {
            'protocol': tw.settings.protocol, 'sim_time_s': round(tw.time_s, 4),
            'real_time_factor': self._rtf(),
            'measured_real_time_factor': round(self._rtf_measured, 2),
            'strokes': len(tw.sheet.all_strokes()),
            'ink_length_mm': round(tw.sheet.ink_length_mm(), 1),
            'pen_down': tw.pen_down,
            'peak_effort_nm': ','.join(f'{v:.3f}' for v in tw.peak_effort_nm),
            'joint_names': ','.join(tw.robot.joint_names),
            'goal_positions': ','.join(str(int(p)) for p in tw.goal_units),
            'moving_speed_units': ','.join(str(int(v)) for v in tw.speed_units)}))
        if tw.drum_hits is not None:
            ev = tw.drum_hits.events
            st.append(self._status('sim/drum_hits', 0, f'{len(ev)} drum hits', {
                'count': len(ev), 'pads': ','.join(tw.drum_hits.pads),
                'trajectory_start_s': round(tw.traj_start_s, 6),
                'touching': '; '.join(f'{pad}/{arm}' for pad, arm in tw.drum_hits.active),
                'events': '; '.join(f'{e.t_s:.3f} s {e.pad} {e.arm} {e.speed_m_s:.3f} m/s'
                                    for e in ev[-10:])}))
        out.status = st
        self.diag_pub.publish(out)


def _check(name, value) -> str:
    """'' if the parameter value is valid, else the reason naming it (no side effects)."""
    error = command_params.check_parameter(name, value)
    if error:
        return error
    if name in ('real_time_factor', 'camera_rate_hz', 'joint_state_wall_max_hz'):
        if not (isinstance(value, float) and math.isfinite(value) and value >= 0):
            return f'{name} must be a float >= 0, got {value!r}'
    elif name == 'joint_state_rate_hz':
        if not (math.isfinite(value) and value > 0):
            return f'{name} must be > 0, got {value!r}'
    elif name in ('render_width', 'render_height', 'kernel_start_hz') and value <= 0:
        return f'{name} must be > 0, got {value!r}'
    return ''


def main(args=None):
    node_main.run(SimNode, args)


if __name__ == '__main__':
    main()
