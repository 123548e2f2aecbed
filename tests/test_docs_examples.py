"""Every command line the docs show runs here and does what the docs say it does.

The docs' code blocks (README.md, docs/, bench/README.md) are read for command lines
(`.venv/bin/...`, `make ...`, `export ...`; a line after `$ ` is one too, and the lines
after it up to the next command are the output it shows). Each one must be in EXAMPLES,
which says how it is tried: run to its end with the exit code and output shown, served
until it says it is up and then stopped with Ctrl-C, run in order as one operator's
session, or run by another test, named, whose source holds the command's words. A
command shown that EXAMPLES does not know fails the first test, and so does an entry
of EXAMPLES that no page shows: the docs and the tries cannot drift apart.

Each command runs as a shell runs it, in a directory of its own in which `.venv` is the
venv, `tests` the repository's tests and `runs/demo/bag` a copy of the reference run
(tests/data/reference_heart), with this test run's ROS_DOMAIN_ID.
"""

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient
from graph_testing import with_token
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S

from eyerobot_common import graph

ROOT = Path(__file__).resolve().parents[1]
PAGES = (ROOT / 'README.md', *sorted((ROOT / 'docs').rglob('*.md')), ROOT / 'bench' / 'README.md')
REFERENCE = ROOT / 'tests' / 'data' / 'reference_heart'
# How a command line starts: the venv's programs, make, a shell's export and cd.
COMMAND = re.compile(r'(\.venv/bin/\S+|make|export|cd|node)( |$)')
INTERRUPTED = 130  # the exit code of a program ended by Ctrl-C that says so
RUN_TIMEOUT_S = 300.0  # a command run to its end, on a loaded machine
TRACE_TIMEOUT_S = 600.0  # the session's heart, traced on the realistic simulator


@dataclass(frozen=True)
class Shown:
    page: str
    line: int
    command: str             # without its comment; continuation lines joined
    output: tuple[str, ...]  # the lines the docs show after it (after `$ `), if any


def shown_commands() -> list[Shown]:
    """Every command line in the pages' code blocks (indented by 4 or fenced)."""
    found = []
    for page in PAGES:
        lines = page.read_text(encoding='utf-8').splitlines()
        fenced, previous_blank, in_block = False, True, False
        i = 0
        while i < len(lines):
            raw = lines[i]
            if raw.startswith('```'):
                fenced = not fenced
                i += 1
                continue
            in_block = fenced or (raw.startswith('    ') and (in_block or previous_blank))
            previous_blank = not raw.strip()
            text = raw.strip()
            dollar = text.startswith('$ ')
            text = text.removeprefix('$ ')
            if not in_block or not COMMAND.match(text):
                i += 1
                continue
            start = i
            while text.endswith('\\') and i + 1 < len(lines):
                i += 1
                text = text[:-1].rstrip() + ' ' + lines[i].strip()
            command = re.sub(r'\s+#.*$', '', text).strip()
            output = []
            while dollar and i + 1 < len(lines) and lines[i + 1].strip() and \
                    not lines[i + 1].strip().startswith('$ '):
                i += 1
                output.append(lines[i].strip())
            found.append(Shown(str(page.relative_to(ROOT)), start + 1, command, tuple(output)))
            i += 1
    return found


# How each command is tried. ---------------------------------------------------------

@dataclass(frozen=True)
class Exits:
    """Run to its end: the exit code, and the files it must leave (in its directory)."""
    code: int = 0
    leaves: tuple[str, ...] = ()
    says: str = ''  # words its output holds (besides the lines the docs show)
    example: tuple[str, str] = ('', '')  # a placeholder of the docs and what stands for it


@dataclass(frozen=True)
class Serves:
    """A program that runs until Ctrl-C: up when its output says `ready`; Ctrl-C stops
    it with `stopped` (0; the bag player: 130, as a shell's Ctrl-C)."""
    ready: str
    stopped: int = 0
    beside_graph: bool = False  # needs the graph running (started for it, and stopped)


@dataclass(frozen=True)
class Session:
    """A step of the tutorials that run it (TUTORIALS), in their order."""
    names: tuple[str, ...]


@dataclass(frozen=True)
class Elsewhere:
    """Run by another test, which holds each of `words` in its source."""
    test: str
    words: tuple[str, ...]
    why: str


BAG = 'runs/demo/bag'
TIP_POSE = graph.SIM_TIP_POSE.name
STATUS = graph.CONTROLLER_STATUS.name

EXAMPLES = {
    # The README's two commands: .ci/run runs `make test` on a clean clone; the demo is the
    # suite's end-to-end run.
    'make demo': Elsewhere('tests/test_demo_end_to_end.py', ('eyerobot-demo',),
                           'the demo end to end, judged from its bag'),
    'make test': Elsewhere('.ci/run', ('make test',), 'CI runs it on a clean clone'),
    # Parameters refused with one line, exit 2.
    '.venv/bin/eyerobot-sim --ros-args -p physics_rate_hz:=1000': Exits(2),
    '.venv/bin/eyerobot-sim --ros-args -p fidelty:=ideal': Exits(2),
    '.venv/bin/python -c "import rclpy; from eyerobot_msgs.msg import PathSample"': Exits(0),
    # Nodes on their own.
    '.venv/bin/eyerobot-sim --ros-args -p fidelity:=realistic -p mode:=lockstep -p '
    'physics_rate_hz:=1000.0 -p control_period_s:=0.001 -p '
    'sensor_noise_std:="[1e-6,1e-6,1e-6,1e-6,1e-6,0.0]"': Serves('simulator up'),
    '.venv/bin/eyerobot-planner --ros-args -p shape:=heart -p step_m:=5e-05 -p loops:=1':
        Serves('planned heart'),
    '.venv/bin/eyerobot-foxglove': Serves('Foxglove bridge on', beside_graph=True),
    # Shapes.
    '.venv/bin/eyerobot-shapes list': Exits(0, says='heart'),
    '.venv/bin/eyerobot-shapes write heart heart.txt': Exits(0, ('heart.txt',)),
    '.venv/bin/eyerobot-shapes draw heart -o heart.png': Exits(0, ('heart.png',)),
    '.venv/bin/eyerobot-shapes draw mine.txt -o mine.png': Exits(2),
    # The launcher.
    '.venv/bin/eyerobot-launch --record --foxglove': Serves('Foxglove bridge on'),
    '.venv/bin/eyerobot-launch --set sim.fidelity=ideal --set controller.mode=jacobian':
        Serves('controller up: mode jacobian'),
    '.venv/bin/eyerobot-launch --foxglove-control': Serves('control on: a client commands'),
    '.venv/bin/eyerobot-launch --manual --panel': Serves('panel on http://'),
    # The tutorials' commands: TUTORIALS, below.
    '.venv/bin/eyerobot-jog --keyboard': Elsewhere(
        'tests/test_manual_control.py', ('--keyboard',), 'keys need a terminal: a pty'),
    # Two machines: in network namespaces of this machine (nothing leaves it).
    'export ROS_DOMAIN_ID=42 ROS_STATIC_PEERS=192.168.1.20': Elsewhere(
        'tests/test_cross_machine.py', ('ROS_STATIC_PEERS',), 'two machines: namespaces'),
    'export ROS_DOMAIN_ID=42 ROS_STATIC_PEERS=192.168.1.10': Elsewhere(
        'tests/test_cross_machine.py', ('ROS_STATIC_PEERS',), 'two machines: namespaces'),
    'export FASTRTPS_DEFAULT_PROFILES_FILE=$PWD/eyerobot_bringup/config/fastdds_network.xml':
        Elsewhere('tests/test_cross_machine.py', ('fastdds_network.xml',),
                  'two machines: namespaces'),
    '.venv/bin/eyerobot-sim --ros-args -p mode:=realtime -p control_period_s:=0.002 -p '
    'ground_truth_every:=5 -p run_id:=heart-1': Elsewhere(
        'tests/test_cross_machine.py', ('mode:=realtime', 'ground_truth_every:=5'),
        'two machines: namespaces'),
    '.venv/bin/eyerobot-demo --realtime --without sim --run-id heart-1': Elsewhere(
        'tests/test_cross_machine.py', ("'--without', 'sim'", '--realtime'),
        'two machines: namespaces'),
    # The seed's law as a demonstration (its limits follow the law: nothing judged).
    '.venv/bin/eyerobot-demo --mode delta_ik --noise-um 1 --shape square': Exits(
        0, says="limits: none (law delta_ik (the seed's)"),
    # The views.
    '.venv/bin/eyerobot-demo --shape heart --foxglove': Elsewhere(
        'tests/test_demo_end_to_end.py', ("'--foxglove'",), 'the demo with the bridge'),
    '.venv/bin/eyerobot-demo --panel': Elsewhere(
        'tests/test_demo_end_to_end.py', ("'--panel'",), 'the demo with the panel'),
    'cd build/foxglove-decoders && node decode_bag.mjs ../../runs/demo/bag/bag_0.mcap':
        Elsewhere('tests/test_demo_end_to_end.py', ('decode_bag.mjs',),
                  "Foxglove's own decoders on a demo bag"),
    # Bags: the reference run as runs/demo/bag.
    f'.venv/bin/eyerobot-bag info {BAG}': Exits(0, says=TIP_POSE),
    f'.venv/bin/eyerobot-bag export {BAG} --topic {TIP_POSE} --csv tip.csv':
        Exits(0, ('tip.csv',)),
    f'.venv/bin/eyerobot-bag export {BAG} --topic {TIP_POSE} --csv - | head':
        Exits(0, says='pose.position.x'),
    f'.venv/bin/eyerobot-bag plot {BAG} -o plot.png': Exits(0, ('plot.png',)),
    f'.venv/bin/eyerobot-bag report {BAG}': Exits(0, says='"samples_reached": 305'),
    f'.venv/bin/eyerobot-bag diff {BAG} runs/again/bag': Exits(0),
    '.venv/bin/eyerobot-bag reindex runs/killed/bag': Exits(0, ('runs/killed/bag-reindexed',)),
    f'.venv/bin/eyerobot-bag compare tests/data/reference_heart {BAG} -o compare.png':
        Exits(0, ('compare.png',), says='no figure worse than A'),
    f'.venv/bin/eyerobot-bag play {BAG}': Serves('playing 6 topics', INTERRUPTED),
    f'.venv/bin/eyerobot-bag play {BAG} --rate 4 --loop --clock':
        Serves('at rate 4', INTERRUPTED),
    f'.venv/bin/eyerobot-bag play {BAG} --start-paused --topics {STATUS}':
        Serves('playing 1 topic', INTERRUPTED),
    # The benchmarks: each prints its figures (bench/README.md, run by hand).
    '.venv/bin/python bench/<name>.py': Exits(0, says='target', example=('<name>',
                                                                        'kinematics')),
}


# The tutorials (docs/tutorials/), each run as a reader follows it. ------------------

@dataclass(frozen=True)
class Step:
    """A command of a tutorial, as its reader runs it.

    how: 'runs' to its end; 'until' it says `says`, then Ctrl-C (status --follow);
    'beside' in a terminal of its own, up when it says `says`, on while the steps after
    it run, Ctrl-C at the tutorial's end (the launcher, the player); 'watched' up when it
    says `says`, then `check` while it runs, then to its end. `code`: its exit code (after
    Ctrl-C, for 'until' and 'beside'). `check(place)`: what the page says it gives.
    `then_stop`: after it, Ctrl-C what runs beside, as the page says to."""
    command: str
    says: str
    code: int = 0
    how: str = 'runs'
    check: Callable[[Path], None] | None = None
    then_stop: bool = False


@dataclass(frozen=True)
class Tutorial:
    steps: tuple[Step, ...]
    files: tuple[tuple[str, str], ...] = ()  # (name, text): files the page shows in full
    leaves: tuple[str, ...] = ()             # files the steps must have written


TRIANGLE = '# x y [shape units]\n0 0\n0.2 0\n0.1 0.2\n0 0\n'  # trace-a-shape's triangle.txt
SMALL_SQUARE = '--shape square --scale 0.5'  # a 1 mm square: a quick run
LAWS = 'rcm,jacobian_critical,delta_ik'
VIEWS_PAGE = ROOT / 'docs' / 'tutorials' / 'view-a-run.md'


def _views_table() -> list[str]:
    """The topics the view-a-run page's table names (its first column)."""
    text = VIEWS_PAGE.read_text(encoding='utf-8')
    return re.findall(r'^\| `(/[^`]+)` \|', text, flags=re.M)


def _a_viewer_sees_the_topics(place: Path) -> None:
    """What Lichtblick or Foxglove gets on ws://127.0.0.1:8765 while the demo runs: every
    topic the page names, and the tip's pose as it moves."""
    client = FoxgloveClient.connect_to(8765, STARTUP_TIMEOUT_S)
    try:
        wanted = _views_table()
        assert len(wanted) >= 5, wanted
        client.wait(lambda: set(wanted) <= {c['topic'] for c in client.channels.values()},
                    STARTUP_TIMEOUT_S, f'the channels {wanted}')
        tip = client.subscribe(TIP_POSE)
        client.wait(lambda: len(client.messages.get(tip, [])) >= 3, STARTUP_TIMEOUT_S,
                    'three tip poses')
    finally:
        client.close()


def _the_bag_holds_the_topics(place: Path) -> None:
    said = _run('.venv/bin/eyerobot-bag info runs/square/bag', place, RUN_TIMEOUT_S).stdout
    missing = [topic for topic in _views_table() if topic not in said]
    assert not missing, (missing, said[-2000:])


TUTORIALS = {
    'trace-a-shape': Tutorial(files=(('triangle.txt', TRIANGLE),), steps=(
        Step('.venv/bin/eyerobot-shapes draw triangle.txt -o triangle.png', 'wrote triangle.png'),
        Step('.venv/bin/eyerobot-demo --shape triangle.txt --out runs/triangle',
             'samples planned / reached'),
        Step('.venv/bin/eyerobot-bag report runs/triangle/bag', '"samples_reached"'),
        Step('.venv/bin/eyerobot-demo --shape triangle.txt --mode jacobian '
             '--out runs/triangle-jacobian', "limits: none (law jacobian (the seed's)"),
        Step('.venv/bin/eyerobot-bag compare runs/triangle/bag runs/triangle-jacobian/bag '
             '-o compare.png', 'is worse than A', 1),
    ), leaves=('triangle.png', 'compare.png')),
    'jog-by-hand': Tutorial(steps=(
        Step('.venv/bin/eyerobot-launch --manual', 'controller up: mode rcm', how='beside'),
        Step('.venv/bin/eyerobot-ctl enter', 'inside the eye: entry done'),
        Step('.venv/bin/eyerobot-ctl status', 'IDLE'),
        Step('.venv/bin/eyerobot-jog --um --dx 20', 'reached: moved (+20.0'),
        Step('.venv/bin/eyerobot-jog --um --dx 2000',
             'refused: it is 2.0000 mm long: more than max_manual_delta_m', 1),
        Step('.venv/bin/eyerobot-ctl manual off', 'manual moves off'),
        Step('.venv/bin/eyerobot-ctl trace --no-wait', 'tracing the path'),
        Step('.venv/bin/eyerobot-ctl hold', 'hold requested'),
        Step('.venv/bin/eyerobot-ctl manual on', 'manual moves on'),
        Step('.venv/bin/eyerobot-jog --um --dy 20', 'reached: moved'),
        Step('.venv/bin/eyerobot-ctl manual off', 'manual moves off'),
        Step('.venv/bin/eyerobot-ctl resume', 'resumed'),
        Step('.venv/bin/eyerobot-ctl status --follow', 'path done: 305 samples reached',
             how='until'),
        Step('.venv/bin/eyerobot-ctl retract', 'out of the eye: retract done'),
    )),
    'record-replay-compare': Tutorial(steps=(
        Step(f'.venv/bin/eyerobot-demo {SMALL_SQUARE} --out runs/first',
             'samples planned / reached    81 / 81'),
        Step('.venv/bin/eyerobot-bag info runs/first/bag', TIP_POSE),
        Step(f'.venv/bin/eyerobot-bag export runs/first/bag --topic {TIP_POSE} --csv tip.csv',
             ''),
        Step('.venv/bin/eyerobot-bag play runs/first/bag --rate 4', 'playing', INTERRUPTED,
             how='beside'),
        Step('.venv/bin/eyerobot-ctl status --follow', 'TRACKING', how='until',
             then_stop=True),
        Step(f'.venv/bin/eyerobot-demo {SMALL_SQUARE} --noise-um 1 --out runs/noisy',
             'samples planned / reached    81 / 81'),
        Step('.venv/bin/eyerobot-bag compare runs/first/bag runs/noisy/bag -o compare.png',
             'is worse than A', 1),
    ), leaves=('tip.csv', 'compare.png', 'runs/first/plot.png')),
    'view-a-run': Tutorial(steps=(
        Step(f'.venv/bin/eyerobot-demo {SMALL_SQUARE} --foxglove --out runs/square',
             'the Foxglove bridge: ws://127.0.0.1:8765', how='watched',
             check=_a_viewer_sees_the_topics),
        Step('.venv/bin/eyerobot-bag info runs/square/bag', '/robot_description',
             check=_the_bag_holds_the_topics),
    ), leaves=('runs/square/bag/bag_0.mcap',)),
    'compare-laws': Tutorial(steps=(
        Step(f'.venv/bin/eyerobot-demo --compare {SMALL_SQUARE} --laws {LAWS} --out runs/laws',
             'wrote runs/laws/: compare.md, compare.json, compare.png'),
        Step('.venv/bin/eyerobot-bag compare runs/laws/rcm/bag runs/laws/delta_ik/bag '
             '-o rcm-delta_ik.png', 'is worse than A', 1),
    ), leaves=('runs/laws/compare.md', 'rcm-delta_ik.png')),
}
# A tutorial's commands are tried by its test, in its order (a command may be in several
# tutorials, and shown elsewhere too: `ctl manual off` twice in one).
for _name, _tutorial in TUTORIALS.items():
    for _step in _tutorial.steps:
        _before = EXAMPLES.get(_step.command, Session(()))
        assert isinstance(_before, Session), _step.command
        EXAMPLES[_step.command] = Session(tuple(dict.fromkeys((*_before.names, _name))))


def test_every_command_the_docs_show_is_tried_and_every_try_is_shown():
    shown = {s.command for s in shown_commands()}
    untried = sorted(shown - set(EXAMPLES))
    assert not untried, f'commands the docs show and this test does not try: {untried}'
    unshown = sorted(set(EXAMPLES) - shown)
    assert not unshown, f'tries of commands no page shows any more: {unshown}'
    # Each tutorial shows its commands in its order, on its page.
    for name, tutorial in TUTORIALS.items():
        ordered = [step.command for step in tutorial.steps]
        on_page = [s.command for s in shown_commands()
                   if s.page == f'docs/tutorials/{name}.md' and s.command in ordered]
        assert on_page == ordered, (name, on_page)


@pytest.mark.parametrize('command', [c for c, how in EXAMPLES.items()
                                     if isinstance(how, Elsewhere)])
def test_a_command_run_by_another_test_is_in_its_source(command):
    how = EXAMPLES[command]
    source = (ROOT / how.test).read_text(encoding='utf-8')
    missing = [word for word in how.words if word not in source]
    assert not missing, f'{how.test} does not hold {missing} ({how.why})'


# Running them. ----------------------------------------------------------------------

@pytest.fixture(scope='module')
def place(tmp_path_factory) -> Path:
    """A directory as the docs' commands expect it: .venv, tests, bench, a run's bag, a bag
    whose writer was killed, a shape file with a bad line 5."""
    where = tmp_path_factory.mktemp('docs')
    (where / '.venv').symlink_to(Path(sys.executable).parents[1])
    for name in ('tests', 'bench'):
        (where / name).symlink_to(ROOT / name)
    shutil.copytree(REFERENCE, where / 'runs' / 'demo' / 'bag')
    shutil.copytree(REFERENCE, where / 'runs' / 'again' / 'bag')
    killed = where / 'runs' / 'killed' / 'bag'
    shutil.copytree(REFERENCE, killed)
    mcap = next(killed.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])  # cut: no summary
    (where / 'mine.txt').write_text('0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 1 zero\n')
    return where


def _shown(command: str) -> Shown:
    return next(s for s in shown_commands() if s.command == command)


def _env() -> dict:
    return with_token({**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})


def _run(command: str, cwd: Path, timeout_s: float) -> subprocess.CompletedProcess:
    """A command line run to its end as a shell runs it, in `cwd`."""
    return subprocess.run(['bash', '-c', command], cwd=cwd, env=_env(), text=True,
                          capture_output=True, timeout=timeout_s)


@pytest.mark.parametrize('command', [c for c, how in EXAMPLES.items()
                                     if isinstance(how, Exits)])
def test_a_command_run_to_its_end_does_what_the_docs_say(command, place):
    how, shown = EXAMPLES[command], _shown(command)
    result = _run(command.replace(*how.example), place, RUN_TIMEOUT_S)
    said = result.stdout + result.stderr
    assert result.returncode == how.code, (shown, said[-2000:])
    printed = [' '.join(line.split()) for line in said.splitlines()]
    for line in shown.output:  # what the docs show it print (spaces aside: a table's
        assert ' '.join(line.split()) in printed, (shown, line, said[-2000:])  # columns)
    assert how.says in said, (shown, how.says, said[-2000:])
    for name in how.leaves:
        assert (place / name).exists(), (shown, name)
    assert 'Traceback' not in said, said


class Running:
    """A command run until Ctrl-C, its output collected (by a thread: it may say nothing
    for a while, or a lot)."""

    def __init__(self, command: str, cwd: Path):
        self.process = subprocess.Popen(['bash', '-c', f'exec {command}'], cwd=cwd,
                                        env=_env(), text=True, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, start_new_session=True)
        self._lines: list[str] = []
        self._reader = threading.Thread(target=self._collect, daemon=True)
        self._reader.start()

    def _collect(self) -> None:
        for line in self.process.stdout:
            self._lines.append(line)

    @property
    def output(self) -> str:
        return ''.join(self._lines)

    def read(self) -> str:
        return self.output

    def wait_for(self, words: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while words not in self.read():
            assert self.process.poll() is None, f'ended ({self.process.returncode}) before ' \
                f'{words!r}: {self.output[-3000:]}'
            assert time.monotonic() < deadline, f'no {words!r} in {timeout_s:g} s: ' \
                f'{self.output[-3000:]}'
            time.sleep(0.2)

    def interrupt(self) -> int:
        os.killpg(self.process.pid, signal.SIGINT)
        try:
            code = self.process.wait(timeout=EXIT_TIMEOUT_S)
        finally:
            if self.process.poll() is None:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self._reader.join(timeout=EXIT_TIMEOUT_S)
        return code


def test_a_program_that_serves_comes_up_and_stops_on_ctrl_c(place):
    """One after the other (the launcher's views take their default ports)."""
    for command, how in EXAMPLES.items():
        if not isinstance(how, Serves):
            continue
        graph = Running('.venv/bin/eyerobot-launch', place) if how.beside_graph else None
        try:
            if graph is not None:
                graph.wait_for('controller up: mode', STARTUP_TIMEOUT_S)
            served = Running(command, place)
            try:
                served.wait_for(how.ready, STARTUP_TIMEOUT_S)
            finally:
                code = served.interrupt()
            assert code == how.stopped, (command, code, served.output[-3000:])
            assert 'Traceback' not in served.output, (command, served.output[-3000:])
        finally:
            if graph is not None:
                assert graph.interrupt() == 0, graph.output[-3000:]


def _until_or_watched(step: Step, place: Path) -> None:
    running = Running(step.command, place)
    try:
        running.wait_for(step.says, TRACE_TIMEOUT_S)
        if step.how == 'watched':
            step.check(place)
            running.process.wait(timeout=RUN_TIMEOUT_S)
    finally:
        code = running.interrupt() if running.process.poll() is None \
            else running.process.returncode
    assert code == step.code, (step.command, code, running.output[-3000:])
    assert 'Traceback' not in running.output, running.output[-3000:]


def _stop(beside: list) -> None:
    """Ctrl-C to what runs beside the steps, the last started first."""
    while beside:
        step, running = beside.pop()
        code = running.interrupt()
        assert code == step.code, (step.command, code, running.output[-3000:])
        assert 'Traceback' not in running.output, running.output[-3000:]


@pytest.mark.parametrize('name', TUTORIALS)
def test_a_tutorial_as_it_is_written(name, tmp_path):
    """The files the page shows, then its commands in its order, in a directory of their
    own (as a reader who follows it from the repository's root)."""
    tutorial = TUTORIALS[name]
    page = (ROOT / 'docs' / 'tutorials' / f'{name}.md').read_text(encoding='utf-8')
    (tmp_path / '.venv').symlink_to(Path(sys.executable).parents[1])
    for file, text in tutorial.files:
        assert f'```text\n{text}```' in page, file  # the file written is the page's
        (tmp_path / file).write_text(text)
    beside: list[tuple[Step, Running]] = []
    try:
        for step in tutorial.steps:
            if step.how == 'runs':
                result = _run(step.command, tmp_path, TRACE_TIMEOUT_S)
                said = result.stdout + result.stderr
                assert result.returncode == step.code and step.says in said, \
                    (step.command, result.returncode, said[-3000:])
                assert 'Traceback' not in said, said
                if step.check is not None:
                    step.check(tmp_path)
            elif step.how == 'beside':
                running = Running(step.command, tmp_path)
                beside.append((step, running))
                running.wait_for(step.says, TRACE_TIMEOUT_S)
            else:  # 'until' (then Ctrl-C) or 'watched' (checked, then to its end)
                _until_or_watched(step, tmp_path)
            if step.then_stop:
                _stop(beside)
    finally:
        _stop(beside)
    for file in tutorial.leaves:
        assert (tmp_path / file).exists(), file
