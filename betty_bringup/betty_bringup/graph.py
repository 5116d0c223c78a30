"""The node graph of DESIGN.md as data, and starting nodes as processes like `ros2 run`.

Pure Python: no rclpy import. `betty` (cli.py), the launch-file check and tests/test_graph.py
all read the topic contract from here, so it is written down once.
"""
from __future__ import annotations

import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import time

# (package, executable) of every node of the graph.
NODES = {
    'face_edge_node': 'betty_vision',
    'path_planner_node': 'betty_vision',
    'image_publisher': 'betty_vision',
    'ik_node': 'betty_kinematics',
    'head_tracker_node': 'betty_vision',
    'drum_node': 'betty_kinematics',
    'bridge_node': 'betty_bridge',
    'sim_node': 'betty_sim',
    'recorder_node': 'betty_bringup',     # every topic into an MCAP file (betty_bringup.recording)
    'live_view_node': 'betty_bringup',    # the graph in the Foxglove app (betty_bringup.live_view)
}


@dataclasses.dataclass(frozen=True)
class Topic:
    name: str
    type: str                 # ROS type string, e.g. 'sensor_msgs/msg/Image'
    publishers: tuple         # node names
    subscribers: tuple


# DESIGN.md "Topics", plus the applications on the same graph (visual servoing, drumming):
# the same for sim and real (sim_node and bridge_node are swapped, never both).
TOPICS = (
    Topic('/camera/image_raw', 'sensor_msgs/msg/Image', ('image_publisher',),
          ('face_edge_node', 'head_tracker_node')),
    Topic('/betty/face_image', 'sensor_msgs/msg/Image', (), ('face_edge_node',)),
    Topic('/betty/face_edges', 'sensor_msgs/msg/Image', ('face_edge_node',),
          ('path_planner_node',)),
    Topic('/betty/face_subject', 'sensor_msgs/msg/Image', ('face_edge_node',), ()),
    Topic('/betty/drawing_path', 'nav_msgs/msg/Path', ('path_planner_node',), ('ik_node',)),
    Topic('/betty/joint_trajectory', 'trajectory_msgs/msg/JointTrajectory',
          ('ik_node', 'drum_node'), ('bridge_node', 'sim_node')),
    Topic('/betty/joint_command', 'sensor_msgs/msg/JointState', ('head_tracker_node',),
          ('bridge_node', 'sim_node')),
    Topic('/joint_states', 'sensor_msgs/msg/JointState', ('bridge_node', 'sim_node'),
          ('ik_node', 'head_tracker_node', 'drum_node')),
    Topic('/betty/drum_pattern', 'std_msgs/msg/String', (), ('drum_node',)),
    Topic('/betty/drum_plan', 'std_msgs/msg/String', ('drum_node',), ()),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
          ('face_edge_node', 'path_planner_node', 'ik_node', 'head_tracker_node', 'drum_node',
           'bridge_node', 'sim_node'), ('face_edge_node',)),
)
# The twin also offers, when asked: /camera/image_raw from its head camera (camera_rate_hz > 0)
# and /betty/drum_hits (drums:=true); the robot has the webcam and no hit sensing.


class NodeNotFound(RuntimeError):
    """An executable is not installed where `ros2 run` would look."""


def prefixes() -> list:
    """Install prefixes to search, like ros2 run: AMENT_PREFIX_PATH, then this interpreter's."""
    found = [pathlib.Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
             if p]
    found.append(pathlib.Path(sys.prefix))
    return found


def executable(package: str, name: str) -> pathlib.Path:
    """Path of <prefix>/lib/<package>/<name>, the place `ros2 run package name` runs."""
    for prefix in prefixes():
        candidate = prefix / 'lib' / package / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise NodeNotFound(f'no executable {name!r} of package {package!r} under '
                       f'{[str(p) for p in prefixes()]}; run scripts/setup.sh')


def ros_args(node_name: str = None, params: dict = None, remaps: dict = None) -> list:
    """Command-line arguments `--ros-args -r __node:=... -p k:=v` for a node process."""
    args = ['--ros-args']
    if node_name:
        args += ['-r', f'__node:={node_name}']
    for key, value in (remaps or {}).items():
        args += ['-r', f'{key}:={value}']
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            value = '[' + ','.join(repr(v) if isinstance(v, str) else str(v)
                                   for v in value) + ']'
        args += ['-p', f'{key}:={value}']
    return args


def _die_with_parent() -> None:
    """In the child, before exec: Linux kills it when the job that started it dies, even by
    SIGKILL (prctl PR_SET_PDEATHSIG), so no node outlives its job. SIGKILL, not SIGTERM: a
    node still starting up (rclpy's handler installed, not yet spinning) would take a
    SIGTERM as a shutdown request it never acts on. A job that ends normally has stopped
    its nodes cleanly before, so this only ever fires when the job itself was killed."""
    import ctypes
    pr_set_pdeathsig = 1
    try:
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):       # not Linux: the job's own clean-up stops them
        pass


class NodeProcess:
    """One node run as its own process, its output going to a log file."""

    def __init__(self, package: str, name: str, params: dict = None, log_dir=None,
                 env: dict = None, extra_args: list = None):
        self.package, self.name = package, name
        self.command = [str(executable(package, name))]
        self.command += list(extra_args or []) + ros_args(params=params)
        log_dir = pathlib.Path(log_dir) if log_dir else None
        self.log_path = log_dir / f'{name}.log' if log_dir else None
        self._env = dict(os.environ, PYTHONUNBUFFERED='1', **(env or {}))
        self.process = None
        self._interrupted = False

    def start(self) -> 'NodeProcess':
        out = subprocess.DEVNULL
        if self.log_path:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            out = open(self.log_path, 'w')  # noqa: SIM115 (closed in stop)
        self._out = out
        self.process = subprocess.Popen(self.command, stdout=out, stderr=subprocess.STDOUT,
                                        env=self._env, start_new_session=True,
                                        preexec_fn=_die_with_parent)
        return self

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def interrupt(self) -> None:
        """One SIGINT, as Ctrl-C would (a second one would interrupt the node's clean-up)."""
        if self.alive() and not self._interrupted:
            self.process.send_signal(signal.SIGINT)
            self._interrupted = True

    def stop(self, timeout_s: float = 5.0) -> int:
        """Interrupt once; SIGKILL after timeout_s. Returns the exit code."""
        if self.process is None:
            return 0
        if self.process.poll() is None:
            self.interrupt()
            try:
                self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        if self._out not in (None, subprocess.DEVNULL):
            self._out.close()
        return self.process.returncode

    def log_text(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path else ''


def stop_all(processes, timeout_s: float = 5.0) -> dict:
    """Stop every process (all signalled first, then waited for); name -> exit code."""
    for p in processes:
        p.interrupt()
    deadline = time.monotonic() + timeout_s
    codes = {}
    for p in processes:
        codes[p.name] = p.stop(max(0.1, deadline - time.monotonic()))
    return codes
