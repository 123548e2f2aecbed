"""What the fuzz of every surface shares: one test module per surface (tests/test_fuzz_*.py:
graph, params_file, ctl, foxglove, panel, bag_play), their helpers and fixtures here.

The rule for bad input: a clear one-line error (or a refusal the protocol's way), exit
code 2 for a command line's bad use, no traceback, the node still up and answering, and
nothing moves (the measured actuators of the graph stay where they were). The generators
are seeded, so a run repeats; hand-picked nasty cases come with them. The counts of what
was tried are printed (pytest -s) for docs/guides/reliability.md.

`fuzz_graph` is the graph, started once for each module that asks for it (an ideal
lockstep graph: sim, planner, delta, controller; every module but the params file's);
`views` adds the Foxglove bridge and the web panel to it (both, for the bridge's module and
the panel's: the bridge's test reads the panel's parameters too). A module takes them by
name, `from fuzzing import fuzz_graph as fuzz_graph` (pytest finds a fixture among a
module's names; the alias says the import is meant).
"""

import json
import math
import os
import random
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from graph_testing import WATCH_DEPTH, node_commands, running_graph, script, with_token
from ros_testing import (
    PEERS_DIR,
    STARTUP_TIMEOUT_S,
    ChildProcess,
    free_port,
    run_aborting_on_overrun,
    spin_until,
)
from sensor_msgs.msg import JointState

from eyerobot_common.graph import MEASURED_JS, qos
from eyerobot_kinematics import ACTUATOR_NAMES
from eyerobot_msgs.msg import TaskDelta
from eyerobot_planner.shapes import load_shape

BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e3, -5.0]
GRAPH_NODES = ('sim', 'planner', 'delta', 'controller')  # the graph's, running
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
    """(node, graph): the test's node and the running graph (graph_testing.Graph)."""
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


def bad_joint_state(rng: random.Random) -> JointState:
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


def bad_delta(rng: random.Random) -> TaskDelta:
    message = TaskDelta(index=rng.choice([0, 1, 2, 5, 17, 2 ** 32 - 1]),
                        source=rng.choice([0, 1, 7, 255]), last=rng.random() < 0.1)
    message.delta.x, message.delta.y, message.delta.z = (
        rng.choice(BAD_NUMBERS + [rng.uniform(-1e-3, 1e-3)]) for _ in range(3))
    return message


def shape_loads(shape: str) -> bool:
    """Whether the planner can use `shape` (a name or a file)."""
    try:
        load_shape(shape)
    except ValueError:
        return False
    return True
