"""Benchmark: the simulator core's physics rate and the lockstep round trip over ROS.

Prints physics steps per second of the core (EyeRobotSim.step) at each fidelity
(ideal, dynamic, realistic: the needle through the trocar, the actuators moving),
the ratios to ideal and to the target of 5,000 realistic steps per second, and
lockstep round trips per second over ROS 2 (a servo_jp out, the measured_js back)
with the sim node in its own process, against the target of 1,000 per second.

    .venv/bin/python bench/sim.py [--steps 20000] [--round-trips 5000]

Uses localhost discovery and ROS_DOMAIN_ID from the environment (default 0):
set another ROS_DOMAIN_ID if other ROS 2 nodes run on this machine.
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

TARGET_ROUND_TRIPS_PER_S = 1000.0
TARGET_REALISTIC_STEPS_PER_S = 5000.0
REPEATS = 3


def physics_rate(steps: int, fidelity: str) -> float:
    """Physics steps per second of the core, best of REPEATS, with the needle through the
    trocar moving to a point 1 mm away in the shape plane (the piezos stepping, the
    needle in the trocar)."""
    from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse
    from eyerobot_sim.simulator import EyeRobotSim

    scene = default_scene()
    start = joints_to_actuators(rcm_inverse(scene.shape_centre, scene.rcm_point))
    away = scene.plane_to_base([1e-3, 0.0])  # 1 mm from the shape centre, in its plane
    target = joints_to_actuators(rcm_inverse(away, scene.rcm_point))
    with EyeRobotSim(fidelity=fidelity) as sim:
        best = 0.0
        for _ in range(REPEATS):
            sim.reset(start)
            sim.set_targets(target)
            begin = time.perf_counter()
            sim.step(steps)
            best = max(best, steps / (time.perf_counter() - begin))
        return best


def lockstep_round_trips(count: int) -> tuple[float, float, float]:
    """(round trips per second, median and p99 round-trip time [s])."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from eyerobot_common.graph import MEASURED_JS, SERVO_JP, qos
    from eyerobot_kinematics import ACTUATOR_NAMES

    script = shutil.which('eyerobot-sim', path=str(Path(sys.executable).parent))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    sim = subprocess.Popen([sys.executable, script, '--ros-args', '-p', 'timing:=lockstep',
                            '-p', 'fidelity:=ideal'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_lockstep_client')
    replies, last_stamp = [], []
    publisher = node.create_publisher(JointState, SERVO_JP.name, qos(SERVO_JP))

    def on_state(state: JointState) -> None:
        replies.append(time.perf_counter())
        last_stamp.append(state.header.stamp)
        message.header.stamp = state.header.stamp

    node.create_subscription(JointState, MEASURED_JS.name, on_state, qos(MEASURED_JS))
    message = JointState(name=list(ACTUATOR_NAMES), position=[0.0] * 6)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + 60
        while not (publisher.get_subscription_count() and replies):
            if time.monotonic() > deadline or sim.poll() is not None:
                raise RuntimeError('the sim node did not come up')
            executor.spin_once(timeout_sec=0.1)
        sent = []  # each command answers the newest state (on_state stamps it)
        start = time.perf_counter()
        for i in range(count):
            have = len(replies)
            message.position[4] = i * 1e-7
            sent.append(time.perf_counter())
            publisher.publish(message)
            while len(replies) == have:
                executor.spin_once(timeout_sec=1.0)
        elapsed = time.perf_counter() - start
        latencies = np.array(replies[-count:]) - np.array(sent)
        return count / elapsed, float(np.median(latencies)), float(np.percentile(latencies, 99))
    finally:
        node.destroy_node()
        rclpy.shutdown()
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(10)
        except subprocess.TimeoutExpired:
            sim.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--round-trips', type=int, default=5000)
    args = parser.parse_args()
    rates = {fidelity: physics_rate(args.steps, fidelity)
             for fidelity in ('ideal', 'dynamic', 'realistic')}
    trips, median, p99 = lockstep_round_trips(args.round_trips)
    ratio = trips / TARGET_ROUND_TRIPS_PER_S
    print(f"{'figure':<52}{'value':>14}")
    for fidelity, rate in rates.items():
        print(f"{f'physics steps per second, {fidelity} (core, best of 3)':<52}{rate:>14.0f}")
    print(f"{'lockstep round trips per second (ROS, ideal)':<52}{trips:>14.0f}")
    print(f"{'round trip median [ms]':<52}{median * 1e3:>14.3f}")
    print(f"{'round trip p99 [ms]':<52}{p99 * 1e3:>14.3f}")
    print()
    for fidelity in ('dynamic', 'realistic'):
        print(f"ratio {fidelity} / ideal physics steps: {rates[fidelity] / rates['ideal']:.2f}")
    realistic = rates['realistic'] / TARGET_REALISTIC_STEPS_PER_S
    print(f'ratio to the target of {TARGET_REALISTIC_STEPS_PER_S:.0f} realistic steps/s: '
          f"{realistic:.2f}x ({'met' if realistic >= 1 else 'NOT MET'})")
    print(f'ratio to the target of {TARGET_ROUND_TRIPS_PER_S:.0f} round trips/s: {ratio:.2f}x '
          f"({'met' if ratio >= 1 else 'NOT MET'})")


if __name__ == '__main__':
    main()
