"""Benchmark: the closed loop in lockstep over ROS, and the sample handshake's latency.

Starts the sim (lockstep), planner, delta and controller nodes, enters the eye,
traces the heart, and prints the control periods per wall second (the sim's own
step counter) and the latency of the handshake per sample (request_next_sample out
to the delta that answers it), median and p99, against the target of at least
1,000 control periods per second, and the CPU time each node spends per period;
once per simulator fidelity (default: ideal and realistic) and executor of the nodes
(default: events and single_threaded), with the ratio of realistic to ideal and to
the loop before the physics (ideal on single_threaded).

    .venv/bin/python bench/control.py [--seconds 30] [--fidelities ideal,realistic]
                                      [--executors events,single_threaded] [--rounds 1]
"""

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

TARGET_PERIODS_PER_S = 1000.0


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process and its descendants so far [s] (from /proc;
    the ROS wheels re-execute Python once at start-up, which keeps the pid)."""
    tick = os.sysconf('SC_CLK_TCK')
    children: dict[int, list[int]] = {}
    for entry in Path('/proc').iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / 'stat').read_text().rsplit(')', 1)[1].split()
            except OSError:
                continue
            children.setdefault(int(fields[1]), []).append(int(entry.name))
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            fields = Path(f'/proc/{p}/stat').read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
        todo.extend(children.get(p, []))
    return total


def measure(fidelity: str, executor: str, seconds: float):
    """(control periods per wall second, handshake latencies [s], CPU time per period
    of each node [s]) of one loop."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus

    from eyerobot_common.graph import DELTA, ENTER_EYE, REQUEST_NEXT_SAMPLE, SIM_STATUS, qos
    from eyerobot_msgs.msg import SampleRequest, TaskDelta
    from eyerobot_msgs.srv import EnterEye

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    bin_dir = Path(sys.executable).parent
    commands = [['eyerobot-sim', '--ros-args', '-p', 'mode:=lockstep',
                 '-p', f'fidelity:={fidelity}'],
                ['eyerobot-planner', '--ros-args', '-p', 'shape:=heart', '-p', 'loops:=20'],
                ['eyerobot-delta', '--ros-args'], ['eyerobot-controller', '--ros-args']]
    commands = [[*command, '-p', f'executor:={executor}'] for command in commands]
    children = [subprocess.Popen([sys.executable, shutil.which(c[0], path=str(bin_dir)), *c[1:]],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                for c in commands]
    rclpy.init()
    node = rclpy.create_node('bench_control')
    depth = 100  # the watcher's history: room while it does not spin
    # The loop rate from the sim's own step counter (sim/status, once a second): a
    # subscriber to measured_js here would load the machine it measures.
    steps, requests, deltas = [], {}, {}

    def on_status(status):
        values = {kv.key: kv.value for kv in status.values}
        steps.append((time.perf_counter(), int(values['steps'])))

    node.create_subscription(DiagnosticStatus, SIM_STATUS.name, on_status,
                             qos(SIM_STATUS, depth))
    node.create_subscription(SampleRequest, REQUEST_NEXT_SAMPLE.name,
                             lambda m: requests.setdefault(m.index, time.perf_counter()),
                             qos(REQUEST_NEXT_SAMPLE, depth))
    node.create_subscription(TaskDelta, DELTA.name,
                             lambda m: deltas.setdefault(m.index, time.perf_counter()),
                             qos(DELTA, depth))
    try:
        enter = node.create_client(EnterEye, ENTER_EYE.name)
        deadline = time.monotonic() + 60
        while not (enter.service_is_ready() and steps):
            if time.monotonic() > deadline:
                raise RuntimeError('the nodes did not come up')
            rclpy.spin_once(node, timeout_sec=0.1)
        future = enter.call_async(EnterEye.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=10)
        first = len(steps)
        start = time.perf_counter()
        while len(steps) == first:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu0 = [cpu_seconds(c.pid) for c in children]
        while time.perf_counter() - start < seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        cpu1 = [cpu_seconds(c.pid) for c in children]
        (t0, s0), (t1, s1) = steps[first], steps[-1]
        rate = (s1 - s0) / (t1 - t0)  # physics steps = control periods at 1 ms each
        # The CPU windows are a status period wider than the steps' (about 1 s in 45).
        periods = steps[-1][1] - steps[first][1]
        cpu = {c[0]: (b - a) / periods for c, a, b in zip(commands, cpu0, cpu1, strict=True)}
        latencies = np.array([deltas[k] - requests[k] for k in requests if k in deltas])
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for child in children:
            child.send_signal(signal.SIGINT)
        for child in children:
            try:
                child.wait(10)
            except subprocess.TimeoutExpired:
                child.kill()
    return rate, latencies, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0,
                        help='wall time to measure, per configuration and round [s]')
    parser.add_argument('--fidelities', default='ideal,realistic',
                        help='simulator fidelities to measure, comma-separated')
    parser.add_argument('--executors', default='events,single_threaded',
                        help="the nodes' executors to measure, comma-separated (events: the "
                             'default; single_threaded: the loop as it was before issue 13 '
                             'with ideal)')
    parser.add_argument('--rounds', type=int, default=1,
                        help='measure every configuration this many times, interleaved (the '
                             'order reversed every other round), and report medians: on a '
                             'shared machine the load drifts over minutes')
    args = parser.parse_args()
    configurations = [(f, e) for e in args.executors.split(',')
                      for f in args.fidelities.split(',')]
    runs = {c: [] for c in configurations}  # per configuration: (rate, latencies, cpu)
    for round_ in range(args.rounds):
        for configuration in (configurations if round_ % 2 == 0 else configurations[::-1]):
            runs[configuration].append(measure(*configuration, args.seconds))
    rates = {c: [r[0] for r in runs[c]] for c in configurations}
    print(f"{'figure':<66}{'value':>10}")
    for configuration in configurations:
        name = ', '.join(configuration)
        rate = float(np.median(rates[configuration]))
        each = ', '.join(f'{r:.0f}' for r in rates[configuration])
        print(f"{f'control periods per wall second (lockstep; {name})':<66}{rate:>10.0f}"
              + (f'   (median of {each})' if args.rounds > 1 else ''))
        for node in runs[configuration][0][2]:
            cpu = float(np.median([r[2][node] for r in runs[configuration]]))
            print(f"{f'  CPU per period [ms], {node}':<66}{cpu * 1e3:>10.3f}")
        latencies = np.concatenate([r[1] for r in runs[configuration]])
        if len(latencies):
            print(f"{'  samples handshaken':<66}{len(latencies):>10d}")
            print(f"{'  handshake latency median [ms]':<66}{np.median(latencies) * 1e3:>10.3f}")
            print(f"{'  handshake latency p99 [ms]':<66}"
                  f"{np.percentile(latencies, 99) * 1e3:>10.3f}")
    print()

    def ratio(a, b) -> None:
        # Round by round: each pair measured in the same round, under about the same load.
        if a in rates and b in rates:
            ratios = [x / y for x, y in zip(rates[a], rates[b], strict=True)]
            each = ', '.join(f'{r:.2f}' for r in ratios)
            print(f"ratio ({', '.join(a)}) / ({', '.join(b)}) control periods: "
                  f"{np.median(ratios):.2f}" + (f' (rounds: {each})' if args.rounds > 1 else ''))

    for fidelity, executor in configurations:
        if fidelity != 'ideal':
            ratio((fidelity, executor), ('ideal', executor))
    # Issue 13's target: the realistic loop no slower than the loop before it (the
    # kinematic simulator, every node on rclpy's default executor).
    today = ('ideal', 'single_threaded')
    for configuration in configurations:
        if configuration[0] == 'realistic' and configuration[1] != today[1]:
            ratio(configuration, today)  # (the same executor's ratio is printed above)
    for configuration in configurations:
        ratio_ = float(np.median(rates[configuration])) / TARGET_PERIODS_PER_S
        print(f'ratio to the target of {TARGET_PERIODS_PER_S:.0f} control periods/s '
              f"({', '.join(configuration)}): {ratio_:.2f}x "
              f"({'met' if ratio_ >= 1 else 'NOT MET'})")


if __name__ == '__main__':
    main()
