"""The command-line tools (eyerobot-bag, eyerobot-shapes, eyerobot-render, eyerobot-urdf,
eyerobot-ctl, eyerobot-jog, eyerobot-launch, eyerobot-demo), run as installed: their --help texts
are whole and give every option's default, and a closed pipe ends them quietly.

A --help text is whole when it starts with the usage, says what the command does in
sentences, and every option has a help; an option that takes a value says its default
as eyerobot-ctl does, "(default 10 s)" or "(default: the packaged scene.yaml)", or that
it is "(required)". A command whose reader has gone (`... | head -1`) prints no
traceback and exits 141, 128 + SIGPIPE, the status the shell reports for `seq` or
`cat` in the same place. The nodes take ROS arguments: their --help prints the usage
with every parameter of their table and starts nothing; a misspelt `-p` is refused.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
SCRIPTS = ['eyerobot-bag', 'eyerobot-shapes', 'eyerobot-render', 'eyerobot-urdf', 'eyerobot-ctl',
           'eyerobot-jog', 'eyerobot-launch', 'eyerobot-demo']
CLOSED_PIPE_EXIT = 141  # 128 + SIGPIPE (13)
DEFAULT = re.compile(r'\(default[ :]|\(required\)')


def _env() -> dict[str, str]:
    """This test file's environment (its ROS domain: conftest.py), at a fixed width:
    argparse wraps at the terminal's, and the texts must be the same everywhere."""
    return {**os.environ, 'COLUMNS': '100'}


def _script(name: str) -> str:
    path = BIN / name
    if not path.exists():
        pytest.skip(f'{path} is not installed (make setup)')
    return str(path)


def _run(argv, timeout=120):
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=_env())


def closed_stdout_run(argv, timeout=120):
    """Run with stdout a pipe whose reader has already gone: the first write fails (EPIPE)
    whenever it comes, as in `argv | head -1` once head has read its line."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run(argv, stdout=write, stderr=subprocess.PIPE, text=True,
                              timeout=timeout, env=_env())
    finally:
        os.close(write)


def _sections(text: str) -> dict[str, list[str]]:
    """argparse's sections ('positional arguments', 'options'), each its lines up to the
    blank line that ends it."""
    sections, current = {}, None
    for line in text.splitlines():
        if re.fullmatch(r'[A-Za-z][\w ]*:', line):
            current = sections.setdefault(line[:-1], [])
        elif not line.strip():
            current = None
        elif current is not None:
            current.append(line)
    return sections


def _entries(lines: list[str]) -> list[tuple[str, str]]:
    """(invocation, help) of each entry of a section, the help's lines joined."""
    entries = []
    for line in lines:
        match = re.fullmatch(r'  (\S.*?)(?: {2,}(\S.*))?', line)
        if match:
            entries.append([match[1], match[2] or ''])
        elif entries:
            entries[-1][1] = f'{entries[-1][1]} {line.strip()}'.strip()
    return [tuple(entry) for entry in entries]


def _commands(lines: list[str]) -> list[str]:
    """The subcommands a COMMAND positional lists (indented by four)."""
    return [m[1] for line in lines if (m := re.fullmatch(r'    ([a-z][\w-]*)(?: {2,}.*)?', line))]


def _description(text: str) -> str:
    """What follows the usage, up to the first section."""
    paragraphs = text.split('\n\n')
    assert paragraphs[0].startswith('usage: ')
    return '' if paragraphs[1].startswith(('positional arguments:', 'options:')) else \
        ' '.join(paragraphs[1].split())


def _help_texts():
    """(argv, text) of every --help: each script's and each of its subcommands'."""
    for name in SCRIPTS:
        pending = [[_script(name)]]
        while pending:
            argv = pending.pop(0)
            result = _run([*argv, '--help'])
            assert result.returncode == 0, result.stderr
            assert result.stderr == '', f'{argv}: {result.stderr}'  # no banner, no warning
            yield argv, result.stdout
            positional = _sections(result.stdout).get('positional arguments', [])
            pending += [[*argv, command] for command in _commands(positional)]


@pytest.fixture(scope='module')
def help_texts():
    return list(_help_texts())


def test_every_script_and_subcommand_has_a_help(help_texts):
    names = {' '.join([Path(argv[0]).name, *argv[1:]]) for argv, _ in help_texts}
    assert {'eyerobot-bag', 'eyerobot-bag info', 'eyerobot-bag export', 'eyerobot-bag plot',
            'eyerobot-bag diff', 'eyerobot-bag report', 'eyerobot-shapes',
            'eyerobot-shapes list', 'eyerobot-shapes write', 'eyerobot-shapes draw',
            'eyerobot-render', 'eyerobot-urdf'} <= names


def test_every_help_says_what_the_command_does_in_sentences(help_texts):
    for argv, text in help_texts:
        prog = ' '.join([Path(argv[0]).name, *argv[1:]])
        assert text.startswith(f'usage: {prog} '), text
        description = _description(text)
        assert len(description) > 20 and description.endswith('.'), (prog, description)


def test_every_option_with_a_value_says_its_default(help_texts):
    checked = 0
    for argv, text in help_texts:
        sections = _sections(text)
        for section in ('options', 'positional arguments'):
            for invocation, help_ in _entries(sections.get(section, [])):
                assert help_, f'{argv}: {invocation} has no help'
                takes_value = section == 'options' and any(
                    ' ' in part for part in invocation.split(', '))
                if takes_value:
                    checked += 1
                    assert DEFAULT.search(help_), f'{argv}: {invocation}: {help_!r}'
    assert checked >= 15  # bag 5, shapes 8, render 6, urdf 2 (then some)


def test_the_help_parser_finds_what_it_should():
    text = ('usage: x [-h] [--step M] COMMAND\n\nDoes x.\n\npositional arguments:\n'
            '  COMMAND\n    list      the list\n    draw      a long help that goes\n'
            '              on here\n\noptions:\n  -h, --help  show this help\n'
            '  -o FILE.png, --output FILE.png\n              the PNG (required)\n'
            '  --step M    the step (default 5e-05 m)\n\n    x list   # an example\n')
    sections = _sections(text)
    assert _commands(sections['positional arguments']) == ['list', 'draw']
    assert _entries(sections['options']) == [
        ('-h, --help', 'show this help'), ('-o FILE.png, --output FILE.png', 'the PNG (required)'),
        ('--step M', 'the step (default 5e-05 m)')]
    assert _description(text) == 'Does x.'


@pytest.mark.parametrize('argv', [['eyerobot-shapes', 'list'], ['eyerobot-urdf']])
def test_a_closed_pipe_ends_a_command_quietly(argv):
    result = closed_stdout_run([_script(argv[0]), *argv[1:]])
    assert (result.returncode, result.stderr) == (CLOSED_PIPE_EXIT, '')


@pytest.mark.parametrize('argv', [
    ['eyerobot-bag'], ['eyerobot-bag', 'export'], ['eyerobot-shapes'], ['eyerobot-shapes', 'draw'],
    ['eyerobot-render'], ['eyerobot-urdf']])
def test_help_into_a_closed_pipe_is_quiet(argv):
    # argparse drops a failed write of its help and exits 0 as it would have.
    result = closed_stdout_run([_script(argv[0]), *argv[1:], '--help'])
    assert (result.returncode, result.stderr) == (0, '')


def test_commands_that_write_files_still_write_them_when_stdout_is_gone(tmp_path):
    png, shape = tmp_path / 'scene.png', tmp_path / 'heart.txt'
    for argv in ([_script('eyerobot-render'), '-o', str(png), '--width', '40', '--height', '30'],
                 [_script('eyerobot-shapes'), 'write', 'heart', str(shape)]):
        result = closed_stdout_run(argv)
        assert (result.returncode, result.stderr) == (CLOSED_PIPE_EXIT, '')
    assert png.read_bytes()[:4] == b'\x89PNG' and shape.read_text().startswith('0 0 1 0\n')


def test_head_reads_one_line_and_nothing_complains(tmp_path):
    # The real pipeline: which of head's exit and our write comes first is up to the
    # scheduler, so either status may come; never a traceback.
    result = subprocess.run(f'{_script("eyerobot-urdf")} | head -1; echo "${{PIPESTATUS[0]}}"',
                            shell=True, executable='/bin/bash', capture_output=True, text=True,
                            timeout=120, env=_env())
    first, status = result.stdout.splitlines()
    assert first.startswith('<?xml') and status in ('0', str(CLOSED_PIPE_EXIT))
    assert result.stderr == ''


NODES = {'eyerobot-sim': 'eyerobot_sim.sim_node', 'eyerobot-planner':
         'eyerobot_planner.planner_node', 'eyerobot-controller':
         'eyerobot_control.controller_node', 'eyerobot-delta': 'eyerobot_control.delta_node',
         'eyerobot-viz': 'eyerobot_viz.viz_node', 'eyerobot-record':
         'eyerobot_recording.recorder', 'eyerobot-panel': 'eyerobot_panel.panel_node',
         'eyerobot-foxglove': 'eyerobot_foxglove.bridge_node'}


@pytest.mark.parametrize('script', sorted(NODES))
def test_a_nodes_help_lists_its_parameters_and_starts_nothing(script, tmp_path):
    """(eyerobot-foxglove --help started a bridge and never returned; eyerobot-record
    --help wrote runs/<date>/.)"""
    import importlib
    table = importlib.import_module(NODES[script]).PARAMETERS
    result = subprocess.run([_script(script), '--help'], capture_output=True, text=True,
                            timeout=60, env=_env(), cwd=tmp_path)
    assert result.returncode == 0 and result.stderr == '', result
    assert result.stdout.startswith(f'usage: {script} [--ros-args ')
    for param in table:
        assert re.search(rf'^  {re.escape(param.name)} +default ', result.stdout,
                         re.MULTILINE), param.name
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_a_misspelt_parameter_is_refused_with_the_closest_name(tmp_path):
    result = subprocess.run([_script('eyerobot-sim'), '--ros-args', '-p', 'fidelty:=ideal'],
                            capture_output=True, text=True, timeout=60, env=_env(),
                            cwd=tmp_path)
    assert result.returncode == 2 and result.stderr.splitlines() == [
        "eyerobot-sim: no parameter 'fidelty'; did you mean 'fidelity'? (--help lists them)"]
    result = subprocess.run([_script('eyerobot-planner'), '--ros-args', '--params-file',
                             str(tmp_path / 'none.yaml')], capture_output=True, text=True,
                            timeout=60, env=_env())
    assert result.returncode == 2 and result.stderr.splitlines() == [
        f'eyerobot-planner: --params-file {tmp_path / "none.yaml"}: no such file']
