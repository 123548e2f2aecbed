"""`eyerobot-jog`: one manual incremental move (the seed's ManualIncrementalControl).

    eyerobot-jog --dx 0.00002 --dz -0.00001     # metres, in base
    eyerobot-jog --um --dx 20 --dz -10           # the same in micrometres

Publishes one TaskDelta on `manual_delta` (the delta node must run with
source:=manual; if it follows the planner, the jog is refused at once), waits for the
controller to reach or refuse it, prints the outcome, and exits 0 (reached), 1
(refused) or 2 (bad arguments, no move, no answer).
"""

import argparse
import math
import os
import sys
import time

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import ExternalShutdownException

from eyerobot_common import graph
from eyerobot_msgs.msg import ControllerStatus, TaskDelta

from .ctl import Ctl, NoAnswer

UM = 1e-6
DISCOVERY_TIMEOUT_S = 10.0


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='eyerobot-jog', description=__doc__.splitlines()[0])
    for axis in 'xyz':
        parser.add_argument(f'--d{axis}', type=float, default=0.0,
                            help=f'move along base {axis} [m, or um with --um]')
    parser.add_argument('--um', action='store_true', help='the moves are in micrometres')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='give up after this many seconds (wall clock) [s]')
    args = parser.parse_args(argv)
    delta = [args.dx, args.dy, args.dz]
    if not all(math.isfinite(v) for v in delta):
        parser.error('--dx, --dy and --dz must be finite numbers')
    if not any(delta):
        parser.error('no move: give --dx, --dy or --dz (not all 0)')
    if args.um:
        delta = [v * UM for v in delta]
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        parser.error('--timeout must be > 0')
    return delta, args.timeout


def delta_source(node, timeout_s: float) -> str | None:
    """The delta node's `source` parameter (None: it did not answer)."""
    try:
        values = Ctl(node, timeout_s).call(GetParameters, f'{graph.node_name("delta")}/'
                                           'get_parameters',
                                           GetParameters.Request(names=['source'])).values
    except NoAnswer:
        return None
    return (values[0].string_value or None) if values else None


def main(argv=None) -> int:
    delta, timeout_s = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init()
    node = rclpy.create_node('jog')
    # A sequence number unique enough among jog runs: it names this move in the status.
    index = (os.getpid() * 1000 + int(time.time() * 1000)) % (2 ** 32)
    outcome = []

    def on_status(status: ControllerStatus) -> None:
        if status.event_index == index and status.event_source == TaskDelta.SOURCE_MANUAL \
                and status.event != ControllerStatus.EVENT_NONE:
            outcome.append(status)

    publisher = node.create_publisher(TaskDelta, graph.MANUAL_DELTA.name,
                                      graph.qos(graph.MANUAL_DELTA))
    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, on_status,
                             graph.qos(graph.CONTROLLER_STATUS))
    try:
        deadline = time.monotonic() + min(DISCOVERY_TIMEOUT_S, timeout_s)
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                print('eyerobot-jog: nobody listens on manual_delta (is eyerobot-delta running '
                      'with source:=manual?)', file=sys.stderr)
                return 2
            rclpy.spin_once(node, timeout_sec=0.05)
        source = delta_source(node, min(DISCOVERY_TIMEOUT_S, timeout_s))
        if source is not None and source != 'manual':
            print(f'refused: the delta node takes its deltas from the {source} (source '
                  f'{source}), not from jogs; switch it with: eyerobot-ctl param set delta '
                  'source manual')
            return 1
        message = TaskDelta(index=index, source=TaskDelta.SOURCE_MANUAL)
        message.header.stamp = node.get_clock().now().to_msg()
        message.header.frame_id = graph.BASE_FRAME
        message.delta.x, message.delta.y, message.delta.z = delta
        publisher.publish(message)
        deadline = time.monotonic() + timeout_s
        while not outcome and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not outcome:
            print(f'eyerobot-jog: no answer from the controller within {timeout_s} s',
                  file=sys.stderr)
            return 2
        status = outcome[0]
        moved = ', '.join(f'{v / UM:+.3f}' for v in delta)
        if status.event == ControllerStatus.EVENT_REACHED:
            print(f'reached: moved ({moved}) um in base; tip error {status.tip_error / UM:.3f} um')
            return 0
        print(f'refused: {status.text}')
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
