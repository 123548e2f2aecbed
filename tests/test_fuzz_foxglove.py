"""Fuzz: the Foxglove bridge's WebSocket, on the running graph.

Binary garbage, wrong JSON, unknown operations and channel or service ids, junk CDR, bad
parameters, oversized frames: each call and parameter request answered (a response, a
failure, the values), an oversized frame closes the connection; every parameter as it
was, the robot still (the rule for bad input: tests/fuzzing.py).
"""

import json
import math
import random
import struct
import time
from collections import Counter

import pytest
from foxglove_client import SERVICE_CALL_REQUEST, FoxgloveClient
from fuzzing import (
    ANSWER_TIMEOUT_S,
    BAD_NUMBERS,
    GRAPH_NODES,
    NASTY_VALUES,
    Stillness,
    alive,
    bad_delta,
    nasty_text,
    shape_loads,
)
from fuzzing import fuzz_graph as fuzz_graph
from fuzzing import views as views
from geometry_msgs.msg import PoseStamped
from graph_testing import TOKEN
from rclpy.serialization import deserialize_message, serialize_message
from ros_testing import STARTUP_TIMEOUT_S
from std_srvs.srv import Trigger
from websockets.exceptions import ConnectionClosed

from eyerobot_bringup import launch
from eyerobot_common import graph as topics
from eyerobot_common.graph import MANUAL_DELTA, MEASURED_JS, NAMESPACE, SERVO_JP, START_PATH
from eyerobot_foxglove.bridge_node import CONTROL_TOKEN
from eyerobot_msgs.srv import EnterEye, StartPath

pytestmark = pytest.mark.ros

FOXGLOVE_FRAMES = 300  # seeded cases, besides the hand-picked ones
CLIENT_OPS = ('subscribe', 'unsubscribe', 'advertise', 'unadvertise', 'getParameters',
              'setParameters', 'subscribeParameterUpdates', 'unsubscribeParameterUpdates',
              'subscribeConnectionGraph', 'fetchAsset', 'fly', '', 'Subscribe')
FIELDS = ('id', 'subscriptions', 'channels', 'channelIds', 'subscriptionIds', 'channelId',
          'parameterNames', 'parameters', 'uri', 'requestId', 'topic', 'encoding',
          'schemaName', 'name', 'value')
MOVERS = (topics.ENTER_EYE, topics.TRACE, topics.RESUME, topics.RETRACT, topics.HOLD,
          topics.STOP)  # each changes what the robot does: called with junk only
OVERSIZED_BYTES = 17 << 20  # beyond the 16 MiB the server reads in one frame


def _json_value(rng, depth=0):
    kind = rng.randrange(7 if depth < 3 else 4)
    if kind == 0:
        return rng.choice([0, -1, 1, 2 ** 32, 2 ** 64, 10 ** 30, 1.5, -0.0, 1e308, True,
                           None, rng.randrange(1, 50)])
    if kind == 1:
        return nasty_text(rng)[:300]
    if kind == 2:
        return rng.choice(FIELDS + CLIENT_OPS)
    if kind == 3:
        return rng.uniform(-1e6, 1e6)
    if kind == 4:
        return [_json_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {rng.choice(FIELDS): _json_value(rng, depth + 1) for _ in range(rng.randrange(4))}


def _bridge_view(value):
    """A JSON parameter value as the bridge hands it on: every number a float."""
    if isinstance(value, bool) or not isinstance(value, int | float | list):
        return value
    if isinstance(value, list):
        return [_bridge_view(v) for v in value]
    try:
        return float(value)
    except OverflowError:  # an integer beyond a double
        return math.inf


class _FoxgloveCases:
    """Seeded frames for the bridge, each with what must answer it: ('call', id) a service
    response or failure, ('parameters', id) the parameter values, None nothing in
    particular (the protocol's status, or silence)."""

    def __init__(self, rng, client):
        self.rng, self.next_id = rng, 10_000
        self.services = {name: s['id'] for name, s in client.services.items()}
        # A channel the bridge has when the test starts (how many others it has found by
        # then varies; a choice among them would make the seeded run differ).
        self.channels = [client.channels[MEASURED_JS.name]['id']]
        self.tables = {spec.node: {p.name: p for p in spec.table}
                       for name, spec in launch.NODES.items() if name in GRAPH_NODES}
        self.advertised = []

    def _id(self) -> int:
        self.next_id += 1
        return self.next_id

    def frame(self):
        kind = self.rng.random()
        if kind < 0.15:
            return self._json_op(), None
        if kind < 0.25:
            return self._junk_text(), None
        if kind < 0.35:
            return self._junk_binary(), None
        if kind < 0.55:
            return self._service_call()
        if kind < 0.8:
            return self._parameters()
        return self._client_publish(), None

    def _json_op(self) -> str:
        message = {'op': self.rng.choice(CLIENT_OPS)}
        for _ in range(self.rng.randrange(4)):
            message[self.rng.choice(FIELDS)] = _json_value(self.rng)
        if self.rng.random() < 0.3:
            message['subscriptions'] = [{'id': self.rng.randrange(-5, 2 ** 33),
                                         'channelId': self.rng.choice(
                                             [*self.channels, 99_999, -1, 2 ** 40])}]
        return json.dumps(message)

    def _junk_text(self) -> str:
        rng = self.rng
        return rng.choice([nasty_text(rng), '[' * rng.randrange(1, 100_000), '{"op":',
                           json.dumps([_json_value(rng)]), 'null', '{"op": "subscribe"}',
                           bytes(rng.randrange(256) for _ in range(100)).decode('latin-1')])

    def _junk_binary(self) -> bytes:
        rng = self.rng
        opcode = rng.choice([0, 1, 2, 3, 4, 255, rng.randrange(256)])
        return bytes([opcode]) + bytes(rng.randrange(256) for _ in range(rng.randrange(40)))

    def _service_call(self):
        rng, call = self.rng, self._id()
        # Not the player's (nobody serves them here: each call waits call_timeout_s). In
        # name order: the server lists its services in an order of its own each run.
        name = rng.choice(sorted(n for n in self.services if '/player/' not in n) +
                          ['/nothing'])
        service = self.services.get(name, rng.choice([0, 99_999, 2 ** 32 - 1]))
        encoding = rng.choice(['cdr'] * 6 + ['json', '', 'CDR', 'x' * 300])
        spec = next((s for s in topics.SERVICES if s.name == name), None)
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(40)))
        if spec is topics.START_PATH and rng.random() < 0.5:
            payload = serialize_message(StartPath.Request(
                shape=nasty_text(rng), scale=rng.choice(BAD_NUMBERS + [0.0, 0.001]),
                centre=rng.choice([[], [math.nan] * 3, [1.0]])))
        elif spec is topics.ENTER_EYE and rng.random() < 0.5:
            request = EnterEye.Request()
            for _ in range(rng.choice([1, 2, 3])):
                request.trocar_points.append(type(PoseStamped().pose.position)(
                    x=rng.choice(BAD_NUMBERS), y=rng.choice(BAD_NUMBERS), z=0.0))
            payload = serialize_message(request)
        elif spec in MOVERS or spec is topics.START_PATH:
            cls = EnterEye.Request if spec is topics.ENTER_EYE else \
                StartPath.Request if spec is topics.START_PATH else Trigger.Request
            try:
                decoded = deserialize_message(payload, cls)
            except Exception:  # noqa: BLE001 (junk: what is wanted)
                decoded = None
            if decoded is not None and (spec is not topics.START_PATH or
                                        shape_loads(decoded.shape)):
                payload = b'\x00'  # it decodes: a command; one byte never does
        data = encoding.encode()
        frame = struct.pack('<BIII', SERVICE_CALL_REQUEST, service, call,
                            len(data)) + data + payload
        # A well-formed call gets an answer (a response or a failure) with its id.
        return frame, ('call', call)

    def _parameters(self):
        rng, request = self.rng, f'fuzz{self._id()}'
        node = rng.choice(list(self.tables))
        names = [f'{node}.{rng.choice(list(self.tables[node]))}' if rng.random() < 0.7
                 else rng.choice([nasty_text(rng)[:100], f'{node}.', f'.{node}',
                                  f'{NAMESPACE}/arm.x', f'{node}.a.b'])
                 for _ in range(rng.randrange(1, 4))]
        if rng.random() < 0.3:
            return json.dumps({'op': 'getParameters', 'parameterNames': names,
                               'id': request}), ('parameters', request)
        changes = []
        for name in names:
            value = rng.choice([rng.choice(NASTY_VALUES[3:23]), nasty_text(rng)[:300],
                                rng.uniform(-1e3, 1e3), [rng.uniform(-1, 1)] * 3])
            node_name, _, short = name.partition('.')
            param = self.tables.get(node_name, {}).get(short)
            if param is not None and not param.read_only and \
                    param.problem(_bridge_view(value)) is None and \
                    (short != 'shape' or shape_loads(value)):
                continue  # a value the node takes: not sent
            changes.append({'name': name, 'value': value})
        if not changes:
            return json.dumps({'op': 'getParameters', 'parameterNames': names,
                               'id': request}), ('parameters', request)
        # The server answers with the values unless it cannot read the message: a value
        # that is not a plain one (null, an empty list), a number beyond a double, text
        # that is not UTF-8 (a lone surrogate); those get its status instead.
        plain = all(_plain_json(c['value']) for c in changes)
        return json.dumps({'op': 'setParameters', 'id': request, 'parameters': changes}), \
            (('parameters', request) if plain else None)

    def _client_publish(self):
        rng = self.rng
        if not self.advertised or rng.random() < 0.3:
            channel = self._id()
            topic, schema = rng.choice([
                (MANUAL_DELTA.name, MANUAL_DELTA.type), (MANUAL_DELTA.name, MANUAL_DELTA.type),
                (SERVO_JP.name, 'sensor_msgs/msg/JointState'),
                (MANUAL_DELTA.name, 'sensor_msgs/msg/JointState'),
                (nasty_text(rng)[:100], nasty_text(rng)[:100])])
            self.advertised.append(channel)
            return json.dumps({'op': 'advertise', 'channels': [{
                'id': channel, 'topic': topic, 'encoding': rng.choice(['cdr', 'cdr', 'json']),
                'schemaName': schema}]})
        channel = rng.choice(self.advertised + [rng.randrange(2 ** 32)])
        if rng.random() < 0.5:
            payload = bytes(rng.randrange(256) for _ in range(rng.randrange(40)))
        else:
            payload = serialize_message(bad_delta(rng))
        return struct.pack('<BI', 1, channel) + payload


def _plain_json(value) -> bool:
    if isinstance(value, list):
        return bool(value) and all(_plain_json(v) for v in value)
    if isinstance(value, str):
        return _utf8_text(value)
    return isinstance(value, bool | int | float) and abs(value) < 1e308


def _utf8_text(text: str) -> bool:
    try:
        text.encode('utf-8')
    except UnicodeEncodeError:
        return False
    return True


def _foxglove_client(port: int, timeout_s: float = STARTUP_TIMEOUT_S) -> FoxgloveClient:
    """A client that has given the run's token: its commands reach the graph."""
    client = FoxgloveClient.connect_to(port, timeout_s)
    client.wait(lambda: START_PATH.name in client.services and MEASURED_JS.name in
                client.channels, timeout_s, "the bridge's services and channels")
    request = client.set_parameters({CONTROL_TOKEN: TOKEN})
    client.wait(lambda: any('may command' in s['message'] for s in client.statuses) and
                request in client.parameters, timeout_s, 'control granted')
    return client


def _all_parameters(client) -> dict:
    """Every parameter of the graph's nodes, through the bridge, once it sees them all."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while True:
        request = client.get_parameters([])
        client.wait(lambda r=request: r in client.parameters, ANSWER_TIMEOUT_S,
                    'the parameters')
        values = client.parameters.pop(request)
        if all(any(k.startswith(f'{NAMESPACE}/{n}.') for k in values)
               for n in (*GRAPH_NODES, 'panel')):
            return values
        assert time.monotonic() < deadline, f'the bridge does not see the nodes: {values}'
        client.pump(0.5)


def test_fuzzed_foxglove_frames_are_refused_and_nothing_changes(fuzz_graph, views):
    node, graph = fuzz_graph
    ports, children = views
    rng = random.Random(20261219)
    still = Stillness(node)
    client = _foxglove_client(ports['foxglove'])
    before = _all_parameters(client)
    generator = _FoxgloveCases(rng, client)
    cases = [(struct.pack('<BIII', SERVICE_CALL_REQUEST, generator.services[START_PATH.name],
                          1, 3) + b'cdr' + serialize_message(StartPath.Request(
                              shape='x' * 300)), ('call', 1)),  # killed the planner
             (json.dumps({'op': 'setParameters', 'id': 'long', 'parameters': [
                 {'name': f'{NAMESPACE}/planner.shape', 'value': 'x' * 300}]}),
              ('parameters', 'long')),
             (json.dumps({'op': 'setParameters', 'id': 'huge', 'parameters': [
                 {'name': f'{NAMESPACE}/delta.offset', 'value': [1, 10 ** 30, 1]}]}),
              ('parameters', 'huge')),
             (b'', None), (b'\x02', None), ('{}', None), ('[' * 500_000, None),
             (bytes([1]) + bytes(OVERSIZED_BYTES), 'closed'),
             ('"' + 'x' * OVERSIZED_BYTES + '"', 'closed')]
    hand_picked = len(cases)
    cases += [generator.frame() for _ in range(FOXGLOVE_FRAMES)]
    outcome = Counter()
    for frame, answer in cases:
        try:
            client.ws.send(frame)
            if answer is None:
                client.pump(0.002)
            elif answer == 'closed':
                client.wait(lambda: False, ANSWER_TIMEOUT_S, 'the server to close')
            elif answer[0] == 'call':
                client.wait(lambda c=client, a=answer[1]: a in c.responses or a in c.failures,
                            ANSWER_TIMEOUT_S, f'an answer to call {answer[1]}: {frame[:200]}')
            else:
                client.wait(lambda c=client, a=answer[1]: a in c.parameters, ANSWER_TIMEOUT_S,
                            f'the parameters {answer[1]}: {frame[:300]}')
        except ConnectionClosed:
            assert answer == 'closed', f'the bridge closed the connection on {frame[:200]}'
            outcome['connection closed (oversized)'] += 1
            client = _foxglove_client(ports['foxglove'])
            continue
        assert answer != 'closed', 'an oversized frame was read'
        outcome['answered' if answer else 'sent'] += 1
    client.pump(1.0)
    failures = [text for text in client.failures.values() if text]
    statuses = [s['message'] for s in client.statuses]
    long = [text for text in failures + statuses if '\n' in text or len(text) > 2000]
    assert not long, long[:3]
    alive(children)
    graph.alive()
    fresh = _foxglove_client(ports['foxglove'])  # still serving, a new client too
    after = _all_parameters(fresh)
    assert after == before, {k: (before.get(k), after.get(k)) for k in set(before) | set(after)
                             if before.get(k) != after.get(k)}
    client.close()
    fresh.close()
    still.check()
    print(f'\nfuzz: Foxglove bridge, {len(cases)} frames ({hand_picked} hand-picked): '
          f'{dict(outcome)}, {len(client.failures)} service calls refused, '
          f'{len(statuses)} statuses; every parameter as it was, the robot did not move')


