"""Faults in the node graph: lost messages and a simulator killed in the middle of a trace."""

import json
import os
import re
import signal
import time

import pytest
import rclpy
from graph_testing import (
    STARTUP_TIMEOUT_S,
    STATE_TIMEOUT_S,
    node_commands,
    reached_in_order,
    running_graph,
)
from ros_testing import ChildProcess, spin_until
from std_srvs.srv import Trigger
from test_control_graph import enter_eye, wait_finished

from eyerobot_common import graph
from eyerobot_common.graph import CONTROLLER_STATUS, qos
from eyerobot_msgs.msg import ControllerStatus

pytestmark = pytest.mark.ros


# The controller checks the state's age every 0.1 s (wall clock); on a shared 2-core
# machine a process can stall for a second. The hold must come, and for the right
# reason (the age it reports, beyond the timeout: the property), within a bound several
# times the timeout (10 s for 2 s; bench/safety.py measured the hold at the shipped 0.5 s
# on the loaded 2-core machine: 0.53 s at the median, 0.65 s at worst).
HOLD_WITHIN_S = 5 * STATE_TIMEOUT_S
# While the hold latches, the controller's statuses keep coming (one every 0.1 s of its
# wall clock, and on each change): this many in a row after the state is back must all
# say HOLDING. Counted, not slept: a loaded machine only makes them come later.
LATCHED_STATUSES = 10


def test_every_sample_exactly_once_when_a_third_of_the_handshake_is_lost():
    drops = {name: ['drop_share:=0.3'] for name in ('planner', 'delta', 'controller')}
    # About half the samples lose a message and are asked for again: after 50 ms of wall
    # time, not the default 200 ms (the loop waits meanwhile), to keep the test short.
    drops['controller'].append('request_timeout_s:=0.05')
    with running_graph('faults_drop_test', node_commands(extra=drops)) as (node, graph):
        enter_eye(node)
        wait_finished(node, graph)
        graph.alive()
        assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
        order = graph.reached_in_order()
        assert order == list(range(len(order))) and len(order) > 15


def _resume(node) -> None:
    client = node.create_client(Trigger, graph.RESUME.name)
    spin_until(node, client.service_is_ready, STARTUP_TIMEOUT_S, 'the resume service')
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
    assert future.result().success, future.result().message


def test_sim_killed_mid_trace_holds_until_resume_after_restart():
    # The hold on stale state latches (the default): the operator resumes.
    commands = node_commands(extra={'controller': ['resume_on_fresh_state:=false']})
    with running_graph('faults_sim_test', commands) as (node, graph):
        enter_eye(node)
        spin_until(node, lambda: len(graph.reached_in_order()) >= 8, STARTUP_TIMEOUT_S, '8 samples')
        # Where the robot is when the simulator dies: its last measured state, taken from
        # here on (a stream of every period, not watched before; see graph_testing.Graph).
        graph.watch_measured()
        spin_until(node, lambda: graph.measured, STARTUP_TIMEOUT_S, 'the measured state')
        os.kill(graph.children['sim'].proc.pid, signal.SIGKILL)
        graph.children['sim'].proc.wait(10)
        spin_until(node, lambda: graph.status[-1].state == ControllerStatus.HOLDING,
                   HOLD_WITHIN_S, f'the controller to hold (state_timeout_s {STATE_TIMEOUT_S} '
                   's; the bound is 5 times it, from the kill)')
        # It held because the state went stale, not earlier: the age it saw.
        age = re.search(r'measured state is ([0-9.]+) s old', graph.status[-1].text)
        # (> the timeout, printed to 1 ms: 2.0004 s reads 2.000)
        assert age and float(age.group(1)) >= STATE_TIMEOUT_S, graph.status[-1].text
        graph.alive('sim')
        # The robot stays where it was: the restarted simulator starts from there.
        where = ','.join(repr(v) for v in graph.measured[-1].position)
        restarted = [*commands['sim'], '-p', f'initial_actuators:=[{where}]']
        graph.children['sim'] = ChildProcess(restarted)
        spin_until(node, lambda: 'back where it was left' in graph.status[-1].text, 30.0,
                   'the controller to see the state back')
        back = len(graph.status) - 1
        spin_until(node, lambda: len(graph.status) >= back + LATCHED_STATUSES, 30.0,
                   f'{LATCHED_STATUSES} statuses after the state came back')
        latched = graph.status[back:]
        assert all(s.state == ControllerStatus.HOLDING for s in latched), \
            [(s.state, s.text) for s in latched]  # latched: until the resume
        _resume(node)
        wait_finished(node, graph, 120.0)
        graph.alive()
        assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
        order = graph.reached_in_order()
        assert order == list(range(len(order))) and len(order) > 15


def test_controller_killed_and_restarted_resumes_from_the_last_reached_sample(tmp_path):
    progress = tmp_path / 'progress.json'
    commands = node_commands(extra={'controller': [f'progress_file:={progress}']})
    with running_graph('faults_controller_test', commands) as (node, graph):
        # Each status with the time its publisher sent it (the middleware's source
        # timestamp, the system clock): the dead controller's were all sent before it was
        # killed, the restarted one's after it started, however late either comes here.
        sent = []
        node.create_subscription(ControllerStatus, CONTROLLER_STATUS.name,
                                 lambda m, info: sent.append((info['source_timestamp'], m)),
                                 qos(CONTROLLER_STATUS, 100))
        enter_eye(node)
        spin_until(node, lambda: len(graph.reached_in_order()) >= 8, STARTUP_TIMEOUT_S, '8 samples')
        os.kill(graph.children['controller'].proc.pid, signal.SIGKILL)
        graph.children['controller'].proc.wait(10)
        killed_ns = time.time_ns()
        resume_at = json.loads(progress.read_text())['next_sample']
        restarted = ChildProcess(commands['controller'])
        graph.children['controller'] = restarted

        def new() -> list[ControllerStatus]:
            return [m for t, m in sent if t > killed_ns]
        spin_until(node, lambda: new() and new()[-1].state == ControllerStatus.DONE, 120.0,
                   'the rest of the path')
        graph.alive()
        # What the dead controller reached, as far as its statuses came (all of them that
        # ever will have by now): the file is written before the status goes out, so at
        # most the last event is unseen.
        before = reached_in_order([m for t, m in sent if t < killed_ns])
        assert before == list(range(len(before))) and len(before) in (resume_at - 1, resume_at)
        # The new controller went on at the file's sample (its own word: the first samples
        # it reaches can pass before this test has discovered its status publisher) ...
        assert f'resumed the path at sample {resume_at}' in restarted.output()
        # ... and then reached one sample after the other up to the end (DONE).
        after = reached_in_order(new())
        assert after and after[0] >= resume_at
        assert after == list(range(after[0], after[0] + len(after)))
