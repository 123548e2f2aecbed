"""Building and reading the messages every node shares: poses, stamps, type names."""

import functools
import importlib
import math
import struct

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
    sec, nanosec = seconds_stamp(seconds)
    return Time(sec=sec, nanosec=nanosec)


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


# Serialized CDR of the loop's own streams --------------------------------------------
# The lockstep loop's nodes send and take their every-period messages as the bytes on the
# wire (rclpy: publish(bytes), create_subscription(..., raw=True)): building a message
# object, and rclpy's conversion of it, costs more than the DDS's own work. The bytes are
# little-endian plain CDR (XCDR1), as rclpy's serialize_message makes them (the tests hold
# these to it, field by field; padding bytes are zero here, unset there): the 4-byte
# encapsulation, then the fields, each aligned to its size (doubles to 8) from the end of
# the encapsulation. A reader returns None for bytes it does not read (big-endian, other
# names, a cut message): the node then decodes them with rclpy.
CDR_LE = b'\x00\x01\x00\x00'
_HEAD = struct.Struct('<iI')      # header.stamp (sec, nanosec)
_U32 = struct.Struct('<I')


def _cdr_string(text: str, offset: int) -> tuple[bytes, int]:
    """A CDR string at body `offset` (4-aligned): its bytes and the offset after them."""
    raw = text.encode() + b'\x00'
    data = _U32.pack(len(raw)) + raw
    return data, offset + len(data)


def _pad(offset: int, to: int) -> int:
    return -offset % to


def _header_tail(frame_id: str) -> tuple[bytes, int]:
    """The header's frame_id after its stamp: its bytes and the body offset after them."""
    return _cdr_string(frame_id, _HEAD.size)


class JointStateCdr:
    """sensor_msgs/JointState of fixed `names` as CDR bytes (`pack`), and its positions
    read back from bytes (`read`)."""

    def __init__(self, names, frame_id: str = ''):
        self.names = tuple(names)
        self.frame_id = frame_id  # pack's default
        self._layouts: dict = {}
        self._known = None  # read's: the bytes up to the positions as pack makes them

    def _layout(self, frame_id: str, lengths: tuple[int, ...]) -> tuple[bytes, struct.Struct]:
        """The bytes after the stamp up to position's count (the frame, the names), and
        the struct of position, velocity and effort with these lengths: each a count, then
        (if any) its doubles, 8-aligned."""
        found = self._layouts.get((frame_id, lengths))
        if found is None:
            tail, offset = _header_tail(frame_id)
            tail += b'\x00' * _pad(offset, 4)
            offset += _pad(offset, 4)
            tail += _U32.pack(len(self.names))
            offset += 4
            for name in self.names:
                data, offset = _cdr_string(name, offset)
                tail += data + b'\x00' * _pad(offset, 4)
                offset += _pad(offset, 4)
            fields = ['<']
            for n in lengths:
                fields.append('I')
                offset += 4
                if n:
                    pad = _pad(offset, 8)
                    fields.append(f'{pad}x{n}d' if pad else f'{n}d')
                    offset += pad + 8 * n
            found = self._layouts[(frame_id, lengths)] = (tail,
                                                          struct.Struct(''.join(fields)))
        return found

    def pack(self, sec: int, nanosec: int, position, velocity=(), effort=(),
             frame_id: str | None = None) -> bytes:
        """The message's bytes: stamp `sec`, `nanosec`; the arrays of floats; the frame
        (default: the codec's)."""
        tail, layout = self._layout(self.frame_id if frame_id is None else frame_id,
                                    (len(position), len(velocity), len(effort)))
        return b''.join((CDR_LE, _HEAD.pack(sec, nanosec), tail,
                         layout.pack(len(position), *position, len(velocity), *velocity,
                                     len(effort), *effort)))

    def read(self, data: bytes):
        """(sec, nanosec, frame_id, positions: 6 floats...) of a JointState's bytes whose
        names are `names` in their order, with one position each; None for any other
        (then decode it with rclpy)."""
        # Bytes as `pack` makes them for the codec's frame (zero padding: rclpy's are
        # unset), the loop's own: the positions at a known place.
        known = self._known
        if known is None:
            tail, _ = self._layout(self.frame_id, (len(self.names), 0, 0))
            known = self._known = (tail + _U32.pack(len(self.names)),
                                   struct.Struct(f'<{_pad(8 + len(tail) + 4, 8)}x'
                                                 f'{len(self.names)}d'))
        prefix, positions = known
        if data[12:12 + len(prefix)] == prefix and data[:2] == CDR_LE[:2]:
            try:
                sec, nanosec = _HEAD.unpack_from(data, 4)
                return sec, nanosec, self.frame_id, \
                    list(positions.unpack_from(data, 12 + len(prefix)))
            except struct.error:
                return None
        return self._parse(data)

    def _parse(self, data: bytes):
        """read's, field by field."""
        try:
            if data[:2] != CDR_LE[:2]:
                return None
            sec, nanosec = _HEAD.unpack_from(data, 4)
            (size,) = _U32.unpack_from(data, 12)
            frame_id = data[16:15 + size].decode()
            offset = 12 + size  # body offsets (the data's minus 4)
            offset += _pad(offset, 4)
            (count,) = _U32.unpack_from(data, 4 + offset)
            if count != len(self.names):
                return None
            offset += 4
            for name in self.names:
                (size,) = _U32.unpack_from(data, 4 + offset)
                if data[8 + offset:7 + offset + size] != name.encode() or \
                        data[7 + offset + size] != 0:
                    return None
                offset += 4 + size
                offset += _pad(offset, 4)
            (count,) = _U32.unpack_from(data, 4 + offset)
            if count != len(self.names):
                return None
            offset += 4
            offset += _pad(offset, 8)
            positions = list(struct.unpack_from(f'<{count}d', data, 4 + offset))
        except (struct.error, IndexError, UnicodeDecodeError):
            return None
        return sec, nanosec, frame_id, positions


class StampedCdr:
    """A stamped message of float64 fields after its header (geometry_msgs/PoseStamped:
    7, WrenchStamped: 6, Vector3Stamped: 3) of a fixed frame as CDR bytes, and the first
    of them read back (`read`)."""

    def __init__(self, count: int, frame_id: str = ''):
        self.count, self.frame_id = count, frame_id
        tail, offset = _header_tail(frame_id)
        pad = _pad(offset, 8)
        self._tail = tail + b'\x00' * pad
        self._body = struct.Struct(f'<{count}d')

    def pack(self, sec: int, nanosec: int, values) -> bytes:
        return b''.join((CDR_LE, _HEAD.pack(sec, nanosec), self._tail,
                         self._body.pack(*values)))

    def read(self, data: bytes, count: int | None = None):
        """(sec, nanosec, the first `count` (all) floats) of such a message's bytes, any
        frame; None for bytes it does not read."""
        try:
            if data[:2] != CDR_LE[:2]:
                return None
            sec, nanosec = _HEAD.unpack_from(data, 4)
            (size,) = _U32.unpack_from(data, 12)
            offset = 12 + size
            offset += _pad(offset, 8)
            n = self.count if count is None else count
            return sec, nanosec, list(struct.unpack_from(f'<{n}d', data, 4 + offset))
        except struct.error:
            return None


def clock_cdr(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/Clock of the time (sec, nanosec) as CDR bytes."""
    return CDR_LE + _HEAD.pack(sec, nanosec)


def pose_values(T) -> list[float]:
    """The 7 floats of a PoseStamped's pose for T (4, 4): position, then orientation
    (x, y, z, w), as pose_stamped fills them."""
    return T[:3, 3].tolist() + quaternion_from_rotation(T[:3, :3]).tolist()


def stamp_of(sec: int, nanosec: int) -> Time:
    """The builtin_interfaces/Time (sec, nanosec)."""
    return Time(sec=sec, nanosec=nanosec)


def seconds_stamp(seconds: float) -> tuple[int, int]:
    """time_message's (sec, nanosec) of `seconds` (>= 0), as two ints."""
    whole, fraction = divmod(seconds, 1.0)
    return int(whole), min(int(round(fraction * 1e9)), 999_999_999)
