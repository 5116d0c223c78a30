"""The graph contract as data and node processes (the whole graph runs in tests/test_graph.py)."""
import pathlib
import re
import time

import pytest

from betty_bringup import graph

REPO = pathlib.Path(__file__).resolve().parents[2]


def test_every_node_of_the_contract_is_a_console_script():
    for name, package in graph.NODES.items():
        setup = (REPO / package / 'setup.py').read_text()
        assert re.search(rf"'{name} = {package}\.", setup), (package, name)
        assert graph.executable(package, name).is_file()


def test_every_topic_names_known_nodes_and_a_ros_type():
    for topic in graph.TOPICS:
        assert topic.name.startswith('/')
        assert re.fullmatch(r'\w+/msg/\w+', topic.type), topic
        for node in topic.publishers + topic.subscribers:
            assert node in graph.NODES, (topic.name, node)


def test_sim_and_bridge_are_interchangeable_in_the_contract():
    for topic in graph.TOPICS:
        for side in (topic.publishers, topic.subscribers):
            assert ('sim_node' in side) == ('bridge_node' in side), topic.name


def test_a_missing_executable_says_where_it_looked():
    with pytest.raises(graph.NodeNotFound, match='no executable .nope. of package .betty_sim.'):
        graph.executable('betty_sim', 'nope')


def test_ros_args_spell_parameters_as_ros2_run_does():
    args = graph.ros_args(node_name='n', params={'rate_hz': 2.0, 'once': True, 'port': '/dev/x',
                                                 'ids': [1, 2]})
    assert args == ['--ros-args', '-r', '__node:=n', '-p', 'rate_hz:=2.0', '-p', 'once:=true',
                    '-p', 'port:=/dev/x', '-p', 'ids:=[1,2]']


def test_a_node_process_is_interrupted_once_and_exits_zero(tmp_path):
    proc = graph.NodeProcess('betty_kinematics', 'ik_node', log_dir=tmp_path).start()
    deadline = time.monotonic() + 30
    while 'ready' not in proc.log_text() and time.monotonic() < deadline:
        time.sleep(0.1)
    codes = graph.stop_all([proc, proc])      # listed twice: still one SIGINT
    assert codes == {'ik_node': 0}, proc.log_text()
