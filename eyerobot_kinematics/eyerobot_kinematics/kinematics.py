"""Forward and inverse kinematics, Jacobian, PCJM maps and RCM IK of the eyerobot.

Closed forms, derived from the product of the model's DH transforms and tested
against it (the seed's printed forward kinematics has a sign typo in entry
(0, 2); the product is the truth). Every function takes one input or a batch
(leading dimensions), and loops over no batch in Python: one input is computed
with `math` on floats (fast for a control loop), a batch with numpy, from the
same formulas.

Notation: s1 = sin q1, c1 = cos q1, s3, c3, s5, c5 likewise, L = d4 + q4 (the
needle's extension past the second PCJM). The needle direction (tip z axis) is
n = (-c1 c3, -s3, s1 c3) in `base`; it depends on q1 and q3 only.
"""

import math

import numpy as np

from ._arrays import (
    MATH,
    NUMPY,
    as_float_array,
    assemble,
    assemble_vector,
    check_finite,
    split_last,
)
from .errors import InvalidInput, UnreachableTarget
from .limits import check_limits, one_within_limits
from .model import RobotModel, default_model

# A rotation whose R R^T differs from I by more than this is refused [1].
ROTATION_TOLERANCE = 1e-9
# Needle directions with -n_x (= c1 c3) at or below this point sideways or back:
# no joint values within |q1|, |q3| < pi/2 give them [1].
MIN_FORWARD_COMPONENT = 1e-12
# A tip target closer than this to the RCM point gives no needle direction [m].
MIN_TIP_TO_RCM_M = 1e-9


def _model(model: RobotModel | None) -> RobotModel:
    return default_model() if model is None else model


def forward(q, model: RobotModel | None = None) -> np.ndarray:
    """T_base_tip (..., 4, 4) for joints q (..., 6) [m, rad, m, rad, m, rad]."""
    m = _model(model)
    if type(q) is np.ndarray and q.shape == (6,) and q.dtype == np.float64:
        values = q.tolist()  # one pose, the control loop's case: as_float_array's check
        if all(map(math.isfinite, values)):
            return np.array(_forward_rows(m, values, MATH), dtype=np.float64)
    q = as_float_array(q, (6,), 'q')
    values, f = split_last(q)
    return assemble(_forward_rows(m, values, f), q.shape[:-1])


def forward_floats(q: list[float], model: RobotModel | None = None) -> list[list[float]]:
    """`forward` of one pose as plain floats, for an inner loop (the controller's period)
    whose caller has checked q (6 finite values): the four rows of T_base_tip."""
    return _forward_rows(_model(model), q, MATH)


def _forward_rows(m: RobotModel, q, f) -> list:
    """The rows of T_base_tip for joints q (6 floats or arrays; `f`: their maths)."""
    q0, q1, q2, q3, q4, q5 = q
    l1, l2, l3, d1, d2, d3, d4 = m.lengths
    s1, c1, s3, c3, s5, c5 = f.sin(q1), f.cos(q1), f.sin(q3), f.cos(q3), f.sin(q5), f.cos(q5)
    L = d4 + q4
    zero, one = 0.0 * s1, 0.0 * s1 + 1.0
    return [
        [-s1 * s5 - s3 * c1 * c5, -s1 * c5 + s3 * s5 * c1, -c1 * c3,
         l1 * s1 + l2 * c1 - l3 * s3 * c1 - L * c1 * c3],
        [c3 * c5, -s5 * c3, -s3,
         d2 + d3 + l3 * c3 + q2 - L * s3],
        [s1 * s3 * c5 - s5 * c1, -s1 * s3 * s5 - c1 * c5, s1 * c3,
         d1 + l1 * c1 - l2 * s1 + l3 * s1 * s3 + q0 + L * s1 * c3],
        [zero, zero, zero, one],
    ]


def dh_transform(theta, d, a, alpha) -> np.ndarray:
    """The standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha), batched over theta, d."""
    theta, d = np.broadcast_arrays(np.asarray(theta, float), np.asarray(d, float))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), math.cos(alpha), math.sin(alpha)
    zero, one = np.zeros_like(theta), np.ones_like(theta)
    rows = [[ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [zero, zero + sa, zero + ca, d],
            [zero, zero, zero, one]]
    return assemble(rows, theta.shape)


def forward_dh(q, model: RobotModel | None = None) -> np.ndarray:
    """T_base_tip as the product of the model's six DH transforms (the reference)."""
    m = _model(model)
    q = as_float_array(q, (6,), 'q')
    T = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    for i, row in enumerate(m.dh):
        variable = q[..., i]
        if row.kind == 'revolute':
            theta, d = row.theta + variable, row.d + 0.0 * variable
        else:
            theta, d = row.theta + 0.0 * variable, row.d + variable
        T = T @ dh_transform(theta, d, row.a, row.alpha)
    return T


def _solve_position(m: RobotModel, p, q1, q3, f):
    """q0, q2, q4 that put the tip at p given q1, q3 (the position part is linear)."""
    px, py, pz = p
    l1, l2, l3, d1, d2, d3, d4 = m.lengths
    s1, c1, s3, c3 = f.sin(q1), f.cos(q1), f.sin(q3), f.cos(q3)
    L = (l1 * s1 + l2 * c1 - l3 * s3 * c1 - px) / (c1 * c3)
    q2 = py - d2 - d3 - l3 * c3 + L * s3
    q0 = pz - d1 - l1 * c1 + l2 * s1 - l3 * s1 * s3 - L * s1 * c3
    return q0, q2, L - d4


def _angles_from_direction(n, f):
    """q1, q3 of the needle direction n = (-c1 c3, -s3, s1 c3), |q1|, |q3| < pi/2."""
    nx, ny, nz = n
    return f.atan2(nz, -nx), f.atan2(-ny, f.hypot(nx, nz))


def _refuse_backward(n, what: str) -> None:
    """Refuse needle directions with no forward (-x) component: no joints give them."""
    if isinstance(n[0], float):
        if -n[0] > MIN_FORWARD_COMPONENT:
            return
        backward = np.array(True)
    else:
        backward = -n[0] <= MIN_FORWARD_COMPONENT
    if np.any(backward):
        raise UnreachableTarget(
            f'{what}: the needle would point along +x or sideways (its x component must be '
            'negative); no joint values give that direction',
            indices=[tuple(int(i) for i in index) for index in np.argwhere(backward)])


def _finish(q_parts, batch_shape, model, check: bool, what: str) -> np.ndarray:
    q = assemble_vector(q_parts, batch_shape)
    if check and not (not batch_shape and one_within_limits(q_parts, model)):
        check_limits(q, model, what=what)
    return q


def _rigid_deviation(T: np.ndarray):
    """Largest deviation of T (..., 4, 4) from a rigid transform: |R R^T - I|, a negative
    determinant (as 1) and the last row's distance from (0, 0, 0, 1)."""
    if T.ndim == 2:
        (a0, a1, a2, _), (b0, b1, b2, _), (c0, c1, c2, _), bottom = T.tolist()
        # The determinant's sign is that of (row a x row b) . row c.
        det = (a1 * b2 - a2 * b1) * c0 + (a2 * b0 - a0 * b2) * c1 + (a0 * b1 - a1 * b0) * c2
        return max(abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0), abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
                   abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0), abs(a0 * b0 + a1 * b1 + a2 * b2),
                   abs(a0 * c0 + a1 * c1 + a2 * c2), abs(b0 * c0 + b1 * c1 + b2 * c2),
                   abs(bottom[0]), abs(bottom[1]), abs(bottom[2]), abs(bottom[3] - 1.0),
                   1.0 if det < 0 else 0.0)
    R = T[..., :3, :3]
    deviation = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-2, -1))
    deviation = np.maximum(deviation, np.abs(T[..., 3, :] - (0.0, 0.0, 0.0, 1.0)).max(axis=-1))
    return np.maximum(deviation, np.where(np.linalg.det(R) < 0, 1.0, 0.0)).max()


def inverse(T_base_tip, model: RobotModel | None = None, check: bool = True) -> np.ndarray:
    """Joints q (..., 6) that give the tip pose T_base_tip (..., 4, 4).

    Closed form; the solution is unique within the robot's limits. Raises
    InvalidInput for a matrix that is not a rigid transform, and UnreachableTarget
    for a pose outside the limits (`check=False` returns it unchecked instead) or
    with a needle direction no joint values give.
    """
    m = _model(model)
    T = as_float_array(T_base_tip, (4, 4), 'T_base_tip')
    if _rigid_deviation(T) > ROTATION_TOLERANCE:
        raise InvalidInput('T_base_tip must be a rigid transform: orthonormal rotation with '
                           f'det +1 (to {ROTATION_TOLERANCE}) and last row (0, 0, 0, 1)')
    batch_shape = T.shape[:-2]
    if batch_shape:
        f = NUMPY
        n = (T[..., 0, 2], T[..., 1, 2], T[..., 2, 2])
        r10, r11, p = T[..., 1, 0], T[..., 1, 1], (T[..., 0, 3], T[..., 1, 3], T[..., 2, 3])
    else:
        f = MATH
        rows = T.tolist()
        n = (rows[0][2], rows[1][2], rows[2][2])
        r10, r11, p = rows[1][0], rows[1][1], (rows[0][3], rows[1][3], rows[2][3])
    _refuse_backward(n, 'T_base_tip')
    q1, q3 = _angles_from_direction(n, f)
    # Row 1 of R is (c3 c5, -c3 s5, -s3) and c3 > 0.
    q5 = f.atan2(-r11, r10)
    q0, q2, q4 = _solve_position(m, p, q1, q3, f)
    return _finish([q0, q1, q2, q3, q4, q5], batch_shape, m, check, 'inverse(T_base_tip)')


def _needle_directions(tip, rcm, f):
    """Unit vectors from rcm to tip, as 3 floats (from 3 floats each) or 3 arrays (from
    arrays (..., 3)); refuses a tip on the RCM."""
    if f is MATH:
        u = [a - b for a, b in zip(tip, rcm, strict=True)]
        length = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        too_short = length < MIN_TIP_TO_RCM_M
    else:
        u = np.moveaxis(tip - rcm, -1, 0)
        length = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
        too_short = np.any(length < MIN_TIP_TO_RCM_M)
    if too_short:
        raise InvalidInput(f'tip_position must be at least {MIN_TIP_TO_RCM_M} m from '
                           'rcm_point: the needle direction is undefined')
    return tuple(v / length for v in u)


def rcm_inverse(tip_position, rcm_point, roll=0.0, model: RobotModel | None = None,
                check: bool = True) -> np.ndarray:
    """Joints q that put the tip at `tip_position` with the needle line through `rcm_point`.

    tip_position (..., 3) and rcm_point (3,) or (..., 3) in `base` [m]; the needle
    points from the RCM point to the tip. `roll` is q5 [rad] (scalar or (...)).
    Raises InvalidInput for bad input or a tip on the RCM point, UnreachableTarget
    outside the limits (unless check=False) or for a direction the robot cannot take.
    """
    m = _model(model)
    tip = as_float_array(tip_position, (3,), 'tip_position')
    rcm = as_float_array(rcm_point, (3,), 'rcm_point')
    roll = as_float_array(roll, (), 'roll')
    if tip.ndim == 1 and rcm.ndim == 1 and roll.ndim == 0:
        return _finish(_rcm_joints(m, tip.tolist(), rcm.tolist(), float(roll), MATH), (), m,
                       check, 'rcm_inverse')
    batch_shape = np.broadcast_shapes(tip.shape[:-1], rcm.shape[:-1], roll.shape)
    p = np.moveaxis(np.broadcast_to(tip, batch_shape + (3,)), -1, 0)
    return _finish(_rcm_joints(m, p, rcm, roll, NUMPY, tip), batch_shape, m, check,
                   'rcm_inverse')


def rcm_inverse_floats(tip_position: list[float], rcm_point: list[float], roll: float,
                       model: RobotModel | None = None) -> list[float]:
    """`rcm_inverse` of one tip (3 floats) with `check=False`, as plain floats (6), for an
    inner loop (the controller's set-point shaping); rcm_point (3 floats) and roll are the
    caller's to have checked, the tip is checked here."""
    check_finite(tip_position, 'tip_position')
    return _rcm_joints(_model(model), tip_position, rcm_point, roll, MATH)


def _rcm_joints(m: RobotModel, p, rcm, q5, f, tip=None) -> list:
    """The joints of rcm_inverse for the tip p and the RCM point: 3 floats each (`f`
    MATH), or p as 3 arrays and rcm and the tip as arrays (..., 3) (`f` NUMPY)."""
    n = _needle_directions(p if tip is None else tip, rcm, f)
    _refuse_backward(n, 'rcm_inverse')
    q1, q3 = _angles_from_direction(n, f)
    q0, q2, q4 = _solve_position(m, p, q1, q3, f)
    return [q0, q1, q2, q3, q4, q5]


def rcm_error(q, rcm_point, model: RobotModel | None = None) -> np.ndarray:
    """Distance from `rcm_point` (3,) or (..., 3) to the needle line of q (..., 6) [m]."""
    T = forward(q, model)
    rcm = as_float_array(rcm_point, (3,), 'rcm_point')
    offset = rcm - T[..., :3, 3]
    return np.linalg.norm(np.cross(offset, T[..., :3, 2]), axis=-1)


def rcm_depth(q, rcm_point, model: RobotModel | None = None) -> np.ndarray:
    """How far the tip is past `rcm_point` along the needle [m]; negative: not yet through."""
    T = forward(q, model)
    rcm = as_float_array(rcm_point, (3,), 'rcm_point')
    return np.einsum('...i,...i->...', T[..., :3, 3] - rcm, T[..., :3, 2])


def jacobian(q, model: RobotModel | None = None) -> np.ndarray:
    """Geometric Jacobian (..., 6, 6) in `base`, rows [v; w] (linear then angular).

    Column i is the tip's twist for a unit rate of q_i: v [m/s] and w [rad/s]
    per [m/s] (prismatic q0, q2, q4) or per [rad/s] (revolute q1, q3, q5).
    """
    m = _model(model)
    q = as_float_array(q, (6,), 'q')
    (_, q1, _, q3, q4, _), f = split_last(q)
    s1, c1, s3, c3 = f.sin(q1), f.cos(q1), f.sin(q3), f.cos(q3)
    L = m.d4 + q4
    zero, one = 0.0 * s1, 0.0 * s1 + 1.0
    nx, ny, nz = -c1 * c3, -s3, s1 * c3  # needle direction, axis of q4 and q5
    # q1 turns about base y; q3 about (s1, 0, c1); both columns are d(tip)/dq.
    v1 = (m.l1 * c1 - m.l2 * s1 + m.l3 * s1 * s3 + L * s1 * c3, zero,
          -m.l1 * s1 - m.l2 * c1 + m.l3 * s3 * c1 + L * c1 * c3)
    v3 = (c1 * (L * s3 - m.l3 * c3), -m.l3 * s3 - L * c3, s1 * (m.l3 * c3 - L * s3))
    rows = [
        # q0 (z)  q1      q2 (y)  q3      q4 (n)  q5
        [zero, v1[0], zero, v3[0], nx, zero],
        [zero, v1[1], one, v3[1], ny, zero],
        [one, v1[2], zero, v3[2], nz, zero],
        [zero, zero, zero, s1, zero, nx],
        [zero, one, zero, zero, zero, ny],
        [zero, zero, zero, c1, zero, nz],
    ]
    return assemble(rows, q.shape[:-1])
