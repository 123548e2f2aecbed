"""The stick-slip actuator model against cases worked out by hand (docs/physics.md).

The default model (physics.yaml): 1 um steps +-5 %, backward 5 % shorter, at most
18 kHz, fine mode within 2 um of the target, blocking force 2.5 N, holding force
2.0 N, slip at 1 mm/s; the actuators' speed limit is 5 mm/s (robot.yaml).
"""

from dataclasses import replace

import numpy as np
import pytest

from eyerobot_sim.physics_model import default_physics
from eyerobot_sim.piezo import StickSlipActuators

PIEZO = default_physics().piezo
UM = 1e-6
MAX_SPEED = 5e-3  # [m/s], robot.yaml's L1..L5


def actuators(n=1, start=0.0, seed=0):
    return StickSlipActuators(PIEZO, np.full(n, MAX_SPEED), np.full(n, start), seed=seed)


def single_steps(drive, target, loads=None, count=2000):
    """Displacements of `count` periods of one step each (dt = 1 / step rate)."""
    dt = 1.0 / PIEZO.max_step_rate_hz
    moves = []
    for _ in range(count):
        before = drive.positions.copy()
        drive.step(np.atleast_1d(target), dt, loads)
        moves.append(drive.positions - before)
    return np.array(moves)


def test_it_moves_in_whole_steps_with_the_stated_spread():
    drive = actuators()
    moves = single_steps(drive, 0.01)[:, 0]  # far away: coarse steps all the way
    # dt = 1/18 kHz: one step per period (the speed limit allows 5 mm/s / 18 kHz / 1 um
    # = 0.28 steps a period on average, so some periods make none).
    steps = moves[moves != 0]
    assert len(steps) > 400
    assert steps.min() >= PIEZO.step_m * (1 - PIEZO.step_spread) - 1e-15
    assert steps.max() <= PIEZO.step_m * (1 + PIEZO.step_spread) + 1e-15
    # uniform on [0.95, 1.05] um: mean 1 um, sigma 0.05 / sqrt(3) = 0.0289 um
    assert steps.mean() == pytest.approx(PIEZO.step_m, rel=0.01)
    assert steps.std() == pytest.approx(PIEZO.step_m * PIEZO.step_spread / np.sqrt(3), rel=0.1)


def test_the_speed_limit_holds_in_coarse_mode():
    drive = actuators()
    dt = 1e-3
    for _ in range(100):
        drive.step(np.array([0.01]), dt)
    # The step clock issues 5 mm/s / 1 um = 5 steps a millisecond: 500 steps of 1 um on
    # average (sigma of the sum 0.029 um * sqrt(500) = 0.65 um) in 100 ms, 0.5 mm.
    assert drive.positions[0] == pytest.approx(MAX_SPEED * 0.1, abs=5 * UM)


@pytest.mark.parametrize('speed, lags', [(3e-3, False), (5e-3, True)])
def test_a_ramp_is_tracked_exactly_up_to_three_fifths_of_the_max_speed(speed, lags):
    # Physics at 1 kHz, a new target every 2 ms (the demo's control period). At 3 mm/s the
    # target moves 6 um a period: five coarse steps in the first millisecond (the step
    # clock's 5 a ms) leave 1 um, which the fine mode takes in the second. At 5 mm/s
    # (10 um) two milliseconds of steps end within the fine range (2 um) but not on the
    # target: the fine mode takes over only in the next physics step, so the drive lags.
    drive = actuators()
    lag = []
    for k in range(1, 100):
        for _ in range(2):
            drive.step(np.array([speed * 0.002 * k]), 1e-3)
        lag.append(speed * 0.002 * k - drive.positions[0])
    assert max(np.abs(lag)) > 1 * UM if lags else max(np.abs(lag)) <= PIEZO.fine_resolution_m
    if lags:
        assert max(np.abs(lag)) <= PIEZO.fine_range_m + PIEZO.step_m


def test_backward_steps_are_shorter_by_the_asymmetry():
    forward = single_steps(actuators(), 0.01)[:, 0]
    backward = single_steps(actuators(), -0.01)[:, 0]
    ratio = -backward[backward != 0].mean() / forward[forward != 0].mean()
    assert ratio == pytest.approx(1 - PIEZO.asymmetry, abs=0.005)


def test_an_opposing_load_shrinks_the_steps_by_one_minus_load_over_blocking_force():
    load = np.array([-0.5 * PIEZO.blocking_force_n])  # pushing back on a forward move
    free = single_steps(actuators(), 0.01)[:, 0]
    loaded = single_steps(actuators(), 0.01, loads=load)[:, 0]
    # (1 - 1.25 N / 2.5 N) = 0.5
    assert loaded[loaded != 0].mean() / free[free != 0].mean() == pytest.approx(0.5, rel=0.01)


def test_a_load_above_the_holding_force_slips_the_slider_whatever_the_target():
    drive = actuators(start=1e-3)
    load = np.array([-1.2 * PIEZO.holding_force_n])
    dt = 1e-3
    report = None
    for _ in range(10):
        report = drive.step(np.array([1e-3]), dt, load)  # holding still is asked
    assert report.slipped[0]
    # 10 ms at 1 mm/s backwards, in the load's direction
    assert drive.positions[0] == pytest.approx(1e-3 - 10 * dt * PIEZO.slip_speed_mps, rel=1e-9)


def test_a_load_at_the_blocking_force_stalls_a_move_against_it():
    drive = actuators()
    report = drive.step(np.array([0.01]), 1e-3, np.array([-PIEZO.blocking_force_n]))
    # holding force 2.0 N < 2.5 N: it slips backwards; below the holding force it stalls
    assert report.slipped[0]
    blocked = StickSlipActuators(replace(PIEZO, holding_force_n=PIEZO.blocking_force_n),
                                 np.full(1, MAX_SPEED), np.zeros(1))
    report = blocked.step(np.array([0.01]), 1e-3, np.array([-PIEZO.blocking_force_n]))
    assert report.stalled[0] and blocked.positions[0] == 0.0


def test_near_the_target_the_fine_mode_settles_on_it_to_the_resolution():
    drive = actuators()
    target = np.array([10.2345678 * UM])
    for _ in range(20):
        report = drive.step(target, 1e-3)
    # the last coarse steps hand over within 2 um; the scan mode then reaches the
    # target, read to 1 nm: 10.235 um
    assert drive.positions[0] == pytest.approx(10.235 * UM, abs=1e-15)
    assert report.fine[0] and not report.stalled[0]


def test_a_seeded_drive_is_repeatable_and_seeds_differ():
    targets = np.array([1e-4, -1e-4, 2e-4, 0.0, 3e-5])

    def run(seed, periods):
        drive = actuators(n=5, seed=seed)
        for _ in range(periods):
            drive.step(targets, 1e-3)
        return drive.positions.copy()
    # mid-way (the targets, up to 200 um away, take up to 40 ms at 5 mm/s)
    np.testing.assert_array_equal(run(3, 10), run(3, 10))
    assert not np.array_equal(run(3, 10), run(4, 10))
    # ... and, given time, every seed arrives on the targets (fine mode, 1 nm grid)
    np.testing.assert_allclose(run(4, 60), targets, rtol=0, atol=1e-15)


def test_bad_input_is_refused():
    drive = actuators(n=5)
    with pytest.raises(ValueError, match='targets'):
        drive.step(np.zeros(4), 1e-3)
    with pytest.raises(ValueError, match='dt'):
        drive.step(np.zeros(5), 0.0)
    with pytest.raises(ValueError, match='loads'):
        drive.step(np.zeros(5), 1e-3, np.array([np.nan] * 5))
