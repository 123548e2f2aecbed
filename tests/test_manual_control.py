"""Manual control as the docs give it: `eyerobot-launch --manual`, `eyerobot-ctl enter`,
then `eyerobot-jog --um --dx 20` and `eyerobot-jog --keyboard` in a terminal (a
pseudo-terminal here); the true tip (the simulator's ground truth) moves by what was asked.
The keyboard mode puts the terminal back however it ends, takes no key while a move is
pending, refuses a stdin that is not a terminal and exits 2 without a graph.

One launcher serves the module, on the realistic simulator (the default)."""

import math
import os
import re
import select
import signal
import subprocess
import sys
import termios
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from graph_testing import LAUNCH_ON_A_LOADED_MACHINE, script
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, spin_until

from eyerobot_common import graph
from eyerobot_common.domains import claim_domain_id
from eyerobot_common.messages import stamp_seconds
from eyerobot_control import jog, keyboard
from eyerobot_kinematics import rotation_from_quaternion
from eyerobot_msgs.msg import ControllerStatus, TaskDelta

UM = 1e-6
ENTRY_TIMEOUT_S = 90.0
ANSWER_TIMEOUT_S = 30.0
WATCH_DEPTH = 100
# How far the true tip may end from where it was asked to go, per axis [um]: each rest
# pose is the measured tip within reach_tolerance_m (1 um) of its set-point, and the
# set-points differ by exactly the moves (a manual move starts from the set-point); the
# realistic needle's bending and sensors add to the true tip at rest less than 0.01 um
# (measured with this graph: 10, 20 and 50 um jogs moved the true tip within 0.005 um
# of the move).
TOLERANCE_UM = 2.0


def run(name: str, *args, stdin=subprocess.DEVNULL):
    result = subprocess.run([sys.executable, script(name), *args], capture_output=True,
                            text=True, timeout=120, stdin=stdin)
    return result.returncode, result.stdout.strip(), result.stderr.strip()


class Watch:
    """The controller's status, the true tip and the measured tip pose, as they come."""

    def __init__(self, node):
        self.node = node
        self.status: list[ControllerStatus] = []
        self.tips: list[PoseStamped] = []
        self.measured_cp: list[PoseStamped] = []
        node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                 self.status.append,
                                 graph.qos(graph.CONTROLLER_STATUS, WATCH_DEPTH))
        node.create_subscription(PoseStamped, graph.SIM_TIP_POSE.name, self.tips.append,
                                 graph.qos(graph.SIM_TIP_POSE, WATCH_DEPTH))
        node.create_subscription(PoseStamped, graph.MEASURED_CP.name, self.measured_cp.append,
                                 graph.qos(graph.MEASURED_CP, WATCH_DEPTH))
        self._reached: list[int] = []  # the manual moves reached, in order (indices)
        self._new: list[ControllerStatus] = []  # those since the last rest_tip()

    def spin(self, seconds: float = 0.02) -> None:
        rclpy.spin_once(self.node, timeout_sec=seconds)

    def _reached_after(self, count: int):
        """The status reporting the `count`-th manual move reached since rest_tip() began
        (the status repeats its last event: each index counts once), or None."""
        for status in self.status:
            if status.event == ControllerStatus.EVENT_REACHED and \
                    status.event_source == TaskDelta.SOURCE_MANUAL and \
                    status.event_index not in self._reached:
                self._reached.append(status.event_index)
                self._new.append(status)
        return self._new[count - 1] if len(self._new) >= count else None

    def rest_tip(self, moves: int, after=None) -> np.ndarray:
        """The true tip at rest once `moves` more manual moves were reached (or, with
        none, after the status `after`): a pose stamped no earlier than that status, and
        repeated (with nothing to do, sim time stands still and the simulator's keep-alive
        repeats the last pose)."""
        self._new = []
        spin_until(self.node, lambda: after is not None or self._reached_after(moves),
                   20.0, f'{moves} manual moves reached')
        since = stamp_seconds((after or self._reached_after(moves)).header.stamp)

        def at_rest() -> bool:
            if len(self.tips) < 2:
                return False
            last, previous = (stamp_seconds(t.header.stamp) for t in self.tips[-1:-3:-1])
            return last == previous >= since
        spin_until(self.node, at_rest, STARTUP_TIMEOUT_S, 'the tip at rest')
        p = self.tips[-1].pose.position
        return np.array([p.x, p.y, p.z])


@pytest.fixture(scope='module')
def launched(tmp_path_factory):
    """`eyerobot-launch --manual`, as the docs start it, and a node watching the graph."""
    out = tmp_path_factory.mktemp('manual') / 'run'
    log = open(out.parent / 'launch.log', 'w+', encoding='utf-8')  # noqa: SIM115
    launcher = subprocess.Popen([sys.executable, script('eyerobot-launch'), '--manual',
                                 *LAUNCH_ON_A_LOADED_MACHINE,
                                 '--out', str(out)], stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node('manual_control_test')
    watch = Watch(node)
    try:
        # Ready when the controller has the measured state (its tip error is known).
        spin_until(node, lambda: watch.status and math.isfinite(watch.status[-1].tip_error)
                   or launcher.poll() is not None, STARTUP_TIMEOUT_S, 'the launched graph')
        assert launcher.poll() is None, 'the launcher stopped'
        yield watch
    finally:
        node.destroy_node()
        rclpy.shutdown()
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGINT)
        launcher.wait(timeout=EXIT_TIMEOUT_S)
        log.seek(0)
        assert 'Traceback' not in log.read()
        log.close()


class Terminal:
    """A pseudo-terminal with eyerobot-jog --keyboard on it, as a shell over ssh runs it."""

    def __init__(self, watch: Watch | None, *args, env=None):
        self.watch = watch
        self.master, self.slave = os.openpty()
        self.settings = termios.tcgetattr(self.slave)  # a terminal's defaults: canonical, echo
        self.output = ''
        self.proc = subprocess.Popen(
            [sys.executable, script('eyerobot-jog'), '--keyboard', *args], stdin=self.slave,
            stdout=self.slave, stderr=self.slave, start_new_session=True, env=env)

    def send(self, keys: bytes) -> None:
        os.write(self.master, keys)

    def expect(self, pattern: str, timeout_s: float = ANSWER_TIMEOUT_S) -> re.Match:
        """Read the screen until `pattern` (a regex) shows after what was matched before;
        the watching node spins meanwhile, so its queues keep up."""
        deadline = time.monotonic() + timeout_s
        while True:
            found = re.search(pattern, self.output)
            if found:
                self.output = self.output[found.end():]
                return found
            if time.monotonic() > deadline:
                raise AssertionError(f'no {pattern!r} on the screen within {timeout_s} s; '
                                     f'it shows:\n{self.output}')
            if self.watch is not None:
                self.watch.spin(0.01)
            ready, _, _ = select.select([self.master], [], [], 0.02)
            if ready:
                self.output += os.read(self.master, 4096).decode('utf-8', 'replace') \
                    .replace('\r', '')

    def exit_code(self, timeout_s: float = 20.0) -> int:
        end = time.monotonic() + timeout_s
        while self.proc.poll() is None and time.monotonic() < end:
            if self.watch is not None:
                self.watch.spin(0.05)
            else:
                time.sleep(0.05)
        assert self.proc.poll() is not None, f'still running after {timeout_s} s:\n' \
            f'{self.output}'
        return self.proc.returncode

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        os.close(self.master)
        os.close(self.slave)


def assert_moved(moved_m, asked_um, what: str) -> None:
    moved_um = np.asarray(moved_m) / UM
    print(f'{what}: asked {np.round(asked_um, 3).tolist()} um, the true tip moved '
          f'{np.round(moved_um, 3).tolist()} um')  # pytest -s shows it
    assert np.all(np.abs(moved_um - asked_um) <= TOLERANCE_UM), \
        f'{what}: the tip moved {np.round(moved_um, 3).tolist()} um, asked ' \
        f'{np.round(asked_um, 3).tolist()} um'


def test_the_readme_manual_control_moves_the_tip_as_asked(launched):
    watch = launched
    seen = len(watch.status)
    code, out, err = run('eyerobot-ctl', 'enter')  # it waits until the entry is over
    assert code == 0 and out.startswith('entering') and out.endswith(
        'inside the eye: entry done'), out + err
    # The watch's queue still holds the statuses from before the entry: until the latest
    # says what ctl said last (the controller repeats it ten times a second).
    spin_until(watch.node, lambda: len(watch.status) > seen and
               watch.status[-1].state == ControllerStatus.IDLE and
               watch.status[-1].text == 'inside the eye: entry done', ENTRY_TIMEOUT_S,
               'the status after the entry')
    last = watch.status[-1]
    assert (last.state, last.text) == (ControllerStatus.IDLE, 'inside the eye: entry done'), \
        last.text
    start = watch.rest_tip(0, after=last)

    code, out, err = run('eyerobot-jog', '--um', '--dx', '20')
    assert code == 0, out + err
    assert re.fullmatch(r'reached: moved \(\+20\.000, \+0\.000, \+0\.000\) um in base; '
                        r'tip error \d+\.\d{3} um', out), out
    after_jog = watch.rest_tip(1)
    assert_moved(after_jog - start, [20, 0, 0], 'eyerobot-jog --um --dx 20')

    terminal = Terminal(watch)
    try:
        terminal.expect(r'q, Esc, Ctrl-C: quit')  # the help line of the keys
        terminal.expect(r'frame base, step 10 um')
        assert termios.tcgetattr(terminal.slave)[3] & termios.ECHO == 0  # keys not echoed
        terminal.send(b'1')
        terminal.expect(r'step 1 um')
        terminal.send(b'3')
        terminal.expect(r'frame base, step 10 um')
        # Three presses at once: the first is a move, the others come while it is pending
        # and are dropped (nothing queues), with one note.
        terminal.send(b'iii')
        terminal.expect(r'pending: move keys are ignored until it is answered')
        terminal.expect(r'\+y 10 um base: reached: moved \(\+0\.000, \+10\.000, \+0\.000\) um '
                        r'in base; tip error \d+\.\d{3} um')
        terminal.send(b'i')
        terminal.expect(r'\+y 10 um base: reached: moved \(\+0\.000, \+10\.000, \+0\.000\)')
        after_keys = watch.rest_tip(2)
        assert_moved(after_keys - after_jog, [0, 20, 0], 'keys 3, iii (one move), i')
        assert 'reached' not in terminal.output  # no third move came out of the queue

        # The needle frame: +z is further along the needle, from the tip's orientation.
        terminal.send(b'f')
        terminal.expect(r'frame needle \(tip\), step 10 um')
        spin_until(watch.node, lambda: watch.measured_cp, STARTUP_TIMEOUT_S, 'a measured tip pose')
        o = watch.measured_cp[-1].pose.orientation
        along_needle = rotation_from_quaternion([o.x, o.y, o.z, o.w])[:, 2]
        terminal.send(b'o')
        terminal.expect(r'\+z 10 um needle: reached: moved \([-+]\d+\.\d{3}, [-+]\d+\.\d{3}, '
                        r'[-+]\d+\.\d{3}\) um in base; tip error \d+\.\d{3} um')
        assert_moved(watch.rest_tip(1) - after_keys, 10 * along_needle, 'keys f o')

        terminal.send(b'q')
        assert terminal.exit_code() == 0, terminal.output
        assert termios.tcgetattr(terminal.slave) == terminal.settings
    finally:
        terminal.close()


@pytest.mark.parametrize('how', ['Esc', 'Ctrl-C', 'SIGTERM'])
def test_the_keyboard_mode_puts_the_terminal_back_however_it_quits(launched, how):
    terminal = Terminal(launched)
    try:
        terminal.expect(r'frame base, step 10 um')
        assert termios.tcgetattr(terminal.slave) != terminal.settings  # in its own mode
        if how == 'Esc':
            terminal.send(b'\x1b[A')  # an arrow key starts with Esc too: it does not quit
            terminal.send(b'h')
            terminal.expect(r'q, Esc, Ctrl-C: quit')
            terminal.send(b'\x1b')
        elif how == 'Ctrl-C':
            terminal.send(b'\x03')
        else:
            terminal.proc.send_signal(signal.SIGTERM)
        assert terminal.exit_code() == 0, terminal.output
        assert termios.tcgetattr(terminal.slave) == terminal.settings
    finally:
        terminal.close()


def test_the_terminal_is_put_back_after_an_exception_and_after_a_signal():
    master, slave = os.openpty()
    try:
        settings = termios.tcgetattr(slave)
        handler = signal.getsignal(signal.SIGTERM)
        with pytest.raises(RuntimeError), keyboard.KeyboardTerminal(slave):
            assert termios.tcgetattr(slave) != settings
            raise RuntimeError('a bug in the session')
        assert termios.tcgetattr(slave) == settings
        for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
            with keyboard.KeyboardTerminal(slave) as terminal:
                os.kill(os.getpid(), signum)  # noted, for the session's loop to end on
                spin_until_noted = time.monotonic() + 5.0
                while terminal.stop_signal is None and time.monotonic() < spin_until_noted:
                    time.sleep(0.01)
                assert terminal.stop_signal == signal.Signals(signum).name
            assert termios.tcgetattr(slave) == settings
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        os.close(master)
        os.close(slave)


def test_the_keyboard_mode_without_a_graph_exits_2_and_leaves_the_terminal_alone():
    domain, lock = claim_domain_id()  # a domain of its own: no graph there
    terminal = None
    try:
        terminal = Terminal(None, '--timeout', '1',
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
        terminal.expect(r'eyerobot-jog: nobody listens on manual_delta')
        assert terminal.exit_code() == 2, terminal.output
        assert termios.tcgetattr(terminal.slave) == terminal.settings
    finally:
        lock.close()
        if terminal is not None:
            terminal.close()


def test_the_keyboard_mode_refuses_a_stdin_that_is_not_a_terminal():
    code, out, err = run('eyerobot-jog', '--keyboard')  # stdin /dev/null
    assert code == 2 and out == ''
    assert err == 'eyerobot-jog: --keyboard needs a terminal on stdin (stdin is not a tty)'
    read, write = os.pipe()
    os.close(write)
    try:
        assert run('eyerobot-jog', '--keyboard', stdin=read)[0] == 2
    finally:
        os.close(read)
    code, _, err = run('eyerobot-jog', '--keyboard', '--dx', '1')
    assert code == 2 and '--keyboard takes its moves from the keys' in err
    code, _, err = run('eyerobot-jog', '--um', '--dx', '5', '--frame', 'needle')
    assert code == 2 and '--frame and --step-um are for --keyboard' in err


def test_help_is_whole_and_every_option_says_its_default():
    parser = jog.build_parser()
    for action in parser._actions:
        if action.dest != 'help':
            assert 'default' in action.help, action.option_strings
    text = parser.format_help()
    for key in ('u / j', 'i / k', 'o / l', 'f', '1 2 3 4', 'q, Esc, Ctrl-C'):
        assert key in text, key
    assert 'exit codes' in text.lower()


def test_keys_are_split_and_escape_sequences_are_not_keys():
    assert keyboard.split_keys(b'ui\x1b') == ['u', 'i', keyboard.ESC]
    assert keyboard.split_keys(b'\x1b[A\x1bOBi\x1b[1;5C') == ['i']  # arrows, Ctrl-arrow
    assert keyboard.split_keys(b'\x1bx\x03') == [keyboard.CTRL_C]  # Alt-x: not Esc, then x


def test_a_needle_frame_move_needs_the_tip_orientation():
    with pytest.raises(jog.NoTipPose, match='no measured_cp'):
        jog.base_delta([0, 0, 1e-5], 'needle', None)
    np.testing.assert_array_equal(jog.base_delta([1e-5, 0, 0], 'base', None), [1e-5, 0, 0])
    pose = PoseStamped()
    pose.header.frame_id = graph.BASE_FRAME
    # The home pose's tip frame: z along the needle, which points along base -x.
    pose.pose.orientation.x, pose.pose.orientation.y = -0.5, -0.5
    pose.pose.orientation.z, pose.pose.orientation.w = 0.5, 0.5
    np.testing.assert_allclose(jog.base_delta([0, 0, 1e-5], 'needle', pose), [-1e-5, 0, 0],
                               atol=1e-18)
