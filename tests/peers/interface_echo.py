"""A peer process for the interface round-trip test.

For every message type of eyerobot_msgs it subscribes to `/roundtrip/<Type>` and
publishes what it receives, unchanged, on `/roundtrip/<Type>/echo`. For every
service type it serves `/roundtrip/<Type>` and answers `accepted = True` and
`message = repr(request)`, so the caller can check every request field.
"""

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_testing import message_classes, service_classes

import eyerobot_msgs.msg
import eyerobot_msgs.srv

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class InterfaceEcho(Node):

    def __init__(self):
        super().__init__('interface_echo')
        self._keep = []
        for name, cls in message_classes(eyerobot_msgs.msg).items():
            echo = self.create_publisher(cls, f'/roundtrip/{name}/echo', RELIABLE)
            self._keep.append(self.create_subscription(
                cls, f'/roundtrip/{name}', echo.publish, RELIABLE))
        for name, cls in service_classes(eyerobot_msgs.srv).items():
            self._keep.append(self.create_service(cls, f'/roundtrip/{name}', self._answer))
        self.get_logger().info('ready')

    @staticmethod
    def _answer(request, response):
        response.accepted = True
        response.message = repr(request)
        return response


def main():
    rclpy.init()
    node = InterfaceEcho()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
