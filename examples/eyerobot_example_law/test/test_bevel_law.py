"""The example law: known by its entry point, it turns the needle's roll to the bevel's
side while the tip goes where it is sent and the needle stays through the RCM."""

import numpy as np

from eyerobot_bringup.experiment import Experiment
from eyerobot_control import laws
from eyerobot_example_law import BEVEL_ROLL_RAD, BevelLaw
from eyerobot_kinematics import (
    actuators_to_joints,
    default_scene,
    forward,
    rcm_error,
)

SCENE = default_scene()
UM = 1e-6


def _inside() -> Experiment:
    """The law on the ideal simulator (each set-point reached within its period), the
    needle through the RCM at the shape centre (roll 0), waiting for manual moves."""
    experiment = Experiment(law="rcm_bevel", fidelity="ideal", task="hold")
    experiment.reset()
    return experiment


def _jog(experiment: Experiment, delta_m) -> tuple[list[float], float]:
    """One manual move, run to its end: the roll of each period's set-point, and the
    needle line's largest distance from the RCM [m]."""
    controller, rolls, off_rcm = experiment.controller, [], 0.0
    step = experiment.step(np.asarray(delta_m))
    while True:
        if step.actuators is not None:
            rolls.append(controller.roll())
            q = actuators_to_joints(controller.setpoint_a)
            off_rcm = max(off_rcm, float(rcm_error(q, SCENE.rcm_point)))
        if controller.command is None:
            return rolls, off_rcm
        assert len(rolls) < 10_000, controller.text
        step = experiment.step()


def test_the_entry_point_names_the_law():
    assert isinstance(laws.get('rcm_bevel'), BevelLaw)


def test_the_roll_turns_to_the_bevel_no_faster_than_a_period_allows():
    experiment = _inside()
    controller = experiment.controller
    start = controller.setpoint_a.copy()
    rolls, off_rcm = [0.0], 0.0
    for index in range(1, 40):  # to and fro, 100 um each
        more, off = _jog(experiment, [100 * UM * (-1) ** index, 0.0, 0.0])
        rolls, off_rcm = rolls + more, max(off_rcm, off)
    step = controller.model.actuator_max_speed[5] * controller.config.actuator_speed_share \
        * controller.config.control_period_s  # [rad] a period
    assert np.all(np.abs(np.diff(rolls)) <= step + 1e-12)
    assert rolls[-1] == BEVEL_ROLL_RAD  # turned all the way, and held there
    assert off_rcm < 1e-9  # the needle through the RCM throughout
    q = actuators_to_joints(controller.setpoint_a)
    tip_start = forward(actuators_to_joints(start))[:3, 3]
    np.testing.assert_allclose(forward(q)[:3, 3] - tip_start, [-100 * UM, 0.0, 0.0],
                               atol=1e-9)  # and the tip where the moves sent it
