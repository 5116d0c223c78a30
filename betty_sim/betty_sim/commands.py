"""The twin's side of the command path: bridge_node's parameters and adapters. Pure: no rclpy.

The twin stands in for bridge_node + firmware + servos, so a command takes the same path as
on the robot. That path (checks with the reject / clamp policy, the point-0 jump tolerance,
retiming, sampling, the Moving Speed choice, the `paper8` / `full10` quantisation and the
firmware's clamp) lives in betty_description.commands, the one implementation the bridge
and the twin share; see its docstring. Here: `BridgeSettings`, bridge_node's parameters
that shape a command (same names and defaults), and the shared functions taking them.
"""
from __future__ import annotations

import dataclasses
import math

from betty_description import commands as path

# the shared names the twin uses, importable from here as before
Encoder = path.Encoder
InvalidCommand = path.InvalidCommand
Trajectory = path.Trajectory
quantise = path.quantise
PROTOCOLS = path.PROTOCOLS
POLICIES = path.POLICIES


@dataclasses.dataclass(frozen=True)
class BridgeSettings:
    """The bridge_node parameters that shape a command (same names and defaults)."""
    protocol: str = 'full10'
    on_invalid: str = 'reject'
    rate_hz: float = 50.0
    moving_speed_rad_s: float = 0.0     # > 0: fixed; 0: from the motion
    speed_margin: float = 1.5
    min_speed_rad_s: float = 0.3
    command_speed_rad_s: float = 1.0
    jump_tolerance_rad: float = 0.02

    def check(self) -> None:
        path.check_protocol(self.protocol)
        path.check_policy(self.on_invalid)
        for key in ('rate_hz', 'speed_margin', 'min_speed_rad_s', 'command_speed_rad_s'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f'{key} must be finite and > 0, got {v!r}')
        for key in ('moving_speed_rad_s', 'jump_tolerance_rad'):
            v = getattr(self, key)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f'{key} must be finite and >= 0, got {v!r}')


def check_joint_command(robot, names, positions, velocities, held_q,
                        settings: BridgeSettings) -> path.Checked:
    """A direct command (JointState fields) -> (((10,) goal q, speed [rad/s]), fixes)."""
    return path.check_joint_command(robot, names, positions, velocities, held_q,
                                    settings.on_invalid, settings.command_speed_rad_s)


def check_trajectory(robot, names, times_s, positions, velocities, start_q,
                     settings: BridgeSettings) -> path.Checked:
    """JointTrajectory fields -> (Trajectory, fixes); InvalidCommand if refused."""
    return path.check_trajectory(robot, names, times_s, positions, velocities, start_q,
                                 settings.on_invalid, settings.jump_tolerance_rad)


def bridge_speed_rad_s(qd_rad_s, settings: BridgeSettings, cap_rad_s: float) -> float:
    """The one Moving Speed of a frame while a trajectory runs [rad/s]."""
    return path.trajectory_speed_rad_s(qd_rad_s, settings.speed_margin,
                                       settings.min_speed_rad_s, settings.moving_speed_rad_s,
                                       cap_rad_s)
