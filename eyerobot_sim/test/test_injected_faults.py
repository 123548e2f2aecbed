"""The faults injected in the realistic simulator: how they are written, what each does."""

import numpy as np
import pytest

from eyerobot_sim.faults import (
    SENSOR_JUMP,
    STALL,
    TROCAR_SHIFT,
    Fault,
    parse_fault,
    parse_faults,
)
from eyerobot_sim.simulator import REALISTIC, EyeRobotSim

UM = 1e-6


def test_faults_are_read_in_order_of_time_and_written_back_as_read():
    faults = parse_faults(' sensor_jump L4 at 1.5 by 2e-4 ;stall L2 at 0.5;; '
                          'trocar_shift at 1 by 0 1e-4 0 over 0.5')
    assert faults == (Fault(STALL, 1, 0.5), Fault(TROCAR_SHIFT, None, 1.0, (0.0, 1e-4, 0.0), 0.5),
                      Fault(SENSOR_JUMP, 3, 1.5, (2e-4,)))
    assert [str(f) for f in faults] == ['stall L2 at 0.5', 'trocar_shift at 1 by 0 0.0001 0 '
                                        'over 0.5', 'sensor_jump L4 at 1.5 by 0.0002']
    assert parse_faults('') == () and parse_faults(' ; ') == ()
    assert parse_fault('trocar_shift at 0 by 0 0 1e-4').over_s == 0.2  # the default time


@pytest.mark.parametrize('line, words', [
    ('stall', 'not understood'),
    ('melt L1 at 1', "unknown kind 'melt'"),
    ('stall at 1', 'needs an actuator'),
    ('stall L7 at 1', 'needs an actuator'),
    ('stall R6 at 1', 'piezo drives L1..L5'),
    ('slip R6 at 1', 'piezo drives L1..L5'),
    ('stall L1 at -1', 'the time must be >= 0'),
    ('stall L1 at nan', 'not understood'),
    ('stall L1 at 1e999', 'finite'),
    ('sensor_jump L1 at 1', "needs 'by METRES'"),
    ('sensor_jump L1 at 1 by 1 2', "needs 'by METRES'"),
    ('stall L1 at 1 by 2', "takes no 'by'"),
    ('stall L1 at 1 over 2', "only trocar_shift and eye_move take 'over'"),
    ('eye_move L1 at 1 by 1 2 3', 'takes no actuator'),
    ('trocar_shift at 1 by 1 2', "'by DX DY DZ'"),
    ('trocar_shift L1 at 1 by 1 2 3', 'takes no actuator'),
])
def test_a_fault_not_understood_is_refused_with_the_line_and_what_is_allowed(line, words):
    with pytest.raises(ValueError, match=words) as error:
        parse_faults(f'stall L1 at 0; {line}')
    assert repr(line) in str(error.value) or line in str(error.value)


@pytest.mark.parametrize('fidelity', ['ideal', 'dynamic'])
def test_faults_are_injected_in_the_realistic_simulator_only(fidelity):
    with pytest.raises(ValueError, match="fidelity 'realistic' only"):
        EyeRobotSim(fidelity=fidelity, faults=parse_faults('stall L1 at 0'))


def _moving(text: str, periods: int = 100, by=20 * UM):
    """A realistic simulator with `text`'s faults, every linear actuator sent `by` further
    at the start: the true and the measured actuators after each 1 ms step."""
    with EyeRobotSim(fidelity=REALISTIC, faults=parse_faults(text)) as sim:
        start = sim.actuator_positions()
        sim.set_targets(start + np.array([by] * 5 + [0.0]))
        true, measured = [], []
        for _ in range(periods):
            sim.step()
            true.append(sim.actuator_positions() - start)
            measured.append(sim.measured_positions() - start)
        loads = sim.loads
        return np.array(true), np.array(measured), loads, sim.active_faults


def test_a_blocked_drive_stands_from_its_time_while_the_others_move():
    true, _, _, active = _moving('stall L2 at 0.003')
    assert [str(f) for f in active] == ['stall L2 at 0.003']
    # 1 um steps at 5 mm/s: 5 per 1 ms step. The 3rd step (t = 0.002 -> 0.003) is the
    # last before the fault: L2 stands after 3 steps' motion, 15 um of its 20.
    np.testing.assert_allclose(true[2:, 1], true[2, 1], atol=1e-12)
    assert 12 * UM < true[2, 1] < 17 * UM
    np.testing.assert_allclose(true[-1, [0, 2, 3, 4]], 20 * UM, atol=0.01 * UM)


def test_a_released_slider_slips_at_the_slip_speed_in_the_direction_of_its_load():
    # L2 carries the weight of its PCJM's links (a load of -0.4 N in the simulator).
    true, _, loads, _ = _moving('slip L2 at 0.02', periods=60)
    assert loads[1] < -0.1
    np.testing.assert_allclose(true[19, 1], 20 * UM, atol=0.01 * UM)  # there before the fault
    # Then 1 mm/s (physics.yaml's slip speed) downwards: 1 um a step, 40 um in 40 steps.
    np.testing.assert_allclose(true[59, 1] - true[19, 1], -40 * UM, atol=0.01 * UM)


def test_a_frozen_sensor_reads_what_it_read_at_its_time_while_the_actuator_moves():
    true, measured, _, _ = _moving('sensor_freeze L3 at 0.002', by=200 * UM)
    # The reading of the state at 0.002 s (2 ms latency: the true state of t = 0), kept.
    np.testing.assert_array_equal(measured[1:, 2], measured[1, 2])
    assert abs(measured[1, 2]) < 0.02 * UM and true[-1, 2] > 190 * UM
    assert measured[-1, 0] > 190 * UM  # the other sensors still read


def test_a_jumped_sensor_reads_its_offset_on_top_from_its_time():
    true, measured, _, _ = _moving('sensor_jump L4 at 0.05 by 2e-4')
    latency = 2  # steps (physics.yaml: 2 ms at 1 kHz)
    reading_error = measured[latency:, 3] - true[:-latency, 3]
    np.testing.assert_allclose(reading_error[:47], 0.0, atol=0.02 * UM)  # noise 3 nm
    np.testing.assert_allclose(reading_error[48:], 200 * UM, atol=0.02 * UM)


def test_the_trocar_moves_evenly_over_its_time():
    shift = np.array([0.0, 1e-4, 0.0])
    with EyeRobotSim(fidelity=REALISTIC, faults=parse_faults(
            'trocar_shift at 0.01 by 0 1e-4 0 over 0.1')) as sim:
        start = sim.trocar_point
        sim.advance(0.01)
        np.testing.assert_array_equal(sim.trocar_point, start)
        sim.advance(0.05)
        # Where it is for each step is set at the step's start: the last at 0.059 s, 0.49
        # of its time.
        np.testing.assert_allclose(sim.trocar_point - start, shift * 0.49, atol=1e-12)
        sim.advance(0.1)
        np.testing.assert_allclose(sim.trocar_point - start, shift, atol=1e-12)
        sim.reset()
        np.testing.assert_array_equal(sim.trocar_point, start)  # the faults start again
        assert sim.active_faults == []


def test_the_eye_moved_onto_the_tip_presses_the_retina_with_its_stiffness():
    from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse

    scene = default_scene()
    axis = scene.trocar_axis
    # The tip on the trocar's axis 1.05 mm before the retina's pole; the eye moves 1.1 mm
    # towards it at once: the tip's centre 0.05 mm into the wall, its surface (the needle's
    # radius, 0.2 mm) 0.25 mm: 8 N/m * 0.25 mm = 2 mN, pushing back along the axis.
    tip = scene.eye_centre + (scene.inner_radius - 1.05e-3) * axis
    start = joints_to_actuators(rcm_inverse(tip, scene.rcm_point))
    move = ' '.join(str(-1.1e-3 * v) for v in axis)
    with EyeRobotSim(fidelity=REALISTIC, initial_actuators=start,
                     faults=parse_faults(f'eye_move at 0.005 by {move} over 0')) as sim:
        sim.advance(0.005)
        np.testing.assert_array_equal(sim.retina_force(), 0.0)
        sim.step()
        np.testing.assert_allclose(sim.eye_shift, -1.1e-3 * axis, atol=1e-15)
        np.testing.assert_allclose(sim.trocar_point, scene.rcm_point - 1.1e-3 * axis,
                                   atol=1e-15)  # the trocar moves with the eye
        force = sim.retina_force()
        np.testing.assert_allclose(force, -2e-3 * axis, rtol=0.02)
        assert any(c.body == 'retina' for c in sim.geometric_contacts())
