"""drum_node in-process (topics, rejection before publishing, parameters) and as a process."""
import json
import pathlib
import time

from betty_kinematics.drum_node import PATTERN_TOPIC
from betty_kinematics.drum_node import PLAN_TOPIC
from betty_kinematics.drum_node import STATUS_NAME
from betty_kinematics.drum_node import DrumNode
from betty_kinematics.drum_node import parse_mapping
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.qos import ReliabilityPolicy
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from betty_description import default
import betty_kinematics as bk
from betty_ros import testing

M = default()
PATTERNS = pathlib.Path(__file__).resolve().parent.parent / 'patterns'


class Rig(testing.Rig):
    """The node under test and a probe node that feeds and records its topics."""

    def __init__(self, **params):
        super().__init__(DrumNode(parameter_overrides=[Parameter(k, value=v)
                                                       for k, v in params.items()]),
                         probe_name='drum_probe', timeout_s=10.0, step_s=0.02)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.events = []            # ('traj' | 'plan' | 'diag', msg) in arrival order
        self.probe.create_subscription(JointTrajectory, '/betty/joint_trajectory',
                                       lambda m: self.events.append(('traj', m)), reliable)
        self.probe.create_subscription(String, PLAN_TOPIC,
                                       lambda m: self.events.append(('plan', m)), reliable)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                       lambda m: self.events.append(('diag', m)), 10)
        self.pub = self.probe.create_publisher(String, PATTERN_TOPIC, reliable)
        assert self.spin_until(lambda: self.pub.get_subscription_count() > 0)

    def of(self, kind):
        return [m for k, m in self.events if k == kind]

    def statuses(self):
        return [s for arr in self.of('diag') for s in arr.status if s.name == STATUS_NAME]



@pytest.fixture
def rig(ros):
    r = Rig(start_from_joint_states=False)
    yield r
    r.close()


def test_pattern_file_becomes_one_trajectory_of_both_arms(rig):
    rig.pub.publish(String(data=str(PATTERNS / 'rock_beat_100.h2song')))
    assert rig.spin_until(lambda: rig.of('traj') and rig.of('plan') and rig.statuses())
    msg = rig.of('traj')[0]
    assert list(msg.joint_names) == M.arm_joint_names('right') + M.arm_joint_names('left')
    q = np.array([p.positions for p in msg.points])
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                  for p in msg.points])
    assert q.shape[1] == 6 and t[0] == 0.0 and (np.diff(t) > 0).all()
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert (speed <= M.max_speeds_rad_s(list(msg.joint_names)) * (1 + 1e-6)).all()
    # the plan names every note with its beat on the trajectory's clock
    plan = json.loads(rig.of('plan')[0].data)
    assert plan['ok'] and plan['bpm'] == 100 and len(plan['notes']) == 48
    lead = plan['lead_s']
    for note in plan['notes']:
        assert note['t_s'] == pytest.approx(plan['offset_s'] + note['pattern_t_s'])
        cols = slice(0, 3) if note['arm'] == 'right' else slice(3, 6)
        qk = [np.interp(note['t_s'] - lead, t, q[:, j]) for j in range(cols.start, cols.stop)]
        xz = bk.fk(np.array(qk), note['arm'])[[0, 2]]
        assert np.allclose(xz, np.array(note['point_m'])[[0, 2]], atol=1e-3)
    assert rig.statuses()[-1].level == DiagnosticStatus.OK


def test_text_grid_in_the_message_itself(rig):
    rig.pub.publish(String(data='bpm 90\nkick x...\nhihat x.x.\n'))
    assert rig.spin_until(lambda: rig.of('traj') and rig.of('plan'))
    plan = json.loads(rig.of('plan')[0].data)
    assert sorted(n['pad'] for n in plan['notes']) == ['hihat', 'hihat', 'kick']


def test_unplayable_roll_is_reported_and_nothing_is_played(rig):
    rig.pub.publish(String(data=str(PATTERNS / 'fast_roll.txt')))
    assert rig.spin_until(lambda: rig.statuses())
    rig.spin_until(lambda: False, timeout_s=0.3)
    assert not rig.of('traj')
    status = rig.statuses()[-1]
    assert status.level == DiagnosticStatus.ERROR
    assert 'too close' in status.message and 'needs' in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['reason'] == 'infeasible_notes' and int(values['infeasible']) > 0
    assert float(values['first_needed_s']) > float(values['first_available_s'])
    plan = json.loads(rig.of('plan')[0].data)
    assert not plan['ok'] and len(plan['infeasible']) == int(values['infeasible'])
    assert len(plan['infeasible']) + len(plan['notes']) == 16


@pytest.mark.parametrize('data, words', [
    ('/no/such/pattern.h2song', 'outside the folders drum_node may read'),
    (str(PATTERNS / 'no_such.h2song'), 'cannot open'),
    ('bpm 1000\nkick x\n', 'impossible tempo'),
    ('<song><bpm>100</bpm>', 'bad XML at line 1'),
    ('bpm 100\ncowbell x\n', 'unknown instrument "cowbell"'),
])
def test_bad_patterns_are_rejected_naming_the_place(rig, data, words):
    rig.pub.publish(String(data=data))
    assert rig.spin_until(lambda: rig.statuses())
    status = rig.statuses()[-1]
    assert status.level == DiagnosticStatus.ERROR and words in status.message
    assert not rig.of('traj') and not rig.of('plan')


def test_instrument_map_parameter(ros):
    r = Rig(start_from_joint_states=False, instrument_map=['Cowbell=snare'])
    try:
        r.pub.publish(String(data='bpm 100\ncowbell x\n'))
        assert r.spin_until(lambda: r.of('plan'))
        assert json.loads(r.of('plan')[0].data)['notes'][0]['pad'] == 'snare'
        result = r.node.set_parameters([Parameter('strike_speed_m_s', value=-1.0)])
        assert not result[0].successful and 'strike_speed_m_s' in result[0].reason
        result = r.node.set_parameters([Parameter('instrument_map', value=['oops'])])
        assert not result[0].successful
    finally:
        r.close()
    assert parse_mapping(['9=kick', 'Tom Low = tom']) == {9: 'kick', 'Tom Low': 'tom'}


def test_process_exits_zero_on_sigint(ros):
    code, seconds, out = testing.run_node_and_interrupt(
        None, 'betty_kinematics.drum_node', 'drum_node', second_sigint_s=0.05)
    assert code == 0, out
    assert seconds < 5.0 and 'Traceback' not in out



def _refused_within_2_s(rig, data):
    """Send a request; -> the ERROR status, asserting it came within 2 s."""
    before = len(rig.statuses())
    t0 = time.monotonic()
    rig.pub.publish(String(data=data))
    assert rig.spin_until(lambda: len(rig.statuses()) > before, 10.0)
    took_s = time.monotonic() - t0
    status = rig.statuses()[-1]
    assert status.level == DiagnosticStatus.ERROR and took_s < 2.0, (took_s, status.message)
    assert not rig.of('traj')
    return status


def _text_of(status) -> str:
    return status.message + ' '.join(kv.value for kv in status.values)


@pytest.mark.parametrize('path, words', [('/proc/self/environ', 'outside the folders'),
                                         ('/etc/shadow', 'outside the folders'),
                                         ('/dev/zero', 'outside the folders')])
def test_files_outside_the_allowed_folders_are_refused_unread(rig, path, words):
    import os
    status = _refused_within_2_s(rig, path)
    assert words in status.message
    assert os.environ.get('PATH', 'x') not in _text_of(status)


def test_a_fifo_a_device_and_a_big_file_are_refused_and_nothing_leaks(ros, tmp_path):
    import os
    fifo = tmp_path / 'pattern.fifo'
    os.mkfifo(fifo)
    secret = tmp_path / 'secret.txt'
    secret.write_text('root:$y$j9T$SECRETHASH:19000:0:99999:7:::\n')
    big = tmp_path / 'big.txt'
    big.write_bytes(b'x' * 2_000_000)
    rig = Rig(start_from_joint_states=False, pattern_dirs=[str(tmp_path), '/dev', str(PATTERNS)])
    try:
        assert 'not a regular file' in _refused_within_2_s(rig, str(fifo)).message
        assert 'not a regular file' in _refused_within_2_s(rig, '/dev/zero').message
        assert 'larger than' in _refused_within_2_s(rig, str(big)).message
        status = _refused_within_2_s(rig, str(secret))
        assert 'SECRETHASH' not in _text_of(status) and '$y$' not in _text_of(status)
        assert 'secret.txt' in status.message          # the name and the reason, only
        rig.pub.publish(String(data=str(PATTERNS / 'rock_beat_100.h2song')))
        assert rig.spin_until(lambda: rig.of('traj'), 30.0)    # and the node lives
    finally:
        rig.close()


def test_huge_patterns_are_refused_before_planning(rig):
    assert 'repeat' in _refused_within_2_s(rig, 'bpm 100\nrepeat 100000000\nkick x...\n').message
    assert 'max_notes' in _refused_within_2_s(rig, 'bpm 100\nkick ' + 'x' * 1_000_000).message
    song = (PATTERNS / 'rock_beat_100.h2song').read_text().replace(
        '<size>192</size>', '<size>240000000000</size>', 1)
    assert 'max_pattern_s' in _refused_within_2_s(rig, song).message
