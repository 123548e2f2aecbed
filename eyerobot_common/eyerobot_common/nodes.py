"""ROS helpers shared by the nodes and tools of eyerobot_control."""

import math
import sys

import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from eyerobot_kinematics import graph
from eyerobot_kinematics.transforms import quaternion_from_rotation


def qos(spec: graph.TopicSpec) -> QoSProfile:
    """The QoS of a topic of the node graph (eyerobot_kinematics.graph)."""
    return QoSProfile(depth=spec.depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                      else DurabilityPolicy.VOLATILE)


def pose_stamped(T, stamp, frame_id: str = graph.BASE_FRAME) -> PoseStamped:
    """A PoseStamped of the transform T (4, 4)."""
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = stamp, frame_id
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = T[:3, 3].tolist()
    (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
     pose.pose.orientation.w) = quaternion_from_rotation(T[:3, :3]).tolist()
    return pose


def stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


def run_node(make_node, program: str, args=None, before_destroy=None) -> None:
    """Init rclpy, spin the node `make_node()` builds until Ctrl-C or SIGTERM, shut down.

    A ValueError while building (a bad parameter or file) is printed as
    `<program>: <message>` and exits with code 2. `before_destroy(node)` runs before
    the node is destroyed, also after a signal (the recorder closes its bag there).
    """
    rclpy.init(args=args)  # rclpy turns SIGINT and SIGTERM into a shutdown
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:
        print(f'{program}: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        if node is not None:
            if before_destroy is not None:
                before_destroy(node)
            node.destroy_node()
        rclpy.try_shutdown()
