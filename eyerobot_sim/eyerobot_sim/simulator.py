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
    clip_float,
    default_model,
    default_scene,
    joints_to_actuators,
    joints_to_actuators_floats,
    quaternion_from_rotation,
)
from eyerobot_kinematics.contacts import RETINA, Contact, needle_contacts, needle_points

from .bullet import pybullet
from .faults import EYE_MOVE, MOVES, SENSOR_FREEZE, SENSOR_JUMP, SLIP, STALL, Fault
from .needle import FREE, NeedleLoad, bent_pose_of, load_of, needle_load_values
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
# retina_force's bound on the shaft's points away from the retina holds with this margin
# [m]: a million times their rounding (1e-18 m at the eye's 12 mm).
OFF_RETINA_MARGIN_M = 1e-9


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
        # Once (apply runs every period): not fields of the model.
        object.__setattr__(self, '_noisy', any(self.noise_std))
        object.__setattr__(self, '_quantised', any(self.quantisation))

    def apply(self, positions, rng: np.random.Generator) -> np.ndarray:
        """The reading of true `positions` (6,), drawing the noise from `rng`."""
        return np.array(self.apply_floats(np.asarray(positions, dtype=float).tolist(), rng))

    def apply_floats(self, positions: list[float], rng: np.random.Generator) -> list[float]:
        """`apply` on six plain floats (the simulator reads its sensors every period):
        the same draws and the same arithmetic, value by value, as numpy's on arrays."""
        # No noise, no draw (the reading is the same: adding 0 * n changes no value).
        if self._noisy:
            noise = rng.standard_normal(6).tolist()
            measured = [p + b + n * s for p, b, n, s in
                        zip(positions, self.bias, noise, self.noise_std, strict=True)]
        else:
            measured = [p + b for p, b in zip(positions, self.bias, strict=True)]
        if not self._quantised:
            return measured
        return [_quantise(m, q) if q > 0 else m
                for m, q in zip(measured, self.quantisation, strict=True)]


def _rotated(v: list[float], rotation) -> list[float]:
    """`v` (3 floats) turned by `rotation` (3 floats: axis * angle [rad]), by Rodrigues'
    formula as bent_tip_pose turns the tip."""
    wx, wy, wz = rotation
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle == 0.0:
        return v
    kx, ky, kz = wx / angle, wy / angle, wz / angle
    c, s = math.cos(angle), math.sin(angle)
    along = (kx * v[0] + ky * v[1] + kz * v[2]) * (1.0 - c)
    return [v[0] * c + (ky * v[2] - kz * v[1]) * s + kx * along,
            v[1] * c + (kz * v[0] - kx * v[2]) * s + ky * along,
            v[2] * c + (kx * v[1] - ky * v[0]) * s + kz * along]


def _quantise(value: float, step: float) -> float:
    """`value` on the grid of `step` > 0 as numpy's np.round(value / step) * step: half
    to even (as Python's round), -0.0 for a small negative value."""
    ratio = value / step
    if not math.isfinite(ratio):
        return ratio * step
    return (round(ratio) or math.copysign(0.0, ratio)) * step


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
        # The scene's trocar axis and cos(retina_half_angle), and the needle's radius
        # [m], as plain floats (retina_force, every period).
        self._trocar_axis = self.scene.trocar_axis.tolist()
        self._retina_cosine = math.cos(self.scene.retina_half_angle)
        self._needle_radius = self.model.needle_diameter / 2
        self._effort_list = self._efforts.tolist()
        # The motors' settings of every dynamic step, once (the same lists each step).
        self._motor_gains = [1.0 if fidelity == REALISTIC else
                             self.physics.motor_position_gain] * 6
        self._zero_velocities, self._velocity_gains = [0.0] * 6, [1.0] * 6
        tau = self.physics.piezo.load_filter_s
        self._load_share = self.dt / (tau + self.dt)  # of a new load per step
        self._bending_stiffness = self.physics.needle.bending_stiffness_nm2  # E I [N m^2]
        self._trocar_stiffness = self.physics.trocar_stiffness_npm
        self._needle_length, self._eye_radius = self.model.needle_length, self.scene.eye_radius
        self._lower = self.model.actuator_lower.tolist()
        self._upper = self.model.actuator_upper.tolist()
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
        self._velocities = [0.0] * 6  # over the last step (None: not worked out yet)
        self._before = self._positions  # the drives before the last step
        self._steps = 0
        self._speed_limited = False
        self._rng = np.random.default_rng(self.sensor.seed)
        self._reading = None  # (steps, positions) of the last sensor reading
        self._load = None  # the needle in the trocar: needle_load_values' floats, or None
        self._needle = FREE  # its NeedleLoad, made when asked for (None: not yet)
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
        if type(actuators) is list and len(actuators) == 6 and \
                all(type(v) is float and math.isfinite(v) for v in actuators):
            values = actuators  # six finite floats: the node's every period
        else:
            a = as_float_array(actuators, (6,), 'actuators')
            if a.shape != (6,):
                raise ValueError(f'actuators must have shape (6,), got {a.shape}')
            values = a.tolist()
        # On plain floats (every period): np.clip's, to the bit (the bound on a tie).
        targets = [clip_float(v, low, high) for v, low, high in
                   zip(values, self._lower, self._upper, strict=True)]
        clamped = () if targets == values else tuple(
            name for name, before, after in zip(ACTUATOR_NAMES, values, targets, strict=True)
            if before != after)
        self._targets = targets
        return TargetResult(np.array(targets), clamped)

    def step(self, count: int = 1) -> None:
        """Advance `count` physics periods: drives move, the world steps. In `ideal` the
        world is kinematic: the drives move period by period and PyBullet, which has no
        dynamics to run there, is given the joints once, at the end (one call for the
        control period's physics steps; the poses and contacts are the same)."""
        ideal = self.fidelity == IDEAL
        for _ in range(count):
            if self._pending and self._pending[0].at_s <= self._steps * self.dt + 1e-12:
                self._start_faults()
            if self._moving:
                self._move_trocar_and_eye()
            self._tip_state = None  # the joints move: the tip pose is computed anew
            before = self._positions
            self._move_drives()
            self._before, self._velocities = before, None  # (_velocity_list)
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
            # min(max(error, -most), most) written out: at the limit, at + move.
            error = target - at
            if error > most:
                servo.append(at + most)
                limited = True
            elif error < -most:
                servo.append(at + -most)
                limited = True
            else:
                servo.append(target)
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
        pybullet.setJointMotorControlArray(
            self._robot, self._joint_indices, pybullet.POSITION_CONTROL,
            targetPositions=q, targetVelocities=self._zero_velocities,
            forces=self._effort_list, positionGains=self._motor_gains,
            velocityGains=self._velocity_gains, physicsClientId=self._client)
        if self._load is not None:  # in the trocar
            pybullet.applyExternalForce(self._robot, self._needle_link, self._load[0],
                                        self._rcm, pybullet.WORLD_FRAME,
                                        physicsClientId=self._client)

    def _read_joints(self) -> None:
        """The joints as PyBullet has them; the motors' efforts as the actuators' loads."""
        states = pybullet.getJointStates(self._robot, self._joint_indices,
                                         physicsClientId=self._client)
        positions, _, _, effort = zip(*states, strict=True)
        self._true = a = joints_to_actuators_floats(positions, self._spacing)
        # Virtual work, F_a = J^T tau with J = dq/da (q1 = atan((L2 - L1)/d), q0 = L2; q3 =
        # atan((L3 - L4)/d), q2 = L4): the load on an actuator is minus the effort it makes.
        d = self._spacing
        c1 = d / (d * d + (a[1] - a[0]) * (a[1] - a[0]))
        c3 = d / (d * d + (a[2] - a[3]) * (a[2] - a[3]))
        self._efforts_now = [effort[1] * c1, -(effort[0] + effort[1] * c1),
                             -(effort[3] * c3), -(effort[2] - effort[3] * c3), -effort[4],
                             -effort[5]]
        # The drives feel the load averaged over load_filter_s (physics.yaml, docs/physics.md).
        share = self._load_share
        self._loads = [load + (now - load) * share
                       for load, now in zip(self._loads, self._efforts_now, strict=True)]

    def _update_needle(self) -> None:
        if self.fidelity != REALISTIC:
            return
        tip, m = self._tip_link_state()
        c = self._eye_centre
        inside = math.sqrt((tip[0] - c[0]) ** 2 + (tip[1] - c[1]) ** 2 + (tip[2] - c[2]) ** 2) \
            < self._eye_radius
        self._load = needle_load_values(
            tip, (m[2], m[5], m[8]), self._needle_length, self._rcm,
            self._bending_stiffness, self._trocar_stiffness, inside)
        self._needle = None  # made from _load when asked for

    @property
    def needle(self) -> NeedleLoad:
        """The needle's state in the trocar (FREE outside it), after the last step."""
        if self._needle is None:
            self._needle = FREE if self._load is None else load_of(self._load)
        return self._needle

    def needle_vectors(self) -> tuple[list[float], list[float]]:
        """needle.force_n and needle.tip_deflection_m as plain floats (3 each; zeros
        outside the trocar)."""
        if self._load is None:
            return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        return list(self._load[0]), list(self._load[1])

    def trocar_force_n(self) -> float:
        """The magnitude of the trocar's force on the needle [N]: needle.force_magnitude_n,
        on plain floats (the force-sensing tool's reading, every period)."""
        if self._load is None:
            return 0.0
        fx, fy, fz = self._load[0]
        return math.sqrt(fx * fx + fy * fy + fz * fz)

    def _joint_rates(self) -> list[float]:
        # q1 = atan((L2 - L1)/d): dq1 = d (dL2 - dL1) / (d^2 + (L2 - L1)^2); q3 likewise.
        a, v, d = self._positions, self._velocity_list(), self._spacing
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

    def _velocity_list(self) -> list[float]:
        """The drives' velocities over the last step (6 floats), worked out when first
        asked for after it."""
        if self._velocities is None:
            self._velocities = [(p - b) / self.dt for p, b in
                                zip(self._positions, self._before, strict=True)]
        return self._velocities

    def actuator_velocities(self) -> np.ndarray:
        """True actuator velocities (6,) over the last step [m/s, rad/s]."""
        return np.array(self._velocity_list())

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
                true = self._own_sensor.apply_floats(true, self._own_rng)
            reading = self.sensor.apply_floats(true, self._rng)
            if self.faults:
                self._sensor_faults(reading, at)
            self._reading = (at, reading)
        return np.array(self._reading[1])

    def _sensor_faults(self, reading: list[float], at: int) -> None:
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
        the trocar's force in realistic (needle.bent_tip_pose, to the bit)."""
        if self._load is None:
            return self.rigid_tip_pose()
        position, matrix = self._tip_link_state()
        return bent_pose_of(position, matrix, self._load)

    def rigid_tip_pose(self) -> np.ndarray:
        """T_base_tip (4, 4) of the unbent needle on the robot's joints, from PyBullet."""
        p, m = self._tip_link_state()
        return np.array([[m[0], m[1], m[2], p[0]], [m[3], m[4], m[5], p[1]],
                         [m[6], m[7], m[8], p[2]], [0.0, 0.0, 0.0, 1.0]])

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
        force = self._retina_force()
        return np.zeros(3) if force is None else force

    def retina_force_n(self) -> float:
        """The magnitude of `retina_force()` [N] (the force-sensing tool's tip reading)."""
        force = self._retina_force()
        return 0.0 if force is None else float(np.linalg.norm(force))

    def _retina_force(self) -> np.ndarray | None:
        """`retina_force()`, None for zero."""
        if self.fidelity != REALISTIC:
            return None
        tip = self._tip_position()
        if math.dist(tip, self._eye_centre) < self.scene.inner_radius - 1e-3:
            return None  # the tip, the deepest point, is 1 mm off the wall: no touch
        if self._shaft_off_the_retina(tip):
            return None  # (without sampling the shaft, as geometric_contacts does)
        touching = [c for c in self.geometric_contacts() if c.body == RETINA]
        if not touching:
            return None
        inward = self.scene.eye_centre - touching[0].point  # in the scene's frame
        return inward / np.linalg.norm(inward) * (self.physics.retina_stiffness_npm *
                                                   touching[0].depth)

    def _tip_position(self) -> list[float]:
        """The true tip's position (3 floats) [m]: tip_pose()[:3, 3], on plain floats."""
        position, _ = self._tip_link_state()
        if self._load is None:
            return list(position)
        deflection = self._load[1]
        return [p + d for p, d in zip(position, deflection, strict=True)]

    def _shaft_off_the_retina(self, tip: list[float]) -> bool:
        """True if no point of the needle's shaft (the bent needle's tip at `tip`, back
        along its axis for its length) lies in the retina's part of the wall, where
        geometric_contacts would find a retina contact: the shaft's points within
        eye_radius + r of the eye's centre (r the needle's radius; the others are beyond
        the wall) all too far from the posterior pole's side. A bound on the whole shaft,
        so on its sampled points too, with a margin (OFF_RETINA_MARGIN_M) far wider than
        their rounding; False: maybe, sample the shaft."""
        margin, length = OFF_RETINA_MARGIN_M, self.model.needle_length
        _, m = self._tip_link_state()
        z = [m[2], m[5], m[8]]  # the rigid needle's axis
        if self._load is not None:
            z = _rotated(z, self._load[2])  # the bent tip's
        c, u = self._eye_centre, self._trocar_axis
        w = [t - e for t, e in zip(tip, c, strict=True)]  # the eye's centre to the tip
        zz = z[0] * z[0] + z[1] * z[1] + z[2] * z[2]
        wz = w[0] * z[0] + w[1] * z[1] + w[2] * z[2]
        ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        # The points tip - s z, 0 <= s <= length: |w - s z|^2 < reach^2 between two roots.
        reach = self.scene.eye_radius + self._needle_radius + margin
        discriminant = wz * wz - zz * (ww - reach * reach)
        if discriminant <= 0.0:
            return True  # the needle's line misses the eye
        root = math.sqrt(discriminant)
        first, last = max(0.0, (wz - root) / zz), min(length, (wz + root) / zz)
        if first > last:
            return True  # the shaft ends before the eye or starts beyond it
        # Seen from the centre, a point d from it is on the retina's side when its offset
        # along the trocar axis u is at least cos(retina_half_angle) d; in the wall d lies
        # between inner_radius - r and eye_radius + r. The offset is linear in s: its
        # largest on [first, last] is at one end.
        wu = w[0] * u[0] + w[1] * u[1] + w[2] * u[2]
        zu = z[0] * u[0] + z[1] * u[1] + z[2] * u[2]
        largest = max(wu - first * zu, wu - last * zu)
        cosine = self._retina_cosine
        least = cosine * (reach if cosine < 0 else
                          self.scene.inner_radius - self._needle_radius - margin)
        return largest < least - margin

    def close(self) -> None:
        if self._client is not None and pybullet.isConnected(self._client):
            pybullet.disconnect(self._client)
        self._client = None

    def __enter__(self) -> 'EyeRobotSim':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
