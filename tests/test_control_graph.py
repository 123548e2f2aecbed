"""The node graph in separate processes, in lockstep: sim, planner, delta, controller."""

import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from graph_testing import (
    STARTUP_TIMEOUT_S,
    TRACE_TIMEOUT_S,
    Graph,
    node_commands,
    running_graph,
    script,
)
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_testing import spin_until

from eyerobot_common import graph
from eyerobot_common.messages import stamp_seconds
from eyerobot_msgs.msg import ControllerStatus, TaskDelta
from eyerobot_msgs.srv import EnterEye, StartPath

pytestmark = pytest.mark.ros

UM = 1e-6


def enter_eye(node) -> None:
    """Ask the controller to enter; a refusal for a hold on a state late for a moment (a
    loaded machine; the graph tests' controller resumes by itself) is asked again."""
    enter = node.create_client(EnterEye, graph.ENTER_EYE.name)
    spin_until(node, enter.service_is_ready, STARTUP_TIMEOUT_S, 'enter_eye')
    deadline = time.monotonic() + HOLD_GIVE_UP_S
    while True:
        future = enter.call_async(EnterEye.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
        answer = future.result()
        if answer.accepted or 'measured state is' not in answer.message or \
                time.monotonic() > deadline:
            break
        rclpy.spin_once(node, timeout_sec=0.2)
    assert answer.accepted, answer.message


HOLD_GIVE_UP_S = 10.0  # a hold this long (wall clock) ends the wait


def wait_finished(node, graph: Graph, timeout_s: float = TRACE_TIMEOUT_S) -> None:
    """Until DONE or FAULT, or a hold that lasts: a hold on state gone stale for a moment
    (a loaded machine stalls the loop) passes when the state is fresh again."""
    holding_since = []

    def finished() -> bool:
        state = graph.status[-1].state
        if state != ControllerStatus.HOLDING:
            holding_since.clear()
        elif not holding_since:
            holding_since.append(time.monotonic())
        return state in (ControllerStatus.DONE, ControllerStatus.FAULT) or bool(
            holding_since and time.monotonic() - holding_since[0] > HOLD_GIVE_UP_S)

    spin_until(node, finished, timeout_s, 'the square to be traced')


def test_the_square_is_traced_through_the_trocar_in_lockstep():
    with running_graph('control_graph_test', node_commands()) as (node, graph):
        enter_eye(node)
        wait_finished(node, graph)
        graph.alive()
        assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
        order = graph.reached_in_order()
        assert order == list(range(len(order))) and len(order) > 15
        first = {}
        for s in graph.status:  # the status at the moment each sample was reached
            if s.event == ControllerStatus.EVENT_REACHED and \
                    s.event_source == TaskDelta.SOURCE_PLANNER:
                first.setdefault(s.event_index, s)
        assert max(s.tip_error for s in first.values()) < 1 * UM
        tracking = [s for s in graph.status if s.state == ControllerStatus.TRACKING]
        assert max(s.rcm_error for s in tracking) < 1 * UM


def _call(node, client, request):
    spin_until(node, client.service_is_ready, STARTUP_TIMEOUT_S, client.srv_name)
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
    assert future.done(), f'no answer from {client.srv_name}'
    return future.result()


def test_a_new_shape_mid_trace_is_refused_and_the_trace_is_one_plans():
    with running_graph('mid_trace_shape_test', node_commands()) as (node, watched):
        start_path = node.create_client(StartPath, graph.START_PATH.name)
        set_planner = node.create_client(
            SetParameters, f'{graph.node_name("planner")}/set_parameters')
        enter_eye(node)
        spin_until(node, lambda: watched.status[-1].tracing_path and
                   watched.status[-1].index >= 5, TRACE_TIMEOUT_S, 'the square mid-trace')
        answer = _call(node, start_path, StartPath.Request(shape='circle'))
        assert not answer.accepted, answer.message
        assert 'the controller is tracing square (sample' in answer.message, answer.message
        result = _call(node, set_planner, SetParameters.Request(parameters=[
            Parameter(name='rotation_rad', value=ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE, double_value=0.5))])).results[0]
        assert not result.successful and 'the controller is tracing' in result.reason
        wait_finished(node, watched)
        watched.alive()
        done = watched.status[-1]
        assert done.state == ControllerStatus.DONE and not done.tracing_path, done.text
        order = watched.reached_in_order()
        assert order == list(range(len(order)))
        # The next steady status has the state's own text: the square's count, all reached.
        spin_until(node, lambda: watched.status[-1].text.startswith('path done'), 10.0,
                   'the path done')
        assert watched.status[-1].text == f'path done: {len(order)} samples reached'
        # Done: another shape is planned.
        answer = _call(node, start_path, StartPath.Request(shape='circle'))
        assert answer.accepted and answer.message.startswith('planned circle'), answer.message


def test_jog_moves_the_tip_by_its_delta_and_refusals_exit_non_zero():
    # Every node on the fallback executor here (single_threaded; the other tests run the
    # default, events: nodes.py).
    fallback = {name: ['executor:=single_threaded'] for name in
                ('sim', 'planner', 'delta', 'controller')}
    with running_graph('jog_test', node_commands(delta_source='manual', extra=fallback),
                       watch=('tips',)) as (node, graph):
        # At rest from the start: the simulator's keep-alive repeats the pose every 0.2 s.
        spin_until(node, lambda: len(graph.tips) > 2, STARTUP_TIMEOUT_S, 'tip poses')
        before, before_stamp = graph.tips[-1].pose.position, graph.tips[-1].header.stamp
        jog = subprocess.run([sys.executable, script('eyerobot-jog'), '--um', '--dz', '20',
                              '--dx', '-5'], capture_output=True, text=True, timeout=60)
        assert jog.returncode == 0, jog.stdout + jog.stderr
        assert jog.stdout.startswith('reached')
        # While the jog ran, this node did not spin: older poses wait in the queue. Once the
        # move is done the loop has nothing to do and sim time stands still: the simulator's
        # keep-alive repeats the last pose, with the same stamp, later than before the jog.
        def at_rest() -> bool:
            last, previous = (stamp_seconds(t.header.stamp) for t in graph.tips[-1:-3:-1])
            return last == previous > stamp_seconds(before_stamp)
        spin_until(node, at_rest, STARTUP_TIMEOUT_S, 'the tip at rest after the jog')
        after = graph.tips[-1].pose.position
        moved = np.array([after.x - before.x, after.y - before.y, after.z - before.z])
        np.testing.assert_allclose(moved, [-5 * UM, 0, 20 * UM], atol=1e-9)
        refused = subprocess.run([sys.executable, script('eyerobot-jog'), '--dx', '0.5'],
                                 capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and 'max_manual_delta_m' in refused.stdout, refused.stdout
        bad = subprocess.run([sys.executable, script('eyerobot-jog'), '--dx', 'nan'],
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and 'finite' in bad.stderr
        graph.alive()
