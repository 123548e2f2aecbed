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
from eyerobot_sim.simulator import EyeRobotSim, SensorModel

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


def test_no_contacts_at_home_or_through_the_rcm(sim):
    assert sim.contacts() == []
    _set_joints(sim, rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    assert sim.contacts() == []


def test_retina_contact_through_the_trocar(sim):
    # The tip 0.1 mm into the wall at the posterior pole: its surface (radius 0.2 mm)
    # is 0.3 mm past the inner wall.
    tip = SCENE.eye_centre + (SCENE.inner_radius + 0.1 * MM) * SCENE.trocar_axis
    _set_joints(sim, rcm_inverse(tip, SCENE.rcm_point))
    contacts = {c.body: c for c in sim.contacts()}
    assert set(contacts) == {RETINA}
    assert contacts[RETINA].depth == pytest.approx(0.3 * MM, abs=CONTACT_DEPTH_TOLERANCE)


def test_trocar_contact_off_the_rcm(sim):
    # The needle parallel to the trocar axis, 0.25 mm off it: its surface reaches
    # 0.45 mm from the axis, 0.15 mm into the cannula wall (bore radius 0.3 mm).
    shift = 0.25 * MM * SCENE.shape_plane_axes[0]
    q = rcm_inverse(SCENE.shape_centre + shift, SCENE.rcm_point + shift)
    _set_joints(sim, q)
    contacts = {c.body: c for c in sim.contacts()}
    assert TROCAR in contacts
    assert contacts[TROCAR].depth == pytest.approx(0.15 * MM, abs=0.02 * MM)


def test_eye_wall_contact_away_from_the_trocar(sim):
    # The tip 0.25 mm into the wall, 30 deg around the eye from the trocar, the needle
    # coming straight along -x.
    towards_robot = -SCENE.trocar_axis
    sideways = SCENE.shape_plane_axes[1]
    direction = np.cos(np.radians(30)) * towards_robot + np.sin(np.radians(30)) * sideways
    tip = SCENE.eye_centre + (SCENE.eye_radius - 0.25 * MM) * direction
    q = rcm_inverse(tip, tip + [5 * MM, 0, 0])
    _set_joints(sim, q)
    bodies = {c.body for c in sim.contacts()}
    assert EYE_WALL in bodies and TROCAR not in bodies


CONTACT_DEPTH_TOLERANCE = 30e-6  # the needle is sampled every 25 um
