"""A law traces a shape on the ideal simulator, in one process (eyerobot_bringup's
Experiment): what the tests of this package read of it, per period."""

import numpy as np

from eyerobot_bringup.experiment import Experiment
from eyerobot_control.control import Event, State
from eyerobot_kinematics import actuators_to_joints, default_scene, forward, rcm_error
from eyerobot_sim.simulator import DEFAULT_PHYSICS_RATE_HZ, SensorModel

SCENE = default_scene()
# The shipped graph's control period (eyerobot_bringup/config/eyerobot.yaml), the
# experiment's too [s].
CONTROL_PERIOD_S = 0.002


def resident_bytes() -> int:
    """This process's resident set size [bytes] (Linux)."""
    for line in open('/proc/self/status'):
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) * 1024
    raise RuntimeError('no VmRSS in /proc/self/status')


def _listed(values: dict) -> dict:
    """Tuples as the lists a params file gives."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def run(law: str, shape: str = 'heart', step_m: float = 1e-4, sensor=None,
        max_periods: int = 2_000_000, config_overrides=None, loops: int = 1,
        memory_marks: bool = False, scale_m: float | None = None,
        physics_rate_hz: float = DEFAULT_PHYSICS_RATE_HZ):
    """Enter the eye (in rcm's way, for every law), then trace `shape` by `law`.

    Returns a dict of per-period records and the reached samples."""
    sensor = sensor or SensorModel()
    experiment = Experiment(shape=shape, law=law, fidelity='ideal', seed=sensor.seed, params={
        'planner': {'step_m': step_m, 'loops': loops, 'scale_m': scale_m or 0.0},
        'sim': {'physics_rate_hz': physics_rate_hz, 'sensor_noise_std': list(sensor.noise_std),
                'sensor_bias': list(sensor.bias),
                'sensor_quantisation': list(sensor.quantisation)},
        'controller': _listed(config_overrides or {})},
        max_sim_s=max_periods * CONTROL_PERIOD_S)
    path = experiment.path
    per_lap = (path.count - 1) // loops
    records = {'tip_error_at_reach': [], 'reached': [], 'time': [], 'memory': []}
    tracked = []  # the true actuators of every period while tracking (rcm_error, batched)
    with experiment:
        experiment.reset()
        controller = experiment.controller
        while not experiment.done:
            out = experiment.period()
            for event, _, index, _ in out.events:
                if event == Event.REACHED:
                    records['reached'].append(index)
                    if memory_marks and index % per_lap == 0 and index > 0:
                        records['memory'].append(resident_bytes())
                    records['tip_error_at_reach'].append(
                        float(np.linalg.norm(experiment.tip() - path.points[index])))
            tracking = controller.state == State.TRACKING or controller.tracking_path
            if tracking and not memory_marks:
                tracked.append(experiment.sim.actuator_positions())
                records['time'].append(experiment.t_s)
        # The RCM error of every tracking period, as one batch (the same formula per row).
        records['rcm_error'] = rcm_error(actuators_to_joints(np.array(tracked)),
                                         SCENE.rcm_point).tolist() if tracked else []
        records['final_state'] = controller.state
        records['path'] = path
        records['final_tip'] = forward(actuators_to_joints(
            experiment.sim.actuator_positions()))[:3, 3]
    return records
