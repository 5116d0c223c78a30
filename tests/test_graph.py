"""The whole node graph: every node as its own process, checked with the rclpy graph API."""
import time

import cv2
import numpy as np
import pytest
import rclpy

from betty_bringup import graph


@pytest.fixture(scope='module')
def ros_node():
    rclpy.init()
    node = rclpy.create_node('graph_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


@pytest.fixture(scope='module')
def running_graph(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('graph')
    photo = tmp / 'photo.png'
    cv2.imwrite(str(photo), np.full((48, 64, 3), 127, np.uint8))
    params = {
        'image_publisher': {'source': str(photo), 'rate_hz': 2.0},
        # a port that does not exist: the bridge must come up anyway and retry in background
        'bridge_node': {'port': str(tmp / 'no-such-tty')},
        'sim_node': {'real_time_factor': 1.0},
        'recorder_node': {'path': str(tmp / 'run.mcap')},
        'live_view_node': {'port': 0},            # any free port: other sessions may run
    }
    procs = [graph.NodeProcess(pkg, name, params=params.get(name), log_dir=tmp)
             for name, pkg in graph.NODES.items()]
    for p in procs:
        p.start()
    yield procs
    graph.stop_all(procs)


def endpoints(node, topic):
    pubs = {(i.node_name, i.topic_type) for i in node.get_publishers_info_by_topic(topic)}
    subs = {(i.node_name, i.topic_type) for i in node.get_subscriptions_info_by_topic(topic)}
    return pubs, subs


def missing_endpoints(node):
    missing = []
    for topic in graph.TOPICS:
        pubs, subs = endpoints(node, topic.name)
        missing += [f'{topic.name}: publisher {n} ({topic.type})' for n in topic.publishers
                    if (n, topic.type) not in pubs]
        missing += [f'{topic.name}: subscriber {n} ({topic.type})' for n in topic.subscribers
                    if (n, topic.type) not in subs]
    return missing


def test_every_design_topic_has_its_endpoints(ros_node, running_graph):
    deadline = time.monotonic() + 30.0
    missing = missing_endpoints(ros_node)
    while missing and time.monotonic() < deadline:
        rclpy.spin_once(ros_node, timeout_sec=0.2)
        missing = missing_endpoints(ros_node)
    dead = [f'{p.name} exited {p.process.returncode}: {p.log_text()[-800:]}'
            for p in running_graph if not p.alive()]
    assert not dead, dead
    assert not missing, missing


def test_no_endpoint_uses_a_wrong_type(ros_node, running_graph):
    for topic in graph.TOPICS:
        pubs, subs = endpoints(ros_node, topic.name)
        wrong = {(n, t) for n, t in pubs | subs if t != topic.type}
        assert not wrong, f'{topic.name} expects {topic.type}, found {wrong}'


def test_every_node_exits_zero_within_5_s_of_sigint(running_graph):
    # runs last in this module: stops the graph
    t0 = time.monotonic()
    codes = graph.stop_all(running_graph, timeout_s=5.0)
    elapsed = time.monotonic() - t0
    logs = {p.name: p.log_text()[-600:] for p in running_graph if codes[p.name] != 0}
    assert all(code == 0 for code in codes.values()), (codes, logs)
    assert elapsed < 5.5
