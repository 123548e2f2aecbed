"""The loop's messages as CDR bytes (eyerobot_common.messages): what rclpy makes of them
and what it makes them from, field by field."""

import math
import random

from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from eyerobot_common.messages import (
    JointStateCdr,
    StampedCdr,
    pose_values,
    seconds_stamp,
    time_message,
)
from eyerobot_kinematics import ACTUATOR_NAMES, JOINT_NAMES, default_model, forward

RNG = random.Random(30)


def _floats(n):
    return [RNG.uniform(-1.0, 1.0) * 10 ** RNG.uniform(-9, 1) for _ in range(n)]


def _stamp():
    return RNG.randrange(0, 2 ** 31), RNG.randrange(0, 1_000_000_000)


def test_joint_states_as_bytes_are_rclpy_s_messages_field_by_field():
    for names, frame_id in ((ACTUATOR_NAMES, ''), (JOINT_NAMES, 'base'), (('a', 'bcd'), 'xy')):
        codec = JointStateCdr(names, frame_id)
        for lengths in ((len(names), len(names), 0), (len(names), 0, 0), (0, 0, 0),
                        (len(names), len(names), len(names))):
            sec, nanosec = _stamp()
            arrays = [_floats(n) for n in lengths]
            message = deserialize_message(codec.pack(sec, nanosec, *arrays), JointState)
            assert (message.header.stamp.sec, message.header.stamp.nanosec) == (sec, nanosec)
            assert message.header.frame_id == frame_id
            assert tuple(message.name) == tuple(names)
            assert [message.position.tolist(), message.velocity.tolist(),
                    message.effort.tolist()] == arrays
            other = deserialize_message(codec.pack(sec, nanosec, *arrays, frame_id='f2'),
                                        JointState)
            assert other.header.frame_id == 'f2' and other.position.tolist() == arrays[0]


def test_joint_states_read_from_rclpy_s_bytes():
    codec = JointStateCdr(ACTUATOR_NAMES)
    for frame_id in ('', 'base', 'a frame'):
        message = JointState(name=list(ACTUATOR_NAMES), position=_floats(6),
                             velocity=_floats(6))
        message.header.stamp.sec, message.header.stamp.nanosec = _stamp()
        message.header.frame_id = frame_id
        sec, nanosec, frame, positions = codec.read(serialize_message(message))
        assert (sec, nanosec) == (message.header.stamp.sec, message.header.stamp.nanosec)
        assert frame == frame_id
        assert positions == message.position.tolist()
    # Its own bytes (the loop's), in its frame or another, with velocities or without.
    for frame_id in ('', 'base'):
        for velocity in ((), _floats(6)):
            sec, nanosec = _stamp()
            position = _floats(6)
            data = codec.pack(sec, nanosec, position, velocity, frame_id=frame_id)
            assert codec.read(data) == (sec, nanosec, frame_id, position)
    # Other names, another order, other counts, big-endian or cut bytes: not read.
    for names, position in ((JOINT_NAMES, _floats(6)), (ACTUATOR_NAMES[::-1], _floats(6)),
                            (ACTUATOR_NAMES[:5], _floats(5)), (ACTUATOR_NAMES, _floats(5))):
        data = serialize_message(JointState(name=list(names), position=position))
        assert codec.read(data) is None
    data = serialize_message(JointState(name=list(ACTUATOR_NAMES), position=_floats(6)))
    assert codec.read(b'\x00\x00' + data[2:]) is None
    assert codec.read(data[:40]) is None


def test_stamped_vectors_as_bytes_are_rclpy_s_messages_and_read_back():
    for kind, count, values_of in (
            (WrenchStamped, 6, lambda m: [m.wrench.force.x, m.wrench.force.y,
                                          m.wrench.force.z, m.wrench.torque.x,
                                          m.wrench.torque.y, m.wrench.torque.z]),
            (Vector3Stamped, 3, lambda m: [m.vector.x, m.vector.y, m.vector.z]),
            (PoseStamped, 7, lambda m: [m.pose.position.x, m.pose.position.y,
                                        m.pose.position.z, m.pose.orientation.x,
                                        m.pose.orientation.y, m.pose.orientation.z,
                                        m.pose.orientation.w])):
        for frame_id in ('base', '', 'abcdefg'):
            codec = StampedCdr(count, frame_id)
            sec, nanosec = _stamp()
            values = _floats(count)
            data = codec.pack(sec, nanosec, values)
            message = deserialize_message(data, kind)
            assert (message.header.stamp.sec, message.header.stamp.nanosec) == (sec, nanosec)
            assert message.header.frame_id == frame_id
            assert values_of(message) == values
            assert codec.read(serialize_message(message)) == (sec, nanosec, values)
            assert codec.read(serialize_message(message), 3) == (sec, nanosec, values[:3])


def test_pose_values_and_stamps_are_pose_stamped_s_and_time_message_s():
    from eyerobot_common.messages import pose_stamped
    T = forward([0.001, 0.05, -0.002, -0.03, 0.02, 0.4], default_model())
    pose = pose_stamped(T, time_message(1.25))
    p, o = pose.pose.position, pose.pose.orientation
    assert pose_values(T) == [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    for seconds in (0.0, 1.25, 0.002 * 12345, 38.852000000000004, 1e-10, math.pi):
        stamp = time_message(seconds)
        assert seconds_stamp(seconds) == (stamp.sec, stamp.nanosec)
