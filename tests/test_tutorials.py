"""The tutorials (docs/tutorials/), each run as its reader follows it: the files the page
shows, then its commands in its order, in a directory of their own."""

import json
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from docs_testing import INTERRUPTED, ROOT, RUN_TIMEOUT_S, TRACE_TIMEOUT_S, Running, run
from foxglove_client import FoxgloveClient
from ros_testing import STARTUP_TIMEOUT_S

from eyerobot_common import graph
from eyerobot_kinematics import default_scene
from eyerobot_recording import open_bag
from eyerobot_recording.analysis import report

UM = 1e-6
TIP_POSE = graph.SIM_TIP_POSE.name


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
    says: str | tuple[str, ...]  # (each of them)
    code: int = 0
    how: str = 'runs'
    check: Callable[[Path], None] | None = None
    then_stop: bool = False


@dataclass(frozen=True)
class Tutorial:
    steps: tuple[Step, ...]
    files: tuple[tuple[str, str], ...] = ()  # (name, text): files the page shows in full
    leaves: tuple[str, ...] = ()             # files the steps must have written
    shows: tuple[str, ...] = ()  # files of the repository the page shows in full, as they are
    links: tuple[str, ...] = ()  # folders of the repository its commands use (as links)


TRIANGLE = '# x y [shape units]\n0 0\n0.2 0\n0.1 0.2\n0 0\n'  # trace-a-shape's triangle.txt
SMALL_SQUARE = '--shape square --scale 0.5'  # a 1 mm square: a quick run
LAWS = 'rcm,delta_ik'
EXAMPLE = 'examples/eyerobot_example_law'  # the example law's package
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


def _the_seed_law_traced_to_its_end(place: Path) -> None:
    """(`eyerobot-demo --law jacobian` on the triangle stopped at sample 3: FAULT at the
    trocar's 7.5 mN.) The seed's law levers the needle on the trocar: the demo judges
    nothing, and the trace goes to its end."""
    figures = json.loads((place / 'runs' / 'triangle-jacobian' / 'report.json').read_text())
    assert figures['samples_reached'] == figures['samples_planned'] > 0, figures


def _the_comparison_holds_each_laws_figures(place: Path) -> None:
    """compare.json holds each law's run, its figures its bag's report; the laws differ
    as the physics says: rcm holds the needle in the trocar (the issue's targets: tip RMS
    <= 5 um, force max <= 2 mN), delta_ik pushes it sideways through the trocar by about
    the square's size, tens of mN."""
    out = place / 'runs' / 'laws'
    rows = json.loads((out / 'compare.json').read_text())
    assert [r['law'] for r in rows] == ['rcm', 'delta_ik']
    assert [r['controller_law'] for r in rows] == ['rcm', 'delta_ik']  # the controller's law
    assert all(r['fidelity'] == 'realistic' for r in rows)  # --compare's default
    rcm, delta_ik = (r['figures'] for r in rows)
    assert rcm == report(open_bag(out / 'rcm' / 'bag'), default_scene())
    assert rcm['samples_reached'] == rcm['samples_planned'] > 10
    assert rcm['tip_error_rms_m'] <= 5 * UM and rcm['trocar_force_max_n'] <= 2e-3
    assert delta_ik['trocar_force_max_n'] > 10e-3
    table = (out / 'compare.md').read_text()
    assert '| rcm (' in table and '| delta_ik (' in table and 'force max [mN]' in table
    assert (out / 'compare.png').stat().st_size > 10_000


def _the_bag_holds_the_topics(place: Path) -> None:
    said = run('.venv/bin/eyerobot-bag info runs/square/bag', place, RUN_TIMEOUT_S).stdout
    missing = [topic for topic in _views_table() if topic not in said]
    assert not missing, (missing, said[-2000:])


TUTORIALS = {
    'trace-a-shape': Tutorial(files=(('triangle.txt', TRIANGLE),), steps=(
        Step('.venv/bin/eyerobot-shapes draw triangle.txt -o triangle.png', 'wrote triangle.png'),
        Step('.venv/bin/eyerobot-demo --shape triangle.txt --out runs/triangle',
             'samples planned / reached'),
        Step('.venv/bin/eyerobot-bag report runs/triangle/bag', '"samples_reached"'),
        Step('.venv/bin/eyerobot-demo --shape triangle.txt --law jacobian '
             '--out runs/triangle-jacobian', ('eyerobot demo: triangle.txt, law jacobian, '
                                              'fidelity realistic, lockstep, ',
                                              "limits: none (law jacobian (the seed's) does "
                                              'not hold the needle through the RCM'),
             check=_the_seed_law_traced_to_its_end),
        Step('.venv/bin/eyerobot-bag compare runs/triangle/bag runs/triangle-jacobian/bag '
             '-o compare.png', 'is worse than A', 1),
    ), leaves=('triangle.png', 'compare.png')),
    'jog-by-hand': Tutorial(steps=(
        Step('.venv/bin/eyerobot-launch --manual', 'controller up: law rcm', how='beside'),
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
        Step('.venv/bin/eyerobot-bag info runs/square/bag', graph.ROBOT_DESCRIPTION.name,
             check=_the_bag_holds_the_topics),
    ), leaves=('runs/square/bag/bag_0.mcap',)),
    'write-a-control-law': Tutorial(
        shows=(f'{EXAMPLE}/eyerobot_example_law/__init__.py', f'{EXAMPLE}/pyproject.toml'),
        links=('examples',), steps=(
            Step(f'.venv/bin/python -m pytest -q {EXAMPLE}/test', ' passed'),
            Step(f'.venv/bin/eyerobot-demo --compare --fidelity ideal {SMALL_SQUARE} '
                 '--laws rcm,rcm_bevel --out runs/bevel', 'wrote runs/bevel/: compare.md'),
            # The roll q5 of the law's last joint state: 45 degrees [rad].
            Step(f'.venv/bin/eyerobot-bag export runs/bevel/rcm_bevel/bag --topic '
                 f'{graph.JOINT_STATES.name} --csv - | tail -1', f',{math.pi / 4!r}'),
        ), leaves=('runs/bevel/compare.md',)),
    'compare-laws': Tutorial(steps=(
        Step(f'.venv/bin/eyerobot-demo --compare {SMALL_SQUARE} --laws {LAWS} --out runs/laws',
             'wrote runs/laws/: compare.md, compare.json, compare.png',
             check=_the_comparison_holds_each_laws_figures),
        Step('.venv/bin/eyerobot-bag compare runs/laws/rcm/bag runs/laws/delta_ik/bag '
             '-o rcm-delta_ik.png', 'is worse than A', 1),
    ), leaves=('runs/laws/compare.md', 'rcm-delta_ik.png')),
}
def _words(step: Step) -> tuple[str, ...]:
    return (step.says,) if isinstance(step.says, str) else step.says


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
    for file in tutorial.shows:
        assert (ROOT / file).read_text(encoding='utf-8') in page, f'{file} is not on the page'
    for folder in tutorial.links:
        (tmp_path / folder).symlink_to(ROOT / folder)
    beside: list[tuple[Step, Running]] = []
    try:
        for step in tutorial.steps:
            if step.how == 'runs':
                result = run(step.command, tmp_path, TRACE_TIMEOUT_S)
                said = result.stdout + result.stderr
                assert result.returncode == step.code and all(
                    words in said for words in _words(step)), \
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
