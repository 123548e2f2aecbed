"""ROS helpers shared by the nodes and tools of eyerobot_control."""

import math

from geometry_msgs.msg import PoseStamped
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
