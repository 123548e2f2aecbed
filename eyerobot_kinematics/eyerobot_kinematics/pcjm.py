"""The Parallel Coupled Joint Mechanism maps between actuators and joints.

Each PCJM turns two parallel linear actuators, `d` apart, into one translation
and one rotation (thesis eqs. 2.9-2.12): q0 = L2, q1 = atan((L2 - L1)/d),
q2 = L4, q3 = atan((L3 - L4)/d); L5 is q4 (needle insertion), R6 is q5 (roll).
Actuator vectors are a = (L1, L2, L3, L4, L5, R6) [m, m, m, m, m, rad].
"""

import math

import numpy as np

from ._arrays import MATH, as_float_array, assemble_vector, split_last
from .errors import InvalidInput
from .model import RobotModel, default_model


def actuators_to_joints(a, model: RobotModel | None = None) -> np.ndarray:
    """Joints q (..., 6) from actuator positions a (..., 6)."""
    d = (model or default_model()).pcjm_spacing
    a = as_float_array(a, (6,), 'a')
    values, f = split_last(a)
    return assemble_vector(_joints(values, d, f), a.shape[:-1])


def joints_to_actuators(q, model: RobotModel | None = None) -> np.ndarray:
    """Actuator positions a (..., 6) for joints q (..., 6)."""
    d = (model or default_model()).pcjm_spacing
    q = as_float_array(q, (6,), 'q')
    if q.ndim == 1:  # one pose: on floats
        return np.array(joints_to_actuators_floats(q.tolist(), d))
    if np.any(np.abs(q[..., [1, 3]]) >= math.pi / 2):
        raise InvalidInput(_TURN_LIMIT)
    values, f = split_last(q)
    return assemble_vector(_actuators(values, d, f), q.shape[:-1])


def actuators_to_joints_floats(a: list[float], spacing_m: float) -> list[float]:
    """`actuators_to_joints` of one pose as plain floats, for an inner loop (the
    simulator's physics step) whose caller has checked them: 6 finite values."""
    return _joints(a, spacing_m, MATH)


def joints_to_actuators_floats(q: list[float], spacing_m: float) -> list[float]:
    """`joints_to_actuators` of one pose as plain floats (6 finite values, checked by the
    caller); q1 and q3 are still checked."""
    if abs(q[1]) >= math.pi / 2 or abs(q[3]) >= math.pi / 2:
        raise InvalidInput(_TURN_LIMIT)
    return _actuators(q, spacing_m, MATH)


_TURN_LIMIT = ('q1 and q3 must lie within (-pi/2, pi/2) rad: a PCJM turns atan((Lb - La)/d), '
               'which never reaches +-pi/2')


def _joints(a, d, f) -> list:
    """The map a -> q (thesis eqs. 2.9-2.12) on floats or arrays (`f`: their maths)."""
    l1, l2, l3, l4, l5, r6 = a
    return [l2, f.atan((l2 - l1) / d), l4, f.atan((l3 - l4) / d), l5, r6]


def _actuators(q, d, f) -> list:
    """The map q -> a, the inverse of `_joints`."""
    q0, q1, q2, q3, q4, q5 = q
    return [q0 - d * f.tan(q1), q0, q2 + d * f.tan(q3), q2, q4, q5]
