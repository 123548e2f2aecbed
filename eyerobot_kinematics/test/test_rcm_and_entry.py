"""RCM inverse kinematics, the RCM error, and the seed's trocar alignment."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kinematics_strategies import batch_sizes, joint_vectors

from eyerobot_kinematics import (
    InvalidInput,
    UnreachableTarget,
    forward,
    rcm_depth,
    rcm_error,
    rcm_inverse,
    trocar_alignment,
)

MM = 1e-3
TOLERANCE = 1e-12
HOME_TIP = np.array([-54.02, 82.50, 54.50]) * MM


def test_rcm_inverse_at_home_by_hand():
    # An RCM 4 mm behind the home tip along +x: the home needle line; q = 0.
    q = rcm_inverse(HOME_TIP, HOME_TIP + [4 * MM, 0, 0])
    np.testing.assert_allclose(q, np.zeros(6), atol=1e-15)


def test_rcm_error_and_depth_by_hand():
    # At q = 0 the needle line is y = 82.5 mm, z = 54.5 mm, pointing along -x.
    off_line = HOME_TIP + [10 * MM, 1 * MM, 0]
    assert rcm_error(np.zeros(6), off_line) == pytest.approx(1 * MM, abs=1e-15)
    # The tip is 10 mm past a point 10 mm behind it, and -5 mm past one 5 mm ahead.
    assert rcm_depth(np.zeros(6), HOME_TIP + [10 * MM, 0, 0]) == pytest.approx(10 * MM)
    assert rcm_depth(np.zeros(6), HOME_TIP - [5 * MM, 0, 0]) == pytest.approx(-5 * MM)


def _target_on_the_needle_line(q, distance):
    T = forward(q)
    tip, needle = T[..., :3, 3], T[..., :3, 2]
    return tip, tip - np.asarray(distance)[..., None] * needle


@settings(max_examples=200)
@given(joint_vectors(), st.floats(0.5 * MM, 40 * MM))
def test_rcm_inverse_puts_the_tip_on_target_through_the_rcm(q, distance):
    tip, rcm = _target_on_the_needle_line(q, distance)
    q_rcm = rcm_inverse(tip, rcm, roll=q[5])
    np.testing.assert_allclose(forward(q_rcm)[:3, 3], tip, rtol=0, atol=TOLERANCE)
    assert rcm_error(q_rcm, rcm) < TOLERANCE
    # Five constraints and the roll fix all six joints: the same configuration.
    np.testing.assert_allclose(q_rcm, q, rtol=0, atol=TOLERANCE)


@given(batch_sizes.flatmap(lambda n: st.tuples(
    joint_vectors(n), st.lists(st.floats(0.5 * MM, 40 * MM), min_size=n, max_size=n))))
def test_rcm_inverse_batch(args):
    q, distances = args
    tip, rcm = _target_on_the_needle_line(q, np.array(distances))
    q_rcm = rcm_inverse(tip, rcm, roll=q[:, 5])
    np.testing.assert_allclose(forward(q_rcm)[:, :3, 3], tip, rtol=0, atol=TOLERANCE)
    assert np.all(rcm_error(q_rcm, rcm) < TOLERANCE)
    np.testing.assert_allclose(q_rcm[0], rcm_inverse(tip[0], rcm[0], roll=q[0, 5]), atol=1e-15)


def test_rcm_inverse_one_rcm_point_for_a_batch_of_tips():
    rcm = HOME_TIP + [5 * MM, 0, 0]
    tips = HOME_TIP + np.array([[-3, 0, 0], [-4, 0.5, 0], [-5, 0, -0.5]]) * MM
    q = rcm_inverse(tips, rcm)
    assert q.shape == (3, 6)
    np.testing.assert_allclose(forward(q)[:, :3, 3], tips, atol=TOLERANCE)
    assert np.all(rcm_error(q, rcm) < TOLERANCE)


def test_rcm_inverse_refuses_bad_input():
    with pytest.raises(InvalidInput, match='at least'):
        rcm_inverse(HOME_TIP, HOME_TIP)
    with pytest.raises(InvalidInput, match='NaN'):
        rcm_inverse([np.nan, 0, 0], HOME_TIP)
    with pytest.raises(InvalidInput, match='shape'):
        rcm_inverse(HOME_TIP, [1.0, 2.0])
    with pytest.raises(UnreachableTarget, match='\\+x'):
        rcm_inverse(HOME_TIP, HOME_TIP - [4 * MM, 0, 0])  # needle would point along +x


def test_rcm_inverse_refuses_a_target_beyond_the_travel():
    # 60 mm further along -x needs the needle (L5) beyond its 50 mm.
    with pytest.raises(UnreachableTarget, match='L5') as info:
        rcm_inverse(HOME_TIP - [60 * MM, 0, 0], HOME_TIP + [4 * MM, 0, 0])
    assert 'L5' in {v.name for v in info.value.violations}


def test_trocar_alignment_along_the_home_needle_by_hand():
    alignment = trocar_alignment(HOME_TIP, HOME_TIP - [10 * MM, 0, 0])
    assert (alignment.q1, alignment.q3) == (0.0, 0.0)
    assert (alignment.difference_l2_l1, alignment.difference_l3_l4) == (0.0, 0.0)


def test_trocar_alignment_tilted_by_hand():
    # Axis (-cos 30, 0, sin 30): n = (-c1 c3, -s3, s1 c3) gives q1 = 30 deg, q3 = 0,
    # and L2 - L1 = 17 mm * tan 30 = 9.815 mm.
    axis = np.array([-math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))])
    alignment = trocar_alignment(np.zeros(3), 5 * MM * axis)
    assert alignment.q1 == pytest.approx(math.radians(30), abs=1e-15)
    assert alignment.q3 == pytest.approx(0.0, abs=1e-15)
    assert alignment.difference_l2_l1 == pytest.approx(17 * MM * math.tan(math.radians(30)))


@given(joint_vectors())
def test_trocar_alignment_gives_the_needle_the_trocar_axis(q):
    axis = forward(q)[:3, 2]
    outer = np.array([-0.06, 0.08, 0.05])
    alignment = trocar_alignment(outer, outer + 3 * MM * axis)
    aligned = q.copy()
    aligned[[1, 3]] = alignment.q1, alignment.q3
    np.testing.assert_allclose(forward(aligned)[:3, 2], axis, rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(alignment.axis, axis, rtol=0, atol=TOLERANCE)


def test_trocar_alignment_refusals():
    with pytest.raises(InvalidInput, match='apart'):
        trocar_alignment(HOME_TIP, HOME_TIP)
    with pytest.raises(UnreachableTarget, match='-x'):
        trocar_alignment(HOME_TIP, HOME_TIP + [1 * MM, 0, 0])
    with pytest.raises(UnreachableTarget, match='q1'):
        trocar_alignment(np.zeros(3), [-1 * MM, 0, 10 * MM])  # 84 deg, beyond 71.2 deg
