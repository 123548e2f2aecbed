"""The simulator core: the eye robot in a PyBullet world, with no ROS.

Exposed like hardware: `set_targets(a)` takes all six actuator set-points at once,
`step()` advances the world one physics period, `measured_positions()` reads the
actuators through the sensor model. The `fidelity` (ideal, dynamic, realistic) says how
the actuators and the needle behave; `faults` injects the real robot's faults in
`realistic`; `contacts()` gives the needle's contacts by PyBullet's collision detection,
`geometric_contacts()` by the scene's geometry. The physics: docs/physics.md.
"""

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from eyerobot_kinematics import (
    ACTUATOR_NAMES,
    RobotModel,
    Scene,
    actuators_to_joints,
    actuators_to_joints_floats,
    as_float_array,
    default_model,
    default_scene,
    joints_to_actuators,
    joints_to_actuators_floats,
    quaternion_from_rotation,
)
from eyerobot_kinematics.contacts import RETINA, Contact, needle_contacts, needle_points

from .bullet import pybullet
from .faults import EYE_MOVE, MOVES, SENSOR_FREEZE, SENSOR_JUMP, SLIP, STALL, Fault
from .needle import FREE, NeedleLoad, bent_tip_pose, needle_load_floats
from .physics_model import PhysicsModel, default_physics
from .piezo import StickSlipActuators
from .urdf import joint_effort_limits
from .world import add_contact_bodies, add_scene_bodies, load_robot, needle_probe

DEFAULT_PHYSICS_RATE_HZ = 1000.0
IDEAL, DYNAMIC, REALISTIC = 'ideal', 'dynamic', 'realistic'
FIDELITIES = (IDEAL, DYNAMIC, REALISTIC)
LINEAR = slice(0, 5)  # L1..L5 in the actuator vector; R6 is index 5
# PyBullet's constraint solver: its default residual threshold (1e-7) leaves 0.03-0.3 um
# of sag under gravity; this one leaves none that a test can see.
SOLVER_RESIDUAL_THRESHOLD = 1e-12


@dataclass(frozen=True)
class SensorModel:
    """What the position sensors add to the true actuator positions, per actuator.

    measured = quantise(true + bias + N(0, noise_std^2)); all zero by default
    (perfect sensors). Units per actuator: m for L1..L5, rad for R6.
    """

    noise_std: tuple[float, ...] = (0.0,) * 6
    bias: tuple[float, ...] = (0.0,) * 6
    quantisation: tuple[float, ...] = (0.0,) * 6  # step of the reading; 0 = none
    seed: int = 0

    def __post_init__(self):
        for name in ('noise_std', 'bias', 'quantisation'):
            values = tuple(float(v) for v in getattr(self, name))
            if len(values) != 6 or not all(math.isfinite(v) for v in values):
                raise ValueError(f'sensor {name} needs 6 finite values, got {values}')
            object.__setattr__(self, name, values)
        if any(v < 0 for v in self.noise_std + self.quantisation):
            raise ValueError('sensor noise_std and quantisation must be >= 0')
        # As arrays once (apply runs every physics step): not fields of the model.
        object.__setattr__(self, '_arrays', (np.array(self.bias), np.array(self.noise_std),
                                             np.array(self.quantisation)))

    def apply(self, positions, rng: np.random.Generator) -> np.ndarray:
        """The reading of true `positions` (6,), drawing the noise from `rng`."""
        bias, noise_std, step = self._arrays
        # No noise, no draw (the reading is the same: adding 0 * n changes no value).
        measured = positions + bias + rng.standard_normal(6) * noise_std \
            if any(self.noise_std) else positions + bias
        if not any(self.quantisation):
            return measured
        return np.where(step > 0, np.round(measured / np.where(step > 0, step, 1.0)) * step,
                        measured)


@dataclass(frozen=True)
class TargetResult:
    """What `set_targets` did: the targets it took and which actuators it clamped."""

    targets: np.ndarray                           # (6,) after clamping [m, rad]
    clamped: tuple[str, ...] = field(default=())  # actuator names beyond their travel

    @property
    def ok(self) -> bool:
        return not self.clamped


class EyeRobotSim:
    """One PyBullet client holding the robot and the scene, stepped at one rate."""

    def __init__(self, model: RobotModel | None = None, scene: Scene | None = None,
                 physics_rate_hz: float = DEFAULT_PHYSICS_RATE_HZ,
                 sensor: SensorModel | None = None,
                 initial_actuators=None, fidelity: str = IDEAL,
                 physics: PhysicsModel | None = None, faults: tuple[Fault, ...] = ()):
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz > 0):
            raise ValueError(f'physics_rate_hz must be > 0, got {physics_rate_hz}')
        if fidelity not in FIDELITIES:
            raise ValueError(f'fidelity must be one of {FIDELITIES}, got {fidelity!r}')
        if faults and fidelity != REALISTIC:
            raise ValueError(f'faults are injected in fidelity {REALISTIC!r} only (its piezo '
                             f'drives, sensors and trocar), not in {fidelity!r}')
        self.faults = tuple(sorted(faults, key=lambda f: f.at_s))
        self.model = model or default_model()
        self.scene = scene or default_scene()
        self.sensor = sensor or SensorModel()
        self.fidelity = fidelity
        self.physics = physics or default_physics()
        self.dt = 1.0 / physics_rate_hz  # [s], the one physics period
        self._efforts = joint_effort_limits(self.model, self.physics)
        self._client = pybullet.connect(pybullet.DIRECT)  # the window: eyerobot_sim.gui
        try:
            self._setup_world()
        except Exception:
            pybullet.disconnect(self._client)
            raise
        self._speed_step = (self.model.actuator_max_speed * self.dt).tolist()  # per step
        self._spacing = self.model.pcjm_spacing
        self._trocar = self.scene.rcm_point.tolist()  # where the trocar is at the start
        self._centre = self.scene.eye_centre.tolist()  # where the eye is at the start
        self._effort_list = self._efforts.tolist()
        sensor = self.physics.sensor
        self._latency_steps = round(sensor.latency_s / self.dt) if fidelity == REALISTIC else 0
        self._own_sensor = SensorModel(
            noise_std=(sensor.noise_std_m,) * 5 + (0.0,),
            quantisation=(sensor.quantisation_m,) * 5 + (0.0,),
            seed=self.sensor.seed + 1) if fidelity == REALISTIC else None
        self.reset(initial_actuators)

    def _setup_world(self) -> None:
        c = self._client
        pybullet.resetSimulation(physicsClientId=c)
        pybullet.setTimeStep(self.dt, physicsClientId=c)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(solverResidualThreshold=SOLVER_RESIDUAL_THRESHOLD,
                                           physicsClientId=c)
        self._robot, self._joint_indices = load_robot(c, self.model, physics=self.physics)
        self._tip_link = next(  # a fixed joint's index is its child link's index
            i for i in range(pybullet.getNumJoints(self._robot, physicsClientId=c))
            if pybullet.getJointInfo(self._robot, i, physicsClientId=c)[1] == b'tip_joint')
        self._needle_link = self._joint_indices[5]  # q5's child: the needle
        # Ideal: the actuators drive the joints kinematically; no motor may move them.
        # Dynamic and realistic: position motors, set every step.
        for index in self._joint_indices:
            pybullet.setJointMotorControl2(self._robot, index, pybullet.VELOCITY_CONTROL,
                                           force=0.0, physicsClientId=c)
        self.scene_bodies = add_scene_bodies(c, self.scene)
        self.contact_bodies = add_contact_bodies(c, self.scene)
        self.needle_probe = needle_probe(c, self.model)  # the needle for contact queries

    @property
    def client(self) -> int:
        """The PyBullet client id (for rendering and debugging)."""
        return self._client

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset [s]."""
        return self._steps * self.dt

    @property
    def steps(self) -> int:
        return self._steps

    def reset(self, actuators=None) -> None:
        """Put the actuators at `actuators` (default: the home pose), targets there too."""
        if actuators is None:
            actuators = joints_to_actuators(self.model.pose('home'), self.model)
        a = as_float_array(actuators, (6,), 'actuators')
        if a.shape != (6,):
            raise ValueError(f'actuators must have shape (6,), got {a.shape}')
        a = np.clip(a, self.model.actuator_lower, self.model.actuator_upper)
        # The state the physics steps, as plain floats (lists of 6, never changed in
        # place: a list in the history stays what it was): numpy's cost per call on six
        # values is many times the arithmetic of a step.
        self._positions = a.tolist()    # where the drives are (ideal: the actuators)
        self._targets = a.tolist()
        self._velocities = [0.0] * 6
        self._steps = 0
        self._speed_limited = False
        self._rng = np.random.default_rng(self.sensor.seed)
        self._reading = None  # (steps, positions) of the last sensor reading
        self.needle = FREE
        self._efforts_now = [0.0] * 6   # axial loads on the actuators, this step [N, N m]
        self._loads = [0.0] * 6         # ... averaged as the drives feel them
        self._rcm = list(self._trocar)  # where the trocar is (trocar_shift, eye_move move it)
        self._eye_centre = list(self._centre)  # where the eye is (eye_move moves it)
        self._eye_shift = [0.0, 0.0, 0.0]  # how far the eye has moved [m]
        self._pending = list(self.faults)  # the faults still to come, the earliest first
        self.active_faults: list[Fault] = []
        self._frozen: dict[Fault, float] = {}  # sensor_freeze: the reading it stays at
        self._stalled = [False] * 6     # in the last physics step, per actuator
        self._slipped = [False] * 6
        self.stalled_steps = 0  # physics steps with an actuator stalled, since the reset
        self.slipped_steps = 0  # ... with an actuator slipping
        self._piezo = StickSlipActuators(self.physics.piezo,
                                         self.model.actuator_max_speed[LINEAR], a[LINEAR],
                                         seed=self.sensor.seed) \
            if self.fidelity == REALISTIC else None
        if self._own_sensor is not None:
            self._own_rng = np.random.default_rng(self._own_sensor.seed)
        q = actuators_to_joints(a, self.model)
        self._tip_state = None
        for index, value in zip(self._joint_indices, q, strict=True):
            pybullet.resetJointState(self._robot, index, value, 0.0,
                                     physicsClientId=self._client)
        self._true = a.tolist()         # the actuators as the robot's joints have them
        self._history = deque([self._true], maxlen=self._latency_steps + 1)
        self._update_needle()

    def set_targets(self, actuators) -> TargetResult:
        """Set all six actuator targets at once; targets beyond the travel are clamped."""
        a = as_float_array(actuators, (6,), 'actuators')
        if a.shape != (6,):
            raise ValueError(f'actuators must have shape (6,), got {a.shape}')
        clamped_values = np.clip(a, self.model.actuator_lower, self.model.actuator_upper)
        clamped = tuple(name for name, before, after in
                        zip(ACTUATOR_NAMES, a, clamped_values, strict=True) if before != after)
        self._targets = clamped_values.tolist()
        return TargetResult(clamped_values, clamped)

    def step(self, count: int = 1) -> None:
        """Advance `count` physics periods: drives move, the world steps. In `ideal` the
        world is kinematic: the drives move period by period and PyBullet, which has no
        dynamics to run there, is given the joints once, at the end (one call for the
        control period's physics steps; the poses and contacts are the same)."""
        dt, ideal = self.dt, self.fidelity == IDEAL
        for _ in range(count):
            if self._pending and self._pending[0].at_s <= self._steps * self.dt + 1e-12:
                self._start_faults()
            if self._moving:
                self._move_trocar_and_eye()
            self._tip_state = None  # the joints move: the tip pose is computed anew
            before = self._positions
            self._move_drives()
            self._velocities = [(p - b) / dt for p, b in zip(self._positions, before, strict=True)]
            if ideal:
                self._true = self._positions
            else:
                self._drive_joints()
                pybullet.stepSimulation(physicsClientId=self._client)
                self._read_joints()
                self._update_needle()
            self._history.append(self._true)
            self._steps += 1
        if ideal and count > 0:
            self._apply_joints()

    def _start_faults(self) -> None:
        """The faults whose time has come take effect (the piezo's at once)."""
        now = self._steps * self.dt + 1e-12
        while self._pending and self._pending[0].at_s <= now:
            fault = self._pending.pop(0)
            self.active_faults.append(fault)
            if fault.kind == STALL:
                self._piezo.block(fault.actuator)
            elif fault.kind == SLIP:
                self._piezo.release(fault.actuator)

    @property
    def _moving(self) -> bool:
        return bool(self.active_faults) and any(f.kind in MOVES for f in self.active_faults)

    def _move_trocar_and_eye(self) -> None:
        """The trocar and the eye where the active trocar_shift and eye_move faults have
        moved them by now (each evenly over its time; eye_move moves both)."""
        now, trocar, eye = self._steps * self.dt, [0.0] * 3, [0.0] * 3
        for fault in self.active_faults:
            if fault.kind in MOVES:
                share = 1.0 if fault.over_s == 0 else \
                    min(1.0, (now - fault.at_s) / fault.over_s)
                trocar = [t + share * b for t, b in zip(trocar, fault.by, strict=True)]
                if fault.kind == EYE_MOVE:
                    eye = [e + share * b for e, b in zip(eye, fault.by, strict=True)]
        self._rcm = [p + t for p, t in zip(self._trocar, trocar, strict=True)]
        self._eye_centre = [c + e for c, e in zip(self._centre, eye, strict=True)]
        self._eye_shift = eye

    @property
    def eye_shift(self) -> np.ndarray:
        """How far an eye_move has moved the eye (3,) [m] (0 without one)."""
        return np.array(self._eye_shift)

    @property
    def trocar_point(self) -> np.ndarray:
        """Where the trocar is now (3,) [m]: the scene's RCM point unless a trocar_shift
        moved it."""
        return np.array(self._rcm)

    def advance(self, duration_s: float) -> int:
        """Step for `duration_s` (rounded to whole physics periods, at least one)."""
        count = max(1, round(duration_s / self.dt))
        self.step(count)
        return count

    def _move_drives(self) -> None:
        """The drives towards their targets: speed-limited servos, or (realistic) the
        piezo positioners for L1..L5 under the loads of the last step."""
        servo, limited = [], False
        for target, at, most in zip(self._targets, self._positions, self._speed_step,
                                    strict=True):
            error = target - at
            move = min(max(error, -most), most)
            limited = limited or move != error
            servo.append(target if move == error else at + move)
        self._speed_limited = limited
        if self._piezo is not None:
            _steps, _fine, stalled, slipped = self._piezo.step_floats(
                self._targets[LINEAR], self.dt, self._loads[LINEAR])
            servo[LINEAR] = self._piezo.position_list
            self._stalled, self._slipped = stalled + [False], slipped + [False]
            self.stalled_steps += any(stalled)
            self.slipped_steps += any(slipped)
        self._positions = servo

    def _apply_joints(self) -> None:
        q = actuators_to_joints_floats(self._positions, self._spacing)
        qd = self._joint_rates()
        for index, value, rate in zip(self._joint_indices, q, qd, strict=True):
            pybullet.resetJointState(self._robot, index, value, rate,
                                     physicsClientId=self._client)

    def _drive_joints(self) -> None:
        """The joints' position motors towards the drives, within their force limits; in
        realistic, the trocar's force on the needle too."""
        # No velocity feed-forward: the motor's velocity is kp * (q_target - q) / dt, a
        # first-order lag of dt / kp that never overshoots. In realistic kp = 1: the joints
        # are the piezo sliders, they follow them within the period.
        q = actuators_to_joints_floats(self._positions, self._spacing)
        gain = 1.0 if self.fidelity == REALISTIC else self.physics.motor_position_gain
        pybullet.setJointMotorControlArray(
            self._robot, self._joint_indices, pybullet.POSITION_CONTROL,
            targetPositions=q, targetVelocities=[0.0] * 6,
            forces=self._effort_list, positionGains=[gain] * 6,
            velocityGains=[1.0] * 6, physicsClientId=self._client)
        if self.needle.in_trocar:
            pybullet.applyExternalForce(self._robot, self._needle_link,
                                        self.needle.force_n.tolist(),
                                        self._rcm, pybullet.WORLD_FRAME,
                                        physicsClientId=self._client)

    def _read_joints(self) -> None:
        """The joints as PyBullet has them; the motors' efforts as the actuators' loads."""
        states = pybullet.getJointStates(self._robot, self._joint_indices,
                                         physicsClientId=self._client)
        effort = [s[3] for s in states]
        self._true = a = joints_to_actuators_floats([s[0] for s in states], self._spacing)
        # Virtual work, F_a = J^T tau with J = dq/da (q1 = atan((L2 - L1)/d), q0 = L2; q3 =
        # atan((L3 - L4)/d), q2 = L4): the load on an actuator is minus the effort it makes.
        d = self._spacing
        c1 = d / (d * d + (a[1] - a[0]) * (a[1] - a[0]))
        c3 = d / (d * d + (a[2] - a[3]) * (a[2] - a[3]))
        self._efforts_now = [effort[1] * c1, -(effort[0] + effort[1] * c1),
                             -(effort[3] * c3), -(effort[2] - effort[3] * c3), -effort[4],
                             -effort[5]]
        # The drives feel the load averaged over load_filter_s (physics.yaml, docs/physics.md).
        tau = self.physics.piezo.load_filter_s
        share = self.dt / (tau + self.dt)
        self._loads = [load + (now - load) * share
                       for load, now in zip(self._loads, self._efforts_now, strict=True)]

    def _update_needle(self) -> None:
        if self.fidelity != REALISTIC:
            return
        tip, m = self._tip_link_state()
        c = self._eye_centre
        inside = math.sqrt((tip[0] - c[0]) ** 2 + (tip[1] - c[1]) ** 2 + (tip[2] - c[2]) ** 2) \
            < self.scene.eye_radius
        self.needle: NeedleLoad = needle_load_floats(
            tip, (m[2], m[5], m[8]), self.model.needle_length, self._rcm,
            self.physics.needle, self.physics.trocar_stiffness_npm, inside)

    def _joint_rates(self) -> list[float]:
        # q1 = atan((L2 - L1)/d): dq1 = d (dL2 - dL1) / (d^2 + (L2 - L1)^2); q3 likewise.
        a, v, d = self._positions, self._velocities, self._spacing
        return [v[1], d * (v[1] - v[0]) / (d * d + (a[1] - a[0]) * (a[1] - a[0])), v[3],
                d * (v[2] - v[3]) / (d * d + (a[2] - a[3]) * (a[2] - a[3])), v[4], v[5]]

    @property
    def targets(self) -> np.ndarray:
        return np.array(self._targets)

    @property
    def efforts(self) -> np.ndarray:
        """The axial loads on the actuators in the last physics step (6,) [N, N m]."""
        return np.array(self._efforts_now)

    @property
    def loads(self) -> np.ndarray:
        """The loads as the drives feel them, averaged over load_filter_s (6,)."""
        return np.array(self._loads)

    @property
    def stalled(self) -> np.ndarray:
        """Per actuator (6,): stalled in the last physics step (realistic)."""
        return np.array(self._stalled)

    @property
    def slipped(self) -> np.ndarray:
        """Per actuator (6,): slipped in the last physics step (realistic)."""
        return np.array(self._slipped)

    @property
    def speed_limited(self) -> bool:
        """True if the last physics step moved some actuator at its speed limit."""
        return self._speed_limited

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (6,) [m, rad] (ground truth: as the joints are)."""
        return np.array(self._true)

    def actuator_velocities(self) -> np.ndarray:
        """True actuator velocities (6,) over the last step [m/s, rad/s]."""
        return np.array(self._velocities)

    @property
    def readable_ahead(self) -> int:
        """How many physics steps ahead the sensors' reading is known: their latency in
        steps (realistic), 0 otherwise."""
        return self._latency_steps

    def measured_positions(self, ahead: int = 0) -> np.ndarray:
        """Actuator positions as the sensors read them: the sensor model applied (and, in
        realistic, the sensors' own noise, quantisation and latency). One reading per
        physics step: reading again before the next step gives the same values (so the
        noise drawn depends on the steps read, not on how often a state is republished).

        `ahead` > 0: the reading after that many more steps, known now when the sensors'
        latency is at least as long (`readable_ahead`): they will read the state of now
        or before. The same reading then comes after the steps, whatever the targets."""
        if not 0 <= ahead <= self._latency_steps:
            raise ValueError(f'a reading {ahead} steps ahead is not known yet: the '
                             f'sensors\' latency is {self._latency_steps} steps')
        at = self._steps + ahead
        if self._reading is None or self._reading[0] != at:
            # The state latency_steps before step `at` (the first one, before that); the
            # history holds the states of the last len(history) steps, the newest last.
            read = max(at - self._latency_steps, 0)
            true = self._history[read - (self._steps - len(self._history) + 1)]
            if self._own_sensor is not None:
                true = self._own_sensor.apply(true, self._own_rng)
            reading = self.sensor.apply(true, self._rng)
            if self.faults:
                self._sensor_faults(reading, at)
            self._reading = (at, reading)
        return self._reading[1].copy()

    def _sensor_faults(self, reading: np.ndarray, at: int) -> None:
        """The sensor faults on the reading of step `at`, in place: from its time on, a
        frozen sensor reads what it read first after it, a jumped one reads more."""
        for fault in self.faults:
            if fault.at_s > at * self.dt + 1e-12:
                break  # in order of time: the rest are later still
            if fault.kind == SENSOR_FREEZE:
                reading[fault.actuator] = self._frozen.setdefault(
                    fault, float(reading[fault.actuator]))
            elif fault.kind == SENSOR_JUMP:
                reading[fault.actuator] += fault.by[0]

    def tip_pose(self) -> np.ndarray:
        """Ground-truth T_base_tip (4, 4): the rigid needle's tip from PyBullet, bent by
        the trocar's force in realistic."""
        T = self.rigid_tip_pose()
        return bent_tip_pose(T, self.needle) if self.needle.in_trocar else T

    def rigid_tip_pose(self) -> np.ndarray:
        """T_base_tip (4, 4) of the unbent needle on the robot's joints, from PyBullet."""
        position, matrix = self._tip_link_state()
        T = np.eye(4)
        T[:3, :3] = np.reshape(matrix, (3, 3))
        T[:3, 3] = position
        return T

    def _tip_link_state(self):
        """The rigid tip's position (3 floats) and rotation (9 floats, row by row) from
        PyBullet, once per state (realistic reads it every step)."""
        if self._tip_state is None:
            state = pybullet.getLinkState(self._robot, self._tip_link,
                                          computeForwardKinematics=True,
                                          physicsClientId=self._client)
            # Index 0/1 is the inertial frame, which the URDF puts on the tip's link frame,
            # in double precision (index 4/5, the link frame, is stored in single precision).
            self._tip_state = (state[0], pybullet.getMatrixFromQuaternion(state[1]))
        return self._tip_state

    def contacts(self) -> list[Contact]:
        """The needle's contacts with the eye wall, the retina and the trocar, by PyBullet's
        collision detection: the needle's shaft (eyerobot_sim.world.needle_probe, placed
        on the ground-truth tip pose, bent in realistic) against each body's surface; for
        each body touched, the deepest point, with PyBullet's penetration distance as
        the depth [m]."""
        T = self.tip_pose()
        # In the eye as it is: an eye moved by s is the needle moved by -s in the scene's.
        centre = T[:3, 3] - T[:3, 2] * (self.model.needle_length / 2) - self._eye_shift
        pybullet.resetBasePositionAndOrientation(
            self.needle_probe, centre.tolist(), quaternion_from_rotation(T[:3, :3]).tolist(),
            physicsClientId=self._client)
        found = []
        for name, body in self.contact_bodies.items():
            points = [p for p in pybullet.getClosestPoints(self.needle_probe, body, 0.0,
                                                           physicsClientId=self._client)
                      if p[8] < 0]
            if points:
                deepest = min(points, key=lambda p: p[8])
                found.append(Contact(name, np.array(deepest[5]), -float(deepest[8])))
        return found

    def geometric_contacts(self) -> list[Contact]:
        """The needle's contacts by the scene's geometry (eyerobot_kinematics.contacts) on
        its ground-truth pose: the cross-check of `contacts()`."""
        points = needle_points(self.tip_pose(), self.model) - self._eye_shift  # the eye moved
        return needle_contacts(points, self.scene, self.model.needle_diameter / 2)

    def retina_force(self) -> np.ndarray:
        """The retina's force on the needle (3,) [N], in base: the deepest retina contact
        of the shaft (`geometric_contacts`, in the eye as it is) times the retina's
        stiffness (physics.yaml), along the inner wall's normal into the eye; zero without
        one, and outside `realistic`. Reported only: the retina does not push the robot."""
        if self.fidelity != REALISTIC:
            return np.zeros(3)
        tip = self.tip_pose()[:3, 3]
        if math.dist(tip.tolist(), self._eye_centre) < self.scene.inner_radius - 1e-3:
            return np.zeros(3)  # the tip, the deepest point, is 1 mm off the wall: no touch
        touching = [c for c in self.geometric_contacts() if c.body == RETINA]
        if not touching:
            return np.zeros(3)
        inward = self.scene.eye_centre - touching[0].point  # in the scene's frame
        return inward / np.linalg.norm(inward) * (self.physics.retina_stiffness_npm *
                                                   touching[0].depth)

    def close(self) -> None:
        if self._client is not None and pybullet.isConnected(self._client):
            pybullet.disconnect(self._client)
        self._client = None

    def __enter__(self) -> 'EyeRobotSim':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
