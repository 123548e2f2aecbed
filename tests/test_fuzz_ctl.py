"""Fuzz: the control CLI, `eyerobot-ctl`, against the running graph.

Bad arguments, parameter values, names and shapes: argparse's refusal or ctl's own, in one
line, exit 1 (the graph's reason) or 2 (not a value, bad use); the parameters as they were,
the robot still (the rule for bad input: tests/fuzzing.py).
"""

import random
from collections import Counter
from pathlib import Path

import pytest
from fuzzing import GRAPH_NODES, Stillness, nasty_text, one_line, run_batch
from fuzzing import fuzz_graph as fuzz_graph

from eyerobot_bringup import launch
from eyerobot_common import graph as topics
from eyerobot_common.parameters import ros_value
from eyerobot_control import ctl
from eyerobot_planner.shapes import load_shape

pytestmark = pytest.mark.ros

CTL_ARGUMENTS, CTL_COMMANDS = 300, 150  # seeded cases, besides the hand-picked ones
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
        node = rng.choice(GRAPH_NODES)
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
        node = rng.choice(GRAPH_NODES)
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


