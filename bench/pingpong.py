"""Benchmark: the transport's limit for the lockstep loop, a two-process rclpy ping-pong.

The loop's own exchange without its work: a ping process publishes a
sensor_msgs/JointState of six positions on servo_jp, an echo process answers each
from its callback with one on measured_js (six positions and six velocities, as the
simulator sends), and the ping process sends the next from its callback; the topics'
names and QoS are the graph's (graph.SERVO_JP, graph.MEASURED_JS). Each side is a
process of its own under this interpreter, spun as the nodes are
(eyerobot_common.nodes: the echo by run_node, the ping by nodes.spin), with localhost
discovery in a ROS_DOMAIN_ID of the run's own. The messages are built once and only
their stamp (the round trip's number) changes: what is left is rclpy and the DDS.

Prints, per executor of both sides (events: rclpy's EventsExecutor, the nodes'
default; single_threaded: rclpy's default SingleThreadedExecutor), the round trips per
second, the round-trip latency median and p99, and each side's CPU time per round
trip. bench/control.py measures the same in its run and holds the loop to it.

    .venv/bin/python bench/pingpong.py [--seconds 5] [--executors events,single_threaded]
                                       [--rounds 1]

(`--role echo` and `--role ping` are the two sides, started by the benchmark.)
"""

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from _processes import claim_domain, cpu_seconds, require_venv, start, stop

HERE = str(Path(__file__).resolve())

PROGRAM = 'bench/pingpong.py'
WARMUP_ROUND_TRIPS = 500  # before the window: caches, the DDS's first allocations
RESEND_AFTER_S = 1.0      # a ping (or its answer) not matched yet is sent again
COME_UP_S = 60.0          # the longest wait for the first answer [s]
WATCH_PERIOD_S = 0.1      # the ping's timer (the controller's watch has the same period)


def _sequence(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _stamp(message, sequence: int) -> None:
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(sequence, 1_000_000_000)


def echo_main(args) -> None:
    """The echo side: measured_js back for every servo_jp, from the callback."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from eyerobot_common import graph
    from eyerobot_common.nodes import run_node
    from eyerobot_common.parameters import declare_parameters
    from eyerobot_common.schema import shared
    from eyerobot_kinematics import ACTUATOR_NAMES

    # The node main checks the arguments against its module's table (the executor's).
    global PARAMETERS
    PARAMETERS = (shared('executor'),)

    class EchoNode(Node):
        def __init__(self):
            super().__init__('bench_pingpong_echo')
            declare_parameters(self, PARAMETERS)
            self.reply = JointState(name=list(ACTUATOR_NAMES), position=[0.0] * 6,
                                    velocity=[0.0] * 6)
            self.publisher = self.create_publisher(JointState, graph.MEASURED_JS.name,
                                                   graph.qos(graph.MEASURED_JS))
            self.create_subscription(JointState, graph.SERVO_JP.name, self.on_ping,
                                     graph.qos(graph.SERVO_JP))

        def on_ping(self, message: JointState) -> None:
            self.reply.header = message.header
            self.reply.position = message.position
            self.publisher.publish(self.reply)

    # As sys.argv: the program first (run_node and rclpy.init skip it).
    run_node(EchoNode, f'{PROGRAM} --role echo',
             [PROGRAM, '--ros-args', '-p', f'executor:={args.executor}'])


def ping_main(args) -> None:
    """The ping side: WARMUP_ROUND_TRIPS, then round trips for `args.seconds`; prints one
    line of JSON (the figures) on stdout."""
    import numpy as np
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from eyerobot_common import graph
    from eyerobot_common.nodes import spin
    from eyerobot_kinematics import ACTUATOR_NAMES

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bench_pingpong_ping')
    stop_spin = threading.Event()
    publisher = node.create_publisher(JointState, graph.SERVO_JP.name, graph.qos(graph.SERVO_JP))
    ping = JointState(name=list(ACTUATOR_NAMES), position=[0.0] * 6)
    state = {'sequence': 0, 'sent': 0.0, 'resent': 0, 'start': None, 'end': None}
    latencies = []  # of the round trips sent after the window opened [s]
    cpu = {}

    def send() -> None:
        _stamp(ping, state['sequence'])
        state['sent'] = time.perf_counter()
        publisher.publish(ping)

    def on_answer(message: JointState) -> None:
        now = time.perf_counter()
        if _sequence(message.header.stamp) != state['sequence']:
            return  # the answer to a ping sent again
        if state['start'] is not None:
            latencies.append(now - state['sent'])
            if now - state['start'] >= args.seconds:
                state['end'] = now
                cpu['ping_end'], cpu['echo_end'] = cpu_seconds(os.getpid()), \
                    cpu_seconds(args.echo_pid)
                stop_spin.set()
                return
        state['sequence'] += 1
        if state['start'] is None and state['sequence'] == WARMUP_ROUND_TRIPS:
            cpu['ping_start'], cpu['echo_start'] = cpu_seconds(os.getpid()), \
                cpu_seconds(args.echo_pid)
            state['start'] = time.perf_counter()
        send()

    def on_watch() -> None:
        # Until the sides are matched a ping or its answer may go nowhere: send it again.
        if time.perf_counter() - state['sent'] >= RESEND_AFTER_S:
            if state['sequence'] > 0:
                state['resent'] += 1
            send()

    node.create_subscription(JointState, graph.MEASURED_JS.name, on_answer,
                             graph.qos(graph.MEASURED_JS))
    node.create_timer(WATCH_PERIOD_S, on_watch)
    send()
    try:
        spin(node, args.executor, stop_spin)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    elapsed = state['end'] - state['start']
    result = {'executor': args.executor, 'round_trips': len(latencies), 'seconds': elapsed,
              'round_trips_per_s': len(latencies) / elapsed,
              'median_s': float(np.median(latencies)),
              'p99_s': float(np.percentile(latencies, 99)),
              'resent': state['resent'],
              'cpu_ping_s': (cpu['ping_end'] - cpu['ping_start']) / len(latencies),
              'cpu_echo_s': (cpu['echo_end'] - cpu['echo_start']) / len(latencies)}
    print(json.dumps(result), flush=True)


def measure(executor: str, seconds: float) -> dict:
    """One ping-pong on `executor` (both sides) for `seconds` after the warm-up: the ping
    side's figures (round_trips_per_s, median_s, p99_s, cpu_ping_s, cpu_echo_s per round
    trip, ...). Needs ROS_DOMAIN_ID in os.environ (claim_domain)."""
    echo = start([sys.executable, HERE, '--role', 'echo', '--executor', executor])
    processes = [echo]
    try:
        ping = start([sys.executable, HERE, '--role', 'ping', '--executor', executor,
                      '--seconds', str(seconds), '--echo-pid', str(echo.pid)],
                     stdout=subprocess.PIPE)
        processes.append(ping)
        try:
            out, _ = ping.communicate(timeout=COME_UP_S + 10 * seconds)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f'ping-pong ({executor}): no result within '
                               f'{COME_UP_S + 10 * seconds:.0f} s') from None
        if ping.returncode != 0 or not out.strip():
            raise RuntimeError(f'ping-pong ({executor}): the ping side ended with '
                               f'{ping.returncode} and no result (echo: {echo.poll()})')
        return json.loads(out.decode().strip().splitlines()[-1])
    finally:
        stop(processes)


def print_figures(results: dict, width: int = 66) -> None:
    """The table's rows of `results` ({executor: [measure(), ...] per round}): medians."""
    import numpy as np
    for executor, runs in results.items():
        def median(key, runs=runs):
            return float(np.median([r[key] for r in runs]))
        each = ', '.join(f"{r['round_trips_per_s']:.0f}" for r in runs)
        print(f"{f'ping-pong round trips per second ({executor})':<{width}}"
              f"{median('round_trips_per_s'):>10.0f}"
              + (f'   (median of {each})' if len(runs) > 1 else ''))
        print(f"{'  round trip median [ms]':<{width}}{median('median_s') * 1e3:>10.3f}")
        print(f"{'  round trip p99 [ms]':<{width}}{median('p99_s') * 1e3:>10.3f}")
        print(f"{'  CPU per round trip [ms], ping side':<{width}}"
              f"{median('cpu_ping_s') * 1e3:>10.3f}")
        print(f"{'  CPU per round trip [ms], echo side':<{width}}"
              f"{median('cpu_echo_s') * 1e3:>10.3f}")
        resent = sum(r['resent'] for r in runs)
        if resent:
            print(f"{'  pings sent again after 1 s (lost?)':<{width}}{resent:>10d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0,
                        help='wall time to measure per executor and round, after '
                             f'{WARMUP_ROUND_TRIPS} round trips of warm-up (default 5 s)')
    parser.add_argument('--executors', default='events,single_threaded',
                        help='executors to measure, comma-separated (default '
                             'events,single_threaded)')
    parser.add_argument('--rounds', type=int, default=1,
                        help='measure every executor this many times, interleaved, and '
                             'report medians (default 1)')
    parser.add_argument('--role', choices=('benchmark', 'echo', 'ping'), default='benchmark',
                        help='which side this process is (default benchmark: start both)')
    parser.add_argument('--executor', default='events', help=argparse.SUPPRESS)
    parser.add_argument('--echo-pid', type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == 'echo':
        echo_main(args)
        return
    if args.role == 'ping':
        ping_main(args)
        return
    require_venv(PROGRAM)
    import numpy as np
    _lock = claim_domain()  # held while the run lasts
    executors = args.executors.split(',')
    results = {e: [] for e in executors}
    for round_ in range(args.rounds):
        for executor in (executors if round_ % 2 == 0 else executors[::-1]):
            results[executor].append(measure(executor, args.seconds))
    print(f"{'figure':<66}{'value':>10}")
    print_figures(results)
    if len(executors) > 1:
        print()
        rates = {e: float(np.median([r['round_trips_per_s'] for r in results[e]]))
                 for e in executors}
        for executor in executors[1:]:
            print(f'ratio ({executors[0]}) / ({executor}) ping-pong round trips: '
                  f'{rates[executors[0]] / rates[executor]:.2f}')


if __name__ == '__main__':
    main()
