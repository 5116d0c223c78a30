"""betty jog: the key core, and the command on a pty against sim_node (the joint moves; the
wall scene refuses the shoulder, the line names the wall)."""
import fcntl
import os
import pty
import re
import select
import subprocess
import sys
import termios
import time

import numpy as np
import pytest

from betty_bringup import job
from betty_bringup import jog
from betty_description import default

M = default()
NAMES = M.joint_names


def make_jog(step_rad=0.05):
    j = jog.Jog(NAMES, M.limits_rad(), M.pose('home'), step_rad,
                NAMES.index('r_shoulder_lateral'))
    j.observe(M.pose('home'))
    return j


def test_keys_pick_a_joint_and_step_it_from_its_goal():
    j = make_jog()
    lateral = NAMES.index('r_shoulder_lateral')
    assert j.key('+').command == {'r_shoulder_lateral': pytest.approx(0.05)}
    # the next step starts from the goal sent, not from where the joint sags to
    j.observe(M.pose('home') + 0.01)
    assert j.key('\x1b[A').command == {'r_shoulder_lateral': pytest.approx(0.10)}
    assert j.key('-').command == {'r_shoulder_lateral': pytest.approx(0.05)}
    assert j.key(']').command is None and j.step_rad == pytest.approx(0.1)
    j.key('[')
    j.key('[')
    assert j.step_rad == pytest.approx(0.025)
    assert j.key('5').text.startswith(' 5 r_shoulder_frontal') and j.joint == 4
    assert j.key('0').text.startswith('10 l_elbow')
    assert j.key('n').text.startswith(' 1 head_pan')       # wraps around
    assert j.key('p').text.startswith('10 l_elbow')
    assert j.goals[lateral] == pytest.approx(0.05)


def test_a_refusal_puts_the_goal_back_and_names_the_reason():
    j = make_jog()
    j.key('+')
    line = j.refused('sim/commands: COLLISION at the commanded pose: ... the wall')
    assert line.startswith('refused: sim/commands: COLLISION') and 'wall' in line
    assert j.goals[NAMES.index('r_shoulder_lateral')] == pytest.approx(0.0)


def test_home_quit_and_unknown_keys():
    j = make_jog()
    j.key('+')
    home = j.key('h')
    assert home.command == dict(zip(NAMES, M.pose('home').tolist()))
    np.testing.assert_allclose(j.goals, M.pose('home'))
    assert j.key('q').quit and j.key('\x04').quit
    assert 'does nothing' in j.key('x').text and j.key('x').command is None
    assert jog.Jog(NAMES, M.limits_rad(), M.pose('home')).key('+').command is None


def test_the_step_stays_within_its_bounds():
    j = make_jog(step_rad=0.4)
    j.key(']')
    assert j.step_rad == jog.STEP_MAX_RAD
    j = make_jog(step_rad=0.0015)
    j.key('[')
    assert j.step_rad == jog.STEP_MIN_RAD


def test_read_keys_keeps_arrows_whole_across_reads():
    assert jog.read_keys('a\x1b[Bq') == (['a', '\x1b[B', 'q'], '')
    keys, rest = jog.read_keys('+\x1b[')
    assert keys == ['+'] and rest == '\x1b['
    assert jog.read_keys(rest + 'A') == (['\x1b[A'], '')


# -- betty jog on a pty against sim_node ----------------------------------------------------
def _own_terminal():
    """In the child: a session of its own with the pty as its controlling terminal, as in a
    shell (so Ctrl-C on the pty is SIGINT to it)."""
    os.setsid()
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class Terminal:
    """`betty jog` on a pty: keys in, the lines it shows out."""

    def __init__(self, env):
        master, slave = pty.openpty()
        self.proc = subprocess.Popen([sys.executable, '-m', 'betty_bringup.cli', 'jog',
                                      '--step-rad', '0.05', '--joint', 'r_shoulder_lateral'],
                                     stdin=slave, stdout=slave, stderr=slave, env=env,
                                     close_fds=True, preexec_fn=_own_terminal)
        os.close(slave)
        self.fd = master
        self.text = ''

    def read_until(self, pattern, timeout_s=30.0, since=0) -> re.Match:
        """The last match of `pattern` in the output from offset `since` on."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = list(re.finditer(pattern, self.text[since:]))
            if found:
                return found[-1]
            ready, _, _ = select.select([self.fd], [], [], 0.1)
            if ready:
                try:
                    self.text += os.read(self.fd, 4096).decode(errors='replace')
                except OSError:            # the child closed the pty
                    break
        raise AssertionError(f'no {pattern!r} in the output of betty jog:\n{self.text}')

    def press(self, keys: str) -> None:
        os.write(self.fd, keys.encode())

    def position(self, wait_s=0.0) -> float:
        """The joint's position as the twin reports it (the 'at' of the status line)."""
        time.sleep(wait_s)
        mark = len(self.text)
        self.press('6')                    # picks r_shoulder_lateral again: a status line
        m = self.read_until(r' 6 r_shoulder_lateral: goal [-+.\d]+ rad, at ([-+.\d]+) rad',
                            since=mark)
        return float(m.group(1))

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)
        os.close(self.fd)


@pytest.fixture
def twin_domain():
    """sim_node in the wall scene (wall clock) in a ROS domain of its own -> the env."""
    domain, lock = job.claim_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), MUJOCO_GL='egl')
    sim = subprocess.Popen([sys.executable, '-m', 'betty_sim.sim_node', '--ros-args',
                            '-p', 'scene:=wall', '-p', 'real_time_factor:=1.0'],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    yield env
    sim.terminate()
    sim.wait(20)
    lock.close()


def test_betty_jog_moves_the_joint_and_the_wall_refuses_it(twin_domain):
    term = Terminal(twin_domain)
    try:
        term.read_until(r'r_shoulder_lateral: goal', 60.0)
        start = term.position()
        assert abs(start) < 0.05
        term.press(']]]')                  # step 0.4 rad
        term.read_until(r'step 0\.400 rad')
        mark = len(term.text)
        term.press('+')                    # 0.4 rad on from where it stood: clear of the wall
        goal = float(term.read_until(r'goal ([-+.\d]+) rad', since=mark).group(1))
        # both are printed to 3 decimals, and the joint may settle between the reading and
        # the key: a step of 0.4 rad, not of another size
        assert goal == pytest.approx(start + 0.4, abs=5e-3)
        deadline = time.monotonic() + 20.0
        at = start
        while time.monotonic() < deadline and abs(at - goal) > 0.03:
            at = term.position(wait_s=0.3)
        assert abs(at - goal) < 0.03, term.text
        mark = len(term.text)
        term.press('+')                    # 0.8 rad: the upper arm into the wall
        line = term.read_until(r'refused: sim/commands: [^\r\n]*(COLLISION[^\r\n]*)',
                               since=mark)
        assert 'from the wall' in line.group(1), line.group(0)
        assert abs(term.position(wait_s=1.0) - goal) < 0.03     # it stayed where it was
        mark = len(term.text)
        term.press('+')                    # the goal went back: the same refusal again
        term.read_until(r'refused: .*from the wall', since=mark)
        term.press('h')
        term.read_until(r'home: ')
        term.press('q')
        assert term.proc.wait(20) == 0
        assert 'betty jog: exit 0: quit' in term.read_until(r'betty jog: exit 0: quit').group(0)
    finally:
        term.close()
    term = Terminal(twin_domain)                   # Ctrl-C: exit 130, the terminal restored
    try:
        term.read_until(r'r_shoulder_lateral: goal', 60.0)
        term.press('\x03')
        assert term.proc.wait(20) == 130
        term.read_until(r'betty jog: exit 130: interrupted')
        assert termios.tcgetattr(term.fd)[3] & termios.ICANON      # canonical mode again
    finally:
        term.close()


def test_without_a_running_graph_jog_exits_1_naming_it():
    domain, lock = job.claim_domain()
    try:
        done = subprocess.run([sys.executable, '-m', 'betty_bringup.cli', 'jog',
                               '--state-timeout-s', '1', '--ros-domain-id', str(domain)],
                              stdin=subprocess.DEVNULL, capture_output=True, text=True,
                              timeout=60)
    finally:
        lock.close()
    assert done.returncode == 1
    assert 'no /joint_states within 1 s' in done.stderr


def test_a_bad_joint_is_exit_2():
    done = subprocess.run([sys.executable, '-m', 'betty_bringup.cli', 'jog', '--joint',
                           'r_wrist'], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and "--joint 'r_wrist' is not a joint" in done.stderr
