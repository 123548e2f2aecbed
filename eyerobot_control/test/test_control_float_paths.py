"""The controller's every-period paths on plain floats (issue 30, part 6) against numpy's
formulas they replace, to the bit."""

from dataclasses import replace

import numpy as np
import pytest

from eyerobot_control.control import Controller, ControllerConfig
from eyerobot_control.shaping import MAX_LEAD_PERIODS, Shaper
from eyerobot_kinematics import (
    default_model,
    default_scene,
    forward,
    joints_to_actuators,
    rcm_inverse,
)

MODEL, SCENE = default_model(), default_scene()


def _towards_numpy(shaper, goal, setpoint_a, setpoint_tip, max_step_m, period_s, solve,
                   measured_a):
    """Shaper.towards as it was, on arrays."""
    offset = goal - setpoint_tip
    distance = float(np.linalg.norm(offset))
    step = min(distance, max_step_m)
    if distance == 0.0 or step <= 0.0:
        return setpoint_a, setpoint_tip
    bound_lead = shaper.realtime and measured_a is not None
    for _ in range(6 if bound_lead else 4):
        tip = goal if step >= distance else setpoint_tip + offset * (step / distance)
        a = joints_to_actuators(solve(tip), MODEL)
        excess = float(np.max(np.abs(a - setpoint_a) / shaper.period_step(period_s)))
        if bound_lead:
            excess = max(excess, shaper.lead(a, measured_a) / MAX_LEAD_PERIODS)
        if excess <= 1.0 + 1e-9:
            break
        step /= excess * 1.05
    else:
        if bound_lead:
            return None
        a = shaper.speed_limited(a, setpoint_a, period_s)
    return shaper.within_limits(a), tip


@pytest.mark.parametrize('timing', ['lockstep', 'realtime'])
def test_set_point_shaping_on_floats_is_numpy_s_to_the_bit(timing):
    config = replace(ControllerConfig(), timing=timing)
    shaper = Shaper(MODEL, config)
    rng = np.random.default_rng(11)

    def solve(tip):
        return rcm_inverse(np.asarray(tip), SCENE.rcm_point, roll=0.1, model=MODEL, check=False)

    waited = 0
    for _ in range(400):
        start = SCENE.shape_centre + rng.normal(scale=1e-3, size=3)
        setpoint_a = joints_to_actuators(solve(start), MODEL)
        setpoint_tip = forward(solve(start), MODEL)[:3, 3]
        goal = setpoint_tip + rng.normal(scale=10 ** rng.uniform(-7, -3), size=3)
        # The robot behind the set-point by up to a few periods' motion (the lead limit).
        measured = setpoint_a + rng.uniform(-4, 4, 6) * shaper.speed_step \
            if rng.random() < 0.7 else None
        period = config.control_period_s * rng.choice([1.0, 0.5, 0.0])
        max_step = config.max_tip_speed_mps * period
        ours = shaper.towards(goal, setpoint_a, setpoint_tip, max_step, period,
                              lambda tip: solve(tip).tolist(), measured)
        theirs = _towards_numpy(shaper, goal, setpoint_a, setpoint_tip, max_step, period,
                                solve, measured)
        if theirs is None:
            assert ours is None
            waited += 1
            continue
        for a, b in zip(ours, theirs, strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    assert timing == 'lockstep' or waited > 0


def test_the_tip_errors_on_floats_are_numpy_s():
    controller = Controller(ControllerConfig(), SCENE, MODEL)
    rng = np.random.default_rng(3)
    start = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point), MODEL)
    for k in range(200):
        controller.measure(start + rng.normal(scale=1e-6, size=6), 0.002 * (k + 1))
        measured_tip = forward(controller.measured_q, MODEL)[:3, 3]
        assert np.array_equal(controller.measured_tip, measured_tip)
        expected = float(np.linalg.norm(measured_tip - controller.setpoint_tip))
        assert controller.tip_error() == expected
        commanded = forward(controller.setpoint_q, MODEL)[:3, 3]
        assert controller._commanded_error() == float(
            np.linalg.norm(commanded - controller.setpoint_tip))
