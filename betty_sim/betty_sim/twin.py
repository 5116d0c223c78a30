"""The digital twin: bridge + firmware + servos + pen and sheet, stepping MuJoCo. Pure: no rclpy.

    twin = Twin()                                   # scene generated from betty.yaml
    twin.on_trajectory(names, times_s, positions)   # as bridge_node takes a JointTrajectory
    twin.advance(2.0)                               # simulated seconds
    q, qd, tau = twin.joint_state()                 # (10,) each, betty.yaml order
    img = twin.sheet.raster()                       # the ink on the drawing area

Each simulated bridge tick (`BridgeSettings.rate_hz`, 50 Hz) streams the goals and each
joint's Moving Speed exactly as the bridge does (betty_description.streaming.GoalStream: the
running trajectory's samples, direct commands at their own speed, as ramps beside a
trajectory and under paper8), and quantises
them through the `protocol` (Encoder.quantise: full10 gives each servo its own speed, paper8
all of them the frame's one). Between ticks each servo moves its internal set point toward
the goal at no more than its Moving Speed (the Dynamixel's speed-limited profile); the MuJoCo
position actuator then drives the joint with force limited to the stall torque, and the joint
damping = stall / no-load speed gives the motor's torque-speed line (betty_sim/README.md).

Pen and contacts are sampled every `sample_period_s` (default: every physics step): the pen
inks when its tip is within `ink_tolerance_m` of the sheet or touches the board. Every other
contact between a robot body and anything (board, table, floor, torso, the other arm) is a
collision, kept as active pairs and as events naming the two bodies.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

import mujoco
import numpy as np

from betty_description import commands as path
from betty_description import default
from betty_description import mjcf
from betty_description import scenes
from betty_description import streaming
from betty_sim import commands
from betty_sim import drum_hits
from betty_sim.sheet import Sheet

SETTLE_S = 0.3            # a trajectory is done this long after its last point
MAX_EVENTS = 100
KERNEL_HISTORY = 200


@dataclasses.dataclass
class CollisionEvent:
    t_s: float
    body_a: str
    body_b: str
    geom_a: str
    geom_b: str

    @property
    def pair(self) -> str:
        return f'{self.body_a} against {self.body_b}'


class Twin:
    """One simulated Betty at the board."""

    def __init__(self, robot=None, settings: Optional[commands.BridgeSettings] = None,
                 ink: bool = True, contacts: bool = True, sample_period_s: float = 0.0,
                 kernel=None, sitter=None, drums: bool = False, scene: str = ''):
        # scene: betty.yaml `scenes` (e.g. 'wall'): its boxes in the MJCF and in the envelope
        self.robot = robot or default()
        if scene:
            self.robot = scenes.with_scene(self.robot, scene)
        self.settings = settings or commands.BridgeSettings()
        self.settings.check()
        twin_cfg = mjcf._twin(self.robot)
        self.model = mjcf.load_model(self.robot, sitter=sitter is not None, drums=drums)
        self.data = mujoco.MjData(self.model)
        self.sitter = sitter             # betty_sim.sitter.Sitter: moved at every bridge tick
        if sitter is not None:
            sitter.attach(self.model, self.data)
        m = self.model
        names = self.robot.joint_names
        self.n = len(names)
        self.qpos_adr = np.array([m.joint(n).qposadr[0] for n in names])
        self.dof_adr = np.array([m.joint(n).dofadr[0] for n in names])
        self.act_ids = np.array([m.actuator(n).id for n in names])
        self.limits = self.robot.limits_rad()
        self._encoder = path.Encoder(self.robot)
        self.max_speeds_rad_s = np.asarray(self.robot.max_speeds_rad_s(), dtype=float)
        self.dt = float(m.opt.timestep)

        self.ink_enabled = ink
        self.contacts_enabled = contacts
        self.ink_tolerance_m = twin_cfg['ink_tolerance_m']
        self.board_top_m = self.robot.board.top_y_m
        self.sample_every = max(1, int(round(sample_period_s / self.dt))) if sample_period_s else 1
        self.sheet = Sheet.from_robot(self.robot, px_per_mm=twin_cfg['sheet_px_per_mm'])
        self.pen_site = m.site('r_hand').id
        self.pen_geom = m.geom('pen').id
        self.board_geom = m.geom('board').id
        pair = tuple(sorted((self.pen_geom, self.board_geom)))
        self._ink_pair = {pair, pair[::-1]}       # the pen on the board, either order
        self._ink_pair_sorted = pair
        # drum scene: hand-pad contacts are hits (betty_sim.drum_hits), not collisions
        self.drum_hits = drum_hits.HitDetector(m) if drums else None
        self._hit_pairs = self.drum_hits.pairs if drums else frozenset()
        robot_bodies = {m.body(b).id for b in ('torso',)}
        self._robot_body = np.zeros(m.nbody, bool)
        for b in range(m.nbody):
            root = b
            while m.body_parentid[root] != 0:
                root = m.body_parentid[root]
            self._robot_body[b] = root in robot_bodies and b != 0
        self._geom_body = m.geom_bodyid.tolist()
        # The torso itself is fixed: torso against table/floor is not a robot motion.
        moving = self._robot_body.copy()
        moving[m.body('torso').id] = False
        self._moving_body = moving.tolist()

        # per-step records of one bridge tick (advance); the actuators in control order
        self._all_actuators = m.nu == self.n and bool(np.all(self.act_ids == np.arange(m.nu)))
        most = int(math.ceil(1.0 / (self.settings.rate_hz * self.dt))) + 2
        self._grow_records(most)
        self._tip_view = self.data.site_xpos[self.pen_site]
        self.kernel = kernel
        self.reset()

    def _grow_records(self, k: int) -> None:
        self._tips = np.zeros((k, 3))
        self._forces = np.zeros((k, self.model.nu))
        self._on_board = np.zeros(k, bool)

    # -- state ----------------------------------------------------------------------------
    def reset(self, keyframe: str = 'home') -> None:
        """Back to a keyframe (default `home`): joints, goals, set points; ink and
        collision history cleared; sim time 0."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key(keyframe).id)
        mujoco.mj_forward(m, d)
        q = d.qpos[self.qpos_adr].copy()
        # the bridge's goals and per-joint speeds (before encoding)
        self.stream = streaming.GoalStream(self.robot, q, self.settings.min_speed_rad_s,
                                           frame_table=True)   # the ticks are simulated
        self.servo_goal = q.copy()           # what the servos received
        self.servo_speed = np.full(self.n, math.inf)  # Moving Speeds [rad/s] (inf: no limit)
        self.setpoint = q.copy()             # each servo's internal, speed-limited set point
        d.ctrl[self.act_ids] = q             # the actuators hold it until the first step
        self.goal_units = np.zeros(self.n, int)
        self.speed_units = np.zeros(self.n, int)
        self.traj_start_s = 0.0
        self.traj_state = 'idle'
        self.traj_count = 0
        self._steps = 0
        self._next_tick_s = 0.0
        self.pen_down = False
        self.sheet.clear()
        self.active_pairs: dict = {}
        self.collision_events: list = []
        self.collision_count = 0
        self.rejected = 0
        self.clamped = 0
        self.peak_effort_nm = np.zeros(self.n)
        self.kernel_reports: list = []
        if self.kernel is not None:
            self.kernel.reset()
        if self.drum_hits is not None:
            self.drum_hits.reset()
        self._tick()

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def joint_state(self):
        """(10,) position [rad], (10,) velocity [rad/s], (10,) effort [N*m] from the
        actuator force (positive toward increasing joint angle)."""
        d = self.data
        return (d.qpos[self.qpos_adr].copy(), d.qvel[self.dof_adr].copy(),
                d.actuator_force[self.act_ids].copy())

    def pen_tip_m(self) -> np.ndarray:
        return self.data.site_xpos[self.pen_site].copy()

    @property
    def goal_q(self) -> np.ndarray:
        """(10,) the bridge's goals [rad] (before encoding)."""
        return self.stream.goals_q

    @property
    def trajectory(self) -> Optional[path.Trajectory]:
        return self.stream.trajectory

    @property
    def bridge_speeds_rad_s(self) -> np.ndarray:
        """(10,) the Moving Speed of each servo in the frame [rad/s] (before encoding)."""
        return self.stream.frame_speeds_rad_s(self.settings.protocol)

    # -- commands (bridge side) -----------------------------------------------------------
    def _sample_goal(self) -> None:
        if self.stream.advance(self.time_s, self.settings):
            self.traj_state = 'settling'
            self._settle_until_s = self.traj_start_s + self._traj_duration_s + SETTLE_S

    def set_settings(self, settings: commands.BridgeSettings) -> None:
        """New bridge settings (protocol, rate, speeds); they apply from the next tick."""
        settings.check()
        self.settings = settings

    def on_trajectory(self, names, times_s, positions, velocities=None) -> list:
        """A JointTrajectory's fields; returns the fixes made, raises InvalidCommand."""
        self._sample_goal()
        if len(times_s) == 0:
            if self.trajectory is not None:
                self.traj_state = 'cancelled'
            self.stream.stop_trajectory()
            return ['empty trajectory: motion stopped, holding the goals']
        try:
            traj, fixes = commands.check_trajectory(self.robot, names, times_s, positions,
                                                    velocities, self.goal_q, self.settings)
        except path.InvalidCommand:
            self.rejected += 1
            raise
        self.clamped += len(fixes)
        self.stream.start_trajectory(traj, self.time_s)
        self._traj_duration_s = traj.duration_s
        self.traj_start_s = self.time_s
        self.traj_state = 'running'
        self.traj_count += 1
        return fixes

    def on_joint_command(self, names, positions, velocities=()) -> list:
        """A direct JointState command; returns the fixes, raises InvalidCommand."""
        self._sample_goal()
        try:
            (q, speed), fixes = commands.check_joint_command(
                self.robot, names, positions, velocities, self.goal_q, self.settings)
        except path.InvalidCommand:
            self.rejected += 1
            raise
        self.clamped += len(fixes)
        joints = [self.robot.joint_names.index(n) for n in names]
        speeds = path.command_speeds_rad_s(velocities, speed, self.settings.moving_speed_rad_s,
                                           self.max_speeds_rad_s[joints])
        if self.stream.command(q, joints, speeds, self.time_s, self.settings.protocol):
            self.traj_state = 'cancelled'        # it named one of the command's joints
        return fixes

    def _tick(self) -> None:
        """One bridge tick: sample, encode (protocol), firmware clamp -> servo goals."""
        if self.sitter is not None:
            self.sitter.apply(self.data, self.time_s)
        self._sample_goal()
        self.servo_goal, self.servo_speed, self.goal_units, self.speed_units = \
            self._encoder.quantise(self.settings.protocol, self.goal_q, self.bridge_speeds_rad_s)
        self._next_tick_s += 1.0 / self.settings.rate_hz
        if self.kernel is not None:
            self.kernel_reports.extend(self.kernel.advance_to(self.time_s))
            del self.kernel_reports[:-KERNEL_HISTORY]

    def progress(self) -> dict:
        """progress 0..1, done, state, sim_time_s, eta_s of the last trajectory."""
        t = self.time_s
        state = self.traj_state
        if state == 'running':
            d = self._traj_duration_s
            el = min(max(t - self.traj_start_s, 0.0), d)
            return {'progress': el / d if d > 0 else 1.0, 'done': False, 'state': state,
                    'sim_time_s': t, 'eta_s': max(0.0, self.traj_start_s + d + SETTLE_S - t)}
        if state == 'settling':
            return {'progress': 1.0, 'done': False, 'state': state, 'sim_time_s': t,
                    'eta_s': max(0.0, self._settle_until_s - t)}
        return {'progress': 1.0 if state == 'done' else 0.0, 'done': state == 'done',
                'state': state, 'sim_time_s': t, 'eta_s': 0.0}

    # -- simulation -----------------------------------------------------------------------
    def advance(self, duration_s: float) -> None:
        """Simulate `duration_s` seconds (rounded to whole physics steps)."""
        steps = int(round(duration_s / self.dt))
        d, dt = self.data, self.dt
        done = 0
        while done < steps:
            if d.time + 0.5 * dt >= self._next_tick_s:
                self._tick()
            k = min(max(1, int(round((self._next_tick_s - d.time) / dt))), steps - done)
            # each servo's set point over the next k steps: toward the goal at no more
            # than its own Moving Speed (inf: register 0, no limit)
            reach = (self.servo_speed * dt) * np.arange(1, k + 1)[:, None]
            sp = self.setpoint + np.clip(self.servo_goal - self.setpoint, -reach, reach)
            self._run_steps(k, sp)
            self.setpoint = np.array(sp[-1])
            done += k
        if self.traj_state == 'settling' and d.time >= self._settle_until_s:
            self.traj_state = 'done'

    def _run_steps(self, k: int, sp: np.ndarray) -> None:
        """k physics steps with the actuator controls sp (k, nu). Per step only what must
        be read then (the pen tip, the actuator forces, the contacts); the pen's ink and
        the peak efforts of the k steps are taken after them, in one go."""
        d, m = self.data, self.model
        step = mujoco.mj_step
        ctrl, tip, force = d.ctrl, self._tip_view, d.actuator_force
        if k > len(self._tips):
            self._grow_records(k)
        tips, forces, on_board = self._tips[:k], self._forces[:k], self._on_board[:k]
        sampled = (self._steps + 1 + np.arange(k)) % self.sample_every == 0
        every = self.drum_hits is not None        # drum hits: every contact, every sample
        contacts = self.contacts_enabled or every
        ink_pair = self._ink_pair
        whole, act = self._all_actuators, self.act_ids
        for i in range(k):
            if whole:
                ctrl[:] = sp[i]
            else:
                ctrl[act] = sp[i]
            step(m, d)
            tips[i] = tip
            forces[i] = force
            on_board[i] = False
            if not (contacts and sampled[i]):
                continue
            nc = d.ncon
            if every or self.active_pairs:
                on_board[i] = self._contacts_now()
            elif nc:
                g = d.contact.geom[:nc]
                if nc == 1 and (g[0, 0], g[0, 1]) in ink_pair:
                    on_board[i] = True
                else:
                    on_board[i] = self._contacts_now()
        self._steps += k
        np.maximum(self.peak_effort_nm, np.abs(forces[:, self.act_ids]).max(axis=0),
                   out=self.peak_effort_nm)
        if self.ink_enabled and sampled.any():
            t = tips[sampled]
            down = on_board[sampled] | (t[:, 1] - self.board_top_m <= self.ink_tolerance_m)
            if down.any() or self.pen_down:
                self.sheet.pen_samples(t, down)
            self.pen_down = bool(down[-1])

    def _contacts_now(self) -> bool:
        """The contacts of this step: drum hits, collisions -> whether the pen is on the
        board."""
        d = self.data
        pen_on_board = False
        if self.drum_hits is not None:
            self.drum_hits.sample(d)
        if self.contacts_enabled and d.ncon:
            seen = {}
            for g1, g2 in d.contact.geom[:d.ncon].tolist():
                key = (g1, g2) if g1 < g2 else (g2, g1)
                if key == self._ink_pair_sorted:
                    pen_on_board = True
                    continue
                if key in self._hit_pairs:
                    continue
                b1, b2 = self._geom_body[g1], self._geom_body[g2]
                if self._moving_body[b1] or self._moving_body[b2]:
                    seen[key] = (g1, g2, b1, b2)
            if seen or self.active_pairs:
                self._update_collisions(seen)
        elif self.active_pairs:
            self._update_collisions({})
        return pen_on_board

    def _update_collisions(self, seen: dict) -> None:
        m = self.model
        for key, (g1, g2, b1, b2) in seen.items():
            if key not in self.active_pairs:
                # a static geom of the world (board, table, floor) goes by its own name
                names = sorted([(m.body(b1).name if b1 else m.geom(g1).name, m.geom(g1).name),
                                (m.body(b2).name if b2 else m.geom(g2).name, m.geom(g2).name)],
                               key=lambda bn: not self._moving_body[
                                   self._geom_body[m.geom(bn[1]).id]])
                ev = CollisionEvent(self.time_s, names[0][0], names[1][0], names[0][1],
                                    names[1][1])
                self.collision_count += 1
                self.collision_events.append(ev)
                del self.collision_events[:-MAX_EVENTS]
                self.active_pairs[key] = ev
        for key in [k for k in self.active_pairs if k not in seen]:
            del self.active_pairs[key]

    def collisions(self) -> list:
        """The collisions active now, as events (first contact time, bodies, geoms)."""
        return list(self.active_pairs.values())
