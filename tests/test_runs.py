"""Two runs on one ROS_DOMAIN_ID find each other out (eyerobot_common.runs): the nodes of
a run refuse to go on and say why, instead of taking the other run's messages."""

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from graph_testing import STARTUP_TIMEOUT_S, node_commands, running_graph
from ros_testing import spin_until
from std_msgs.msg import String
from std_srvs.srv import Trigger

from eyerobot_common import graph
from eyerobot_common.runs import RunWatch, announcement, describe_other
from eyerobot_msgs.msg import ControllerStatus

pytestmark = pytest.mark.ros

DEMO_START_S = 120.0  # a demo's nodes up, on a loaded 2-core machine [s]


def test_an_announcement_is_read_back_and_anything_else_is_none():
    run_id, who = describe_other(announcement('run-a', '/elsewhere/sim').data)
    assert run_id == 'run-a' and who.startswith('/elsewhere/sim, pid ')
    for text in ('', 'not json', '[]', '{"run_id": 3, "node": "x", "pid": 1, "host": "h"}',
                 json.dumps({'run_id': 'b'}), json.dumps({'run_id': '', 'node': 'x',
                                                          'pid': 1, 'host': 'h'})):
        assert describe_other(text) is None, text


def test_two_runs_hear_each_other_and_one_run_hears_nothing():
    rclpy.init()
    nodes = [rclpy.create_node(name) for name in ('run_a1', 'run_a2', 'run_b')]
    heard = {}
    try:
        def hearer(name):
            return lambda text: heard.setdefault(name, text)

        watches = {node.get_name(): RunWatch(node, 'b' if node.get_name() == 'run_b' else 'a',
                                             hearer(node.get_name()))
                   for node in nodes}
        stranger = nodes[0].create_publisher(String, graph.RUN.name, graph.qos(graph.RUN))
        stranger.publish(String(data='hello'))  # no announcement: ignored, with a warning

        def spin_all():
            for node in nodes:
                rclpy.spin_once(node, timeout_sec=0.05)
            return len(heard) == 3 and all(w.ignored for w in watches.values())

        spin_until(nodes[0], spin_all, STARTUP_TIMEOUT_S, 'each node to hear the other run')
        assert 'run b (/run_b, pid ' in heard['run_a1'] and 'run b' in heard['run_a2']
        assert 'run a (/run_a' in heard['run_b']
        assert 'another eyerobot run is on ROS_DOMAIN_ID' in heard['run_b']
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown()


def test_a_graph_that_hears_another_run_stops_and_says_so():
    commands = node_commands(extra={name: ['run_id:=this-run']
                                    for name in ('sim', 'planner', 'delta', 'controller')})
    with running_graph('runs_test', commands) as (node, running):
        intruder = node.create_publisher(String, graph.RUN.name, graph.qos(graph.RUN))
        intruder.publish(announcement('other-run', '/elsewhere/controller'))
        spin_until(node, lambda: running.status and
                   running.status[-1].state == ControllerStatus.FAULT, STARTUP_TIMEOUT_S,
                   'the controller to stop')
        text = running.status[-1].text
        assert 'another eyerobot run is on ROS_DOMAIN_ID' in text and 'run other-run' in text
        trace = node.create_client(Trigger, graph.TRACE.name)
        spin_until(node, trace.service_is_ready, STARTUP_TIMEOUT_S, 'the trace service')
        future = trace.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
        assert not future.result().success and 'run other-run' in future.result().message
        running.alive()


# The first demo must still run when the second's nodes come up, however long they take
# on a loaded machine: on the wall clock, with its actuators at a thousandth of their
# speed, its entry alone takes minutes (it ends when it finds the second run).
SLOW = ('--realtime', '--set', 'controller.actuator_speed_share=0.001')


def _demo(out: Path, *options: str) -> subprocess.Popen:
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    return subprocess.Popen([sys.executable, demo, '--shape', 'circle', '--fidelity', 'ideal',
                             *options, '--out', str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def test_two_demos_on_one_domain_both_stop_at_once_with_the_reason(tmp_path):
    """As a new user did: a second demo with the same ROS_DOMAIN_ID (this test's) while
    the first runs. Before, they took each other's messages without a word."""
    first = _demo(tmp_path / 'first', *SLOW)
    rclpy.init()
    node = rclpy.create_node('two_demos_test')
    statuses = []
    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, statuses.append,
                             graph.qos(graph.CONTROLLER_STATUS))
    procs = [first]
    try:
        spin_until(node, lambda: statuses or first.poll() is not None, DEMO_START_S,
                   "the first demo's controller")
        second = _demo(tmp_path / 'second')
        procs.append(second)
        outputs = [proc.communicate(timeout=DEMO_START_S)[0] for proc in procs]
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    for proc, output in zip(procs, outputs, strict=True):
        assert proc.returncode == 1, output[-3000:]
        assert 'another eyerobot run is on ROS_DOMAIN_ID' in output, output[-3000:]
        assert 'Traceback' not in output
    assert 'samples planned / reached' not in outputs[1] or \
        json.loads((tmp_path / 'second' / 'report.json').read_text())['samples_reached'] == 0
