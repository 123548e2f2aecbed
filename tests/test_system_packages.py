"""The installer of the packages a test needs (system_packages.installed) waits for another
apt-get or dpkg (the suite of a second clone installing the same browser) instead of
skipping its test with "Unable to acquire the dpkg frontend lock"."""

import fcntl
import os
import shutil
import threading
import time

import pytest
from system_packages import installed

DPKG_FRONTEND_LOCK = '/var/lib/dpkg/lock-frontend'
HELD_S = 2.0


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which('apt-get') is None
                    or not os.path.exists(DPKG_FRONTEND_LOCK),
                    reason='needs root and apt-get (dpkg) to hold and wait for its lock')
def test_a_held_dpkg_lock_is_waited_for_not_a_reason_to_skip():
    # coreutils is always installed: apt-get install of it changes nothing and succeeds once
    # it has the lock; the executable asked for does not exist, so the reason says which
    lock = os.open(DPKG_FRONTEND_LOCK, os.O_RDWR)
    try:
        fcntl.lockf(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as dpkg and apt-get take it
    except OSError:
        os.close(lock)
        pytest.skip('another apt-get or dpkg holds the lock now')
    release = threading.Timer(HELD_S, os.close, (lock,))
    release.start()
    started = time.monotonic()
    try:
        path, why = installed('coreutils', 'eyerobot-no-such-executable')
    finally:
        release.join()
    assert path is None
    assert why == 'apt-get installed coreutils, but none of eyerobot-no-such-executable is ' \
        'on PATH', why
    assert time.monotonic() - started >= HELD_S  # it waited for the lock
