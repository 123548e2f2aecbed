"""The installer of the packages a test needs (system_packages.installed) waits for another
apt-get or dpkg (the suite of a second clone installing the same browser) instead of
skipping its test with "Unable to acquire the dpkg frontend lock"."""

import fcntl
import os
import shutil
import threading
import time

import pytest
from system_packages import LOCK_WAIT_S, installed

DPKG_FRONTEND_LOCK = '/var/lib/dpkg/lock-frontend'
HELD_S = 2.0


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which('apt-get') is None
                    or not os.path.exists(DPKG_FRONTEND_LOCK),
                    reason='needs root and apt-get (dpkg) to hold and wait for its lock')
def test_a_held_dpkg_lock_is_waited_for_not_a_reason_to_skip():
    # coreutils is always installed: apt-get install of it changes nothing and succeeds once
    # it has the lock; the executable asked for does not exist, so the reason says which
    lock = os.open(DPKG_FRONTEND_LOCK, os.O_RDWR)
    deadline = time.monotonic() + LOCK_WAIT_S  # another at work (a second clone's suite
    while True:                                # installing the browser): as long as apt-get
        try:
            fcntl.lockf(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as dpkg and apt-get take it
            break
        except OSError:
            if time.monotonic() > deadline:
                os.close(lock)
                raise AssertionError(f'another apt-get or dpkg held its lock for more '
                                     f'than {LOCK_WAIT_S:g} s') from None
            time.sleep(0.5)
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
