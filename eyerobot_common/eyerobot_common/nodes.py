"""The one main of every eyerobot node: init, spin until Ctrl-C or SIGTERM, shut down.

Every node spins the executor its `executor` parameter names (parameters.executor(),
in every node's table, so a bad value is refused before anything starts):

- `events` (default): rclpy's EventsExecutor (rclpy.experimental, a C++ event queue).
  In the loop it halves the controller's CPU time per period and takes a quarter off
  the simulator's (bench/control.py). Its `spin()` is not used: in rclpy 7.1.6 it
  runs no timer and ignores SIGTERM (checked on this stack); `spin_once` with a
  timeout, in a loop until the context shuts down, does both.
- `single_threaded`: rclpy's default SingleThreadedExecutor, the fallback.
"""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from .parameters import EVENTS_EXECUTOR as EVENTS
from .parameters import executor as executor_parameter

# How long one spin_once of the events executor waits for work [s]: the longest a
# shutdown waits to be seen (a signal also wakes the executor).
EVENTS_SPIN_TIMEOUT_S = 0.1


def make_executor(kind: str):
    if kind == EVENTS:
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def spin(node, kind: str) -> None:
    """Spin `node` on the executor `kind` until the context shuts down."""
    executor = make_executor(kind)
    executor.add_node(node)
    try:
        if kind == EVENTS:
            while rclpy.ok(context=node.context):
                executor.spin_once(timeout_sec=EVENTS_SPIN_TIMEOUT_S)
        else:
            executor.spin()
    finally:
        executor.remove_node(node)


def run_node(make_node, program: str, args=None, before_destroy=None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or SIGTERM, shut down.

    A ValueError while building (a bad parameter or file; ParameterError is one) is
    printed as one line `<program>: <message>` and exits with code 2.
    `before_destroy(node)` runs before the node is destroyed, also after a signal
    (the recorder closes its bag there).
    """
    rclpy.init(args=args)  # rclpy turns SIGINT and SIGTERM into a shutdown
    node = None
    try:
        node = make_node()
        spin(node, node.get_parameter(executor_parameter().name).value)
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
