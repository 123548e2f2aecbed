"""The compliant needle in the spring trocar: the force at the trocar, the bent tip.

Quasi-static, no ROS, no PyBullet: the needle is a cantilever clamped at its hub, the
trocar a lateral spring at the RCM, and where the rigid needle line misses the RCM the
two share the miss in series (Euler-Bernoulli). The equations: docs/physics.md, "Needle
and trocar".
"""

import math
from dataclasses import dataclass

import numpy as np

from .physics_model import NeedleModel


@dataclass(frozen=True)
class NeedleLoad:
    """The needle's state in the trocar, in `base`."""

    force_n: np.ndarray             # (3,) the trocar's force on the needle [N]
    tip_deflection_m: np.ndarray    # (3,) the bent tip minus the rigid tip [m]
    tip_rotation_rad: np.ndarray    # (3,) rotation vector (axis * angle) of the tip
    trocar_distance_m: float        # a: hub to the RCM along the needle [m]; NaN if out
    offset_m: float                 # |delta|: the rigid needle line to the RCM [m]

    @property
    def in_trocar(self) -> bool:
        return math.isfinite(self.trocar_distance_m)

    @property
    def force_magnitude_n(self) -> float:
        # On floats: numpy's norm of three values is this sum, in this order.
        fx, fy, fz = self.force_n.tolist()
        return math.sqrt(fx * fx + fy * fy + fz * fz)


FREE = NeedleLoad(np.zeros(3), np.zeros(3), np.zeros(3), float('nan'), 0.0)


def trocar_stiffness_in_series(a_m: float, needle: NeedleModel, trocar_npm: float) -> float:
    """k = 1 / (1/k_trocar + a^3 / (3 E I)): spring and needle bending at a [N/m]."""
    return _in_series(a_m, needle.bending_stiffness_nm2, trocar_npm)


def _in_series(a_m: float, bending_stiffness_nm2: float, trocar_npm: float) -> float:
    return 1.0 / (1.0 / trocar_npm + a_m ** 3 / (3.0 * bending_stiffness_nm2))


def needle_load(T_base_tip, length_m: float, rcm_point, needle: NeedleModel,
                trocar_npm: float, inside_eye: bool = True) -> NeedleLoad:
    """The trocar's force and the tip's bending for the rigid needle pose T_base_tip
    (4, 4) (z along the needle, the hub `length_m` behind the tip). `inside_eye`: the tip
    is inside the eye (else the needle is not in the trocar)."""
    T = np.asarray(T_base_tip, dtype=float)
    return needle_load_floats(T[:3, 3].tolist(), T[:3, 2].tolist(), length_m,
                              np.asarray(rcm_point, dtype=float).tolist(), needle, trocar_npm,
                              inside_eye)


def needle_load_floats(tip, z, length_m: float, rcm, needle: NeedleModel,
                       trocar_npm: float, inside_eye: bool = True) -> NeedleLoad:
    """`needle_load` on plain floats: the tip's position, the needle's axis z (unit)
    and the RCM point as three floats each (the simulator calls it every physics step,
    where numpy's cost per call on 3-vectors is many times the arithmetic)."""
    values = needle_load_values(tip, z, length_m, rcm, needle.bending_stiffness_nm2,
                                trocar_npm, inside_eye)
    return FREE if values is None else load_of(values)


def needle_load_values(tip, z, length_m: float, rcm, bending_stiffness_nm2: float,
                       trocar_npm: float, inside_eye: bool = True):
    """`needle_load_floats` as plain floats, the needle's E I given [N m^2]: None if the
    needle is not in the trocar, else (force, deflection, rotation, a, offset), the first
    three as three floats each, the fields of its NeedleLoad (`load_of`)."""
    zx, zy, zz = z
    rx = rcm[0] - (tip[0] - length_m * zx)     # the hub to the RCM
    ry = rcm[1] - (tip[1] - length_m * zy)
    rz = rcm[2] - (tip[2] - length_m * zz)
    a = rx * zx + ry * zy + rz * zz
    if not (inside_eye and 0.0 < a < length_m):
        return None
    dx, dy, dz = rx - a * zx, ry - a * zy, rz - a * zz   # from the needle line to the RCM
    EI = bending_stiffness_nm2
    k = _in_series(a, EI, trocar_npm)  # trocar_stiffness_in_series
    fx, fy, fz = k * dx, k * dy, k * dz
    w = a * a * (3.0 * length_m - a) / (6.0 * EI)
    # about z x F (|z x F| = |F|, F is across the needle) by the angle F a^2 / 2EI
    turn = a * a / (2.0 * EI)
    return ((fx, fy, fz), (fx * w, fy * w, fz * w),
            ((zy * fz - zz * fy) * turn, (zz * fx - zx * fz) * turn,
             (zx * fy - zy * fx) * turn),
            a, math.sqrt(dx * dx + dy * dy + dz * dz))


def load_of(values) -> NeedleLoad:
    """The NeedleLoad of `needle_load_values`' floats (not None)."""
    force, deflection, rotation, a, offset = values
    return NeedleLoad(np.array(force), np.array(deflection), np.array(rotation), a, offset)


def bent_pose_of(position, matrix, values) -> np.ndarray:
    """bent_tip_pose of the rigid tip at `position` (3 floats) turned by `matrix` (9 floats,
    row by row) under the load of `needle_load_values` (not None), to the bit: the rotation
    by the same numpy operations, the rest on floats (the simulator's, once a period)."""
    _, deflection, rotation, _, _ = values
    m = matrix
    T = np.array([[m[0], m[1], m[2], position[0] + deflection[0]],
                  [m[3], m[4], m[5], position[1] + deflection[1]],
                  [m[6], m[7], m[8], position[2] + deflection[2]],
                  [0.0, 0.0, 0.0, 1.0]])
    rx, ry, rz = rotation
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)  # numpy's norm of three values
    if angle > 0.0:
        k0, k1, k2 = rx / angle, ry / angle, rz / angle
        K = np.array([[0.0, -k2, k1], [k2, 0.0, -k0], [-k1, k0, 0.0]])
        R = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)  # Rodrigues
        T[:3, :3] = R @ T[:3, :3]
    return T


def bent_tip_pose(T_base_tip, load: NeedleLoad) -> np.ndarray:
    """The tip pose (4, 4) of the bent needle: the rigid one moved and turned by `load`."""
    T = np.array(T_base_tip, dtype=float)
    if not load.in_trocar:
        return T
    angle = float(np.linalg.norm(load.tip_rotation_rad))
    if angle > 0.0:
        k = load.tip_rotation_rad / angle
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        R = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)  # Rodrigues
        T[:3, :3] = R @ T[:3, :3]
    T[:3, 3] += load.tip_deflection_m
    return T
