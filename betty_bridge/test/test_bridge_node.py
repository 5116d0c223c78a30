"""bridge_node in-process against FakeFirmware (a test double of the CM-2+ on a pty).

The real firmware in simavr is the subject of tests/test_bridge_sil.py; here the node's ROS
side: topics, parameters, rejection of bad input, diagnostics, link loss.
"""

from betty_bridge.bridge_node import BridgeNode
from diagnostic_msgs.msg import DiagnosticArray
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from betty_description import commands
from betty_description import default
from betty_ros import messages
from betty_ros import testing

M = default()
ENC = commands.Encoder(M)


@pytest.fixture(scope='module')
def ros():
    yield from testing.default_context()


class Rig(testing.Rig):
    """The node under test, a probe node, and the topics between them."""

    def __init__(self, port, **params):
        overrides = [Parameter('port', value=str(port)),
                     Parameter('diagnostics_period_s', value=0.2)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        super().__init__(BridgeNode(parameter_overrides=overrides), probe_name='bridge_probe',
                         timeout_s=5.0, step_s=0.02)
        self.joint_states, self.diags = [], []
        self.probe.create_subscription(JointState, '/joint_states', self.joint_states.append,
                                       10)
        self.probe.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.traj_pub = self.probe.create_publisher(JointTrajectory, '/betty/joint_trajectory',
                                                    10)
        self.cmd_pub = self.probe.create_publisher(JointState, '/betty/joint_command', 10)

    def status(self, name):
        for arr in reversed(self.diags):
            for s in arr.status:
                if s.name == name:
                    return {kv.key: kv.value for kv in s.values}
        return None



@pytest.fixture
def rig(ros, fake_firmware):
    r = Rig(fake_firmware.link_path)
    assert r.spin_until(lambda: r.joint_states), 'no /joint_states from the bridge'
    yield r
    r.close()


def trajectory(names, points):
    """[(t_s, positions)] -> JointTrajectory of `names` (no velocities)."""
    return messages.trajectory_msg(names, [t for t, _ in points], [q for _, q in points])


def test_trajectory_reaches_the_servos_and_progress_is_reported(rig, fake_firmware):
    target = -1.2
    rig.traj_pub.publish(trajectory(['r_elbow'], [(0.3, [-1.4]), (0.6, [target])]))
    i = M.joint_names.index('r_elbow')
    goal = int(np.rint(M.rad_to_position([target] * 10)[i]))
    assert rig.spin_until(lambda: fake_firmware.positions[i] == goal)
    assert rig.spin_until(lambda: (rig.status('bridge/trajectory') or {}).get('done') == 'true')
    st = rig.status('bridge/trajectory')
    assert float(st['progress']) == 1.0 and float(st['eta_s']) == 0.0
    # joints not commanded held the positions they reported at start
    start = fake_firmware.sync_writes()[0][1].positions
    last = fake_firmware.sync_writes()[-1][1].positions
    assert [a for k, a in enumerate(last) if k != i] == [a for k, a in enumerate(start)
                                                           if k != i]


def test_joint_states_carry_positions_and_efforts(rig, fake_firmware):
    i = M.joint_names.index('r_shoulder_lateral')
    fake_firmware.loads[i] = 300 | 0x400           # CW load on a +1 joint
    n = len(rig.joint_states)
    assert rig.spin_until(lambda: len(rig.joint_states) > n + 2)
    msg = rig.joint_states[-1]
    assert list(msg.name) == M.joint_names
    assert msg.effort[i] == pytest.approx(-300 / 1023 * 5.3)
    want = ENC.positions_to_rad(fake_firmware.positions)
    assert np.allclose(msg.position, want, atol=1e-9)


def test_invalid_command_is_rejected_counted_and_nothing_moves(rig, fake_firmware):
    before = list(fake_firmware.positions)
    cmd = JointState()
    cmd.name = ['head_pan', 'r_elbow']
    cmd.position = [0.2, float('nan')]
    rig.cmd_pub.publish(cmd)
    rig.traj_pub.publish(trajectory(['head_pan'], [(0.01, [1.3])]))     # too fast
    assert rig.spin_until(
        lambda: (rig.status('bridge/commands') or {}).get('rejected_messages') == '2')
    rig.spin_until(lambda: False, 0.3)
    assert fake_firmware.positions == before


def test_direct_command_is_sent_at_once(rig, fake_firmware):
    cmd = JointState()
    cmd.name = ['head_tilt']
    cmd.position = [0.3]
    cmd.velocity = [0.5]
    rig.cmd_pub.publish(cmd)
    i = M.joint_names.index('head_tilt')
    goal = int(np.rint(M.rad_to_position([0.3] * 10)[i]))
    assert rig.spin_until(lambda: fake_firmware.positions[i] == goal)
    last = fake_firmware.sync_writes()[-1][1]
    assert last.speed == ENC.speed_units(0.5)


def test_parameters_are_validated(rig):
    res = rig.node.set_parameters([Parameter('protocol', value='paper9')])
    assert not res[0].successful and 'paper9' in res[0].reason
    res = rig.node.set_parameters([Parameter('on_invalid', value='ignore')])
    assert not res[0].successful
    res = rig.node.set_parameters([Parameter('rate_hz', value=-1.0)])
    assert not res[0].successful
    assert rig.node.set_parameters([Parameter('protocol', value='paper8')])[0].successful
    assert rig.node.core.settings.protocol == 'paper8'


def test_paper8_stream(ros, fake_firmware):
    r = Rig(fake_firmware.link_path, protocol='paper8')
    try:
        assert r.spin_until(lambda: len(fake_firmware.sync_writes()) > 3)
        assert all(f.cmd == 0x01 for _, f in fake_firmware.sync_writes())
    finally:
        r.close()


def test_unplugged_link_drops_commands_and_recovers(rig, fake_firmware):
    fake_firmware.close()
    assert rig.spin_until(lambda: rig.node.link.state == 'disconnected')
    rig.traj_pub.publish(trajectory(['head_pan'], [(1.0, [0.5])]))
    assert rig.spin_until(
        lambda: (rig.status('bridge/commands') or {}).get('dropped_while_disconnected') == '1')
    assert rig.status('bridge/link')['link_state'] == 'disconnected'
    assert rig.status('bridge/link')['connected'] == 'false'
    fake_firmware.open()
    n = len(fake_firmware.sync_writes())
    assert rig.spin_until(lambda: len(fake_firmware.sync_writes()) > n + 5)
    i = M.joint_names.index('head_pan')
    # the trajectory sent while down was not replayed: head pan stays where it was
    assert all(f.positions[i] == 512 for _, f in fake_firmware.sync_writes()[n:])


def test_a_port_that_takes_bytes_but_never_answers_is_never_ok(ros):
    rig = Rig('loop://', init_timeout_s=0.3)
    try:
        def link():
            found = [s for arr in rig.diags for s in arr.status if s.name == 'bridge/link']
            return found[-1] if found else None
        assert rig.spin_until(lambda: link() is not None and
                              {kv.key: kv.value for kv in link().values}.get('seeded_from')
                              not in (None, 'not yet'), 5.0)
        rig.spin_for(1.0)
        status = link()
        assert status.level == DiagnosticStatus.WARN and 'no reports' in status.message
    finally:
        rig.close()
