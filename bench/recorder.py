"""Benchmark: how many messages per second the recorder takes without drops, and its CPU.

A publisher (this process) sends sensor_msgs/JointState messages like
measured_js at a set rate to the recorder (eyerobot-record, its own process);
the bag's own counts (received, dropped) give the figures. Two runs: the demo's
rate (about 5,000 messages per second over all topics) for the recorder's CPU
share, and a rate above the target of 10,000 messages per second.

    .venv/bin/python bench/recorder.py [--seconds 5] [--rate 12000]
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_PER_S = 10_000
DEMO_RATE_PER_S = 5_000


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def run(rate: float, seconds: float) -> dict:
    import rclpy
    from mcap.reader import make_reader
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from eyerobot_common.graph import NAMESPACE
    from eyerobot_recording.bag_format import RECORDER_METADATA

    directory = Path(tempfile.mkdtemp(prefix='eyerobot-bench-'))
    bag = directory / 'bench'
    script = shutil.which('eyerobot-record', path=str(Path(sys.executable).parent))
    recorder = subprocess.Popen([sys.executable, script, '--ros-args', '-p', f'output:={bag}'],
                                env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    publisher = node.create_publisher(JointState, f'{NAMESPACE}/bench/stream',
                                      QoSProfile(depth=1000,
                                                 reliability=ReliabilityPolicy.RELIABLE))
    message = JointState(name=['L1', 'L2', 'L3', 'L4', 'L5', 'R6'], position=[0.0] * 6)
    try:
        deadline = time.monotonic() + 30
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                raise RuntimeError('the recorder did not subscribe')
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)
        cpu_start, start, sent = cpu_seconds(recorder.pid), time.monotonic(), 0
        while (now := time.monotonic()) - start < seconds:
            due = int((now - start) * rate)
            while sent < due:
                publisher.publish(message)
                sent += 1
        elapsed = time.monotonic() - start
        time.sleep(1.0)  # let the recorder drain
        cpu = cpu_seconds(recorder.pid) - cpu_start
    finally:
        node.destroy_node()
        rclpy.shutdown()
        recorder.send_signal(signal.SIGINT)
        recorder.wait(30)
    with open(bag / 'bench_0.mcap', 'rb') as file:
        records = {m.name: m.metadata for m in make_reader(file).iter_metadata()}
    counts = records[RECORDER_METADATA]
    shutil.rmtree(directory)
    received = json.loads(counts['received'])[f'{NAMESPACE}/bench/stream']
    return {'sent': sent, 'received': received, 'dropped_seen': int(counts['dropped_total']),
            'sent_per_s': sent / elapsed, 'cpu_share': cpu / (elapsed + 1.0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--rate', type=float, default=12_000.0, help='messages per second')
    args = parser.parse_args()
    demo = run(DEMO_RATE_PER_S, args.seconds)
    fast = run(args.rate, args.seconds)
    print(f"{'run':<24}{'sent/s':>10}{'sent':>9}{'recorded':>10}{'lost':>7}{'CPU':>8}")
    for label, r in (('demo rate', demo), ('above the target', fast)):
        print(f"{label:<24}{r['sent_per_s']:>10.0f}{r['sent']:>9}{r['received']:>10}"
              f"{r['sent'] - r['received']:>7}{r['cpu_share'] * 100:>7.0f}%")
    lossless = fast['received'] == fast['sent']
    rate = fast['sent_per_s'] if lossless else 0.0
    print(f'\nlossless at {fast["sent_per_s"]:.0f} messages/s: {lossless}; target '
          f'{TARGET_PER_S} messages/s: {"met" if lossless and rate >= TARGET_PER_S else "NOT MET"}'
          f' ({rate / TARGET_PER_S:.2f}x)')


if __name__ == '__main__':
    main()
