"""Placing shapes in the eye, and refusing what is unsafe or out of reach."""

import math

import numpy as np
import pytest

from eyerobot_kinematics import default_scene, forward, rcm_error
from eyerobot_planner.placement import PlacementError, place, plan_path
from eyerobot_planner.shapes import built_in

SCENE = default_scene()
MM = 1e-3


@pytest.mark.parametrize('name', ['square', 'circle', 'heart'])
def test_default_paths_lie_in_the_plane_and_are_reached_through_the_rcm(name):
    path = plan_path(built_in(name), SCENE)
    in_plane = SCENE.base_to_plane(path.points)
    np.testing.assert_allclose(in_plane[:, 2], 0.0, atol=1e-15)
    spacing = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    assert spacing.max() <= 50e-6 + 1e-15
    np.testing.assert_allclose(forward(path.joints)[:, :3, 3], path.points, atol=1e-12)
    assert rcm_error(path.joints, SCENE.rcm_point).max() < 1e-12
    assert path.scale_m == SCENE.shape_scale


def test_scale_centre_and_rotation_by_hand():
    # The unit square's corner (1, 1) at 2 mm per unit, turned 90 deg: (-2, 2) mm in the plane.
    centre = SCENE.shape_centre + [0.0, 0.5 * MM, 0.0]
    corner = place([[1.0, 1.0, 0.0]], SCENE, 2 * MM, centre, math.pi / 2)
    x_axis, y_axis, _ = SCENE.shape_plane_axes
    np.testing.assert_allclose(corner[0], centre - 2 * MM * x_axis + 2 * MM * y_axis,
                               atol=1e-15)


def test_loops_repeat_the_path_without_doubling_the_join():
    one = plan_path(built_in('circle'), SCENE)
    three = plan_path(built_in('circle'), SCENE, loops=3)
    assert three.count == 3 * (one.count - 1) + 1
    np.testing.assert_allclose(three.points[one.count - 1:2 * one.count - 2], one.points[:-1])


def test_a_point_outside_the_eye_is_refused_and_named():
    centre = SCENE.eye_centre + [0, 0, 11.0 * MM]  # the shape's top beyond the wall
    with pytest.raises(PlacementError, match=r'sample 0 at .* mm: (outside the eye|in the eye '
                                             r'wall|too close to the wall)') as info:
        plan_path(built_in('square'), SCENE, centre=centre)
    assert info.value.problems and all(i >= 0 for i, _, _ in info.value.problems)


def test_a_point_out_of_reach_is_refused_and_named():
    # 8 mm wide: inside the eye, but the needle through the RCM would need the
    # actuators beyond their travel.
    with pytest.raises(PlacementError, match='not reachable through the RCM within the limits'):
        plan_path(built_in('circle'), SCENE, scale_m=4 * MM)


@pytest.mark.parametrize('kwargs, message', [
    ({'scale_m': -1.0}, 'scale must be > 0'), ({'scale_m': math.nan}, 'scale must be > 0'),
    ({'loops': 0}, 'loops'), ({'densify': 'spline'}, 'densify'), ({'step_m': 0.0}, 'step_m'),
    ({'centre': [0.0, 1.0]}, 'centre'), ({'rotation_rad': math.inf}, 'rotation'),
])
def test_bad_placement_arguments_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        plan_path(built_in('heart'), SCENE, **kwargs)
