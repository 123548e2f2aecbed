"""The live Foxglove bridge, driven as the Foxglove app drives it: a WebSocket client
subscribes, decodes with the schemas it was given, calls services, reads and sets
parameters, publishes; bad input is refused and changes nothing. Commanding needs control
on and the run's token: a read-only bridge and a client without the token view, and
each of their commands is refused with the reason."""

import math
import subprocess
import sys
import time

import pytest
import rclpy
from foxglove_client import FoxgloveClient
from graph_testing import TOKEN, script, with_token
from rclpy.serialization import serialize_message
from ros_testing import STARTUP_TIMEOUT_S, ChildProcess, free_port, spin_until
from std_srvs.srv import Trigger

from eyerobot_common import graph
from eyerobot_foxglove.bridge_node import CONTROL_TOKEN
from eyerobot_msgs.msg import TaskDelta

pytestmark = pytest.mark.ros

ANSWER_TIMEOUT_S = 10.0
MANUAL_TIMEOUT_S = 30.0  # a manual delta through the bridge, sent again every RESEND_S
RESEND_S = 1.0
REFUSED_INDEX = 99       # the index of what the bridge must not pass on


def key(node: str, parameter: str) -> str:
    """A parameter as the bridge names it: <node>.<parameter>."""
    return f'{graph.NAMESPACE}/{node}.{parameter}'


def connected(port: int) -> FoxgloveClient:
    """A client once the graph's channels and services are there."""
    client = FoxgloveClient.connect_to(port, STARTUP_TIMEOUT_S)
    client.wait(lambda: {graph.ROBOT_DESCRIPTION.name, graph.MEASURED_JS.name,
                         graph.CONTROLLER_STATUS.name} <= set(client.channels) and
                graph.HOLD.name in client.services, STARTUP_TIMEOUT_S,
                'the graph\'s channels and services')
    return client


def set_and_wait(client, values: dict) -> dict:
    request = client.set_parameters(values)
    client.wait(lambda: request in client.parameters, ANSWER_TIMEOUT_S, 'the set answer')
    return client.parameters[request]


@pytest.fixture(scope='module')
def bridges():
    """The graph with two bridges: one with control on, whose client has given the run's
    token, and one read-only (the default)."""
    port, read_only_port = free_port(), free_port()
    nodes = [ChildProcess([script('eyerobot-sim'), '--ros-args', '-p', 'timing:=lockstep',
                           '-p', 'fidelity:=ideal']),
             ChildProcess([script('eyerobot-controller')]),
             ChildProcess([script('eyerobot-delta'), '--ros-args', '-p', 'source:=manual']),
             ChildProcess([script('eyerobot-viz')]),
             ChildProcess([script('eyerobot-foxglove'), '--ros-args', '-p', f'port:={port}',
                           '-p', 'max_calls_per_s:=5', '-p', 'allow_control:=true'],
                          env=with_token()),
             ChildProcess([script('eyerobot-foxglove'), '--ros-args', '-p',
                           f'port:={read_only_port}', '-r', '__node:=foxglove_read_only'],
                          env=with_token())]
    try:
        client = connected(port)
        assert set_and_wait(client, {CONTROL_TOKEN: TOKEN}) == {CONTROL_TOKEN: ''}
        client.wait(lambda: any('may command' in s['message'] for s in client.statuses),
                    ANSWER_TIMEOUT_S, 'control granted')
        yield client, connected(read_only_port), port
        client.close()
    finally:
        for node in reversed(nodes):
            node.stop()


@pytest.fixture(scope='module')
def bridge(bridges):
    client, _, _ = bridges
    return client, None


def test_topics_come_with_their_schema_and_raw_cdr(bridge):
    client, _ = bridge
    channel = client.channels[graph.MEASURED_JS.name]
    assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
    assert channel['schemaName'] == 'sensor_msgs/msg/JointState'
    assert '\nMSG: std_msgs/Header\n' in channel['schema']  # as rosbag2 writes it
    # A latched topic, subscribed to late, comes again; a live one keeps coming.
    urdf = client.subscribe(graph.ROBOT_DESCRIPTION.name)
    state = client.subscribe(graph.MEASURED_JS.name)
    client.wait(lambda: urdf in client.messages and state in client.messages,
                ANSWER_TIMEOUT_S, 'the robot description and a measured state')
    assert '<robot name="eyerobot">' in client.decode(
        graph.ROBOT_DESCRIPTION.name, client.messages[urdf][0]).data
    measured = client.decode(graph.MEASURED_JS.name, client.messages[state][-1])
    assert list(measured.name) == ['L1', 'L2', 'L3', 'L4', 'L5', 'R6']


def _answer(client, call):
    client.wait(lambda: call in client.responses or call in client.failures,
                ANSWER_TIMEOUT_S, f'the answer to call {call}')
    return client.responses.get(call), client.failures.get(call)


def test_services_are_called_and_bad_calls_refused(bridge):
    client, _ = bridge
    response, failure = _answer(client, client.call(graph.HOLD.name,
                                                    serialize_message(Trigger.Request())))
    assert failure is None
    held = client.decode_response(graph.HOLD.name, response)
    assert held.success and held.message == 'hold requested'
    time.sleep(1.1)  # a fresh second of calls (max_calls_per_s:=5)
    response, failure = _answer(client, client.call(graph.RESUME.name,
                                                    serialize_message(Trigger.Request())))
    assert failure is None and client.decode_response(graph.RESUME.name, response).success
    # Junk bytes, a wrong encoding, an unknown service: refused, with the reason.
    _, failure = _answer(client, client.call(graph.ENTER_EYE.name, b'\x00\x01\x00\x00\xff'))
    assert 'does not decode' in failure
    _, failure = _answer(client, client.call(graph.HOLD.name, b'{}', encoding='json'))
    assert 'encoding' in failure.lower()  # the server refuses it before the bridge
    _, failure = _answer(client, client.call(graph.HOLD.name, b'', service_id=99_999))
    assert failure
    time.sleep(1.1)  # at least: the calls above are out of the bridge's one-second window
    sent = time.monotonic()
    calls = [client.call(graph.HOLD.name, serialize_message(Trigger.Request()))
             for _ in range(8)]  # a flood: 5 a second pass
    answers = [_answer(client, call) for call in calls]
    span_s = time.monotonic() - sent
    refused = [f for _, f in answers if f is not None]
    assert all('max_calls_per_s' in f for f in refused), refused
    # The bridge counts each call between its sending and its answer, so within span_s:
    # at most 5 pass in any second of it (5 in all when the flood takes less than a
    # second, as it does on an idle machine; a loaded one that answers each call slowly
    # spreads the calls over more seconds, and more may pass, never more than this).
    passed = len(calls) - len(refused)
    assert passed <= 5 * (math.floor(span_s) + 1), (passed, span_s, refused)


def test_parameters_are_read_and_set_through_the_bridge(bridge):
    client, _ = bridge
    request = client.get_parameters([])
    client.wait(lambda: request in client.parameters, ANSWER_TIMEOUT_S, 'all parameters')
    every = client.parameters[request]
    assert every[key('controller', 'law')] == 'rcm'
    assert every[key('delta', 'source')] == 'manual'
    request = client.set_parameters({key('delta', 'source'): 'planner'})
    client.wait(lambda: request in client.parameters, ANSWER_TIMEOUT_S, 'the set answer')
    assert client.parameters[request][key('delta', 'source')] == 'planner'
    # A read-only parameter and a bad value: refused, the value stays.
    before = len(client.statuses)
    request = client.set_parameters({key('controller', 'timing'): 'realtime',
                                     key('delta', 'source'): 'sideways'})
    client.wait(lambda: request in client.parameters, ANSWER_TIMEOUT_S, 'the set answer')
    assert client.parameters[request] == {key('controller', 'timing'): 'lockstep',
                                          key('delta', 'source'): 'planner'}
    client.wait(lambda: len(client.statuses) >= before + 2, ANSWER_TIMEOUT_S, 'two refusals')
    texts = [s['message'] for s in client.statuses[before:]]
    assert any(f"{key('controller', 'timing')} refused" in t for t in texts), texts
    assert any(f"{key('delta', 'source')} refused" in t for t in texts), texts


def test_a_client_publishes_manual_deltas_and_nothing_else(bridge):
    client, _ = bridge
    rclpy.init()
    node = rclpy.create_node('bridge_publish_test')
    try:
        got = []
        node.create_subscription(TaskDelta, graph.MANUAL_DELTA.name, got.append,
                                 graph.qos(graph.MANUAL_DELTA))
        # The bridge publishes on manual_delta from its start, before any client asks to
        # (it is the only publisher in this graph): a publisher made at a client's
        # advertisement drops what it writes before it has found the subscribers.
        spin_until(node, lambda: node.count_publishers(graph.MANUAL_DELTA.name) > 0,
                   ANSWER_TIMEOUT_S, 'the bridge to publish on manual_delta')
        before = len(client.statuses)
        servo = client.advertise(graph.SERVO_JP.name, 'sensor_msgs/msg/JointState')
        wrong = client.advertise(graph.MANUAL_DELTA.name, 'sensor_msgs/msg/JointState')
        delta = client.advertise(graph.MANUAL_DELTA.name, graph.MANUAL_DELTA.type)
        def refusal(text: str):
            return lambda: any(text in s['message'] for s in client.statuses[before:])
        client.wait(refusal('clients may publish only on'), ANSWER_TIMEOUT_S,
                    'the refusal of the servo_jp advertisement')
        client.wait(refusal('expected cdr eyerobot_msgs/msg/TaskDelta'), ANSWER_TIMEOUT_S,
                    'the refusal of the wrongly typed advertisement')
        def manual(index: int) -> bytes:
            message = TaskDelta(index=index, source=TaskDelta.SOURCE_MANUAL)
            message.delta.x = 1e-5
            return serialize_message(message)
        client.publish(servo, manual(REFUSED_INDEX))   # refused at advertise
        client.publish(wrong, manual(REFUSED_INDEX))   # refused at advertise
        client.publish(delta, b'\x00\x01\x00')        # junk: refused
        # The good one, again until one comes through: the bridge's publisher may not have
        # found this node's new subscription yet (a volatile writer drops what it writes
        # before); on a loaded machine one was not there after 10 s.
        sent, deadline = [], time.monotonic() + MANUAL_TIMEOUT_S
        while not got:
            assert time.monotonic() < deadline, f'no manual delta in {MANUAL_TIMEOUT_S} s'
            sent.append(len(sent) + 1)
            client.publish(delta, manual(sent[-1]))
            again = time.monotonic() + RESEND_S
            while not got and time.monotonic() < again:
                rclpy.spin_once(node, timeout_sec=0.05)
        client.wait(refusal('does not decode'), ANSWER_TIMEOUT_S, 'the junk refused')
        # Nothing else came through: a last look for anything late.
        client.pump(0.3)
        rclpy.spin_once(node, timeout_sec=0.3)
        indices = [m.index for m in got]
        assert REFUSED_INDEX not in indices and set(indices) <= set(sent), indices
        assert len(indices) == len(set(indices)) and {m.delta.x for m in got} == {1e-5}
    finally:
        node.destroy_node()
        rclpy.shutdown()


def _refusals(client, before: int) -> list[str]:
    return [s['message'] for s in client.statuses[before:]]


@pytest.mark.parametrize('which', ['read-only', 'no token'])
def test_a_bridge_read_only_or_a_client_without_the_token_commands_nothing(bridges, which):
    controlling, read_only, port = bridges
    client = read_only if which == 'read-only' else connected(port)
    reason = 'the bridge is read-only' if which == 'read-only' else \
        "this client has not given the run's token"
    try:
        # Viewing needs nothing: topics and parameters are read.
        state = client.subscribe(graph.MEASURED_JS.name)
        client.wait(lambda: state in client.messages, ANSWER_TIMEOUT_S, 'a measured state')
        at = list(client.decode(graph.MEASURED_JS.name, client.messages[state][-1]).position)
        request = client.get_parameters([key('delta', 'source')])
        client.wait(lambda: request in client.parameters, ANSWER_TIMEOUT_S, 'a parameter')
        source = client.parameters[request][key('delta', 'source')]
        before = len(client.statuses)
        # A service call: refused, with the reason.
        _, failure = _answer(client, client.call(graph.HOLD.name,
                                                 serialize_message(Trigger.Request())))
        assert failure and reason in failure, failure
        # A parameter set: refused, the value stays.
        other = 'planner' if source == 'manual' else 'manual'
        assert set_and_wait(client, {key('delta', 'source'): other}) == {
            key('delta', 'source'): source}
        # A wrong token (with control on): refused.
        if which == 'no token':
            set_and_wait(client, {CONTROL_TOKEN: 'not-the-token-0123456789'})
            client.wait(lambda: any("not the run's token" in t for t in
                                    _refusals(client, before)), ANSWER_TIMEOUT_S,
                        'the wrong token refused')
        # A client publish: refused once for the channel, nothing passed on.
        delta = client.advertise(graph.MANUAL_DELTA.name, graph.MANUAL_DELTA.type)
        for _ in range(3):
            client.publish(delta, serialize_message(TaskDelta(
                index=REFUSED_INDEX, source=TaskDelta.SOURCE_MANUAL)))
        client.wait(lambda: any(f'publishing on {graph.MANUAL_DELTA.name}' in t for t in
                                _refusals(client, before)), ANSWER_TIMEOUT_S,
                    'the publish refused')
        client.pump(0.5)
        texts = _refusals(client, before)
        assert any(f"setting {key('delta', 'source')}: refused" in t and reason in t
                   for t in texts), texts
        assert sum(f'publishing on {graph.MANUAL_DELTA.name}' in t for t in texts) == 1, texts
        # Nothing changed or moved: the parameter as it was, the actuators where they were.
        request = controlling.get_parameters([key('delta', 'source')])
        controlling.wait(lambda: request in controlling.parameters, ANSWER_TIMEOUT_S, 'read')
        assert controlling.parameters[request][key('delta', 'source')] == source
        now = client.decode(graph.MEASURED_JS.name, client.messages[state][-1]).position
        assert list(now) == pytest.approx(at, abs=1e-9)
    finally:
        if client is not read_only:
            client.close()


def test_a_bridge_with_control_and_no_token_does_not_start():
    done = subprocess.run([sys.executable, script('eyerobot-foxglove'), '--ros-args', '-p',
                           f'port:={free_port()}', '-p', 'allow_control:=true'],
                          capture_output=True, text=True, timeout=STARTUP_TIMEOUT_S,
                          env=with_token(token=''), stdin=subprocess.DEVNULL)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done
    assert lines[0].startswith('eyerobot-foxglove: allow_control needs a token'), lines
