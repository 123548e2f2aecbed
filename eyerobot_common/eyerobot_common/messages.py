"""Building and reading the messages every node shares: poses, stamps, type names."""

import functools
import importlib
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped

from eyerobot_kinematics import ACTUATOR_NAMES, quaternion_from_rotation

from .graph import BASE_FRAME


def pose_stamped(T, stamp, frame_id: str = BASE_FRAME,
                 out: PoseStamped | None = None) -> PoseStamped:
    """A PoseStamped of the transform T (4, 4) (T_<frame_id>_<child>); `out`: a message
    to fill instead of a new one (a node's own, for a topic it publishes every period:
    building a message costs more than publishing it)."""
    pose = PoseStamped() if out is None else out
    pose.header.stamp, pose.header.frame_id = stamp, frame_id
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = T[:3, 3].tolist()
    (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
     pose.pose.orientation.w) = quaternion_from_rotation(T[:3, :3]).tolist()
    return pose


def actuators_in_order(message) -> list[float] | None:
    """The six positions of a JointState whose names are the actuators in their order
    (L1..L5, R6), as the controller and the simulator send them, if they are all finite;
    None otherwise (the caller then reads it by name, or refuses it)."""
    if tuple(message.name) != ACTUATOR_NAMES or len(message.position) != len(ACTUATOR_NAMES):
        return None
    positions = message.position.tolist()
    return positions if finite(positions) else None


def stamp_seconds(stamp) -> float:
    """A builtin_interfaces/Time as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_nanoseconds(stamp) -> int:
    """A builtin_interfaces/Time as integer nanoseconds (exact, for comparing stamps)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def time_message(seconds: float) -> Time:
    """Seconds (>= 0) as a builtin_interfaces/Time, to the nanosecond."""
    whole, fraction = divmod(seconds, 1.0)
    return Time(sec=int(whole), nanosec=min(int(round(fraction * 1e9)), 999_999_999))


def finite(values) -> bool:
    """True if every value is a finite number."""
    return all(math.isfinite(v) for v in values)


class UnknownMessageType(ValueError):
    """A 'pkg/msg/Type' name whose class cannot be imported."""


@functools.cache
def message_class(type_name: str):
    """The Python class of 'pkg/msg/Type' (or 'pkg/srv/Type')."""
    parts = type_name.split('/')
    if len(parts) != 3 or not all(parts) or parts[1] not in ('msg', 'srv'):
        raise UnknownMessageType(f'cannot decode messages of type {type_name!r}: expected '
                                 'pkg/msg/Type')
    package, kind, name = parts
    try:
        cls = getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ImportError, AttributeError) as error:
        raise UnknownMessageType(f'cannot decode {type_name}: {error} (is its package '
                                 'installed?)') from None
    if not hasattr(cls, '_TYPE_SUPPORT'):  # what rosidl generates; a bag may name anything
        raise UnknownMessageType(f'cannot decode {type_name}: {package}.{kind}.{name} is not '
                                 'a ROS interface type')
    return cls
