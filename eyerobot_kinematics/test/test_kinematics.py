"""Forward and inverse kinematics, the Jacobian and the PCJM maps against references."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kinematics_strategies import MODEL, actuator_vectors, batch_sizes, joint_vectors

from eyerobot_kinematics import (
    InvalidInput,
    UnreachableTarget,
    actuators_to_joints,
    forward,
    forward_dh,
    inverse,
    jacobian,
    joints_to_actuators,
)

MM = 1e-3
TOLERANCE = 1e-12


def test_home_pose_by_hand():
    # q = 0: x = l2 - d4 - 0 ... = 1.33 - 55.35 = -54.02 mm; y = d2 + d3 + l3 =
    # 20 + 22 + 40.5 = 82.5 mm; z = d1 + l1 = 22 + 32.5 = 54.5 mm; n = (-1, 0, 0).
    T = forward(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], np.array([-54.02, 82.50, 54.50]) * MM, atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [-1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(forward(MODEL.pose('home')), T)


def test_prismatic_joints_move_along_their_axes_by_hand():
    # At q1 = q3 = 0: q0 moves the tip along base z, q2 along base y, q4 along the
    # needle (-x); 1 mm each.
    home = forward(np.zeros(6))[:3, 3]
    for joint, direction in ((0, [0, 0, 1]), (2, [0, 1, 0]), (4, [-1, 0, 0])):
        q = np.zeros(6)
        q[joint] = 1 * MM
        np.testing.assert_allclose(forward(q)[:3, 3] - home, np.array(direction) * MM,
                                   atol=1e-15)


def test_q1_turns_the_needle_about_base_y_by_hand():
    # q1 = 90 deg would point the needle along +z: n = (-c1 c3, -s3, s1 c3) = (0, 0, 1);
    # at 30 deg, n = (-cos 30, 0, sin 30).
    q = np.array([0, math.radians(30), 0, 0, 0, 0])
    np.testing.assert_allclose(forward(q)[:3, 2], [-math.sqrt(3) / 2, 0, 0.5], atol=1e-15)


@settings(max_examples=200)
@given(joint_vectors())
def test_closed_form_equals_dh_product(q):
    np.testing.assert_allclose(forward(q), forward_dh(q), rtol=0, atol=TOLERANCE)


@given(batch_sizes.flatmap(joint_vectors))
def test_closed_form_equals_dh_product_batch(q):
    T = forward(q)
    assert T.shape == (len(q), 4, 4)
    np.testing.assert_allclose(T, forward_dh(q), rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(T[0], forward(q[0]), rtol=0, atol=1e-15)


def test_seed_printed_form_has_the_sign_typo():
    # The seed prints T[0, 2] = c1 c3; the product gives -c1 c3 (needle along -x at q = 0).
    q = np.array([0, 0.2, 0, 0.1, 0, 0])
    assert forward_dh(q)[0, 2] == pytest.approx(-math.cos(0.2) * math.cos(0.1), abs=1e-15)


@settings(max_examples=200)
@given(joint_vectors())
def test_inverse_of_forward_is_identity(q):
    np.testing.assert_allclose(inverse(forward(q)), q, rtol=0, atol=TOLERANCE)


@given(batch_sizes.flatmap(joint_vectors))
def test_inverse_of_forward_is_identity_batch(q):
    np.testing.assert_allclose(inverse(forward(q)), q, rtol=0, atol=TOLERANCE)


@settings(max_examples=200)
@given(joint_vectors())
def test_forward_of_inverse_is_identity(q):
    T = forward(q)
    np.testing.assert_allclose(forward(inverse(T)), T, rtol=0, atol=TOLERANCE)


@given(batch_sizes.flatmap(joint_vectors))
def test_forward_of_inverse_is_identity_batch(q):
    T = forward(q)
    np.testing.assert_allclose(forward(inverse(T)), T, rtol=0, atol=TOLERANCE)


def _skew_to_vector(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


def _finite_difference_jacobian(q, step=1e-6):
    J = np.zeros((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = step
        T_plus, T_minus = forward(q + dq), forward(q - dq)
        J[:3, i] = (T_plus[:3, 3] - T_minus[:3, 3]) / (2 * step)
        # Angular rate: R(q + h) R(q - h)^T = exp([w] 2h) to first order.
        J[3:, i] = _skew_to_vector(T_plus[:3, :3] @ T_minus[:3, :3].T) / (2 * step)
    return J


@settings(max_examples=100)
@given(joint_vectors())
def test_jacobian_matches_finite_differences(q):
    J = jacobian(q)
    J_fd = _finite_difference_jacobian(q)
    np.testing.assert_allclose(J[:3], J_fd[:3], rtol=0, atol=1e-9)   # [m per m or rad]
    np.testing.assert_allclose(J[3:], J_fd[3:], rtol=0, atol=1e-8)   # [rad per m or rad]


@given(batch_sizes.flatmap(joint_vectors))
def test_jacobian_batch_equals_single(q):
    J = jacobian(q)
    assert J.shape == (len(q), 6, 6)
    for i in (0, len(q) - 1):
        np.testing.assert_allclose(J[i], jacobian(q[i]), rtol=0, atol=1e-15)


def test_jacobian_rows_are_linear_then_angular_by_hand():
    # At q = 0, q5 (roll about the needle, -x) gives w = (-1, 0, 0) and v = 0;
    # q0 (along z) gives v = (0, 0, 1) and w = 0.
    J = jacobian(np.zeros(6))
    np.testing.assert_allclose(J[:, 5], [0, 0, 0, -1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(J[:, 0], [0, 0, 1, 0, 0, 0], atol=1e-15)


@settings(max_examples=200)
@given(actuator_vectors())
def test_pcjm_maps_round_trip(a):
    np.testing.assert_allclose(joints_to_actuators(actuators_to_joints(a)), a, rtol=0,
                               atol=TOLERANCE)


@given(batch_sizes.flatmap(actuator_vectors))
def test_pcjm_maps_round_trip_batch(a):
    np.testing.assert_allclose(joints_to_actuators(actuators_to_joints(a)), a, rtol=0,
                               atol=TOLERANCE)


def test_pcjm_map_by_hand():
    # L2 - L1 = 17 mm = d gives q1 = atan(1) = 45 deg; L3 - L4 = -8.5 mm gives atan(-0.5).
    a = np.array([0.0, 17.0, -8.5, 0.0, 10.0, 0.3]) * np.array([MM] * 5 + [1.0])
    q = actuators_to_joints(a)
    np.testing.assert_allclose(q, [17 * MM, math.pi / 4, 0.0, math.atan(-0.5), 10 * MM, 0.3],
                               atol=1e-15)


@pytest.mark.parametrize('function', [forward, forward_dh, jacobian, joints_to_actuators,
                                      actuators_to_joints])
@pytest.mark.parametrize('bad', [np.full(6, np.nan), [0, 0, 0, np.inf, 0, 0], np.zeros(5),
                                 np.zeros((2, 7)), 'abc', [[1, 2], [3]]])
def test_bad_joint_input_is_refused_clearly(function, bad):
    with pytest.raises(InvalidInput, match=r'(NaN or inf|shape|numbers)'):
        function(bad)


def test_inverse_refuses_a_non_rigid_matrix():
    T = forward(np.zeros(6))
    T[0, 0] = 2.0
    with pytest.raises(InvalidInput, match='rigid transform'):
        inverse(T)
    with pytest.raises(InvalidInput, match='shape'):
        inverse(np.eye(3))


def test_inverse_refuses_a_needle_pointing_back():
    T = np.eye(4)  # tip z along +x
    T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    with pytest.raises(UnreachableTarget, match='point along \\+x'):
        inverse(T)


def test_inverse_refuses_a_pose_beyond_the_limits_and_names_the_limit():
    q = np.zeros(6)
    q[0] = 30 * MM  # L2 = q0 = 30 mm, beyond +-25 mm
    with pytest.raises(UnreachableTarget, match='L2 = 30.000000 mm') as info:
        inverse(forward(q))
    assert {v.name for v in info.value.violations} >= {'L2', 'q0'}
    np.testing.assert_allclose(inverse(forward(q), check=False), q, atol=TOLERANCE)


@given(st.integers(0, 9))
def test_inverse_batch_names_the_failing_entries(bad):
    q = np.zeros((10, 6))
    q[bad, 4] = -1 * MM  # L5 below 0
    with pytest.raises(UnreachableTarget) as info:
        inverse(forward(q))
    assert info.value.indices == ((bad,),)


@pytest.mark.parametrize('batch', [False, True])
def test_inverse_refuses_a_reflection_and_a_bad_last_row(batch):
    T = forward(np.zeros(6))
    reflected = T.copy()
    reflected[:3, 0] *= -1  # orthonormal columns, determinant -1
    bad_row = T.copy()
    bad_row[3, 0] = 0.1
    for bad in (reflected, bad_row):
        with pytest.raises(InvalidInput, match='rigid transform'):
            inverse(np.stack([T, bad]) if batch else bad)
