"""Every command line the docs show runs here and does what the docs say it does.

Each command line of the docs' code blocks (docs_testing.shown_commands) must be in
EXAMPLES, which says how it is tried: run to its end with the exit code and output shown,
served until it says it is up and then stopped with Ctrl-C, run as a step of a tutorial
(tests/test_tutorials.py), or run by another test, named, whose source holds the
command's words. A command shown that EXAMPLES does not know fails the first test, and so
does an entry of EXAMPLES that no page shows: the docs and the tries cannot drift apart.

The commands run to their end or served run in a directory in which `.venv` is the venv,
`tests` the repository's tests and `runs/demo/bag` a copy of the reference run
(tests/data/reference_heart).
"""

import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from docs_testing import INTERRUPTED, ROOT, RUN_TIMEOUT_S, Running, Shown, run, shown_commands
from ros_testing import STARTUP_TIMEOUT_S
from test_tutorials import TUTORIALS

from eyerobot_common import graph

REFERENCE = ROOT / 'tests' / 'data' / 'reference_heart'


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
SWEEP_TESTS = 'eyerobot_bringup/test/test_sweep.py'
SWEEP = '.venv/bin/eyerobot-sweep eyerobot_bringup/config/sweeps/example.yaml'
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
    '.venv/bin/eyerobot-sim --ros-args -p fidelity:=realistic -p timing:=lockstep -p '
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
    '.venv/bin/eyerobot-launch --set sim.fidelity=ideal --set controller.law=jacobian':
        Serves('controller up: law jacobian'),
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
    '.venv/bin/eyerobot-sim --ros-args -p timing:=realtime -p control_period_s:=0.002 -p '
    'ground_truth_every:=5 -p run_id:=heart-1': Elsewhere(
        'tests/test_cross_machine.py', ('timing:=realtime', 'ground_truth_every:=5'),
        'two machines: namespaces'),
    '.venv/bin/eyerobot-demo --realtime --without sim --run-id heart-1': Elsewhere(
        'tests/test_cross_machine.py', ("'--without', 'sim'", '--realtime'),
        'two machines: namespaces'),
    # The seed's law as a demonstration (its limits follow the law: nothing judged).
    '.venv/bin/eyerobot-demo --law delta_ik --noise-um 1 --shape square --scale 0.5': Exits(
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
    # The example law: make setup installs it (its Makefile line), as the tutorial says.
    '.venv/bin/pip install --no-deps --no-build-isolation -e examples/eyerobot_example_law':
        Elsewhere('Makefile', ('--no-deps --no-build-isolation', 'examples/eyerobot_example_law'),
                  'make setup installs the example law'),
    # Sweeps (docs/guides/sweeps.md): the example sweep file is the repository's, so its
    # runs are tried by the sweeps' own tests, a Dask cluster of two workers among them.
    f'{SWEEP} --out runs/sweep-example':
        Elsewhere(SWEEP_TESTS, ('EXAMPLE', "'--out'"), 'the example on two local workers'),
    f'{SWEEP} --check': Elsewhere(
        SWEEP_TESTS, ("'--check'",), 'a grid listed, nothing run'),
    '.venv/bin/eyerobot-sweep missing.yaml': Exits(2),
    '.venv/bin/dask scheduler --host 127.0.0.1 --port 8786 --no-dashboard': Elsewhere(
        SWEEP_TESTS, ("'scheduler', '--host', '127.0.0.1'", "'--no-dashboard'"),
        'a scheduler on a free port of 127.0.0.1'),
    '.venv/bin/dask worker tcp://127.0.0.1:8786 --nworkers 2 --nthreads 1 --host 127.0.0.1 '
    '--no-dashboard': Elsewhere(SWEEP_TESTS, ("'--nworkers', '2', '--nthreads', '1'",),
                                'two worker processes of that scheduler'),
    f'{SWEEP} --scheduler tcp://127.0.0.1:8786': Elsewhere(
        SWEEP_TESTS, ("'--scheduler'",), 'a sweep on that cluster'),
    f'{SWEEP} --cluster local --workers 2': Elsewhere(
        SWEEP_TESTS, ("'--cluster', 'local'",), 'a LocalCluster started by the sweep'),
    f'{SWEEP} --out runs/sweep-example --retry-failed': Elsewhere(
        SWEEP_TESTS, ("'--retry-failed'",), 'the failed runs run again'),
    '.venv/bin/eyerobot-sweep repeat runs/sweep-example r0005': Elsewhere(
        SWEEP_TESTS, ("'repeat'", "'r0005'"), "a run of the example's again"),
    # The benchmarks: each prints its figures (bench/README.md, run by hand).
    '.venv/bin/python bench/<name>.py': Exits(0, says='target', example=('<name>',
                                                                        'kinematics')),
}


# A tutorial's commands are tried by tests/test_tutorials.py, in its order (a command may
# be in several tutorials, and shown elsewhere too: `ctl manual off` twice in one).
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


@pytest.mark.parametrize('command', [c for c, how in EXAMPLES.items()
                                     if isinstance(how, Exits)])
def test_a_command_run_to_its_end_does_what_the_docs_say(command, place):
    how, shown = EXAMPLES[command], _shown(command)
    result = run(command.replace(*how.example), place, RUN_TIMEOUT_S)
    said = result.stdout + result.stderr
    assert result.returncode == how.code, (shown, said[-2000:])
    printed = [' '.join(line.split()) for line in said.splitlines()]
    for line in shown.output:  # what the docs show it print (spaces aside: a table's
        assert ' '.join(line.split()) in printed, (shown, line, said[-2000:])  # columns)
    assert how.says in said, (shown, how.says, said[-2000:])
    for name in how.leaves:
        assert (place / name).exists(), (shown, name)
    assert 'Traceback' not in said, said


def test_a_program_that_serves_comes_up_and_stops_on_ctrl_c(place):
    """One after the other (the launcher's views take their default ports)."""
    for command, how in EXAMPLES.items():
        if not isinstance(how, Serves):
            continue
        graph = Running('.venv/bin/eyerobot-launch', place) if how.beside_graph else None
        try:
            if graph is not None:
                graph.wait_for('controller up: law', STARTUP_TIMEOUT_S)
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


