"""What every `betty` job (draw, drum, track) does the same way while it follows the graph.

Stage failures with an exit code, reading DiagnosticStatus values, spinning until a condition
holds while watching the node processes, asking again for an unanswered message, the
discovery check, and the progress line.
"""
from __future__ import annotations

import sys
import time

import rclpy

from betty_bringup import report as rep


class StageFailed(Exception):
    """A stage of a job cannot go on; `code` is the job's exit code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


def diagnostic_values(status) -> dict:
    """A DiagnosticStatus's key/values, numbers as floats and the rest as text."""
    out = {}
    for kv in status.values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            out[kv.key] = kv.value
    return out


def diagnostic_level(status) -> int:
    """0 OK, 1 WARN, 2 ERROR, 3 STALE (the level arrives as bytes in rclpy)."""
    level = status.level
    return int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)


def spin_until(node, condition, timeout_s, procs, on_tick=None) -> bool:
    """Spin until condition() is true (-> True) or timeout_s passes (-> False); raise
    StageFailed if one of the node processes exits meanwhile."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return False
        dead = [p for p in procs if not p.alive()]
        if dead:
            p = dead[0]
            raise StageFailed(rep.EXIT_FAILED, f'{p.name} exited with code '
                              f'{p.process.returncode}; its log: {p.log_path}')
        rclpy.spin_once(node, timeout_sec=0.05)
        if on_tick:
            on_tick()
    return True


def call(node, client, request, procs, tries: int = 4, per_try_s: float = 15.0):
    """Call a service and wait for the answer (-> the response, or None if none came).

    A request sent before the server has matched this client's reply reader can go
    unanswered (discovery is pairwise), so it is sent again, up to `tries` times; use it for
    idempotent services only (save, reset).
    """
    for _ in range(tries):
        future = client.call_async(request)
        if spin_until(node, future.done, per_try_s, procs):
            return future.result()
    return None


def link_up(link: dict) -> bool:
    """A hardware node's link status values (DiagnosticStatus values; none yet = up)."""
    return link.get('connected', 1.0) not in (0.0, 'False', 'false')


class AskAgain:
    """Sends a message again when the node that should take it gives no sign of it.

    Discovery is pairwise: a reliable, volatile message published before its subscriber has
    matched the publisher is lost, and this job's own view of the graph cannot tell. Call
    tick(answered) while waiting: once `wait_s` passes after the last send without an
    answer, `send` is called again (at most `tries` times in all; `allowed` False skips a
    round, e.g. while the robot link is down). The receiver must treat a copy as harmless:
    use it only where an unanswered message means it was not taken.
    """

    def __init__(self, send, wait_s: float = 5.0, tries: int = 4, clock=time.monotonic,
                 what: str = ''):
        self.send, self.wait_s, self.tries, self.clock = send, wait_s, tries, clock
        self.what = what                    # named on stderr at each new send
        self.sent = 1                       # the first send happened elsewhere
        self.last_s = clock()

    def tick(self, answered: bool, allowed: bool = True) -> bool:
        """True if the message was sent again now."""
        now = self.clock()
        if answered or now - self.last_s < self.wait_s:
            return False
        self.last_s = now
        if not allowed or self.sent >= self.tries:
            return False
        self.sent += 1
        if self.what:
            print(f'betty: no sign of {self.what} after {self.wait_s:g} s: sending it again',
                  file=sys.stderr)
        self.send()
        return True


def endpoints_missing(node, wanted) -> list:
    """wanted: (topic, 'pub' | 'sub', node name) triples; -> those not discovered yet."""
    missing = []
    for topic, kind, name in wanted:
        infos = (node.get_subscriptions_info_by_topic(topic) if kind == 'sub'
                 else node.get_publishers_info_by_topic(topic))
        if name not in {i.node_name for i in infos}:
            missing.append(f'{name} {kind} {topic}')
    return missing


class Progress:
    """Progress on stderr: a redrawn line on a terminal, a line per step otherwise."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.tty = stream.isatty()
        self.last = ('', -1)

    def show(self, stage, fraction, eta_s=None, wall_left_s=None):
        """eta_s: robot seconds left; wall_left_s: wall-clock seconds left."""
        line = rep.progress_line(stage, fraction, eta_s, wall_left_s=wall_left_s)
        if self.tty:
            self.stream.write('\r' + line)
        else:
            step = int(fraction * 10)
            if (stage, step) == self.last:
                return
            self.last = (stage, step)
            self.stream.write(line + '\n')
        self.stream.flush()

    def stage_done(self, stage, wall_s):
        """A stage is over: a line of its own with the wall time it took."""
        line = rep.stage_line(stage, wall_s)
        self.stream.write(('\r\033[K' if self.tty else '') + line + '\n')
        self.stream.flush()
        self.last = ('', -1)

    def done(self):
        if self.tty:
            self.stream.write('\n')


def writable_folder_problem(out) -> str:
    """'' if `out` is (made) a folder this job can write in, else the one-line reason."""
    import tempfile
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        return f'cannot write to --out {out}: {exc.strerror or exc}'
    return ''


RECORDING = 'run.mcap'
RECORD_IMAGE_RATE_HZ = 2.0   # camera-size images in the recording, each topic [Hz]
RECORDER_WAIT_S = 30.0
VIEW_PORT = 8765             # the live view's WebSocket port (Foxglove's default)


def observer_options(args) -> dict:
    """run_job's recording and live-view arguments from a job's command line."""
    return {'record': getattr(args, 'record', True),
            'record_image_rate_hz': getattr(args, 'record_image_rate_hz', RECORD_IMAGE_RATE_HZ),
            'view_port': getattr(args, 'view_port', VIEW_PORT) if getattr(args, 'view', False)
            else None}


def observers(record: bool, view_port) -> list:
    """The nodes that only watch the graph (recorder_node, live_view_node), by name."""
    return (['recorder_node'] if record else []) + (
        ['live_view_node'] if view_port is not None else [])


def observer_names(args) -> list:
    options = observer_options(args)
    return observers(options['record'], options['view_port'])


def port_problem(port: int, host: str = '127.0.0.1') -> str:
    """'' if a server can listen on host:port now, else the one-line reason."""
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            return (f'--view-port {port}: cannot listen on {host}:{port} ({exc.strerror}); '
                    'is another live view running? choose another port')
    return ''


DOMAIN_RANGE = range(150, 231)     # DDS domains the jobs pick from (0-232 are valid)


def claim_domain(requested=None, lock_dir='/tmp'):
    """A ROS domain of this job's own -> (domain id, lock to keep open while it runs).

    `requested` (a user's --ros-domain-id, e.g. to reach nodes on another machine) is taken
    as is. Otherwise the first domain of DOMAIN_RANGE, in random order, whose lock file no
    other running job holds (flock; the lock goes with the process, even on SIGKILL).
    """
    import fcntl
    import os
    import random
    if requested is not None:
        return int(requested), None
    for domain in random.sample(list(DOMAIN_RANGE), len(DOMAIN_RANGE)):
        lock = open(os.path.join(lock_dir, f'betty-ros-domain-{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain, lock
    raise StageFailed(rep.EXIT_FAILED, f'every ROS domain {DOMAIN_RANGE.start}-'
                      f'{DOMAIN_RANGE.stop - 1} is in use by another betty job')


def serial_port_problem(port: str) -> str:
    """'' if `port` may be a serial port here, else the reason: a device path that does not
    exist is refused at once (a pyserial URL such as loop:// or socket:// is left to the
    bridge, which reports its link)."""
    import os
    if '://' in port:
        return ''
    if not os.path.exists(port):
        return f'serial port {port} does not exist (is the CM-2+ plugged in?)'
    return ''


class Terminated(Exception):
    """SIGTERM arrived: the job stops its nodes and exits 143."""


def _on_sigterm(signum, frame):
    raise Terminated()


def run_job(name: str, out, report: dict, report_file: str, stale, node_specs, make_watcher,
            body, progress: Progress | None = None, before_start=None,
            domain_id=None, record: bool = True,
            record_image_rate_hz: float = RECORD_IMAGE_RATE_HZ, view_port=None) -> tuple:
    """The skeleton of every `betty` job; -> (exit code, one-line reason).

    name: 'draw', 'drum' or 'track' (the exit-code reasons, rep.exit_reason);
    out: the output folder (created; the `stale` files of an earlier run removed);
    node_specs: [(package, executable, {parameter: value})], each started as its own process
    as `ros2 run` would, logs in out/logs; make_watcher(): the job's own rclpy node;
    body(watcher, procs) -> (code, reason), may raise StageFailed.
    Ctrl-C (130), SIGTERM (143) and an external shutdown end the body; every node started
    is stopped, and `report` (with exit, node exit codes, wall time) is written to
    out/report_file, whatever happened. The job's graph runs in a ROS domain of its own
    (`claim_domain`; `domain_id` to choose it), so concurrent jobs never see each other.
    record: recorder_node (started first) writes every topic into out/run.mcap; view_port:
    live_view_node serves the graph to the Foxglove app on ws://localhost:view_port. The body
    starts once these have subscribed to /joint_states (or after RECORDER_WAIT_S, a WARN).
    """
    import os
    import signal

    from rclpy.executors import ExternalShutdownException

    from betty_bringup import graph
    from betty_ros import node_main
    problem = writable_folder_problem(out)
    if problem:
        return rep.EXIT_BAD_ARGUMENTS, problem
    if record:
        node_specs = [('betty_bringup', 'recorder_node', {
            'path': str(out / RECORDING), 'image_rate_hz': float(record_image_rate_hz)})
        ] + list(node_specs)
        stale = (*stale, RECORDING)
        report['recording'] = str(out / RECORDING)
    if view_port is not None:
        problem = port_problem(view_port)
        if problem:
            return rep.EXIT_BAD_ARGUMENTS, problem
        node_specs = [('betty_bringup', 'live_view_node', {'port': int(view_port)})
                      ] + list(node_specs)
        report['live_view'] = f'ws://localhost:{int(view_port)}'
        print(f'betty {name}: live view on {report["live_view"]} (Foxglove app: Open '
              'connection, Foxglove WebSocket)', file=sys.stderr)
    for stale_name in stale:
        (out / stale_name).unlink(missing_ok=True)
    if before_start is not None:
        before_start()
    os.environ.setdefault('MUJOCO_GL', 'egl')       # the twin renders offscreen
    try:
        domain, domain_lock = claim_domain(domain_id)
    except StageFailed as exc:
        return exc.code, str(exc)
    os.environ['ROS_DOMAIN_ID'] = str(domain)       # the nodes' and this process's graph
    report['ros_domain_id'] = domain
    t0 = time.monotonic()
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    procs = [graph.NodeProcess(pkg, exe, params=params, log_dir=out / 'logs')
             for pkg, exe, params in node_specs]
    watcher = None
    code, reason = rep.EXIT_FAILED, 'not run'
    try:
        for p in procs:
            p.start()
        rclpy.init()
        watcher = make_watcher()
        watching = [('/joint_states', 'sub', n) for n in observers(record, view_port)]
        if watching and not spin_until(watcher, lambda: not endpoints_missing(
                watcher, watching), RECORDER_WAIT_S, procs):
            print(f'betty {name}: WARN {", ".join(endpoints_missing(watcher, watching))} not '
                  f'seen after {RECORDER_WAIT_S:g} s; the recording or the live view may miss '
                  'the start', file=sys.stderr)
        code, reason = body(watcher, procs)
    except StageFailed as exc:
        code, reason = exc.code, str(exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        code, reason = rep.EXIT_INTERRUPTED, rep.exit_reason(name, rep.EXIT_INTERRUPTED)
    except Terminated:
        code, reason = rep.EXIT_TERMINATED, rep.exit_reason(name, rep.EXIT_TERMINATED)
    except Exception:
        if not node_main.stopped():
            raise
        # Ctrl-C shut the context down in the middle of a callback (see node_main)
        code, reason = rep.EXIT_INTERRUPTED, rep.exit_reason(name, rep.EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)   # clean-up is not interrupted
        if progress is not None:
            progress.done()
        if watcher is not None:
            watcher.destroy_node()
        rclpy.try_shutdown()
        report['node_exit_codes'] = graph.stop_all(procs)
        report['node_pids'] = {p.name: p.process.pid for p in procs if p.process is not None}
        report['wall_s'] = time.monotonic() - t0
        report['exit'] = {'code': code, 'reason': reason}
        rep.write_report(out / report_file, report)
        signal.signal(signal.SIGTERM, previous)
        if domain_lock is not None:
            domain_lock.close()
    return code, reason
