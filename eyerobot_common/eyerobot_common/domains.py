"""Claiming a ROS_DOMAIN_ID of one's own on this machine.

A test run, a test file or a demo takes a domain ID that no other process of ours
holds, by an exclusive lock on a file per ID under the temp directory; the lock
lives as long as the returned file object (i.e. the claiming process), or until
`release_domain_id`. That stamps the file with the time of release, so that a claim
with a cool-down passes over the IDs given up a moment ago: a process that outlived
the one that claimed the ID (a node a failed test could not stop) talks on it still,
and must not be heard by the next graph.
"""

import fcntl
import os
import tempfile
import time
from pathlib import Path

# IDs 1..101 give UDP ports clear of Linux's ephemeral range; 0, everyone's default,
# is left alone.
DOMAIN_IDS = range(1, 102)
LOCK_DIR = Path(tempfile.gettempdir()) / 'eyerobot-ros-domain-locks'


def _try_lock(domain_id: int):
    # Opened to append, not to write: a try on a held ID leaves its time stamp alone.
    lock = open(LOCK_DIR / f'{domain_id}.lock', 'a')  # noqa: SIM115 (held: the lock)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return None
    return lock


def _released_at(domain_id: int) -> float:
    try:
        return (LOCK_DIR / f'{domain_id}.lock').stat().st_mtime
    except FileNotFoundError:
        return float('-inf')  # never claimed


def claim_domain_id(start: int | None = None, cool_down_s: float = 0.0):
    """(domain id, lock file): the first free ID from `start` on (default: at a
    PID-dependent offset), wrapping around. With `cool_down_s`, an ID released less
    than that long ago is taken only if every free ID was: then the one released
    longest ago."""
    LOCK_DIR.mkdir(exist_ok=True)
    if start is None:
        start = DOMAIN_IDS[os.getpid() % len(DOMAIN_IDS)]
    offset = DOMAIN_IDS.index(start) if start in DOMAIN_IDS else 0
    order = [DOMAIN_IDS[(offset + step) % len(DOMAIN_IDS)] for step in range(len(DOMAIN_IDS))]
    recent = time.time() - cool_down_s
    cooling = []
    for domain_id in order:
        if cool_down_s > 0 and _released_at(domain_id) > recent:
            cooling.append(domain_id)
            continue
        if (lock := _try_lock(domain_id)) is not None:
            return domain_id, lock
    for domain_id in sorted(cooling, key=_released_at):
        if (lock := _try_lock(domain_id)) is not None:
            return domain_id, lock
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is taken by another run')


def release_domain_id(lock) -> None:
    """Give up a claimed ID, stamping its file with the time (for the cool-down)."""
    os.utime(lock.name)
    lock.close()
