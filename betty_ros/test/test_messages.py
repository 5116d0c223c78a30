"""messages, parameters and node diagnostics: the helpers the node files share."""
import math

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from betty_ros import diagnostics
from betty_ros import messages
from betty_ros import parameters

ARM = ['r_shoulder_frontal', 'r_shoulder_lateral', 'r_elbow']


def test_joint_positions_in_the_asked_order():
    msg = JointState(name=['r_elbow', 'head_pan', 'r_shoulder_frontal', 'r_shoulder_lateral'],
                     position=[-1.0, 0.3, -1.5, 0.2])
    assert list(messages.joint_positions(msg, ARM)) == [-1.5, 0.2, -1.0]


def test_joint_positions_refuses_missing_malformed_or_non_finite():
    assert messages.joint_positions(JointState(name=ARM[:2], position=[0.0, 0.0]), ARM) is None
    assert messages.joint_positions(JointState(name=ARM, position=[0.0, 0.0]), ARM) is None
    assert messages.joint_positions(JointState(name=ARM, position=[0.0, math.nan, 0.0]),
                                ARM) is None


def test_parameter_guard_refuses_the_first_bad_value():
    def check(name, value):
        return f'{name} must be > 0, got {value}' if value <= 0 else ''

    guard = parameters.parameter_guard(check)
    assert guard([Parameter('a', value=1.0), Parameter('b', value=2.0)]).successful
    result = guard([Parameter('a', value=1.0), Parameter('b', value=-2.0)])
    assert not result.successful and result.reason == 'b must be > 0, got -2.0'


def test_trajectory_msg_times_positions_and_optional_velocities():
    t = np.array([0.0, 0.5, 1.25, 2.000000001])
    q = np.arange(12, dtype=float).reshape(4, 3)
    msg = messages.trajectory_msg(['a', 'b', 'c'], t, q, qd_rad_s=-q)
    assert msg.header.frame_id == 'torso' and list(msg.joint_names) == ['a', 'b', 'c']
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (0, 0)
    got = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points]
    np.testing.assert_allclose(got, t, atol=1e-9)
    assert msg.points[3].time_from_start.sec == 2 and msg.points[3].time_from_start.nanosec == 1
    np.testing.assert_array_equal([p.positions for p in msg.points], q)
    np.testing.assert_array_equal([p.velocities for p in msg.points], -q)
    assert all(len(p.velocities) == 0 for p in messages.trajectory_msg('abc', t, q).points)


class ClockNodeDouble:
    """Test double of an rclpy Node: only the clock that stamps the message."""

    class _Clock:
        def now(self):
            from rclpy.time import Time
            return Time(seconds=12, nanoseconds=5)

    def get_clock(self):
        return self._Clock()


def test_diagnostic_array_one_status_with_string_values():
    arr = diagnostics.node_array(ClockNodeDouble(), DiagnosticStatus.ERROR, 'n: s', 'hw', 'bad',
                                 {'a': 1.5, 'b': 'x'})
    assert (arr.header.stamp.sec, arr.header.stamp.nanosec) == (12, 5)
    (st,) = arr.status
    assert (st.level, st.name, st.hardware_id, st.message) == \
        (DiagnosticStatus.ERROR, 'n: s', 'hw', 'bad')
    assert [(kv.key, kv.value) for kv in st.values] == [('a', '1.5'), ('b', 'x')]


def test_declare_table_puts_defaults_and_bounds_in_the_descriptors(ros_context):
    import rclpy

    from betty_description import command_params
    node = rclpy.create_node('declare_probe', context=ros_context)
    try:
        parameters.declare_table(node, command_params.PARAMETERS)
        for name, spec in command_params.PARAMETERS.items():
            assert node.get_parameter(name).value == spec.default
            d = node.describe_parameter(name)
            assert d.description == spec.description
            assert d.additional_constraints == spec.constraints
            if not spec.choices:
                assert (d.floating_point_range[0].from_value,
                        d.floating_point_range[0].to_value) == (spec.lo, spec.hi)
    finally:
        node.destroy_node()


@pytest.mark.parametrize('frame', ['', 'torso', 'abc', 'a_longer_frame_name'])
@pytest.mark.parametrize('count', [0, 1, 7, 1000])
def test_path_pose_count_reads_the_serialized_length(frame, count):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from rclpy.serialization import serialize_message
    msg = Path()
    msg.header.frame_id = frame
    msg.poses = [PoseStamped() for _ in range(count)]
    assert messages.path_pose_count(serialize_message(msg)) == count
    assert messages.path_pose_count(b'\x00\x01') is None
