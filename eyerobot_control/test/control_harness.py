"""Runs the controller core against the simulator core, with the planner's path and
the delta node's rule in between (a helper module for the tests, no ROS)."""

import numpy as np

from eyerobot_control.control import Controller, ControllerConfig, Event, Source, State
from eyerobot_control.deltas import DeltaMaker
from eyerobot_kinematics import actuators_to_joints, default_scene, forward, rcm_error
from eyerobot_planner.entry import entry_plan
from eyerobot_planner.placement import plan_path
from eyerobot_planner.shapes import built_in
from eyerobot_sim.simulator import DEFAULT_PHYSICS_RATE_HZ, EyeRobotSim, SensorModel

SCENE = default_scene()
# The shipped graph's control period (eyerobot_bringup/config/eyerobot.yaml), two physics
# steps of the simulator's 1 kHz each [s]: half the periods of the core's 1 ms default.
CONTROL_PERIOD_S = 0.002


def resident_bytes() -> int:
    """This process's resident set size [bytes] (Linux)."""
    for line in open('/proc/self/status'):
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) * 1024
    raise RuntimeError('no VmRSS in /proc/self/status')


def run(law: str, shape: str = 'heart', step_m: float = 1e-4, sensor=None,
        max_periods: int = 2_000_000, config_overrides=None, loops: int = 1,
        memory_marks: bool = False, scale_m: float | None = None,
        physics_rate_hz: float = DEFAULT_PHYSICS_RATE_HZ):
    """Enter the eye (in rcm's way, for every law), then trace `shape` by `law`.

    Returns a dict of per-period records and the reached samples."""
    path = plan_path(built_in(shape), SCENE, step_m=step_m, loops=loops, scale_m=scale_m)
    per_lap = (path.count - 1) // loops
    config = ControllerConfig(law=law, **{'control_period_s': CONTROL_PERIOD_S,
                                          **(config_overrides or {})})
    controller = Controller(config, SCENE)
    deltas = DeltaMaker()
    records = {'tip_error_at_reach': [], 'reached': [], 'time': [], 'memory': []}
    tracked = []  # the true actuators of every period while tracking (rcm_error, batched)
    with EyeRobotSim(sensor=sensor or SensorModel(), physics_rate_hz=physics_rate_hz) as sim:
        t = 0.0
        controller.measure(sim.measured_positions(), t)
        controller.start_entry(entry_plan(actuators_to_joints(sim.measured_positions()), SCENE),
                               trace_after_entry=True, path_count=path.count)
        for _ in range(max_periods):
            controller.measure(sim.measured_positions(), t)
            out = controller.step(t)
            for event, _, index, _ in out.events:
                if event == Event.REACHED:
                    records['reached'].append(index)
                    if memory_marks and index % per_lap == 0 and index > 0:
                        records['memory'].append(resident_bytes())
                    true_tip = sim.tip_pose()[:3, 3]
                    records['tip_error_at_reach'].append(
                        float(np.linalg.norm(true_tip - path.points[index])))
            if out.request is not None:
                k = out.request
                delta = deltas.sample(k, path.points[k], controller.measured_tip)
                controller.accept_delta(delta, k, Source.PLANNER)
            if out.actuators is not None:
                sim.set_targets(out.actuators)
            sim.step(round(config.control_period_s / sim.dt))
            t += config.control_period_s
            tracking = controller.state == State.TRACKING or controller.tracking_path
            if tracking and not memory_marks:
                tracked.append(sim.actuator_positions())
                records['time'].append(t)
            if controller.state == State.DONE:
                break
        # The RCM error of every tracking period, as one batch (the same formula per row).
        records['rcm_error'] = rcm_error(actuators_to_joints(np.array(tracked)),
                                         SCENE.rcm_point).tolist() if tracked else []
        records['final_state'] = controller.state
        records['path'] = path
        records['final_tip'] = forward(actuators_to_joints(sim.actuator_positions()))[:3, 3]
    return records
