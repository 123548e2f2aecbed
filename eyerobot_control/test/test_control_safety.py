"""Refusals and holds of the controller core: nothing moves on bad input."""

import math

import numpy as np
import pytest

from eyerobot_control.control import (
    Controller,
    ControllerConfig,
    Event,
    Refused,
    Source,
    State,
)
from eyerobot_kinematics import (
    InvalidInput,
    default_scene,
    joints_to_actuators,
    rcm_inverse,
    within_limits,
)
from eyerobot_kinematics.contacts import RETINA, contacts_at
from eyerobot_planner.entry import ALIGN, INSERT, TRANSLATE, entry_plan, retract_plan

SCENE = default_scene()
MM = 1e-3


# The watches on the readings and the needle's limits off: for the tests of one other
# watch, whose robot teleports or never moves (and would be a sensor fault first).
OTHER_WATCHES_OFF = dict(max_rcm_error_m=0.0, max_tip_error_m=0.0, freeze_periods=0,
                         sensor_jump_m=0.0)


def _inside(**config) -> Controller:
    """A controller holding the needle through the RCM at the shape centre, tracking."""
    controller = Controller(ControllerConfig(**config), SCENE)
    a = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
    controller.measure(a, 0.0)
    controller.start_path()
    assert controller.inside_eye and controller.state == State.TRACKING
    return controller


@pytest.fixture
def inside():
    return _inside()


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
    assert out.events[0][3] == 'the manual move (+5000.0, +0.0, +0.0) um refused: it is ' \
        '5.0000 mm long: more than max_manual_delta_m = 1.0000 mm'
    assert inside.state == State.IDLE and inside.command is None  # no hold
    assert inside.accept_delta([20e-6, 0.0, 0.0], 4, Source.MANUAL) is None  # taken
    assert inside.command is not None and inside.command.index == 4


def test_stale_state_holds_until_resume_and_says_the_state_is_back(inside):
    config = inside.config
    assert inside.step(config.state_timeout_s / 2).actuators is not None
    assert inside.step(config.state_timeout_s * 2).actuators is None
    assert inside.state == State.HOLDING and 'old' in inside.text
    inside.measure(inside.setpoint_a, config.state_timeout_s * 2)
    assert inside.step(config.state_timeout_s * 2 + 0.001).request is None
    assert inside.state == State.HOLDING  # latched: the operator decides
    assert 'measured state is back' in inside.text and 'resume' in inside.text
    inside.resume()
    assert inside.state == State.TRACKING
    assert inside.step(config.state_timeout_s * 2 + 0.002).request == 0  # asks again


def test_a_stale_hold_while_nothing_moves_passes_by_itself():
    controller = Controller(ControllerConfig(), SCENE)
    controller.measure(joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point)),
                       0.0)
    assert controller.state == State.IDLE
    controller.step(controller.config.state_timeout_s * 2)
    assert controller.state == State.HOLDING and 'old' in controller.text
    controller.measure(controller.setpoint_a, controller.config.state_timeout_s * 2)
    controller.step(controller.config.state_timeout_s * 2 + 0.001)
    assert controller.state == State.IDLE  # idle before: no fault to confirm


def test_an_entry_asked_for_while_an_idle_stale_hold_passes_starts_when_the_state_is_back():
    controller = Controller(ControllerConfig(), SCENE)
    controller.measure([0.0] * 6, 0.0)
    late = controller.config.state_timeout_s * 2
    controller.step(late)
    assert controller.state == State.HOLDING
    controller.start_entry(entry_plan(controller.setpoint_q, SCENE))  # not refused
    assert controller.state == State.ENTERING
    assert controller.step(late + 0.001).actuators is None  # the state is still late
    controller.measure(controller.setpoint_a, late + 0.002)
    assert controller.step(late + 0.003).actuators is not None  # back: the entry runs
    assert controller.state == State.ENTERING


def test_a_jog_sent_while_an_idle_stale_hold_passes_moves_when_the_state_is_back():
    # A loaded machine delays the state past state_timeout_s while the robot is idle;
    # the operator's jog then is no refusal: it waits, and moves when the state is back.
    controller = Controller(ControllerConfig(), SCENE)
    controller.measure(joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point)),
                       0.0)
    late = controller.config.state_timeout_s * 2
    controller.step(late)
    assert controller.state == State.HOLDING
    held = controller.setpoint_a.copy()
    assert controller.accept_delta([20e-6, 0.0, 0.0], 5, Source.MANUAL) is None  # taken
    assert controller.command is not None and controller.command.index == 5
    assert controller.step(late + 0.001).actuators is None  # still late: nothing moves
    np.testing.assert_array_equal(controller.setpoint_a, held)
    controller.measure(held, late + 0.002)
    assert controller.step(late + 0.003).actuators is not None  # back: the jog runs
    assert controller.state == State.IDLE and controller.command is not None


def test_a_jog_while_a_stale_hold_waits_for_resume_is_refused(inside):
    inside.stop()
    inside.resume()  # idle inside the eye
    inside.start_path()  # tracing: a stale hold waits for the operator
    inside.step(inside.config.state_timeout_s * 2)
    out = inside.accept_delta([20e-6, 0.0, 0.0], 5, Source.MANUAL)
    assert out.events[0][0] == Event.REFUSED and 'holding' in out.events[0][3]
    assert inside.command is None


def test_with_resume_on_fresh_state_a_stale_hold_passes_by_itself(inside):
    inside.config = ControllerConfig(resume_on_fresh_state=True)
    config = inside.config
    inside.step(config.state_timeout_s * 2)
    assert inside.state == State.HOLDING
    inside.measure(inside.setpoint_a, config.state_timeout_s * 2)
    out = inside.step(config.state_timeout_s * 2 + 0.001)
    assert inside.state == State.TRACKING
    assert out.request == 0  # asks for the sample again (the last request timed out)


def test_an_operator_hold_outlasts_a_stale_state_even_with_resume_on_fresh_state(inside):
    inside.config = ControllerConfig(resume_on_fresh_state=True)
    inside.hold()
    inside.step(inside.config.state_timeout_s * 2)  # stale while held
    # The text says both: why it holds, and that the state is late meanwhile.
    assert inside.text.startswith('hold requested; measured state is 1.000 s old')
    out = inside.accept_delta([20e-6, 0.0, 0.0], 5, Source.MANUAL)
    assert 'hold requested' in out.events[0][3]
    inside.measure(inside.setpoint_a, inside.config.state_timeout_s * 2)
    inside.step(inside.config.state_timeout_s * 2 + 0.001)
    assert inside.state == State.HOLDING and inside.text == 'hold requested'


def test_after_stop_no_jog_moves_until_resume(inside):
    inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER)
    inside.stop()
    assert inside.state == State.HOLDING and 'stopped' in inside.text
    assert inside.command is None and not inside.tracking_path
    out = inside.accept_delta([20e-6, 0.0, 0.0], 1, Source.MANUAL)
    assert out.events[0][:2] == (Event.REFUSED, Source.MANUAL)
    assert 'stopped' in out.events[0][3] and inside.command is None
    inside.resume()
    assert inside.state == State.IDLE  # the task was dropped: nothing to go back to
    assert inside.accept_delta([20e-6, 0.0, 0.0], 2, Source.MANUAL) is None


def test_a_hand_move_while_held_moves_the_tip_keeps_the_hold_and_the_path_goes_on_from_it(
        inside):
    # Sample 0 from the shape centre (where the tip is) 10 um along x, held half-way; a
    # 20 um move along y by hand; resume: sample 0 is reached 20 um along y off the plan,
    # and sample 1 (another 10 um along x) from there.
    start = inside.setpoint_tip.copy()
    inside.accept_delta([10e-6, 0, 0], 0, Source.PLANNER)
    t = _run(inside, 0.0, 0.002)  # 2 um of the 10 at 1 mm/s, then held
    inside.hold()
    held_tip = inside.setpoint_tip.copy()
    out = inside.accept_delta([0, 20e-6, 0], 7, Source.MANUAL)
    assert out is None and inside.state == State.HOLDING, inside.text
    with pytest.raises(Refused, match='the move by hand is under way'):
        inside.resume()
    t = _run(inside, t, t + 0.1)
    assert inside.state == State.HOLDING and inside.last_event == (Event.REACHED,
                                                                   Source.MANUAL, 7)
    np.testing.assert_allclose(inside.setpoint_tip, held_tip + [0, 20e-6, 0], atol=1e-12)
    assert 'hold requested; moved by hand' in inside.text and 'resume' in inside.text
    inside.resume()
    assert inside.state == State.TRACKING
    t = _run(inside, t, t + 0.1)
    assert inside.next_sample == 1
    np.testing.assert_allclose(inside.setpoint_tip, start + [10e-6, 20e-6, 0], atol=1e-12)
    inside.accept_delta([10e-6, 0, 0], 1, Source.PLANNER)
    _run(inside, t, t + 0.1)
    np.testing.assert_allclose(inside.setpoint_tip, start + [20e-6, 20e-6, 0], atol=1e-12)


def test_a_path_is_not_traced_or_resumed_while_the_delta_node_passes_manual_moves(inside):
    # The delta node passes manual moves only: no path sample would come, the trace would
    # wait at its sample forever.
    inside.stop()
    inside.resume()
    inside.manual_moves_on = True
    with pytest.raises(Refused, match='the delta node passes manual moves .source manual.'
                       '.*eyerobot-ctl manual off'):
        inside.start_path()
    assert inside.state == State.IDLE and not inside.tracking_path
    inside.manual_moves_on = False
    inside.start_path()
    inside.set_manual_moves(True)  # switched mid-path: it waits, held as by the operator
    assert inside.state == State.HOLDING and 'manual moves on: the path waits' in inside.text
    assert inside.accept_delta([0, 5e-6, 0], 3, Source.MANUAL) is None  # by hand: taken
    _run(inside, 0.0, 0.1)
    assert inside.state == State.HOLDING and 'moved by hand' in inside.text
    with pytest.raises(Refused, match='cannot resume the path: the delta node passes'):
        inside.resume()
    assert inside.state == State.HOLDING
    inside.set_manual_moves(False)
    inside.resume()
    assert inside.state == State.TRACKING and inside.tracking_path


def test_a_hand_move_is_refused_after_stop_on_a_late_state_and_in_a_fault(inside):
    inside.stop()
    out = inside.accept_delta([0, 20e-6, 0], 1, Source.MANUAL)
    assert out.events[0][0] == Event.REFUSED and 'stopped' in out.events[0][3]
    inside.resume()
    inside.hold()
    inside.step(inside.config.state_timeout_s * 2)  # the state goes stale: held on it too
    out = inside.accept_delta([0, 20e-6, 0], 2, Source.MANUAL)
    assert out.events[0][0] == Event.REFUSED and 'old' in out.events[0][3]
    assert inside.command is None


@pytest.mark.parametrize('state', [State.IDLE, State.TRACKING, State.DONE])
def test_resume_with_nothing_held_says_so(inside, state):
    inside.state = state
    with pytest.raises(Refused, match=f'nothing to resume: the controller is {state.name}'):
        inside.resume()
    assert inside.state == state


def test_a_fault_latches_until_resume_which_leaves_the_robot_idle_where_it_is(inside):
    inside.step(inside.config.state_timeout_s * 2)
    moved = inside.setpoint_a + np.array([0, 0, 0, 0, 50e-6, 0])
    inside.measure(moved, inside.config.state_timeout_s * 2)
    assert inside.state == State.FAULT
    for command in (inside.start_path, lambda: inside.start_entry([])):
        with pytest.raises(Refused, match='FAULT'):
            command()
    assert inside.state == State.FAULT
    inside.resume()
    assert inside.state == State.IDLE and 'fault' in inside.text
    np.testing.assert_array_equal(inside.setpoint_a, moved)


def _tracking_manual(inside):
    inside.stop()
    inside.resume()
    assert inside.accept_delta([0.0, 200e-6, 0.0], 1, Source.MANUAL) is None


def test_an_actuator_that_does_not_follow_its_set_point_is_a_stall():
    inside = _inside(**OTHER_WATCHES_OFF)  # a robot that never moves: a frozen sensor too
    config = inside.config
    _tracking_manual(inside)
    stuck = inside.setpoint_a.copy()
    t = 0.0
    while inside.state != State.HOLDING and t < 1.0:
        t += config.control_period_s
        inside.step(t)
        inside.measure(stuck, t)  # the robot never moves
    assert inside.state == State.HOLDING, inside.text
    assert 'stalled' in inside.text and 'um behind its set-point' in inside.text
    # Detected once the lag stayed beyond the tolerance for stall_time_s (the lag grows
    # at the set-point's speed, 1 mm/s at most along the tip: within 0.2 s), not before.
    assert config.stall_time_s < t < config.stall_time_s + 0.2
    np.testing.assert_array_equal(inside.setpoint_a, stuck)  # holds where the robot is
    inside.resume()
    assert inside.state == State.IDLE and inside.command is not None  # the move goes on


def test_a_lagging_but_following_actuator_is_no_stall(inside):
    config = inside.config
    _tracking_manual(inside)
    lagging, t = [], 0.0
    for _ in range(200):
        t += config.control_period_s
        out = inside.step(t)
        if out.actuators is not None:
            lagging.append(out.actuators)
        # The robot reaches each set-point 3 periods late.
        inside.measure(lagging[max(0, len(lagging) - 3)], t)
    assert inside.state != State.HOLDING, inside.text


def _measured_tip_at(inside, point, t):
    inside.measure(joints_to_actuators(rcm_inverse(point, SCENE.rcm_point)), t)
    return inside.step(t)


def test_the_needle_leaving_the_safe_region_holds_and_touching_the_retina_is_a_fault():
    # The robot teleports: a sensor jump too, and a slip (it moves away from its set-point).
    inside = _inside(**OTHER_WATCHES_OFF, stall_tolerance_m=0.01)
    axis = SCENE.trocar_axis
    beyond = SCENE.eye_centre + (SCENE.safe_radius + 0.2 * MM) * axis
    _measured_tip_at(inside, beyond, 0.001)
    assert inside.state == State.HOLDING and 'left the safe region' in inside.text
    inside.resume()
    _measured_tip_at(inside, beyond, 0.002)  # still out, but no new hold: a jog may go back
    assert inside.state == State.TRACKING
    at_retina = SCENE.eye_centre + (SCENE.inner_radius - 0.1 * MM) * axis
    assert any(c.body == RETINA for c in contacts_at(rcm_inverse(at_retina, SCENE.rcm_point),
                                                      SCENE))
    _measured_tip_at(inside, at_retina, 0.003)
    assert inside.state == State.FAULT and 'touches the retina' in inside.text


def test_duplicate_and_out_of_order_samples(inside):
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None  # repeat: ignored
    assert inside.command.index == 0
    np.testing.assert_allclose(inside.command.goal, SCENE.shape_centre + [0, 0, 1e-5])
    out = inside.accept_delta([0, 0, 1e-5], 2, Source.PLANNER)
    assert out.events[0][0] == Event.REFUSED and 'expected' in out.events[0][3]


def _reach(controller: Controller, delta, index: int, last: bool = False) -> None:
    """Sample `index` accepted and reached by a robot that is where it is told (1 ms
    periods)."""
    assert controller.accept_delta(delta, index, Source.PLANNER, last) is None
    t = controller.measured_time
    for _ in range(10_000):
        t += 0.001
        controller.step(t)
        controller.measure(controller.setpoint_a, t)
        if controller.command is None:
            return
    raise AssertionError(f'sample {index} not reached: {controller.text}')


def test_a_late_repeat_of_the_last_sample_after_the_path_is_done_is_ignored(inside):
    # Across a lossy link the delta node sends a sample again when it hears no request
    # for the next; the repeat of the last one can come after the path is done. It once
    # held the controller ("sample 27 refused: no path is being traced") at the end of
    # a heart whose every sample had been reached.
    _reach(inside, [0, 0, 1e-5], 0)
    _reach(inside, [0, 0, 1e-5], 1, last=True)
    inside.step(inside.measured_time + 0.001)
    assert inside.state == State.DONE and not inside.tracking_path
    done_text = inside.text
    assert inside.accept_delta([0, 0, 1e-5], 1, Source.PLANNER, True) is None
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None
    assert (inside.state, inside.text, inside.command) == (State.DONE, done_text, None)
    # a sample of no path at all is still refused: only a repeat is harmless
    out = inside.accept_delta([0, 0, 1e-5], 2, Source.PLANNER)
    assert out.events[0][0] == Event.REFUSED and 'no path is being traced' in out.events[0][3]


def test_repeats_during_a_hold_are_ignored_and_refusals_keep_the_hold_s_reason(inside):
    _reach(inside, [0, 0, 1e-5], 0)
    assert inside.accept_delta([0, 0, 1e-5], 1, Source.PLANNER) is None  # in progress
    inside.hold('held by the operator')
    assert inside.accept_delta([0, 0, 1e-5], 0, Source.PLANNER) is None  # reached before
    assert inside.accept_delta([0, 0, 1e-5], 1, Source.PLANNER) is None  # the one held
    assert (inside.state, inside.text) == (State.HOLDING, 'held by the operator')
    for _ in range(3):  # a new sample is refused each time, and the reason stays the first
        out = inside.accept_delta([0, 0, 1e-5], 2, Source.PLANNER)
        assert out.events[0][3] == 'sample 2 refused: the controller is holding (held by ' \
            'the operator)'
        assert (inside.state, inside.text) == (State.HOLDING, 'held by the operator')
    inside.resume()
    assert inside.state == State.TRACKING and inside.command.index == 1


@pytest.mark.parametrize('field, value', [('law', 'pid'), ('max_tip_speed_mps', 0.0),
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


def test_resume_is_refused_while_the_measured_state_is_still_missing(inside):
    inside.step(inside.config.state_timeout_s * 2)
    with pytest.raises(Refused, match='cannot resume: measured state is 1.000 s old'):
        inside.resume()
    assert inside.state == State.HOLDING


def test_the_way_out_runs_as_retracting_and_ends_idle_outside_the_eye(inside):
    plan = retract_plan(inside.setpoint_q, SCENE)
    inside.stop()
    with pytest.raises(Refused, match='resume first'):
        inside.start_entry(plan, state=State.RETRACTING)
    inside.resume()
    inside.start_entry(plan, state=State.RETRACTING)
    assert inside.state == State.RETRACTING
    assert inside.accept_delta([20e-6, 0, 0], 1, Source.MANUAL).events[0][0] == Event.REFUSED
    t = 0.0
    while inside.state == State.RETRACTING and t < 60.0:
        t += inside.config.control_period_s
        out = inside.step(t)
        inside.measure(out.actuators if out.actuators is not None else inside.setpoint_a, t)
    assert inside.state == State.IDLE and inside.text == 'out of the eye: retract done'
    assert not inside.inside_eye  # through the wall by plan: no safety hold on the way
    np.testing.assert_allclose(inside.setpoint_q, plan[-1].q, atol=1e-12)


def _run(controller, t: float, until_s: float) -> float:
    """Step and measure (the robot where its set-point is) until `until_s`; the time."""
    while t < until_s:
        t += controller.config.control_period_s
        out = controller.step(t)
        controller.measure(out.actuators if out.actuators is not None else
                           controller.setpoint_a, t)
    return t


@pytest.mark.parametrize('how', ['stop', 'hold'])
def test_stop_or_hold_during_the_way_out_holds_there_and_never_faults(inside, how):
    # Mid-waypoint, the set-point has moved millimetres from where the last waypoint ended
    # (the needle withdraws along the trocar): the held set-point is where it is now.
    inside.stop()
    inside.resume()
    inside.start_entry(retract_plan(inside.setpoint_q, SCENE), state=State.RETRACTING)
    t = _run(inside, 0.0, 1.5)
    assert inside.state == State.RETRACTING
    getattr(inside, how)()
    held = inside.setpoint_a.copy()
    t = _run(inside, t, t + 0.5)
    assert inside.state == State.HOLDING, inside.text
    np.testing.assert_array_equal(inside.setpoint_a, held)
    assert inside.tip_error() < 1e-9
    inside.resume()
    if how == 'stop':  # the task dropped: retract again from here
        assert inside.state == State.IDLE
        inside.start_entry(retract_plan(inside.setpoint_q, SCENE), state=State.RETRACTING)
    assert inside.state == State.RETRACTING
    _run(inside, t, t + 60.0)
    assert inside.state == State.IDLE and inside.text == 'out of the eye: retract done'


def test_during_the_way_out_the_status_says_its_progress_and_the_tip_error_to_it(inside):
    # (The tip error was to where the last waypoint ended: 16073.527 um during an entry.)
    inside.stop()
    inside.resume()
    inside.start_entry(retract_plan(inside.setpoint_q, SCENE), state=State.RETRACTING)
    steps = len(inside.entry)
    first = inside.entry[0]
    assert inside.entry_progress() == f'{first.phase} (1 of {steps}) 0% of ' \
        f'{first.duration_s:.2f} s'
    t = _run(inside, 0.0, 1.5)  # the robot where its set-point is, a period late
    assert inside.state == State.RETRACTING
    assert inside.tip_error() < 10e-6  # a period's motion, not millimetres
    progress = inside.entry_progress()
    assert f'of {steps})' in progress and '%' in progress
    _run(inside, t, t + 60.0)
    assert inside.state == State.IDLE and inside.entry_progress() is None


def test_plans_are_paced_so_that_the_actuators_can_follow():
    # The entry plan moves at the actuators' top speed (and inserts at the given speed);
    # the controller runs it at most at actuator_speed_share (0.6) of it: 3 mm/s here.
    controller = Controller(ControllerConfig(), SCENE)
    controller.measure([0.0] * 6, 0.0)
    plan = entry_plan(controller.setpoint_q, SCENE, insertion_speed_mps=4e-3)
    controller.start_entry(plan)
    assert [w.phase for w in controller.entry] == [w.phase for w in plan]
    top = controller.model.actuator_max_speed * controller.config.actuator_speed_share
    a = joints_to_actuators(controller.setpoint_q)
    for given, paced in zip(plan, controller.entry, strict=True):
        target = joints_to_actuators(paced.q)
        assert np.max(np.abs(target - a) / top) == pytest.approx(paced.duration_s)
        assert paced.duration_s >= given.duration_s
        a = target
    insert = controller.entry[-1]
    assert insert.duration_s == pytest.approx(plan[-1].duration_s * 4 / 3)  # 4 -> 3 mm/s


def _moving(inside, periods, reading, t=0.0):
    """Run `periods` periods of a 200 um manual move; `reading(k, set-point)` is what the
    sensors say in period k. Returns the time of the period that found a fault (in its
    step or on its reading), or of the last."""
    _tracking_manual(inside)
    for k in range(periods):
        t += inside.config.control_period_s
        out = inside.step(t)
        if inside.state == State.FAULT:
            return t
        inside.measure(reading(k, out.actuators if out.actuators is not None
                               else inside.setpoint_a), t)
        if inside.state == State.FAULT:
            return t
    return t


def test_a_sensor_that_jumps_faster_than_its_actuator_moves_is_a_fault_at_once(inside):
    config = inside.config
    jump = np.array([0, 0, 0, 200e-6, 0, 0])
    sent = []

    def reading(k, setpoint):
        sent.append(setpoint)
        return setpoint + (jump if k >= 20 else 0)  # follows exactly, then reads 0.2 mm more

    t = _moving(inside, 40, reading)
    assert inside.state == State.FAULT and 'the sensor of L4 jumped' in inside.text
    # Found on the first state that jumped: period 21 (the 21st reading, k = 20).
    assert t == pytest.approx(21 * config.control_period_s)
    np.testing.assert_array_equal(inside.setpoint_a, sent[-1])  # holds where it was sent
    with pytest.raises(Refused, match=r'L4 reads 19\d\.\d um off its last trusted reading'):
        inside.resume()
    inside.measure(sent[-1], t + 0.002)  # the sensor reads right again: resume is safe
    inside.resume()
    assert inside.state == State.IDLE


def test_a_following_robot_at_the_top_speed_is_no_sensor_jump(inside):
    config = inside.config
    top = inside.model.actuator_max_speed * config.control_period_s
    a, t = inside.setpoint_a.copy(), 0.0
    for _ in range(20):  # every actuator at its top speed: the most it can move
        t += config.control_period_s
        a = a + top
        inside.measure(a, t)
    assert inside.state != State.FAULT, inside.text


def test_a_reading_that_stays_the_same_while_the_set_point_moves_is_a_frozen_sensor():
    # The needle's limits would find the lag first here (the core's 1 ms periods).
    inside = _inside(max_tip_error_m=0.0, max_rcm_error_m=0.0)
    config = inside.config
    frozen = {}

    def reading(k, setpoint):
        value = setpoint.copy()
        if k >= 5:  # from the 6th state on, L3 reads what it read then
            value[2] = frozen.setdefault('L3', setpoint[2])
        return value

    t = _moving(inside, 60, reading)
    assert inside.state == State.FAULT and 'sensor of L3 read the same for 10 states' in \
        inside.text, inside.text
    # Frozen from the 6th reading (k = 5) on: its 10th repeat is the 16th reading, which the
    # 17th period sees.
    assert t == pytest.approx(17 * config.control_period_s)
    inside.resume()
    assert inside.state == State.IDLE  # a new move finds it again within 10 periods


@pytest.mark.parametrize('limit, offset, words', [
    ('max_tip_error_m', np.array([0, 60e-6, 0]), 'the measured tip is 60.0 um from its set-point'),
])
def test_the_measured_tip_beyond_its_limit_is_a_fault_once(limit, offset, words):
    inside = _inside(sensor_jump_m=0.0)  # the reading teleports
    tip = inside.setpoint_tip + offset
    _measured_tip_at(inside, tip, 0.002)
    assert inside.state == State.FAULT and words in inside.text, inside.text
    inside.resume()
    _measured_tip_at(inside, tip, 0.004)  # still beyond: no new fault, a jog back is taken
    assert inside.state == State.IDLE


def test_the_needle_off_the_rcm_beyond_its_limit_is_a_fault():
    inside = _inside(sensor_jump_m=0.0, max_tip_error_m=0.0)
    a = inside.setpoint_a.copy()
    a[0] += 100e-6  # L1 alone: the needle pivots about another point than the RCM
    inside.measure(a, 0.002)
    error = inside.rcm_error()
    assert error > 50e-6
    inside.step(0.002)
    assert inside.state == State.FAULT and \
        f'the needle line is {error * 1e6:.1f} um off the RCM' in inside.text, inside.text


def test_the_trocar_force_beyond_its_limit_is_a_fault(inside):
    inside.measure_force(7.4e-3)
    inside.step(0.002)
    assert inside.state == State.TRACKING
    inside.measure_force(7.6e-3)
    inside.step(0.004)
    assert inside.state == State.FAULT and 'pushes the trocar with 7.60 mN' in inside.text
    with pytest.raises(InvalidInput):
        inside.measure_force(math.nan)


@pytest.mark.parametrize('field', ['max_rcm_error_m', 'max_tip_error_m', 'max_trocar_force_n',
                                   'freeze_motion_m', 'sensor_jump_m'])
@pytest.mark.parametrize('value', [-1e-6, math.nan, math.inf])
def test_bad_fault_limits_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        ControllerConfig(**{field: value})
