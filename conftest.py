"""Test isolation for every test process of the repository (and its children).

Each test file talks on a ROS_DOMAIN_ID of its own, held by an exclusive file lock
for as long as the file's tests run, so that two runs on one machine (two developers,
CI beside a session) never hear each other, nor one test file the nodes another left
behind: an ID given up is not taken again for COOL_DOWN_S while another is free
(eyerobot_common.domains). Discovery stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Both go into os.environ before the file's
first test, so rclpy in this process and every child process started by a test
inherit them; and SIGINT, as from a terminal, even when the suite runs with SIGINT
ignored (a shell's background job). A child process started by a file's tests and
still alive after its last (a node a timed-out test could not stop, the orphan of a
killed launcher) is killed then, and the file's last test report names it.

Fast DDS's participants announce themselves every 0.5 s instead of every 3 s
(tests/fastdds_discovery.xml, unless FASTRTPS_DEFAULT_PROFILES_FILE is set already), so
that a process joining a running graph (eyerobot-ctl, eyerobot-jog, a test's own node)
finds it within half a second instead of up to 3 s.

The longest test files are collected first (LONG_FILES), and xdist hands out the
files in that order (not its default, the files with the most tests first), so that
its two workers (`-n 2 --dist loadfile`) start them first and end together.
"""

import os
import signal
import time
from pathlib import Path

import pytest
from hypothesis import settings

from eyerobot_common.domains import claim_domain_id, release_domain_id

# Property tests check results, never time: no per-example deadline (the machines
# are shared and noisy; speed is measured in bench/).
settings.register_profile('eyerobot', deadline=None, print_blob=True)
settings.load_profile('eyerobot')

_held_lock = None
# A test file's domain is not taken again while another is free for this long after the
# file ends: longer than a stray node of it could live (every child is killed at the
# file's end; this covers what could not be, such as a process in another namespace).
COOL_DOWN_S = 600.0
# Marks the processes started during one test file (their environment inherits it).
FILE_MARK = 'EYEROBOT_TEST_FILE'
# A process whose environment reads empty at a file's end may be in the midst of its exec
# (started by the file's last test): read again every EXEC_SETTLE_POLL_S for this long.
EXEC_SETTLE_S = 1.0
EXEC_SETTLE_POLL_S = 0.01
PF_KTHREAD = 0x00200000  # a kernel thread's flag in /proc/PID/stat (its environment: none)
# Fast DDS 2.14 (rmw_fastrtps) reads its default profile from this file.
DISCOVERY_PROFILE = Path(__file__).parent / 'tests' / 'fastdds_discovery.xml'

# The test files that take longest, longest first, by pytest's --durations of whole suite
# runs (the figures: docs/changelog.md). With `--dist loadfile` a file runs on one worker
# as a whole, and xdist hands the files out in collection order (as with
# --no-loadscope-reorder; by default it puts the files with the most tests first, which
# left these, with few tests each, to the end of one worker). Started first, they leave
# the many short files to even out the two workers' ends. Every other file keeps its place
# after them. Only the order changes, never what runs.
LONG_FILES = (
    'tests/test_tutorials.py',          # five tutorials, each a run or two of the demo
    'tests/test_demo_end_to_end.py',
    'tests/test_docs_examples.py',
    'eyerobot_control/test/test_control_laws.py',
    'tests/test_cross_machine.py',      # longer in the suite than alone (realtime)
    'tests/test_faults.py',
    'eyerobot_control/test/test_control_timing.py',
    'tests/test_ctl.py',
    'eyerobot_recording/test/test_bags.py',  # in many short tests
    'eyerobot_control/test/test_control_reliability.py',
    'tests/test_launch.py',
    'tests/test_bag_play.py',
    'tests/test_panel_browser.py',
    'tests/test_manual_control.py',
    'tests/test_control_graph.py',
    'tests/test_panel.py',
    'tests/test_gui.py',
    # The fuzz, a file per surface, each with its graph's start and stop
    # (tests/test_fuzz_params_file.py starts no graph: not here).
    'tests/test_fuzz_foxglove.py',
    'tests/test_fuzz_ctl.py',
    'tests/test_fuzz_graph.py',
    'tests/test_fuzz_panel.py',
    'tests/test_fuzz_bag_play.py',
    'tests/test_foxglove_bridge.py',
    'tests/test_viz_node.py',
)


def pytest_configure(config):
    global _held_lock
    # A suite started as a shell's background job (`make test &`, a runner's script) has
    # SIGINT ignored, and every child inherits that: a node told to stop by SIGINT would
    # not, and each ChildProcess.stop would wait out its timeout before SIGKILL. A
    # handler, unlike SIG_IGN, is not inherited across exec: the children get the default.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    domain_id, _held_lock = claim_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; the range above rules
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(DISCOVERY_PROFILE))
    if hasattr(config.option, 'loadscopereorder'):  # xdist is there (not -p no:xdist)
        config.option.loadscopereorder = False
    missing = [name for name in LONG_FILES if not (Path(config.rootpath) / name).is_file()]
    if missing:  # a renamed file would silently lose its place
        raise pytest.UsageError(f'conftest.py LONG_FILES names files that are not there: '
                                f'{missing}')


def pytest_collection_modifyitems(config, items):
    """The long files first, longest first (a stable sort: within a file, and among the
    other files, the collection order stays). Every test of the top-level tests/ folder
    (cross-package, multi-process) is marked `e2e`, unless its module says `E2E = False`
    (it reads files only): `make test-fast` leaves them and the `slow` ones out."""
    rank = {name: i for i, name in enumerate(LONG_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split('::', 1)[0], len(rank)))
    top = Path(config.rootpath) / 'tests'
    for item in items:
        if top in Path(item.path).parents and getattr(item.module, 'E2E', True):
            item.add_marker(pytest.mark.e2e)


def _environment(pid: int) -> bytes | None:
    """The NUL-separated environment process `pid` was started with; None if it is gone or
    not ours to read. Empty for a kernel thread, a zombie, a process started with none, and
    for a moment in the midst of an execve: the kernel lets the parent's subprocess.Popen
    return before it has set the new program's environment up."""
    try:
        return (Path('/proc') / str(pid) / 'environ').read_bytes()
    except OSError:
        return None


def _may_be_in_its_exec(pid: int) -> bool:
    """Whether an empty environment of `pid` may be one not yet set up: not a kernel thread
    (PF_KTHREAD in /proc/PID/stat's flags), not a zombie."""
    try:
        fields = (Path('/proc') / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()
    except (OSError, IndexError):
        return False
    state, flags = fields[0], int(fields[6])
    return state not in 'ZX' and not flags & PF_KTHREAD


def _processes_marked(mark: str) -> list[int]:
    """The live processes whose environment (as they were started) holds FILE_MARK=mark. One
    whose environment reads empty but may still be in its exec is read again, for up to
    EXEC_SETTLE_S."""
    wanted = f'{FILE_MARK}={mark}'.encode()
    found, unsettled = [], []
    pids = [int(entry.name) for entry in Path('/proc').iterdir() if entry.name.isdigit()]
    deadline = time.monotonic() + EXEC_SETTLE_S
    while pids:
        for pid in pids:
            if pid == os.getpid() or (environment := _environment(pid)) is None:
                continue
            if wanted in environment.split(b'\0'):
                found.append(pid)
            elif not environment and _may_be_in_its_exec(pid):
                unsettled.append(pid)
        if not unsettled or time.monotonic() > deadline:
            break
        pids, unsettled = unsettled, []
        time.sleep(EXEC_SETTLE_POLL_S)
    return sorted(found)


def _command_line(pid: int) -> str:
    try:
        return (Path('/proc') / str(pid) / 'cmdline').read_bytes().replace(b'\0', b' ') \
            .decode(errors='replace').strip()[:200]
    except OSError:
        return '?'


@pytest.fixture(scope='module', autouse=True)
def domain_of_the_test_file(request):
    """The file's own ROS_DOMAIN_ID; its stray child processes killed at its end."""
    domain_id, lock = claim_domain_id(cool_down_s=COOL_DOWN_S)
    mark = f'{os.getpid()}-{domain_id}-{time.monotonic_ns()}'
    before = {key: os.environ.get(key) for key in ('ROS_DOMAIN_ID', FILE_MARK)}
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ[FILE_MARK] = mark
    try:
        yield domain_id
    finally:
        for key, value in before.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        strays = {pid: _command_line(pid) for pid in _processes_marked(mark)}
        for pid in strays:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        release_domain_id(lock)
        if strays:
            request.node.warn(pytest.PytestWarning(
                f'{request.node.nodeid}: killed {len(strays)} process(es) its tests left '
                'running: ' + '; '.join(f'{pid} {line}' for pid, line in strays.items())))


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
        f"FASTRTPS_DEFAULT_PROFILES_FILE={os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']}"
    )
