"""Quaternion and rpy conversions."""

import math

import numpy as np
import pytest
from hypothesis import given
from kinematics_strategies import joint_vectors

from eyerobot_kinematics import forward
from eyerobot_kinematics.errors import InvalidInput
from eyerobot_kinematics.transforms import (
    quaternion_from_rotation,
    rotation_from_quaternion,
    rotation_from_rpy,
    rpy_from_rotation,
)


def test_quaternion_by_hand():
    # 90 deg about z: (0, 0, sin 45, cos 45); the identity: (0, 0, 0, 1).
    Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_allclose(quaternion_from_rotation(Rz), [0, 0, math.sqrt(0.5),
                                                              math.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(quaternion_from_rotation(np.eye(3)), [0, 0, 0, 1], atol=0)
    # 180 deg about x (trace -1, the w = 0 case).
    np.testing.assert_allclose(quaternion_from_rotation(np.diag([1.0, -1, -1])), [1, 0, 0, 0])


@given(joint_vectors(20))
def test_quaternion_round_trip_batch(q):
    R = forward(q)[:, :3, :3]
    quaternion = quaternion_from_rotation(R)
    assert np.all(quaternion[:, 3] >= 0)
    np.testing.assert_allclose(rotation_from_quaternion(quaternion), R, atol=1e-14)


@given(joint_vectors())
def test_rpy_round_trip(q):
    R = forward(q)[:3, :3]
    np.testing.assert_allclose(rotation_from_rpy(rpy_from_rotation(R)), R, atol=1e-14)


def test_rpy_gimbal_lock_round_trip():
    R = rotation_from_rpy([0.3, math.pi / 2, 0.0])
    np.testing.assert_allclose(rotation_from_rpy(rpy_from_rotation(R)), R, atol=1e-14)


def test_zero_quaternion_is_refused():
    with pytest.raises(InvalidInput, match='zero'):
        rotation_from_quaternion([0, 0, 0, 0])
