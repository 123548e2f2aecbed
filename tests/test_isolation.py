"""Each test run, and each test file in it, talks on its own ROS domain, on this machine
only; a test file leaves no process behind."""

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import rclpy
from ros_testing import EXIT_TIMEOUT_S, PEERS_DIR, STARTUP_TIMEOUT_S, ChildProcess, spin_until
from std_msgs.msg import String

LISTEN_AFTER_FIRST_S = 3.0  # 60 messages of the heard talker: time enough to hear the other


def test_this_process_is_isolated():
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 101
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in os.environ


def test_child_processes_inherit_the_isolation():
    code = ('import os; print(os.environ["ROS_DOMAIN_ID"], '
            'os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])')
    with ChildProcess(['-c', code]) as child:
        assert child.proc.wait(EXIT_TIMEOUT_S) == 0, child.output()
        last_line = child.output().strip().splitlines()[-1]
    assert last_line == f"{os.environ['ROS_DOMAIN_ID']} LOCALHOST"


@pytest.mark.ros
def test_a_talker_on_another_domain_is_not_heard():
    topic = f'/isolation_probe_{os.getpid()}'
    own_domain = int(os.environ['ROS_DOMAIN_ID'])
    other_env = dict(os.environ, ROS_DOMAIN_ID=str(own_domain % 101 + 1))
    heard = []
    rclpy.init()
    node = rclpy.create_node('isolation_listener')
    node.create_subscription(String, topic, lambda m: heard.append(m.data), 10)
    try:
        with ChildProcess([str(PEERS_DIR / 'talker.py'), topic, 'same-domain']) as same, \
                ChildProcess([str(PEERS_DIR / 'talker.py'), topic, 'other-domain'],
                             env=other_env) as other:
            spin_until(node, lambda: 'same-domain' in heard, STARTUP_TIMEOUT_S,
                       'the talker on this domain')
            heard_before = len(heard)
            spin_until_time = node.get_clock().now().nanoseconds + LISTEN_AFTER_FIRST_S * 1e9
            spin_until(node, lambda: node.get_clock().now().nanoseconds > spin_until_time,
                       LISTEN_AFTER_FIRST_S + 5.0, 'the listening window')
            assert other.proc.poll() is None, other.output()
            assert same.proc.poll() is None, same.output()
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert len(heard) > heard_before, 'the talker on this domain went quiet'
    assert 'other-domain' not in heard


LEAVES_A_CHILD = '''
import os, signal, subprocess, sys
def test_leave_a_child_behind():
    child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
    # The child takes SIGINT (the run itself was started with it ignored).
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    ignored = [line for line in open(f'/proc/{child.pid}/status') if line.startswith('SigIgn')]
    assert not int(ignored[0].split()[1], 16) & (1 << (signal.SIGINT - 1)), ignored
    with open(os.environ['RECORD'], 'a') as record:
        record.write(f"{child.pid} {os.environ['ROS_DOMAIN_ID']}\\n")
'''


def test_each_test_file_has_a_domain_of_its_own_and_leaves_no_process_behind(tmp_path):
    """conftest.py, in a pytest run of two files whose tests each leave a process running:
    each file talked on another domain, and each process was killed when its file ended,
    with a warning that says so. The run is started as a shell starts a background job,
    with SIGINT ignored: its children take SIGINT all the same."""
    for name in ('test_first_file.py', 'test_second_file.py'):
        (tmp_path / name).write_text(LEAVES_A_CHILD)
    record = tmp_path / 'record'
    root = Path(__file__).parent.parent
    result = subprocess.run(
        [sys.executable, '-m', 'pytest', '-p', 'conftest', '--rootdir', str(root), '-p',
         'no:cacheprovider', '-p', 'no:xdist', '-q', str(tmp_path)],
        capture_output=True, text=True, timeout=EXIT_TIMEOUT_S, cwd=tmp_path,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        env=dict(os.environ, RECORD=str(record),
                 PYTHONPATH=os.pathsep.join([str(root), os.environ.get('PYTHONPATH', '')])))
    assert result.returncode == 0, result.stdout + result.stderr
    children = [line.split() for line in record.read_text().splitlines()]
    assert len(children) == 2
    (first_pid, first_domain), (second_pid, second_domain) = children
    assert len({first_domain, second_domain, os.environ['ROS_DOMAIN_ID']}) == 3
    for pid in (first_pid, second_pid):
        assert f'killed 1 process(es) its tests left running: {pid} ' in result.stdout
        state = Path(f'/proc/{pid}/stat')
        assert not state.exists() or state.read_text().split()[2] in 'ZX', 'still running'


def test_a_process_caught_in_the_midst_of_its_exec_is_still_found(monkeypatch):
    """Right after subprocess.Popen returns, the child's /proc/PID/environ can read empty
    (the kernel closes the exec's pipe before it sets the new program's environment up; a
    third of 300 reads here): the scan at a file's end must not take it for unmarked. The
    first read of the child is made empty, as in that moment."""
    import conftest

    mark = f'exec-window-{os.getpid()}'
    with subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'],
                          env=dict(os.environ, **{conftest.FILE_MARK: mark})) as child:
        try:
            real, reads = conftest._environment, Counter()

            def first_read_empty(pid):
                reads[pid] += 1
                return b'' if pid == child.pid and reads[pid] == 1 else real(pid)

            monkeypatch.setattr(conftest, '_environment', first_read_empty)
            assert conftest._processes_marked(mark) == [child.pid]
            assert reads[child.pid] >= 2
        finally:
            child.kill()


def test_a_process_without_an_environment_delays_the_scan_only_briefly():
    """A process started with no environment at all reads as empty for good: the scan waits
    for it at most EXEC_SETTLE_S, not for its end, and does not take it for marked."""
    import conftest

    with subprocess.Popen(['/usr/bin/env', '-i', 'sleep', '60']) as child:
        try:
            time.sleep(0.5)  # its exec done: the environment it has is an empty one
            assert conftest._environment(child.pid) == b''
            assert conftest._processes_marked(f'nobody-{os.getpid()}') == []
            assert child.poll() is None
        finally:
            child.kill()
