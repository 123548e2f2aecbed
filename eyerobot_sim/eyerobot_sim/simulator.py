"""The simulator core: the eye robot in a PyBullet world, with no ROS.

The robot is exposed like hardware: `set_targets(a)` takes all six actuator
set-points at once, `step()` advances the world by one physics period, and
`measured_positions()` reads the actuators through the sensor model. How the
actuators and the needle behave is the `fidelity` (docs/physics.md):

- `ideal`: each actuator is an ideal position servo with its travel and speed
  limits (each physics step it moves towards its target by at most max_speed * dt);
  the joints are set to follow, so the tip is exactly forward(actuators_to_joints(a)).
- `dynamic`: PyBullet's dynamics with gravity and the links' masses; the joints are
  driven by PyBullet's position motors (gain and force limits of physics.yaml) towards
  the speed-limited targets: the analogue of V-REP's joint position controllers.
- `realistic`: dynamic, with the linear actuators as stick-slip piezo positioners
  (eyerobot_sim.piezo: whole steps, a fine mode, steps that shrink under the axial
  load the motors feel, slip beyond the holding force), the needle bending in the
  spring trocar (eyerobot_sim.needle: the trocar force acts on the needle, the tip is
  the bent needle's), and the sensors' own noise, quantisation and latency on top of
  the sensor model.

Contacts of the needle with the eye wall, the retina and the trocar come from
PyBullet's own collision detection (`contacts()`: the needle's collision shapes
against meshes of the eye's surfaces and the cannula's bore, which take part in
no dynamics), and are cross-checked by the geometric check of
eyerobot_kinematics.contacts on the needle's ground-truth pose
(`geometric_contacts()`).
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
    as_float_array,
    default_model,
    default_scene,
    joints_to_actuators,
    quaternion_from_rotation,
)
from eyerobot_kinematics.contacts import Contact, needle_contacts, needle_points

from .bullet import pybullet
from .needle import FREE, NeedleLoad, bent_tip_pose, needle_load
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

    def apply(self, positions: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        measured = positions + np.asarray(self.bias) + \
            rng.standard_normal(6) * np.asarray(self.noise_std)
        step = np.asarray(self.quantisation)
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
                 physics: PhysicsModel | None = None):
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz > 0):
            raise ValueError(f'physics_rate_hz must be > 0, got {physics_rate_hz}')
        if fidelity not in FIDELITIES:
            raise ValueError(f'fidelity must be one of {FIDELITIES}, got {fidelity!r}')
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
        self._speed_step = self.model.actuator_max_speed * self.dt  # [m or rad] per step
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
        self._positions = a.copy()      # where the drives are (ideal: the actuators)
        self._targets = a.copy()
        self._velocities = np.zeros(6)
        self._steps = 0
        self._speed_limited = False
        self._rng = np.random.default_rng(self.sensor.seed)
        self._reading = None  # (steps, positions) of the last sensor reading
        self.needle = FREE
        self.efforts = np.zeros(6)      # axial loads on the actuators, this step [N, N m]
        self.loads = np.zeros(6)        # ... averaged as the drives feel them
        self.stalled = np.zeros(6, dtype=bool)   # in the last physics step, per actuator
        self.slipped = np.zeros(6, dtype=bool)
        self.stalled_steps = 0  # physics steps with an actuator stalled, since the reset
        self.slipped_steps = 0  # ... with an actuator slipping
        self._piezo = StickSlipActuators(self.physics.piezo,
                                         self.model.actuator_max_speed[LINEAR], a[LINEAR],
                                         seed=self.sensor.seed) \
            if self.fidelity == REALISTIC else None
        if self._own_sensor is not None:
            self._own_rng = np.random.default_rng(self._own_sensor.seed)
        q = actuators_to_joints(a, self.model)
        self._rigid_tip = None
        for index, value in zip(self._joint_indices, q, strict=True):
            pybullet.resetJointState(self._robot, index, value, 0.0,
                                     physicsClientId=self._client)
        self._true = a.copy()           # the actuators as the robot's joints have them
        self._history = deque([a.copy()], maxlen=self._latency_steps + 1)
        self._update_needle()

    def set_targets(self, actuators) -> TargetResult:
        """Set all six actuator targets at once; targets beyond the travel are clamped."""
        a = as_float_array(actuators, (6,), 'actuators')
        if a.shape != (6,):
            raise ValueError(f'actuators must have shape (6,), got {a.shape}')
        clamped_values = np.clip(a, self.model.actuator_lower, self.model.actuator_upper)
        clamped = tuple(name for name, before, after in
                        zip(ACTUATOR_NAMES, a, clamped_values, strict=True) if before != after)
        self._targets = clamped_values
        return TargetResult(clamped_values.copy(), clamped)

    def step(self, count: int = 1) -> None:
        """Advance `count` physics periods: drives move, the world steps."""
        for _ in range(count):
            self._rigid_tip = None  # the joints move: the tip pose is computed anew
            before = self._positions
            self._move_drives()
            self._velocities = (self._positions - before) / self.dt
            if self.fidelity == IDEAL:
                pybullet.stepSimulation(physicsClientId=self._client)
                self._apply_joints()
                self._true = self._positions.copy()
            else:
                self._drive_joints()
                pybullet.stepSimulation(physicsClientId=self._client)
                self._read_joints()
            self._update_needle()
            self._history.append(self._true)
            self._steps += 1

    def advance(self, duration_s: float) -> int:
        """Step for `duration_s` (rounded to whole physics periods, at least one)."""
        count = max(1, round(duration_s / self.dt))
        self.step(count)
        return count

    def _move_drives(self) -> None:
        """The drives towards their targets: speed-limited servos, or (realistic) the
        piezo positioners for L1..L5 under the loads of the last step."""
        error = self._targets - self._positions
        move = np.clip(error, -self._speed_step, self._speed_step)
        self._speed_limited = bool(np.any(move != error))
        servo = np.where(move == error, self._targets, self._positions + move)
        if self._piezo is not None:
            report = self._piezo.step(self._targets[LINEAR], self.dt, self.loads[LINEAR])
            servo[LINEAR] = self._piezo.positions
            self.stalled[LINEAR], self.slipped[LINEAR] = report.stalled, report.slipped
            self.stalled_steps += bool(report.stalled.any())
            self.slipped_steps += bool(report.slipped.any())
        self._positions = servo

    def _apply_joints(self) -> None:
        q = actuators_to_joints(self._positions, self.model)
        qd = self._joint_rates(q)
        for index, value, rate in zip(self._joint_indices, q, qd, strict=True):
            pybullet.resetJointState(self._robot, index, value, rate,
                                     physicsClientId=self._client)

    def _drive_joints(self) -> None:
        """The joints' position motors towards the drives, within their force limits; in
        realistic, the trocar's force on the needle too."""
        # No velocity feed-forward: the motor's velocity is kp * (q_target - q) / dt, a
        # first-order lag of dt / kp that never overshoots. In realistic kp = 1: the joints
        # are the piezo sliders, they follow them within the period.
        q = actuators_to_joints(self._positions, self.model)
        gain = 1.0 if self.fidelity == REALISTIC else self.physics.motor_position_gain
        pybullet.setJointMotorControlArray(
            self._robot, self._joint_indices, pybullet.POSITION_CONTROL,
            targetPositions=q.tolist(), targetVelocities=[0.0] * 6,
            forces=self._efforts.tolist(), positionGains=[gain] * 6,
            velocityGains=[1.0] * 6, physicsClientId=self._client)
        if self.needle.in_trocar:
            pybullet.applyExternalForce(self._robot, self._needle_link,
                                        self.needle.force_n.tolist(),
                                        self.scene.rcm_point.tolist(), pybullet.WORLD_FRAME,
                                        physicsClientId=self._client)

    def _read_joints(self) -> None:
        """The joints as PyBullet has them; the motors' efforts as the actuators' loads."""
        states = pybullet.getJointStates(self._robot, self._joint_indices,
                                         physicsClientId=self._client)
        q = np.array([s[0] for s in states])
        effort = np.array([s[3] for s in states])
        self._true = joints_to_actuators(q, self.model)
        # Virtual work, F_a = J^T tau with J = dq/da (q1 = atan((L2 - L1)/d), q0 = L2; q3 =
        # atan((L3 - L4)/d), q2 = L4): the load on an actuator is minus the effort it makes.
        a, d = self._true, self.model.pcjm_spacing
        c1 = d / (d * d + (a[1] - a[0]) ** 2)
        c3 = d / (d * d + (a[2] - a[3]) ** 2)
        self.efforts = -np.array([-effort[1] * c1, effort[0] + effort[1] * c1,
                                  effort[3] * c3, effort[2] - effort[3] * c3, effort[4],
                                  effort[5]])
        # The drives feel the load averaged over load_filter_s (physics.yaml, docs/physics.md).
        tau = self.physics.piezo.load_filter_s
        self.loads = self.loads + (self.efforts - self.loads) * (self.dt / (tau + self.dt))

    def _update_needle(self) -> None:
        if self.fidelity != REALISTIC:
            return
        T = self.rigid_tip_pose()
        inside = self.scene.distance_from_centre(T[:3, 3]) < self.scene.eye_radius
        self.needle: NeedleLoad = needle_load(T, self.model.needle_length,
                                              self.scene.rcm_point, self.physics.needle,
                                              self.physics.trocar_stiffness_npm, inside)

    def _joint_rates(self, q: np.ndarray) -> np.ndarray:
        # q1 = atan((L2 - L1)/d): dq1 = d (dL2 - dL1) / (d^2 + (L2 - L1)^2); q3 likewise.
        a, v, d = self._positions, self._velocities, self.model.pcjm_spacing
        return np.array([v[1], d * (v[1] - v[0]) / (d * d + (a[1] - a[0]) ** 2), v[3],
                         d * (v[2] - v[3]) / (d * d + (a[2] - a[3]) ** 2), v[4], v[5]])

    @property
    def targets(self) -> np.ndarray:
        return self._targets.copy()

    @property
    def speed_limited(self) -> bool:
        """True if the last physics step moved some actuator at its speed limit."""
        return self._speed_limited

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (6,) [m, rad] (ground truth: as the joints are)."""
        return self._true.copy()

    def actuator_velocities(self) -> np.ndarray:
        """True actuator velocities (6,) over the last step [m/s, rad/s]."""
        return self._velocities.copy()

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
            self._reading = (at, self.sensor.apply(true, self._rng))
        return self._reading[1].copy()

    def tip_pose(self) -> np.ndarray:
        """Ground-truth T_base_tip (4, 4): the rigid needle's tip from PyBullet, bent by
        the trocar's force in realistic."""
        T = self.rigid_tip_pose()
        return bent_tip_pose(T, self.needle) if self.needle.in_trocar else T

    def rigid_tip_pose(self) -> np.ndarray:
        """T_base_tip (4, 4) of the unbent needle on the robot's joints, from PyBullet."""
        if self._rigid_tip is None:  # once per state (realistic reads it every step)
            state = pybullet.getLinkState(self._robot, self._tip_link,
                                          computeForwardKinematics=True,
                                          physicsClientId=self._client)
            T = np.eye(4)
            # Index 0/1 is the inertial frame, which the URDF puts on the tip's link frame,
            # in double precision (index 4/5, the link frame, is stored in single precision).
            T[:3, :3] = np.reshape(pybullet.getMatrixFromQuaternion(state[1]), (3, 3))
            T[:3, 3] = state[0]
            self._rigid_tip = T
        return self._rigid_tip.copy()

    def contacts(self) -> list[Contact]:
        """The needle's contacts with the eye wall, the retina and the trocar, by PyBullet's
        collision detection: the needle's shaft (eyerobot_sim.world.needle_probe, placed
        on the ground-truth tip pose, bent in realistic) against each body's surface; for
        each body touched, the deepest point, with PyBullet's penetration distance as
        the depth [m]."""
        T = self.tip_pose()
        centre = T[:3, 3] - T[:3, 2] * (self.model.needle_length / 2)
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
        points = needle_points(self.tip_pose(), self.model)
        return needle_contacts(points, self.scene, self.model.needle_diameter / 2)

    def close(self) -> None:
        if self._client is not None and pybullet.isConnected(self._client):
            pybullet.disconnect(self._client)
        self._client = None

    def __enter__(self) -> 'EyeRobotSim':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
