"""Joint and actuator limits: which limit a configuration breaks, and refusing it."""

import math
from dataclasses import dataclass

import numpy as np

from ._arrays import as_float_array
from .errors import UnreachableTarget
from .model import ACTUATOR_NAMES, JOINT_NAMES, RobotModel, default_model
from .pcjm import joints_to_actuators

# Values this close outside a limit count as on it: the PCJM maps round-trip a
# value on a limit to within a few ulps of it [m or rad].
LIMIT_TOLERANCE = 1e-12
_MM_PER_M = 1000.0


@dataclass(frozen=True)
class LimitViolation:
    """One limit broken: actuator L1..R6 or joint q0..q5, with its value and range."""

    name: str
    value: float
    lower: float
    upper: float
    index: tuple[int, ...] = ()  # where in a batch; () for one configuration

    def __str__(self) -> str:
        where = f' (batch entry {self.index})' if self.index else ''
        if self.name in ('q1', 'q3', 'q5', 'R6'):
            return (f'{self.name} = {self.value:.6f} rad ({math.degrees(self.value):.3f} deg) '
                    f'is outside [{self.lower:.6f}, {self.upper:.6f}] rad{where}')
        return (f'{self.name} = {self.value * _MM_PER_M:.6f} mm is outside '
                f'[{self.lower * _MM_PER_M:.3f}, {self.upper * _MM_PER_M:.3f}] mm{where}')


def limit_violations(q, model: RobotModel | None = None) -> list[LimitViolation]:
    """Every joint and actuator limit that q (..., 6) breaks, in order; [] if none."""
    m = model or default_model()
    q = as_float_array(q, (6,), 'q')
    violations = []
    checks = [(JOINT_NAMES, q, m.joint_lower, m.joint_upper)]
    pcjm_possible = np.abs(q[..., [1, 3]]) < math.pi / 2
    if np.all(pcjm_possible):
        checks.append((ACTUATOR_NAMES, joints_to_actuators(q, m),
                       m.actuator_lower, m.actuator_upper))
    for names, values, lower, upper in checks:
        bad = (values < lower - LIMIT_TOLERANCE) | (values > upper + LIMIT_TOLERANCE)
        for index in zip(*np.nonzero(bad), strict=True):
            *batch, column = (int(i) for i in index)
            violations.append(LimitViolation(names[column], float(values[tuple(index)]),
                                             float(lower[column]), float(upper[column]),
                                             tuple(batch)))
    return sorted(violations, key=lambda v: v.index)


def one_within_limits(q: list[float], m: RobotModel) -> bool:
    """within_limits for one configuration, on floats (a control loop calls it often)."""
    joint_lower, joint_upper, actuator_lower, actuator_upper = m.bounds_as_floats
    for value, low, high in zip(q, joint_lower, joint_upper, strict=True):
        if not low - LIMIT_TOLERANCE <= value <= high + LIMIT_TOLERANCE:
            return False
    d = m.pcjm_spacing
    actuators = (q[0] - d * math.tan(q[1]), q[0], q[2] + d * math.tan(q[3]), q[2], q[4], q[5])
    for value, low, high in zip(actuators, actuator_lower, actuator_upper, strict=True):
        if not low - LIMIT_TOLERANCE <= value <= high + LIMIT_TOLERANCE:
            return False
    return True


def within_limits(q, model: RobotModel | None = None) -> np.ndarray:
    """True where q (..., 6) respects every joint and actuator limit; shape (...)."""
    m = model or default_model()
    q = as_float_array(q, (6,), 'q')
    if q.ndim == 1:
        return np.bool_(one_within_limits(q.tolist(), m))
    ok = np.all((q >= m.joint_lower - LIMIT_TOLERANCE) & (q <= m.joint_upper + LIMIT_TOLERANCE),
                axis=-1)
    if not np.any(ok):
        return ok
    a = joints_to_actuators(np.where(ok[..., None], q, 0.0), m)
    return ok & np.all((a >= m.actuator_lower - LIMIT_TOLERANCE)
                       & (a <= m.actuator_upper + LIMIT_TOLERANCE), axis=-1)


def check_limits(q, model: RobotModel | None = None, what: str = 'target') -> None:
    """Raise UnreachableTarget naming the broken limits if q (..., 6) breaks any."""
    m = model or default_model()
    q = as_float_array(q, (6,), 'q')
    if np.all(within_limits(q, m)):
        return
    violations = limit_violations(q, m)
    shown = '; '.join(str(v) for v in violations[:4])
    more = f'; and {len(violations) - 4} more' if len(violations) > 4 else ''
    indices = sorted({v.index for v in violations if v.index})
    raise UnreachableTarget(f'{what} is outside the robot limits: {shown}{more}',
                            violations, indices)
