"""The URDF's visual and collision geometry: every link has some, the needle is a
0.4 mm cylinder that ends at the tip, and eyerobot-urdf prints a loadable URDF."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from eyerobot_kinematics import JOINT_NAMES, default_model, default_scene, forward, rcm_inverse
from eyerobot_kinematics.transforms import rotation_from_quaternion, rotation_from_rpy
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.urdf import (
    BASE_LINK,
    MOVING_LINKS,
    NEEDLE_DIAMETER_M,
    NEEDLE_LENGTH_M,
    TIP_LINK,
    TIP_MASS_KG,
    Part,
    cylinder_mesh,
    home_link_poses,
    link_mass_properties,
    part_mass_properties,
    robot_parts,
    robot_urdf,
)

LINKS = (BASE_LINK, *MOVING_LINKS, TIP_LINK)


def _pose(element: ET.Element) -> np.ndarray:
    origin = element.find('origin')
    T = np.eye(4)
    T[:3, :3] = rotation_from_rpy([float(v) for v in origin.get('rpy').split()])
    T[:3, 3] = [float(v) for v in origin.get('xyz').split()]
    return T


@pytest.fixture(scope='module')
def root():
    return ET.fromstring(robot_urdf())


def _link(root, name):
    return next(link for link in root.iter('link') if link.get('name') == name)


def test_every_link_has_visual_and_collision_geometry(root):
    materials = {m.get('name') for m in root.findall('material')}
    for name in LINKS:
        link = _link(root, name)
        visuals, collisions = link.findall('visual'), link.findall('collision')
        assert visuals and len(visuals) == len(collisions), name
        for element in visuals + collisions:
            shapes = list(element.find('geometry'))
            assert len(shapes) == 1 and shapes[0].tag in ('box', 'cylinder', 'sphere'), name
            sizes = [float(v) for key in ('size', 'radius', 'length')
                     for v in (shapes[0].get(key) or '').split()]
            assert sizes and all(0 < v < 0.2 for v in sizes), (name, sizes)  # [m]
        for visual in visuals:
            assert visual.find('material').get('name') in materials


def test_inertial_frames_sit_at_the_centres_of_mass_but_the_tip_s_on_its_frame(root):
    parts = robot_parts()
    for link in root.iter('link'):
        name = link.get('name')
        origin = link.find('inertial/origin')
        mass = float(link.find('inertial/mass').get('value'))
        centre = [float(v) for v in origin.get('xyz').split()]
        assert origin.get('rpy') == '0 0 0' and mass > 0, name
        if name == TIP_LINK:  # the tip pose is read from the tip's inertial frame
            assert centre == [0.0, 0.0, 0.0] and mass == TIP_MASS_KG
            continue
        # aluminium parts: mass = density * volume, centre = their mass-weighted centre
        expected_mass, expected_centre, _ = link_mass_properties(parts[name], 2700.0)
        assert mass == pytest.approx(expected_mass, rel=1e-12), name
        np.testing.assert_allclose(centre, expected_centre, atol=1e-12)


def test_a_box_s_mass_properties_are_the_textbook_ones():
    # 26 x 10 x 8 mm of aluminium: 2.08e-6 m^3 * 2700 kg/m^3 = 5.616 g;
    # I_xx = m (y^2 + z^2) / 12 = 5.616e-3 * (1e-4 + 6.4e-5) / 12 = 7.675e-8 kg m^2
    box = Part('b', 'box', (0.026, 0.010, 0.008), np.eye(4), 'metal')
    mass, centre, inertia = part_mass_properties(box, 2700.0)
    assert mass == pytest.approx(5.616e-3, rel=1e-9)
    # I_yy = m (x^2 + z^2) / 12 = 3.4632e-7, I_zz = m (x^2 + y^2) / 12 = 3.6317e-7
    np.testing.assert_allclose(np.diag(inertia), [7.6752e-8, 3.4632e-7, 3.6317e-7], rtol=1e-4)
    np.testing.assert_array_equal(centre, [0.0, 0.0, 0.0])


def test_needle_is_a_thin_cylinder_that_ends_at_the_tip(root):
    assert 0.3e-3 <= NEEDLE_DIAMETER_M <= 0.6e-3
    [visual] = _link(root, 'needle').findall('visual')
    [collision] = _link(root, 'needle').findall('collision')
    tip_joint = next(j for j in root.iter('joint') if j.get('name') == 'tip_joint')
    T_needle_tip = _pose(tip_joint)
    for element in (visual, collision):
        cylinder = element.find('geometry/cylinder')
        radius, length = float(cylinder.get('radius')), float(cylinder.get('length'))
        assert 0.3e-3 <= 2 * radius <= 0.6e-3 and 2 * radius == pytest.approx(NEEDLE_DIAMETER_M)
        assert length == pytest.approx(NEEDLE_LENGTH_M) and 0.02 <= length <= 0.04
        # The cylinder's axis is its frame's z: its front end is centre + length/2 z.
        T_needle_shaft = _pose(element)
        front = T_needle_shaft @ [0, 0, length / 2, 1]
        back = T_needle_shaft @ [0, 0, -length / 2, 1]
        T_tip_needle = np.linalg.inv(T_needle_tip)
        np.testing.assert_allclose((T_tip_needle @ front)[:3], 0, atol=1e-12)
        np.testing.assert_allclose((T_tip_needle @ back)[:3], [0, 0, -length], atol=1e-12)
    # As the brief of the URDF says: the shaft's centre is 15 mm behind the needle frame.
    np.testing.assert_allclose(_pose(visual)[:3, 3], [0, 0, -NEEDLE_LENGTH_M / 2], atol=0)


def test_hub_is_thicker_than_the_needle_and_meets_it(root):
    [hub] = [v for v in _link(root, 'needle_carriage').findall('visual')
             if v.find('geometry/cylinder') is not None]
    radius = float(hub.find('geometry/cylinder').get('radius'))
    length = float(hub.find('geometry/cylinder').get('length'))
    assert radius > NEEDLE_DIAMETER_M
    # Its front end is where the needle shaft starts (the carriage frame is DH frame 4).
    front = _pose(hub) @ [0, 0, length / 2, 1]
    assert front[2] == pytest.approx(default_model().d4 - NEEDLE_LENGTH_M, abs=1e-12)


def test_home_link_poses_are_the_dh_frames(root):
    homes = home_link_poses()
    np.testing.assert_allclose(homes[TIP_LINK], forward(np.zeros(6)), atol=1e-15)
    np.testing.assert_allclose(homes[MOVING_LINKS[3]][:3, 3], [1.33e-3, 42e-3, 54.5e-3],
                               atol=1e-15)


@pytest.fixture(scope='module')
def loaded(tmp_path_factory):
    client = pybullet.connect(pybullet.DIRECT)
    directory = tmp_path_factory.mktemp('urdf')
    path = directory / 'eyerobot.urdf'
    path.write_text(robot_urdf(mesh_dir=directory))
    body = pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=client,
                             flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    names = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode(): i
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    yield client, body, names, directory
    pybullet.disconnect(client)


def test_pybullet_puts_the_needle_shaft_behind_the_tip(loaded):
    client, body, joints, _ = loaded
    rng = np.random.default_rng(7)
    scene = default_scene()
    q = rcm_inverse(scene.shape_centre, scene.rcm_point)  # the needle in the eye
    needle = joints['q5']  # a joint's index is its child link's index
    for qi in (q, rng.uniform(default_model().joint_lower, default_model().joint_upper) * 0.3):
        for name, value in zip(JOINT_NAMES, qi, strict=True):
            pybullet.resetJointState(body, joints[name], value, physicsClientId=client)
        # The link frame (index 4/5, single precision) and the visual's place in it.
        state = pybullet.getLinkState(body, needle, computeForwardKinematics=True,
                                      physicsClientId=client)
        [shape] = [s for s in pybullet.getVisualShapeData(body, physicsClientId=client)
                   if s[1] == needle]
        centre = np.asarray(state[4]) + rotation_from_quaternion(state[5]) @ shape[5]
        T = forward(qi)
        np.testing.assert_allclose(centre, T[:3, 3] - NEEDLE_LENGTH_M / 2 * T[:3, 2], atol=1e-7)


def test_mesh_dir_gives_mesh_visuals_for_the_cylinders(loaded):
    client, body, _, directory = loaded
    cylinders = robot_urdf().count('<cylinder') // 2  # a visual and a collision each
    assert len(list(directory.glob('*.obj'))) == cylinders
    shapes = pybullet.getVisualShapeData(body, physicsClientId=client)
    meshes = [s for s in shapes if s[2] == pybullet.GEOM_MESH]
    assert len(meshes) == cylinders
    assert not [s for s in shapes if s[2] == pybullet.GEOM_CYLINDER]
    root = ET.fromstring(robot_urdf(mesh_dir=directory))
    assert all(c.find('geometry/mesh') is None for c in root.iter('collision'))


def test_cylinder_mesh_faces_outwards_and_has_the_size():
    vertices, triangles, normals = cylinder_mesh(0.0002, 0.03, 16)
    assert np.abs(vertices[:, 2]).max() == pytest.approx(0.015)
    assert np.hypot(vertices[:, 0], vertices[:, 1]).max() == pytest.approx(0.0002)
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    face_normals = np.cross(b - a, c - a)
    centroids = (a + b + c) / 3
    assert np.all(np.einsum('ij,ij->i', face_normals, centroids) > 0)
    assert np.all(np.einsum('ij,ij->i', normals[triangles[:, 0]], face_normals) >= 0)


def _urdf_cli(*args):
    return subprocess.run([sys.executable, '-m', 'eyerobot_sim.urdf_cli', *args],
                          capture_output=True, text=True, timeout=60)


def test_eyerobot_urdf_prints_a_urdf_that_pybullet_loads(tmp_path):
    result = _urdf_cli()
    assert result.returncode == 0, result.stderr
    assert result.stdout == robot_urdf()
    path = tmp_path / 'printed.urdf'
    path.write_text(result.stdout)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
        assert pybullet.getNumJoints(body, physicsClientId=client) == 7
    finally:
        pybullet.disconnect(client)


def test_eyerobot_urdf_refuses_a_missing_model_file(tmp_path):
    missing = tmp_path / 'no_such_robot.yaml'
    result = _urdf_cli('--model', str(missing))
    assert result.returncode == 2
    assert result.stdout == ''
    assert 'no_such_robot.yaml' in result.stderr and 'cannot read' in result.stderr
