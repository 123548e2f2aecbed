"""Imperfect sensors and a long run, on the simulator core (no ROS)."""

import numpy as np
import pytest
from control_harness import CONTROL_PERIOD_S, run

from eyerobot_control.control import RCM, State
from eyerobot_sim.simulator import SensorModel

UM = 1e-6
BIAS_M = 3e-6
NOISE_M = 1e-6


def test_noisy_biased_sensors_with_the_calibration_corrected():
    # 1 um sigma on every linear actuator and 3 um bias; the controller's calibration
    # offset takes the bias off, a 50 ms low-pass the noise (for the reach check only).
    sensor = SensorModel(noise_std=(NOISE_M,) * 5 + (0.0,), bias=(BIAS_M,) * 5 + (0.0,),
                         seed=3)
    result = run(RCM, sensor=sensor, config_overrides={
        'measurement_offset': (-BIAS_M,) * 5 + (0.0,), 'measurement_filter_s': 0.05,
        'reach_tolerance_m': 2 * UM})
    path = result['path']
    assert result['final_state'] == State.DONE
    assert result['reached'] == list(range(path.count))
    errors = np.array(result['tip_error_at_reach'])
    rms = float(np.sqrt(np.mean(errors ** 2)))
    print(f'noisy sensors: tip error at reach RMS {rms / UM:.3f} um, max '
          f'{errors.max() / UM:.3f} um, RCM error max {max(result["rcm_error"]) / UM:.4f} um')
    assert rms < 5 * UM
    assert max(result['rcm_error']) < 1 * UM


def test_an_uncorrected_bias_is_seen_as_a_tip_error():
    # The same bias without the calibration: the reach check cannot be met within 1 um,
    # and the controller keeps waiting on sample 0 instead of pretending.
    sensor = SensorModel(bias=(BIAS_M,) * 5 + (0.0,))
    result = run(RCM, sensor=sensor, max_periods=round(15.0 / CONTROL_PERIOD_S))  # 15 s
    assert result['final_state'] != State.DONE and result['reached'] == []


@pytest.mark.slow
@pytest.mark.parametrize('laps', [20])
def test_twenty_laps_without_drift_and_with_bounded_memory(laps):
    # The heart at half the default size (0.75 mm per unit, 5.5 mm round), the actuators
    # at their full speed and one physics step per control period (500 Hz: the ideal
    # simulator's actuators follow each set-point within it) keep the run short: drift
    # and memory depend on none of them.
    result = run(RCM, step_m=3e-4, loops=laps, memory_marks=True, scale_m=0.75e-3,
                 config_overrides={'actuator_speed_share': 1.0},
                 physics_rate_hz=1 / CONTROL_PERIOD_S)
    path = result['path']
    assert result['final_state'] == State.DONE
    assert result['reached'] == list(range(path.count))
    per_lap = (path.count - 1) // laps
    errors = np.array(result['tip_error_at_reach'])
    # Lap k reaches samples k * per_lap + 1 .. (k + 1) * per_lap (sample 0 is reached
    # from the entry, not along the lap); the same places, lap after lap.
    first, last = errors[1:per_lap + 1], errors[-per_lap:]
    assert np.max(np.abs(last - first)) < 1e-9  # the last lap as the first, to 1 nm
    marks = result['memory']  # resident bytes after each lap
    growth = marks[-1] - marks[1]
    print(f'{laps} laps: memory {marks[1] / 1e6:.2f} MB after lap 2, {marks[-1] / 1e6:.2f} MB '
          f'after lap {laps}; tip error at reach, first lap max {first.max() / UM:.2e} um, last '
          f'lap max {last.max() / UM:.2e} um')
    assert growth < 20e6
