"""Rotation conversions: quaternions (x, y, z, w, as geometry_msgs) and URDF rpy."""

import math

import numpy as np

from ._arrays import as_float_array
from .errors import InvalidInput


def quaternion_from_rotation(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of rotation matrices R (..., 3, 3)."""
    R = as_float_array(R, (3, 3), 'R')
    if R.shape == (3, 3):
        return _quaternion_of_one(R.tolist())
    trace = np.trace(R, axis1=-2, axis2=-1)
    # Shepperd's method: take the largest of 4w^2, 4x^2, 4y^2, 4z^2 for accuracy.
    diagonal = np.stack([trace, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    case = np.argmax(diagonal, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))
    w_case = case == 0
    s = np.sqrt(np.maximum(1.0 + trace, 0.0)) * 2
    q[w_case] = np.stack([(R[..., 2, 1] - R[..., 1, 2]), (R[..., 0, 2] - R[..., 2, 0]),
                          (R[..., 1, 0] - R[..., 0, 1]), 0.25 * s * s], axis=-1)[w_case]
    for axis in range(3):
        i, j, k = axis, (axis + 1) % 3, (axis + 2) % 3
        mask = case == axis + 1
        s = np.sqrt(np.maximum(1.0 + R[..., i, i] - R[..., j, j] - R[..., k, k], 0.0)) * 2
        values = np.empty(R.shape[:-2] + (4,))
        values[..., i] = 0.25 * s * s
        values[..., j] = R[..., j, i] + R[..., i, j]
        values[..., k] = R[..., k, i] + R[..., i, k]
        values[..., 3] = R[..., k, j] - R[..., j, k]
        q[mask] = values[mask]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def _quaternion_of_one(r) -> np.ndarray:
    """quaternion_from_rotation for one matrix (nested lists), in plain floats: the same
    method, several times faster than numpy's per-call cost for one pose."""
    trace = r[0][0] + r[1][1] + r[2][2]
    diagonal = [trace, r[0][0], r[1][1], r[2][2]]
    case = diagonal.index(max(diagonal))
    if case == 0:
        s = math.sqrt(max(1.0 + trace, 0.0)) * 2
        q = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1], 0.25 * s * s]
    else:
        i = case - 1
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(1.0 + r[i][i] - r[j][j] - r[k][k], 0.0)) * 2
        q = [0.0] * 4
        q[i], q[j], q[k] = 0.25 * s * s, r[j][i] + r[i][j], r[k][i] + r[i][k]
        q[3] = r[k][j] - r[j][k]
    norm = math.sqrt(sum(v * v for v in q))
    sign = -1.0 if q[3] < 0 else 1.0
    return np.array([sign * v / norm for v in q])


def rotation_from_quaternion(quaternion) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (x, y, z, w) (..., 4), normalised first."""
    q = as_float_array(quaternion, (4,), 'quaternion')
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise InvalidInput('quaternion must not be zero')
    x, y, z, w = np.moveaxis(q / norm, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def rpy_from_rotation(R) -> np.ndarray:
    """URDF roll, pitch, yaw [rad] of a rotation R (3, 3): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    R = as_float_array(R, (3, 3), 'R')
    if R.shape != (3, 3):
        raise InvalidInput('rpy_from_rotation takes one rotation of shape (3, 3)')
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: yaw and roll share one axis
        return np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def rotation_from_rpy(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for URDF (roll, pitch, yaw) [rad]."""
    roll, pitch, yaw = as_float_array(rpy, (3,), 'rpy')
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])
