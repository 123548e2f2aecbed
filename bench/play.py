"""Benchmark: does eyerobot-bag play keep the recorded timing at the demo's message rates?

A bag of sensor_msgs/JointState messages on 4 topics, evenly spaced at a total rate
(2,000, 5,000, 10,000 messages a second) over a few seconds, is played at --rate 1 by
eyerobot-bag play (its own process) to raw subscriptions in this process, which take
what waits every 2 ms as the recorder does (no executor wake-up per message). Printed
per rate: messages received of those played, the played span over the recorded one
(1.0: on time), the largest lag of a message behind its schedule, the player's CPU
time (its start, about 1.5 s of imports and reading the bag through, included).

    .venv/bin/python bench/play.py [--seconds 5] [--rates 2000 5000 10000]
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_PER_S = 10_000
TOPICS = 4
TAKE_PERIOD_S = 0.002
DELAY_S = 2.0  # the player's --delay: our subscriptions are matched before it plays


def write_bag(path: Path, rate: float, seconds: float) -> list[str]:
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from eyerobot_common.graph import NAMESPACE
    from eyerobot_recording.writer import BagWriter, qos_dict

    topics = [f'{NAMESPACE}/bench/stream{i}' for i in range(TOPICS)]
    writer = BagWriter(path)
    for topic in topics:
        writer.add_topic(topic, 'sensor_msgs/msg/JointState', [qos_dict(QoSProfile(depth=10))])
    start, count = 1_797_000_000 * 10**9, round(rate * seconds)
    for i in range(count):
        data = serialize_message(JointState(name=['L1', 'L2', 'L3', 'L4', 'L5', 'R6'],
                                            position=[float(i)] * 6))
        writer.write(topics[i % TOPICS], data + bytes(-len(data) % 4),
                     start + round(i * 1e9 / rate))
    writer.close()
    return topics


def run(rate: float, seconds: float) -> dict:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    directory = Path(tempfile.mkdtemp(prefix='eyerobot-bench-play-'))
    try:
        bag = directory / 'bag'
        topics = write_bag(bag, rate, seconds)
        rclpy.init()
        node = rclpy.create_node('bench_play')
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        subscriptions = [node.create_subscription(JointState, t, lambda _: None, qos, raw=True)
                         for t in topics]
        script = shutil.which('eyerobot-bag', path=str(Path(sys.executable).parent))
        player = subprocess.Popen([sys.executable, script, 'play', str(bag), '--delay',
                                   str(DELAY_S)], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
        received = []
        expected = round(rate * seconds)
        deadline = time.monotonic() + DELAY_S + 10 * seconds + 30
        while len(received) < expected and time.monotonic() < deadline:
            for subscription in subscriptions:
                with subscription.handle:
                    while (taken := subscription.handle.take_message(JointState, True)):
                        received.append(taken[1]['received_timestamp'])
            time.sleep(TAKE_PERIOD_S)
        _, _, usage = os.wait4(player.pid, 0)  # the player's CPU, its start included
        cpu = usage.ru_utime + usage.ru_stime
        node.destroy_node()
        rclpy.shutdown()
    finally:
        shutil.rmtree(directory, ignore_errors=True)
    received.sort()
    recorded_span = (expected - 1) / rate
    played_span = (received[-1] - received[0]) / 1e9 if len(received) > 1 else 0.0
    # Message i is due recorded i / rate after the first one (the stream is evenly spaced).
    lag = max(((t - received[0]) / 1e9 - i / rate for i, t in enumerate(received)), default=0)
    return {'rate': rate, 'expected': expected, 'received': len(received),
            'span_ratio': played_span / recorded_span, 'max_lag_s': lag, 'cpu_s': cpu}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0, help='bag length (default 5)')
    parser.add_argument('--rates', type=float, nargs='+', default=[2000, 5000, TARGET_PER_S],
                        help='messages a second in the bag (default 2000 5000 10000)')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    print(f'{"messages/s":>10}  {"received":>15}  {"span ratio":>10}  {"max lag":>8}  '
          f'{"player CPU":>10}')
    results = []
    for rate in args.rates:
        result = run(rate, args.seconds)
        results.append(result)
        print(f'{rate:>10,.0f}  {result["received"]:>7} of {result["expected"]:<5}  '
              f'{result["span_ratio"]:>10.3f}  {result["max_lag_s"]:>7.3f}s  '
              f'{result["cpu_s"]:>9.2f}s')
    top = max(results, key=lambda r: r['rate'])
    print(f'target: {TARGET_PER_S:,} messages/s on time (span ratio <= 1.1, none lost): '
          f'at {top["rate"]:,.0f}/s ratio {top["span_ratio"]:.3f}, '
          f'{top["expected"] - top["received"]} lost')
    return 0


if __name__ == '__main__':
    sys.exit(main())
