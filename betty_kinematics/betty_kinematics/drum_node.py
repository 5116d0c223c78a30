"""drum_node: a drum pattern -> one joint trajectory of both arms that plays it.

Subscribes /betty/drum_pattern (std_msgs/String, reliable): either a path to a pattern file
(one line, no '<': ``.h2song`` Hydrogen XML or the text grid) or the pattern itself (XML or
grid text); and /joint_states (the start pose). For a playable pattern it publishes, in this
order, /betty/drum_plan (std_msgs/String, JSON: every planned note with its beat time on the
trajectory's clock, pad, arm and planned speed) and /betty/joint_trajectory
(trajectory_msgs/JointTrajectory, reliable: the six arm joints, right then left, positions
only, header stamp 0 = start on receipt), plus an OK status on /diagnostics. A pattern that
cannot be read or has notes too close together for the arm that must play them is rejected
whole, before anything is published: first an ERROR status on /diagnostics naming the file
and place, or every infeasible note with the time it needs and the time it has; then
/betty/drum_plan with ``"ok": false`` and the same list; never a trajectory.
Thin ROS adapter: the maths is betty_kinematics.drum_pattern and drum_planner.
"""
import dataclasses
import json
import math
import os
import pathlib
import re

from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from betty_description import default
from betty_kinematics import drum_pattern
from betty_kinematics import drum_planner
from betty_ros import diagnostics
from betty_ros import messages
from betty_ros import node_main
from betty_ros import parameters

STATUS_NAME = 'drum_node: pattern'
HARDWARE_ID = 'betty_arms'
PATTERN_TOPIC = '/betty/drum_pattern'
PLAN_TOPIC = '/betty/drum_plan'
# parameter -> (description, lower bound (exclusive, or inclusive when 0 is allowed), upper)
PARAMETERS = {
    'raise_m': ('hand height above the pad before and after a strike [m]', 0.0, 0.1),
    'strike_speed_m_s': ('downward hand speed at the pad [m/s]', 0.0, 2.0),
    'press_m': ('goal depth below the pad surface [m]', 0.0, 0.03),
    'dwell_s': ('time the goal stays below the surface [s]', None, 0.2),
    'lead_s': ('the goal crosses the surface this long before the beat [s]', None, 0.3),
    'speed_fraction': ("fraction of each servo's no-load speed", 0.0, 1.0),
    'travel_lift_m': ('via point above both raise points between pads [m]', None, 0.1),
    'min_declination_deg': ('forearm below horizontal at the pad [deg]', None, 80.0),
    'pad_margin': ('strike points within this fraction of the pad radius', 0.0, 1.0),
    'rest_s': ('pause between two motions of one arm [s]', None, 0.5),
    'sample_dt_s': ('IK sample spacing along a strike [s]', 0.0, 0.05),
    'lead_in_s': ('extra time before the first note [s]', None, 10.0),
    'clearance_m': ('arm links from torso, board and other pads [m]', None, 0.05),
    'velocity_ref': ('note velocity struck at strike_speed_m_s', 0.0, 1.0),
    'min_speed_fraction': ('softest strike, fraction of strike_speed_m_s', 0.0, 1.0),
    'max_speed_fraction': ('hardest strike, fraction of strike_speed_m_s', 0.0, 3.0),
}


def patterns_dir() -> pathlib.Path:
    """The bundled patterns: the checkout's folder, else share/betty_kinematics/patterns."""
    here = pathlib.Path(__file__).resolve().parents[1] / 'patterns'
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory
        return pathlib.Path(get_package_share_directory('betty_kinematics')) / 'patterns'
    except (ImportError, LookupError):
        return here


PATTERNS_DIR = patterns_dir()
# bounds on one request: beyond them it is refused at once (ERROR) and the node lives
LIMITS = {
    'max_file_bytes': (1 << 20, 'largest pattern file or message [bytes]', 1, 1 << 26),
    'max_notes': (20000, 'most notes in one pattern', 1, 1_000_000),
    'max_pattern_s': (600.0, 'longest pattern [s]', 1.0, 36000.0),
}


def check_parameter(name, value):
    """None if `value` is fine for parameter `name`, else the reason (no side effects)."""
    if name in LIMITS:
        _, _, lo, hi = LIMITS[name]
        kind = float if name == 'max_pattern_s' else int
        if isinstance(value, bool) or not isinstance(value, kind) \
                or not math.isfinite(value) or not lo <= value <= hi:
            return f'{name} must be a number in [{lo}, {hi}], got {value!r}'
        return None
    if name == 'pattern_dirs':
        if not all(isinstance(d, str) for d in value):
            return f'{name} must be a list of folder names, got {value!r}'
        return None
    if name == 'start_from_joint_states':
        return None if isinstance(value, bool) else f'{name} must be a bool, got {value!r}'
    if name == 'instrument_map':
        try:
            parse_mapping([e for e in value if e])
        except ValueError as exc:
            return str(exc)
        return None
    if name not in PARAMETERS:
        return None
    _, lo, hi = PARAMETERS[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        return f'{name} must be a finite number, got {value!r}'
    if (lo is None and not 0.0 <= value <= hi) or (lo is not None and not lo < value <= hi):
        bounds = f'[0, {hi}]' if lo is None else f'({lo}, {hi}]'
        return f'{name} must be in {bounds}, got {value!r}'
    return None


def parse_mapping(entries) -> dict:
    """['Cowbell=snare', '9=kick'] -> {'Cowbell': 'snare', 9: 'kick'} (instrument name or
    Hydrogen id -> pad); ValueError naming a bad entry."""
    out = {}
    for entry in entries or []:
        if not isinstance(entry, str) or entry.count('=') != 1:
            raise ValueError(f"instrument_map entry {entry!r}: expected 'INSTRUMENT=PAD'")
        key, pad = (s.strip() for s in entry.split('='))
        if not key or not pad:
            raise ValueError(f"instrument_map entry {entry!r}: expected 'INSTRUMENT=PAD'")
        out[int(key) if key.isdigit() else key] = pad
    return out


def allowed_file(path_text: str, folders) -> pathlib.Path:
    """The file a request names, if it lies below one of `folders` (symbolic links
    followed); PatternError otherwise, naming the file and the folders, never its content."""
    path = pathlib.Path(path_text).expanduser()
    real = pathlib.Path(os.path.realpath(path))
    roots = [pathlib.Path(os.path.realpath(pathlib.Path(f).expanduser())) for f in folders if f]
    if not any(real == r or r in real.parents for r in roots):
        raise drum_pattern.PatternError(
            f'{path}: outside the folders drum_node may read ({", ".join(map(str, roots))}; '
            'parameter pattern_dirs)')
    return real


def read_request(text: str, kit, mapping, folders=(PATTERNS_DIR, '.'),
                 max_bytes: int = 1 << 20, max_notes: int | None = None):
    """The pattern a /betty/drum_pattern message asks for (a file path or the pattern)."""
    if len(text.encode('utf-8', 'replace')) > max_bytes:
        raise drum_pattern.PatternError(f'<message>: larger than {max_bytes} bytes')
    if names_a_file(text):
        return drum_pattern.load(allowed_file(text.strip(), folders), kit, mapping, max_bytes,
                                 max_notes)
    return drum_pattern.parse(text, kit, mapping, '<message>', max_notes)


def names_a_file(text: str) -> bool:
    """Is a request a file path (one line, not XML, not a grid), or the pattern itself?"""
    stripped = text.strip()
    return bool(stripped) and '\n' not in stripped and not stripped.startswith('<') \
        and not stripped.lower().startswith('bpm')


_QUOTED = re.compile(r"'[^']*'" + r'|"[^"]*"')


def redact(message: str) -> str:
    """A pattern error without what the file said: quoted text (instrument names, lines,
    values read from it) becomes '...', so a diagnostic names file, line and reason only."""
    return _QUOTED.sub("'...'", message)


def plan_json(pattern, plan) -> str:
    return json.dumps({
        'ok': plan.ok, 'source': pattern.source, 'bpm': pattern.bpm, 'swing': pattern.swing,
        'offset_s': plan.offset_s, 'lead_s': plan.params.lead_s,
        'duration_s': plan.duration_s, 'joint_names': list(plan.joint_names),
        'notes': [{'index': s.index, 't_s': round(s.t_s, 6), 'pattern_t_s': s.note.t_s,
                   'pad': s.pad, 'arm': s.arm, 'speed_m_s': s.speed_m_s,
                   'velocity': s.note.velocity, 'instrument': s.note.instrument,
                   'source': s.note.source,
                   'point_m': [round(float(v), 5) for v in s.point_m]}
                  for s in plan.strikes],
        'infeasible': [{'index': b.index, 'pattern_t_s': b.note.t_s, 'pad': b.note.pad,
                        'reason': b.reason, 'needed_s': _finite(b.needed_s),
                        'available_s': _finite(b.available_s), 'source': b.note.source,
                        'message': str(b)} for b in plan.infeasible]})


def _finite(x):
    return round(float(x), 6) if math.isfinite(x) else None


class DrumNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('drum_node', **node_kwargs)
        defaults = drum_planner.StrikeParams()
        for name, (text, _, _) in PARAMETERS.items():
            self.declare_parameter(name, float(getattr(defaults, name)),
                                   ParameterDescriptor(description=text))
        self.declare_parameter('start_from_joint_states', True, ParameterDescriptor(
            description='start from the last /joint_states pose (else from pose home)'))
        self.declare_parameter('instrument_map', [''], ParameterDescriptor(
            description="extra instrument -> pad mapping, entries 'NAME=pad' or 'ID=pad'"))
        self.declare_parameter('pattern_dirs', [str(PATTERNS_DIR), '.'], ParameterDescriptor(
            description='folders whose files (and their subfolders) a pattern path may name'))
        for name, (default_value, text, _, _) in LIMITS.items():
            self.declare_parameter(name, default_value, ParameterDescriptor(description=text))
        for name in [*PARAMETERS, *LIMITS, 'start_from_joint_states', 'instrument_map',
                     'pattern_dirs']:
            error = check_parameter(name, self.get_parameter(name).value)
            if error:
                raise ValueError(error)
        self.add_on_set_parameters_callback(parameters.parameter_guard(check_parameter))

        self.model = default()
        self.kit = self.model.drum_kit()
        self.joint_names = (self.model.arm_joint_names('right')
                            + self.model.arm_joint_names('left'))
        self._q_now = None
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.traj_pub = self.create_publisher(JointTrajectory, '/betty/joint_trajectory',
                                              reliable)
        self.plan_pub = self.create_publisher(String, PLAN_TOPIC, reliable)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(String, PATTERN_TOPIC, self._on_pattern, reliable)
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 10)
        self.get_logger().info(f'ready: {PATTERN_TOPIC} -> /betty/joint_trajectory, pads '
                               f'{", ".join(self.kit.pad_names)}')

    # -- parameters ------------------------------------------------------------------------
    def strike_params(self) -> drum_planner.StrikeParams:
        return drum_planner.StrikeParams(**{
            f.name: float(self.get_parameter(f.name).value)
            for f in dataclasses.fields(drum_planner.StrikeParams)})

    def mapping(self) -> dict:
        return parse_mapping([e for e in self.get_parameter('instrument_map').value if e])

    # -- callbacks ---------------------------------------------------------------------------
    def _on_joint_states(self, msg: JointState):
        q = messages.joint_positions(msg, self.joint_names)
        if q is not None:
            self._q_now = q

    def _on_pattern(self, msg: String):
        try:
            pattern = read_request(msg.data, self.kit, self.mapping(),
                                   self.get_parameter('pattern_dirs').value,
                                   self.get_parameter('max_file_bytes').value,
                                   self.get_parameter('max_notes').value)
        except drum_pattern.PatternError as err:
            # a file's content never goes out (the message's own text may: its sender wrote it)
            text = redact(str(err)) if names_a_file(msg.data) else str(err)
            self._reject(f'pattern rejected: {text}', {'reason': 'bad_pattern',
                                                       'error': text})
            return
        if self._too_big(pattern):
            return
        start = self._q_now if self.get_parameter('start_from_joint_states').value else None
        plan = drum_planner.plan(pattern, self.model, self.strike_params(), start_q=start)
        if not plan.ok:
            first = plan.infeasible[0]
            self._reject(f'pattern rejected, nothing played: {plan.report()}', {
                'reason': 'infeasible_notes', 'source': pattern.source,
                'infeasible': len(plan.infeasible), 'notes': len(pattern.notes),
                'first_note': first.index, 'first_needed_s': _finite(first.needed_s),
                'first_available_s': _finite(first.available_s)})
            self.plan_pub.publish(String(data=plan_json(pattern, plan)))
            return
        self.plan_pub.publish(String(data=plan_json(pattern, plan)))
        self.traj_pub.publish(self._to_msg(plan))
        self._q_now = plan.q_rad[-1].copy()
        text = f'{pattern.source}: {plan.report()}'
        self.get_logger().info(text)
        self._diagnose(DiagnosticStatus.OK, text, {
            'source': pattern.source, 'notes': len(plan.strikes), 'bpm': pattern.bpm,
            'swing': pattern.swing, 'points': len(plan.t_s),
            'duration_s': f'{plan.duration_s:.3f}', 'offset_s': f'{plan.offset_s:.3f}'})

    def _too_big(self, pattern) -> bool:
        """Refuse a pattern over max_notes or max_pattern_s before planning (True: refused):
        planning samples the whole pattern, so a huge one would take the node down."""
        notes, duration_s = len(pattern.notes), float(pattern.duration_s)
        max_notes = self.get_parameter('max_notes').value
        max_s = self.get_parameter('max_pattern_s').value
        if notes <= max_notes and math.isfinite(duration_s) and duration_s <= max_s:
            return False
        self._reject(f'pattern rejected: {pattern.source}: {notes} notes over '
                     f'{duration_s:.0f} s; the limits are max_notes {max_notes} and '
                     f'max_pattern_s {max_s:g}', {'reason': 'too_big', 'notes': notes,
                                                  'duration_s': round(duration_s, 3)})
        return True

    def _reject(self, text, values):
        self.get_logger().error(text)
        self._diagnose(DiagnosticStatus.ERROR, text, values)

    def _diagnose(self, level, message, values):
        self.diag_pub.publish(diagnostics.node_array(self, level, STATUS_NAME, HARDWARE_ID,
                                                    message, values))

    def _to_msg(self, plan) -> JointTrajectory:
        return messages.trajectory_msg(plan.joint_names, plan.t_s, plan.q_rad)


def main(args=None):
    node_main.run(DrumNode, args)


if __name__ == '__main__':
    main()
