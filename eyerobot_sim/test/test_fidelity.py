"""The simulator's fidelities against cases worked out by hand (docs/physics.md).

dynamic: PyBullet motors with gain kp = 0.2 (physics.yaml) at 1 kHz, a first-order lag
of dt / kp = 5 ms behind the speed-limited target. realistic: stick-slip L1..L5, the
needle in the spring trocar, the sensors' noise (3 nm), 1 nm grid and 2 ms latency.
"""

import numpy as np
import pytest

from eyerobot_kinematics import (
    actuators_to_joints,
    default_scene,
    forward,
    inverse,
    joints_to_actuators,
    rcm_inverse,
)
from eyerobot_sim.needle import trocar_stiffness_in_series
from eyerobot_sim.physics_model import default_physics
from eyerobot_sim.simulator import DYNAMIC, IDEAL, REALISTIC, EyeRobotSim

SCENE = default_scene()
PHYSICS = default_physics()
UM, NM = 1e-6, 1e-9


def _move(sim, actuator: int, by_m: float, periods: int):
    """Target one actuator `by_m` away from where it is, step `periods` physics periods;
    (start (6,), true actuator positions after each period (periods, 6))."""
    start = sim.actuator_positions()
    target = start.copy()
    target[actuator] += by_m
    sim.set_targets(target)
    after = []
    for _ in range(periods):
        sim.step()
        after.append(sim.actuator_positions())
    return start, np.array(after)


def test_an_unknown_fidelity_is_refused():
    with pytest.raises(ValueError, match="fidelity must be one of .*'kinematic'"):
        EyeRobotSim(fidelity='kinematic')


@pytest.mark.parametrize('fidelity', [DYNAMIC, REALISTIC])
def test_the_robot_holds_its_pose_against_gravity(fidelity):
    with EyeRobotSim(fidelity=fidelity) as sim:
        start = sim.actuator_positions()
        sim.step(500)
        # the links weigh 42 g: the motors carry it on L2 (0.41 N), below every limit
        assert sim.loads[1] == pytest.approx(-0.414, abs=0.01)
        np.testing.assert_allclose(sim.actuator_positions(), start, atol=1 * NM)


def test_a_10_um_step_settles_without_overshoot_at_the_documented_gain():
    with EyeRobotSim(fidelity=DYNAMIC) as sim:
        start, after = _move(sim, 4, 10 * UM, 60)
        moved = after[:, 4] - start[4]
    # The target ramps at 5 mm/s (10 um in 2 ms); the joint follows with a lag of 5 ms:
    # after the first period kp * 5 um = 1 um, then closer every period, never beyond.
    assert moved[0] == pytest.approx(1.0 * UM, rel=0.01)
    assert np.all(np.diff(moved) >= -0.01 * NM) and moved.max() <= 10 * UM + 0.1 * NM
    assert moved[-1] == pytest.approx(10 * UM, abs=1 * NM)  # e^(-60/5) of 10 um: 0.06 nm


def test_realistic_actuators_move_in_whole_steps_shrunk_by_their_load():
    # L2 lifts the robot (q0 = L2 is vertical): against gravity's 0.414 N its steps are
    # (1 - 0.414 N / 2.5 N) = 0.834 of a free step.
    with EyeRobotSim(fidelity=REALISTIC) as sim:
        sim.step(100)  # the drives' load filter (5 ms) settles on the weight
        start = sim.actuator_positions()
        target = start.copy()
        target[1] += 60 * UM
        sim.set_targets(target)
        positions, factors = [start[1]], []
        for _ in range(30):  # 5 steps a period, 0.834 um each: 60 um in about 15 ms
            factors.append(1.0 + sim.loads[1] / PHYSICS.piezo.blocking_force_n)
            sim.step()
            positions.append(sim.actuator_positions()[1])
    # at rest the weight alone; moving, the (filtered) force of the acceleration adds a bit
    assert factors[0] == pytest.approx(1 - 0.414 / 2.5, abs=0.002)
    assert all(0.78 < f < 0.87 for f in factors[:10])
    steps = np.diff(positions)[:10] / (PHYSICS.piezo.step_m * np.array(factors[:10]))
    # each period's move is 5 whole steps (the step clock: 5 mm/s / 1 um / 1 kHz) of
    # 1 um +- 5 %, times the load factor
    # (+ 0.02 steps: the joint follows the slider within the period to about 20 nm)
    assert np.all(np.abs(steps - 5) <= 5 * PHYSICS.piezo.step_spread + 0.02), steps
    assert positions[-1] - start[1] == pytest.approx(60 * UM, abs=1 * NM)  # then fine mode


def _through_the_trocar(offset_m: float):
    """Actuators that put the needle through the RCM at the shape centre, then moved
    sideways by offset_m (the orientation kept): the needle misses the RCM by offset_m."""
    q = rcm_inverse(SCENE.shape_centre, SCENE.rcm_point)
    T = forward(q)
    across = np.cross(T[:3, 2], [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    T[:3, 3] += offset_m * across
    return joints_to_actuators(inverse(T)), across, T


def test_a_needle_through_the_rcm_feels_no_force_and_bends_not():
    with EyeRobotSim(fidelity=REALISTIC) as sim:
        sim.reset(_through_the_trocar(0.0)[0])
        assert sim.needle.in_trocar
        assert sim.needle.force_magnitude_n < 1e-9  # [N]; the IK is exact to 1e-16 m
        np.testing.assert_allclose(sim.tip_pose(), sim.rigid_tip_pose(), atol=1e-12)


def test_a_known_lateral_offset_at_the_trocar_gives_the_springs_force():
    offset = 50 * UM
    a, across, T = _through_the_trocar(offset)
    with EyeRobotSim(fidelity=REALISTIC) as sim:
        sim.reset(a)
        load = sim.needle
        # the RCM's distance from the hub along the needle
        hub = T[:3, 3] - sim.model.needle_length * T[:3, 2]
        along = float((SCENE.rcm_point - hub) @ T[:3, 2])
        assert load.trocar_distance_m == pytest.approx(along, abs=1e-12)
        expected = trocar_stiffness_in_series(along, PHYSICS.needle,
                                              PHYSICS.trocar_stiffness_npm) * offset
        # towards the RCM, i.e. against the offset
        np.testing.assert_allclose(load.force_n, -expected * across, rtol=1e-6, atol=1e-12)
        assert 1e-3 < expected < 5e-3  # [N]: a few mN for 50 um (about 55 N/m in series)
        bent = sim.tip_pose()[:3, 3] - sim.rigid_tip_pose()[:3, 3]
        np.testing.assert_allclose(bent, load.tip_deflection_m, atol=1e-15)
        assert float(bent @ across) < 0  # the tip bends back towards the trocar's axis


def test_realistic_sensors_read_the_actuators_two_periods_late():
    with EyeRobotSim(fidelity=REALISTIC) as sim:
        _, true = _move(sim, 4, 50 * UM, 6)
        measured = sim.measured_positions()
    # latency 2 ms = 2 physics periods: the reading is of the 4th period, noise 3 nm
    np.testing.assert_allclose(measured[:5], true[3][:5], atol=20 * NM)
    assert abs(measured[4] - true[5][4]) > 1 * UM  # not the newest: it moved 5 um since


def test_a_reading_known_ahead_by_the_latency_is_the_reading_after_the_steps():
    # With 2 ms of sensor latency, what the sensors will read after the next two
    # physics steps is the state now: the sim node publishes it before it steps (the
    # physics then runs while the controller works). Same values, same noise draws.
    def run(ahead: bool):
        with EyeRobotSim(fidelity=REALISTIC) as sim:
            sim.reset(_through_the_trocar(0.0)[0])
            sim.set_targets(sim.actuator_positions() + [20 * UM, -30 * UM, 10 * UM, 0, 5 * UM, 0])
            readings = []
            for k in range(12):
                count = 1 if k < 3 else 2  # from the start, while the history fills
                early = sim.measured_positions(ahead=count) if ahead else None
                sim.step(count)
                readings.append(sim.measured_positions())
                if ahead:
                    np.testing.assert_array_equal(early, readings[-1])
            return np.array(readings)
    np.testing.assert_array_equal(run(True), run(False))
    with EyeRobotSim(fidelity=REALISTIC) as sim, pytest.raises(ValueError, match='latency'):
        sim.measured_positions(ahead=3)  # later than the latency: not known yet
    with EyeRobotSim(fidelity=IDEAL) as sim:
        assert sim.readable_ahead == 0


def test_a_seeded_realistic_run_is_repeatable():
    def run(seed):
        from eyerobot_sim.simulator import SensorModel
        with EyeRobotSim(fidelity=REALISTIC, sensor=SensorModel(seed=seed)) as sim:
            sim.reset(_through_the_trocar(0.0)[0])
            target = sim.actuator_positions() + [20 * UM, -30 * UM, 10 * UM, 0, 5 * UM, 0]
            sim.set_targets(target)
            out = []
            for _ in range(30):
                sim.step()
                out.append(np.concatenate([sim.measured_positions(), sim.tip_pose()[:3, 3],
                                           sim.needle.force_n]))
            return np.array(out)
    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_ideal_is_still_exact():
    with EyeRobotSim(fidelity=IDEAL) as sim:
        a = _through_the_trocar(30 * UM)[0]
        sim.set_targets(a)
        sim.step(6000)  # L5 goes 22 mm at 5 mm/s
        np.testing.assert_allclose(sim.tip_pose(), forward(actuators_to_joints(a)),
                                   atol=1e-12)
        assert not sim.needle.in_trocar  # ideal: a rigid needle, no trocar force
