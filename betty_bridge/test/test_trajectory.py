"""betty_bridge.trajectory: the bridge's names for the shared checks of
betty_description.commands (tested there), called the way BridgeCore calls them."""
import pytest

from betty_bridge import trajectory as tr
from betty_description import commands
from betty_description import default

M = default()
HOME = M.pose('home')


def test_the_bridge_checks_with_the_shared_implementation():
    for name in ('Checked', 'InvalidCommand', 'POLICIES', 'SPEED_SLACK', 'Trajectory',
                 'check_joint_command', 'check_trajectory'):
        assert getattr(tr, name) is getattr(commands, name)


def test_core_call_form_passes_policy_and_jump_tolerance():
    j = M.joint_names.index('head_pan')
    q0 = [[HOME[j] + 0.03]]
    with pytest.raises(tr.InvalidCommand, match='a jump'):
        tr.check_trajectory(M, ['head_pan'], [0.0], q0, None, HOME, 'reject', 0.02)
    checked = tr.check_trajectory(M, ['head_pan'], [0.0], q0, None, HOME, 'reject', 0.05)
    assert checked.fixes == [] and checked.value.joint_indices == (j,)
    checked = tr.check_trajectory(M, ['head_pan'], [2.0], [[-3.0]], None, HOME, 'clamp', 0.02)
    assert checked.value.q_rad[-1][j] == -1.4 and len(checked.fixes) == 1
    checked = tr.check_joint_command(M, ['head_pan'], [0.5], [], HOME, 'reject', 0.8)
    assert checked.value[1] == 0.8
