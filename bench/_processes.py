"""What the benchmarks that start ROS processes share (not a benchmark: bench/run_all
skips the modules whose names start with an underscore).

- require_venv(program): a clear error, exit 2, when run outside the project's venv.
- claim_domain(): a ROS_DOMAIN_ID of the run's own (eyerobot_common.domains), set in
  os.environ so that this process and every child use it, localhost discovery.
- start(argv) / stop(processes): each child in a process group of its own, and the
  whole group stopped at the end (SIGINT, then SIGKILL after a grace period).
- cpu_seconds(pid), rss_bytes(pid): a process and its descendants, from /proc.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

STOP_GRACE_S = 10.0  # how long a child may take to end after SIGINT [s]


def require_venv(program: str, scripts=()) -> None:
    """Exit 2 with one line if rclpy (or one of the console `scripts`) is not installed
    beside this interpreter: the benchmarks run under the project's venv."""
    missing = []
    try:
        import rclpy  # noqa: F401 (only whether it imports)
    except ImportError:
        missing.append('rclpy')
    bin_dir = Path(sys.executable).parent
    missing += [s for s in scripts if shutil.which(s, path=str(bin_dir)) is None]
    if missing:
        print(f"{program}: {', '.join(missing)} not found beside {sys.executable}: run "
              f'make setup, then .venv/bin/python {program}', file=sys.stderr)
        raise SystemExit(2)


def script(name: str) -> str:
    """The path of a console script of the venv (eyerobot-sim, ...)."""
    return shutil.which(name, path=str(Path(sys.executable).parent))


def claim_domain():
    """Claim a ROS_DOMAIN_ID no other run of ours holds and put it, with localhost-only
    discovery, into os.environ (before rclpy.init and before any child starts). Returns
    the lock: the claim lasts as long as it is referenced."""
    from eyerobot_common.domains import claim_domain_id

    domain_id, lock = claim_domain_id()
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return lock


def start(argv, stdout=subprocess.DEVNULL) -> subprocess.Popen:
    """Start `argv` in a session (so a process group) of its own, with this environment;
    its stderr (the node's log) goes to a file under $EYEROBOT_BENCH_LOGS if that is set
    (the program's name and pid), else nowhere."""
    logs = os.environ.get('EYEROBOT_BENCH_LOGS')
    if not logs:
        return subprocess.Popen(argv, stdout=stdout, stderr=subprocess.DEVNULL,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    Path(logs).mkdir(parents=True, exist_ok=True)
    with open(Path(logs) / f'{Path(argv[1]).stem}-{time.time_ns()}.log', 'w') as log:
        return subprocess.Popen(argv, stdout=stdout, stderr=log, stdin=subprocess.DEVNULL,
                                start_new_session=True)


def _signal_group(process: subprocess.Popen, signum: int) -> None:
    try:
        os.killpg(process.pid, signum)
    except ProcessLookupError:
        pass  # the group is empty: every process of it has ended


def stop(processes) -> None:
    """SIGINT to the group of each process (a node ends its spin as on Ctrl-C), then
    SIGKILL to every group still there after STOP_GRACE_S; the leaders are reaped."""
    for process in processes:
        _signal_group(process, signal.SIGINT)
    deadline = time.monotonic() + STOP_GRACE_S
    for process in processes:
        try:
            process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for process in processes:
        _signal_group(process, signal.SIGKILL)  # what is left of it (a leader's children too)
        process.wait()


def _children_by_parent() -> dict[int, list[int]]:
    children: dict[int, list[int]] = {}
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(fields[1]), []).append(int(entry.name))
    return children


def _tree(pid: int) -> list[int]:
    """`pid` and its descendants (the ROS wheels re-execute Python once at start-up, which
    keeps the pid; a node has no children otherwise)."""
    children, tree, todo = _children_by_parent(), [], [pid]
    while todo:
        p = todo.pop()
        tree.append(p)
        todo.extend(children.get(p, []))
    return tree


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process and its descendants so far [s]."""
    tick = os.sysconf('SC_CLK_TCK')
    total = 0.0
    for p in _tree(pid):
        try:
            fields = Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return total


def rss_bytes(pid: int) -> int:
    """Resident memory (VmRSS) of a process and its descendants now [bytes]."""
    total = 0
    for p in _tree(pid):
        try:
            status = Path(f'/proc/{p}/status').read_text()
        except OSError:
            continue
        for line in status.splitlines():
            if line.startswith('VmRSS:'):
                total += int(line.split()[1]) * 1024  # kB
    return total


def call_service(node, client, request, what: str, timeout_s: float = 10.0):
    """Call a service from `node` and wait for its answer; RuntimeError after `timeout_s`."""
    import rclpy  # only the benchmarks that call services need ROS here
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if future.result() is None:
        raise RuntimeError(f'{what}: no answer within {timeout_s:.0f} s')
    return future.result()
