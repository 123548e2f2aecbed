"""The scene file, its geometry helpers, and the default scene's reachability."""

import math

import numpy as np
import pytest
import yaml

from eyerobot_kinematics import (
    SceneFileError,
    default_scene,
    forward,
    load_scene,
    rcm_error,
    rcm_inverse,
    trocar_alignment,
    within_limits,
)
from eyerobot_kinematics.scene import DEFAULT_SCENE_FILE, MAX_SCENE_BYTES

MM = 1e-3
# The default shapes reach at most sqrt(2) shape units from their centre (the
# heart's upper lobes, y = |x| + sqrt(1 - x^2) at x = 1/sqrt(2)); test a disc a
# little larger, 1.5 units.
DEFAULT_SHAPE_REACH_UNITS = 1.5


def test_default_scene_is_as_design_describes():
    scene = default_scene()
    home_tip = forward(np.zeros(6))[:3, 3]
    tilt = math.degrees(math.acos(-scene.trocar_axis[0]))  # angle from the home needle (-x)
    assert 3 < tilt < 8
    in_front_mm = (home_tip[0] - scene.trocar_outer[0]) / MM
    assert 1 < in_front_mm < 5
    assert 8 * MM <= scene.shape_depth <= 12 * MM
    assert 2 * MM <= 2 * scene.shape_scale <= 4 * MM  # unit shapes are 2 units wide
    assert scene.eye_radius == 12 * MM
    np.testing.assert_allclose(np.linalg.norm(scene.shape_plane_axes, axis=1), 1.0)
    np.testing.assert_allclose(scene.shape_plane_axes @ scene.shape_plane_axes.T, np.eye(3),
                               atol=1e-15)


def test_default_scene_is_reachable_with_the_rcm_held():
    scene = default_scene()
    radius = DEFAULT_SHAPE_REACH_UNITS * scene.shape_scale
    angles = np.linspace(0, 2 * np.pi, 361)
    rings = [r * np.stack([np.cos(angles), np.sin(angles)], -1)
             for r in np.linspace(0, radius, 7)]
    targets = scene.plane_to_base(np.concatenate(rings))
    q = rcm_inverse(targets, scene.rcm_point, check=False)
    assert np.all(within_limits(q))
    assert np.all(scene.is_safe(targets))
    assert rcm_error(q, scene.rcm_point).max() < 1e-12
    alignment = trocar_alignment(scene.trocar_outer, scene.trocar_inner)
    np.testing.assert_allclose(alignment.axis, scene.trocar_axis, atol=1e-15)
    # The needle on the axis, its tip 1 mm before the trocar's outer end: the pose the
    # entry starts inserting from.
    start = scene.trocar_outer - 1 * MM * scene.trocar_axis
    assert within_limits(rcm_inverse(start, start - 1 * MM * scene.trocar_axis, check=False))


def test_plane_mapping_by_hand():
    scene = default_scene()
    x_axis, y_axis, normal = scene.shape_plane_axes
    np.testing.assert_allclose(scene.plane_to_base([0, 0]), scene.shape_centre)
    np.testing.assert_allclose(scene.plane_to_base([1 * MM, 0]), scene.shape_centre + MM * x_axis)
    # A quarter turn takes the plane's x axis onto its y axis.
    np.testing.assert_allclose(scene.plane_to_base([1 * MM, 0], rotation=math.pi / 2),
                               scene.shape_centre + MM * y_axis, atol=1e-15)
    np.testing.assert_allclose(scene.base_to_plane(scene.plane_to_base([0.5 * MM, -2 * MM])),
                               [0.5 * MM, -2 * MM, 0.0], atol=1e-15)
    np.testing.assert_allclose(normal, scene.trocar_axis)
    assert y_axis[2] > 0.99  # "up" is base z


def test_safety_and_retina_by_hand():
    scene = default_scene()
    assert scene.is_safe(scene.eye_centre)
    assert scene.safety_problem(scene.eye_centre) is None
    near_wall = scene.eye_centre + 11 * MM * scene.trocar_axis  # 10.5 mm is the safe radius
    assert not scene.is_safe(near_wall)
    assert scene.safety_problem(near_wall).startswith('too close to the wall: 11.000 mm')
    assert scene.safety_problem(scene.trocar_outer).startswith('outside the eye')
    assert scene.on_retina_side(scene.posterior_pole)
    assert not scene.on_retina_side(scene.trocar_inner)


def _write_scene(tmp_path, edit):
    data = yaml.safe_load(DEFAULT_SCENE_FILE.read_text())
    edit(data)
    path = tmp_path / 'scene.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['trocar'].__setitem__('outer', d['trocar']['inner']), 'apart'),
    (lambda d: d['trocar'].__setitem__('inner', [0.0, 0.0, 0.0]), 'inner end'),
    (lambda d: d['eye'].__setitem__('centre', [0.0, 0.0]), 'shape'),
    (lambda d: d['eye'].__setitem__('centre', [0.0, float('nan'), 0.0]), 'NaN'),
    (lambda d: d['eye'].__setitem__('radius', float('inf')), 'finite'),
    (lambda d: d['eye'].pop('radius'), 'malformed'),
    (lambda d: d['trocar'].__setitem__('bore_radius', 0.001), 'bore_radius < outer_radius'),
    (lambda d: d['shape_plane'].__setitem__('depth', 0.03), 'safe region'),
    (lambda d: d.__setitem__('frame', 'world'), "frame must be 'base'"),
])
def test_a_bad_scene_file_is_refused_with_the_reason(tmp_path, edit, message):
    with pytest.raises(SceneFileError, match=message):
        load_scene(_write_scene(tmp_path, edit))


def test_missing_and_corrupt_scene_files(tmp_path):
    with pytest.raises(SceneFileError, match='cannot read'):
        load_scene(tmp_path / 'nope.yaml')
    (tmp_path / 'bad.yaml').write_text('eye: {centre: [1, 2')
    with pytest.raises(SceneFileError, match='cannot read'):
        load_scene(tmp_path / 'bad.yaml')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n')
    with pytest.raises(SceneFileError, match='malformed'):
        load_scene(tmp_path / 'list.yaml')


def test_a_device_a_directory_and_a_huge_file_are_refused_unread(tmp_path):
    # (planner.scene_file: /dev/zero was read until the machine ran out of memory.)
    for path, words in (('/dev/zero', 'not a regular file'), (tmp_path, 'not a regular file')):
        with pytest.raises(SceneFileError, match=words):
            load_scene(path)
    huge = tmp_path / 'huge.yaml'
    huge.write_bytes(b'#' * (MAX_SCENE_BYTES + 1))
    with pytest.raises(SceneFileError, match=f'more than {MAX_SCENE_BYTES} bytes'):
        load_scene(huge)
    (tmp_path / 'latin1.yaml').write_bytes(b'eye: \xff\n')
    with pytest.raises(SceneFileError, match='cannot read the scene'):
        load_scene(tmp_path / 'latin1.yaml')
