"""Control laws as plug-ins (eyerobot_control.laws): the package's three come from its
entry points, a law of one's own is chosen by its name and drives the controller, and
whatever a law asks for is held to the actuators' speed and limits."""

import importlib.metadata

import numpy as np
import pytest

from eyerobot_bringup.experiment import Experiment
from eyerobot_control import laws
from eyerobot_control.control import Controller, ControllerConfig, State
from eyerobot_kinematics import (
    actuators_to_joints,
    default_scene,
    forward,
    joints_to_actuators,
    rcm_error,
)

SCENE = default_scene()
UM = 1e-6


class HalfStepLaw(laws.RcmLaw):
    """The rcm law that goes half of each delta: a law of one's own, in a few lines."""
    name = 'half_rcm'
    description = 'half of each delta, the needle through the RCM'

    def goal(self, controller, base, delta):
        return base + 0.5 * delta


class JumpLaw(laws.RcmLaw):
    """Asks for the goal's set-points at once, however far."""
    name = 'jump'
    steps = 0

    def step(self, controller, goal):
        self.steps += 1
        return joints_to_actuators(self.solve(controller, goal), controller.model)


@pytest.fixture
def own_laws(monkeypatch):
    """Laws registered by a test are gone after it."""
    monkeypatch.setattr(laws, '_registered', {})


def _inside(law: str) -> Experiment:
    """An experiment of law `law` on the ideal simulator (each set-point reached within
    its period: measured = set-point), the needle through the RCM at the shape centre."""
    experiment = Experiment(law=law, fidelity='ideal', task='hold')
    experiment.reset()
    return experiment


def _move_by_hand(experiment: Experiment, delta_m, periods: int = 5000) -> list:
    """Jog by `delta_m` and run until reached: the set-points sent."""
    step, sent = experiment.step(delta_m), []
    for _ in range(periods):
        if step.actuators is not None:
            sent.append(step.actuators)
        if experiment.controller.command is None:
            return sent
        step = experiment.step()
    raise AssertionError(f'not reached in {periods} periods: {experiment.controller.text}')


def _tip(controller: Controller) -> np.ndarray:
    return forward(actuators_to_joints(controller.setpoint_a), controller.model)[:3, 3]


def test_the_entry_points_name_this_packages_three_laws_first():
    points = {p.name: p.value for p in
              importlib.metadata.entry_points(group=laws.ENTRY_POINT_GROUP)}
    assert points['rcm'] == 'eyerobot_control.laws:RcmLaw'
    assert points['jacobian'] == 'eyerobot_control.laws:JacobianLaw'
    assert points['delta_ik'] == 'eyerobot_control.laws:DeltaIkLaw'
    assert laws.law_names()[:3] == ('rcm', 'jacobian', 'delta_ik')
    assert laws.get('rcm').holds_rcm and not laws.get('delta_ik').holds_rcm
    assert laws.get('jacobian').steers_measured_tip


def test_an_unknown_law_is_refused_naming_the_known_ones():
    with pytest.raises(ValueError, match="no control law 'rmc': the known ones are rcm, "
                                         'jacobian, delta_ik'):
        laws.get('rmc')
    with pytest.raises(ValueError, match="law:='rmc' refused: not one of the choices; "
                                         "expected a string: 'rcm', 'jacobian', 'delta_ik'"):
        ControllerConfig(law='rmc')


def test_a_law_of_ones_own_is_chosen_by_name_and_drives_the_controller(own_laws):
    laws.register(HalfStepLaw())
    assert 'half_rcm' in laws.law_names()
    controller = (experiment := _inside('half_rcm')).controller
    assert controller.law.name == 'half_rcm'
    before = _tip(controller)
    _move_by_hand(experiment, [20 * UM, 0.0, 0.0])
    # Half of the 20 um asked, along x, with the needle still through the RCM.
    np.testing.assert_allclose(_tip(controller) - before, [10 * UM, 0.0, 0.0], atol=1e-9)
    assert rcm_error(actuators_to_joints(controller.setpoint_a), SCENE.rcm_point) < 1e-9
    assert controller.state == State.IDLE


def test_what_a_law_asks_for_is_held_to_the_actuators_speed_step(own_laws):
    law = JumpLaw()
    laws.register(law)
    controller = (experiment := _inside('jump')).controller
    start = controller.setpoint_a.copy()
    sent = _move_by_hand(experiment, [200 * UM, 0.0, 0.0])
    steps = np.abs(np.diff(np.vstack([start, *sent]), axis=0))
    assert law.steps == len(sent) > 1  # the law's step, every period: several periods ...
    assert np.all(steps <= controller._speed_step + 1e-15)  # ... none beyond the speed step


def test_a_law_is_registered_once_and_must_be_a_named_control_law(own_laws):
    with pytest.raises(ValueError, match="a control law named 'rcm' is known already"):
        laws.register(laws.RcmLaw())
    with pytest.raises(TypeError, match='a control law is a named ControlLaw'):
        laws.register(object())
    with pytest.raises(TypeError, match='a control law is a named ControlLaw'):
        laws.register(laws.ControlLaw())  # no name


def test_the_law_follows_a_new_law_taken_at_rest():
    controller = _inside('rcm').controller
    assert controller.reconfigure({'law': 'delta_ik'}) == 'taken'
    assert controller.law.name == 'delta_ik' and not controller.law.holds_rcm
