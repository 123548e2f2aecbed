"""Publish a std_msgs/String on a topic at 20 Hz until stopped (or for --duration-s).

Usage: talker.py TOPIC TEXT [--duration-s S]
"""

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String

PUBLISH_PERIOD_S = 0.05


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('topic')
    parser.add_argument('text')
    parser.add_argument('--duration-s', type=float, default=60.0)
    args = parser.parse_args()

    rclpy.init()
    node = rclpy.create_node('talker')
    publisher = node.create_publisher(String, args.topic, 10)
    start = node.get_clock().now()

    def tick():
        publisher.publish(String(data=args.text))
        if (node.get_clock().now() - start).nanoseconds * 1e-9 > args.duration_s:
            raise SystemExit(0)

    node.create_timer(PUBLISH_PERIOD_S, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException, SystemExit):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
