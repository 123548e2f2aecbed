"""The simulator's every-period paths on plain floats (issue 30, part 6) against what they
stand for: numpy's arithmetic to the bit, and geometric_contacts' sampled shaft."""

import math

import numpy as np
import pytest

from eyerobot_kinematics import (
    UnreachableTarget,
    clip_float,
    default_scene,
    joints_to_actuators,
    rcm_inverse,
)
from eyerobot_kinematics.contacts import RETINA
from eyerobot_sim.needle import bent_tip_pose
from eyerobot_sim.simulator import EyeRobotSim, SensorModel

SCENE = default_scene()


def _same(a, b) -> bool:
    """Equal to the bit, the sign of a zero included."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_the_sensor_model_reads_as_numpy_s_formula_did():
    rng = np.random.default_rng(5)
    for noise, bias, step in (((1e-7,) * 5 + (0.0,), (2e-8,) * 6, (1e-9,) * 5 + (0.0,)),
                              ((0.0,) * 6, (0.0,) * 6, (1e-6,) * 6),
                              ((1e-6,) * 6, (-3e-7,) * 6, (0.0,) * 6)):
        model = SensorModel(noise_std=noise, bias=bias, quantisation=step, seed=3)
        ours, theirs = np.random.default_rng(9), np.random.default_rng(9)
        for _ in range(300):
            true = rng.uniform(-0.01, 0.01, 6) * rng.choice([1.0, 1e-6, 0.0], 6)
            # numpy's formula, as the model had it.
            measured = true + np.array(bias) + theirs.standard_normal(6) * np.array(noise) \
                if any(noise) else true + np.array(bias)
            q = np.array(step)
            if any(step):
                measured = np.where(q > 0, np.round(measured / np.where(q > 0, q, 1.0)) * q,
                                    measured)
            assert _same(model.apply_floats(true.tolist(), ours), measured)


def test_clip_float_is_np_clip_ties_and_signed_zeros_included():
    values = [-1.0, -0.0, 0.0, 0.5, 1.0, 2.0, -1e-300]
    for value in values:
        for low in (-0.0, 0.0, -1.0):
            for high in (0.0, -0.0, 1.0):
                if high < low:
                    continue
                assert _same(clip_float(value, low, high),
                             np.clip(np.array([value]), np.array([low]), np.array([high]))[0])


def _moving(sim, rng, steps=400, reach=2e-5):
    start = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    sim.reset(start)
    for _ in range(steps):
        sim.set_targets(start + rng.uniform(-reach, reach, 6) * [1, 1, 1, 1, 1, 0])
        sim.step(3)
        yield


def test_the_tip_pose_is_bent_tip_pose_s_to_the_bit():
    rng = np.random.default_rng(1)
    with EyeRobotSim(fidelity='realistic') as sim:
        for _ in _moving(sim, rng):
            T = sim.rigid_tip_pose()
            expected = bent_tip_pose(T, sim.needle) if sim.needle.in_trocar else T
            assert _same(sim.tip_pose(), expected)
        assert sim.needle.in_trocar  # the bent case was there


def test_the_forces_as_floats_are_the_needle_s():
    rng = np.random.default_rng(2)
    with EyeRobotSim(fidelity='realistic') as sim:
        for _ in _moving(sim, rng, steps=100):
            load = sim.needle
            force, deflection = sim.needle_vectors()
            assert _same(force, load.force_n) and _same(deflection, load.tip_deflection_m)
            assert sim.trocar_force_n() == float(np.linalg.norm(load.force_n))
            assert sim.retina_force_n() == float(np.linalg.norm(sim.retina_force()))


def _random_pose(rng):
    """Joints of a tip somewhere in or near the eye (the retina's side too), the needle
    through or near the RCM."""
    while True:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        tip = SCENE.eye_centre + direction * rng.uniform(0.0, SCENE.eye_radius + 1e-3)
        rcm = SCENE.rcm_point + rng.normal(scale=3e-4, size=3)
        try:
            return rcm_inverse(tip, rcm, check=False)
        except UnreachableTarget:  # a direction no joints give
            continue


def test_the_shaft_s_bound_finds_no_touch_where_the_sampled_shaft_finds_one():
    # retina_force skips geometric_contacts when the bound says no point of the shaft can
    # be in the retina's part of the wall: it must never say so for a shaft that touches.
    rng = np.random.default_rng(7)
    from eyerobot_sim.bullet import pybullet

    touched = skipped = 0
    with EyeRobotSim(fidelity='realistic') as sim:
        for _ in range(1500):
            q = _random_pose(rng)
            for index, value in zip(sim._joint_indices, q, strict=True):
                pybullet.resetJointState(sim._robot, index, value, 0.0,
                                         physicsClientId=sim.client)
            sim._tip_state = None
            sim._update_needle()
            tip = sim._tip_position()
            touches = any(c.body == RETINA for c in sim.geometric_contacts())
            off = sim._shaft_off_the_retina(tip)
            assert not (off and touches), f'joints {q.tolist()}'
            touched += touches
            skipped += off
    assert touched > 20 and skipped > 50  # both cases came up


@pytest.mark.parametrize('fidelity', ['ideal', 'dynamic', 'realistic'])
def test_set_targets_on_floats_clamps_as_before(fidelity):
    with EyeRobotSim(fidelity=fidelity) as sim:
        lower, upper = sim.model.actuator_lower, sim.model.actuator_upper
        wide = (upper + (upper - lower)).tolist()
        result = sim.set_targets(wide)
        assert _same(result.targets, np.clip(np.array(wide), lower, upper))
        assert result.clamped and not sim.set_targets(result.targets.tolist()).clamped
        assert math.isfinite(sim.targets.sum())
        with pytest.raises(Exception, match='NaN|finite'):
            sim.set_targets([math.nan] + [0.0] * 5)
