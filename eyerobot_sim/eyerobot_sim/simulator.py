"""The simulator core: the eye robot in a PyBullet world, with no ROS.

The robot is exposed like hardware: `set_targets(a)` takes all six actuator
set-points at once, `step()` advances the world by one physics period, and
`measured_positions()` reads the actuators through the sensor model. The
actuators are ideal position servos with their travel and speed limits: each
physics step an actuator moves towards its target by at most max_speed * dt; a
target beyond the travel is clamped to it and flagged. The robot's joints follow
the actuators through the PCJM maps, so the tip pose PyBullet reports is
forward(actuators_to_joints(a)).

Contacts of the needle with the eye wall, the retina and the trocar are worked
out from the scene geometry and the needle's ground-truth pose by
eyerobot_kinematics.contacts (the eye is a hollow shell with a hole for the
trocar, which PyBullet's collision shapes do not model well at this scale).
"""

import math
from dataclasses import dataclass, field

import numpy as np
import pybullet

from eyerobot_kinematics import (
    ACTUATOR_NAMES,
    RobotModel,
    Scene,
    actuators_to_joints,
    as_float_array,
    default_model,
    default_scene,
    joints_to_actuators,
)
from eyerobot_kinematics.contacts import Contact, needle_contacts, needle_points
from eyerobot_kinematics.transforms import rotation_from_quaternion

from .world import add_scene_bodies, load_robot

DEFAULT_PHYSICS_RATE_HZ = 1000.0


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
                 sensor: SensorModel | None = None, gui: bool = False,
                 initial_actuators=None):
        if not (math.isfinite(physics_rate_hz) and physics_rate_hz > 0):
            raise ValueError(f'physics_rate_hz must be > 0, got {physics_rate_hz}')
        self.model = model or default_model()
        self.scene = scene or default_scene()
        self.sensor = sensor or SensorModel()
        self.dt = 1.0 / physics_rate_hz  # [s], the one physics period
        self._client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        try:
            self._setup_world()
        except Exception:
            pybullet.disconnect(self._client)
            raise
        self._speed_step = self.model.actuator_max_speed * self.dt  # [m or rad] per step
        self.reset(initial_actuators)

    def _setup_world(self) -> None:
        c = self._client
        pybullet.resetSimulation(physicsClientId=c)
        pybullet.setTimeStep(self.dt, physicsClientId=c)
        pybullet.setGravity(0, 0, -9.81, physicsClientId=c)
        self._robot, self._joint_indices = load_robot(c, self.model)
        self._tip_link = next(  # a fixed joint's index is its child link's index
            i for i in range(pybullet.getNumJoints(self._robot, physicsClientId=c))
            if pybullet.getJointInfo(self._robot, i, physicsClientId=c)[1] == b'tip_joint')
        # The actuators drive the joints kinematically; no motor or gravity may move them.
        for index in self._joint_indices:
            pybullet.setJointMotorControl2(self._robot, index, pybullet.VELOCITY_CONTROL,
                                           force=0.0, physicsClientId=c)
        self.scene_bodies = add_scene_bodies(c, self.scene)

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
        self._positions = a.copy()
        self._targets = a.copy()
        self._velocities = np.zeros(6)
        self._steps = 0
        self._speed_limited = False
        self._rng = np.random.default_rng(self.sensor.seed)
        self._apply_joints()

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
        """Advance `count` physics periods: servos move, the world steps."""
        for _ in range(count):
            error = self._targets - self._positions
            move = np.clip(error, -self._speed_step, self._speed_step)
            self._speed_limited = bool(np.any(move != error))
            self._positions = np.where(move == error, self._targets, self._positions + move)
            self._velocities = move / self.dt
            pybullet.stepSimulation(physicsClientId=self._client)
            self._apply_joints()
            self._steps += 1

    def advance(self, duration_s: float) -> int:
        """Step for `duration_s` (rounded to whole physics periods, at least one)."""
        count = max(1, round(duration_s / self.dt))
        self.step(count)
        return count

    def _apply_joints(self) -> None:
        q = actuators_to_joints(self._positions, self.model)
        qd = self._joint_rates(q)
        for index, value, rate in zip(self._joint_indices, q, qd, strict=True):
            pybullet.resetJointState(self._robot, index, value, rate,
                                     physicsClientId=self._client)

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
        """True actuator positions (6,) [m, rad] (ground truth)."""
        return self._positions.copy()

    def actuator_velocities(self) -> np.ndarray:
        """True actuator velocities (6,) over the last step [m/s, rad/s]."""
        return self._velocities.copy()

    def measured_positions(self) -> np.ndarray:
        """Actuator positions as the sensors read them (sensor model applied)."""
        return self.sensor.apply(self._positions, self._rng)

    def tip_pose(self) -> np.ndarray:
        """Ground-truth T_base_tip (4, 4) from PyBullet."""
        state = pybullet.getLinkState(self._robot, self._tip_link, computeForwardKinematics=True,
                                      physicsClientId=self._client)
        T = np.eye(4)
        # Index 0/1 is the inertial frame, which the URDF puts on the link frame, in double
        # precision (index 4/5, the link frame, is stored in single precision).
        T[:3, :3] = rotation_from_quaternion(state[1])
        T[:3, 3] = state[0]
        return T

    def contacts(self) -> list[Contact]:
        """The needle's contacts with the eye wall, the retina and the trocar, from its
        ground-truth pose."""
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
