"""The test harness's own helpers: a child that overruns its wait is stopped and shows where
it was; one that ends in time is left alone."""

import sys

import pytest
from ros_testing import run_aborting_on_overrun, run_or_show_stacks

HANGS = ('import threading, time\n'
         'def park_here():\n'
         '    time.sleep(600)\n'
         'threading.Thread(target=park_here, daemon=True).start()\n'
         'print("started", flush=True)\n'
         'time.sleep(600)\n')


def test_a_child_that_ends_in_time_is_left_alone():
    result, overran = run_aborting_on_overrun(
        [sys.executable, '-c', 'import sys; print("out"); print("err", file=sys.stderr); '
         'sys.exit(3)'], 60)
    assert not overran
    assert (result.returncode, result.stdout, result.stderr) == (3, 'out\n', 'err\n')


def test_an_overrunning_child_is_aborted_with_every_threads_stack():
    result, overran = run_aborting_on_overrun([sys.executable, '-c', HANGS], 2)
    assert overran
    assert result.returncode != 0
    assert result.stdout == 'started\n'  # what it wrote before is kept
    assert 'park_here' in result.stderr  # the other thread's stack, not only the main one's
    assert 'Fatal Python error: Aborted' in result.stderr


def test_run_or_show_stacks_fails_with_the_stacks():
    with pytest.raises(AssertionError, match=r'(?s)did not end within 2 s.*park_here'):
        run_or_show_stacks([sys.executable, '-c', HANGS], 2)
    assert run_or_show_stacks([sys.executable, '-c', 'print(1)'], 60).stdout == '1\n'
