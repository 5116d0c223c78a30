"""recording: rosbag2's MCAP layout, read back with the mcap package's reader and decoder."""
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
from trajectory_msgs.msg import JointTrajectoryPoint

from betty_bringup import recording


def test_a_schema_holds_every_type_it_uses_once():
    text = recording.MsgDefinitions().schema('trajectory_msgs/msg/JointTrajectory')
    deps = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert deps == ['MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time',
                    'MSG: trajectory_msgs/JointTrajectoryPoint',
                    'MSG: builtin_interfaces/Duration']
    assert text.count(recording.SEPARATOR) == len(deps)


def test_constants_and_primitives_are_no_dependencies():
    text = 'uint8 RGB=1\nuint8 X = 2\nstring<=5 name\nint32 y 0\nHeader h\nFoo[] f  # c\n'
    assert recording._uses(text, 'pkg') == ['std_msgs/Header', 'pkg/Foo']


def test_rate_limit_keeps_one_message_per_period_and_topic():
    limit = recording.RateLimit(0.5)
    taken = [limit.take('/a', t) for t in (0.0, 0.2, 0.5, 0.6, 1.2)]
    assert taken == [True, False, True, False, True]
    assert limit.take('/b', 0.2)
    assert all(recording.RateLimit(0.0).take('/a', 0.0) for _ in range(3))


def test_rate_limit_holds_the_last_dropped_message_for_the_end():
    """The final sheet of a drawing comes right after the one before: the recording must
    still end with it."""
    limit = recording.RateLimit(0.5)
    assert limit.take('/sheet', 0.0, 'first')
    assert not limit.take('/sheet', 0.1, 'second') and not limit.take('/sheet', 0.2, 'last')
    assert limit.take('/other', 0.0, 'alone')                     # taken: nothing held for it
    assert limit.held() == ['last'] and limit.held() == []
    assert not limit.take('/sheet', 0.3, 'dropped')
    assert limit.take('/sheet', 0.6, 'taken')                   # a later one taken: none held
    assert limit.held() == []


def test_a_recording_decodes_with_the_ros2_decoder(tmp_path):
    rec = recording.Recorder(tmp_path / 'run.mcap')
    rec.add('/robot_description', 'std_msgs/msg/String',
            serialize_message(String(data='<robot/>')), 1_000)
    traj = JointTrajectory(joint_names=['r_elbow'],
                           points=[JointTrajectoryPoint(positions=[-1.2])])
    rec.add('/betty/joint_trajectory', 'trajectory_msgs/msg/JointTrajectory',
            serialize_message(traj), 2_000)
    rec.close()
    rec.add('/late', 'std_msgs/msg/String', b'', 3_000)      # after close: ignored
    with open(tmp_path / 'run.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == recording.PROFILE
        got = [(c.topic, s.encoding, c.message_encoding, m.log_time, d)
               for s, c, m, d in reader.iter_decoded_messages()]
    assert [g[:4] for g in got] == [
        ('/robot_description', 'ros2msg', 'cdr', 1_000),
        ('/betty/joint_trajectory', 'ros2msg', 'cdr', 2_000)]
    assert got[0][4].data == '<robot/>'
    assert list(got[1][4].joint_names) == ['r_elbow']
    assert list(got[1][4].points[0].positions) == [-1.2]
    assert rec.counts == {'/robot_description': 1, '/betty/joint_trajectory': 1}
