"""`eyerobot-bag play`: a bag's messages on their topics again, the node and the shell
around the player's core (eyerobot_recording.play).

The node `/eyerobot/player` publishes the CDR bytes as recorded, a publisher per topic
with the recorded QoS, and serves player/pause, resume and step; the playing loop runs in
the main thread and waits in select() on a pipe that the services and the signals write
to, and on the terminal's keys. With --clock it publishes /clock from the bag time.
"""

import os
import queue
import select
import signal
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from eyerobot_common import graph, terminal
from eyerobot_common.messages import UnknownMessageType, message_class

from . import play
from .play import (
    CLOCK_RATE_HZ,
    DEFAULT_DELAY_S,
    NS_PER_S,
    PAUSE,
    QUIT,
    RESUME,
    STEP,
    TOGGLE,
    Command,
    PlayError,
    PlayQoS,
)
from .reader import iter_messages

PLAYER_NODE = 'player'
STATUS_PERIOD_S = 0.1    # the status line on a terminal
MAX_WAIT_S = 0.1         # the loop looks at signals at least this often
SERVICE_ANSWER_TIMEOUT_S = 5.0
ACK_TIMEOUT_S = 2.0      # at the end: how long reliable subscribers get for the last ones
SIGINT_EXIT = 130        # 128 + SIGINT, as the shell reports a Ctrl-C
KEYS = {' ': TOGGLE, 's': STEP, terminal.RIGHT: STEP}
QUIT_KEYS = {'q': 0, terminal.CTRL_C: SIGINT_EXIT}
KEY_HELP = 'space: pause/resume, s or right arrow: step, q: quit'
_TABLE = {spec.name: spec for spec in graph.TOPICS}
_SERVICES = ((graph.PLAYER_PAUSE, PAUSE), (graph.PLAYER_RESUME, RESUME),
             (graph.PLAYER_STEP, STEP))


def topic_fallback(topic: str) -> PlayQoS:
    """The QoS of a topic where the bag has none (or the depth only as 'unknown'): the
    graph's table, or reliable, volatile, depth 10 off the table."""
    spec = _TABLE.get(topic)
    if spec is None:
        return PlayQoS()
    return PlayQoS(reliable=True, transient_local=spec.transient_local, depth=spec.depth)


def qos_profile(qos: PlayQoS) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos.depth == 0 else HistoryPolicy.KEEP_LAST,
        depth=max(qos.depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else
        ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else
        DurabilityPolicy.VOLATILE)


class _Inbox:
    """Commands from the services' thread and from signals, and a pipe that wakes the
    loop's select() when one comes."""

    def __init__(self):
        self._queue = queue.SimpleQueue()
        self.read_fd, self._write_fd = os.pipe()
        os.set_blocking(self.read_fd, False)
        os.set_blocking(self._write_fd, False)

    def put(self, command: Command) -> None:
        self._queue.put(command)
        self.wake()

    def wake(self) -> None:
        try:
            os.write(self._write_fd, b'.')
        except (BlockingIOError, OSError):
            pass  # full (the loop is awake anyway) or closed (the end)

    def take(self) -> list[Command]:
        try:
            while os.read(self.read_fd, 4096):
                pass
        except (BlockingIOError, OSError):
            pass
        commands = []
        while True:
            try:
                commands.append(self._queue.get_nowait())
            except queue.Empty:
                return commands

    def close(self) -> None:
        os.close(self.read_fd)
        os.close(self._write_fd)


class PlayerNode(Node):
    """Publishers for the topics to play (a type that cannot be loaded: a warning, the
    topic skipped), /clock with --clock, and the pause, resume and step services."""

    def __init__(self, bag, topics, clock: bool, submit, warn, **node_kwargs):
        super().__init__(PLAYER_NODE, namespace=graph.NAMESPACE, **node_kwargs)
        self.outputs = {}
        self.reliable = []
        for name in topics:
            info = bag.topics[name]
            try:
                cls = message_class(info.type)
            except UnknownMessageType as error:
                warn(f'{name} is not played: {error}')
                continue
            qos = play.play_qos(info.qos_profiles, topic_fallback(name))
            self.outputs[name] = self.create_publisher(cls, name, qos_profile(qos))
            if qos.reliable:
                self.reliable.append(self.outputs[name])
        self.clock = self.create_publisher(Clock, graph.CLOCK.name, graph.qos(graph.CLOCK)) \
            if clock else None
        if self.clock is not None:  # reliable: its last time too reaches the subscribers
            self.reliable.append(self.clock)
        self._submit = submit
        for spec, kind in _SERVICES:
            self.create_service(Trigger, spec.name, self._serve(kind))

    def _serve(self, kind: str):
        def serve(_request, response):
            answered = threading.Event()

            def reply(ok: bool, text: str) -> None:
                response.success, response.message = ok, text
                answered.set()
            self._submit(Command(kind, reply))
            if not answered.wait(SERVICE_ANSWER_TIMEOUT_S):
                response.success, response.message = False, 'the player did not answer'
            return response
        return serve

    def publish_clock(self, bag_ns: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(bag_ns, NS_PER_S)
        self.clock.publish(message)

    def wait_acked(self, timeout_s: float) -> None:
        """Give reliable subscribers up to `timeout_s` to acknowledge what was sent."""
        deadline = time.monotonic() + timeout_s
        for publisher in self.reliable:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * NS_PER_S)))


class _StatusLine:
    """One line on a terminal's stderr, rewritten in place; nothing when not a terminal."""

    def __init__(self, stream, duration_s: float, keys: bool):
        self.stream, self.duration_s = stream, duration_s
        self.on = stream.isatty()
        self.note = KEY_HELP if keys else ''
        self.shown = False

    def show(self, status: play.Status) -> None:
        if not self.on:
            return
        state = 'paused ' if status.paused else 'playing'
        text = (f'{state} {status.time_s:9.3f} s of {self.duration_s:.3f} s, '
                f'{status.published} messages')
        if status.passes:
            text += f', pass {status.passes + 1}'
        if self.note:
            text += f'  ({self.note})'
        try:  # one line: a longer one would wrap, and \r goes back to its last row only
            width = os.get_terminal_size(self.stream.fileno()).columns or 80
        except (OSError, ValueError):
            width = 80
        self._write(f'\r{text[:max(width - 1, 1)]}\x1b[K')
        self.shown = True

    def reply(self, _ok: bool, text: str) -> None:
        self.note = text

    def end(self) -> None:
        if self.shown:
            self._write('\n')

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except OSError:  # the terminal has gone
            self.on = False


def _stop_on_signals(inbox: _Inbox, stopped: list) -> dict:
    """SIGTERM, and SIGINT unless it was ignored at start, stop the player between two
    messages (never inside rclpy); the handlers that were there, to put back."""
    def request(signum, _frame) -> None:
        stopped.append(signum)
        inbox.wake()
    saved = {signal.SIGTERM: signal.signal(signal.SIGTERM, request)}
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        saved[signal.SIGINT] = signal.signal(signal.SIGINT, request)
    return saved


def play_bag(bag, *, rate: float = 1.0, loop: bool = False, start_offset_s: float = 0.0,
             topics=None, exclude=None, clock: bool = False, start_paused: bool = False,
             delay_s: float = DEFAULT_DELAY_S, warn=None, out=None, stdin_fd: int = 0) -> int:
    """Play `bag` (an opened reader.Bag); the exit code: 0 at its end (or q), 128 +
    the signal's number on a signal (130: Ctrl-C). PlayError for options that cannot
    play this bag (before anything starts)."""
    warn = warn or (lambda text: print(f'warning: {text}', file=sys.stderr))
    out = out or sys.stdout
    play.check_rate(rate)
    if bag.start_ns is None:
        raise PlayError(f'{bag.path}: no message to play')
    duration_s = (bag.end_ns - bag.start_ns) / NS_PER_S
    offset_ns = play.check_start_offset(start_offset_s, duration_s)
    if not (delay_s >= 0 and delay_s < float('inf')):
        raise PlayError(f'--delay {delay_s}: expected seconds >= 0')
    chosen = play.select_topics(bag.topics, topics, exclude,
                                graph.CLOCK.name if clock else None)
    keys = os.isatty(stdin_fd)
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    inbox, stopped = _Inbox(), []
    saved = _stop_on_signals(inbox, stopped)
    node, executor, server, spinning, code = None, None, None, threading.Event(), None
    status = _StatusLine(sys.stderr, duration_s, keys)
    try:
        node = PlayerNode(bag, chosen, clock, inbox.put, warn)
        if not node.outputs:
            raise PlayError('no topic left to play: none of their types can be loaded')
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        spinning.set()
        server = threading.Thread(target=_serve, args=(executor, spinning), daemon=True)
        server.start()
        outputs = node.outputs
        topics = f'{len(outputs)} topic' + ('s' if len(outputs) != 1 else '')

        def messages():
            return ((m.topic, m.log_time_ns, m.data) for m in iter_messages(bag, outputs))

        def publish(topic: str, data: bytes) -> None:
            # rclpy publishes `bytes` as serialized data (not a memoryview or bytearray)
            outputs[topic].publish(data if type(data) is bytes else bytes(data))

        def run(tty) -> int:
            def wait(timeout_s):
                timeout = MAX_WAIT_S if timeout_s is None else min(timeout_s, MAX_WAIT_S)
                fds = [inbox.read_fd] if tty is None else [inbox.read_fd, stdin_fd]
                ready = select.select(fds, [], [], max(timeout, 0.0))[0]
                commands = inbox.take() if ready else []
                if tty is not None and stdin_fd in ready:
                    commands += _key_commands(stdin_fd, status.reply)
                signum = stopped[0] if stopped else (
                    signal.Signals[tty.stop_signal].value if tty and tty.stop_signal else None)
                if signum is not None:
                    commands.append(Command(QUIT, exit_code=128 + signum))
                return commands

            player = play.Player(
                messages, origin_ns=bag.start_ns, publish=publish, now_ns=time.monotonic_ns,
                wait=wait, rate=rate, start_offset_ns=offset_ns, loop=loop,
                start_paused=start_paused, delay_s=delay_s,
                publish_clock=node.publish_clock if clock else None,
                clock_period_ns=NS_PER_S // CLOCK_RATE_HZ, on_status=status.show,
                status_period_ns=round(STATUS_PERIOD_S * NS_PER_S))
            result = player.run()
            player.finish(inbox.take())
            status.end()
            print(f'played {player.published} messages of {topics}'
                  + (f' in {player.passes} passes' if loop else ''), file=out, flush=True)
            return result

        if not status.on:  # no status line (stderr no terminal): what plays, said once
            print(f'playing {topics} of {bag.path}, {duration_s:.1f} s at rate {rate:g}'
                  + (' (paused until its resume service)' if start_paused else ''),
                  file=sys.stderr, flush=True)
        if keys:
            with terminal.KeyboardTerminal(stdin_fd) as tty:
                code = run(tty)
        else:
            code = run(None)
        if code == 0:
            node.wait_acked(ACK_TIMEOUT_S)
    finally:
        spinning.clear()
        if server is not None:
            server.join(timeout=2 * MAX_WAIT_S + SERVICE_ANSWER_TIMEOUT_S)
        if executor is not None:
            executor.shutdown(timeout_sec=MAX_WAIT_S)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in saved.items():
            signal.signal(signum, handler)
        inbox.close()
    return code


def _serve(executor, spinning: threading.Event) -> None:
    """The services' thread: spin until the player ends."""
    try:
        while spinning.is_set():
            executor.spin_once(timeout_sec=MAX_WAIT_S)
    except Exception:  # noqa: BLE001 (the context shut down under it: the end)
        pass


def _key_commands(fd: int, reply) -> list[Command]:
    try:
        keys = terminal.read_keys(fd, 0.0, terminal.RIGHT_ARROW)
    except EOFError:  # the terminal closed
        return [Command(QUIT)]
    commands = []
    for key in keys:
        if key in QUIT_KEYS:
            commands.append(Command(QUIT, exit_code=QUIT_KEYS[key]))
        elif key in KEYS:
            commands.append(Command(KEYS[key], reply))
    return commands
