"""Each reason the controller core faults or holds on its own has its Fault code, which
controller/status carries (`fault_code`) and eyerobot-ctl prints by name; an operator's
hold or stop, and every state after resume, is Fault.NONE."""

import numpy as np
import pytest

from eyerobot_control.codes import FAULT_TEXTS, Fault
from eyerobot_control.control import Controller, ControllerConfig, Source, State
from eyerobot_control.controller_node import status_message
from eyerobot_control.ctl import status_line
from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse
from eyerobot_msgs.msg import ControllerStatus

SCENE = default_scene()
MM, UM = 1e-3, 1e-6
PERIOD_S = 0.001  # the core's default control period
# The watches on the readings and the needle's limits off: the robots below teleport or
# never move, which those would find first.
OTHERS_OFF = dict(max_rcm_error_m=0.0, max_tip_error_m=0.0, freeze_periods=0,
                  sensor_jump_m=0.0)


def _inside(**config) -> Controller:
    """Holding the needle through the RCM at the shape centre, tracing a path."""
    controller = Controller(ControllerConfig(**config), SCENE)
    controller.measure(joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point)),
                       0.0)
    controller.start_path()
    return controller


def _manual_move(controller: Controller) -> None:
    """A 200 um manual move along base y under way."""
    controller.stop()
    controller.resume()
    assert controller.accept_delta([0.0, 200 * UM, 0.0], 1, Source.MANUAL) is None


def _run(controller: Controller, periods: int, reading, t: float = 0.0) -> float:
    """Up to `periods` periods; `reading(k, set-point)` is what the sensors say in period k.
    Stops at the first period that holds or faults; returns its time."""
    for k in range(periods):
        t += PERIOD_S
        out = controller.step(t)
        if controller.state in (State.HOLDING, State.FAULT):
            break
        controller.measure(reading(k, out.actuators if out.actuators is not None
                                   else controller.setpoint_a), t)
        if controller.state in (State.HOLDING, State.FAULT):
            break
    return t


def _at_tip(controller: Controller, point, t: float) -> None:
    """The robot read with its tip at `point` (base [m]), the needle through the RCM."""
    controller.measure(joints_to_actuators(rcm_inverse(point, SCENE.rcm_point)), t)
    controller.step(t)


def _stale(controller: Controller) -> None:
    controller.note_state_age(1.0)


def _moved_while_stale(controller: Controller) -> None:
    controller.note_state_age(1.0)
    controller.measure(controller.setpoint_a + 1 * MM, 0.1)


def _sensor_jump(controller: Controller) -> None:
    _manual_move(controller)
    _run(controller, 40, lambda k, a: a + (np.array([0, 0, 0, 200 * UM, 0, 0]) if k >= 20
                                           else 0.0))


def _sensor_frozen(controller: Controller) -> None:
    _manual_move(controller)
    frozen = {}

    def reading(k, a):
        a = a.copy()
        if k >= 5:
            a[2] = frozen.setdefault('L3', a[2])
        return a
    _run(controller, 60, reading)


def _actuator_stall(controller: Controller) -> None:
    _manual_move(controller)
    stuck = controller.setpoint_a.copy()
    _run(controller, 1000, lambda k, a: stuck)  # the robot never moves


def _actuator_slip(controller: Controller) -> None:
    _manual_move(controller)
    start = controller.setpoint_a.copy()
    # L1 trails beyond the tolerance, then slides back the other way.
    _run(controller, 200, lambda k, a: np.where(np.arange(6) == 0, start[0] - 60 * UM -
                                                k * 1 * UM, a))


def _rcm_error(controller: Controller) -> None:
    a = controller.setpoint_a.copy()
    a[0] += 100 * UM  # L1 alone: the needle pivots about another point than the RCM
    controller.measure(a, PERIOD_S)
    controller.step(PERIOD_S)


def _tip_error(controller: Controller) -> None:
    _at_tip(controller, controller.setpoint_tip + [0, 60 * UM, 0], PERIOD_S)


def _trocar_force(controller: Controller) -> None:
    controller.measure_force(7.6e-3)
    controller.step(PERIOD_S)


def _tip_force(controller: Controller) -> None:
    controller.measure_force(tip_force_n=0.3e-3)
    controller.step(PERIOD_S)


def _retina_contact(controller: Controller) -> None:
    _at_tip(controller, SCENE.eye_centre + (SCENE.inner_radius - 0.1 * MM) * SCENE.trocar_axis,
            PERIOD_S)


def _outside_safe_region(controller: Controller) -> None:
    _at_tip(controller, SCENE.eye_centre + (SCENE.safe_radius + 0.2 * MM) * SCENE.trocar_axis,
            PERIOD_S)


def _sample_refused(controller: Controller) -> None:
    controller.accept_delta([0.02, 0.0, 0.0], 0, Source.PLANNER)  # beyond max_delta_m


def _foreign_run(controller: Controller) -> None:
    controller.fault(Fault.FOREIGN_RUN, 'another eyerobot run is on ROS_DOMAIN_ID 7')


# code, its state, the core's config for it, what brings it about, words of the text
CASES = [
    (Fault.STATE_STALE, State.HOLDING, {}, _stale, 'measured state is 1.000 s old'),
    (Fault.STATE_MOVED, State.FAULT, {}, _moved_while_stale, 'came back 1.000 mm away'),
    (Fault.SENSOR_JUMP, State.FAULT, {}, _sensor_jump, 'the sensor of L4 jumped'),
    (Fault.SENSOR_FROZEN, State.FAULT, dict(max_tip_error_m=0.0, max_rcm_error_m=0.0),
     _sensor_frozen, 'the sensor of L3 read the same'),
    (Fault.ACTUATOR_STALL, State.HOLDING, OTHERS_OFF, _actuator_stall, 'stalled'),
    (Fault.ACTUATOR_SLIP, State.FAULT, OTHERS_OFF, _actuator_slip, 'actuator L1 slipped'),
    (Fault.RCM_ERROR, State.FAULT, dict(sensor_jump_m=0.0, max_tip_error_m=0.0), _rcm_error,
     'um off the RCM'),
    (Fault.TIP_ERROR, State.FAULT, dict(sensor_jump_m=0.0), _tip_error,
     'the measured tip is 60.0 um from its set-point'),
    (Fault.TROCAR_FORCE, State.FAULT, {}, _trocar_force, 'pushes the trocar with 7.60 mN'),
    (Fault.TIP_FORCE, State.FAULT, {}, _tip_force, 'its tip feels 0.30 mN'),
    (Fault.RETINA_CONTACT, State.FAULT, dict(OTHERS_OFF, stall_tolerance_m=0.01),
     _retina_contact, 'the needle touches the retina ('),
    (Fault.OUTSIDE_SAFE_REGION, State.HOLDING, dict(OTHERS_OFF, stall_tolerance_m=0.01),
     _outside_safe_region, 'left the safe region'),
    (Fault.SAMPLE_REFUSED, State.HOLDING, {}, _sample_refused, 'sample 0 refused'),
    (Fault.FOREIGN_RUN, State.FAULT, {}, _foreign_run, 'another eyerobot run'),
]


def test_every_code_but_none_has_a_case_here():
    assert {case[0] for case in CASES} == set(Fault) - {Fault.NONE}
    assert set(FAULT_TEXTS) == set(Fault)


@pytest.mark.parametrize('code, state, config, cause, words', CASES,
                         ids=[case[0].name for case in CASES])
def test_each_fault_and_safety_hold_has_its_code_in_the_status(code, state, config, cause,
                                                               words):
    controller = _inside(**config)
    assert controller.fault_code == Fault.NONE
    cause(controller)
    assert (controller.state, controller.fault_code) == (state, code), controller.text
    assert words in controller.text, controller.text
    status = status_message(controller)
    assert (status.state, status.fault_code) == (state, code)
    assert f'{state.name} {code.name}' in status_line(status)


@pytest.mark.parametrize('how', ['hold', 'stop'])
def test_a_hold_or_stop_asked_for_is_no_fault(how):
    controller = _inside()
    getattr(controller, how)()
    assert (controller.state, controller.fault_code) == (State.HOLDING, Fault.NONE)
    assert status_line(status_message(controller)).startswith('HOLDING   index')


def test_resume_clears_the_code_and_a_late_state_during_a_safety_hold_keeps_its_code():
    controller = _inside()
    _sample_refused(controller)
    controller.note_state_age(1.0)  # late during the refusal's hold: says both, keeps why
    assert controller.fault_code == Fault.SAMPLE_REFUSED
    assert 'refused' in controller.text and 's old' in controller.text
    controller.measure(controller.setpoint_a, 0.1)
    controller.step(0.1)  # the state is back, the hold stays
    assert (controller.state, controller.fault_code) == (State.HOLDING, Fault.SAMPLE_REFUSED)
    controller.resume()
    assert (controller.state, controller.fault_code) == (State.TRACKING, Fault.NONE)
    _foreign_run(controller)
    controller.resume()
    assert (controller.state, controller.fault_code) == (State.IDLE, Fault.NONE)


def test_ctl_prints_no_code_name_without_a_fault():
    line = status_line(ControllerStatus(state=ControllerStatus.TRACKING, index=3))
    assert line.startswith('TRACKING  index 3')
    line = status_line(ControllerStatus(state=ControllerStatus.FAULT,
                                        fault_code=ControllerStatus.FAULT_SENSOR_JUMP))
    assert line.startswith('FAULT SENSOR_JUMP index 0')
