"""cdr: the bytes written are the messages rclpy reads, and rclpy's bytes read back."""
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory

from betty_ros import cdr
from betty_ros import messages

FRAMES = ['', 'a', 'torso', 'abcdefg', 'a_longer_frame_name']


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('count', [0, 1, 2, 5, 33])
def test_path_cdr_is_the_path_rclpy_reads(frame, count):
    rng = np.random.default_rng(count)
    pts = rng.normal(size=(count, 3))
    msg = deserialize_message(cdr.path_cdr(pts, (7, 123), frame), Path)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == \
        (7, 123, frame)
    assert len(msg.poses) == count
    for p, ps in zip(pts, msg.poses):
        assert ps.header == msg.header
        assert [ps.pose.position.x, ps.pose.position.y, ps.pose.position.z] == list(p)
        o = ps.pose.orientation
        assert (o.x, o.y, o.z, o.w) == (0.0, 0.0, 0.0, 1.0)


@pytest.mark.parametrize('frame', FRAMES)
def test_path_from_cdr_reads_rclpy_bytes_with_any_pose_frames(frame):
    msg = Path()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = -3, 999
    pts = np.arange(21, dtype=float).reshape(7, 3) * 0.1
    for k, p in enumerate(pts):
        ps = PoseStamped()
        ps.header.frame_id = FRAMES[k % len(FRAMES)]          # every pose its own length
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = p
        msg.poses.append(ps)
    stamp, got_frame, got = cdr.path_from_cdr(serialize_message(msg))
    assert stamp == (-3, 999) and got_frame == frame
    np.testing.assert_array_equal(got, pts)
    assert cdr.path_from_cdr(cdr.path_cdr(pts, (1, 2), frame))[2].tolist() == pts.tolist()


def test_path_from_cdr_refuses_what_it_does_not_read():
    raw = cdr.path_cdr(np.zeros((4, 3)))
    assert cdr.path_from_cdr(raw[:-9]) is None                 # truncated
    assert cdr.path_from_cdr(b'\x00\x00' + raw[2:]) is None     # big endian
    assert cdr.path_from_cdr(b'') is None
    huge = raw[:4 + 8 + 4 + 6 + 2] + (10 ** 9).to_bytes(4, 'little')
    assert cdr.path_from_cdr(huge) is None                     # a count beyond the bytes
    assert messages.path_pose_count(raw) == 4


@pytest.mark.parametrize('names', [['a', 'bb', 'ccc'], ['r_shoulder_frontal', 'x'], []])
@pytest.mark.parametrize('with_velocities', [True, False])
@pytest.mark.parametrize('count', [0, 1, 2, 3, 40])
def test_trajectory_cdr_is_the_message_of_trajectory_msg(names, with_velocities, count):
    rng = np.random.default_rng(count)
    t = np.cumsum(rng.uniform(0.0, 1.5, count))
    t[-1:] += 2.000000001
    q = rng.normal(size=(count, 3))
    qd = -q if with_velocities else None
    got = deserialize_message(cdr.trajectory_cdr(names, t, q, qd), JointTrajectory)
    want = messages.trajectory_msg(names, t, q, qd)
    assert got == want
    back = cdr.trajectory_from_cdr(serialize_message(want))
    assert back is not None
    back_names, back_t, back_q, back_qd = back
    assert back_names == names
    np.testing.assert_allclose(back_t, t, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(back_q, q if count else np.zeros((0, len(names))))
    if with_velocities and count:
        np.testing.assert_array_equal(back_qd, -q)
    else:
        assert back_qd is None


def test_trajectory_from_cdr_refuses_ragged_or_truncated_points():
    raw = cdr.trajectory_cdr(['a', 'b'], [0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]])
    assert cdr.trajectory_from_cdr(raw[:-5]) is None
    msg = deserialize_message(raw, JointTrajectory)
    msg.points[1].positions = [3.0]
    assert cdr.trajectory_from_cdr(serialize_message(msg)) is None
    with pytest.raises(ValueError, match='3 times for positions of shape'):
        cdr.trajectory_cdr(['a'], [0.0, 1.0, 2.0], [[1.0], [2.0]])
