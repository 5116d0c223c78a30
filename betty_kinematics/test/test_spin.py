"""The node plumbing shared by ik_node and drum_node."""
import math

from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from betty_kinematics import spin

ARM = ['r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow']


def test_joint_positions_in_the_asked_order():
    msg = JointState(name=['r_elbow', 'head_pan', 'r_shoulder_frontal', 'r_shoulder_lateral'],
                     position=[-1.0, 0.3, -1.5, 0.2])
    assert list(spin.joint_positions(msg, ARM)) == [-1.5, 0.2, -1.0]


def test_joint_positions_refuses_missing_malformed_or_non_finite():
    assert spin.joint_positions(JointState(name=ARM[:2], position=[0.0, 0.0]), ARM) is None
    assert spin.joint_positions(JointState(name=ARM, position=[0.0, 0.0]), ARM) is None
    assert spin.joint_positions(JointState(name=ARM, position=[0.0, math.nan, 0.0]),
                                ARM) is None


def test_parameter_guard_refuses_the_first_bad_value():
    def check(name, value):
        return f'{name} must be > 0, got {value}' if value <= 0 else ''

    guard = spin.parameter_guard(check)
    assert guard([Parameter('a', value=1.0), Parameter('b', value=2.0)]).successful
    result = guard([Parameter('a', value=1.0), Parameter('b', value=-2.0)])
    assert not result.successful and result.reason == 'b must be > 0, got -2.0'
