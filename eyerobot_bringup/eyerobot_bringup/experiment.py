"""Experiments from Python: the graph's cores in one process, no ROS, no bag.

    from eyerobot_bringup.experiment import Experiment
    figures = Experiment(shape='heart', law='rcm', fidelity='realistic', seed=0).run()
    figures['tip_error_rms_m']   # the demo's report keys, in SI units

    experiment = Experiment(task='hold')           # step by step: the needle held inside
    observation = experiment.reset(seed=3)
    step = experiment.step(action=[20e-6, 0, 0])   # a manual move of the tip [m], base
    while not step.done and experiment.controller.command is not None:
        step = experiment.step()

The settings are the nodes' parameters, read as `eyerobot-demo` reads them: the shipped
params file (config/eyerobot.yaml), then the experiment's own (`params`, each
`NODE.NAME`, checked against the node's table). Each period does what the nodes do over
topics in lockstep: the simulator's state measured, one controller period, the planner's
sample and the delta node's delta when the controller asks, the set-points to the
simulator, the physics for one control period. The guide: docs/guides/experiments.md.
"""

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from eyerobot_common.schema import LOOP_WIDE
from eyerobot_control.config import CONFIG_PARAMETERS
from eyerobot_control.control import Controller, ControllerConfig, Event, Source, State
from eyerobot_control.controller_node import entry_options
from eyerobot_control.deltas import DeltaMaker
from eyerobot_kinematics import (
    actuators_to_joints,
    joints_to_actuators,
    load_scene,
    quaternion_from_rotation,
    rcm_error,
    rcm_inverse,
)
from eyerobot_planner.entry import entry_plan
from eyerobot_planner.planner_node import plan_request
from eyerobot_recording.analysis import plan_digest, tracking_errors, tracking_figures
from eyerobot_sim.sim_node import sim_parameters
from eyerobot_sim.simulator import REALISTIC, EyeRobotSim

from .demo import DEMO_INSERTION_SPEED_MPS
from .launch import (
    ALL_NODES,
    NODES,
    LaunchError,
    check_params,
    default_params_file,
    load_params,
    node_values,
)

# What the experiment does (task=...): 'trace' enters through the trocar from the home
# pose and traces the shape, as eyerobot-demo does; 'path' starts with the tip on the
# path's first sample (the needle through the RCM) and traces it; 'hold' starts with the
# tip at the shape's centre and waits for manual moves (step(action)).
TASKS = ('trace', 'path', 'hold')
# The parameters an experiment takes, per node: the others are the graph's (its links,
# executor, views and fault injection on topics) and are refused.
# `loop`: the loop-wide settings (LOOP_WIDE), every node's, given without a node
# ('control_period_s', or 'loop.control_period_s').
IN_PROCESS = {
    'loop': LOOP_WIDE,
    'sim': ('fidelity', 'physics_rate_hz', 'sensor_noise_std', 'sensor_bias',
            'sensor_quantisation', 'sensor_seed', 'initial_actuators', 'scene_file',
            'ground_truth_every', 'faults'),
    'planner': ('shape', 'scale_m', 'centre', 'rotation_rad', 'step_m', 'loops', 'densify',
                'scene_file'),
    'delta': ('offset', 'scene_file'),
    'controller': (*(p.name for p in CONFIG_PARAMETERS if p.name not in LOOP_WIDE),
                   'trace_after_entry', 'entry_clearance_m', 'entry_depth_m',
                   'insertion_speed_mps', 'scene_file'),
}
# The keywords that name one parameter each.
KEYWORDS = {'shape': 'planner.shape', 'law': 'controller.law', 'fidelity': 'sim.fidelity',
            'seed': 'sim.sensor_seed'}
MAX_SIM_S = 600.0  # an experiment that has not ended by this sim time stops [s]


class ExperimentError(ValueError):
    """Settings an experiment refuses, with the reason (nothing was started)."""


@dataclass(frozen=True)
class Observation:
    """What the controller and the simulator say after a period."""

    t_s: float                    # sim time [s]
    state: State                  # the controller's
    measured: np.ndarray          # (6,) the actuators as the sensors read them [m, rad]
    actuators: np.ndarray         # (6,) the true actuators [m, rad]
    tip_error_m: float            # the measured tip to the controller's target [m]
    trocar_force_n: float         # the needle's force on the trocar [N]
    next_sample: int              # the path sample the controller wants next


@dataclass(frozen=True)
class Step:
    """One control period: what it said and sent, and whether the experiment ended."""

    observation: Observation
    events: tuple                 # the controller's (Event, Source, index, text) of it
    actuators: np.ndarray | None  # (6,) the set-points it sent [m, rad], None: none
    done: bool                    # DONE, FAULT, a hold while tracing, or MAX_SIM_S


def _plain(value):
    """A value as a params file gives it: numpy's arrays and numbers, tuples as lists and
    Python numbers."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _flat(params: Mapping | None) -> dict[str, object]:
    """{'NODE.NAME' or loop-wide 'NAME': value} from a flat mapping of those, or one of
    {NODE: {NAME: value}} (NODE 'loop' for the loop-wide ones)."""
    flat = {}
    for key, value in (params or {}).items():
        if isinstance(value, Mapping):
            flat.update({name if key == 'loop' else f'{key}.{name}': _plain(v)
                         for name, v in value.items()})
        else:
            flat[str(key).removeprefix('loop.')] = _plain(value)
    return flat


def settings(params: Mapping | None = None, params_file=None, **keywords) -> dict[str, dict]:
    """Every parameter of the experiment's nodes, by node: the params file's (the shipped
    one by default), the demo's entry speed, then `params` and the keywords (shape, law,
    fidelity, seed), each checked against its node's table as the launcher checks a
    params file."""
    sections = load_params(params_file or default_params_file())
    # The demo's entry speed, unless given (eyerobot-demo sets it too).
    changes = {'controller.insertion_speed_mps': DEMO_INSERTION_SPEED_MPS, **_flat(params)}
    for keyword, value in keywords.items():
        if value is None:
            continue
        if KEYWORDS[keyword] in changes:
            raise ExperimentError(f'{keyword} given twice: as {keyword}={value!r} and as '
                                  f'params {KEYWORDS[keyword]!r}; give it once')
        changes[KEYWORDS[keyword]] = value
    for key, value in changes.items():
        node, dot, name = key.partition('.')
        if key in LOOP_WIDE:
            sections.setdefault(ALL_NODES, {})[key] = value
            continue
        if dot and name in LOOP_WIDE:
            raise ExperimentError(f'params {key!r}: loop-wide, every node\'s: give it as '
                                  f'{name!r}')
        if not dot or node not in NODES:
            raise ExperimentError(f'params {key!r}: expected NODE.NAME, NODE one of '
                                  f"{', '.join(n for n in IN_PROCESS if n != 'loop')}, or a "
                                  f"loop-wide NAME ({', '.join(LOOP_WIDE)})")
        if node not in IN_PROCESS or name not in IN_PROCESS[node]:
            if name in {p.name for p in NODES[node].table}:
                raise ExperimentError(f"params {key!r}: the node graph's, not an in-process "
                                      'experiment\'s (run it with eyerobot-demo --set '
                                      f'{key}=...)')
        sections.setdefault(NODES[node].node, {})[name] = value
    try:
        check_params(sections, 'params')
    except LaunchError as error:
        raise ExperimentError(str(error)) from None
    values = {node: node_values(sections, node) for node in IN_PROCESS if node != 'loop'}
    return {'loop': {name: values['sim'][name] for name in LOOP_WIDE}, **values}


class Experiment:
    """A run of the controller core on the simulator core, with the planner's path and
    the delta node's rule in between; `run()` or `reset()` then `step()`."""

    def __init__(self, shape: str | None = None, law: str | None = None,
                 fidelity: str | None = None, seed: int | None = None,
                 params: Mapping | None = None, task: str = 'trace', params_file=None,
                 link: Callable | None = None, max_sim_s: float = MAX_SIM_S):
        if task not in TASKS:
            raise ExperimentError(f'task must be one of {TASKS}, got {task!r}')
        if not (math.isfinite(max_sim_s) and max_sim_s > 0):
            raise ExperimentError(f'max_sim_s must be > 0, got {max_sim_s!r}')
        self.values = settings(params, params_file, shape=shape, law=law, fidelity=fidelity,
                               seed=seed)
        self.task, self.link, self.max_sim_s = task, link, max_sim_s
        controller, sim = self.values['controller'], self.values['sim']
        try:  # what the nodes check when they start, checked here before anything runs
            self.config = ControllerConfig(**{p.name: controller[p.name] for p in
                                              CONFIG_PARAMETERS})
            simulated = sim_parameters(sim)
            if simulated.faults and simulated.fidelity != REALISTIC:
                raise ValueError(f'sim.faults are injected in fidelity {REALISTIC!r} only, '
                                 f'not in {simulated.fidelity!r}')
            self.scene = load_scene(controller['scene_file'] or None)
            self.path = plan_request(self.values['planner']).plan(
                load_scene(self.values['planner']['scene_file'] or None))
        except (ValueError, OSError) as error:
            raise ExperimentError(' '.join(str(error).split())) from None
        self.seed = int(sim['sensor_seed'])
        self.sim: EyeRobotSim | None = None
        self.controller: Controller | None = None
        self.t_s = 0.0

    @property
    def control_period_s(self) -> float:
        return self.config.control_period_s

    # The step-wise form --------------------------------------------------------------
    def reset(self, seed: int | None = None) -> Observation:
        """A new simulator and controller (the sensor noise drawn from `seed`, else the
        experiment's), the task started; returns the first observation."""
        self.close()
        if seed is not None:
            self.seed = int(seed)
        values = dict(self.values['sim'], sensor_seed=self.seed)
        if values['initial_actuators'] == [0.0] and self.task != 'trace':
            tip = self.path.points[0] if self.task == 'path' else self.scene.shape_centre
            values['initial_actuators'] = joints_to_actuators(
                rcm_inverse(tip, self.scene.rcm_point)).tolist()
        simulated = sim_parameters(values)
        self.sim = EyeRobotSim(scene=load_scene(simulated.scene_file or None),
                               physics_rate_hz=simulated.physics_rate_hz,
                               sensor=simulated.sensor,
                               initial_actuators=simulated.initial_actuators,
                               fidelity=simulated.fidelity, faults=simulated.faults)
        self._physics_steps = simulated.steps_per_period
        self.controller = Controller(self.config, self.scene)
        self.deltas = DeltaMaker(self.values['delta']['offset'])
        self.t_s, self._physics_done = 0.0, 0
        self._measure()
        self._start_task()
        return self.observation()

    def _start_task(self) -> None:
        controller, values = self.controller, self.values['controller']
        if self.task == 'path':
            controller.start_path(self.path.count)
        elif self.task == 'trace':
            controller.start_entry(
                entry_plan(controller.setpoint_q, self.scene,
                           **entry_options(values, self.scene)),
                trace_after_entry=values['trace_after_entry'], path_count=self.path.count)

    def _measure(self) -> None:
        sim = self.sim
        self.controller.measure(sim.measured_positions(), self.t_s)
        self.controller.measure_force(sim.trocar_force_n(), sim.retina_force_n())

    def period(self, action=None, physics_steps: int | None = None):
        """One control period, as `step` but returning the controller's StepOutput (its
        events, request and set-points) and no observation: the cheaper form for loops
        that read what they need themselves. `physics_steps` (default: one control
        period's) lets the world go on longer, as a late period of a loaded machine."""
        if self.controller is None:
            raise RuntimeError('reset() first')
        controller = self.controller
        if action is not None:
            refused = controller.accept_delta(np.asarray(action, dtype=float),
                                              controller.last_event[2] + 1, Source.MANUAL)
            if refused is not None:
                self._refusal = refused
        self._measure()
        out = controller.step(self.t_s)
        if out.request is not None:  # the planner's sample and the delta node's delta
            k = out.request
            if 0 <= k < self.path.count:
                delta = self.deltas.sample(k, self.path.points[k], controller.measured_tip)
                if delta is not None:
                    controller.accept_delta(delta, k, Source.PLANNER)
        sent = out.actuators if self.link is None else self.link(out.actuators)
        if sent is not None:
            self.sim.set_targets(sent)
        steps = self._physics_steps if physics_steps is None else int(physics_steps)
        self.sim.step(steps)
        self._physics_done += steps
        self.t_s = self._physics_done * self.sim.dt
        return out

    @property
    def done(self) -> bool:
        state = self.controller.state
        return state in (State.DONE, State.FAULT) or self.t_s >= self.max_sim_s or (
            state == State.HOLDING and self.task != 'hold')

    def step(self, action=None, physics_steps: int | None = None) -> Step:
        """One control period; `action`: a manual move of the tip (3,) [m] in base, taken
        before it (the controller refuses one it cannot take: the step's events say why)."""
        self._refusal = None
        out = self.period(action, physics_steps)
        events = tuple(out.events) + (tuple(self._refusal.events) if self._refusal else ())
        return Step(self.observation(), events,
                    None if out.actuators is None else np.array(out.actuators),
                    self.done)

    def observation(self) -> Observation:
        controller, sim = self.controller, self.sim
        return Observation(self.t_s, controller.state,
                           np.array(sim.measured_positions()), np.array(sim.actuator_positions()),
                           float(controller.tip_error()), float(sim.needle.force_magnitude_n),
                           controller.next_sample)

    def tip(self) -> np.ndarray:
        """The true tip (3,) [m] in base: the bent needle's in realistic."""
        return self.sim.tip_pose()[:3, 3].copy()

    def rcm_error_m(self) -> float:
        """The true needle line's distance to the RCM point [m] (the rigid needle's)."""
        return float(rcm_error(actuators_to_joints(self.sim.actuator_positions()),
                               self.scene.rcm_point))

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # The whole run -----------------------------------------------------------------
    def run(self, seed: int | None = None) -> dict:
        """Reset, run until the experiment ends, and return its figures: the keys of the
        demo's report.json that a run without a bag has (samples, tip error, path distance,
        RCM error, trocar force, trace time, plan digest, sim duration), computed the same
        way (eyerobot_recording.analysis) from the true tip sampled as the simulator
        publishes it (ground_truth_every), plus the run's own: its state and text at the
        end, the periods, the wall and CPU time, and the settings it ran with."""
        started, cpu = time.perf_counter(), time.process_time()
        self.reset(seed)
        try:
            every = int(self.values['sim']['ground_truth_every'])
            record = _Record()
            periods, first_tracking, done_at = 0, None, None
            while not self.done:
                out = self.period()
                periods += 1
                state = self.controller.state
                for event, source, index, _ in out.events:
                    if event == Event.REACHED and source == Source.PLANNER:
                        record.reached(index, self.t_s - self.control_period_s)
                if state == State.TRACKING and first_tracking is None:
                    first_tracking = self.t_s - self.control_period_s
                if state == State.DONE and done_at is None:
                    done_at = self.t_s - self.control_period_s
                if periods % every == 0:
                    record.pose(self.t_s, self.sim.tip_pose(), state == State.TRACKING,
                                self.sim.needle.force_magnitude_n)
            figures = record.figures(self.path.points, self.scene.rcm_point)
            figures['trace_sim_duration_s'] = done_at - first_tracking \
                if done_at is not None and first_tracking is not None else None
            figures.update({
                'final_state': self.controller.state.name, 'text': self.controller.text,
                'periods': periods, 'wall_duration_s': time.perf_counter() - started,
                'cpu_duration_s': time.process_time() - cpu,
                'seed': self.seed, 'task': self.task,
                'settings': {node: {k: v for k, v in values.items() if k in IN_PROCESS[node]}
                             for node, values in self.values.items()},
            })
            figures['sim_duration_s'] = self.t_s
            return figures
        finally:
            self.close()


class _Record:
    """The true tip's poses, the trocar force and the samples reached, as a run goes."""

    def __init__(self):
        self.stamps, self.poses = [], []
        self.tracking, self.force = [], []
        self.reached_at: dict[int, float] = {}

    def reached(self, index: int, t_s: float) -> None:
        self.reached_at.setdefault(index, t_s)

    def pose(self, t_s: float, T: np.ndarray, tracking: bool, force_n: float) -> None:
        self.stamps.append(t_s)
        self.poses.append(T.copy())
        self.tracking.append(tracking)
        self.force.append(force_n)

    def figures(self, planned: np.ndarray, rcm_point) -> dict:
        ns = 1e9  # stamps in ns, as a bag's
        by_time = sorted((t, i) for i, t in self.reached_at.items())
        reached_stamps = np.array([round(t * ns) for t, _ in by_time], dtype=np.int64)
        reached_index = np.array([i for _, i in by_time], dtype=np.int64)
        stamps = np.array([round(t * ns) for t in self.stamps], dtype=np.int64)
        tracking = np.array(self.tracking, dtype=bool)
        poses = np.array(self.poses).reshape(-1, 4, 4)
        quaternions = quaternion_from_rotation(poses[:, :3, :3]) if len(poses) else \
            np.empty((0, 4))
        errors = tracking_errors(planned, poses[:, :3, 3], quaternions, stamps, tracking,
                                 reached_stamps, reached_index, rcm_point)
        return tracking_figures(planned, len(self.reached_at), *errors,
                                np.array(self.force)[tracking], None, plan_digest(planned))

