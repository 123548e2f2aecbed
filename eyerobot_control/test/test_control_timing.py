"""The controller core's periods in realtime: a late period moves only as far as the
actuators follow in the time that passed, missed periods are counted, and a loop late
at random still traces without error. Lockstep keeps its fixed period."""

import numpy as np
import pytest

from eyerobot_control.control import (
    CATCH_UP_PERIODS,
    LOCKSTEP,
    REALTIME,
    Controller,
    ControllerConfig,
    Event,
    Source,
    State,
    parse_late_summary,
)
from eyerobot_control.deltas import DeltaMaker
from eyerobot_kinematics import (
    actuators_to_joints,
    default_model,
    default_scene,
    joints_to_actuators,
    rcm_error,
    rcm_inverse,
)
from eyerobot_planner.placement import plan_path
from eyerobot_planner.shapes import built_in
from eyerobot_sim.simulator import REALISTIC, EyeRobotSim

SCENE = default_scene()
PERIOD_S = 0.002  # the demo's control period
UM = 1e-6
TIP_MPS = 0.2e-3


def _moving(timing: str) -> Controller:
    """Holding the needle through the RCM at the shape centre, with a manual move of
    200 um along base y under way (the robot followed exactly so far). The tip speed limit
    is 0.2 mm/s, 0.4 um a period: below what the actuators allow there (0.75 um a period at
    0.6 of their top speed), so that it is the limit that binds."""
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
    # Followable in time dt: the tip at most max_tip_speed_mps * dt (0.2 mm/s x 2 ms = 0.4
    # um a period), each actuator at most actuator_speed_share (0.6) of its top speed * dt.
    follow = default_model().actuator_max_speed * controller.config.actuator_speed_share
    t, moved = 0.0, {}
    for gap_periods in (1.0, 1.5, 3.0, 10.0, 0.5):
        t += gap_periods * PERIOD_S
        moved[gap_periods] = tip, actuators = _period(controller, t)
        dt = min(gap_periods, CATCH_UP_PERIODS) * PERIOD_S
        assert tip <= TIP_MPS * dt * (1 + 1e-9)
        assert np.all(actuators <= follow * dt * (1 + 1e-9))
    # Far from the goal the tip speed limit binds: 0.4 um in a period on time, and in one
    # 1.5, 3 or 10 periods late (one period's worth at most: the step is followed during
    # the next period), 0.2 um in half a period.
    for gap_periods, um in ((1.0, 0.4), (1.5, 0.4), (3.0, 0.4), (10.0, 0.4), (0.5, 0.2)):
        assert moved[gap_periods][0] == pytest.approx(um * UM, rel=1e-6), gap_periods
    # A gap of n periods misses n - 1: 3 periods 2, 10 periods 9; 1.5 is no miss.
    assert (controller.missed_periods, controller.longest_gap_s) == (11, pytest.approx(0.020))


def test_in_lockstep_every_period_lasts_the_control_period():
    controller = _moving(LOCKSTEP)
    t = 0.0
    for gap_periods in (1.0, 3.0, 10.0, 0.5):
        t += gap_periods * PERIOD_S
        assert _period(controller, t)[0] == pytest.approx(0.4 * UM, rel=1e-6)
    assert (controller.missed_periods, controller.period_s) == (0, PERIOD_S)
    assert controller.late_text == ''


def test_a_second_period_on_the_same_or_an_older_state_moves_nothing():
    controller = _moving(REALTIME)
    assert _period(controller, PERIOD_S)[0] > 0
    assert _period(controller, PERIOD_S)[0] == 0.0  # the same state again (a wake)
    assert _period(controller, PERIOD_S / 2)[0] == 0.0  # an older one, queued
    assert controller.missed_periods == 0


def test_missed_periods_are_counted_and_said_in_the_text():
    controller = _moving(REALTIME)
    t = 0.0
    for gap_periods in (1, 3, 1.4, 5, 1):  # misses 0, 2, 0, 4, 0
        t += gap_periods * PERIOD_S
        _period(controller, t)
    assert controller.missed_periods == 6
    assert controller.longest_gap_s == pytest.approx(5 * PERIOD_S)
    assert controller.late_text == '6 periods missed, longest gap 10.0 ms'
    assert parse_late_summary(f'sample 4 reached ({controller.late_text})') == \
        (6, pytest.approx(0.010))
    assert parse_late_summary('sample 4 reached') is None


def test_a_loop_late_at_random_traces_without_error_on_the_realistic_simulator():
    """A small square on the realistic physics, the needle in the trocar from the start,
    each period late by a random gap of 1 to 10 periods of wall time (the world goes on
    meanwhile: the simulator steps the gap), as a loaded machine's loop is: every sample
    reached in order, the true needle line within 1 um of the RCM throughout and the
    true tip within 1.5 um of each sample when it is reached (the reach tolerance, 1 um,
    is on the measured tip)."""
    rng = np.random.default_rng(7)
    path = plan_path(built_in('square'), SCENE, step_m=1e-4, scale_m=0.15e-3)
    config = ControllerConfig(control_period_s=PERIOD_S, timing=REALTIME)
    controller, deltas = Controller(config, SCENE), DeltaMaker()
    reached, rcm_max, tip_at_reach = [], 0.0, []
    start = joints_to_actuators(rcm_inverse(path.points[0], SCENE.rcm_point))
    # realistic: stick-slip piezos, the needle bending in the trocar, 2 ms sensor latency
    with EyeRobotSim(fidelity=REALISTIC, initial_actuators=start) as sim:
        t = 0.0
        controller.measure(sim.measured_positions(), t)
        controller.start_path(path.count)
        gaps_ms = np.array([2, 2, 2, 2, 2, 3, 4, 6, 20])  # whole physics periods (1 ms)
        while controller.state != State.DONE and t < 30.0:
            controller.measure(sim.measured_positions(), t)
            out = controller.step(t)
            for event, _, index, _ in out.events:
                if event == Event.REACHED:
                    reached.append(index)
                    tip_at_reach.append(np.linalg.norm(sim.tip_pose()[:3, 3] -
                                                       path.points[index]))
            if out.request is not None:
                k = out.request
                controller.accept_delta(deltas.sample(k, path.points[k],
                                                      controller.measured_tip), k,
                                        Source.PLANNER)
            if out.actuators is not None:
                sim.set_targets(out.actuators)
            gap_ms = int(rng.choice(gaps_ms))
            sim.step(gap_ms)
            t += gap_ms * 1e-3
            q = actuators_to_joints(sim.actuator_positions())
            rcm_max = max(rcm_max, float(rcm_error(q, SCENE.rcm_point)))
    print(f'{len(reached)} samples in {t:.2f} s, {controller.missed_periods} periods missed, '
          f'RCM max {rcm_max / UM:.4f} um, tip at reach max {max(tip_at_reach) / UM:.4f} um')
    assert controller.state == State.DONE, controller.text
    assert reached == list(range(path.count))
    assert controller.missed_periods > 0.1 * len(reached)  # it was late, and said so
    assert rcm_max < 1 * UM
    assert max(tip_at_reach) < 1.5 * UM
