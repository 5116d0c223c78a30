"""`betty draw` end to end on the twin: two real face photos, one photo with no face, bad input.

Each run starts the real nodes as processes (vision, planner, ik, sim) and draws in MuJoCo.
"""
import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from betty_vision import data as vision_data

BETTY = pathlib.Path(sys.prefix) / 'bin' / 'betty'
FACES = ['default_face.png', 'grace_hopper.jpg']
NO_FACE = 'no_face_coffee.png'
OUTPUTS = ('edges.png', 'plan.svg', 'drawing.png', 'render.png', 'report.json')


def betty_draw(*args, timeout_s=600):
    return subprocess.run([str(BETTY), 'draw', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout_s)


@pytest.fixture(scope='module', params=FACES)
def drawn(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(pathlib.Path(request.param).stem)
    result = betty_draw(vision_data.path(request.param), '--out', out)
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


def test_unreadable_image_exits_2(tmp_path):
    bad = tmp_path / 'not_an_image.png'
    bad.write_bytes(b'this is not a PNG')
    result = betty_draw(bad, '--out', tmp_path / 'out')
    assert result.returncode == 2
    assert 'cannot read' in result.stderr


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
                                              'sim_node'}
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
    assert len(logs) == 4
    pids = [int(p) for p in subprocess.run(['pgrep', '-P', str(proc.pid)], capture_output=True,
                                           text=True).stdout.split()]
    assert len(pids) == 4, pids                   # the four nodes, children of the job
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
