"""eyerobot-launch as an operator uses it: one command starts the graph with the params
file; Ctrl-C (to the process group, as a terminal sends it) stops every node and closes
the bag; a node that dies stops the rest, and the launcher says which."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from graph_testing import script
from rcl_interfaces.srv import GetParameters
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, spin_until

from eyerobot_common import graph
from eyerobot_msgs.msg import ControllerStatus

pytestmark = pytest.mark.ros



_LAUNCHED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _no_graph_left_behind():
    """A test that fails half-way leaves no launcher nor node running (they would load
    the machine for the tests after it): each launcher's process group is killed."""
    yield
    while _LAUNCHED:
        launcher = _LAUNCHED.pop()
        try:
            os.killpg(launcher.pid, signal.SIGKILL)  # the launcher and its nodes
        except ProcessLookupError:
            pass
        launcher.wait()


def _launch(*options, sigint_ignored=False):
    # sigint_ignored: as a shell's background job starts it (SIGINT ignored, inherited).
    launcher = subprocess.Popen([sys.executable, script('eyerobot-launch'), *options],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                preexec_fn=(lambda: signal.signal(signal.SIGINT,
                                                                  signal.SIG_IGN))
                                if sigint_ignored else None)
    _LAUNCHED.append(launcher)
    return launcher


class _Output:
    """The launcher's output, read as it comes (a thread), so that a test can wait for a
    line and still have the whole output when the launcher ends."""

    def __init__(self, launcher: subprocess.Popen):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=lambda: self.lines.extend(launcher.stdout),
                                        daemon=True)
        self._thread.start()
        self.launcher = launcher

    def wait_for(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not any(text in line for line in self.lines):
            assert time.monotonic() < deadline and self.launcher.poll() is None, \
                f'no {text!r} from the launcher within {timeout_s} s:\n{self.text()}'
            time.sleep(0.05)

    def text(self) -> str:
        return ''.join(self.lines)[-3000:]

    def end(self, timeout_s: float) -> str:
        self.launcher.wait(timeout_s)
        self._thread.join(timeout=5.0)
        return ''.join(self.lines)


def _children_of(pid: int) -> list[int]:
    found = []
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as file:
                    if int(file.read().rsplit(')', 1)[1].split()[1]) == pid:
                        found.append(int(entry))
            except OSError:
                continue
    return found


def _wait_up(node):
    statuses = []
    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, statuses.append,
                             graph.qos(graph.CONTROLLER_STATUS))
    spin_until(node, lambda: statuses, STARTUP_TIMEOUT_S, 'the controller status')


def test_launch_with_the_params_file_then_ctrl_c_stops_everything(tmp_path):
    out = tmp_path / 'run'
    launcher = _launch('--set', 'delta.source=manual', '--set', 'sim.fidelity=ideal',
                       '--record', '--out', str(out))
    rclpy.init()
    node = rclpy.create_node('launch_test')
    try:
        _wait_up(node)
        client = node.create_client(GetParameters, f'{graph.NAMESPACE}/delta/get_parameters')
        spin_until(node, client.service_is_ready, STARTUP_TIMEOUT_S, 'the delta node')
        future = client.call_async(GetParameters.Request(names=['source', 'executor']))
        rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
        values = [v.string_value for v in future.result().values]
        assert values == ['manual', 'events']  # the --set change and the file's /** value
        children = _children_of(launcher.pid)
        assert len(children) == 6  # sim, planner, delta, controller, viz, recorder
    finally:
        node.destroy_node()
        rclpy.shutdown()
    os.killpg(launcher.pid, signal.SIGINT)  # Ctrl-C in a terminal
    output, _ = launcher.communicate(timeout=EXIT_TIMEOUT_S)
    assert launcher.returncode == 0, output[-3000:]
    assert '[launch] stopped' in output and 'Traceback' not in output, output[-3000:]
    assert all(not os.path.exists(f'/proc/{pid}') or
               open(f'/proc/{pid}/stat').read().split()[2] == 'Z' for pid in children)
    assert (out / 'bag' / 'metadata.yaml').is_file()  # the recorder closed the bag
    assert (out / 'params.yaml').is_file() and (out / 'logs' / 'sim.log').is_file()
    assert '[controller' in output  # each node's lines, prefixed with its name


@pytest.mark.parametrize('delay_s', [1.0, 3.0])
def test_ctrl_c_while_the_nodes_start_is_a_clean_stop(tmp_path, delay_s):
    """Ctrl-C while the nodes are still being built (rclpy raises "context is invalid"
    there): every process stops without a traceback, also started as a background job.
    The delay counts from the launcher's line that the nodes are started (their
    processes are, each still importing rclpy and building its node): before it, on a
    loaded machine, Python may not have started the launcher's own code, and a
    background job's SIGINT is then ignored, as the shell means it to be."""
    launcher = _launch('--set', 'sim.fidelity=ideal', '--record', '--out',
                       str(tmp_path / 'run'), sigint_ignored=True)
    lines = _Output(launcher)
    lines.wait_for('[launch] ', STARTUP_TIMEOUT_S)
    children = _children_of(launcher.pid)
    time.sleep(delay_s)
    os.killpg(launcher.pid, signal.SIGINT)
    output = lines.end(EXIT_TIMEOUT_S)
    assert launcher.returncode == 0, output[-3000:]
    assert all(not os.path.exists(f'/proc/{pid}') for pid in children), output[-3000:]
    assert 'Traceback' not in output and '[launch] stopped' in output, output[-3000:]


def test_a_node_that_dies_stops_the_others_and_is_named(tmp_path):
    launcher = _launch('--set', 'sim.fidelity=ideal', '--out', str(tmp_path / 'run'))
    rclpy.init()
    node = rclpy.create_node('launch_death_test')
    try:
        _wait_up(node)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    children = _children_of(launcher.pid)
    sim = [pid for pid in children
           if 'eyerobot-sim' in open(f'/proc/{pid}/cmdline').read()]
    assert len(sim) == 1
    os.kill(sim[0], signal.SIGKILL)
    output, _ = launcher.communicate(timeout=EXIT_TIMEOUT_S)
    assert launcher.returncode == 1, output[-3000:]
    assert 'sim killed by SIGKILL; stopping the others' in output, output[-3000:]
    # The launcher waited for each before it exited; whatever is left must go, soon.
    deadline = time.monotonic() + EXIT_TIMEOUT_S
    while left := [pid for pid in children if os.path.exists(f'/proc/{pid}')]:
        assert time.monotonic() < deadline, f'{left} still there {EXIT_TIMEOUT_S} s after ' \
            f'the launcher ended:\n{output[-3000:]}'
        time.sleep(0.05)


def test_a_bad_change_starts_nothing(tmp_path):
    out = tmp_path / 'run'
    result = subprocess.run([sys.executable, script('eyerobot-launch'), '--set',
                             'sim.fidelity=perfect', '--out', str(out)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]  # no banner
    assert lines == ["eyerobot-launch: --set: /eyerobot/sim: parameter fidelity:='perfect' "
                     "refused: not one of the choices; expected a string: 'ideal', 'dynamic', "
                     "'realistic'"], result.stderr
    assert not out.exists()


def test_the_controllers_old_law_name_starts_nothing_and_says_the_new_one(tmp_path):
    out = tmp_path / 'run'
    result = subprocess.run([sys.executable, script('eyerobot-launch'), '--set',
                             'controller.mode=jacobian', '--out', str(out)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert lines == ["eyerobot-launch: --set 'controller.mode=jacobian': controller parameter "
                     "'mode' is now 'law' (the control law): --set controller.law=jacobian"], \
        lines
    assert not out.exists()


@pytest.mark.parametrize('tool', ['eyerobot-launch', 'eyerobot-demo'])
@pytest.mark.parametrize('case', ['missing shape', 'bad shape', 'out unwritable',
                                  'out is a file', 'panel beyond loopback, no token',
                                  'a guessable token', 'shape too large', 'bogus fault',
                                  'no such actuator'])
def test_what_cannot_work_is_refused_before_any_node_starts(tmp_path, tool, case):
    bad = tmp_path / 'bad.txt'
    bad.write_text('0 0\n1 nan\n')
    a_file = tmp_path / 'a_file'
    a_file.write_text('keep me\n')
    out = tmp_path / 'run'

    def shape(path):
        return ['--set', f'planner.shape={path}'] if tool == 'eyerobot-launch' else \
            ['--shape', str(path)]

    options, words = {
        'missing shape': (shape(tmp_path / 'nope.txt'),
                          'nope.txt: cannot read the shape file: No such file'),
        'bad shape': (shape(bad), 'bad.txt:2: NaN or inf'),
        'out unwritable': (['--out', '/proc/eyerobot-x'], '--out /proc/eyerobot-x: cannot '
                           'make it'),
        'out is a file': (['--out', str(a_file)], 'exists and is not a directory'),
        'panel beyond loopback, no token': (
            ['--panel', '--set', 'panel.host=0.0.0.0'], 'the panel (panel.host) on 0.0.0.0: '
            'an address other than loopback needs a token'),
        'a guessable token': (['--panel'], 'EYEROBOT_TOKEN: 3 characters'),
        # each found only when a node died (exit 1, an output folder with an empty report)
        'shape too large': (['--set', 'planner.scale_m=0.012'], 'the planner: 1867 '
                            'sample(s) refused, nothing planned: sample 0 at'),
        'bogus fault': (['--set', 'sim.faults=bogus'], "sim.faults: fault 'bogus' not "
                        'understood'),
        'no such actuator': (['--set', 'sim.faults="stall L9 at 1"'], "sim.faults: fault "
                             "'stall L9 at 1': stall needs an actuator"),
    }[case]
    token = {'panel beyond loopback, no token': '', 'a guessable token': 'abc'}.get(case)
    env = os.environ if token is None else {**os.environ, 'EYEROBOT_TOKEN': token}
    if '--out' not in options:
        options += ['--out', str(out)]
    result = subprocess.run([sys.executable, script(tool), *options], capture_output=True,
                            text=True, timeout=60, cwd=tmp_path, env=env)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f'{tool}: ') and words in lines[0], lines
    assert not out.exists() and a_file.read_text() == 'keep me\n'


@pytest.mark.parametrize('tool', ['eyerobot-launch', 'eyerobot-demo'])
@pytest.mark.parametrize('view, node', [('panel', 'panel'), ('foxglove', 'foxglove_bridge')])
def test_a_views_port_in_use_is_refused_before_any_node_starts(tmp_path, tool, view, node):
    out = tmp_path / 'run'
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run([sys.executable, script(tool), f'--{view}', str(port),
                                 '--out', str(out)], capture_output=True, text=True,
                                timeout=60, cwd=tmp_path)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f'{tool}: {node}.port {port}: cannot listen on 127.0.0.1:'
                               f'{port}: Address already in use'), lines
    assert not out.exists()


def test_a_bridge_on_a_port_in_use_says_so_in_one_line():
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run([sys.executable, script('eyerobot-foxglove'), '--ros-args',
                                 '-p', f'port:={port}'], capture_output=True, text=True,
                                timeout=60)
    assert result.returncode == 2 and result.stderr.splitlines() == [
        f'eyerobot-foxglove: cannot serve on 127.0.0.1:{port}: Failed to bind port: Address '
        'already in use (os error 98)'], result.stderr


def test_ctrl_c_while_the_launcher_starts_the_nodes_leaves_none_running(tmp_path,
                                                                       monkeypatch):
    # The interrupt comes as the third node is being started: the two before stop.
    from eyerobot_bringup import launch

    started, real_popen = [], subprocess.Popen

    def popen(*args, **kwargs):
        if len(started) == 2:
            raise KeyboardInterrupt
        started.append(real_popen(*args, **kwargs))
        return started[-1]

    monkeypatch.setattr(launch.subprocess, 'Popen', popen)
    params = launch.write_params(launch.load_params(launch.default_params_file()),
                                 tmp_path / 'params.yaml')
    with pytest.raises(KeyboardInterrupt):
        launch.Launcher(['sim', 'planner', 'delta', 'controller'], params, tmp_path / 'logs')
    assert len(started) == 2 and all(proc.poll() is not None for proc in started)
