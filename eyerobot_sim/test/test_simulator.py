"""The simulator core: kinematics agree with the model, servos respect the limits,
lockstep is deterministic, contacts are found."""

import numpy as np
import pytest

from eyerobot_kinematics import (
    InvalidInput,
    actuators_to_joints,
    default_model,
    default_scene,
    forward,
    joints_to_actuators,
    rcm_inverse,
)
from eyerobot_kinematics.contacts import EYE_WALL, RETINA, TROCAR
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.simulator import REALISTIC, EyeRobotSim, SensorModel

MM = 1e-3
MODEL = default_model()
SCENE = default_scene()


@pytest.fixture
def sim():
    with EyeRobotSim() as simulator:
        yield simulator


def _random_actuators(rng, count):
    return rng.uniform(MODEL.actuator_lower, MODEL.actuator_upper, (count, 6))


def test_tip_pose_equals_the_model(sim):
    for a in _random_actuators(np.random.default_rng(7), 100):
        sim.reset(a)
        T = sim.tip_pose()
        expected = forward(actuators_to_joints(a))
        np.testing.assert_allclose(T[:3, 3], expected[:3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], expected[:3, :3], rtol=0, atol=1e-9)


def test_servoing_to_a_target_reaches_it_exactly(sim):
    target = joints_to_actuators([1 * MM, 0.02, -0.5 * MM, -0.01, 3 * MM, 0.1])
    sim.set_targets(target)
    sim.advance(2.0)  # 3 mm at 5 mm/s takes 0.6 s
    np.testing.assert_array_equal(sim.actuator_positions(), target)
    np.testing.assert_allclose(sim.tip_pose(), forward(actuators_to_joints(target)), atol=1e-9)


def test_speed_limit_holds(sim):
    # 1 mm at 5 mm/s takes 0.2 s = 200 steps of 1 ms; each step moves 5 um at most.
    target = np.zeros(6)
    target[4] = 1 * MM
    sim.set_targets(target)
    previous = sim.actuator_positions()
    for step in range(1, 201):
        sim.step()
        assert sim.speed_limited == (step < 200)
        assert np.all(np.abs(sim.actuator_positions() - previous) <= 5e-6 + 1e-18)
        previous = sim.actuator_positions()
    assert sim.actuator_positions()[4] == pytest.approx(1 * MM, abs=1e-15)
    assert sim.time_s == pytest.approx(0.2)


def test_travel_limit_clamps_and_flags(sim):
    result = sim.set_targets([0.03, 0.0, 0.0, -0.04, -0.001, 4.0])
    assert result.clamped == ('L1', 'L4', 'L5', 'R6')
    assert not result.ok
    np.testing.assert_array_equal(result.targets, [0.025, 0, 0, -0.025, 0.0, np.pi])
    sim.advance(10.0)
    assert np.all(sim.actuator_positions() <= MODEL.actuator_upper)
    assert np.all(sim.actuator_positions() >= MODEL.actuator_lower)
    assert sim.set_targets(np.zeros(6)).ok


def test_bad_targets_are_refused_and_the_old_target_stands(sim):
    sim.set_targets(joints_to_actuators([0, 0, 0, 0, 1 * MM, 0]))
    before = sim.targets
    for bad in ([np.nan] * 6, [0.0] * 5, [[0.0] * 6] * 2, 'x'):
        with pytest.raises((InvalidInput, ValueError)):
            sim.set_targets(bad)
    np.testing.assert_array_equal(sim.targets, before)


def _run(commands, sensor):
    with EyeRobotSim(sensor=sensor) as simulator:
        readings = []
        for command in commands:
            simulator.set_targets(command)
            simulator.step(3)
            readings.append(np.concatenate([simulator.measured_positions(),
                                            simulator.tip_pose().ravel()]))
        return np.array(readings)


def test_lockstep_is_deterministic():
    rng = np.random.default_rng(11)
    commands = _random_actuators(rng, 50) * 0.01
    sensor = SensorModel(noise_std=(1e-6,) * 6, bias=(2e-7,) * 6, seed=5)
    first, second = _run(commands, sensor), _run(commands, sensor)
    np.testing.assert_array_equal(first, second)
    other_seed = _run(commands, SensorModel(noise_std=(1e-6,) * 6, bias=(2e-7,) * 6, seed=6))
    assert not np.array_equal(first, other_seed)


def test_a_state_read_twice_is_one_reading():
    # A republished state (the sim node's keep-alive) must not draw new noise: the
    # readings of a run depend on the steps read, not on how often they were read.
    sensor = SensorModel(noise_std=(1e-6,) * 6, seed=5)
    with EyeRobotSim(sensor=sensor) as once, EyeRobotSim(sensor=sensor) as often:
        for _ in range(5):
            once.step()
            often.step()
            for _ in range(3):
                often.measured_positions()
            np.testing.assert_array_equal(once.measured_positions(),
                                          often.measured_positions())


def test_sensor_model_by_hand():
    rng = np.random.default_rng(0)
    perfect = SensorModel()
    np.testing.assert_array_equal(perfect.apply(np.full(6, 0.1234), rng), np.full(6, 0.1234))
    # Bias 6 um, then readings in steps of 10 um: 0.1234 + 0.000006 = 0.123406 -> 0.12341.
    biased = SensorModel(bias=(6e-6,) * 6, quantisation=(1e-5,) * 6)
    np.testing.assert_allclose(biased.apply(np.full(6, 0.1234), rng), np.full(6, 0.12341),
                               atol=1e-15)
    with pytest.raises(ValueError, match='6 finite'):
        SensorModel(noise_std=(1.0,) * 5)
    with pytest.raises(ValueError, match='>= 0'):
        SensorModel(noise_std=(-1.0,) * 6)


def _set_joints(sim, q):
    sim.reset(joints_to_actuators(q))


def _both(sim):
    """The contacts by body name from PyBullet's collision detection and from the
    geometric check."""
    return ({c.body: c for c in sim.contacts()}, {c.body: c for c in sim.geometric_contacts()})


def test_no_contacts_at_home_or_through_the_rcm(sim):
    assert _both(sim) == ({}, {})
    _set_joints(sim, rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    assert _both(sim) == ({}, {})


def test_retina_contact_through_the_trocar(sim):
    # The tip 0.1 mm into the wall at the posterior pole. PyBullet's needle is a capsule
    # that ends at the tip: it crosses the retina's surface by 0.1 mm. The geometric
    # check takes the needle's surface (radius 0.2 mm) around the tip: 0.3 mm.
    tip = SCENE.eye_centre + (SCENE.inner_radius + 0.1 * MM) * SCENE.trocar_axis
    _set_joints(sim, rcm_inverse(tip, SCENE.rcm_point))
    pybullet_found, geometric = _both(sim)
    assert set(pybullet_found) == set(geometric) == {RETINA}
    assert pybullet_found[RETINA].depth == pytest.approx(0.1 * MM, abs=MESH_TOLERANCE)
    assert geometric[RETINA].depth == pytest.approx(0.3 * MM, abs=CONTACT_DEPTH_TOLERANCE)


def test_trocar_contact_off_the_rcm(sim):
    # The needle parallel to the trocar axis, 0.25 mm off it: its surface reaches
    # 0.45 mm from the axis, 0.15 mm into the cannula wall (bore radius 0.3 mm).
    shift = 0.25 * MM * SCENE.shape_plane_axes[0]
    q = rcm_inverse(SCENE.shape_centre + shift, SCENE.rcm_point + shift)
    _set_joints(sim, q)
    for found in _both(sim):
        assert TROCAR in found and RETINA not in found
        assert found[TROCAR].depth == pytest.approx(0.15 * MM, abs=MESH_TOLERANCE)


def test_eye_wall_contact_away_from_the_trocar(sim):
    # The tip 0.25 mm into the wall, 30 deg around the eye from the trocar, the needle
    # coming straight along -x.
    towards_robot = -SCENE.trocar_axis
    sideways = SCENE.shape_plane_axes[1]
    direction = np.cos(np.radians(30)) * towards_robot + np.sin(np.radians(30)) * sideways
    tip = SCENE.eye_centre + (SCENE.eye_radius - 0.25 * MM) * direction
    q = rcm_inverse(tip, tip + [5 * MM, 0, 0])
    _set_joints(sim, q)
    for found in _both(sim):
        assert EYE_WALL in found and TROCAR not in found and RETINA not in found


def test_pybullet_contacts_take_the_bent_needle():
    # Realistic: 0.1 mm off the RCM the trocar's spring bends the needle; PyBullet's
    # needle for the contact queries is placed on the bent tip's pose, not the rigid one.
    with EyeRobotSim(fidelity=REALISTIC) as realistic:
        shift = 0.1 * MM * SCENE.shape_plane_axes[0]
        _set_joints(realistic, rcm_inverse(SCENE.shape_centre + shift, SCENE.rcm_point + shift))
        bent, rigid = realistic.tip_pose(), realistic.rigid_tip_pose()
        assert np.linalg.norm(bent[:3, 3] - rigid[:3, 3]) > 5e-6
        realistic.contacts()
        centre, orientation = pybullet.getBasePositionAndOrientation(
            realistic.needle_probe, physicsClientId=realistic.client)
        length = realistic.model.needle_length
        np.testing.assert_allclose(centre, bent[:3, 3] - bent[:3, 2] * length / 2, atol=1e-9)
        axis = np.reshape(pybullet.getMatrixFromQuaternion(orientation), (3, 3))[:, 2]
        np.testing.assert_allclose(axis, bent[:3, 2], atol=1e-7)


CONTACT_DEPTH_TOLERANCE = 30e-6  # the geometric check samples the needle every 25 um
MESH_TOLERANCE = 5e-6  # the contact meshes' facets lie up to 3.6 um inside the sphere
