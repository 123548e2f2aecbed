"""Benchmark: the closed loop in lockstep over ROS, and the sample handshake's latency.

Starts the sim (lockstep), planner, delta and controller nodes, enters the eye,
traces the heart, and prints the control periods per wall second (the sim's own
step counter) and the latency of the handshake per sample (request_next_sample out
to the delta that answers it), median and p99, against the target of at least
1,000 control periods per second; once per simulator fidelity (default: ideal and
realistic), with the ratio of each to ideal.

    .venv/bin/python bench/control.py [--seconds 45] [--fidelities ideal,realistic]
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


def measure(fidelity: str, seconds: float):
    """(control periods per wall second, handshake latencies [s]) of one loop."""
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
                ['eyerobot-delta'], ['eyerobot-controller']]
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
        while time.perf_counter() - start < seconds:
            rclpy.spin_once(node, timeout_sec=0.05)
        (t0, s0), (t1, s1) = steps[first], steps[-1]
        rate = (s1 - s0) / (t1 - t0)  # physics steps = control periods at 1 ms each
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
    return rate, latencies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=45.0,
                        help='wall time to measure, per fidelity [s]')
    parser.add_argument('--fidelities', default='ideal,realistic',
                        help='simulator fidelities to measure, comma-separated')
    args = parser.parse_args()
    results = {f: measure(f, args.seconds) for f in args.fidelities.split(',')}
    print(f"{'figure':<56}{'value':>12}")
    for fidelity, (rate, latencies) in results.items():
        print(f"{f'control periods per wall second (lockstep, {fidelity})':<56}{rate:>12.0f}")
        if len(latencies):
            print(f"{f'  samples handshaken ({fidelity})':<56}{len(latencies):>12d}")
            print(f"{f'  handshake latency median [ms] ({fidelity})':<56}"
                  f"{np.median(latencies) * 1e3:>12.3f}")
            print(f"{f'  handshake latency p99 [ms] ({fidelity})':<56}"
                  f"{np.percentile(latencies, 99) * 1e3:>12.3f}")
    print()
    if 'ideal' in results:
        for fidelity, (rate, _) in results.items():
            if fidelity != 'ideal':
                print(f"ratio {fidelity} / ideal control periods: "
                      f"{rate / results['ideal'][0]:.2f}")
    for fidelity, (rate, _) in results.items():
        ratio = rate / TARGET_PERIODS_PER_S
        print(f'ratio to the target of {TARGET_PERIODS_PER_S:.0f} control periods/s '
              f"({fidelity}): {ratio:.2f}x ({'met' if ratio >= 1 else 'NOT MET'})")


if __name__ == '__main__':
    main()
