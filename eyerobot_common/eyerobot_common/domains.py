"""Claiming a ROS_DOMAIN_ID of one's own on this machine.

A test run or a demo takes the first domain ID that no other process of ours
holds, by an exclusive lock on a file per ID under the temp directory; the lock
lives as long as the returned file object (i.e. the claiming process).
"""

import fcntl
import os
import tempfile
from pathlib import Path

# IDs 1..101 give UDP ports clear of Linux's ephemeral range; 0, everyone's default,
# is left alone.
DOMAIN_IDS = range(1, 102)
LOCK_DIR = Path(tempfile.gettempdir()) / 'eyerobot-ros-domain-locks'


def claim_domain_id():
    """(domain id, lock file): the first free ID, starting at a PID-dependent offset."""
    LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    for step in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + step) % len(DOMAIN_IDS)]
        lock = open(LOCK_DIR / f'{domain_id}.lock', 'w')  # noqa: SIM115 (held: the lock)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is taken by another run')
