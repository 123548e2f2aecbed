"""eyerobot-bag play against raw subscribers: the recorded bytes, in order, at the recorded
timing scaled by --rate, with --loop, --topics / --exclude, --clock, --start-paused and the
step service, transient-local topics for late joiners; the web panel follows a playback.

The bag is written here (writer.BagWriter) with known bytes and log times. Timing is
checked as a ratio (the median gap between two messages as played over the recorded gap
divided by the rate, within 10 %), from the middleware's reception times: the median of
some 200 gaps stays put when a loaded machine stalls the player or this process now and
then (the messages due meanwhile go out at once, the schedule being absolute), where the
span from the first message to the last moves by the whole stall. The schedule itself is
checked exactly, on a clock of the test's, in eyerobot_recording/test/test_play.py.
"""

import fcntl
import os
import re
import select
import shutil
import statistics
import struct
import subprocess
import sys
import termios
import time

import numpy as np
import pytest
import rclpy
from graph_testing import script
from mcap.writer import Writer
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from ros_testing import STARTUP_TIMEOUT_S, ChildProcess, free_port
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from eyerobot_common import graph
from eyerobot_common.definitions import message_definition
from eyerobot_msgs.msg import ControllerStatus
from eyerobot_recording.writer import BagWriter, qos_dict

pytestmark = pytest.mark.ros

MS = 1_000_000  # ns
T0 = 1_797_000_000_000_000_000  # the bag's first log time [ns] (an epoch time, as recorded)
STREAM = f'{graph.NAMESPACE}/test/stream'    # 201 JointStates, 100 Hz: 0 .. 2.0 s
LATCHED = f'{graph.NAMESPACE}/test/latched'  # one String, transient local, at 1 ms
STATUS = graph.CONTROLLER_STATUS.name        # 50 statuses, 25 Hz from 5 ms
CLOCK = graph.CLOCK.name                     # 20 sim times (0 .. 19 ms), 10 Hz from 2 ms
STREAM_COUNT, STATUS_COUNT, CLOCK_COUNT = 201, 50, 20
PLAY_TIMEOUT_S = 30.0
GAP_TOLERANCE = 0.10  # median played gap / (recorded gap / rate) within 10 %
# Discovery runs both ways: the player's writers may match our readers a moment after our
# readers see them, and a volatile message sent before that is lost. This much more.
MATCH_SETTLE_S = 0.5


def _qos(latched=False) -> dict:
    """A publisher's QoS as the recorder stores a discovered one: history unknown, depth 0."""
    return {**qos_dict(QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE)),
            'history': 'unknown', 'depth': 0}


def _wire(message) -> bytes:
    """A message's CDR as a subscriber receives it, and so as the recorder stores it: the
    middleware pads the payload with zeros to a multiple of 4 bytes."""
    data = serialize_message(message)
    return data + bytes(-len(data) % 4)


def _bag_messages():
    """(topic, log_time_ns, CDR bytes) of the test bag, in log-time order."""
    messages = [(STREAM, T0 + i * 10 * MS, _wire(JointState(name=['q'], position=[float(i)])))
                for i in range(STREAM_COUNT)]
    messages.append((LATCHED, T0 + MS, _wire(String(data='the scene'))))
    messages += [(STATUS, T0 + 5 * MS + i * 40 * MS,
                  _wire(ControllerStatus(index=i, text=f'status {i}')))
                 for i in range(STATUS_COUNT)]
    clock = [Clock() for _ in range(CLOCK_COUNT)]
    for i, message in enumerate(clock):
        message.clock.nanosec = i * MS
    messages += [(CLOCK, T0 + 2 * MS + i * 100 * MS, _wire(m)) for i, m in enumerate(clock)]
    return sorted(messages, key=lambda m: m[1])


BAG = _bag_messages()
TYPES = {STREAM: JointState, LATCHED: String, STATUS: ControllerStatus, CLOCK: Clock}


def _recorded(topic):
    return [data for t, _, data in BAG if t == topic]


def _recorded_times_s(topic, skip=0) -> list[float]:
    return [log / 1e9 for t, log, _ in BAG if t == topic][skip:]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('play') / 'bag'
    writer = BagWriter(path, chunk_size=4096)  # chunks of a few messages: a cut keeps some
    for topic, cls in TYPES.items():
        type_name = f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'
        writer.add_topic(topic, type_name, [_qos(latched=topic == LATCHED)])
    for topic, log, data in BAG:
        writer.write(topic, data, log)
    writer.close()
    return path


@pytest.fixture
def ros():
    rclpy.init()
    node = rclpy.create_node('play_test')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def spin(executor, predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')
        executor.spin_once(timeout_sec=0.02)


class Listener:
    """Raw subscriptions that keep (topic, bytes, time sent [ns]) of each message."""

    def __init__(self, node, topics, latched=False):
        self.got = []
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                         else DurabilityPolicy.VOLATILE)
        self.subscriptions = [node.create_subscription(TYPES[t], t, self._on(t), qos, raw=True)
                              for t in topics]

    def _on(self, topic):
        def on(data, info):
            # When the player sent it (the middleware's source timestamp), not when this
            # process took it: a test process the machine stalls takes a backlog at once.
            self.got.append((topic, data, info['source_timestamp']))
        return on

    def data(self, topic):
        return [d for t, d, _ in self.got if t == topic]

    def times_s(self, topic, skip=0) -> list[float]:
        return [r / 1e9 for t, _, r in self.got if t == topic][skip:]

    def matched(self, count=None) -> bool:
        """The first `count` (all) subscriptions have a publisher."""
        return all(s.get_publisher_count() > 0 for s in self.subscriptions[:count])


def settle(executor) -> None:
    """Spin MATCH_SETTLE_S: the player's side of the matches comes too."""
    end = time.monotonic() + MATCH_SETTLE_S
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def player(bag, *options):
    return ChildProcess([script('eyerobot-bag'), 'play', str(bag), *options])


def call(node, executor, spec) -> Trigger.Response:
    client = node.create_client(Trigger, spec.name)
    try:
        spin(executor, client.service_is_ready, STARTUP_TIMEOUT_S, spec.name)
        future = client.call_async(Trigger.Request())
        spin(executor, future.done, STARTUP_TIMEOUT_S, f'the answer of {spec.name}')
        return future.result()
    finally:
        node.destroy_client(client)


def start(node, executor, process, listener, count=None):
    """Once the listener's first `count` (all) subscriptions have matched the player's
    publishers (it started paused), resume it."""
    spin(executor, lambda: listener.matched(count) or process.proc.poll() is not None,
         STARTUP_TIMEOUT_S, "the player's publishers")
    assert process.proc.poll() is None, process.output()
    settle(executor)
    answer = call(node, executor, graph.PLAYER_RESUME)
    assert answer.success, answer.message


def finish(executor, process, predicate, what) -> int:
    spin(executor, lambda: predicate() or process.proc.poll() is not None, PLAY_TIMEOUT_S,
         what)
    spin(executor, predicate, 5.0, f'{what} (the player ended: {process.output()})')
    process.proc.wait(PLAY_TIMEOUT_S)
    return process.proc.returncode


def assert_rate(listener, topic, rate, skip=0):
    """The messages of `topic` (from the `skip`-th) came at the recorded timing scaled by
    `rate`: the median gap between two as played against the recorded one / rate."""
    played, recorded = listener.times_s(topic, skip), _recorded_times_s(topic, skip)
    gap, recorded_gap = statistics.median(np.diff(played)), statistics.median(np.diff(recorded))
    ratio = gap / (recorded_gap / rate)
    span = (played[-1] - played[0]) / ((recorded[-1] - recorded[0]) / rate)
    print(f'{topic} at --rate {rate}: median gap {gap * 1e3:.3f} ms as played, '
          f'{recorded_gap * 1e3:.3f} ms recorded: ratio {ratio:.3f} (the spans: {span:.3f})')
    assert abs(ratio - 1) <= GAP_TOLERANCE, \
        f'{topic} at --rate {rate}: the median gap {gap * 1e3:.3f} ms as played, ' \
        f'{recorded_gap * 1e3:.3f} ms recorded ({ratio:.3f} of it / {rate})'


def test_steps_then_the_bytes_in_order_at_the_recorded_timing_and_a_late_joiner(bag, ros):
    node, executor = ros
    listener = Listener(node, [STREAM, STATUS, CLOCK])
    with player(bag, '--start-paused') as process:
        spin(executor, lambda: listener.matched() or process.proc.poll() is not None,
             STARTUP_TIMEOUT_S, "the player's publishers")
        # Paused: nothing goes out; each step publishes the bag's next message.
        settle(executor)
        assert listener.got == [], process.output()
        for topic, _, _ in BAG[:2]:
            answer = call(node, executor, graph.PLAYER_STEP)
            assert answer.success and answer.message.startswith(f'stepped: {topic} at '), \
                answer.message
        stepped = [(t, d) for t, _, d in BAG[:2] if t != LATCHED]
        spin(executor, lambda: len(listener.got) >= len(stepped), 5.0, 'the stepped ones')
        assert [(t, d) for t, d, _ in listener.got] == stepped
        # The latched message went out with the steps: a subscriber that comes now gets it.
        assert LATCHED in [t for t, _, _ in BAG[:2]]
        late = Listener(node, [LATCHED], latched=True)
        spin(executor, lambda: late.got, STARTUP_TIMEOUT_S, 'the latched message')
        assert late.data(LATCHED) == _recorded(LATCHED)
        assert call(node, executor, graph.PLAYER_RESUME).success
        answer = call(node, executor, graph.PLAYER_STEP)  # playing: refused
        assert not answer.success and 'pause first' in answer.message
        total = STREAM_COUNT + STATUS_COUNT + CLOCK_COUNT
        code = finish(executor, process, lambda: len(listener.got) >= total, 'every message')
        assert code == 0, process.output()
        assert f'played {len(BAG)} messages of 4 topics' in process.output()
    for topic in (STREAM, STATUS, CLOCK):
        assert listener.data(topic) == _recorded(topic), topic
    assert late.data(LATCHED) == _recorded(LATCHED)
    # The first stream message was stepped; the rest went out on the schedule, which
    # went on from the last step's bag time.
    assert_rate(listener, STREAM, 1.0, skip=1)


def test_rate_four_with_the_clock_and_a_topic_excluded(bag, ros):
    node, executor = ros
    listener = Listener(node, [STREAM, CLOCK])
    excluded = Listener(node, [STATUS])
    follower = rclpy.create_node('sim_time_follower',
                                 parameter_overrides=[Parameter('use_sim_time', value=True)])
    executor.add_node(follower)
    with player(bag, '--start-paused', '--rate', '4', '--clock', '--exclude', STATUS) as process:
        start(node, executor, process, listener)
        code = finish(executor, process, lambda: len(listener.data(STREAM)) >= STREAM_COUNT,
                      'the stream')
        assert code == 0, process.output()
        settle(executor)  # what is still queued here
    follows = follower.get_clock().now().nanoseconds
    executor.remove_node(follower)
    follower.destroy_node()
    assert listener.data(STREAM) == _recorded(STREAM)
    assert_rate(listener, STREAM, 4.0)
    assert excluded.got == []
    # /clock is the bag's time (log times from T0), not the bag's own sim times (< 1 s).
    assert listener.data(CLOCK) and not set(listener.data(CLOCK)) & set(_recorded(CLOCK))
    stamps = [m.clock.sec * 1_000_000_000 + m.clock.nanosec
              for m in (deserialize_message(d, Clock) for d in listener.data(CLOCK))]
    assert stamps == sorted(stamps)
    assert T0 <= stamps[0] and stamps[-1] == BAG[-1][1]
    assert follows == stamps[-1]  # a node on sim time: the bag's time where the play ended
    # 100 a second of wall time over the 0.5 s played: about 50 (a loaded machine: fewer).
    assert len(stamps) >= 10


def test_loop_plays_the_chosen_topics_again_paused_and_resumed_until_stopped(bag, ros):
    node, executor = ros
    listener = Listener(node, [STREAM, STATUS, CLOCK])
    with player(bag, '--start-paused', '--loop', '--rate', '4', '--topics', STREAM, STATUS,
                '--exclude', STATUS) as process:
        start(node, executor, process, listener, count=1)
        spin(executor, lambda: len(listener.got) >= STREAM_COUNT // 2 or
             process.proc.poll() is not None, PLAY_TIMEOUT_S, 'half a pass')
        answer = call(node, executor, graph.PLAYER_PAUSE)
        assert answer.success and answer.message.startswith('paused at '), answer.message
        settle(executor)  # what was on its way when the pause came
        paused = len(listener.got)
        settle(executor)
        assert len(listener.got) == paused  # nothing goes out while paused
        assert call(node, executor, graph.PLAYER_RESUME).success
        spin(executor, lambda: len(listener.got) >= 2 * STREAM_COUNT or
             process.proc.poll() is not None, PLAY_TIMEOUT_S, 'two passes')
        assert process.stop() == 130, process.output()  # SIGINT: as a Ctrl-C
        assert 'Traceback' not in process.output()
        settle(executor)
    assert listener.data(STREAM)[:2 * STREAM_COUNT] == 2 * _recorded(STREAM)
    assert listener.data(STATUS) == [] and listener.data(CLOCK) == []


def test_the_panel_shows_the_played_controller_status(bag, ros):
    from eyerobot_panel.panel_node import PanelNode

    node, executor = ros
    panel = PanelNode(parameter_overrides=[Parameter('port', value=free_port())])
    executor.add_node(panel)
    try:
        watch = Listener(node, [STATUS])
        with player(bag, '--start-paused', '--rate', '4', '--topics', STATUS) as process:
            start(node, executor, process, watch)
            # What the Foxglove bridge and the recorder discover: the player's topic.
            found = {topic: publishers for topic, _, publishers in graph.new_topics(node, {})}
            assert [p.node_name for p in found[STATUS]] == ['player']

            def shown():
                controller = panel.snapshot(0)[0]['controller']
                return controller is not None and controller['index'] == STATUS_COUNT - 1
            assert finish(executor, process, shown, 'the last status in the panel') == 0
        assert panel.snapshot(0)[0]['controller']['text'] == f'status {STATUS_COUNT - 1}'
    finally:
        executor.remove_node(panel)
        panel.destroy_node()


class Terminal:
    """The player on a pseudo-terminal (stdin, stdout and stderr), as a shell runs it."""

    def __init__(self, bag, *options, columns=200):
        self.master, self.slave = os.openpty()
        # 50 rows of `columns`: the status line is cut to the width
        fcntl.ioctl(self.slave, termios.TIOCSWINSZ, struct.pack('HHHH', 50, columns, 0, 0))
        self.settings = termios.tcgetattr(self.slave)  # a terminal's defaults
        self.screen = ''
        self.proc = subprocess.Popen(
            [sys.executable, script('eyerobot-bag'), 'play', str(bag), *options],
            stdin=self.slave, stdout=self.slave, stderr=self.slave, start_new_session=True)

    def read(self) -> None:
        while select.select([self.master], [], [], 0)[0]:
            self.screen += os.read(self.master, 65536).decode('utf-8', 'replace')

    def expect(self, executor, pattern: str, timeout_s: float = STARTUP_TIMEOUT_S):
        """Spin until `pattern` shows on the screen after what was matched before."""
        def shown():
            self.read()
            found = re.search(pattern, self.screen)
            if found:
                self.screen = self.screen[found.end():]
            return found
        spin(executor, shown, timeout_s, f'{pattern!r} on the screen')

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        os.close(self.master)
        os.close(self.slave)


def test_keys_pause_step_resume_and_quit_and_the_terminal_is_put_back(bag, ros):
    node, executor = ros
    first = BAG[:4]  # a message on each topic: each step brings one
    listener = Listener(node, [STREAM, CLOCK, STATUS])
    late = Listener(node, [LATCHED], latched=True)
    terminal = Terminal(bag, '--start-paused')
    try:
        terminal.expect(executor, r'paused +0\.000 s of 2\.000 s, 0 messages')
        spin(executor, lambda: listener.matched() and late.matched(), STARTUP_TIMEOUT_S,
             "the player's publishers")
        settle(executor)
        for i, key in enumerate((b's', b'\x1b[C', b's', b'\x1bOC')):  # s, the right arrow
            os.write(terminal.master, key)
            terminal.expect(executor, rf'stepped: {first[i][0]} at ')
            spin(executor, lambda i=i: len(listener.got) + len(late.got) >= i + 1, 5.0,
                 f'step {i + 1}')
            assert len(listener.got) + len(late.got) == i + 1, (listener.got, late.got)
        got = sorted([(t, d) for t, d, _ in listener.got + late.got])
        assert got == sorted((t, d) for t, _, d in first)
        os.write(terminal.master, b' ')  # resume
        terminal.expect(executor, r'playing from 0\.005 s')
        spin(executor, lambda: len(listener.data(STREAM)) >= STREAM_COUNT // 2, PLAY_TIMEOUT_S,
             'half the stream')
        os.write(terminal.master, b'q')
        spin(executor, lambda: terminal.proc.poll() is not None, PLAY_TIMEOUT_S, 'the quit')
        terminal.read()
        assert terminal.proc.returncode == 0, terminal.screen
        assert re.search(r'played \d+ messages of 4 topics', terminal.screen), terminal.screen
        assert termios.tcgetattr(terminal.slave) == terminal.settings
    finally:
        terminal.close()
    received = listener.data(STREAM)
    assert STREAM_COUNT // 2 <= len(received) < STREAM_COUNT  # quit before the end
    assert received == _recorded(STREAM)[:len(received)]


def test_ctrl_c_on_the_terminal_exits_130_and_puts_it_back(bag, ros):
    _, executor = ros
    terminal = Terminal(bag, '--start-paused', columns=40)
    try:
        terminal.expect(executor, r'paused ')
        time.sleep(0.3)  # a few more status lines
        terminal.read()
        lines = [line.replace('\x1b[K', '') for line in terminal.screen.split('\r')]
        assert max(len(line) for line in lines) <= 39, lines  # never wider than the terminal
        os.write(terminal.master, b'\x03')
        spin(executor, lambda: terminal.proc.poll() is not None, PLAY_TIMEOUT_S, 'the quit')
        terminal.read()
        assert terminal.proc.returncode == 130, terminal.screen
        assert 'Traceback' not in terminal.screen
        assert termios.tcgetattr(terminal.slave) == terminal.settings
    finally:
        terminal.close()


def _unknown_type_bag(path):
    """A bare .mcap with a topic of a type nobody has and one of std_msgs/String."""
    with open(path, 'wb') as file:
        writer = Writer(file)
        writer.start(profile='ros2')
        known = writer.register_schema('std_msgs/msg/String', 'ros2msg',
                                       message_definition('std_msgs/msg/String').encode())
        unknown = writer.register_schema('nosuch_msgs/msg/Thing', 'ros2msg', b'int32 x\n')
        channels = [writer.register_channel(STREAM, 'cdr', unknown),
                    writer.register_channel(LATCHED, 'cdr', known)]
        for i in range(6):
            data = _wire(String(data=str(i)))
            writer.add_message(channels[i % 2], log_time=T0 + i * MS, data=data,
                               publish_time=T0 + i * MS)
        writer.finish()


def test_user_errors_an_unknown_type_and_a_truncated_bag(bag, tmp_path):
    code, out = _run(bag, '--topics', '/no/such')
    assert code == 2 and len(out.splitlines()) == 1
    assert out.startswith('eyerobot-bag: no topic /no/such in the bag; its topics: /clock, ')
    assert _run(bag, '--rate', '0')[0] == 2
    assert _run(bag, '--start-offset', '3')[0] == 2  # the bag lasts 2 s

    unknown = tmp_path / 'unknown.mcap'
    _unknown_type_bag(unknown)
    cut = tmp_path / 'cut'
    shutil.copytree(bag, cut)
    mcap = cut / 'bag_0.mcap'
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    fast = ('--rate', '100', '--delay', '0')
    with player(unknown, *fast) as first, player(cut, *fast) as second:
        assert first.proc.wait(PLAY_TIMEOUT_S) == 0, first.output()
        assert second.proc.wait(PLAY_TIMEOUT_S) == 0, second.output()
        assert f'warning: {STREAM} is not played: cannot decode nosuch_msgs/msg/Thing' in \
            first.output()
        assert 'played 3 messages of 1 topic\n' in first.output()
        assert 'warning: ' in second.output() and 'truncated' in second.output()
        played = int(second.output().split('played ')[1].split()[0])
    assert 0 < played < len(BAG)


def _run(bag, *options):
    result = subprocess.run([sys.executable, script('eyerobot-bag'), 'play', str(bag),
                             *options], capture_output=True, text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    return result.returncode, result.stderr.strip()
