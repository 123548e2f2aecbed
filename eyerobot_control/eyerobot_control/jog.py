"""`eyerobot-jog`: manual moves of the needle tip (the seed's ManualIncrementalControl),
one from the command line or one per key from the keyboard.

Each move is one TaskDelta on `manual_delta`, in base (a needle-frame move turned into
base with the latest `measured_cp`), with an index of its own; its answer is the
controller's status event of that index. The delta node must pass manual moves
(`eyerobot-launch --manual`). Usage, keys and exit codes: `eyerobot-jog --help` (the
parser below); the guide: docs/guides/control.md.
"""

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions

from eyerobot_common import graph
from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_kinematics import rotation_from_quaternion
from eyerobot_msgs.msg import ControllerStatus, TaskDelta

from . import keyboard
from .ctl import DONE, FAILED, REFUSED, Ctl, NoAnswer

UM = 1e-6
DISCOVERY_TIMEOUT_S = 10.0
DEFAULT_TIMEOUT_S = 30.0
POLL_S = 0.05  # the keyboard loop waits this long for a message, then reads the keys [s]
AXES = 'xyz'


class NoTipPose(ValueError):
    """A needle-frame move without the tip's orientation; the text says why."""


def base_delta(delta, frame: str, tip_pose: PoseStamped | None) -> np.ndarray:
    """The move `delta` [m], given in `frame` (base, or needle: the tip frame of the
    measured tip pose `tip_pose`), in base."""
    d = np.asarray(delta, dtype=float)
    if frame == keyboard.BASE:
        return d
    if tip_pose is None:
        raise NoTipPose('no measured_cp from the controller yet (it sends the tip pose as it '
                        'moves): make a move in base first')
    if tip_pose.header.frame_id != graph.BASE_FRAME:
        raise NoTipPose(f'the measured_cp is in frame {tip_pose.header.frame_id!r}, '
                        f'not {graph.BASE_FRAME!r}')
    o = tip_pose.pose.orientation
    R_base_tip = rotation_from_quaternion([o.x, o.y, o.z, o.w])
    return R_base_tip @ d


def outcome_line(status: ControllerStatus, delta_base) -> str:
    """The controller's answer to a move: reached and the tip error, or the refusal."""
    if status.event == ControllerStatus.EVENT_REACHED:
        moved = ', '.join(f'{v / UM:+.3f}' for v in delta_base)
        return f'reached: moved ({moved}) um in base; tip error {status.tip_error / UM:.3f} um'
    return status.text  # 'the manual move (...) um refused: <why>': the move, as asked


class Jog:
    """The graph side of jogging, one move or many: manual moves on manual_delta, each with
    an index of its own, the controller's answer to each (its status event of that index,
    source manual), and the latest measured tip pose."""

    def __init__(self, node):
        self.node = node
        # Indices unique enough among jog runs (the status repeats the last event, so an
        # index taken again would be answered at once): from the pid and the clock, then
        # one up per move.
        self._next_index = (os.getpid() * 1000 + int(time.time() * 1000)) % (2 ** 32)
        self._sent: set[int] = set()
        self._answers: dict[int, ControllerStatus] = {}
        self.tip_pose: PoseStamped | None = None
        self._publisher = node.create_publisher(TaskDelta, graph.MANUAL_DELTA.name,
                                                graph.qos(graph.MANUAL_DELTA))
        node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                 self._on_status, graph.qos(graph.CONTROLLER_STATUS))
        node.create_subscription(PoseStamped, graph.MEASURED_CP.name, self._on_tip_pose,
                                 graph.qos(graph.MEASURED_CP))

    def _on_status(self, status: ControllerStatus) -> None:
        if status.event_source == TaskDelta.SOURCE_MANUAL and \
                status.event != ControllerStatus.EVENT_NONE and \
                status.event_index in self._sent and status.event_index not in self._answers:
            self._answers[status.event_index] = status

    def _on_tip_pose(self, pose: PoseStamped) -> None:
        self.tip_pose = pose

    def connect(self, timeout_s: float) -> str | None:
        """Wait until the delta node listens on manual_delta (NoAnswer if it does not in
        `timeout_s`); the refusal line if it follows the planner, else None."""
        deadline = time.monotonic() + timeout_s
        while self._publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise NoAnswer('nobody listens on manual_delta (is eyerobot-delta running '
                               'with source:=manual?)')
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return self.refusal(timeout_s)

    def refusal(self, timeout_s: float) -> str | None:
        """The refusal line if the delta node takes its deltas from elsewhere, else None."""
        source = Ctl(self.node, timeout_s).delta_source()
        if source is None or source == graph.MANUAL_SOURCE:
            return None
        return (f'refused: the delta node takes its deltas from the {source} (source '
                f'{source}), not from jogs; switch it with: eyerobot-ctl manual on')

    def send(self, delta_base) -> int:
        """Publish the move `delta_base` [m, base]; returns its index."""
        index, self._next_index = self._next_index, (self._next_index + 1) % (2 ** 32)
        self._sent.add(index)
        message = TaskDelta(index=index, source=TaskDelta.SOURCE_MANUAL)
        message.header.stamp = self.node.get_clock().now().to_msg()
        message.header.frame_id = graph.BASE_FRAME
        message.delta.x, message.delta.y, message.delta.z = (float(v) for v in delta_base)
        self._publisher.publish(message)
        return index

    def answer(self, index: int) -> ControllerStatus | None:
        """The controller's answer to move `index`, once it has come (spin to get it)."""
        return self._answers.get(index)

    def wait(self, index: int, timeout_s: float) -> ControllerStatus | None:
        deadline = time.monotonic() + timeout_s
        while index not in self._answers and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.05)
        return self._answers.get(index)


def one_move(jog: Jog, delta, timeout_s: float) -> int:
    refusal = jog.connect(min(DISCOVERY_TIMEOUT_S, timeout_s))
    if refusal:
        print(refusal)
        return REFUSED
    status = jog.wait(jog.send(delta), timeout_s)
    if status is None:
        print(f'eyerobot-jog: no answer from the controller within {timeout_s} s',
              file=sys.stderr)
        return FAILED
    print(outcome_line(status, delta))
    return DONE if status.event == ControllerStatus.EVENT_REACHED else REFUSED


@dataclass
class Pending:
    index: int
    label: str       # '+y 10 um base'
    delta_base: np.ndarray
    deadline: float  # time.monotonic() [s]
    noted: bool = False  # the note on dropped keys was shown


class KeyboardJog:
    """The keyboard session: the frame, the step and the pending move; a line per event."""

    def __init__(self, jog: Jog, frame: str, step_um: int, timeout_s: float, out=None):
        self.jog, self.frame, self.step_um, self.timeout_s = jog, frame, step_um, timeout_s
        self.out = out or sys.stdout
        self.pending: Pending | None = None
        self.gone = False  # the terminal hung up
        self.quit = False  # a quit key came

    def say(self, *lines: str) -> None:
        try:
            for line in lines:
                print(line, file=self.out, flush=True)
        except OSError:  # EIO: the terminal hung up (SIGHUP is on its way)
            self.gone = True

    def say_mode(self) -> None:
        note = ''
        if self.frame == keyboard.NEEDLE and self.jog.tip_pose is None:
            note = ' (no measured_cp yet: needle moves are refused until a move in base)'
        self.say(f'frame {keyboard.FRAME_TEXT[self.frame]}, step {self.step_um} um{note}')

    def run(self, fd: int) -> int:
        """Read keys on the terminal `fd` until quit (a key, a signal, the terminal gone);
        returns the exit code."""
        with keyboard.KeyboardTerminal(fd) as terminal:
            self.say('ready: a move per key, each answered before the next',
                     *keyboard.KEY_HELP)
            self.say_mode()
            while not (self.quit or self.gone or terminal.stop_signal):
                rclpy.spin_once(self.jog.node, timeout_sec=POLL_S)
                self.check_pending()
                try:
                    keys = keyboard.read_keys(fd, 0.0)
                except EOFError:  # the terminal closed
                    break
                for key in keys:
                    self.press(key)
                    if self.quit:
                        break
        if terminal.stop_signal is not None:
            self.say(f'eyerobot-jog: stopped by {terminal.stop_signal}')
        return DONE

    def press(self, key: str) -> None:
        if key in keyboard.QUIT_KEYS:
            self.quit = True
        elif key in keyboard.MOVES:
            self.move(*keyboard.MOVES[key])
        elif key in keyboard.STEPS_UM:
            self.step_um = keyboard.STEPS_UM[key]
            self.say_mode()
        elif key == keyboard.FRAME_KEY:
            self.frame = keyboard.FRAMES[1 - keyboard.FRAMES.index(self.frame)]
            self.say_mode()
        elif key in keyboard.HELP_KEYS:
            self.say(*keyboard.KEY_HELP)
        else:
            self.say(f'key {key!r} does nothing (h: the keys)')

    def move(self, axis: int, sign: int) -> None:
        label = f'{"+" if sign > 0 else "-"}{AXES[axis]} {self.step_um} um {self.frame}'
        if self.pending is not None:
            if not self.pending.noted:
                self.pending.noted = True
                self.say(f'({self.pending.label} pending: move keys are ignored until it '
                         'is answered)')
            return
        delta = np.zeros(3)
        delta[axis] = sign * self.step_um * UM
        try:
            delta_base = base_delta(delta, self.frame, self.jog.tip_pose)
        except NoTipPose as error:
            self.say(f'{label}: refused: {error}')
            return
        self.pending = Pending(self.jog.send(delta_base), label, delta_base,
                               time.monotonic() + self.timeout_s)

    def check_pending(self) -> None:
        pending = self.pending
        if pending is None:
            return
        status = self.jog.answer(pending.index)
        if status is not None:
            self.pending = None
            self.say(f'{pending.label}: {outcome_line(status, pending.delta_base)}')
        elif time.monotonic() > pending.deadline:
            self.pending = None
            self.say(f'{pending.label}: no answer from the controller within '
                     f'{self.timeout_s:g} s')
            refusal = self.jog.refusal(min(DISCOVERY_TIMEOUT_S, self.timeout_s))
            if refusal:
                self.say(refusal)


def build_parser() -> argparse.ArgumentParser:
    keys = '\n'.join(keyboard.KEY_HELP)
    parser = argparse.ArgumentParser(
        prog='eyerobot-jog', formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Manual moves of the needle tip (the seed's ManualIncrementalControl):\n"
        'one move from --dx, --dy, --dz, or a move per key with --keyboard. The delta\n'
        'node must pass manual moves (eyerobot-launch --manual); the controller answers\n'
        'each: reached (and the tip error) or refused (and why).',
        epilog=f'keys (--keyboard):\n{keys}\n'
        'A move is pending until the controller answers; keys for moves pressed meanwhile\n'
        'are dropped (one note says so): nothing queues. The needle frame comes from the\n'
        "controller's latest measured_cp; before one has come, needle moves are refused.\n"
        '\nexit codes: 0 reached (one move) or quit (--keyboard: q, Esc, Ctrl-C, Ctrl-D,\n'
        'SIGTERM, SIGINT); 1 refused (one move), or the delta node follows the planner;\n'
        '2 bad arguments, no move, stdin not a terminal (--keyboard), no graph, no answer\n'
        '(one move).')
    for axis in AXES:
        parser.add_argument(f'--d{axis}', type=float, default=None, metavar='D',
                            help=f'one move along base {axis} [m, or um with --um] '
                            '(default 0)')
    parser.add_argument('--um', action='store_true',
                        help='--dx, --dy and --dz are in micrometres (default: metres)')
    parser.add_argument('--keyboard', action='store_true',
                        help='jog from this terminal, a move per key (the keys below; '
                        'default: the one move of --dx, --dy, --dz)')
    parser.add_argument('--step-um', type=int, choices=sorted(keyboard.STEPS_UM.values()),
                        default=None, help='--keyboard: the first step [um] (default '
                        f'{keyboard.DEFAULT_STEP_UM}; keys 1-4 change it)')
    parser.add_argument('--frame', choices=keyboard.FRAMES, default=None,
                        help=f'--keyboard: the first frame (default {keyboard.BASE}; key '
                        f'{keyboard.FRAME_KEY} toggles)')
    parser.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S, metavar='S',
                        help='wait at most this long for the graph and for the answer to '
                        f'each move [s] (default {DEFAULT_TIMEOUT_S:g})')
    return parser


def parse_args(argv):
    parser = build_parser()
    args = parser.parse_args(argv)
    given = [v for v in (args.dx, args.dy, args.dz) if v is not None]
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        parser.error('--timeout must be > 0')
    if args.keyboard:
        if given:
            parser.error('--keyboard takes its moves from the keys: no --dx, --dy or --dz')
        args.frame = args.frame or keyboard.BASE
        args.step_um = args.step_um or keyboard.DEFAULT_STEP_UM
        return args
    if args.frame is not None or args.step_um is not None:
        parser.error('--frame and --step-um are for --keyboard')
    delta = [v or 0.0 for v in (args.dx, args.dy, args.dz)]
    if not all(math.isfinite(v) for v in delta):
        parser.error('--dx, --dy and --dz must be finite numbers')
    if not any(delta):
        parser.error('no move: give --dx, --dy or --dz (not all 0), or --keyboard')
    args.delta = [v * UM for v in delta] if args.um else delta
    return args


def _stdin_fd() -> int | None:
    try:
        fd = sys.stdin.fileno()
    except (AttributeError, ValueError, OSError):  # no stdin, or not a file
        return None
    return fd if os.isatty(fd) else None


@quiet_on_closed_pipe
def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    fd = _stdin_fd() if args.keyboard else None
    if args.keyboard and fd is None:
        print('eyerobot-jog: --keyboard needs a terminal on stdin (stdin is not a tty)',
              file=sys.stderr)
        return FAILED
    # The keyboard mode takes SIGINT and SIGTERM itself (it puts the terminal back).
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO if args.keyboard else None)
    node = rclpy.create_node('jog')
    jog = Jog(node)
    try:
        if not args.keyboard:
            return one_move(jog, args.delta, args.timeout)
        print('eyerobot-jog --keyboard: looking for the graph (keys typed now are dropped)',
              flush=True)
        refusal = jog.connect(min(DISCOVERY_TIMEOUT_S, args.timeout))
        if refusal:
            print(refusal)
            return REFUSED
        return KeyboardJog(jog, args.frame, args.step_um, args.timeout).run(fd)
    except NoAnswer as error:
        print(f'eyerobot-jog: {error}', file=sys.stderr)
        return FAILED
    except (KeyboardInterrupt, ExternalShutdownException):
        return DONE if args.keyboard else FAILED
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
