"""`betty jog`: move one joint at a time from the terminal, on the twin or the robot.

    betty jog [--step-rad 0.05] [--ros-domain-id N]

Keys: 1-9 and 0 pick joint 1..10 (servo-ID order of betty.yaml), n / p the next / previous
one; + or the up / right arrow step it up, - or the down / left arrow down; ] doubles the step,
[ halves it; h sends every joint home (betty.yaml poses.home); q (or Ctrl-C, Ctrl-D) quits.

Each move is one sensor_msgs/JointState on /betty/joint_command naming the one joint (home:
all ten), so it takes the same command path and the same checks as every other command, in
sim_node or bridge_node alike: the joint limits and the safety envelope
(betty_description.commands). A refused move is shown as a line naming the reason, read from
the node's own diagnostic (sim/commands or bridge/commands `last_error`), and the goal goes
back to where it was. Unlike the other jobs it starts no node: it joins the graph already
running (the ROS domain of the environment, or --ros-domain-id), e.g.

    MUJOCO_GL=glfw sim_node --ros-args -p viewer:=true -p scene:=wall   # and in another terminal
    betty jog

`Jog` is the pure core (keys in, commands and text out); `run` the thin ROS part.
"""
from __future__ import annotations

import dataclasses
import math
import os
import select
import sys
import time
from typing import Optional

import numpy as np

from betty_bringup import report

STEP_MIN_RAD = 0.001
STEP_MAX_RAD = 0.5
ARROWS = {'\x1b[A': '+', '\x1b[C': '+', '\x1b[B': '-', '\x1b[D': '-'}
COMMAND_STATUSES = ('sim/commands', 'bridge/commands')
STATE_TIMEOUT_S = 30.0
HELP = ('keys: 1-9 0 pick a joint, n/p next/previous, +/- (arrows) step, ]/[ step x2 / x0.5, '
        'h home, q quit')


@dataclasses.dataclass
class Action:
    """What a key does: a command to send ({joint: rad}, None = nothing), the text to show,
    quit."""
    command: Optional[dict] = None
    text: str = ''
    quit: bool = False


class Jog:
    """The jog's state: the picked joint, the step, and the goal of every joint.

    names (n,), limits_rad (n, 2), home_rad (n,); goals start at the first measured
    positions (`observe`). A step moves the picked joint's goal (the one it was last sent to,
    not where it sags to) by the step; a refusal puts that goal back."""

    def __init__(self, names, limits_rad, home_rad, step_rad: float = 0.05, joint: int = 0):
        self.names = list(names)
        self.limits_rad = np.asarray(limits_rad, dtype=float)
        self.home_rad = np.asarray(home_rad, dtype=float)
        self.step_rad = float(np.clip(step_rad, STEP_MIN_RAD, STEP_MAX_RAD))
        self.joint = joint
        self.measured: Optional[np.ndarray] = None
        self.goals: Optional[np.ndarray] = None
        self._before: Optional[np.ndarray] = None      # the goals before the last command

    def observe(self, positions_rad) -> None:
        """The positions a /joint_states reports (n,), in `names` order."""
        self.measured = np.asarray(positions_rad, dtype=float).copy()
        if self.goals is None:
            self.goals = self.measured.copy()

    def refused(self, reason: str) -> str:
        """The node refused the last command: its goals go back; -> the line to show."""
        if self._before is not None:
            self.goals = self._before
            self._before = None
        return f'refused: {reason}'

    def status(self) -> str:
        """One line: the picked joint, its goal, where it is, the step."""
        name = self.names[self.joint]
        lo, hi = self.limits_rad[self.joint]
        goal = '?' if self.goals is None else f'{self.goals[self.joint]:+.3f}'
        at = '?' if self.measured is None else f'{self.measured[self.joint]:+.3f}'
        return (f'{self.joint + 1:>2} {name}: goal {goal} rad, at {at} rad '
                f'(limits {lo:+.2f} .. {hi:+.2f}), step {self.step_rad:.3f} rad')

    def key(self, key: str) -> Action:
        """One key (a character, or an arrow's escape sequence) -> what to do."""
        key = ARROWS.get(key, key)
        if key in ('q', '\x03', '\x04'):
            return Action(quit=True, text='quit')
        if key.isdigit():
            index = (int(key) - 1) % 10                  # 1..9, then 0 for the tenth
            if index >= len(self.names):
                return Action(text=f'no joint {key}: {len(self.names)} joints')
            self.joint = index
            return Action(text=self.status())
        if key in ('n', 'p'):
            self.joint = (self.joint + (1 if key == 'n' else -1)) % len(self.names)
            return Action(text=self.status())
        if key in (']', '['):
            factor = 2.0 if key == ']' else 0.5
            self.step_rad = float(np.clip(self.step_rad * factor, STEP_MIN_RAD, STEP_MAX_RAD))
            return Action(text=self.status())
        if key in ('+', '=', '-', '_'):
            if self.goals is None:
                return Action(text='no /joint_states yet: nothing to step from')
            sign = 1.0 if key in ('+', '=') else -1.0
            self._before = self.goals.copy()
            self.goals[self.joint] += sign * self.step_rad
            name = self.names[self.joint]
            return Action({name: float(self.goals[self.joint])}, self.status())
        if key == 'h':
            self._before = None if self.goals is None else self.goals.copy()
            self.goals = self.home_rad.copy()
            return Action(dict(zip(self.names, self.home_rad.tolist())), 'home: ' + self.status())
        if key in ('?', '\n', '\r', ' '):
            return Action(text=HELP)
        return Action(text=f'key {key!r} does nothing; {HELP}')


def read_keys(buffer: str) -> tuple:
    """Split typed characters into keys (an arrow's escape sequence is one key) ->
    (keys, the incomplete rest to keep for the next read)."""
    keys = []
    i = 0
    while i < len(buffer):
        if buffer[i] == '\x1b':
            if len(buffer) - i < 3:
                return keys, buffer[i:]
            keys.append(buffer[i:i + 3])
            i += 3
        else:
            keys.append(buffer[i])
            i += 1
    return keys, ''


# -- the ROS part ---------------------------------------------------------------------------
def add_parser(sub) -> None:
    p = sub.add_parser('jog', help='move the joints from the terminal (the twin or the robot '
                                   'already running)')
    p.add_argument('--step-rad', type=float, default=0.05, dest='step_rad',
                   help=f'step per key [rad] (default 0.05; ] and [ change it, '
                        f'{STEP_MIN_RAD:g} .. {STEP_MAX_RAD:g})')
    p.add_argument('--joint', default='r_shoulder_frontal',
                   help='joint picked at the start (default r_shoulder_frontal)')
    p.add_argument('--state-timeout-s', type=float, default=STATE_TIMEOUT_S,
                   dest='state_timeout_s', help='wait this long for /joint_states')
    p.add_argument('--ros-domain-id', type=int, default=None, dest='ros_domain_id',
                   choices=range(0, 233), metavar='N',
                   help='ROS domain of the running graph (default: ROS_DOMAIN_ID of the '
                        'environment)')


def run(args) -> tuple:
    """-> (exit code, reason). Joins the graph of the environment's ROS domain (or
    --ros-domain-id); exit 1 if no /joint_states arrives within --state-timeout-s."""
    from betty_description import default
    model = default()
    if args.joint not in model.joint_names:
        return report.EXIT_BAD_ARGUMENTS, (f'--joint {args.joint!r} is not a joint (known: '
                                           f'{", ".join(model.joint_names)})')
    if not (math.isfinite(args.step_rad) and args.step_rad > 0):
        return report.EXIT_BAD_ARGUMENTS, f'--step-rad must be > 0, got {args.step_rad!r}'
    if args.ros_domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.ros_domain_id)
    jog = Jog(model.joint_names, model.limits_rad(), model.pose('home'), args.step_rad,
              model.joint_names.index(args.joint))
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from betty_ros import node_main
    rclpy.init(args=[])
    try:
        return _Session(jog).loop(args.state_timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        return report.EXIT_INTERRUPTED, 'interrupted'
    except Exception:
        if not node_main.stopped():
            raise
        return report.EXIT_INTERRUPTED, 'interrupted'  # Ctrl-C shut the context mid-callback
    finally:
        rclpy.try_shutdown()


class _Session:
    """The jog's node: /joint_states and /diagnostics in, /betty/joint_command out; the
    terminal in cbreak mode while it runs."""

    def __init__(self, jog: Jog):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        from sensor_msgs.msg import JointState
        self.jog = jog
        self._JointState = JointState
        self.node = rclpy.create_node('betty_jog')
        self.pub = self.node.create_publisher(JointState, '/betty/joint_command', 10)
        self.node.create_subscription(JointState, '/joint_states', self._on_state, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self._rejected: dict = {}        # status name -> rejected_messages last seen
        self._lines: list = []

    def _on_state(self, msg) -> None:
        index = {n: i for i, n in enumerate(msg.name)}
        if all(n in index for n in self.jog.names) and len(msg.position) == len(msg.name):
            self.jog.observe([msg.position[index[n]] for n in self.jog.names])

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name not in COMMAND_STATUSES:
                continue
            values = {kv.key: kv.value for kv in st.values}
            try:
                count = int(values.get('rejected_messages', '0'))
            except ValueError:
                continue
            seen = self._rejected.get(st.name)
            self._rejected[st.name] = count
            if seen is not None and count > seen:
                self._lines.append(self.jog.refused(
                    f"{st.name}: {values.get('last_error', '') or st.message}"))

    def _show(self, text: str) -> None:
        sys.stdout.write(text + '\n')
        sys.stdout.flush()

    def _send(self, command: dict) -> None:
        msg = self._JointState(name=list(command), position=[float(v) for v in
                                                             command.values()])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)

    def loop(self, state_timeout_s: float) -> tuple:
        import rclpy
        deadline = time.monotonic() + state_timeout_s
        while self.jog.goals is None:
            if time.monotonic() > deadline:
                return report.EXIT_FAILED, (f'no /joint_states within {state_timeout_s:g} s: '
                                            'is sim_node or bridge_node running in this ROS '
                                            'domain?')
            rclpy.spin_once(self.node, timeout_sec=0.05)
        fd = sys.stdin.fileno()
        saved = None
        if os.isatty(fd):
            import termios
            import tty
            saved = termios.tcgetattr(fd)
            tty.setcbreak(fd)
        try:
            self._show(HELP)
            self._show(self.jog.status())
            pending = ''
            while True:
                rclpy.spin_once(self.node, timeout_sec=0.02)
                for line in self._lines:
                    self._show(line)
                self._lines = []
                ready, _, _ = select.select([fd], [], [], 0.03)
                if not ready:
                    continue
                data = os.read(fd, 64).decode(errors='replace')
                if not data:                                  # end of input
                    return report.EXIT_DONE, 'end of input'
                keys, pending = read_keys(pending + data)
                for key in keys:
                    action = self.jog.key(key)
                    if action.command is not None:
                        self._send(action.command)
                    if action.text:
                        self._show(action.text)
                    if action.quit:
                        return report.EXIT_DONE, 'quit'
        finally:
            if saved is not None:
                termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            self.node.destroy_node()
