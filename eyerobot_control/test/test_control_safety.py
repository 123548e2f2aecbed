"""Refusals and holds of the controller core: nothing moves on bad input."""

import math

import numpy as np
import pytest

from eyerobot_control.control import Controller, ControllerConfig, Event, Source, State
from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse, within_limits
from eyerobot_planner.entry import ALIGN, INSERT, TRANSLATE, entry_plan

SCENE = default_scene()
MM = 1e-3


@pytest.fixture
def inside():
    """A controller holding the needle through the RCM at the shape centre, tracking."""
    controller = Controller(ControllerConfig(), SCENE)
    a = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    controller.measure(a, 0.0)
    controller.start_path()
    assert controller.inside_eye and controller.state == State.TRACKING
    return controller


@pytest.mark.parametrize('delta, reason', [
    ([math.nan, 0, 0], 'finite'), ([0, math.inf, 0], 'finite'), ([0, 0], 'finite'),
    ([0.02, 0, 0], 'larger than max_delta_m'),
])
def test_bad_deltas_are_refused_and_nothing_moves(inside, delta, reason):
    np.testing.assert_array_equal(inside.step(0.0).actuators, inside.setpoint_a)  # sent once
    before = inside.setpoint_a.copy()
    out = inside.accept_delta(delta, 0, Source.PLANNER)
    assert out.events[0][0] == Event.REFUSED and reason in out.events[0][3]
    assert inside.state == State.HOLDING and reason in inside.text
    assert inside.step(0.001).actuators is None  # nothing new to send: the robot stays
    np.testing.assert_array_equal(inside.setpoint_a, before)


def test_a_target_behind_the_retina_is_refused(inside):
    # The shape centre is 0.5 mm before the eye centre: 11.02 mm further along the trocar
    # axis is 10.52 mm past the centre, beyond the safe radius (10.5 mm), near the retina.
    inside.config = ControllerConfig(max_delta_m=0.02, max_manual_delta_m=0.02)
    deeper = 11.02 * MM * SCENE.trocar_axis
    out = inside.accept_delta(deeper, 0, Source.MANUAL)
    assert out.events[0][0] == Event.REFUSED
    assert 'too close to the wall' in out.events[0][3] or 'eye wall' in out.events[0][3]
    assert inside.command is None


def test_a_manual_delta_beyond_the_travel_is_refused(inside):
    inside.config = ControllerConfig(max_manual_delta_m=0.01)
    sideways = 4 * MM * SCENE.shape_plane_axes[0]  # inside the eye, beyond the actuators
    out = inside.accept_delta(sideways, 7, Source.MANUAL)
    assert out.events[0][:3] == (Event.REFUSED, Source.MANUAL, 7)
    assert 'limits' in out.events[0][3]


def test_a_manual_move_has_its_own_smaller_limit_and_its_refusal_holds_nothing(inside):
    # 5 mm along x of base: the planner's limit (10 mm) takes it, a jog's (1 mm) does not;
    # the refusal names the move asked for, in um.
    inside.stop()  # no path: a manual move is next
    inside.state = State.IDLE
    out = inside.accept_delta([5 * MM, 0.0, 0.0], 3, Source.MANUAL)
    assert out.events[0][:3] == (Event.REFUSED, Source.MANUAL, 3)
    assert 'the move (+5000.0, +0.0, +0.0) um is 5.0000 mm long: more than ' \
        'max_manual_delta_m = 1.0000 mm' in out.events[0][3]
    assert inside.state == State.IDLE and inside.command is None  # no hold
    assert inside.accept_delta([20e-6, 0.0, 0.0], 4, Source.MANUAL) is None  # taken
    assert inside.command is not None and inside.command.index == 4


def test_stale_state_holds_and_fresh_state_resumes(inside):
    config = inside.config
    assert inside.step(config.state_timeout_s / 2).actuators is not None
    assert inside.step(config.state_timeout_s * 2).actuators is None
    assert inside.state == State.HOLDING and 'old' in inside.text
    inside.measure(inside.setpoint_a, config.state_timeout_s * 2)
    out = inside.step(config.state_timeout_s * 2 + 0.001)
    assert inside.state == State.TRACKING
    assert out.request == 0  # asks for the sample again (the last request timed out)


def test_duplicate_and_out_of_order_samples(inside):
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None  # repeat: ignored
    assert inside.command.index == 0
    np.testing.assert_allclose(inside.command.goal, SCENE.shape_centre + [0, 0, 1e-5])
    out = inside.accept_delta([0, 0, 1e-5], 2, Source.PLANNER)
    assert out.events[0][0] == Event.REFUSED and 'expected' in out.events[0][3]


@pytest.mark.parametrize('field, value', [('mode', 'pid'), ('max_tip_speed_mps', 0.0),
                                          ('reach_tolerance_m', math.nan),
                                          ('jacobian_gain_per_s', 5000.0),
                                          ('measurement_offset', (0.0,) * 5)])
def test_bad_configuration_is_refused(field, value):
    with pytest.raises(ValueError):
        ControllerConfig(**{field: value})


def test_a_robot_that_moved_while_its_state_was_lost_is_a_fault(inside):
    config = inside.config
    inside.step(config.state_timeout_s * 2)  # stale: holding
    moved = inside.setpoint_a.copy()
    moved[4] += 50e-6  # the needle 50 um further in
    inside.measure(moved, config.state_timeout_s * 2)
    assert inside.state == State.FAULT
    assert 'away from where it was and from the set-point' in inside.text
    np.testing.assert_array_equal(inside.setpoint_a, moved)  # holds where it is, not back
    out = inside.step(config.state_timeout_s * 2 + 0.001)
    np.testing.assert_array_equal(out.actuators, moved)
    assert inside.state == State.FAULT


def test_a_noisy_reading_of_home_on_its_limit_still_plans_the_entry():
    # Home has L5 = 0, its lower limit; a sensor reads it 1 nm below.
    controller = Controller(ControllerConfig(), SCENE)
    controller.measure([0.0, 0.0, 0.0, 0.0, -1e-9, 0.0], 0.0)
    assert within_limits(controller.setpoint_q)
    plan = entry_plan(controller.setpoint_q, SCENE)
    assert [w.phase for w in plan] == [ALIGN, TRANSLATE, INSERT]


def test_a_robot_lagging_its_set_point_when_the_state_went_stale_is_no_fault(inside):
    # A real robot trails its set-point while it moves (here by 20 um on L1); the state
    # goes stale and comes back where it was: it did not move meanwhile, no FAULT.
    where = inside.setpoint_a.copy()
    inside.setpoint_a = where + np.array([20e-6, 0, 0, 0, 0, 0])
    inside.measure(where, 0.01)
    assert inside.note_state_age(1.0)
    inside.measure(where, 0.02)
    inside.step(0.02)
    assert inside.state != State.FAULT, inside.text
