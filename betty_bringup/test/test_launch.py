"""Check of the launch files without the `launch` package (it is not on PyPI).

The files are parsed, not run. Every Node(...) they name must be a real package, an
executable in that package's console_scripts, and every parameter a name the node declares
(asked of the running node through its list_parameters service, since nodes may declare
parameters in loops).
"""
import ast
import pathlib
import re
import time

import pytest
from rcl_interfaces.srv import ListParameters
import rclpy

from betty_bringup import graph

REPO = pathlib.Path(__file__).resolve().parents[2]
LAUNCH_DIR = REPO / 'betty_bringup' / 'launch'
LAUNCH_FILES = sorted(LAUNCH_DIR.glob('*.launch.py'))


def console_scripts(package):
    setup = (REPO / package / 'setup.py').read_text()
    return dict(re.findall(r"'(\w+) = ([\w.]+):main'", setup))


@pytest.fixture(scope='module')
def declared_parameters(tmp_path_factory):
    """executable -> set of parameter names its running node declares."""
    rclpy.init()
    probe = rclpy.create_node('launch_probe')
    cache = {}

    def ask(package, executable):
        if executable in cache:
            return cache[executable]
        proc = graph.NodeProcess(package, executable,
                                 log_dir=tmp_path_factory.mktemp(executable)).start()
        try:
            client = probe.create_client(ListParameters, f'/{executable}/list_parameters')
            deadline = time.monotonic() + 20.0
            while not client.service_is_ready() and time.monotonic() < deadline:
                rclpy.spin_once(probe, timeout_sec=0.1)
            assert client.service_is_ready(), f'{executable} never came up: {proc.log_text()}'
            # a request sent before the service has matched the client's reply reader can go
            # unanswered (discovery is pairwise): ask again, each time with a fresh deadline
            future = None
            for _ in range(10):
                future = client.call_async(ListParameters.Request())
                answer_by = time.monotonic() + 3.0
                while not future.done() and time.monotonic() < answer_by:
                    rclpy.spin_once(probe, timeout_sec=0.1)
                if future.done():
                    break
            assert future.done(), f'{executable} did not answer list_parameters in 10 tries'
            cache[executable] = set(future.result().result.names)
        finally:
            proc.stop()
        return cache[executable]

    yield ask
    probe.destroy_node()
    rclpy.shutdown()


def launch_nodes(path):
    """(package, executable, [parameter names]) of every Node(...) call in a launch file."""
    found = []
    for call in ast.walk(ast.parse(path.read_text())):
        if not (isinstance(call, ast.Call) and getattr(call.func, 'id', None) == 'Node'):
            continue
        kw = {k.arg: k.value for k in call.keywords}
        params = []
        if 'parameters' in kw:
            for item in kw['parameters'].elts:
                params += [k.value for k in item.keys]
        found.append((kw['package'].value, kw['executable'].value, params))
    return found


def test_there_are_sim_and_robot_launch_files():
    assert {p.name for p in LAUNCH_FILES} >= {'sim.launch.py', 'robot.launch.py'}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_names_only_real_packages_executables_parameters(path,
                                                                    declared_parameters):
    nodes = launch_nodes(path)
    assert nodes, f'{path.name} starts no node'
    for package, executable, params in nodes:
        assert (REPO / package / 'package.xml').is_file(), f'{path.name}: no package {package}'
        scripts = console_scripts(package)
        assert executable in scripts, f'{path.name}: {package} has no executable {executable}'
        missing = set(params) - declared_parameters(package, executable)
        assert not missing, f'{path.name}: {package}/{executable} declares no {missing}'


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_arguments_are_declared_before_use(path):
    text = path.read_text()
    used = set(re.findall(r"LaunchConfiguration\('(\w+)'\)", text))
    declared = set(re.findall(r"DeclareLaunchArgument\('(\w+)'", text))
    assert used <= declared, f'{path.name}: undeclared launch arguments {used - declared}'


def test_sim_and_robot_differ_only_by_the_hardware_node():
    def executables(name):
        return {e for _, e, _ in launch_nodes(LAUNCH_DIR / name)}
    sim, robot = executables('sim.launch.py'), executables('robot.launch.py')
    assert sim - robot == {'sim_node'}
    assert robot - sim == {'bridge_node', 'image_publisher'}
