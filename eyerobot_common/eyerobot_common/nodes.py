"""The one main of every eyerobot node: init, spin until Ctrl-C or SIGTERM, shut down.

Every node spins the executor its `executor` parameter names: `events` (default,
rclpy's EventsExecutor, by `spin_once` in a loop) or `single_threaded` (rclpy's
default, the fallback). SIGINT and SIGTERM end the spin loop between callbacks, never
inside one: rclpy's own signal handlers are not installed. Why: docs/architecture.md,
"Processes".
"""

import signal
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from .node_args import NodeArgumentError, check_arguments, usage, wants_help
from .parameters import EVENTS_EXECUTOR as EVENTS
from .runs import RUN_ID, RunWatch

# How long one spin_once of the events executor waits for work [s]: the longest a
# shutdown waits to be seen (a signal also wakes the executor).
EVENTS_SPIN_TIMEOUT_S = 0.1


def make_executor(kind: str):
    if kind == EVENTS:
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def spin(node, kind: str, stop: threading.Event | None = None) -> None:
    """Spin `node` on the executor `kind` until `stop` is set or the context shuts down."""
    stop = stop or threading.Event()
    executor = make_executor(kind)
    executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=EVENTS_SPIN_TIMEOUT_S)
    finally:
        executor.remove_node(node)


# How often wait_for_service looks for the server [s].
SERVICE_POLL_S = 0.05


def wait_for_service(client, timeout_s: float) -> bool:
    """Whether `client`'s server is there within `timeout_s` of wall clock.

    rclpy's `Client.wait_for_service` counts only its own sleeps (0.25 s each) against the
    timeout, not the time each check of the graph takes or the process waits for the CPU:
    on a loaded machine its wait lasts longer than asked, without a bound
    (eyerobot_common/test/test_nodes.py); this one keeps to the clock."""
    deadline = time.monotonic() + timeout_s
    while not client.service_is_ready():
        left = deadline - time.monotonic()
        if left <= 0 or not client.context.ok():
            return False
        time.sleep(min(SERVICE_POLL_S, left))
    return True


def _stop_on_signals(stop: threading.Event) -> None:
    """SIGTERM, and SIGINT unless it was ignored at start, set `stop`."""
    def request(_signum, _frame) -> None:
        stop.set()
    signal.signal(signal.SIGTERM, request)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, request)


def run_node(make_node, program: str, args=None, before_destroy=None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or SIGTERM, shut down.

    `--help` prints the usage, the first paragraph of the node module's docstring and its
    PARAMETERS table (exit 0); an argument the node does not take, or a ValueError while
    building it (ParameterError is one), is one line `<program>: <message>` and exit 2.
    `before_destroy(node)` runs before the node is destroyed, also after a signal. A node
    whose table has `run_id` gets `node.run_watch` (eyerobot_common.runs), which calls its
    `on_foreign_run(text)`, if it has one.
    """
    module = sys.modules[make_node.__module__]
    table = getattr(module, 'PARAMETERS', ())
    argv = list(sys.argv if args is None else args)[1:]
    if wants_help(argv):
        print(usage(program, (module.__doc__ or '').split('\n\n')[0], table))
        raise SystemExit(0)
    try:
        check_arguments(argv, table)
    except NodeArgumentError as error:
        print(f'{program}: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    _stop_on_signals(stop)
    node = None
    try:
        node = make_node()
        if node.has_parameter(RUN_ID.name):
            node.run_watch = RunWatch(node, node.get_parameter(RUN_ID.name).value,
                                      getattr(node, 'on_foreign_run', None))
        spin(node, node.get_parameter('executor').value, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as error:
        if not rclpy.ok():
            # A signal shut the context down while the node was being built or was in a
            # callback: rclpy raises there ("context is invalid"). That is the stop asked
            # for, not a failure.
            pass
        elif isinstance(error, ValueError):
            print(f'{program}: {error}', file=sys.stderr)
            raise SystemExit(2) from None
        else:
            raise
    finally:
        if node is not None:
            if before_destroy is not None:
                before_destroy(node)
            node.destroy_node()
        rclpy.try_shutdown()
