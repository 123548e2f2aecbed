"""Bad input, fuzzed, on every surface of the graph, while it runs.

- The graph's topics and services: thousands of malformed messages, service calls and
  parameter changes while the needle is in the eye. Every node stays up and refuses; no
  set-point leaves the actuator limits, no tip set-point the eye's safe region; a normal
  trace passes afterwards.
- The launcher's params file (`eyerobot-launch --params-file`): mutated values, sections
  and structure of the packaged file, and garbled, truncated, binary and hostile YAML.
- The control CLI (`eyerobot-ctl`): bad arguments, parameter values, names and shapes.
- The Foxglove bridge's WebSocket: binary garbage, wrong JSON, unknown operations and
  channel or service ids, junk CDR, bad parameters, oversized frames.
- The web panel's WebSocket: what a page (or anything else) may send.
- `eyerobot-bag play` on corrupt bags: cut, garbled, wrong-schema, hostile metadata.

The rule for bad input: a clear one-line error (or a refusal the protocol's way), exit
code 2 for a command line's bad use, no traceback, the node still up and answering, and
nothing moves (the measured actuators of the graph stay where they were). The generators
are seeded, so a run repeats; hand-picked nasty cases come with them. The counts of what
was tried are printed (pytest -s) for the README. The graph is started once for the
module (an ideal lockstep graph: sim, planner, delta, controller; the bridge and the panel
join it for their tests).
"""

import asyncio
import json
import math
import os
import random
import signal
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import aiohttp
import numpy as np
import pytest
import rclpy
import yaml
from foxglove_client import SERVICE_CALL_REQUEST, FoxgloveClient
from geometry_msgs.msg import PoseStamped
from graph_testing import (
    SQUARE_SCALE_M,
    TOKEN,
    WATCH_DEPTH,
    node_commands,
    running_graph,
    script,
    with_token,
)
from mcap.writer import CompressionType, Writer
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from ros_testing import (
    PEERS_DIR,
    STARTUP_TIMEOUT_S,
    ChildProcess,
    free_port,
    run_aborting_on_overrun,
    spin_until,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from test_control_graph import enter_eye, wait_finished
from websockets.exceptions import ConnectionClosed

from eyerobot_bringup import launch
from eyerobot_common import graph as topics
from eyerobot_common.definitions import message_definition
from eyerobot_common.graph import (
    DELTA,
    ENTER_EYE,
    MANUAL_DELTA,
    MEASURED_JS,
    NAMESPACE,
    PATH_SAMPLE,
    REQUEST_NEXT_SAMPLE,
    RESUME,
    SERVO_JP,
    SETPOINT_CP,
    START_PATH,
    STOP,
    TRACE,
    qos,
)
from eyerobot_common.parameters import ros_value
from eyerobot_control import ctl
from eyerobot_foxglove.bridge_node import CONTROL_TOKEN
from eyerobot_kinematics import ACTUATOR_NAMES, default_model, default_scene
from eyerobot_msgs.msg import ControllerStatus, PathSample, SampleRequest, TaskDelta
from eyerobot_msgs.srv import EnterEye, StartPath
from eyerobot_planner.shapes import load_shape
from eyerobot_recording.writer import BagWriter, qos_dict

pytestmark = pytest.mark.ros

PER_TOPIC = 400
CALLS_PER_SERVICE = 40
BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e3, -5.0]
MODEL, SCENE = default_model(), default_scene()
# The new surfaces' counts: seeded cases, besides the hand-picked ones.
PARAMS_FILES = 300
CTL_ARGUMENTS, CTL_COMMANDS = 300, 150
FOXGLOVE_FRAMES = 300
PANEL_MESSAGES = 80
BAG_CUTS, BAG_GARBLES = 12, 12
ANSWER_TIMEOUT_S = 10.0
# A refusal is one line, and a short one: this long at most (a value shown is cut).
MAX_LINE = 400
# Values a user, a page or a file may give where a parameter's value belongs.
NASTY_VALUES = [math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, 0.0, 5e-324, 1.5,
                2 ** 63, -2 ** 63 - 1, 2 ** 70, 16 ** 2000, True, False, '', ' ', 'x' * 300,
                '\x00', '\u00e9\u00e8', '../../etc/passwd', '/dev/zero', '/', [], [math.nan],
                [1, 'a'], [[1.0]], [0.0] * 1000, {'a': 1}, None, 'heart' * 100]


def one_line(text: str, prefix: str = '') -> str:
    """The one line of a refusal: one line, not empty, short, no traceback."""
    lines = text.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in text, text[-2000:]
    assert lines[0].startswith(prefix) and len(lines[0]) <= MAX_LINE, lines[0][:2 * MAX_LINE]
    return lines[0]


def nasty_text(rng) -> str:
    """Text where a name or a value belongs, at its worst."""
    kind = rng.randrange(6)
    if kind == 0:
        return ''.join(chr(rng.choice([rng.randrange(32, 127), rng.randrange(0xa0, 0x10ffff)]))
                       for _ in range(rng.randrange(1, 20))).replace('\x00', '') or 'x'
    if kind == 1:
        return rng.choice(['[' * 5000, '{' * 3000, '1' * 5000, '0x' + 'f' * 3000, '&a [*a]',
                           '!!python/object:os.system', '.nan', '-.inf', '1e400', '[1, a]',
                           '{a: 1}', '~', 'null', '', ' ', '"', "'", '- 1\n- 2', '\t', '[]'])
    if kind == 2:
        return 'x' * rng.choice([255, 256, 300, 5000])
    if kind == 3:
        return rng.choice(['/', '/dev/zero', '/dev/null', '/proc/self/mem', '/etc/passwd',
                           '/nonexistent/a.txt', 'a' * 250 + '.txt', '..', '.', '~'])
    if kind == 4:
        return yaml.safe_dump(rng.choice(NASTY_VALUES[:27]), default_flow_style=True).strip()
    return str(rng.choice([rng.uniform(-1e6, 1e6), rng.randrange(-2 ** 70, 2 ** 70)]))


class Stillness:
    """The robot does not move: the measured actuators (the ideal simulator's: the true
    ones) from `start()` on stay where they were. In lockstep, with nothing to do, the
    simulator repeats its state every 0.2 s."""

    def __init__(self, node):
        self.node, self.states = node, []
        self._subscription = node.create_subscription(
            JointState, MEASURED_JS.name, lambda m: self.states.append(np.array(m.position)),
            qos(MEASURED_JS, WATCH_DEPTH))
        self._fresh(STARTUP_TIMEOUT_S)
        self.reference = self.states[-1]

    def _fresh(self, timeout_s: float) -> None:
        count = len(self.states)
        spin_until(self.node, lambda: len(self.states) > count, timeout_s, 'a measured state')

    def check(self) -> float:
        """The largest move since start() [m or rad]: 0, or the test fails."""
        self._fresh(ANSWER_TIMEOUT_S)  # one that came after what was sent
        moved = max(float(np.max(np.abs(s - self.reference))) for s in self.states)
        self.node.destroy_subscription(self._subscription)
        assert moved <= 1e-12, f'the robot moved: {moved} (m or rad)'
        return moved


def run_batch(target: str, cases: list[list[str]], tmp_path: Path, timeout_s: float):
    """`target`'s main on each argument list, in one child process (tests/peers/cli_batch.py);
    the results in order."""
    cases_file = tmp_path / f'{target.replace(":", "_")}_cases.json'
    cases_file.write_text(json.dumps(cases), encoding='utf-8')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(PEERS_DIR.parent), os.environ.get('PYTHONPATH', '')) if p))
    batch, overran = run_aborting_on_overrun(
        [sys.executable, str(PEERS_DIR / 'cli_batch.py'), target, str(cases_file)], timeout_s,
        env)
    out, err = batch.stdout, batch.stderr
    if overran:
        started = [json.loads(line) for line in out.splitlines() if line.startswith('{')]
        last = started[-1].get('start') if started else None
        raise AssertionError(f'{target} hung at case {last}: '
                             f'{cases[last] if last is not None else None}\n{err[-6000:]}')
    results = [json.loads(line) for line in out.splitlines() if '"case"' in line]
    assert batch.returncode == 0 and len(results) == len(cases), err[-3000:]
    assert 'Traceback' not in err, err[-3000:]
    return results


@pytest.fixture(scope='module')
def fuzz_graph():
    with running_graph('fuzz_test', node_commands()) as (node, graph):
        yield node, graph


@pytest.fixture(scope='module')
def views(fuzz_graph):
    """The Foxglove bridge and the web panel on the graph (call_timeout_s short: a call to a
    service nobody serves is refused sooner; no service call limit: the fuzz calls are
    what is checked, the limit has a test of its own)."""
    ports = {'foxglove': free_port(), 'panel': free_port()}
    children = {
        'foxglove': ChildProcess([script('eyerobot-foxglove'), '--ros-args', '-p',
                                  f'port:={ports["foxglove"]}', '-p', 'call_timeout_s:=1.0',
                                  '-p', 'max_calls_per_s:=10000', '-p',
                                  'allow_control:=true'], env=with_token()),
        'panel': ChildProcess([script('eyerobot-panel'), '--ros-args', '-p',
                               f'port:={ports["panel"]}'], env=with_token())}
    try:
        yield ports, children
    finally:
        for child in children.values():
            child.__exit__(None, None, None)


def alive(children: dict) -> None:
    for name, child in children.items():
        assert child.proc.poll() is None, f'{name} died:\n{child.output()[-5000:]}'


def _bad_joint_state(rng: random.Random) -> JointState:
    """Never a valid command: wrong names, wrong counts or non-finite values."""
    kind = rng.randrange(3)
    names = list(ACTUATOR_NAMES)
    values = [rng.uniform(-0.01, 0.01) for _ in names]
    if kind == 0:
        names = rng.sample(names + ['L7', 'X', ''], rng.randrange(0, 7))
        if sorted(names) == sorted(ACTUATOR_NAMES):
            names[0] = 'L9'
    elif kind == 1:
        values = values[:rng.randrange(0, 6)]
    else:
        values[rng.randrange(6)] = rng.choice([math.nan, math.inf, -math.inf])
    message = JointState(name=names, position=values)
    message.header.frame_id = 'fuzz'
    return message


def _bad_delta(rng: random.Random) -> TaskDelta:
    message = TaskDelta(index=rng.choice([0, 1, 2, 5, 17, 2 ** 32 - 1]),
                        source=rng.choice([0, 1, 7, 255]), last=rng.random() < 0.1)
    message.delta.x, message.delta.y, message.delta.z = (
        rng.choice(BAD_NUMBERS + [rng.uniform(-1e-3, 1e-3)]) for _ in range(3))
    return message


def _bad_sample(rng: random.Random) -> PathSample:
    message = PathSample(index=rng.choice([0, 1, 3, 999, 2 ** 32 - 1]), count=rng.randrange(5),
                         last=rng.random() < 0.5, shape='fuzz')
    message.position.x, message.position.y, message.position.z = (
        rng.choice(BAD_NUMBERS) for _ in range(3))
    return message


def _call(node, client, request, timeout_s=10.0):
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    assert future.done(), f'{client.srv_name} did not answer'
    return future.result()


def _parameter(name, value) -> Parameter:
    if isinstance(value, str):
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    elif isinstance(value, int):
        v = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    return Parameter(name=name, value=v)
def test_fuzzed_input_is_refused_and_a_trace_passes_afterwards(fuzz_graph, tmp_path):
    rng = random.Random(20261213)
    corrupt = tmp_path / 'corrupt.txt'
    corrupt.write_bytes(bytes(rng.randrange(256) for _ in range(300)))
    node, graph = fuzz_graph
    bad_setpoints, unsafe_tips, tried = [], [], {}
    tracking_started = []

    def check_servo(message: JointState) -> None:
        if message.header.frame_id == 'fuzz':
            return
        a = np.array(message.position)
        beyond = np.any(a < MODEL.actuator_lower - 1e-12) or \
            np.any(a > MODEL.actuator_upper + 1e-12)
        if a.shape != (6,) or not np.all(np.isfinite(a)) or beyond:
            bad_setpoints.append(a)

    def check_setpoint(pose: PoseStamped) -> None:
        p = pose.pose.position
        if tracking_started and not SCENE.is_safe([p.x, p.y, p.z]):
            unsafe_tips.append((p.x, p.y, p.z))

    node.create_subscription(JointState, SERVO_JP.name, check_servo,
                             qos(SERVO_JP, WATCH_DEPTH))
    node.create_subscription(PoseStamped, SETPOINT_CP.name, check_setpoint,
                             qos(SETPOINT_CP, WATCH_DEPTH))

    def publisher(message_class, spec):
        return node.create_publisher(message_class, spec.name, qos(spec, WATCH_DEPTH))

    publishers = {
        'servo_jp': (publisher(JointState, SERVO_JP), _bad_joint_state),
        'measured_js': (publisher(JointState, MEASURED_JS), _bad_joint_state),
        'delta': (publisher(TaskDelta, DELTA), _bad_delta),
        'manual_delta': (publisher(TaskDelta, MANUAL_DELTA), _bad_delta),
        'path_sample': (publisher(PathSample, PATH_SAMPLE), _bad_sample),
        'request_next_sample': (publisher(SampleRequest, REQUEST_NEXT_SAMPLE),
                                lambda r: SampleRequest(index=r.choice(
                                    [0, 3, 10 ** 6, 2 ** 32 - 1]))),
    }
    enter_eye(node)
    spin_until(node, lambda: len(graph.reached_in_order()) >= 3, STARTUP_TIMEOUT_S, 'tracing')
    tracking_started.append(True)
    spin_until(node, lambda: all(p.get_subscription_count() > 0
                                 for p, _ in publishers.values()), 10.0, 'subscribers')
    for _ in range(PER_TOPIC):
        for name, (publisher, make) in publishers.items():
            publisher.publish(make(rng))
            tried[name] = tried.get(name, 0) + 1
        rclpy.spin_once(node, timeout_sec=0.0)

    start_path = node.create_client(StartPath, START_PATH.name)
    enter = node.create_client(EnterEye, ENTER_EYE.name)
    set_planner = node.create_client(SetParameters, f'{NAMESPACE}/planner/set_parameters')
    for client in (start_path, enter, set_planner):
        spin_until(node, client.service_is_ready, 10.0, client.srv_name)
    for _ in range(CALLS_PER_SERVICE):
        request = StartPath.Request(
            shape=rng.choice(['star', '', str(corrupt), '/nonexistent.txt', 'circle']),
            scale=rng.choice([math.nan, -1.0, 0.5, 1e9]), rotation=rng.choice([0.0, math.inf]),
            centre=rng.choice([[], [1.0], [math.nan] * 3, [0.0, 0.0, 0.0]]))
        assert not _call(node, start_path, request).accepted
        points = [[rng.choice(BAD_NUMBERS) for _ in range(3)]
                  for _ in range(rng.choice([1, 2, 3]))]
        request = EnterEye.Request()
        for x, y, z in points:
            request.trocar_points.append(type(PoseStamped().pose.position)(x=x, y=y, z=z))
        assert not _call(node, enter, request).accepted
        change = rng.choice([('step_m', -1.0), ('loops', 0), ('shape', 'nope'),
                             ('scale_m', 1.0), ('densify', 'spline')])
        result = _call(node, set_planner, SetParameters.Request(
            parameters=[_parameter(*change)]))
        assert not result.results[0].successful
    tried.update(start_path=CALLS_PER_SERVICE, enter_eye=CALLS_PER_SERVICE,
                 planner_parameters=CALLS_PER_SERVICE)
    for publisher, _ in publishers.values():  # no late fuzz into the trace below
        node.destroy_publisher(publisher)
    quiet_until = node.get_clock().now().nanoseconds + 2e9
    spin_until(node, lambda: node.get_clock().now().nanoseconds > quiet_until, 5.0, 'quiet')
    graph.alive()
    assert bad_setpoints == [], bad_setpoints[:3]
    assert unsafe_tips == [], unsafe_tips[:3]

    # Still working: stop (it holds until resume), re-plan the default square, trace it
    # from the start.
    stop = node.create_client(Trigger, STOP.name)
    resume = node.create_client(Trigger, RESUME.name)
    trace = node.create_client(Trigger, TRACE.name)
    for client in (stop, resume, trace):
        spin_until(node, client.service_is_ready, 10.0, client.srv_name)
    assert _call(node, stop, Trigger.Request()).success
    assert _call(node, resume, Trigger.Request()).success
    replan = StartPath.Request(shape='square', scale=SQUARE_SCALE_M)
    assert _call(node, start_path, replan).accepted
    graph.status.clear()
    assert _call(node, trace, Trigger.Request()).success
    wait_finished(node, graph)
    assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
    order = graph.reached_in_order()
    assert order == list(range(len(order))) and len(order) > 15
    graph.alive()
    assert bad_setpoints == [] and unsafe_tips == []
    print(f'\nfuzz: {sum(tried.values())} inputs tried: {tried}; all refused or harmless; '
          'no set-point out of limits, no tip set-point out of the safe region')


# The launcher's params file ---------------------------------------------------------
class _Started(Exception):
    """The launcher took the file: it would start the nodes now."""


class _NoLaunch:
    def __init__(self, names, params_file, *args, **kwargs):
        raise _Started(params_file)


def _rcl_cannot_read(params_file) -> str | None:
    """Why rcl (every node, at its start) cannot read the params file; None if it can."""
    context = rclpy.Context()
    try:
        rclpy.init(args=['--ros-args', '--params-file', str(params_file)], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: BLE001 (rclpy raises its RCLError)
        return str(error)
    rclpy.shutdown(context=context)
    return None


def _bad_by_the_tables(sections: dict) -> bool:
    """True if a section, name or value is one the nodes' tables (or the planner's shapes)
    refuse: what the launcher must refuse."""
    for key, values in sections.items():
        specs = list(launch.NODES.values()) if key == launch.ALL_NODES else \
            [s for s in launch.NODES.values() if s.node == key]
        if not specs or not isinstance(values, dict):
            return True
        for name, value in values.items():
            if name in launch.ROS_OWN:
                if not isinstance(value, bool):
                    return True
                continue
            params = [p for spec in specs for p in spec.table if p.name == name]
            if not params or any(p.problem(value) is not None for p in params):
                return True
            if key.endswith('/planner') and name == 'shape':
                try:
                    load_shape(value)
                except ValueError:
                    return True
    return False


def _mutated_values(rng, base: dict) -> tuple[str, bool]:
    """The packaged file with one section, name or value changed: its text, and whether
    the tables refuse it."""
    sections = {key: dict(section[launch.ROS_KEY]) for key, section in base.items()}
    key = rng.choice([*sections, *sections, f'{NAMESPACE}/arm', 'eyerobot/sim', '/**/sim',
                      f'{NAMESPACE}/sim/', ''])
    spec = next((s for s in launch.NODES.values() if s.node == key), None)
    names = [p.name for p in spec.table] if spec else ['executor', 'use_sim_time']
    name = rng.choice(names) if rng.random() < 0.8 else nasty_text(rng)
    value = rng.choice(NASTY_VALUES) if rng.random() < 0.7 else \
        yaml.safe_load(rng.choice(['1', '0.001', 'true', 'lockstep', 'ideal', '[0.0, 0.0]']))
    sections.setdefault(key, {})[name] = value
    text = yaml.safe_dump({k: {launch.ROS_KEY: v} for k, v in sections.items()})
    return text, _bad_by_the_tables(sections)


def _mutated_structure(rng, base: dict) -> str:
    data = {key: dict(section) for key, section in base.items()}
    key = rng.choice(list(data))
    data[key] = rng.choice([None, [], 'ros__parameters', {'ros__parameters': None},
                            {'ros__parameters': [1, 2]}, {'parameters': {}},
                            {'ros__parameters': {}, 'extra': 1},
                            {'ros__parameters': {'a': {'b': {'c': 1}}}}, 1.5])
    return yaml.safe_dump(rng.choice([data, [data], 'text', 1, {1: data}]))


def _garbled(rng, text: str) -> bytes:
    data = bytearray(text.encode('utf-8'))
    kind = rng.randrange(7)
    if kind == 0:
        return bytes(data[:rng.randrange(len(data))])  # cut short
    if kind == 1:
        for _ in range(rng.randrange(1, 20)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    if kind == 2:
        at = rng.randrange(len(data))
        return bytes(data[:at] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
                     + data[at:])
    if kind == 3:
        lines = text.splitlines(keepends=True)
        at = rng.randrange(len(lines))
        lines[at] = rng.choice(['', '\t' + lines[at], lines[at] * 2, '  ' + lines[at],
                                lines[at].replace(':', '')])
        return ''.join(lines).encode('utf-8')
    if kind == 4:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 2000)))
    if kind == 5:
        return b'\xef\xbb\xbf' + bytes(data)  # a byte-order mark
    return bytes(data).replace(b' ', b'\x00', rng.randrange(1, 5))


def _hostile_params_files() -> list[bytes]:
    bomb = '&a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]'
    for level in 'bcdefg':
        bomb = f'&{level} [' + ','.join([bomb] + [f'*{chr(ord(level) - 1)}'] * 8) + ']'
    section = '/**:\n  ros__parameters:\n    executor: '
    return [b'', b'\n', b'# only a comment\n', b'\xff\xfe\x00\x00', b'[' * 10_000,
            b'{' * 10_000, ('a: ' + '[' * 3000).encode(), (section + bomb).encode(),
            (section + '&a [*a]').encode(), (section + '1' * 5000).encode(),
            (section + '0x' + 'f' * 5000).encode(), (section + '!!python/object/apply:os.'
                                                     'system ["echo pwned"]').encode(),
            (f'{NAMESPACE}/sim:\n  ros__parameters:\n    sensor_noise_std: ['
             + ','.join(['0.0'] * 5_000) + ']').encode(),
            (f'{NAMESPACE}/planner:\n  ros__parameters:\n    shape: ' + 'x' * 300).encode(),
            (f'{NAMESPACE}/planner:\n  ros__parameters:\n    shape: /dev/zero').encode(),
            b'/**:\n  ros__parameters:\n    executor: events\n' * 3]


def test_fuzzed_params_files_are_refused_in_one_line_before_anything_starts(
        tmp_path, monkeypatch, capsys):
    rng = random.Random(20261217)
    base_text = launch.default_params_file().read_text(encoding='utf-8')
    base = yaml.safe_load(base_text)
    cases = [(data, False, ()) for data in _hostile_params_files()]
    # A change on top of the file: from a shell (undecodable bytes: surrogates), nested too
    # deeply, an integer of 5,000 digits.
    changes = ('sim.scene_file=\udcff', 'planner.shape=' + '[' * 5000,
               'controller.max_tip_speed_mps=' + '1' * 5000, 'sim.sensor_bias=&a [*a]')
    cases += [(base_text.encode('utf-8'), True, ('--set', change)) for change in changes]
    for _ in range(PARAMS_FILES):
        kind = rng.random()
        if kind < 0.5:
            text, bad = _mutated_values(rng, base)
            cases.append((text.encode('utf-8'), bad, ()))
        elif kind < 0.65:
            cases.append((_mutated_structure(rng, base).encode('utf-8'), True, ()))
        else:
            cases.append((_garbled(rng, base_text), False, ()))
    monkeypatch.setattr(launch, 'Launcher', _NoLaunch)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    path, out = tmp_path / 'params.yaml', tmp_path / 'run'
    outcome = Counter()
    started = time.monotonic()
    try:
        for data, bad, options in cases:
            path.write_bytes(data)
            capsys.readouterr()
            try:
                code = launch.main(['--params-file', str(path), '--out', str(out), *options])
            except _Started as taken:
                assert not bad, f'a params file the tables refuse was taken: {data[:300]!r}'
                unread = _rcl_cannot_read(taken.args[0])  # what the nodes would read
                assert unread is None, f'taken, but no node could read it: {unread}'
                outcome['taken (and rcl reads what the nodes get)'] += 1
                continue
            captured = capsys.readouterr()
            assert code == 2 and captured.out == '', (data[:300], captured)
            one_line(captured.err, 'eyerobot-launch: ')
            outcome['refused'] += 1
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
    took_s = time.monotonic() - started
    # The same in a process of its own, as a shell runs it: exit 2 and one line.
    path.write_bytes(b'\x00\xff\xfe binary \x89PNG')
    result = subprocess.run([sys.executable, script('eyerobot-launch'), '--params-file',
                             str(path), '--out', str(out)], capture_output=True, text=True,
                            timeout=60, stdin=subprocess.DEVNULL)
    assert result.returncode == 2 and result.stdout == '', result
    assert 'not UTF-8 text' in one_line(result.stderr, 'eyerobot-launch: ')
    assert outcome['refused'] > len(cases) // 2
    print(f'\nfuzz: eyerobot-launch, {len(cases)} params files and changes '
          f'({len(_hostile_params_files())} hand-picked files, {len(changes)} --set changes, '
          f'{PARAMS_FILES} seeded) and 1 in a process: {dict(outcome)}, in {took_s:.1f} s; '
          'every refusal one line, exit 2, nothing started')


# eyerobot-ctl -----------------------------------------------------------------------
CTL_NODES = ('sim', 'planner', 'delta', 'controller')  # the graph's, running
CTL_WORDS = ('enter', 'trace', 'hold', 'resume', 'stop', 'retract', 'shape', 'status',
             'param', 'list', 'get', 'set', 'fly', '--follow', '--timeout', '-h', '--',
             *topics.NODES, 'arm', '')


def _ctl_argv(rng) -> list[str]:
    """Arguments put together from the CLI's words and nasty text, half of them with a bad
    --timeout (never --help: it exits 0)."""
    argv = [rng.choice(CTL_WORDS) if rng.random() < 0.7 else nasty_text(rng)
            for _ in range(rng.randrange(0, 6))]
    if rng.random() < 0.5:
        argv = ['--timeout', rng.choice(['0', '-1', 'nan', 'inf', '-inf', '1e10', '1e300',
                                         'abc', '', '0x10']), *argv]
    return [a for a in argv if not a.startswith(('-h', '--h'))]


def _ctl_shape_files(rng, folder: Path) -> list[str]:
    """Shape files that cannot be used: garbage, NaN, too few values, too many points."""
    files = []
    contents = [bytes(rng.randrange(256) for _ in range(300)), b'nan nan nan\n1 2 3\n',
                b'1\n2\n3\n', b'x y z\n', b'', b'\xef\xbb\xbf', b'0 0 0\n' * 200_000,
                b'1 2 3 4 5\n', b'0 0\n1,1\n', b'1e400 0\n0 0\n']
    for i, data in enumerate(contents):
        path = folder / f'bad_{i}.txt'
        path.write_bytes(data)
        files.append(str(path))
    return files


def _ctl_command(rng, shape_files: list[str]) -> tuple[list[str], int] | None:
    """A command the graph must refuse, and its exit code (1 refused, 2 not a value); None
    when the one drawn would be taken (a valid value, a usable shape)."""
    kind = rng.random()
    if kind < 0.55:
        node = rng.choice(CTL_NODES)
        table = {p.name: p for p in launch.NODES[node].table}
        name = rng.choice(list(table)) if rng.random() < 0.8 else nasty_text(rng)
        text = nasty_text(rng)
        argv = ['--timeout', '60', 'param', 'set', node, name, text]
        param = table.get(name)
        if param is None or param.read_only:
            return argv, ctl.REFUSED
        try:  # read as the parameter's type: not one of it is a bad argument
            native = ctl.parse_value(text, ros_value(param.default).type)
        except ValueError:
            return argv, ctl.FAILED
        if ros_value(native) is None:
            return argv, ctl.FAILED
        if param.problem(native) is not None:
            return argv, ctl.REFUSED
        if name == 'shape':
            try:
                load_shape(native)
            except ValueError:
                return argv, ctl.REFUSED
        return None  # a value the node takes: not sent
    if kind < 0.75:
        node = rng.choice(CTL_NODES)
        return ['param', 'get', node, nasty_text(rng)], ctl.REFUSED
    shape = rng.choice(shape_files) if rng.random() < 0.4 else nasty_text(rng)
    try:
        load_shape(shape)
    except ValueError:
        return ['shape', shape], ctl.REFUSED
    return None


def test_fuzzed_ctl_commands_are_refused_in_one_line_and_nothing_moves(fuzz_graph, tmp_path,
                                                                       capsys):
    node, graph = fuzz_graph
    rng = random.Random(20261218)
    still = Stillness(node)
    outcome = Counter()
    # Arguments: argparse's refusal (usage and one line), or ctl's own; exit 2.
    for _ in range(CTL_ARGUMENTS):
        argv = _ctl_argv(rng)
        try:
            ctl.parse_args(argv)
        except SystemExit as exit_:
            err = capsys.readouterr().err
            assert exit_.code == 2 and 'Traceback' not in err, (argv, err)
            # argparse's: the usage, then the reason (with the argument, newlines and all)
            assert any(line.startswith('eyerobot-ctl') and ': error: ' in line
                       for line in err.splitlines()), err
            outcome['arguments refused'] += 1
            continue
        outcome['arguments taken, not run'] += 1  # a command, maybe a move: not sent
    # Commands to the graph, as main() runs them (its Ctl on this test's node).
    tool = ctl.Ctl(node, 5.0)
    shape_files = _ctl_shape_files(rng, tmp_path)
    hand_picked = [
        (['param', 'set', 'delta', 'source', '[' * 5000], ctl.REFUSED),  # text: not a source
        (['param', 'set', 'delta', 'source', '9' * 30], ctl.REFUSED),     # text: not a source
        (['param', 'set', 'delta', 'offset', '[1, 99999999999999999999]'], ctl.REFUSED),
        (['param', 'set', 'delta', 'offset', '1' * 5000], ctl.FAILED),    # not a list
        (['param', 'set', 'sim', 'sensor_seed', '9' * 30], ctl.REFUSED),  # read-only
        (['param', 'set', 'planner', 'shape', 'x' * 300], ctl.REFUSED),    # killed the planner
        (['shape', 'x' * 300], ctl.REFUSED),
        (['shape', 'x' * 5000 + '.txt'], ctl.REFUSED),
        (['param', 'set', 'controller', 'timing', 'realtime'], ctl.REFUSED),  # read-only
        (['param', 'set', 'controller', 'max_tip_speed_mps', '1e3'], ctl.REFUSED),  # range
        (['param', 'set', 'controller', 'max_tip_speed_mps', 'fast'], ctl.FAILED),
        (['param', 'get', 'controller', ''], ctl.REFUSED)]
    cases = list(hand_picked)
    while len(cases) < CTL_COMMANDS + len(hand_picked):
        case = _ctl_command(rng, shape_files)
        if case is None:
            outcome['drawn but valid, not sent'] += 1
        else:
            cases.append(case)
    for argv, expected in cases:
        capsys.readouterr()
        try:
            args = ctl.parse_args(argv)
        except SystemExit as exit_:  # a value that starts with '-' (the shell needs --)
            assert exit_.code == 2 and argv[-1].startswith('-'), (argv, capsys.readouterr())
            outcome['a value like an option: refused by argparse'] += 1
            continue
        code = ctl.run(tool, args)
        captured = capsys.readouterr()
        assert code == expected, (argv[:6], code, captured)
        if code == ctl.REFUSED:
            assert captured.err == '', captured
            one_line(captured.out, 'refused: ')
        else:
            assert captured.out == '', captured
            one_line(captured.err, 'eyerobot-ctl: ')
        outcome['refused' if code == ctl.REFUSED else 'not a value'] += 1
    graph.alive()
    # Still up and answering: the parameters as they were, a status.
    assert ctl.run(tool, ctl.parse_args(['param', 'get', 'delta', 'source'])) == ctl.DONE
    assert ctl.run(tool, ctl.parse_args(['param', 'get', 'planner', 'shape'])) == ctl.DONE
    assert capsys.readouterr().out.splitlines() == ["'planner'", "'square'"]
    assert ctl.run(tool, ctl.parse_args(['status'])) == ctl.DONE
    assert ' tip error ' in one_line(capsys.readouterr().out)
    # main() itself, in a process: what a shell sees (exit code, one line).
    processes = run_batch('eyerobot_control.ctl:main', [
        ['--timeout', '1e300', 'status'], ['param', 'set', 'delta', 'source', '[' * 5000],
        ['param', 'set', 'delta', 'offset', '9' * 30], ['shape', 'x' * 300],
        ['shape', 'a\udcff.txt']],  # a shell's undecodable byte: serializing it raised
        tmp_path, 120)
    for result, (code, prefix) in zip(processes, [(2, 'eyerobot-ctl: error: --timeout'),
                                                  (1, 'refused: '), (2, 'eyerobot-ctl: '),
                                                  (1, 'refused: '),
                                                  (2, "eyerobot-ctl: error: 'a\\udcff.txt': "
                                                      'not UTF-8 text')], strict=True):
        assert result['traceback'] is None and result['code'] == code, result
        one_line(result['stdout'] if code == 1 else result['stderr'].splitlines()[-1],
                 prefix)
    graph.alive()
    still.check()
    print(f'\nfuzz: eyerobot-ctl, {CTL_ARGUMENTS} argument lists, {len(cases)} commands to '
          f'the graph ({len(hand_picked)} hand-picked), {len(processes)} in a process: '
          f'{dict(outcome)}; the robot did not move')


# The Foxglove bridge's WebSocket ------------------------------------------------------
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
                       for name, spec in launch.NODES.items() if name in CTL_NODES}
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
            if decoded is not None and (spec is not topics.START_PATH or _loads(decoded.shape)):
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
                    (short != 'shape' or _loads(value)):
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
            payload = serialize_message(_bad_delta(rng))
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


def _loads(shape: str) -> bool:
    try:
        load_shape(shape)
    except ValueError:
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
               for n in (*CTL_NODES, 'panel')):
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


# The web panel's WebSocket ------------------------------------------------------------
PANEL_RATE_PER_S = 15  # the panel refuses a page's 21st command in a second


def _garbage_shape_text(rng) -> str:
    """The text of a shape file the planner refuses."""
    text = rng.choice(['nan nan\n1 1\n', '1\n2\n', 'x y\n', '0 0\n' * 3,
                       ''.join(chr(rng.randrange(32, 0x2fff)) for _ in range(200)),
                       '1 2 3 4 5\n' * 4, '0 0\n1,1\n', '\x00\x00', '1e400 0\n0 1\n'])
    return text if text.strip() else 'x'


def _panel_message(rng, folder: Path) -> tuple[str, bool]:
    """A message for the panel and whether it carries an id (its answer or error names it);
    never a command that would move the robot or change the plan."""
    kind = rng.random()
    id_ = rng.randrange(1, 2 ** 40)
    if kind < 0.3:  # an upload the planner refuses, under nasty names
        text = _garbage_shape_text(rng)
        probe = folder / 'probe.txt'
        probe.write_text(text, encoding='utf-8', errors='surrogatepass')
        if _loads(str(probe)):
            text = 'nan nan\n'
        name = rng.choice(['..', '.', '', '/', 'a\x00b', '\u00e9' * 150, '\ud800.txt',
                           '../../x.txt', 'x' * 250, 'dir/', nasty_text(rng)[:100], 'ok.txt'])
        return json.dumps({'id': id_, 'op': 'shape', 'file': text, 'filename': name}), True
    if kind < 0.45:  # moves the delta node does not pass (it follows the planner), or bad
        key = rng.choice(['dx_um', 'dy_um', 'dz_um'])
        value = rng.choice([rng.uniform(-900, 900), 10 ** 400, 1e308, 2000, 0, True, 'x',
                            None, [1]])
        return json.dumps({'id': id_, 'op': 'jog', key: value}), True
    if kind < 0.6:  # ops the panel does not know, fields it does not take, names not shapes
        op = rng.choice(['fly', '', 'ENTER', 'shape', 'jog', 'trace', 'enter', 'retract',
                         None, 5, ['hold']])
        extra = {'now': 1} if op in ('trace', 'enter', 'retract', 'jog') else \
            {'name': rng.choice(['star', '../heart', 'HEART', 'heart ', nasty_text(rng)])} \
            if op == 'shape' else {}
        return json.dumps({'id': id_, 'op': op, **extra}), True
    if kind < 0.75:  # not a command's id
        return json.dumps({'id': rng.choice([-1, 2 ** 53, 1.5, '1', None, True]),
                           'op': 'hold'}), False
    if kind < 0.9:
        return rng.choice([nasty_text(rng), '[' * rng.randrange(1, 300_000), 'null', '[]',
                           '{"id": 1, "op": "jog", "dx_um": 1' + '0' * 5000 + '}']), False
    return bytes(rng.randrange(256) for _ in range(rng.randrange(50))), False


async def _panel_page(session, url: str, timeout_s: float = STARTUP_TIMEOUT_S):
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return await session.ws_connect(f'{url}/ws?token={TOKEN}', max_msg_size=0)
        except aiohttp.ClientError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.3)


async def _reply(ws, timeout_s: float = ANSWER_TIMEOUT_S) -> dict:
    """The next answer or error (the states in between are skipped)."""
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        message = await ws.receive(timeout=left)
        if message.type != aiohttp.WSMsgType.TEXT:
            raise ConnectionError(f'the panel closed the page: {message.type} {message.data}')
        data = json.loads(message.data)
        if data['type'] in ('answer', 'error'):
            return data
    raise AssertionError('no answer within the timeout')


def test_fuzzed_panel_messages_are_each_answered_and_nothing_moves(fuzz_graph, views,
                                                                   tmp_path):
    node, graph = fuzz_graph
    ports, children = views
    rng = random.Random(20261220)
    still = Stillness(node)
    url = f'http://127.0.0.1:{ports["panel"]}'
    hand_picked = [  # each was left without an answer (the panel's task died)
        (json.dumps({'id': 1, 'op': 'jog', 'dx_um': 10 ** 400}), True),
        ('[' * 200_000 + ']' * 200_000, False),
        (json.dumps({'id': 2, 'op': 'shape', 'file': 'nan nan\n', 'filename': '..'}), True),
        (json.dumps({'id': 3, 'op': 'shape', 'file': 'nan nan\n', 'filename': 'a\x00b'}),
         True),
        (json.dumps({'id': 4, 'op': 'shape', 'file': 'nan\ud800\n', 'filename': 'a.txt'}),
         True),
        (json.dumps({'id': 5, 'op': 'shape', 'file': 'nan\n', 'filename': '\u00e9' * 150}),
         True)]
    cases = hand_picked + [_panel_message(rng, tmp_path) for _ in range(PANEL_MESSAGES)]
    outcome = Counter()

    async def scenario():
        async with aiohttp.ClientSession() as session:
            ws = await _panel_page(session, url)
            deadline = time.monotonic() + STARTUP_TIMEOUT_S
            while True:  # the panel sees the graph
                message = json.loads((await ws.receive(timeout=STARTUP_TIMEOUT_S)).data)
                if message['type'] == 'state' and message['graph']['up']:
                    break
                assert time.monotonic() < deadline, message
            sent = []
            for text, has_id in cases:
                sent = [t for t in sent if time.monotonic() - t < 1.0]
                if len(sent) >= PANEL_RATE_PER_S:
                    await asyncio.sleep(1.0 - (time.monotonic() - sent[0]))
                sent.append(time.monotonic())
                if isinstance(text, bytes):
                    await ws.send_bytes(text)
                else:
                    await ws.send_str(text)
                reply = await _reply(ws)
                expected = json.loads(text).get('id') if has_id else None
                assert reply['id'] == expected and reply.get('ok') is not True, (text[:200],
                                                                                  reply)
                assert '\n' not in reply['text'] and len(reply['text']) <= MAX_LINE, reply
                outcome[reply['type']] += 1
            # One too large for the panel: the WebSocket's refusal, the page closed (1009).
            await ws.send_str('{"id": 9, "op": "shape", "file": "' + 'x' * (2 << 20) + '"}')
            # (States sent before the panel read it may come first.)
            deadline = time.monotonic() + ANSWER_TIMEOUT_S
            while (closed := await ws.receive(timeout=ANSWER_TIMEOUT_S)).type == \
                    aiohttp.WSMsgType.TEXT and json.loads(closed.data)['type'] == 'state':
                assert time.monotonic() < deadline, 'states, and the page not closed'
            assert closed.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED,
                                   aiohttp.WSMsgType.CLOSING), closed
            outcome['closed: too large'] += 1
            # Still serving: a new page, a command answered by the graph.
            ws = await _panel_page(session, url)
            await ws.send_json({'id': 10, 'op': 'resume'})
            reply = await _reply(ws)
            assert reply['type'] == 'answer' and reply['id'] == 10 and not reply['ok'], reply
            await ws.close()
    asyncio.run(asyncio.wait_for(scenario(), 300))
    alive(children)
    graph.alive()
    still.check()
    print(f'\nfuzz: web panel, {len(cases) + 1} messages ({len(hand_picked)} hand-picked): '
          f'{dict(outcome)}; each answered, none carried out, the robot did not move')


# eyerobot-bag play on corrupt bags ------------------------------------------------------
BAG_T0 = 1_797_000_000_000_000_000  # [ns], an epoch time as recorded
MS = 1_000_000
STREAM = f'{NAMESPACE}/fuzz/stream'    # no node of the graph subscribes these two
LATCHED = f'{NAMESPACE}/fuzz/latched'


def _wire(message) -> bytes:
    data = serialize_message(message)
    return data + bytes(-len(data) % 4)


def _undecodable(rng, cls) -> bytes:
    """Bytes that do not decode as `cls`: what a subscriber of its topic drops."""
    while True:
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 48)))
        try:
            deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 (rclpy raises several kinds on junk)
            return data


def _base_bag(path: Path, rng, compression=CompressionType.NONE) -> Path:
    """A small bag as the recorder writes it: a stream and a latched topic nobody in the
    graph takes, and the graph's command topics with what the nodes refuse (bytes that do
    not decode, NaN set-points and deltas, requests for samples that do not exist).

    Uncompressed by default, so that every record has the same place in every run and the
    seeded damage hits the same ones (rclpy leaves CDR's padding bytes as memory had
    them, and zstd's output, and so every offset after it, changes with them)."""
    writer = BagWriter(path, chunk_size=2048, compression=compression)  # many chunks
    reliable = qos_dict(QoSProfile(depth=10))
    for topic, type_name in ((STREAM, 'sensor_msgs/msg/JointState'),
                             (LATCHED, 'std_msgs/msg/String'),
                             (SERVO_JP.name, SERVO_JP.type), (MANUAL_DELTA.name, MANUAL_DELTA.type),
                             (DELTA.name, DELTA.type),
                             (REQUEST_NEXT_SAMPLE.name, REQUEST_NEXT_SAMPLE.type)):
        writer.add_topic(topic, type_name, [reliable])
    for i in range(200):
        t = BAG_T0 + i * MS
        writer.write(STREAM, _wire(JointState(name=['q'], position=[float(i)])), t)
        if i == 0:
            writer.write(LATCHED, _wire(String(data='the scene')), t)
        if i % 10 == 5:
            writer.write(SERVO_JP.name, _wire(_bad_joint_state(rng)), t)
            writer.write(SERVO_JP.name, _undecodable(rng, JointState), t)
            writer.write(MANUAL_DELTA.name, _wire(_bad_delta(rng)), t)
            writer.write(DELTA.name, _undecodable(rng, TaskDelta), t)
            writer.write(REQUEST_NEXT_SAMPLE.name, _wire(SampleRequest(index=10 ** 6)), t)
    writer.close()
    return path


def _other_writer(path: Path, channels, messages=3) -> Path:
    """A bare .mcap of another writer: `channels` are (topic, schema name, schema
    encoding, message encoding, channel metadata)."""
    with open(path, 'wb') as file:
        writer = Writer(file)
        writer.start(profile='ros2')
        ids = []
        for topic, schema, schema_encoding, encoding, metadata in channels:
            try:
                data = message_definition(schema).encode()
            except Exception:  # noqa: BLE001 (a type nobody has)
                data = b'int32 x\n'
            ids.append(writer.register_channel(topic, encoding, writer.register_schema(
                schema, schema_encoding, data), metadata=metadata))
        for i in range(messages):
            for channel in ids:
                writer.add_message(channel, log_time=BAG_T0 + i * MS, data=_wire(
                    String(data=str(i))), publish_time=BAG_T0 + i * MS)
        writer.finish()
    return path


def _corrupt_bags(rng, base: Path, folder: Path) -> list[Path]:
    mcap = base / f'{base.name}_0.mcap'
    data = mcap.read_bytes()
    bags = []

    def bag_dir(name: str, content: bytes, metadata: bytes | None = None) -> Path:
        directory = folder / name
        directory.mkdir()
        (directory / f'{name}_0.mcap').write_bytes(content)
        (directory / 'metadata.yaml').write_bytes(
            (base / 'metadata.yaml').read_bytes().replace(base.name.encode(), name.encode())
            if metadata is None else metadata)
        return directory

    for i in range(BAG_CUTS):  # cut in the middle (and at the ends of its header)
        at = rng.choice([rng.randrange(len(data)), 8, 9, 20, len(data) - 1])
        bags.append(bag_dir(f'cut{i}', data[:at]))
    for i in range(BAG_GARBLES):  # bytes overwritten, zeroed, left out, put in
        garbled = bytearray(data)
        kind, at = i % 4, rng.randrange(8, len(data))
        if kind == 0:
            for _ in range(rng.randrange(1, 30)):
                garbled[rng.randrange(8, len(data))] = rng.randrange(256)
        elif kind == 1:
            size = rng.randrange(1, 500)
            garbled[at:at + size] = bytes(len(garbled[at:at + size]))
        elif kind == 2:
            del garbled[at:at + rng.randrange(1, 100)]
        else:
            garbled[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 100)))
        bags.append(bag_dir(f'garbled{i}', bytes(garbled)))
    metadata = (base / 'metadata.yaml').read_bytes()
    for i, content in enumerate([b'\xff\xfe garbage', b'[' * 10_000, b'- a\n- b\n',
                                 b'rosbag2_bagfile_information:\n  relative_file_paths: '
                                 b'[../../../etc/passwd, nope.mcap]\n', b'',
                                 metadata.replace(b'offered_qos_profiles', b'offered_qos_pro')
                                 ]):
        bags.append(bag_dir(f'metadata{i}', data, content))
    for name, content in [('empty.mcap', b''), ('magic.mcap', data[:8]),
                          ('garbage.mcap', bytes(rng.randrange(256) for _ in range(5000))),
                          ('magic_then_garbage.mcap', data[:8] + bytes(rng.randrange(256)
                                                                       for _ in range(5000))),
                          ('doubled.mcap', data + data), ('reversed.mcap', data[::-1])]:
        (folder / name).write_bytes(content)
        bags.append(folder / name)
    (folder / 'no_mcap').mkdir()
    (folder / 'no_mcap' / 'metadata.yaml').write_bytes(metadata)
    bags.append(folder / 'no_mcap')
    string, qos = 'std_msgs/msg/String', {'offered_qos_profiles': yaml.safe_dump([{
        'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
        'durability': 'volatile'}])}
    for i, channels in enumerate([  # wrong schemas and channels of other writers
            [(STREAM, 'os/path/join', 'ros2msg', 'cdr', qos)],
            [(STREAM, 'rclpy/node/Node', 'ros2msg', 'cdr', qos), (LATCHED, string, 'ros2msg',
                                                                    'cdr', qos)],
            [(STREAM, '', 'ros2msg', 'cdr', qos)],
            [(STREAM, 'nosuch_msgs/msg/Thing', 'ros2msg', 'cdr', qos)],
            [(STREAM, string, 'ros2msg', 'json', qos)],
            [(STREAM, string, 'jsonschema', 'cdr', qos)],
            [(SERVO_JP.name, string, 'ros2msg', 'cdr', qos)],  # a String on servo_jp
            [(f'{STREAM}{k}', string, 'ros2msg', 'cdr', {'offered_qos_profiles': value})
             for k, value in enumerate(('- {history: keep_last, depth: abc}', '[' * 5000,
                                        '1' * 5000, '- {history: keep_last, depth: '
                                        '99999999999999999999}', '- {history: keep_last, '
                                        'depth: [1]}', '&a [*a]', ': :'))]]):
        bags.append(_other_writer(folder / f'writer{i}.mcap', channels))
    return bags


def test_corrupt_bags_play_what_is_readable_or_are_refused_in_one_line(fuzz_graph, tmp_path):
    node, graph = fuzz_graph
    rng = random.Random(20261221)
    still = Stillness(node)
    base = _base_bag(tmp_path / 'base', rng)
    (tmp_path / 'corrupt').mkdir()
    bags = [base, *_corrupt_bags(rng, base, tmp_path / 'corrupt')]
    # As the recorder writes it (zstd chunks), whole and cut at three places.
    recorded = _base_bag(tmp_path / 'recorded', random.Random(1), CompressionType.ZSTD)
    data = (recorded / 'recorded_0.mcap').read_bytes()
    for share in (3, 2, 1.5):
        cut = tmp_path / 'corrupt' / f'recorded_cut_{share}.mcap'
        cut.write_bytes(data[:int(len(data) / share)])
        bags.append(cut)
    bags.append(recorded)
    fast = ['--rate', '1000', '--delay', '0']
    cases = [['play', str(bag), *fast] for bag in bags]
    options = [['--rate', 'nan'], ['--rate', '0'], ['--rate', '-1'], ['--rate', 'inf'],
               ['--start-offset', 'nan'], ['--start-offset', '-1'],
               ['--start-offset', '1e300'], ['--delay', '-1'], ['--delay', 'inf'],
               ['--delay', 'nan'], ['--topics', '/nope'], ['--exclude', STREAM, LATCHED,
                                                           SERVO_JP.name, MANUAL_DELTA.name,
                                                           DELTA.name,
                                                           REQUEST_NEXT_SAMPLE.name],
               ['--topics', STREAM, '--clock', '--exclude', STREAM], ['--rate', 'x']]
    cases += [['play', str(base), *option] for option in options]
    results = run_batch('eyerobot_recording.cli:main', cases, tmp_path, 60)
    outcome = Counter()
    for argv, result in zip(cases, results, strict=True):
        assert result['traceback'] is None, (argv, result['traceback'])
        assert result['code'] in (0, 2), (argv, result)
        if result['code'] == 2:
            # The reason in one line (after an argument's: the usage below it; after what
            # began to play, for a bag found bad as it plays).
            lines = [line for line in result['stderr'].strip().splitlines()
                     if not line.startswith('playing ')]
            one_line(lines[0], 'eyerobot-bag: ')
            assert result['stdout'] == '', result
            outcome['refused'] += 1
        else:
            played = result['stdout'].strip()
            assert played.startswith('played ') and len(played.splitlines()) == 1, result
            # What plays, said once (no status line: stderr is no terminal); warnings.
            lines = result['stderr'].splitlines()
            assert sum(line.startswith('playing ') for line in lines) == 1, lines
            warnings = [line for line in lines if not line.startswith('playing ')]
            assert all(line.startswith('eyerobot-bag: warning: ') and len(line) <= 2000
                       for line in warnings), result['stderr'][-2000:]
            outcome['played, with warnings' if warnings else 'played'] += 1
    graph.alive()
    still.check()
    print(f'\nfuzz: eyerobot-bag play, {len(cases)} runs ({len(bags)} bags: cut, garbled, '
          f'damaged metadata, other writers; {len(options)} bad options): {dict(outcome)}; '
          'no traceback, the robot did not move')
