"""The seed's entry geometry (section VI): align the needle with the trocar axis.

`trocar_alignment(outer, inner)` gives the PCJM angles q1, q3 that point the needle
along the trocar axis and the actuator differences L2 - L1, L3 - L4 that set them; the
equations, and how they are the seed's: docs/physics.md, "The entry angles".
"""

import math
from dataclasses import dataclass

import numpy as np

from ._arrays import as_float_array
from .errors import InvalidInput, UnreachableTarget
from .model import RobotModel, default_model

# Trocar points closer than this give no axis [m].
MIN_TROCAR_LENGTH_M = 1e-6


@dataclass(frozen=True)
class TrocarAlignment:
    """The PCJM angles and actuator differences that align the needle with a trocar."""

    axis: np.ndarray           # unit vector from the outer to the inner trocar point, base [1]
    q1: float                  # first PCJM angle [rad]
    q3: float                  # second PCJM angle [rad]
    difference_l2_l1: float    # L2 - L1 = d tan q1 [m]
    difference_l3_l4: float    # L3 - L4 = d tan q3 [m]


def trocar_axis(outer_point, inner_point) -> np.ndarray:
    """Unit vector from the trocar's outer point to its inner point (the RCM), base [1]."""
    outer = as_float_array(outer_point, (3,), 'outer_point')
    inner = as_float_array(inner_point, (3,), 'inner_point')
    if outer.shape != (3,) or inner.shape != (3,):
        raise InvalidInput('trocar points must each have shape (3,)')
    u = inner - outer
    length = float(np.linalg.norm(u))
    if length < MIN_TROCAR_LENGTH_M:
        raise InvalidInput(f'the trocar points are {length:.3e} m apart; they must be at '
                           f'least {MIN_TROCAR_LENGTH_M} m apart to define an axis')
    return u / length


def trocar_alignment(outer_point, inner_point,
                     model: RobotModel | None = None) -> TrocarAlignment:
    """The needle alignment of the seed's entry step 1 for the trocar (outer, inner).

    Raises UnreachableTarget if the axis points away from the robot's workspace
    (+x) or needs PCJM angles beyond the actuator travel.
    """
    m = model or default_model()
    u = trocar_axis(outer_point, inner_point)
    if -u[0] <= 0.0:
        raise UnreachableTarget('the trocar axis must point along -x (from the robot into '
                                f'the eye), got direction {u.tolist()}')
    q1 = math.atan(u[2] / -u[0])
    q3 = math.atan(-u[1] / math.hypot(u[0], u[2]))
    for name, value, column in (('q1', q1, 1), ('q3', q3, 3)):
        low, high = m.joint_lower[column], m.joint_upper[column]
        if not low <= value <= high:
            raise UnreachableTarget(
                f'aligning with the trocar needs {name} = {math.degrees(value):.3f} deg, '
                f'outside [{math.degrees(low):.3f}, {math.degrees(high):.3f}] deg')
    d = m.pcjm_spacing
    return TrocarAlignment(u, q1, q3, d * math.tan(q1), d * math.tan(q3))
