"""The goals and the Moving Speed of every joint, frame by frame. Pure: numpy only.

The one streaming logic of both ends of the command path: betty_bridge's core builds each
SYNC_WRITE from it, and the twin (betty_sim) quantises the same goals and speeds for its
servos. What it does for every frame (`GoalStream.advance`):

* Joints the running trajectory names take its sample: goal = the sampled position, Moving
  Speed = the speed each needs now x `speed_margin`, at least `min_speed_rad_s`: the
  largest its own trajectory asks within a frame or two of now (its |velocity| now and one
  frame on, its average speed over each frame period from two back to one ahead). The
  servo has one frame to get from the last goal to this one, and may still be on its way:
  a joint braking hard, e.g. into the bottom of a drum stroke, has a small velocity at the
  sample but not over the frames around it (with the speed of the instant alone the drum
  test on the firmware missed notes: such a joint crawled into the stroke's bottom at the
  minimum speed). The goals advance at the trajectory's pace whatever the speed, so a
  joint never runs ahead of its own trajectory.
* A joint of a direct command moves at the command's speed for that joint (its own
  |velocity|, else the command's largest, else `command_speed_rad_s`), which is its Moving
  Speed. Under `full10` with no trajectory running its goal is the command's at once: the
  servo's own speed limits it. While a trajectory runs (or waits for its start), and always
  under `paper8`, whose frame carries one speed for all, the goal ramps instead: it moves
  from where it stood toward the command at that speed, one frame period ahead of the clock
  (`1 / rate_hz`), so the first frame already moves it and a servo running at that speed
  reaches each goal as the next frame comes. The goal itself never advances faster than
  the command asked, so neither does the joint on average, whatever speed the frame
  carries for it.
* `moving_speed_rad_s` > 0 overrides every speed; each is capped at the joint's own max
  speed and is never 0 ("no limit").
* Joints nothing moves hold their goal and their last speed.

`full10` carries each servo's own speed (`frame_speeds_rad_s`). `paper8` carries one speed
for all ten: the fastest of the joints in motion this frame (when none is, the last one),
so a joint that is slower than the frame's speed still covers each of its own 4-unit
position steps at the frame's speed, but only as often as its ramp or trajectory reaches
the next step: its average speed is its own.

A direct command and a trajectory run side by side when they name different joints (a head
move while the arm draws); a command naming a joint of the running trajectory stops that
trajectory (its joints hold where their goals stand) and ramps its own joints.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from betty_description import commands


class GoalStream:
    """Goals [rad] and per-joint Moving Speeds [rad/s] of the SYNC_WRITE stream.

    goals_q (10,) and speeds_rad_s (10,) are what the next frame carries (after advance);
    shared_speed_rad_s is the one speed of a `paper8` frame. `settings` is any object with
    the command parameters of betty_description.command_params (CommandSettings).
    """

    def __init__(self, model, goals_q, speed_rad_s: float, frame_table: bool = False):
        # frame_table: frames come on a fixed clock (the twin's simulated ticks): a running
        # trajectory's samples for all its frames are taken in one pass at its first frame
        # (the same numbers to rounding); a frame off that clock is sampled on its own
        self.n = len(model.joint_names)
        self.caps_rad_s = np.asarray(model.max_speeds_rad_s(), dtype=float)
        self.trajectory: Optional[commands.Trajectory] = None
        self.start_s = 0.0
        self.frame_table = frame_table
        self._table = None
        self.hold(goals_q, speed_rad_s)

    # -- state changes ----------------------------------------------------------------------
    def hold(self, goals_q, speed_rad_s: float) -> None:
        """Stand still at goals_q (10,): no trajectory, no ramp, every speed speed_rad_s."""
        self.goals_q = np.array(goals_q, dtype=float)
        self.speeds_rad_s = np.full(self.n, float(speed_rad_s))
        self.shared_speed_rad_s = float(speed_rad_s)
        self.trajectory = None
        self._ramping = np.zeros(self.n, bool)
        self._ramp_from = self.goals_q.copy()
        self._ramp_to = self.goals_q.copy()
        self._ramp_speed = np.zeros(self.n)
        self._ramp_t0 = np.zeros(self.n)

    def stop(self) -> None:
        """Stop every motion where its goals stand now (call advance first)."""
        self.trajectory = None
        self._ramping[:] = False

    def start_trajectory(self, trajectory: commands.Trajectory, start_s: float) -> None:
        """Follow `trajectory` from start_s [s]; it takes its joints over from any ramp."""
        self.trajectory = trajectory
        self.start_s = float(start_s)
        self._ramping[list(trajectory.joint_indices)] = False

    def stop_trajectory(self) -> None:
        self.trajectory = None

    def command(self, q_rad, joints, speeds_rad_s, now_s: float, protocol: str) -> bool:
        """Move `joints` toward q_rad[joints] (q_rad (10,)) at speeds_rad_s (len(joints),),
        from where their goals stand now (call advance(now_s) first): as a ramp under
        `paper8` or beside a trajectory, else at once. Returns True if the running (or
        waiting) trajectory names one of them: it is then stopped."""
        commands.check_protocol(protocol)
        joints = list(joints)
        stopped = False
        if self.trajectory is not None and set(joints) & set(self.trajectory.joint_indices):
            self.trajectory = None
            stopped = True
        q = np.asarray(q_rad, dtype=float)
        speeds = np.asarray(speeds_rad_s, dtype=float)
        if protocol == 'full10' and self.trajectory is None:
            self.goals_q[joints] = q[joints]        # each servo's own speed limits it
            self.speeds_rad_s[joints] = speeds
            self._ramping[joints] = False
            if joints:
                self.shared_speed_rad_s = float(np.max(speeds))
            return stopped
        self._ramp_from[joints] = self.goals_q[joints]
        self._ramp_to[joints] = q[joints]
        self._ramp_speed[joints] = speeds
        self._ramp_t0[joints] = float(now_s)
        self._ramping[joints] = True
        return stopped

    # -- every frame ------------------------------------------------------------------------
    def advance(self, now_s: float, settings) -> bool:
        """Goals and speeds for a frame sent at now_s [s]. Returns True when the trajectory's
        last goal went out now (it is then dropped: its joints hold)."""
        moving = np.zeros(self.n, bool)
        finished = False
        traj = self.trajectory
        if traj is not None and now_s >= self.start_s:
            t = now_s - self.start_s
            q, need = self._sampled(traj, t, 1.0 / settings.rate_hz)
            j = list(traj.joint_indices)
            self.goals_q[j] = q[j]
            need = need[j]
            self.speeds_rad_s[j] = commands.joint_speeds_rad_s(
                need, settings.speed_margin, settings.min_speed_rad_s,
                settings.moving_speed_rad_s, self.caps_rad_s[j])
            moving[j] = True
            if t >= traj.duration_s:
                self.trajectory = None
                finished = True
        if self._ramping.any():
            r = np.nonzero(self._ramping)[0]
            lead_s = 1.0 / settings.rate_hz
            reach = self._ramp_speed[r] * np.maximum(now_s + lead_s - self._ramp_t0[r], 0.0)
            step = np.clip(self._ramp_to[r] - self._ramp_from[r], -reach, reach)
            self.goals_q[r] = self._ramp_from[r] + step
            self.speeds_rad_s[r] = self._ramp_speed[r]
            moving[r] = True
            arrived = np.abs(step) >= np.abs(self._ramp_to[r] - self._ramp_from[r])
            self.goals_q[r[arrived]] = self._ramp_to[r[arrived]]
            self._ramping[r[arrived]] = False
        if moving.any():
            self.shared_speed_rad_s = float(np.max(self.speeds_rad_s[moving]))
        return finished

    def _sampled(self, traj, t_s: float, frame_s: float) -> tuple:
        """_trajectory_need at t_s, from the frame table when t_s is one of its frames."""
        if not self.frame_table:
            return self._trajectory_need(traj, t_s, frame_s)
        table = self._table
        if table is None or table[0] is not traj or table[1] != frame_s:
            n = int(np.ceil(max(traj.duration_s - t_s, 0.0) / frame_s)) + 2
            times = t_s + frame_s * np.arange(n)
            q, qd = traj.samples((times[:, None] + frame_s * np.arange(-2, 2)).reshape(-1))
            q, qd = q.reshape(n, 4, -1), qd.reshape(n, 4, -1)
            need = np.maximum(np.max(np.abs(np.diff(q, axis=1)), axis=1) / frame_s,
                              np.abs(qd[:, 2:]).max(axis=1))
            table = self._table = (traj, frame_s, t_s, q[:, 2], need)
        j = int(round((t_s - table[2]) / frame_s))
        if 0 <= j < len(table[3]) and abs(t_s - (table[2] + frame_s * j)) <= 1e-9:
            return table[3][j], table[4][j]
        return self._trajectory_need(traj, t_s, frame_s)

    def _trajectory_need(self, traj, t_s: float, frame_s: float) -> tuple:
        """-> (10,) the position of `traj` at t_s [rad], (10,) the speed each joint needs
        around t_s [rad/s]: the largest of its |velocity| at t_s and one frame on and its
        average speed over each frame from two frames back to one ahead."""
        q, qd = traj.samples(t_s + frame_s * np.arange(-2, 2))     # t - 2f .. t + f
        need = np.max(np.abs(np.diff(q, axis=0)), axis=0) / frame_s
        return q[2], np.maximum(need, np.abs(qd[2:]).max(axis=0))

    def frame_speeds_rad_s(self, protocol: str) -> np.ndarray:
        """(10,) the speed each servo gets through `protocol`: its own (`full10`), or the
        frame's one speed (`paper8`)."""
        commands.check_protocol(protocol)
        if protocol == 'paper8':
            return np.full(self.n, self.shared_speed_rad_s)
        return self.speeds_rad_s.copy()

    @property
    def ramping(self) -> np.ndarray:
        """(10,) bool: the joints whose direct-command ramp has not reached its goal."""
        return self._ramping.copy()
