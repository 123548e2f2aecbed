"""The scene in PyBullet: eye, retina and trocar where the scene file puts them, and
path markers along a polyline."""

import math

import numpy as np
import pytest

from eyerobot_kinematics import default_scene
from eyerobot_kinematics.transforms import rotation_from_quaternion
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.world import (
    add_path_markers,
    add_scene_bodies,
    frame_with_z,
    retina_mesh,
    sphere_mesh,
    tube_mesh,
)


@pytest.fixture()
def client():
    client = pybullet.connect(pybullet.DIRECT)
    yield client
    pybullet.disconnect(client)


def _pose(client, body):
    position, orientation = pybullet.getBasePositionAndOrientation(body, physicsClientId=client)
    return np.asarray(position), rotation_from_quaternion(orientation)


def _outward(vertices, triangles, centre=(0.0, 0.0, 0.0)):
    """Per triangle: its face normal (by winding) dotted with its centroid's offset."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    return np.einsum('ij,ij->i', np.cross(b - a, c - a), (a + b + c) / 3 - centre)


def test_scene_bodies_are_where_the_scene_puts_them(client):
    scene = default_scene()
    bodies = add_scene_bodies(client, scene)
    assert set(bodies) == {'eye', 'retina', 'trocar'}
    assert len(set(bodies.values())) == 3
    for name in ('eye', 'retina'):
        position, rotation = _pose(client, bodies[name])
        np.testing.assert_allclose(position, scene.eye_centre, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rotation, np.eye(3), atol=1e-12)
    position, rotation = _pose(client, bodies['trocar'])
    np.testing.assert_allclose(position, (scene.trocar_outer + scene.trocar_inner) / 2,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotation[:, 2], scene.trocar_axis, atol=1e-9)
    for body in bodies.values():  # static and visual only
        assert pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[0] == 0.0
        assert pybullet.getCollisionShapeData(body, -1, physicsClientId=client) == ()


def test_scene_body_colours(client):
    bodies = add_scene_bodies(client, default_scene())

    def rgba(name):
        [shape] = pybullet.getVisualShapeData(bodies[name], physicsClientId=client)
        return np.asarray(shape[7])

    eye, retina, trocar = rgba('eye'), rgba('retina'), rgba('trocar')
    assert 0.15 <= eye[3] <= 0.35 and np.all(eye[:3] > 0.9)  # semi-transparent white
    assert retina[3] == 1.0 and retina[0] > 2 * max(retina[1], retina[2])  # reddish
    assert trocar[3] == 1.0 and np.ptp(trocar[:3]) < 0.1  # grey


def test_retina_mesh_is_the_cap_on_the_inner_wall():
    scene = default_scene()
    vertices, triangles, normals = retina_mesh(scene)
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), scene.inner_radius, rtol=1e-12)
    cosine = vertices @ scene.trocar_axis / scene.inner_radius
    assert cosine.min() == pytest.approx(math.cos(scene.retina_half_angle), abs=1e-9)
    assert cosine.max() == pytest.approx(1.0)  # it reaches the posterior pole
    assert np.all(_outward(vertices, triangles) < 0)  # its faces look at the eye centre
    np.testing.assert_allclose(normals, -vertices / scene.inner_radius, atol=1e-12)


def test_sphere_and_tube_meshes_face_outwards():
    vertices, triangles, normals = sphere_mesh(0.012, 8, 12)
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 0.012, rtol=1e-12)
    assert np.all(_outward(vertices, triangles) > 0)
    assert triangles.max() == len(vertices) - 1
    points = np.array([[0, 0, 0], [0.001, 0, 0], [0.001, 0.001, 0], [0.002, 0.001, 0.001]])
    vertices, triangles, normals = tube_mesh(points, 1e-4, sides=6)
    assert vertices.shape == (4 * 6, 3)
    centres = np.repeat(points, 6, axis=0)
    np.testing.assert_allclose(np.linalg.norm(vertices - centres, axis=1), 1e-4, rtol=1e-9)
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    middles = (centres[triangles[:, 0]] + centres[triangles[:, 2]]) / 2
    assert np.all(np.einsum('ij,ij->i', np.cross(b - a, c - a), (a + b + c) / 3 - middles) > 0)


def test_frame_with_z_is_a_rotation():
    for axis in ([0, 0, 1], [0, 0, -2], [1, 1e-3, 0], [-0.3, 0.2, 0.9]):
        R = frame_with_z(axis)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 2], np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)


def test_path_markers_follow_the_polyline(client):
    scene = default_scene()
    t = np.linspace(0, 2 * math.pi, 200)
    points = scene.plane_to_base(1.5e-3 * np.stack([np.cos(t), np.sin(t)], axis=-1))
    before = pybullet.getNumBodies(physicsClientId=client)
    ids = add_path_markers(client, points, (0.1, 0.8, 0.2, 1.0), 5e-5)
    assert pybullet.getNumBodies(physicsClientId=client) == before + len(ids)
    assert len(ids) == 3  # an end sphere, the tube, an end sphere
    np.testing.assert_allclose(_pose(client, ids[0])[0], points[0], atol=1e-12)
    np.testing.assert_allclose(_pose(client, ids[-1])[0], points[-1], atol=1e-12)
    for body in ids:
        [shape] = pybullet.getVisualShapeData(body, physicsClientId=client)
        np.testing.assert_allclose(shape[7], (0.1, 0.8, 0.2, 1.0), atol=1e-6)
        assert pybullet.getCollisionShapeData(body, -1, physicsClientId=client) == ()


def test_path_markers_split_long_paths_and_take_single_points(client):
    points = np.cumsum(np.full((5000, 3), 1e-5), axis=0)
    ids = add_path_markers(client, points, radius_m=1e-5)
    assert len(ids) > 3
    assert add_path_markers(client, [[0.0, 0.0, 0.1]]) != []
    assert add_path_markers(client, np.zeros((0, 3))) == []
    with pytest.raises(ValueError):
        add_path_markers(client, points, radius_m=0.0)
