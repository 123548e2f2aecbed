"""Test isolation for every test process of the repository (and its children).

Each pytest run claims a ROS_DOMAIN_ID of its own, held by an exclusive file lock
for as long as the run lasts, so that two runs on one machine (two developers,
CI beside a session) never hear each other. Discovery stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Both go into os.environ before any
test starts, so rclpy in this process and every child process started by a test
inherit them.
"""

import fcntl
import os
import tempfile
from pathlib import Path

from hypothesis import settings

# Property tests check results, never time: no per-example deadline (the machines
# are shared and noisy; speed is measured in bench/).
settings.register_profile('eyerobot', deadline=None, print_blob=True)
settings.load_profile('eyerobot')

# Domain IDs 1..101 map to UDP ports that never collide with Linux's ephemeral
# range (ROS 2 "domain ID" concept page); 0 is everyone's default and is left alone.
_DOMAIN_IDS = range(1, 102)
_LOCK_DIR = Path(tempfile.gettempdir()) / 'eyerobot-ros-domain-locks'
_held_lock = None


def _claim_domain_id() -> int:
    """Take the first free domain ID, starting at a PID-dependent offset."""
    global _held_lock
    _LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(_DOMAIN_IDS)
    for step in range(len(_DOMAIN_IDS)):
        domain_id = _DOMAIN_IDS[(start + step) % len(_DOMAIN_IDS)]
        lock = open(_LOCK_DIR / f'{domain_id}.lock', 'w')  # held open: the lock lives with the file
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        _held_lock = lock
        return domain_id
    raise RuntimeError(f'every ROS_DOMAIN_ID in {_DOMAIN_IDS} is taken by another test run')


def pytest_configure(config):
    os.environ['ROS_DOMAIN_ID'] = str(_claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated in Jazzy; the range above rules


def pytest_report_header(config):
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )
