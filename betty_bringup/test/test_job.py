"""The helpers every betty job shares: diagnostics, spinning, discovery, progress."""
import io
import time

from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_msgs.msg import KeyValue
import pytest
import rclpy
from std_msgs.msg import String

from betty_bringup import job
from betty_bringup import report as rep


@pytest.fixture(scope='module')
def node():
    rclpy.init()
    n = rclpy.create_node('job_probe')
    yield n
    n.destroy_node()
    rclpy.shutdown()


class ExitedProcessDouble:
    """Test double of graph.NodeProcess whose process has exited with code 7."""
    name, log_path = 'twin_double', '/tmp/twin_double.log'

    class process:
        returncode = 7

    def alive(self):
        return False


def test_diagnostic_values_and_level():
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='sim/kernel', values=[
        KeyValue(key='tick_hz', value='495'), KeyValue(key='pid', value='libbetty_pid.so')])
    assert job.diagnostic_values(status) == {'tick_hz': 495.0, 'pid': 'libbetty_pid.so'}
    assert job.diagnostic_level(status) == 1


def test_spin_until_times_out_with_false(node):
    t0 = time.monotonic()
    assert job.spin_until(node, lambda: False, 0.3, []) is False
    assert 0.3 <= time.monotonic() - t0 < 2.0


def test_spin_until_names_a_process_that_died(node):
    with pytest.raises(job.StageFailed, match='twin_double exited with code 7') as info:
        job.spin_until(node, lambda: False, 5.0, [ExitedProcessDouble()])
    assert info.value.code == rep.EXIT_FAILED


def test_endpoints_missing_sees_discovered_endpoints(node):
    wanted = [('/job_probe_topic', 'pub', 'job_probe'), ('/job_probe_topic', 'sub', 'job_probe')]
    assert job.endpoints_missing(node, wanted) == ['job_probe pub /job_probe_topic',
                                                   'job_probe sub /job_probe_topic']
    pub = node.create_publisher(String, '/job_probe_topic', 10)
    sub = node.create_subscription(String, '/job_probe_topic', lambda m: None, 10)
    assert job.spin_until(node, lambda: not job.endpoints_missing(node, wanted), 10.0, [])
    node.destroy_publisher(pub)
    node.destroy_subscription(sub)


def test_progress_prints_a_line_per_tenth_when_not_a_terminal():
    out = io.StringIO()
    progress = job.Progress(out)
    for k in range(101):
        progress.show('execute', k / 100.0, 10.0)
    lines = out.getvalue().splitlines()
    assert len(lines) == 11
    assert lines[0].startswith('[....') and lines[-1].startswith('[####')


def test_each_stage_ends_with_a_line_of_its_wall_time():
    out = io.StringIO()
    progress = job.Progress(out)
    progress.show('face', 0.0)
    progress.stage_done('face', 0.3)
    progress.show('plan', 0.0)
    lines = out.getvalue().splitlines()
    assert lines[1] == 'face: done in 0.30 s (wall)' and 'plan' in lines[2]


def test_call_gets_the_answer_of_a_service(node):
    from std_srvs.srv import Trigger
    calls = []

    def serve(request, response):
        calls.append(1)
        response.success, response.message = True, f'call {len(calls)}'
        return response

    service = node.create_service(Trigger, '/job_probe_save', serve)
    client = node.create_client(Trigger, '/job_probe_save')
    assert job.spin_until(node, client.service_is_ready, 10.0, [])
    result = job.call(node, client, Trigger.Request(), [], per_try_s=5.0)
    assert result is not None and result.success and result.message.startswith('call ')
    node.destroy_client(client)
    node.destroy_service(service)


def test_call_gives_none_when_nobody_answers(node):
    from std_srvs.srv import Trigger
    client = node.create_client(Trigger, '/job_probe_nobody')
    assert job.call(node, client, Trigger.Request(), [], tries=2, per_try_s=0.2) is None
    node.destroy_client(client)


class ClockDouble:
    """Test double of time.monotonic: time moves only when the test moves it."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_ask_again_resends_only_unanswered_and_at_most_tries_times():
    clock, sends = ClockDouble(), []
    ask = job.AskAgain(lambda: sends.append(clock.t), wait_s=5.0, tries=3, clock=clock)
    clock.t += 4.9
    assert not ask.tick(False) and sends == []          # not yet: the first may be in flight
    clock.t += 0.2
    assert ask.tick(False) and sends == [pytest.approx(105.1)]
    clock.t += 5.0
    assert not ask.tick(False, allowed=False)           # e.g. the link is down: skip a round
    clock.t += 5.0
    assert ask.tick(False) and len(sends) == 2          # 3 sends in all, counting the first
    clock.t += 5.0
    assert not ask.tick(False) and len(sends) == 2
    answered = job.AskAgain(lambda: sends.append(0), wait_s=1.0, clock=clock)
    clock.t += 10.0
    assert not answered.tick(True) and len(sends) == 2


def test_link_up_reads_the_connected_value_in_any_of_its_forms():
    assert job.link_up({}) and job.link_up({'connected': 1.0})
    assert job.link_up({'connected': 'True'})
    assert not any(job.link_up({'connected': v}) for v in (0.0, 'False', 'false'))


RUN_JOB = '''
import json, os, pathlib, signal, sys
import rclpy
from betty_bringup import job
from betty_bringup import report as rep
out = pathlib.Path(sys.argv[1])
how = sys.argv[2]

def body(watcher, procs):
    assert watcher.get_name() == 'job_watcher'
    if how == 'interrupt':
        raise KeyboardInterrupt
    if how == 'sigterm':
        os.kill(os.getpid(), signal.SIGTERM)
    if how == 'stage':
        raise job.StageFailed(rep.EXIT_NOTHING, 'nothing to do here')
    return rep.EXIT_DONE, 'done'

(out / 'old.json').write_text('stale')
code, reason = job.run_job('draw', out, {'mine': 1}, 'r.json', ['old.json'], [],
                           lambda: rclpy.create_node('job_watcher'), body)
print(json.dumps([code, reason]))
'''


@pytest.mark.parametrize('how, code', [('done', 0), ('stage', 3), ('interrupt', 130),
                                       ('sigterm', 143)])
def test_run_job_ends_every_way_with_its_code_and_a_report(tmp_path, how, code):
    import json
    import subprocess
    import sys
    out = tmp_path / 'out'
    out.mkdir()
    result = subprocess.run([sys.executable, '-c', RUN_JOB, str(out), how], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    got_code, reason = json.loads(result.stdout.strip().splitlines()[-1])
    assert got_code == code and reason
    report = json.loads((out / 'r.json').read_text())
    assert report['mine'] == 1 and report['exit'] == {'code': code, 'reason': reason}
    assert not (out / 'old.json').exists()
    if code in (130, 143):
        assert reason == rep.exit_reason('draw', code)


def test_run_job_refuses_an_output_folder_it_cannot_make(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    code, reason = job.run_job('drum', blocker / 'sub', {}, 'r.json', [], [], None, None)
    assert code == rep.EXIT_BAD_ARGUMENTS and 'cannot write to --out' in reason


def test_a_live_view_port_in_use_exits_2_before_any_node_starts(tmp_path):
    import socket
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert 'another live view' in job.port_problem(port)
        code, reason = job.run_job('draw', tmp_path, {}, 'r.json', [], [], None, None,
                                   view_port=port)
    assert code == rep.EXIT_BAD_ARGUMENTS and f'--view-port {port}' in reason
    assert not (tmp_path / 'logs').exists()
    assert job.port_problem(port) == ''                         # free again


@pytest.mark.parametrize('command', [['draw'], ['drum', 'p.txt'], ['track']])
def test_view_flags_choose_the_live_view_and_its_port(command):
    from betty_bringup import cli
    parser = cli.build_parser()
    plain = job.observer_options(parser.parse_args(command))
    assert plain == {'record': True, 'record_image_rate_hz': 2.0, 'view_port': None}
    viewed = job.observer_options(parser.parse_args(command + ['--view', '--no-record']))
    assert viewed['view_port'] == job.VIEW_PORT and viewed['record'] is False
    assert job.observer_names(parser.parse_args(command + ['--view', '--view-port', '9000'])) \
        == ['recorder_node', 'live_view_node']
    assert job.observer_options(parser.parse_args(
        command + ['--view', '--view-port', '9000']))['view_port'] == 9000
    with pytest.raises(SystemExit):
        parser.parse_args(command + ['--view-port', '0'])
