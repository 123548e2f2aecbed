"""Tuning the controller core at run time (Controller.reconfigure): limits, gains and
tolerances at once, the law and the sensor offset at the next rest, the period never."""

import numpy as np
import pytest

from eyerobot_control.control import (
    AT_REST_FIELDS,
    RESTART_FIELDS,
    Controller,
    ControllerConfig,
    Refused,
    Source,
    State,
)
from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse

SCENE = default_scene()
UM = 1e-6


def _inside(**config) -> Controller:
    """A controller holding the needle through the RCM at the shape centre, tracking."""
    controller = Controller(ControllerConfig(**config), SCENE)
    a = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    controller.measure(a, 0.0)
    controller.start_path()
    assert controller.state == State.TRACKING
    return controller


def test_a_new_limit_is_taken_at_once_and_the_next_delta_meets_it():
    controller = _inside()
    assert controller.reconfigure({'max_delta_m': 50 * UM}) == 'taken'
    assert controller.config.max_delta_m == 50 * UM
    with pytest.raises(Refused, match='larger than max_delta_m'):
        controller._check_delta([100 * UM, 0.0, 0.0], 0, Source.PLANNER)


def test_a_new_speed_share_paces_the_set_points_from_the_next_period():
    controller = _inside()
    before = controller._speed_step.copy()
    controller.reconfigure({'actuator_speed_share': 0.3})
    np.testing.assert_allclose(controller._speed_step, before / 2)  # 0.6 -> 0.3


def test_a_bad_value_is_refused_as_at_start_and_nothing_changes():
    controller = _inside()
    # Each alone is in range; together they break jacobian_gain * period <= 1.
    with pytest.raises(ValueError, match='stability'):
        controller.reconfigure({'jacobian_gain_per_s': 2000.0})
    assert controller.config == ControllerConfig()
    with pytest.raises(ValueError, match=r'max_tip_speed_mps:=-1.0 refused: out of range; '
                       r'expected a float in \(0.0, 0.01\] m/s'):
        controller.reconfigure({'max_tip_speed_mps': -1.0})
    assert controller.config == ControllerConfig()


@pytest.mark.parametrize('name', RESTART_FIELDS)
def test_the_period_and_timing_need_a_restart(name):
    controller = _inside()
    new = {'control_period_s': 0.004, 'timing': 'realtime'}[name]
    with pytest.raises(ValueError, match=f'{name} takes a new value only when the controller '
                       'starts'):
        controller.reconfigure({name: new})
    assert controller.config == ControllerConfig()


def test_a_new_law_mid_trace_waits_for_the_next_rest_and_says_so():
    assert AT_REST_FIELDS == ('law', 'measurement_offset')
    controller = _inside()
    said = controller.reconfigure({'law': 'jacobian', 'max_tip_speed_mps': 5e-4})
    assert said == ("law 'jacobian' waits for the next rest (IDLE, HOLDING, DONE or FAULT); "
                    'now TRACKING')
    assert controller.pending_text == said
    assert controller.config.law == 'rcm'  # the trace goes on by its law
    assert controller.config.max_tip_speed_mps == 5e-4  # a limit at once
    assert controller.pending == {'law': 'jacobian'}
    controller.hold()
    assert controller.config.law == 'jacobian' and controller.pending == {}
    assert controller.pending_text == ''


def test_a_new_law_at_rest_is_taken_at_once():
    controller = _inside()
    controller.hold()
    assert controller.reconfigure({'law': 'delta_ik'}) == 'taken'
    assert controller.config.law == 'delta_ik'


def test_a_new_sensor_offset_at_rest_is_no_sensor_jump():
    controller = _inside()
    controller.hold()
    a = controller._raw_a.copy()
    controller.reconfigure({'measurement_offset': [30 * UM, 0.0, 0.0, 0.0, 0.0, 0.0]})
    controller.measure(a, 0.002)  # the same true position, read with the new offset
    assert controller.state == State.HOLDING, controller.text  # no sensor-jump fault
    np.testing.assert_allclose(controller._raw_a[0], a[0] + 30 * UM)
