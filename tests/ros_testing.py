"""Helpers for the tests that start ROS 2 nodes: child processes, spinning, messages.

Every child process inherits the test run's ROS_DOMAIN_ID and localhost-only
discovery from the environment (see the repository's conftest.py). Every wait
here has a deadline: a test that cannot get what it waits for fails, it never hangs.
"""

import importlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from rosidl_parser import definition

TESTS_DIR = Path(__file__).parent
PEERS_DIR = TESTS_DIR / 'peers'

# How long a test waits for a process to start and be heard (Python, rclpy, discovery,
# a node's first message): on the 2-core machines another suite may share, two suites
# side by side took more than 30 s for it (issue 19). A wait costs nothing when what it
# waits for comes; it only bounds a failure. Every test file waits with this one.
STARTUP_TIMEOUT_S = 180.0
# ... and for one to end once told to (a clean shutdown: its bag closed, its nodes ended),
# or, started to be refused, to start and refuse.
EXIT_TIMEOUT_S = 120.0


class ChildProcess:
    """A Python child process whose output is kept in a file, stopped on exit.

    It runs this test run's interpreter with the test helpers importable; `env`
    (default: this process's environment) is extended, never replaced. `prefix` runs it
    through another command that then runs the interpreter in its place, such as
    `ip netns exec NAME` (a network namespace: another machine on the network).
    It leads a process group of its own, and `stop` ends the whole group: what it
    started (a launcher's nodes) does not outlive it, also when it had to be killed.
    """

    def __init__(self, args: list[str], env: dict[str, str] | None = None,
                 prefix: tuple[str, ...] = ()):
        env = dict(os.environ if env is None else env)
        env['PYTHONPATH'] = os.pathsep.join(
            p for p in (str(TESTS_DIR), env.get('PYTHONPATH', '')) if p)
        self._log = tempfile.TemporaryFile(mode='w+', encoding='utf-8')
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, *args], stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, env=env, text=True, start_new_session=True)

    def output(self) -> str:
        self._log.flush()
        self._log.seek(0)
        return self._log.read()

    def stop(self, timeout_s: float = EXIT_TIMEOUT_S) -> int:
        """SIGINT (a clean shutdown), then SIGKILL if it has not exited in time; then
        SIGKILL to what is left of its process group."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass  # the group is gone
        return self.proc.returncode

    def __enter__(self) -> 'ChildProcess':
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
        self._log.close()


def run_aborting_on_overrun(args: list[str], timeout_s: float,
                            env: dict[str, str] | None = None,
                            **kwargs) -> tuple[subprocess.CompletedProcess, bool]:
    """`args` run with text output captured and stdin closed, and whether it overran: if it
    has not ended within `timeout_s`, it gets SIGABRT, and Python's faulthandler (switched on
    in its environment) prints where each of its threads was to its stderr, which the result
    holds (with whatever it wrote before). Killed if even that does not end it."""
    env = dict(os.environ if env is None else env, PYTHONFAULTHANDLER='1')
    child = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL, env=env, **kwargs)
    overran = False
    try:
        out, err = child.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        overran = True
        child.send_signal(signal.SIGABRT)
        try:
            out, err = child.communicate(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            child.kill()
            out, err = child.communicate()
    return subprocess.CompletedProcess(args, child.returncode, out, err), overran


def run_or_show_stacks(args: list[str], timeout_s: float, env: dict[str, str] | None = None,
                       **kwargs) -> subprocess.CompletedProcess:
    """`subprocess.run(args)` with text output captured and stdin closed; if it has not
    ended within `timeout_s`, the test fails with its threads' stacks instead of a bare
    timeout (run_aborting_on_overrun)."""
    result, overran = run_aborting_on_overrun(args, timeout_s, env, **kwargs)
    if overran:
        raise AssertionError(f'{" ".join(args)} did not end within {timeout_s:g} s; its '
                             f'stacks:\n{result.stderr[-8000:]}\nits output:\n'
                             f'{result.stdout[-2000:]}')
    return result


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (for a server a test starts)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def spin_until(node, predicate: Callable[[], bool], timeout_s: float,
               what: str = 'condition') -> None:
    """Spin `node` until `predicate()` is true; fail with `what` after `timeout_s`."""
    import rclpy

    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')
        rclpy.spin_once(node, timeout_sec=0.05)


# Distinct, non-default values for every field, so that a field dropped or
# mixed up on the way shows as a difference. The strings are not ASCII on purpose.
def _basic_value(typename: str, seed: int):
    if typename == 'boolean':
        return True  # the default is False
    if typename in ('float', 'double'):
        return 0.25 + seed  # exact in float32 too
    if typename in ('octet', 'char'):
        return bytes([seed % 256]) if typename == 'octet' else chr(65 + seed % 26)
    if typename.startswith('int') or typename.startswith('uint'):
        return 1 + seed % 100
    raise NotImplementedError(f'no sample value for basic type {typename!r}')


def _sample_value(slot_type, seed: int):
    if isinstance(slot_type, definition.BasicType):
        return _basic_value(slot_type.typename, seed)
    if isinstance(slot_type, definition.AbstractGenericString):
        return f'eyerobot µm {seed}'
    if isinstance(slot_type, definition.NamespacedType):
        module = importlib.import_module('.'.join(slot_type.namespaces))
        return sample_message(getattr(module, slot_type.name), seed)
    if isinstance(slot_type, definition.AbstractNestedType):
        size = slot_type.size if isinstance(slot_type, definition.Array) else 2
        return [_sample_value(slot_type.value_type, seed + 7 * i) for i in range(1, size + 1)]
    raise NotImplementedError(f'no sample value for {slot_type!r}')


def sample_message(message_class, seed: int = 1):
    """An instance of `message_class` with every field set to a distinct value."""
    message = message_class()
    fields = message_class.get_fields_and_field_types()
    for i, (name, slot_type) in enumerate(zip(fields, message_class.SLOT_TYPES, strict=True)):
        setattr(message, name, _sample_value(slot_type, seed + 11 * i))
    return message


def message_classes(module) -> dict[str, type]:
    """The message classes that a generated `<pkg>.msg` module exports, by name."""
    return {name: cls for name, cls in vars(module).items()
            if not name.startswith('_') and hasattr(cls, 'get_fields_and_field_types')}


def service_classes(module) -> dict[str, type]:
    """The service classes (with Request and Response) of a generated `<pkg>.srv` module."""
    return {name: cls for name, cls in vars(module).items()
            if not name.startswith('_') and hasattr(cls, 'Request') and hasattr(cls, 'Response')}
