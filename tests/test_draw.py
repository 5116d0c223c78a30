"""`betty draw` end to end on the twin: two real face photos, one photo with no face, bad input.

Each run starts the real nodes as processes (vision, planner, ik, sim) and draws in MuJoCo.
"""
import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import pytest

from betty_vision import data as vision_data

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from foxglove_client import ViewClient  # noqa: E402

BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'
FACES = ['default_face.png', 'grace_hopper.jpg']
NO_FACE = 'no_face_coffee.png'
OUTPUTS = ('edges.png', 'plan.svg', 'drawing.png', 'render.png', 'report.json')


def betty_draw(*args, timeout_s=600):
    return subprocess.run([str(BETTY), 'draw', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout_s)


VIEWS = {}          # out folder -> (client that reads, client that stalls) of its live view
STALL_AFTER = ('/tf', '/betty/face_image')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module', params=FACES)
def drawn(request, tmp_path_factory):
    """The job with its live view (--view), watched by two WebSocket clients."""
    out = tmp_path_factory.mktemp(pathlib.Path(request.param).stem)
    port = free_port()
    clients = (ViewClient(port).start(), ViewClient(port, stall_after=STALL_AFTER).start())
    result = betty_draw(vision_data.path(request.param), '--out', out, '--view',
                        '--view-port', port)
    for client in clients:
        client.stop()
    VIEWS[out] = clients
    return result, out


def test_a_face_photo_is_drawn(drawn):
    result, out = drawn
    assert result.returncode == 0, result.stderr[-3000:]
    for name in OUTPUTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    report = json.loads((out / 'report.json').read_text())
    assert report['exit']['code'] == 0
    assert report['plan']['strokes'] > 10
    assert report['style'] == 'lines' and report['detail'] == 'medium'
    assert report['background_ink_fraction'] <= 0.05      # only the sitter is drawn
    assert (out / 'subject.png').is_file()


@pytest.mark.parametrize('style', ['sketch', 'dots'])
def test_each_style_is_drawn(style, tmp_path):
    result = betty_draw(vision_data.path(FACES[0]), '--style', style, '--detail', 'low',
                        '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['style'] == style and report['exit']['code'] == 0
    assert report['fidelity_vs_plan']['chamfer_mm'] <= 1.5
    assert report['collisions'] == []
    svg = (tmp_path / 'plan.svg').read_text()
    if style == 'dots':       # the paper's pixel reduction: every stroke is one dot
        assert report['plan']['strokes'] > 100 and report['plan']['pen_down_mm'] < 1.0
    else:
        assert report['plan']['pen_down_mm'] > 500 and '<path' in svg or '<polyline' in svg


def test_the_drawing_matches_the_plan(drawn):
    _, out = drawn
    report = json.loads((out / 'report.json').read_text())
    assert report['fidelity_vs_plan']['chamfer_mm'] <= 1.5, report['fidelity_vs_plan']


def test_the_run_is_recorded_as_rosbag2_writes_it(drawn):
    """run.mcap read back with the mcap package's own reader and ROS 2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    _, out = drawn
    report = json.loads((out / 'report.json').read_text())
    assert report['recording'] == str(out / 'run.mcap')
    with open(out / 'run.mcap', 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        channels = {c.topic: c for c in summary.channels.values()}
        types = {c.topic: summary.schemas[c.schema_id].name for c in channels.values()}
        counts = {channels_by_id.topic: n for channels_by_id, n in (
            (summary.channels[cid], n) for cid, n in summary.statistics.channel_message_counts
            .items())}
        stamps = []
        for _, channel, message, decoded in reader.iter_decoded_messages(
                topics=['/joint_states', '/betty/joint_trajectory']):
            if channel.topic == '/joint_states':
                stamps.append(decoded.header.stamp.sec + 1e-9 * decoded.header.stamp.nanosec)
            else:
                trajectory = decoded
    expected = {'/joint_states': 'sensor_msgs/msg/JointState',
                '/betty/face_image': 'sensor_msgs/msg/Image',
                '/betty/face_edges': 'sensor_msgs/msg/Image',
                '/betty/drawing_path': 'nav_msgs/msg/Path',
                '/betty/joint_trajectory': 'trajectory_msgs/msg/JointTrajectory',
                '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
                '/clock': 'rosgraph_msgs/msg/Clock',
                '/robot_description': 'std_msgs/msg/String'}
    for topic, type_name in expected.items():
        assert types.get(topic) == type_name, (topic, types.get(topic))
        assert channels[topic].message_encoding == 'cdr'
        assert summary.schemas[channels[topic].schema_id].encoding == 'ros2msg'
        assert counts.get(topic, 0) > 0, topic
    assert counts['/betty/face_image'] == 1 and counts['/joint_states'] > 100
    # /joint_states spans the drawing (the twin's sim time)
    end = trajectory.points[-1].time_from_start
    assert max(stamps) - min(stamps) >= end.sec + 1e-9 * end.nanosec


LIVE_VIEW_CHANNELS = {
    '/robot_description': 'std_msgs/msg/String', '/tf': 'foxglove.FrameTransforms',
    '/betty/face_image': 'foxglove.RawImage', '/betty/face_edges': 'foxglove.RawImage',
    '/betty/sheet_image': 'foxglove.RawImage', '/betty/scene': 'foxglove.SceneUpdate',
    '/diagnostics': 'foxglove.Log', '/camera/image_raw': 'foxglove.RawImage'}
NO_CAMERA = '/camera/image_raw'      # advertised from the start; `betty draw` has no camera


def test_the_live_view_serves_every_channel_to_a_websocket_client(drawn):
    """--view: a Foxglove WebSocket client subscribes to every channel advertised and gets
    messages on each; the URDF is the twin's; a stalled second client holds up nothing."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    result, out = drawn
    assert result.returncode == 0, result.stderr[-3000:]
    good, stalled = VIEWS[out]
    report = json.loads((out / 'report.json').read_text())
    assert report['live_view'].startswith('ws://localhost:') and report['live_view'] in \
        result.stderr
    assert good.error is None and good.server_info['name'] == 'betty', good.error
    advertised = {c['topic']: c['schemaName'] for c in good.channels.values()}
    assert advertised == LIVE_VIEW_CHANNELS
    missing = sorted(t for t in advertised if good.counts.get(t, 0) < 1 and t != NO_CAMERA)
    assert not missing, (missing, good.counts, good.statuses)
    assert good.statuses == []           # no "Unknown channel ID" or other error
    assert good.counts['/tf'] > 50 and good.counts['/diagnostics'] > 5, good.counts
    urdf = deserialize_message(good.first['/robot_description'], String).data
    assert '<robot name="betty">' in urdf and 'r_pen_tip' in urdf
    # the stalled client read nothing after subscribing: the other one kept getting the
    # joint transforms to the end of the drawing, and the node stopped cleanly in time
    assert stalled.stalled and stalled.error is None
    assert good.last_s['/tf'] - good.last_s['/betty/face_image'] > 2.0
    assert report['node_exit_codes']['live_view_node'] == 0


def betty_replay(*args, timeout_s=600):
    return subprocess.run([str(BETTY), 'replay', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout_s)


def test_a_replayed_trajectory_draws_the_same_drawing(drawn, tmp_path):
    _, out = drawn
    result = betty_replay(out / 'run.mcap', '--draw', '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['chamfer_vs_recorded_mm'] <= 0.5, report
    assert (tmp_path / 'drawing.png').is_file()


def test_a_recording_is_published_again_at_its_pace(drawn):
    from mcap.reader import make_reader
    from nav_msgs.msg import Path
    import rclpy
    from sensor_msgs.msg import JointState
    _, out = drawn
    with open(out / 'run.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    recorded = {summary.channels[c].topic: n
                for c, n in summary.statistics.channel_message_counts.items()}
    rclpy.init()
    try:
        node = rclpy.create_node('replay_listener')
        got = {'/joint_states': 0, '/betty/drawing_path': 0}
        # a reader's queue deep enough for the whole replay: this Python listener takes one
        # message per spin_once, slower than a 5x replay sends them
        node.create_subscription(JointState, '/joint_states', lambda m: got.__setitem__(
            '/joint_states', got['/joint_states'] + 1), 20000)
        node.create_subscription(Path, '/betty/drawing_path', lambda m: got.__setitem__(
            '/betty/drawing_path', got['/betty/drawing_path'] + 1), 10)
        # --delay-s 5: the listener is there before the replay starts, but on a loaded
        # machine discovery takes seconds, and the one plan goes out first
        player = subprocess.Popen([str(BETTY), 'replay', str(out / 'run.mcap'), '--rate', '5',
                                   '--delay-s', '5'],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while player.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if player.poll() is None:
            player.kill()
        end, last = time.monotonic() + 30.0, -1
        while time.monotonic() < end and got['/joint_states'] != last:   # until none left
            last = got['/joint_states']
            stop = time.monotonic() + 1.0
            while time.monotonic() < stop:
                rclpy.spin_once(node, timeout_sec=0.05)
        assert player.returncode == 0, player.stderr.read()[-2000:]
        assert got['/betty/drawing_path'] == recorded['/betty/drawing_path'] == 1
        # reliable: what was matched arrives (the first few may go before the match)
        assert got['/joint_states'] >= 0.9 * recorded['/joint_states']
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


@pytest.mark.parametrize('content', [None, b'', b'not an mcap file at all'])
def test_replay_of_a_missing_or_broken_recording_exits_2(tmp_path, content):
    path = tmp_path / 'run.mcap'
    if content is not None:
        path.write_bytes(content)
    result = betty_replay(path)
    assert result.returncode == 2, result.stderr
    assert str(path) in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_no_record_writes_no_recording(tmp_path):
    result = betty_draw(vision_data.path(FACES[0]), '--plan-only', '--no-record',
                        '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    assert not (tmp_path / 'run.mcap').exists()
    assert 'recording' not in json.loads((tmp_path / 'report.json').read_text())


def test_nothing_collides_while_drawing(drawn):
    _, out = drawn
    report = json.loads((out / 'report.json').read_text())
    assert report['collisions'] == []


def test_torques_stay_within_stall(drawn):
    _, out = drawn
    report = json.loads((out / 'report.json').read_text())
    arm = [j for j in report['peak_torque'] if j.startswith('r_')]
    assert arm, report['peak_torque']
    for joint in arm:
        assert 0.0 < report['peak_torque'][joint]['fraction_of_stall'] <= 1.0, joint


def test_no_face_exits_3_and_draws_nothing(tmp_path):
    result = betty_draw(vision_data.path(NO_FACE), '--out', tmp_path)
    assert result.returncode == 3, result.stderr[-2000:]
    assert 'no face' in result.stderr
    assert not (tmp_path / 'drawing.png').exists()
    assert json.loads((tmp_path / 'report.json').read_text())['exit']['code'] == 3


@pytest.mark.parametrize('name, content, words', [
    ('missing.jpg', None, 'no such file'),
    ('empty_folder', 'folder', 'is a folder'),
    ('notes.jpg', b'this is not a JPEG', 'not an image (PNG, JPEG'),
    ('empty.png', b'', 'empty file')])
def test_a_wrong_input_exits_2_with_one_clear_line(tmp_path, name, content, words):
    bad = tmp_path / name
    if content == 'folder':
        bad.mkdir()
    elif content is not None:
        bad.write_bytes(content)
    result = betty_draw(bad, '--out', tmp_path / 'out')
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr   # nothing from OpenCV
    assert str(bad) in lines[0]


# -- choosing the face, previewing the plan (a photo of two sitters) ----------------------
def group_photo(path):
    """data.two_sitters: Eileen Collins left, Grace Hopper right, hers the largest face."""
    import cv2
    cv2.imwrite(str(path), vision_data.two_sitters())
    return path


@pytest.fixture(scope='module')
def group(tmp_path_factory):
    return group_photo(tmp_path_factory.mktemp('group') / 'two_sitters.png')


@pytest.fixture(scope='module')
def second_face_drawn(group, tmp_path_factory):
    """`betty draw --face 2` on the twin, once for the tests that read its outputs."""
    out = tmp_path_factory.mktemp('face2')
    return betty_draw(group, '--face', 2, '--out', out), out


@pytest.fixture(scope='module')
def second_face_planned(group, tmp_path_factory):
    out = tmp_path_factory.mktemp('face2_plan')
    return betty_draw(group, '--face', 2, '--plan-only', '--out', out), out


def test_face_2_draws_the_second_largest_face_and_numbers_them_all(second_face_drawn, group):
    import cv2
    result, out = second_face_drawn
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((out / 'report.json').read_text())
    faces = report['faces']
    assert len(faces) == 2 and faces[0][2] > faces[1][2]           # largest first
    assert report['face'] == 2 and report['face_box'] == faces[1]
    assert faces[1][0] < 512 < faces[0][0]                          # the left sitter
    log = (out / 'logs' / 'face_edge_node.log').read_text()
    assert 'face (' + ', '.join(map(str, faces[1])) + ')' in log    # the node drew that face
    picture = cv2.imread(str(out / 'faces.png'))
    photo = cv2.imread(str(group))
    assert picture.shape == photo.shape
    for x, y, w, h in faces:                                        # each box is drawn
        assert (picture[y, x + w // 2] != photo[y, x + w // 2]).any()


def test_the_sheet_is_cleared_before_the_drawing(second_face_drawn):
    _, out = second_face_drawn
    log = (out / 'logs' / 'sim_node.log').read_text()
    assert 'sheet cleared' in log


def test_progress_gives_each_stage_its_wall_seconds_and_the_time_left(second_face_drawn):
    import re
    result, _ = second_face_drawn
    for stage in ('start', 'face', 'plan', 'ik', 'execute', 'save'):
        assert re.search(rf'^{stage}: done in \d+\.\d\d s \(wall\)$', result.stderr, re.M), stage
    running = [line for line in result.stderr.splitlines()
               if 'execute' in line and '%' in line]
    assert any(re.search(r'\d+%  execute  robot \d+ s left  wall \d+ s left', line)
               for line in running), running
    assert re.search(r'100%  execute  robot 0 s left  wall 0 s left', result.stderr)


def test_plan_only_moves_nothing_and_estimates_the_twins_time(second_face_planned,
                                                              second_face_drawn):
    result, out = second_face_planned
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'planned, nothing moved' in result.stderr
    for name in ('faces.png', 'edges.png', 'plan.svg', 'report.json'):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not (out / 'drawing.png').exists() and not (out / 'render.png').exists()
    assert sorted(p.name for p in (out / 'logs').iterdir()) == [
        'face_edge_node.log', 'path_planner_node.log', 'recorder_node.log']
    report = json.loads((out / 'report.json').read_text())
    assert report['plan_only'] is True and report['exit']['code'] == 0
    drawn = json.loads((second_face_drawn[1] / 'report.json').read_text())
    assert report['plan'] == drawn['plan']                          # the same plan
    estimate_s, twin_s = report['estimated_robot_time_s'], drawn['simulated_execution_s']
    assert abs(estimate_s - twin_s) <= 0.1 * twin_s, (estimate_s, twin_s)


def test_a_face_the_photo_does_not_have_exits_3_and_says_how_many(group, tmp_path):
    result = betty_draw(group, '--face', 3, '--plan-only', '--out', tmp_path)
    assert result.returncode == 3, result.stderr[-2000:]
    assert 'no face 3' in result.stderr and 'it has 2 faces' in result.stderr
    assert (tmp_path / 'faces.png').is_file() and not (tmp_path / 'plan.svg').exists()


def test_face_must_be_a_whole_number_from_1(tmp_path):
    for bad in ('0', 'two'):
        result = betty_draw('--face', bad, '--out', tmp_path)
        assert result.returncode == 2 and '--face' in result.stderr


def test_detail_reaches_the_line_art_and_the_plan(tmp_path):
    pen_down_mm = {}
    for detail in ('low', 'high'):
        out = tmp_path / detail
        result = betty_draw(vision_data.path(FACES[0]), '--detail', detail, '--plan-only',
                            '--out', out)
        assert result.returncode == 0, result.stderr[-2000:]
        report = json.loads((out / 'report.json').read_text())
        assert report['detail'] == detail
        pen_down_mm[detail] = report['plan']['pen_down_mm']
    assert pen_down_mm['high'] > 1.2 * pen_down_mm['low'], pen_down_mm


def test_style_dots_plans_dots_and_takes_longer(tmp_path):
    result = betty_draw(vision_data.path(FACES[0]), '--style', 'dots', '--plan-only',
                        '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['style'] == 'dots' and report['plan']['pen_down_mm'] < 1.0
    assert report['plan']['strokes'] > 100 and report['estimated_robot_time_s'] > 90.0


def test_bad_arguments_exit_2(tmp_path):
    assert betty_draw('--no-such-flag').returncode == 2
    result = betty_draw('--robot', '--out', tmp_path)
    assert result.returncode == 2 and '--port' in result.stderr


def test_ctrl_c_stops_every_node(tmp_path):
    proc = subprocess.Popen([str(BETTY), 'draw', '--out', str(tmp_path)],
                            stderr=subprocess.PIPE, text=True)
    # interrupt once every node is up and the drawing is under way (the job's progress
    # line has left the start stage), as a user pressing Ctrl-C would
    seen, deadline = [], time.monotonic() + 90
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if '%  start' not in line and '%  ' in line:
            break
    assert proc.poll() is None and '%  ' in seen[-1], ''.join(seen)[-2000:]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    err = ''.join(seen) + err
    report = json.loads((tmp_path / 'report.json').read_text())
    assert proc.returncode == report['exit']['code'] == 130, err[-2000:]
    assert set(report['node_exit_codes']) == {'face_edge_node', 'path_planner_node', 'ik_node',
                                              'sim_node', 'recorder_node'}
    assert all(code == 0 for code in report['node_exit_codes'].values()), report
    for pid in report['node_pids'].values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_a_serial_port_that_does_not_exist_exits_4_before_any_stage(tmp_path):
    t0 = time.monotonic()
    result = betty_draw('--robot', '--port', tmp_path / 'no-such-tty', '--out', tmp_path / 'out')
    took_s = time.monotonic() - t0
    assert result.returncode == 4, result.stderr[-2000:]
    assert 'no-such-tty does not exist' in result.stderr
    assert not (tmp_path / 'out' / 'logs').exists()            # no node was started
    assert took_s < 10.0                  # the command's own start-up; no stage waited


@pytest.mark.parametrize('out', ['/proc/self', '/proc/betty-out'])
def test_an_out_folder_that_cannot_be_written_exits_2_in_one_line(out):
    result = betty_draw('--out', out)
    assert result.returncode == 2, result.stderr[-2000:]
    assert f'cannot write to --out {out}' in result.stderr
    assert 'Traceback' not in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_two_jobs_at_once_each_draw_their_own_photo(tmp_path):
    import cv2
    import numpy as np

    from betty_vision import face
    from betty_vision import portrait
    runs = {}
    for name in FACES:
        out = tmp_path / pathlib.Path(name).stem
        runs[name] = (out, subprocess.Popen([str(BETTY), 'draw', str(vision_data.path(name)),
                                             '--out', str(out)], stderr=subprocess.PIPE,
                                            text=True))
    domains = set()
    for name, (out, proc) in runs.items():
        _, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err[-2000:]
        report = json.loads((out / 'report.json').read_text())
        domains.add(report['ros_domain_id'])
        photo = vision_data.load(name)
        want = portrait.make(photo, face.detect(photo)[0]).line_art
        got = cv2.imread(str(out / 'edges.png'), cv2.IMREAD_GRAYSCALE)
        assert got.shape == want.shape and np.mean(got == want) > 0.99, name
    assert len(domains) == 2                      # a graph of its own for each job


def test_the_nodes_die_with_the_job_even_on_sigkill(tmp_path):
    proc = subprocess.Popen([str(BETTY), 'draw', '--out', str(tmp_path)],
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:             # until the drawing is under way
        line = proc.stderr.readline()
        if not line or ('%  start' not in line and '%  ' in line):
            break
    logs = sorted((tmp_path / 'logs').glob('*.log'))
    assert len(logs) == 5                         # the recorder too
    pids = [int(p) for p in subprocess.run(['pgrep', '-P', str(proc.pid)], capture_output=True,
                                           text=True).stdout.split()]
    assert len(pids) == 5, pids                   # the five nodes, children of the job
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 10
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [p for p in pids if _alive(p)]
    assert not alive, f'nodes left running after SIGKILL of betty: {alive}'


def _alive(pid) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f'/proc/{pid}/stat') as stat:        # a zombie is dead, only not reaped yet
        return stat.read().split(') ')[-1][:1] != 'Z'


# -- a camera stream instead of a photo ------------------------------------------------------
@pytest.fixture(scope='module')
def video(tmp_path_factory):
    """A 3 s video (10 frames/s, MJPG) of the bundled photo on a 640x480 frame: a sitter in
    front of a webcam, as a file."""
    import cv2
    import numpy as np
    photo = cv2.imread(str(vision_data.path(FACES[0])))
    frame = np.full((480, 640, 3), 128, np.uint8)
    frame[:, 80:560] = cv2.resize(photo, (480, 480), interpolation=cv2.INTER_AREA)
    path = tmp_path_factory.mktemp('video') / 'sitter.avi'
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), 10.0, (640, 480))
    for _ in range(30):
        writer.write(frame)
    writer.release()
    return path


def test_a_video_file_as_camera_triggers_one_drawing(video, tmp_path):
    result = betty_draw('--camera', video, '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['camera'] == str(video) and len(report['triggers']) == 1
    assert report['triggers'][0]['stream_checks'] >= 3        # three checks found the face
    for name in ('faces.png', 'edges.png', 'plan.svg', 'drawing.png'):
        assert (tmp_path / name).is_file(), name
    assert report['fidelity_vs_plan']['chamfer_mm'] <= 1.5
    logs = sorted(p.name for p in (tmp_path / 'logs').iterdir())
    assert 'image_publisher.log' in logs and 'head_tracker_node.log' in logs


def test_the_twins_head_camera_draws_the_sitter_twice_on_clean_sheets(tmp_path):
    import cv2
    result = betty_draw('--camera', 'twin', '--count', 2, '--out', tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((tmp_path / 'report.json').read_text())
    first, second = report['triggers']
    assert first['stream_checks'] >= 3
    assert second['stream_checks'] - first['stream_checks'] >= 3  # the gate re-armed
    ink = []
    for k in (1, 2):
        drawing = cv2.imread(str(tmp_path / str(k) / 'drawing.png'), cv2.IMREAD_GRAYSCALE)
        assert drawing is not None, k
        ink.append(float((drawing < 128).mean()))
        assert json.loads((tmp_path / str(k) / 'report.json').read_text())['collisions'] == []
    assert 0.01 < ink[0] and 0.5 * ink[0] < ink[1] < 1.5 * ink[0], ink  # not drawn over
    assert (tmp_path / '1' / 'faces.png').is_file()
    # faces.png shows the frame drawn (found by its stamp), unless the job lost that frame
    pictures = [t['faces_png'] for t in report['triggers']]
    assert set(pictures) <= {'the frame drawn', 'a later frame'} and (
        'the frame drawn' in pictures), pictures


@pytest.mark.parametrize('camera, words', [('no_such_clip.avi', 'no such file'),
                                           ('notes.avi', 'not a video')])
def test_a_camera_that_cannot_be_read_exits_2_in_one_line(tmp_path, camera, words):
    (tmp_path / 'notes.avi').write_text('not a video')
    result = betty_draw('--camera', tmp_path / camera, '--out', tmp_path / 'out')
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr


def test_a_photo_sent_while_the_arm_draws_is_refused_and_the_sheet_stays_clean(tmp_path):
    """A second photo published into the job's graph mid-drawing: face_edge_node refuses it
    with a WARN naming the running photo, and the drawing is the first photo's only."""
    import cv2
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from rclpy.qos import ReliabilityPolicy
    from sensor_msgs.msg import Image

    from betty_vision import image_msg
    domain = 141                         # outside the jobs' own range (150-230)
    job = subprocess.Popen([str(BETTY), 'draw', '--ros-domain-id', str(domain), '--out',
                            str(tmp_path)], stderr=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    warns, states = [], []
    try:
        node = rclpy.create_node('second_sitter', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        pub = node.create_publisher(Image, '/betty/face_image',
                                    QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE))

        def on_diagnostics(msg):
            for s in msg.status:
                values = {kv.key: kv.value for kv in s.values}
                if s.name == 'sim/trajectory':
                    states.append(values.get('state'))
                if s.name.startswith('face_edge_node') and values.get('reason') == 'REFUSED':
                    warns.append(s.message)

        node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 50)
        deadline = time.monotonic() + 120.0
        while 'running' not in states and time.monotonic() < deadline and job.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert 'running' in states, 'the drawing never started'
        photo = cv2.imread(str(vision_data.path(FACES[1])))
        pub.publish(image_msg.fill_message(Image(), photo, 'bgr8'))
        while not warns and time.monotonic() < deadline and job.poll() is None:
            executor.spin_once(timeout_sec=0.05)
    finally:
        rclpy.try_shutdown(context=context)
        _, stderr = job.communicate(timeout=300)
    assert job.returncode == 0, stderr[-3000:]
    assert warns, 'no refusal on /diagnostics'
    assert warns[0].startswith('refused the 512x600 photo')
    assert 'still drawing the 512x512 photo' in warns[0]
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['fidelity_vs_plan']['chamfer_mm'] <= 1.5      # one portrait on the sheet
    assert report['background_ink_fraction'] <= 0.05
