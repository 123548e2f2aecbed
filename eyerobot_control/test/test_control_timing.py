"""The controller core's periods in realtime: a late period moves only as far as the
actuators follow in the time that passed, missed periods are counted, and a loop late
at random still traces without error. Lockstep keeps its fixed period."""

import numpy as np
import pytest

from eyerobot_bringup.experiment import Experiment
from eyerobot_control.control import (
    CATCH_UP_PERIODS,
    LATE_SET_POINTS,
    LOCKSTEP,
    MAX_LEAD_PERIODS,
    REALTIME,
    Controller,
    ControllerConfig,
    Event,
    Source,
    State,
)
from eyerobot_control.controller_node import status_message
from eyerobot_kinematics import (
    default_model,
    default_scene,
    joints_to_actuators,
    rcm_inverse,
)
from eyerobot_sim.simulator import REALISTIC

SCENE = default_scene()
PERIOD_S = 0.002  # the demo's control period
UM = 1e-6
TIP_MPS = 0.15e-3


def _moving(timing: str) -> Controller:
    """Holding the needle through the RCM at the shape centre, with a manual move of
    200 um along base y under way (the robot followed exactly so far). The tip speed limit
    is 0.15 mm/s, 0.3 um a period: below what the actuators allow there (0.75 um a period
    at 0.6 of their top speed; in realtime half that, 0.375 um: LATE_SET_POINTS), so that
    it is the limit that binds."""
    config = ControllerConfig(control_period_s=PERIOD_S, timing=timing, max_tip_speed_mps=TIP_MPS)
    controller = Controller(config, SCENE)
    controller.measure(joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point)),
                       0.0)
    assert controller.inside_eye
    assert controller.accept_delta([0.0, 200e-6, 0.0], 1, Source.MANUAL) is None
    controller.step(0.0)
    return controller


def _period(controller: Controller, t: float) -> tuple[float, np.ndarray]:
    """One period at time t, the robot where it was sent: (how far the tip set-point
    moved [m], how far each actuator's set-point moved [m, rad])."""
    tip, a = controller.setpoint_tip.copy(), controller.setpoint_a.copy()
    controller.measure(controller.setpoint_a, t)
    controller.step(t)
    return float(np.linalg.norm(controller.setpoint_tip - tip)), \
        np.abs(controller.setpoint_a - a)


def test_a_late_period_moves_as_far_as_the_actuators_follow_in_the_time_that_passed():
    controller = _moving(REALTIME)
    # Followable in time dt: the tip at most max_tip_speed_mps * dt (0.15 mm/s x 2 ms = 0.3
    # um a period), each actuator at most actuator_speed_share (0.6) of its top speed * dt,
    # halved in realtime (LATE_SET_POINTS).
    follow = default_model().actuator_max_speed * controller.config.actuator_speed_share / \
        LATE_SET_POINTS
    t, moved = 0.0, {}
    for gap_periods in (1.0, 1.5, 3.0, 10.0, 0.5):
        t += gap_periods * PERIOD_S
        moved[gap_periods] = tip, actuators = _period(controller, t)
        dt = min(gap_periods, CATCH_UP_PERIODS) * PERIOD_S
        assert tip <= TIP_MPS * dt * (1 + 1e-9)
        assert np.all(actuators <= follow * dt * (1 + 1e-9))
    # Far from the goal the tip speed limit binds: 0.3 um in a period on time, and in one
    # 1.5, 3 or 10 periods late (one period's worth at most: the step is followed during
    # the next period), 0.15 um in half a period.
    for gap_periods, um in ((1.0, 0.3), (1.5, 0.3), (3.0, 0.3), (10.0, 0.3), (0.5, 0.15)):
        assert moved[gap_periods][0] == pytest.approx(um * UM, rel=1e-6), gap_periods
    # A gap of n periods misses n - 1: 3 periods 2, 10 periods 9; 1.5 is no miss.
    assert (controller.missed_periods, controller.longest_gap_s) == (11, pytest.approx(0.020))


def test_in_lockstep_every_period_lasts_the_control_period():
    controller = _moving(LOCKSTEP)
    t = 0.0
    for gap_periods in (1.0, 3.0, 10.0, 0.5):
        t += gap_periods * PERIOD_S
        assert _period(controller, t)[0] == pytest.approx(0.3 * UM, rel=1e-6)
    assert (controller.missed_periods, controller.period_s) == (0, PERIOD_S)
    assert controller.late_text == ''


def test_a_second_period_on_the_same_or_an_older_state_moves_nothing():
    controller = _moving(REALTIME)
    assert _period(controller, PERIOD_S)[0] > 0
    assert _period(controller, PERIOD_S)[0] == 0.0  # the same state again (a wake)
    assert _period(controller, PERIOD_S / 2)[0] == 0.0  # an older one, queued
    assert controller.missed_periods == 0


def test_missed_periods_are_counted_and_sent_in_the_status_fields():
    controller = _moving(REALTIME)
    status = status_message(controller, realtime=True)  # none missed yet
    assert (status.missed_periods, status.longest_gap) == (0, 0.0)
    t = 0.0
    for gap_periods in (1, 3, 1.4, 5, 1):  # misses 0, 2, 0, 4, 0
        t += gap_periods * PERIOD_S
        _period(controller, t)
    assert controller.missed_periods == 6
    assert controller.longest_gap_s == pytest.approx(5 * PERIOD_S)
    # The fields carry them (the demo's summary reads those); the text says them in words.
    status = status_message(controller, realtime=True)
    assert (status.missed_periods, status.longest_gap) == (6, pytest.approx(0.010))
    assert controller.late_text == '6 periods missed, longest gap 10.0 ms'
    assert status.text.endswith(f'({controller.late_text})')


# A small square, traced in realtime on the realistic physics from its first sample.
REALTIME_SQUARE = {'planner.shape': 'square', 'planner.step_m': 1e-4,
                   'planner.scale_m': 0.15e-3, 'timing': REALTIME, 'control_period_s': PERIOD_S}


def test_a_loop_late_at_random_traces_without_error_on_the_realistic_simulator():
    """A small square on the realistic physics, the needle in the trocar from the start,
    each period late by a random gap of 1 to 10 periods of wall time (the world goes on
    meanwhile: the simulator steps the gap), as a loaded machine's loop is: every sample
    reached in order, the true needle line within 1 um of the RCM throughout and the
    true tip within 1.5 um of each sample when it is reached (the reach tolerance, 1 um,
    is on the measured tip)."""
    rng = np.random.default_rng(7)
    # realistic: stick-slip piezos, the needle bending in the trocar, 2 ms sensor latency
    experiment = Experiment(fidelity=REALISTIC, task='path', params=REALTIME_SQUARE)
    path, reached, rcm_max, tip_at_reach = experiment.path, [], 0.0, []
    with experiment:
        experiment.reset()
        controller = experiment.controller
        gaps_ms = np.array([2, 2, 2, 2, 2, 3, 4, 6, 20])  # whole physics periods (1 ms)
        while controller.state != State.DONE and experiment.t_s < 30.0:
            out = experiment.period(physics_steps=int(rng.choice(gaps_ms)))
            for event, _, index, _ in out.events:
                if event == Event.REACHED:
                    reached.append(index)
                    # (the tip after the period, as the loop measured it before: the
                    # period's physics steps come after its reach)
                    tip_at_reach.append(np.linalg.norm(experiment.tip() - path.points[index]))
            rcm_max = max(rcm_max, experiment.rcm_error_m())
    print(f'{len(reached)} samples in {experiment.t_s:.2f} s, {controller.missed_periods} '
          f'periods missed, RCM max {rcm_max / UM:.4f} um, tip at reach max '
          f'{max(tip_at_reach) / UM:.4f} um')
    assert controller.state == State.DONE, controller.text
    assert reached == list(range(path.count))
    assert controller.missed_periods > 0.1 * len(reached)  # it was late, and said so
    assert rcm_max < 1 * UM
    assert max(tip_at_reach) < 1.5 * UM


class LateLink:
    """A transport between the controller and the simulator in ticks of one period: a
    set-point arrives one tick after it is sent (on time: the simulator steps one period
    on the set-point before) or, at random `late_share` of them, two; then it comes
    together with the next one, which wins (the simulator takes the newest)."""

    def __init__(self, late_share: float, seed: int):
        self.rng, self.late_share = np.random.default_rng(seed), late_share
        self.tick, self.pending = 0, []  # (the tick it arrives at, set-point)

    def __call__(self, setpoint):
        self.tick += 1
        if setpoint is not None:
            self.pending.append((self.tick + (2 if self.rng.random() < self.late_share
                                              else 1), setpoint))
        arrived = [a for k, a in self.pending if k <= self.tick]
        self.pending = [(k, a) for k, a in self.pending if k > self.tick]
        return arrived[-1] if arrived else None


def _trace_with_late_set_points(late_share: float, seed: int = 11):
    """The small square of the test above on the realistic physics, in ticks of one period
    as the realtime simulator steps, with each set-point taking one tick to arrive or, at
    random `late_share` of them, two (LateLink), so that the actuators are asked for two
    periods' motion in one, beyond the speed at which they follow exactly. Returns the
    controller, the samples reached and the true RCM error's max [m]."""
    experiment = Experiment(fidelity=REALISTIC, task='path', params=REALTIME_SQUARE,
                            link=LateLink(late_share, seed))
    reached, rcm_max = [], 0.0
    with experiment:
        experiment.reset()
        controller = experiment.controller
        while controller.state != State.DONE and experiment.t_s < 30.0:
            out = experiment.period()
            reached += [index for event, _, index, _ in out.events if event == Event.REACHED]
            rcm_max = max(rcm_max, experiment.rcm_error_m())
    return controller, reached, rcm_max


def test_set_points_that_arrive_late_never_lead_the_robot_into_an_rcm_error():
    """A transport late by a period now and then (a loaded machine: the set-point latency's
    p99 was 2.8 ms at 2 ms periods): the late set-point and the next arrive together, the
    simulator takes the newest, and the actuators get two periods' motion in one. In
    realtime the set-points move the actuators at half the share (LATE_SET_POINTS), so
    that this is still what they follow exactly. Every sample reached, the true needle line
    within 1 um of the RCM, with none late, one in 50 late (the first try at the full
    share: 7.7 um) and three in ten."""
    for late_share in (0.0, 0.02, 0.3):
        controller, reached, rcm_max = _trace_with_late_set_points(late_share)
        print(f'late {late_share:.0%}: RCM max {rcm_max / UM:.3f} um, {controller.text}')
        assert controller.state == State.DONE, controller.text
        assert reached == list(range(len(reached))) and len(reached) > 10
        assert rcm_max < 1 * UM, late_share


def test_in_realtime_the_set_point_never_leads_a_robot_that_stops_by_more_than_the_bound():
    """The robot stops following (its state keeps coming, where it was): the set-points go
    on only until they lead it by MAX_LEAD_PERIODS periods' motion (per actuator, at the
    realtime speed), then wait; when it has caught up they go on. In lockstep nothing
    bounds the lead (the simulator always answers)."""
    controller = _moving(REALTIME)
    step = default_model().actuator_max_speed * controller.config.actuator_speed_share / \
        LATE_SET_POINTS * PERIOD_S
    frozen = controller.setpoint_a.copy()
    t, leads = 0.0, []
    for _ in range(10):
        t += PERIOD_S
        controller.measure(frozen, t)
        controller.step(t)
        leads.append(float(np.max(np.abs(controller.setpoint_a - frozen) / step)))
    assert max(leads) <= MAX_LEAD_PERIODS + 1e-9
    assert leads[-1] > MAX_LEAD_PERIODS - 1  # it went on until close to the bound
    assert leads[-1] == leads[-2] == leads[-3]  # and then waited
    assert controller.waited_periods > 0
    assert 'periods waited for the robot' in controller.late_text
    # caught up: the next period moves again (the tip speed limit's 0.3 um)
    moved, _ = _period(controller, t + PERIOD_S)
    assert moved == pytest.approx(0.3 * UM, rel=1e-6)

    locked = _moving(LOCKSTEP)
    frozen, t = locked.setpoint_a.copy(), 0.0
    for _ in range(10):
        t += PERIOD_S
        locked.measure(frozen, t)
        locked.step(t)
    full_step = step * LATE_SET_POINTS
    assert float(np.max(np.abs(locked.setpoint_a - frozen) / full_step)) > MAX_LEAD_PERIODS
