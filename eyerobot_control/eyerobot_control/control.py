"""The controller core: the sample handshake, the states and holds, the watches and the
set-points' pacing, with no ROS, driven one control period at a time.

The control law (`law`) is a plug-in (`laws`): `rcm` (default: the tip on the path
with the needle line through the trocar's RCM point), the seed's `jacobian` and
`delta_ik` (section VII), or another package's. Set-points move towards the goal within
the tip's and the actuators' speed limits and never leave the actuator limits; a bad
delta is refused, a fault latches until `resume`. The laws, refusals, faults and timing:
docs/guides/control.md; design: docs/architecture.md.
"""

import math
import re
from collections import deque
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from eyerobot_kinematics import (
    ACTUATOR_NAMES,
    InvalidInput,
    RobotModel,
    Scene,
    UnreachableTarget,
    actuators_to_joints,
    default_model,
    forward,
    joints_to_actuators,
    limit_violations,
    rcm_error,
    within_limits,
)
from eyerobot_kinematics.contacts import RETINA, contacts_at

from . import laws
from .laws import DELTA_IK, JACOBIAN, RCM  # noqa: F401 (the laws' names, as before)

# How long a period lasts. `lockstep`: control_period_s, always (the simulator advances
# one period per set-point, and time waits while nothing is sent). `realtime`: as long
# as the measured state's time advanced since the last period, at most CATCH_UP_PERIODS
# periods.
LOCKSTEP, REALTIME = 'lockstep', 'realtime'
TIMINGS = (LOCKSTEP, REALTIME)
# In realtime a late period moves at most as far as this many periods would. The
# set-point it sends is followed during the next period, which is one period long when
# the loop is on time: a late loop slows the robot down and never asks the actuators for
# more than actuator_speed_share of their speed (why 1: docs/guides/control.md, "Real
# time").
CATCH_UP_PERIODS = 1.0
# In realtime the set-points move each actuator at most 1 / LATE_SET_POINTS of
# actuator_speed_share of its top speed: a set-point late by a period reaches the simulator
# together with the next one, which it takes, so the actuators are asked for two periods'
# motion in one; at half the share that is still what they follow exactly (the piezos up
# to 0.6 of their top speed), and the needle stays on the RCM; at the full share the
# actuators of a PCJM would lag by different amounts and tilt the needle off it
# (eyerobot_control/test/test_control_timing.py).
LATE_SET_POINTS = 2.0
# In realtime the set-point may lead the measured actuators by at most this many periods'
# motion (at the speed above): a period's step is shrunk to keep it, and a period moves
# nothing while the set-point sent last leads by more. On time it leads by two or three
# (the state read is a period old, the piezos move in whole steps: no period of the
# tests' traces on time shrinks); more means that set-points came late or the robot fell
# behind, and steps sent on top would pile up into one jump when they all arrive.
MAX_LEAD_PERIODS = 3.0
# A gap between two periods longer than this many periods counts as missed periods
# (round(gap / period) - 1 of them).
MISSED_AFTER_PERIODS = 1.5


# The status codes, owned by this core (which imports no ROS) and sent as they are: the
# values of eyerobot_msgs' constants (a test proves that each equals its message's).
class State(IntEnum):
    """What the controller is doing: ControllerStatus.state."""

    IDLE = 0      # no task; holding the set-point
    ENTERING = 1  # running the trocar entry plan
    TRACKING = 2  # following path samples or manual deltas
    HOLDING = 3   # on request, after a refusal, or on stale state
    DONE = 4      # the last path sample was reached
    FAULT = 5     # cannot go on without an operator
    RETRACTING = 6  # running the way out of the eye (the entry in reverse)


class Event(IntEnum):
    """How the last delta ended: ControllerStatus.event (EVENT_*)."""

    NONE = 0
    REACHED = 1
    REFUSED = 2


class Source(IntEnum):
    """Where a delta came from: TaskDelta.source (SOURCE_*)."""

    PLANNER = 0
    MANUAL = 1

# Measured actuators this far from the set-point after a loss of state mean the robot
# moved meanwhile [m or rad].
JUMP_TOLERANCE = 1e-5
# What a fault's text says of the actuator that trails most is read off the last this
# many fresh states (20 ms at 2 ms periods): whether it stood while its set-point moved
# (blocked), moved away from its set-point (slipping) or only trails.
DIAGNOSIS_STATES = 10


# Tuning at run time (Controller.reconfigure). A new value of these needs a restart: the
# period is the simulator's (lockstep pairs one servo_jp with one of its periods), and the
# timing decides how the node subscribes to the measured state.
RESTART_FIELDS = ('control_period_s', 'timing')
# These are taken only at rest (IDLE, HOLDING with no move by hand, DONE, FAULT): a new law
# or a new sensor offset mid-motion changes the set-point's course within one period.
AT_REST_FIELDS = ('law', 'measurement_offset')
WAITS_FOR_REST = 'waits for the next rest (IDLE, HOLDING, DONE or FAULT)'


@dataclass(frozen=True)
class ControllerConfig:
    """The controller's parameters, checked once (SI units)."""

    law: str = RCM  # the control law's name (eyerobot_control.laws)
    control_period_s: float = 0.001
    max_tip_speed_mps: float = 1e-3
    reach_tolerance_m: float = 1e-6
    max_delta_m: float = 10e-3  # the first delta goes from the entry point to sample 0
    # A manual move's own limit: a jog inside a 24 mm eye is a small step [m].
    max_manual_delta_m: float = 1e-3
    jacobian_gain_per_s: float = 200.0
    # The set-points move each actuator at most at this share of its max speed (robot.yaml),
    # so that the realistic robot's actuators keep up with them (docs/physics.md).
    actuator_speed_share: float = 0.6
    request_timeout_s: float = 0.2
    state_timeout_s: float = 0.5
    # When the stale state comes back where it was left: go on by itself (True) or hold
    # until resume (False). In lockstep nothing moves while the state is late.
    resume_on_fresh_state: bool = False
    # A stall: an actuator more than stall_tolerance_m (rad for R6) from its set-point
    # for stall_time_s. Assumed: the realistic piezos trail by <= 7 um (speed share 0.6
    # of 5 mm/s times 2 ms latency, plus a 1 um step).
    stall_tolerance_m: float = 50e-6
    stall_time_s: float = 0.05
    # Faults in task space, each 0 = off. The measured needle line's distance from the RCM
    # beyond max_rcm_error_m (law rcm, the tip inside the eye: the needle levers at the
    # trocar) and the measured tip's distance from its set-point beyond max_tip_error_m
    # (inside the eye, not entering or retracting) stop the robot. Assumed: 50 um, ten
    # times what the realistic robot trails its set-point by while tracing (4-6 um, with
    # 0.08 um off the RCM: eyerobot_bringup/test/test_fault_detection.py).
    max_rcm_error_m: float = 50e-6
    max_tip_error_m: float = 50e-6
    # The needle's force on the trocar as the force-sensing tool reads it
    # (sim/trocar_force) beyond this stops the robot [N]; 0 = off. The run's default limit
    # (the demo's --max-trocar-force-mn).
    max_trocar_force_n: float = 7.5e-3
    # The retina's force on the tip as the force-sensing tool reads it (sim/tip_force)
    # beyond this is the needle touching the retina: stop [N]; 0 = off. Assumed: 0.25 mN,
    # of the order of force-sensing micro-tools' resolution (31 um of indentation at the
    # simulator's 8 N/m retina).
    max_tip_force_n: float = 0.25e-3
    # A position sensor that reads exactly the same for freeze_periods fresh states while
    # its actuator's set-point moved by more than freeze_motion_m [m, rad] is frozen (or
    # its actuator blocked, which a sensor without noise cannot tell apart); 0 = off.
    # Assumed: 10 periods; the realistic sensors' noise (3 nm) makes two equal readings of
    # one actuator a matter of chance, ten in a row never.
    freeze_periods: int = 10
    freeze_motion_m: float = 2e-6
    # A reading that changes between two states by more than its actuator's top speed
    # allows in the time between them, plus sensor_jump_m [m, rad], is a sensor jump;
    # 0 = off. Assumed: 10 um, a thousand times the realistic sensors' noise.
    sensor_jump_m: float = 10e-6
    # Added to each measured actuator position before use: corrects a known sensor
    # offset (calibration) [m, rad].
    measurement_offset: tuple[float, ...] = (0.0,) * 6
    # Time constant of a first-order low-pass on the measured actuators [s]; 0 = none.
    # Against sensor noise: it only feeds the reach check and the status, never the
    # set-points (they integrate from the last set-point).
    measurement_filter_s: float = 0.0
    # How long a period lasts: 'lockstep' (control_period_s) or 'realtime' (the measured
    # state's time since the last period, at most CATCH_UP_PERIODS periods).
    timing: str = LOCKSTEP

    def __post_init__(self):
        if self.law not in laws.laws():
            raise ValueError(f'law must be one of {laws.law_names()}, got {self.law!r}')
        if self.timing not in TIMINGS:
            raise ValueError(f'timing must be one of {TIMINGS}, got {self.timing!r}')
        positive = ('control_period_s', 'max_tip_speed_mps', 'reach_tolerance_m',
                    'max_delta_m', 'max_manual_delta_m', 'jacobian_gain_per_s', 'request_timeout_s',
                    'state_timeout_s', 'stall_tolerance_m', 'stall_time_s')
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
        for name in ('measurement_filter_s', 'max_rcm_error_m', 'max_tip_error_m',
                     'max_trocar_force_n', 'max_tip_force_n', 'freeze_motion_m',
                     'sensor_jump_m'):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f'{name} must be a finite number >= 0 (0: off), '
                                 f'got {value!r}')
        if not (isinstance(self.freeze_periods, int) and self.freeze_periods >= 0):
            raise ValueError(f'freeze_periods must be a whole number >= 0 (0: off), '
                             f'got {self.freeze_periods!r}')
        if not (math.isfinite(self.actuator_speed_share) and 0 < self.actuator_speed_share <= 1):
            raise ValueError('actuator_speed_share must be in (0, 1]')
        if self.jacobian_gain_per_s * self.control_period_s > 1.0:
            raise ValueError('jacobian_gain_per_s * control_period_s must be <= 1 (stability)')
        offset = tuple(float(v) for v in self.measurement_offset)
        if len(offset) != 6 or not all(math.isfinite(v) for v in offset):
            raise ValueError('measurement_offset needs 6 finite values')
        object.__setattr__(self, 'measurement_offset', offset)


@dataclass
class Command:
    """A delta being executed: where it came from and where it goes."""

    index: int
    source: int
    goal: np.ndarray  # tip target in base [m]
    last: bool = False  # the path's last sample


@dataclass
class StepOutput:
    """What one control period produced, for the node to publish."""

    actuators: np.ndarray | None               # set-points (6,) to send, None: send nothing
    request: int | None = None                 # sample index to ask the planner for
    events: list[tuple[int, int, int, str]] = field(default_factory=list)  # (event, source,
    #                                            index, text) of deltas finished this period


def _what(delta, index: int, source: int) -> str:
    """A delta as the user knows it: a path sample by its index, a manual move by the
    move asked for (its index is the sender's bookkeeping)."""
    if source == Source.PLANNER:
        return f'sample {index}'
    try:
        return 'the manual move ({}) um'.format(', '.join(f'{float(v) * 1e6:+.1f}'
                                                           for v in delta))
    except (TypeError, ValueError):
        return 'the manual move'


class Refused(ValueError):
    """A delta the controller will not execute, with the reason."""


class Controller:
    """One control law, the handshake's controller side, the entry phase and the holds."""

    def __init__(self, config: ControllerConfig, scene: Scene, model: RobotModel | None = None,
                 path_count: int | None = None):
        self.config = config
        self.scene = scene
        self.model = model or default_model()
        self.state = State.IDLE
        self._held_state = State.IDLE
        self.text = 'waiting for the measured state'
        self.measured_q: np.ndarray | None = None
        self.measured_time = -math.inf
        self.setpoint_a: np.ndarray | None = None   # last commanded actuators
        self.setpoint_tip: np.ndarray | None = None  # tip set-point in base [m]
        self.orientation: np.ndarray | None = None   # R_base_tip kept by delta_ik, jacobian
        self.command: Command | None = None
        self.last_goal: np.ndarray | None = None     # goal of the last delta, base [m]
        self.next_sample = 0                          # index the handshake wants next
        self.requested_at: float | None = None
        self.path_count = path_count
        self.entry: list = []
        self._entry_steps = 0
        self.entry_start_a: np.ndarray | None = None
        self.entry_elapsed = 0.0
        self.inside_eye = False
        self.tracking_path = False
        # The delta node passes manual moves, not path samples (its delta/source): no
        # trace can go on meanwhile. False until it is heard.
        self.manual_moves_on = False
        self.last_event = (Event.NONE, 0, 0)
        self.stale = False
        self._hold_kind = None  # why the controller holds: 'stale' passes when fresh;
        #   'operator' (the hold service) takes moves by hand; 'stop', 'refusal', 'safety',
        #   'stall' do not
        self._held_command: Command | None = None  # a sample's, while a hand move runs
        self._hand_move: np.ndarray | None = None  # that hand move's delta [m], base
        self._hold_reason = ''
        self._stale_from = -math.inf  # the measured state's time when it went stale
        self._lag_since: float | None = None  # since when an actuator trails (stall watch)
        self._lag_from: np.ndarray | None = None  # the reading when each last kept up
        self.trocar_force_n = 0.0  # the force-sensing tool's last reading [N] (measure_force)
        self.tip_force_n = 0.0  # ... of the retina's force on its tip [N]
        # Task-space limits beyond which the last period was (each faults once, when crossed).
        self._beyond = {'rcm': False, 'tip': False, 'force': False, 'retina': False}
        # Fresh states in a row in which each sensor read exactly the same, and the set-points
        # when each reading last changed (the freeze watch).
        self._same = [0] * 6
        self._same_from: list[float] | None = None
        self._top_speed = self.model.actuator_max_speed.tolist()
        self._rcm_point = self.scene.rcm_point.tolist()
        # After a sensor jump: (actuator, its last trusted reading); resume waits for it.
        self._jumped: tuple[int, float] | None = None
        # (reading, set-point) of the last fresh states, for the faults' diagnosis.
        self._recent: deque = deque(maxlen=DIAGNOSIS_STATES)
        self._outside_safe = False  # the measured tip was beyond the safe region
        self._on_retina = False
        self._filtered_a: np.ndarray | None = None
        self._raw_a: np.ndarray | None = None  # the last measured actuators, unfiltered
        self._sent_a: np.ndarray | None = None  # the last set-points step() sent
        self.trace_after_entry = False
        self._pending: dict = {}  # new values of AT_REST_FIELDS, taken at the next rest
        self._set_speeds()
        # The periods as they came (realtime): the last one's time, how many were missed
        # (a gap of n periods misses n - 1), the longest gap [s].
        self._period_time: float | None = None
        self.period_s = config.control_period_s  # how long the last period lasted [s]
        self.missed_periods = 0
        self.longest_gap_s = 0.0
        self.waited_periods = 0  # realtime: periods that waited for the robot (MAX_LEAD_PERIODS)

    # Measurements -----------------------------------------------------------------------
    def _set_speeds(self) -> None:
        """How fast the set-points may move each actuator [m/s, rad/s]: in realtime only
        1 / LATE_SET_POINTS of actuator_speed_share, so that set-points that arrive
        together still ask for no more than the actuators follow."""
        config = self.config
        self._follow_speed = self.model.actuator_max_speed * config.actuator_speed_share / \
            (LATE_SET_POINTS if config.timing == REALTIME else 1.0)
        self._speed_step = self._follow_speed * config.control_period_s

    # Tuning at run time -----------------------------------------------------------------
    def reconfigure(self, changes: dict) -> str:
        """New values for fields of the config, checked together with the others as at
        start-up (ValueError, and nothing changes). Limits, gains, speeds and tolerances
        are taken at once; AT_REST_FIELDS at once at rest, else at the next rest; a field
        of RESTART_FIELDS is refused. Returns what was done, in words."""
        unknown = sorted(set(changes) - set(ControllerConfig.__dataclass_fields__))
        if unknown:
            raise ValueError(f'{unknown[0]} is no field of the controller\'s config')
        restart = [name for name in RESTART_FIELDS if name in changes and
                   changes[name] != getattr(self.config, name)]
        if restart:
            raise ValueError(f'{restart[0]} takes a new value only when the controller '
                             'starts (it must match the simulator\'s)')
        # Checks every field together, with the values still waiting (ValueError).
        wanted = replace(self.config, **{**self._pending, **changes})
        self.config = replace(self.config, **{k: getattr(wanted, k) for k in changes
                                              if k not in AT_REST_FIELDS})
        self._set_speeds()
        later = {k: getattr(wanted, k) for k in changes if k in AT_REST_FIELDS}
        self._pending.update(later)
        if later and not self.at_rest:
            return self.pending_text
        self._take_pending()
        return 'taken'

    @property
    def pending_text(self) -> str:
        """The new values waiting for the next rest, in words ('' if none)."""
        if not self._pending:
            return ''
        values = ', '.join(f'{name} {list(value) if isinstance(value, tuple) else value!r}'
                           for name, value in sorted(self._pending.items()))
        return f'{values} {WAITS_FOR_REST}; now {self.state.name}'

    @property
    def at_rest(self) -> bool:
        """Nothing moves on the controller's own course: IDLE, HOLDING (no move by hand
        under way), DONE or FAULT."""
        return self.state in (State.IDLE, State.HOLDING, State.DONE, State.FAULT) and \
            self._hand_move is None

    def _take_pending(self) -> None:
        """The new values of AT_REST_FIELDS waiting for a rest, taken."""
        if not self._pending:
            return
        old_offset = np.asarray(self.config.measurement_offset)
        self.config = replace(self.config, **self._pending)
        self._pending = {}
        shift = np.asarray(self.config.measurement_offset) - old_offset
        if np.any(shift) and self._raw_a is not None:
            # The last readings as the new offset reads them: the sensor-jump watch compares
            # a reading with the last one, which the offset's step is no jump of.
            self._raw_a = self._raw_a + shift
            self._filtered_a = self._filtered_a + shift
            self.measured_q = actuators_to_joints(self._filtered_a, self.model)

    @property
    def pending(self) -> dict:
        """New values waiting for the next rest (a copy)."""
        return dict(self._pending)

    def measure(self, actuators, now: float) -> None:
        """A measured actuator vector (6,) at time `now` [s]."""
        a = np.asarray(actuators, dtype=float) + np.asarray(self.config.measurement_offset)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise InvalidInput('measured actuators must be 6 finite values')
        # Moved meanwhile: neither where it was last measured nor where it was sent (a real
        # robot lags its set-point while it moves, so the set-point alone is not enough).
        jump = 0.0 if self.setpoint_a is None or not self.stale else min(
            float(np.max(np.abs(a - self.setpoint_a))),
            float(np.max(np.abs(a - self._raw_a))) if self._raw_a is not None else np.inf)
        if jump > JUMP_TOLERANCE and self.state != State.FAULT:
            # The robot is not where it was left while its state was lost: moving on from
            # the old set-point could sweep the needle through the eye.
            self._set_state(State.FAULT, f'the measured state came back {jump * 1e3:.3f} mm '
                            'away from where it was and from the set-point (actuators): '
                            'stopped; check the robot')
            self._drop_task()
            self._adopt_setpoint(np.clip(a, self.model.actuator_lower,
                                         self.model.actuator_upper))  # hold where it is
        if self._raw_a is not None and now > self.measured_time and not self.stale and \
                self.state != State.FAULT:
            self._check_sensors(a, now - self.measured_time)
        if self.setpoint_a is not None:
            self._recent.append((a, self.setpoint_a))
        self._raw_a = a
        tau = self.config.measurement_filter_s
        if tau > 0 and self._filtered_a is not None and not self.stale:
            dt = max(0.0, now - self.measured_time)
            self._filtered_a = self._filtered_a + (a - self._filtered_a) * (dt / (tau + dt))
        else:
            self._filtered_a = a
        self.measured_q = actuators_to_joints(self._filtered_a, self.model)
        self.measured_time = now
        if self.setpoint_a is None:  # first contact: hold where the robot is
            self._adopt_setpoint(np.clip(a, self.model.actuator_lower, self.model.actuator_upper))
            self.text = 'measured state received; holding'

    def _check_sensors(self, a: np.ndarray, dt: float) -> None:
        """A fresh reading `a`, `dt` [s] after the last: a sensor that jumped (faster than
        its actuator moves) is a fault at once; the freeze watch counts equal readings."""
        # On plain floats: numpy's cost per call on six values is many times the arithmetic.
        config, new, old = self.config, a.tolist(), self._raw_a.tolist()
        if config.sensor_jump_m > 0:
            for i, (value, last, top) in enumerate(zip(new, old, self._top_speed, strict=True)):
                change, allowed = abs(value - last), top * dt + config.sensor_jump_m
                if change > allowed:
                    self._jumped = (i, last)
                    self._drop_task()  # the set-point stays: the robot holds where it was sent
                    self._set_state(State.FAULT, f'the sensor of {ACTUATOR_NAMES[i]} jumped '
                                    f'{change * 1e6:.1f} um in {dt * 1e3:.1f} ms (its actuator '
                                    f'moves at most {allowed * 1e6:.1f} um in that time, '
                                    f'sensor_jump_m included): stopped; resume when it reads '
                                    'within sensor_jump_m of its last trusted reading again')
                    return
        if config.freeze_periods > 0:
            setpoint, same, since = self.setpoint_a.tolist(), self._same, self._same_from
            for i in range(6):
                if new[i] == old[i] and since is not None:
                    same[i] += 1
                else:
                    same[i] = 0
            self._same_from = [s if n == o and since is not None else p for s, n, o, p in
                               zip(since or setpoint, new, old, setpoint, strict=True)]

    def _adopt_setpoint(self, a: np.ndarray) -> None:
        self.setpoint_a = a
        T = forward(actuators_to_joints(a, self.model), self.model)
        self.setpoint_tip = T[:3, 3].copy()
        self.orientation = T[:3, :3].copy()
        self.inside_eye = bool(self.scene.distance_from_centre(self.setpoint_tip)
                               < self.scene.eye_radius)

    @property
    def setpoint_q(self) -> np.ndarray | None:
        """The joints of the set-point, always within the limits (where the entry starts:
        a noisy reading of a pose on a limit is not out of them)."""
        return None if self.setpoint_a is None else actuators_to_joints(self.setpoint_a,
                                                                        self.model)

    @property
    def measured_tip(self) -> np.ndarray | None:
        return None if self.measured_q is None else forward(self.measured_q, self.model)[:3, 3]

    def tip_error(self) -> float:
        """Distance of the measured tip from the current goal (or set-point) [m]; during
        an entry or retract, from where the set-point is now on its way."""
        if self.state in (State.ENTERING, State.RETRACTING) and self.setpoint_a is not None:
            target = forward(actuators_to_joints(self.setpoint_a, self.model),
                             self.model)[:3, 3]
        else:
            target = self.command.goal if self.command is not None else self.setpoint_tip
        if self.measured_q is None or target is None:
            return math.nan
        return float(np.linalg.norm(self.measured_tip - target))

    def entry_progress(self) -> str | None:
        """Where an entry or retract is: 'insert (3 of 3) 42% of 7.33 s' (None if none)."""
        if self.state not in (State.ENTERING, State.RETRACTING) or not self.entry:
            return None
        waypoint = self.entry[0]
        step = self._entry_steps - len(self.entry) + 1
        share = 1.0 if waypoint.duration_s <= 0 else \
            min(1.0, self.entry_elapsed / waypoint.duration_s)
        return (f'{waypoint.phase} ({step} of {self._entry_steps}) {share:.0%} of '
                f'{waypoint.duration_s:.2f} s')

    def rcm_error(self) -> float:
        if self.measured_q is None or not self.inside_eye:
            return 0.0
        return float(rcm_error(self.measured_q, self.scene.rcm_point, self.model))

    # Commands ---------------------------------------------------------------------------
    def start_entry(self, waypoints, trace_after_entry: bool = False,
                    path_count: int | None = None, state: State = State.ENTERING) -> None:
        """Follow the entry plan's waypoints; then trace the path if asked to. With
        state RETRACTING: the way out's waypoints (nothing follows)."""
        self.check_can_start()
        if self.state in (State.ENTERING, State.RETRACTING):
            raise Refused(f'already {self.state.name.lower()}')
        self.entry = self._paced(waypoints)
        self._entry_steps = len(self.entry)
        self.entry_start_a = self.setpoint_a.copy()
        self.entry_elapsed = 0.0
        self.command = None
        self.tracking_path = False
        self.trace_after_entry, self.path_count = trace_after_entry, path_count
        self._set_state(state, f"{'entering' if state == State.ENTERING else 'leaving'} the "
                        f'eye: {len(self.entry)} steps')

    def _paced(self, waypoints) -> list:
        """The waypoints, each taking long enough that no actuator moves faster than
        actuator_speed_share of its top speed (as the set-points of a trace): the plans are
        timed at the top speed, which the realistic piezos do not follow."""
        top = self.model.actuator_max_speed * self.config.actuator_speed_share
        a, paced = self.setpoint_a, []
        for waypoint in waypoints:
            target = joints_to_actuators(waypoint.q, self.model)
            slowest = float(np.max(np.abs(target - a) / top))
            paced.append(replace(waypoint, duration_s=max(waypoint.duration_s, slowest)))
            a = target
        return paced

    def start_path(self, count: int | None = None) -> None:
        """Trace the planner's path from sample 0 (the handshake starts)."""
        self.check_can_start()
        if self.state in (State.ENTERING, State.RETRACTING):
            raise Refused(f'the controller is {self.state.name}: wait until it is done')
        self._check_samples_come('')
        self.path_count = count
        self.next_sample = 0
        self.requested_at = None
        self.tracking_path = True
        self.last_goal = self.setpoint_tip.copy()
        self._set_state(State.TRACKING, 'tracing the path')

    def resume_path(self, next_sample: int) -> None:
        """Go on tracing at `next_sample` from where the robot is (after a restart)."""
        self.start_path()
        self.next_sample = int(next_sample)
        self.text = f'resumed the path at sample {self.next_sample}'

    def hold(self, reason: str = 'hold requested', kind: str = 'operator') -> None:
        if self.state == State.FAULT:
            return  # a fault outranks a hold; resume clears it
        self._hold_here()
        if kind != 'operator' and self._hand_move is not None:  # a watch ends a hand move:
            self.command, self._held_command = self._held_command, None  # the sample waits
            self._hand_move = None
        if self.state != State.HOLDING:
            self._held_state = self.state
            self._hold_kind, self._hold_reason = kind, reason
        elif kind != 'stale':
            self._hold_kind, self._hold_reason = kind, reason  # stays after a stale one
        elif self._hold_kind != 'stale':  # late state during another hold: say both
            reason = f'{self._hold_reason}; {reason}'
        self._set_state(State.HOLDING, reason)

    def resume(self) -> None:
        """Go on after a hold (to what was being done) or a fault (to IDLE, where the robot
        is); refused with nothing held, and while the measured state is still missing."""
        if self.state not in (State.HOLDING, State.FAULT):
            raise Refused(f'nothing to resume: the controller is {self.state.name} '
                          f'({self.text})')
        if self.stale and self.measured_time <= self._stale_from:
            raise Refused(f'cannot resume: {self.text}')
        if self.moving_by_hand:
            raise Refused('cannot resume yet: the move by hand is under way')
        if self.state == State.HOLDING and self.tracking_path:
            self._check_samples_come('cannot resume the path: ')
        if self._jumped is not None:
            i, trusted = self._jumped
            off = abs(float(self._raw_a[i]) - trusted)
            if off > self.config.sensor_jump_m:
                raise Refused(f'cannot resume: the sensor of {ACTUATOR_NAMES[i]} reads '
                              f'{off * 1e6:.1f} um off its last trusted reading (more than '
                              'sensor_jump_m): check it, then restart the controller')
            self._jumped = None
        self._lag_since = None
        self._same = [0] * 6
        if self.state == State.FAULT:
            self._drop_task()
            self._set_state(State.IDLE, f'resumed after the fault ({self.text}); idle where '
                            'the robot is')
        else:
            self._set_state(self._held_state, 'resumed')
        self._hold_kind = None

    def stop(self) -> None:
        """Drop the task and hold: nothing moves until resume (then IDLE)."""
        self._hold_here()
        self._drop_task()
        if self.state == State.FAULT:
            return
        self._held_state, self._hold_kind = State.IDLE, 'stop'
        self._set_state(State.HOLDING, 'stopped: the task is dropped and nothing moves '
                        'until resume')

    def fault(self, text: str) -> None:
        """A fault from outside the loop (another run on the domain): stop, say `text`."""
        self._drop_task()
        self._set_state(State.FAULT, text)

    def set_manual_moves(self, on: bool) -> None:
        """The delta node passes manual moves (on) or path samples: a path being traced
        waits, held as by the operator (a move by hand is taken while it waits)."""
        self.manual_moves_on = on
        if on and self.state == State.TRACKING and self.tracking_path:
            self.hold('manual moves on: the path waits (manual off, then resume)')

    def _check_samples_come(self, prefix: str) -> None:
        """Refused while the delta node passes manual moves: no path sample would come."""
        if self.manual_moves_on:
            raise Refused(f'{prefix}the delta node passes manual moves (source manual), so '
                          'no path sample would reach the controller: eyerobot-ctl manual '
                          'off first')

    def _hold_here(self) -> None:
        """The held set-point is where the set-point is now: mid-waypoint of an entry or
        a retract it has moved on from where the last waypoint ended (the tip set-point
        the watches hold the measured tip to)."""
        if self.state in (State.ENTERING, State.RETRACTING):
            self._adopt_setpoint(self.setpoint_a)

    def _drop_task(self) -> None:
        """No command, entry or trace any more (a stop, a fault)."""
        self.command, self.entry, self.tracking_path = None, [], False
        self._held_command = self._hand_move = None

    @property
    def moving_by_hand(self) -> bool:
        """A manual move under way during an operator's hold (the hold stays)."""
        return self.state == State.HOLDING and self._hand_move is not None

    def _takes_hand_moves(self) -> bool:
        """Held by the operator's hold (not a stop, a late state or a refusal), with the
        measured state fresh: a move by hand is taken, and the hold stays."""
        return self.state == State.HOLDING and self._hold_kind == 'operator' and \
            not self.stale

    def check_can_start(self) -> None:
        """Refused while holding or faulted (resume first), or with no measured state. A
        hold on late state that passes by itself is no refusal: the task starts when the
        state is back (nothing moves before)."""
        if self.setpoint_a is None:
            raise Refused('no measured state yet')
        if self._passing_stale_hold():
            return
        if self.state in (State.HOLDING, State.FAULT):
            raise Refused(f'the controller is {self.state.name} ({self.text}): resume first')

    def _passing_stale_hold(self) -> bool:
        return self.state == State.HOLDING and self._hold_kind == 'stale' and \
            self._stale_hold_passes()

    def _stale_hold_passes(self) -> bool:
        """A hold on late state ends by itself when the state is back: unattended
        (resume_on_fresh_state), or nothing was moving (no fault to confirm)."""
        idle = self._held_state in (State.IDLE, State.DONE) and self.command is None
        return self.config.resume_on_fresh_state or idle

    def _set_state(self, state: State, text: str) -> None:
        self.state, self.text = state, text
        if self._pending and self.at_rest:
            self._take_pending()

    def accept_delta(self, delta, index: int, source: int,
                     last: bool = False) -> StepOutput | None:
        """Take a delta; returns a refusal event (and the robot holds) if it is refused.
        A hold already in place keeps its reason: a refusal because of it is only reported."""
        held = self.state == State.HOLDING and not self._passing_stale_hold()
        try:
            goal = self._check_delta(delta, index, source)
        except Refused as error:
            event = (Event.REFUSED, source, index, f'{_what(delta, index, source)} refused: '
                     f'{error}')
            self.last_event = event[:3]
            if source != Source.PLANNER:
                self.text = event[3]  # what eyerobot-jog shows its user
            elif not held:
                self.hold(event[3], 'refusal')
            return StepOutput(None, events=[event])
        if goal is None:
            return None  # a repeat of what was done or is being done: ignored
        if source == Source.MANUAL and self._takes_hand_moves():
            # The sample being moved to waits; the path goes on from where the hand puts it.
            self._held_command, self.command = self.command, None
            self._hand_move = np.asarray(delta, dtype=float).copy()  # [m], base
        elif self.state == State.HOLDING:  # a hold on late state that passes by itself:
            self._set_state(self._held_state, '')  # the move waits for the state, as a
            self._hold_kind = None                 # start does
        self.command = Command(index, source, goal, last)
        self.text = f'moving: {_what(delta, index, source)}'
        if source == Source.PLANNER:
            self.requested_at = None
        return None

    def _check_delta(self, delta, index: int, source: int) -> np.ndarray | None:
        d = np.asarray(delta, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise Refused(f'the delta must be 3 finite values, got {np.asarray(delta).tolist()}')
        size = float(np.linalg.norm(d))
        if source == Source.MANUAL and size > self.config.max_manual_delta_m:
            raise Refused(f'it is {size * 1e3:.4f} mm long: more than max_manual_delta_m = '
                          f'{self.config.max_manual_delta_m * 1e3:.4f} mm')
        if size > self.config.max_delta_m:
            raise Refused(f'|delta| = {size * 1e3:.4f} mm is larger than max_delta_m = '
                          f'{self.config.max_delta_m * 1e3:.4f} mm')
        if source == Source.PLANNER and self._repeat(index):
            return None  # whatever the state: nothing moves for it, nothing is refused
        if self.setpoint_a is None:
            raise Refused('no measured state yet')
        if self.state in (State.ENTERING, State.RETRACTING, State.FAULT):
            raise Refused(f'the controller is {self.state.name}')
        by_hand = source == Source.MANUAL and self._takes_hand_moves()
        if self.state == State.HOLDING and not self._passing_stale_hold() and not by_hand:
            raise Refused(f'the controller is holding ({self.text})')
        if source == Source.PLANNER:
            if not self.tracking_path:
                raise Refused('no path is being traced')
            if index > self.next_sample:
                raise Refused(f'sample {index} arrived while {self.next_sample} was expected')
            base = self.last_goal
        else:
            if self.command is not None and not (by_hand and
                                                 self.command.source == Source.PLANNER):
                busy = f'sample {self.command.index}' \
                    if self.command.source == Source.PLANNER else 'the manual move before'
                raise Refused(f'busy with {busy}')
            base = self.setpoint_tip
        goal = self.law.goal(self, base, d)
        self._check_goal(goal)
        return goal

    def _repeat(self, index: int) -> bool:
        """Sample `index` of the path is one reached (also the last, after the path is
        done: the delta node sends a sample again when its next request is lost) or the
        one in progress."""
        return index < self.next_sample or (self.command is not None and
                                            self.command.source == Source.PLANNER and
                                            self.command.index == index)

    def _check_goal(self, goal: np.ndarray) -> None:
        if self.inside_eye:
            problem = self.scene.safety_problem(goal)
            if problem is not None:
                raise Refused(f'the target is {problem}')
        try:
            q = self._solve(goal)
        except (UnreachableTarget, InvalidInput) as error:
            raise Refused(f'the target is unreachable: {error}') from None
        if not within_limits(q, self.model):
            broken = '; '.join(str(v) for v in limit_violations(q, self.model))
            raise Refused(f'the target is beyond the limits: {broken}')

    @property
    def law(self) -> laws.ControlLaw:
        """The control law config.law names."""
        return laws.get(self.config.law)

    def _solve(self, tip: np.ndarray) -> np.ndarray:
        """Joints for the tip set-point `tip` by the control law."""
        return self.law.solve(self, tip)

    def roll(self) -> float:
        """The needle's roll q5 of the set-point [rad]."""
        return float(actuators_to_joints(self.setpoint_a, self.model)[5])

    def note_state_age(self, age_s: float) -> bool:
        """The node's wall-clock watch on the measured state: hold while it is older than
        state_timeout_s (in lockstep no message, no step: step() cannot see it). Returns
        True if the controller is (now) holding for stale state."""
        if age_s > self.config.state_timeout_s and not self.stale and \
                self.setpoint_a is not None:
            self.stale, self._stale_from = True, self.measured_time
            self.hold(f'measured state is {age_s:.3f} s old '
                      f'(state_timeout_s {self.config.state_timeout_s} s)', 'stale')
        return self.stale

    # The control period -----------------------------------------------------------------
    def step(self, now: float) -> StepOutput:
        """One control period at time `now` [s]: the next set-point and handshake actions.

        Set-points go out only when they change (moving, or a hold adopted where the
        robot is); with nothing to do the period sends none and the robot holds the last
        one (in lockstep, sim time waits: the node runs the period again when a delta or
        a command comes, so no run depends on how fast the rest of the graph answers).
        """
        if self.setpoint_a is None:
            return StepOutput(None)
        if self.config.timing == REALTIME:
            self._time_period(now)
        out = self._period(now)
        if self.stale:
            return out
        if out.actuators is None and not np.array_equal(self.setpoint_a, self._sent_a):
            out.actuators = self.setpoint_a.copy()
        if out.actuators is not None:
            self._sent_a = out.actuators.copy()
        return out

    def _time_period(self, now: float) -> None:
        """Realtime: this period lasts as long as the measured state's time advanced since
        the last one (0 for a second period on the same state), at most CATCH_UP_PERIODS
        periods; a longer gap is counted as missed periods. It lasts 0 (moves nothing)
        while the set-point leads the robot by more than MAX_LEAD_PERIODS."""
        period = self.config.control_period_s
        if self._period_time is not None:
            gap = now - self._period_time
            self.period_s = min(max(gap, 0.0), CATCH_UP_PERIODS * period)
            if gap > MISSED_AFTER_PERIODS * period:
                self.missed_periods += round(gap / period) - 1
                self.longest_gap_s = max(self.longest_gap_s, gap)
        self._period_time = now
        if self._raw_a is not None and self._lead(self.setpoint_a) > MAX_LEAD_PERIODS:
            self.period_s = 0.0  # the robot is behind: it catches up before the next step
            self.waited_periods += 1

    def _lead(self, a: np.ndarray) -> float:
        """How far set-points `a` lead the measured actuators, in periods' motion at the
        set-points' speed (the most of any actuator)."""
        return float(np.max(np.abs(a - self._raw_a) / self._speed_step))

    @property
    def late_text(self) -> str:
        """The missed periods (and those that waited for the robot) as the status says
        them ('' if none)."""
        parts = [late_summary(self.missed_periods, self.longest_gap_s)] \
            if self.missed_periods else []
        if self.waited_periods:
            parts.append(f'{self.waited_periods} periods waited for the robot')
        return '; '.join(parts)

    def _period(self, now: float) -> StepOutput:
        if now - self.measured_time > self.config.state_timeout_s:
            if not self.stale:
                self.stale, self._stale_from = True, self.measured_time
                self.hold(f'measured state is {now - self.measured_time:.3f} s old '
                          f'(state_timeout_s {self.config.state_timeout_s} s)', 'stale')
            return StepOutput(None)
        if self.stale:  # fresh again
            self.stale = False
            if self.state == State.HOLDING and self._hold_kind == 'stale':
                if self._stale_hold_passes():
                    self.resume()
                else:
                    self.text = f'{self.text}; the measured state is back where it was ' \
                        'left: holding, resume to go on'
            elif self.state == State.HOLDING:
                self.text = self._hold_reason  # the hold it was before the state went stale
        self._watch(now)
        if self.state in (State.ENTERING, State.RETRACTING):
            self._step_entry()
            return StepOutput(self.setpoint_a.copy())
        out = StepOutput(None)  # nothing to do (idle, holding, awaiting a sample): none
        if self.state not in (State.IDLE, State.TRACKING, State.DONE) and \
                not self.moving_by_hand:
            return out
        if self.command is not None:
            self._step_towards(self.command.goal)
            out.actuators = self.setpoint_a.copy()
            if self._reached(self.command.goal):
                out.events.append(self._finish_command())
        if self.state == State.TRACKING and self.command is None and self.tracking_path:
            if self.path_count is not None and self.next_sample >= self.path_count:
                self.tracking_path = False
                self._set_state(State.DONE, f'path done: {self.path_count} samples reached')
            elif self.requested_at is None or \
                    now - self.requested_at >= self.config.request_timeout_s:
                out.request = self.next_sample
                self.requested_at = now
        return out

    def _watch(self, now: float) -> None:
        """The faults seen in the measured state. The actuators (a stall, a slip, a frozen
        sensor) while something may move; the needle (its task-space limits, the safe
        region, the retina) also while holding. Each holds (or faults) once, when it
        starts."""
        if self.state == State.FAULT or self._raw_a is None:
            self._lag_since = None
            return
        if self.state == State.HOLDING and not self.moving_by_hand:
            self._lag_since = None
        elif self._watch_actuators(now):
            return
        if not self.inside_eye or self.state == State.RETRACTING:  # on the way out: through
            return                                                # the wall, by plan
        # The readings as they came (not low-passed: the filter lags a moving robot).
        raw_T = forward(self.measured_q if self.config.measurement_filter_s == 0 else
                        actuators_to_joints(self._raw_a, self.model), self.model)
        if self._watch_limits(raw_T) or self.state == State.FAULT:
            return
        problem = self.scene.safety_problem(raw_T[:3, 3] if self.config.measurement_filter_s == 0
                                            else self.measured_tip)
        on_retina = []
        if problem is not None:  # only there can the needle reach the wall
            on_retina = [c for c in contacts_at(self.measured_q, self.scene, self.model)
                         if c.body == RETINA]
        if on_retina and not self._on_retina:
            self._drop_task()
            self._set_state(State.FAULT, f'the needle touches the retina '
                            f'({on_retina[0].depth * 1e6:.1f} um deep): stopped; resume, then '
                            'move it back')
        elif problem is not None and not self._outside_safe and self.state != State.HOLDING:
            self.hold(f'the needle left the safe region: the measured tip is {problem}; '
                      'resume, then move it back', 'safety')
        self._on_retina, self._outside_safe = bool(on_retina), problem is not None

    def _watch_actuators(self, now: float) -> bool:
        """A stall (an actuator trails its set-point by more than stall_tolerance_m for
        stall_time_s: HOLDING where it is), a slip (one moved away from its set-point by
        more than the tolerance: FAULT) or a frozen sensor (FAULT). True if one was found."""
        config = self.config
        lag = np.abs(self._raw_a - self.setpoint_a)
        worst = int(np.argmax(lag))
        name = ACTUATOR_NAMES[worst]
        if lag[worst] <= config.stall_tolerance_m or self._lag_from is None:
            self._lag_since, self._lag_from = None, self._raw_a.copy()
        else:
            # Away from the set-point since it last kept up: no lag does that, a slip does.
            moved = float(self._raw_a[worst] - self._lag_from[worst])
            towards = float(self.setpoint_a[worst] - self._raw_a[worst])
            if moved * towards < 0 and abs(moved) > config.stall_tolerance_m / 2:
                self._drop_task()
                self._set_state(State.FAULT, f'actuator {name} slipped: it moved '
                                f'{abs(moved) * 1e6:.1f} um away from its set-point (now '
                                f'{lag[worst] * 1e6:.1f} um from it): stopped; check its load')
                return True
            if self._lag_since is None:
                self._lag_since = now
            elif now - self._lag_since >= config.stall_time_s:
                self.hold(f'actuator {name} stalled: {lag[worst] * 1e6:.1f} um behind its '
                          f'set-point for {now - self._lag_since:.3f} s (stall_tolerance_m '
                          f'{config.stall_tolerance_m * 1e6:.1f} um); holding where it is, '
                          'resume to go on', 'stall')
                self._adopt_setpoint(np.clip(self._raw_a, self.model.actuator_lower,
                                             self.model.actuator_upper))
                self._lag_since = None
                return True
        if config.freeze_periods > 0 and self._same_from is not None and \
                max(self._same) >= config.freeze_periods:
            for i, count in enumerate(self._same):
                moved = abs(float(self.setpoint_a[i]) - self._same_from[i])
                if count >= config.freeze_periods and moved > config.freeze_motion_m:
                    self._drop_task()  # the set-point stays: the reading is not where it is
                    self._set_state(State.FAULT, f'the sensor of {ACTUATOR_NAMES[i]} read the '
                                    f'same for {count} states while its set-point moved '
                                    f'{moved * 1e6:.1f} um: the sensor is frozen (or the '
                                    'actuator blocked): stopped')
                    self._same = [0] * 6
                    return True
        return False

    def _watch_limits(self, T: np.ndarray) -> bool:
        """The task-space limits on the measured tip pose `T` (4, 4): the needle line off
        the RCM (law rcm), the tip off its set-point (not while entering), the force on the
        trocar. Crossing one is a FAULT (once, when it is crossed: a jog back afterwards is
        taken). True if crossed."""
        config = self.config
        values = {
            'rcm': line_distance(self._rcm_point, T) if config.max_rcm_error_m > 0 and
            self.law.holds_rcm else 0.0,
            'tip': math.dist(T[:3, 3].tolist(), self.setpoint_tip.tolist())
            if config.max_tip_error_m > 0 and self.state != State.ENTERING else 0.0,
            'force': self.trocar_force_n if config.max_trocar_force_n > 0 else 0.0,
            'retina': self.tip_force_n if config.max_tip_force_n > 0 else 0.0,
        }
        limits = {'rcm': config.max_rcm_error_m, 'tip': config.max_tip_error_m,
                  'force': config.max_trocar_force_n, 'retina': config.max_tip_force_n}
        crossed = None
        for key, value in values.items():
            beyond = value > limits[key]
            if beyond and not self._beyond[key] and crossed is None:
                crossed = key
            self._beyond[key] = beyond
        if crossed is None:
            return False
        what = {'rcm': f'the needle line is {values["rcm"] * 1e6:.1f} um off the RCM '
                       f'(max_rcm_error_m {config.max_rcm_error_m * 1e6:.1f} um)',
                'tip': f'the measured tip is {values["tip"] * 1e6:.1f} um from its set-point '
                       f'(max_tip_error_m {config.max_tip_error_m * 1e6:.1f} um)',
                'force': f'the needle pushes the trocar with {values["force"] * 1e3:.2f} mN '
                         f'(max_trocar_force_n {config.max_trocar_force_n * 1e3:.2f} mN)',
                'retina': f'the needle touches the retina: its tip feels '
                          f'{values["retina"] * 1e3:.2f} mN (max_tip_force_n '
                          f'{config.max_tip_force_n * 1e3:.2f} mN)'}
        self._drop_task()
        self._set_state(State.FAULT, f'{what[crossed]}; {self._diagnosis()}: stopped; resume, '
                        'then move it back or retract')
        return True

    def _diagnosis(self) -> str:
        """What the actuator that trails its set-point most did over the last fresh
        states (DIAGNOSIS_STATES): stood while its set-point moved (blocked), moved away
        from its set-point (slipping), or trails it."""
        lag = self.setpoint_a - self._raw_a
        i = int(np.argmax(np.abs(lag)))
        name, um = ACTUATOR_NAMES[i], 1e6
        if len(self._recent) < 2:
            return f'actuator {name} is {abs(lag[i]) * um:.1f} um from its set-point'
        (r_old, s_old), (r_now, s_now) = self._recent[0], self._recent[-1]
        moved, asked = float(r_now[i] - r_old[i]), float(s_now[i] - s_old[i])
        if abs(asked) > 2 * abs(moved) and abs(asked) > self.config.freeze_motion_m:
            return (f'actuator {name} stalled: it moved {abs(moved) * um:.1f} um while its '
                    f'set-point moved {abs(asked) * um:.1f} um (now {abs(lag[i]) * um:.1f} um '
                    'behind it)')
        if moved * lag[i] < 0:
            return (f'actuator {name} slipped: it moved {abs(moved) * um:.1f} um away from its '
                    f'set-point (now {abs(lag[i]) * um:.1f} um from it)')
        return f'actuator {name} is {abs(lag[i]) * um:.1f} um from its set-point'

    def measure_force(self, force_n: float | None = None,
                      tip_force_n: float | None = None) -> None:
        """The force-sensing tool's readings [N] (magnitudes), each if given: the needle's
        force on the trocar, the retina's on its tip; not finite: refused."""
        for name, value in (('trocar', force_n), ('tip', tip_force_n)):
            if value is not None and not (isinstance(value, int | float) and
                                          math.isfinite(value) and value >= 0):
                raise InvalidInput(f'the {name} force must be a finite magnitude >= 0, '
                                   f'got {value!r}')
        if force_n is not None:
            self.trocar_force_n = float(force_n)
        if tip_force_n is not None:
            self.tip_force_n = float(tip_force_n)

    @property
    def awaiting_sample(self) -> bool:
        """True while a requested path sample has not come yet."""
        return (self.state == State.TRACKING and self.tracking_path and self.command is None
                and self.requested_at is not None)

    def _reached(self, goal: np.ndarray) -> bool:
        # The seed's rule: reached when the measured tip is within the tolerance. The
        # set-point must have arrived there too, unless the law steers the measured tip
        # onto the goal with no reference of its own (jacobian).
        at_goal = self.law.steers_measured_tip or (
            np.linalg.norm(self.setpoint_tip - goal) <= 1e-12 and
            self._commanded_error() <= 0.01 * self.config.reach_tolerance_m)
        return bool(at_goal and self.tip_error() <= self.config.reach_tolerance_m)

    def _finish_command(self):
        command, self.command = self.command, None
        if command.source == Source.PLANNER:
            self.last_goal = command.goal
            self.next_sample = command.index + 1
            self.text = f'sample {command.index} reached'
            if command.last:
                self.path_count = self.next_sample
        else:
            self.text = 'the manual move reached'
            if self._hand_move is not None:
                self._after_hand_move()
        event = (Event.REACHED, command.source, command.index, self.text)
        self.last_event = event[:3]
        return event

    def _after_hand_move(self) -> None:
        """A move by hand while held is done: the path (its last goal and the sample it
        was moving to) goes on from where the hand put the tip; the hold stays."""
        moved, self._hand_move = self._hand_move, None
        if self.tracking_path and self.last_goal is not None:
            self.last_goal = self.last_goal + moved
        waiting, self._held_command = self._held_command, None
        if waiting is not None:
            self.command = replace(waiting, goal=waiting.goal + moved)
        um = np.round(moved * 1e6, 3).tolist()
        then = ('resume goes on with the path from here' if self.tracking_path else
                'resume to go on')
        self.text = f'{self._hold_reason}; moved by hand {um} um: {then}'
        self._take_pending()  # at rest again: what waited for it

    def _step_towards(self, goal: np.ndarray) -> None:
        """Move the tip set-point towards `goal` within the tip and actuator speed limits:
        the law's own step, or along the straight line by the law's solve."""
        a = self.law.step(self, goal)
        if a is not None:
            a = self._speed_limited(np.asarray(a, dtype=float))
            self.setpoint_a = np.clip(a, self.model.actuator_lower, self.model.actuator_upper)
            self.setpoint_tip = forward(actuators_to_joints(self.setpoint_a, self.model),
                                        self.model)[:3, 3]
            return
        offset = goal - self.setpoint_tip
        distance = float(np.linalg.norm(offset))
        step = min(distance, self.config.max_tip_speed_mps * self.period_s)
        if distance == 0.0 or step <= 0.0:  # there, or no time passed (realtime)
            return
        # Realtime: nor may the set-point lead the measured actuators by more than
        # MAX_LEAD_PERIODS periods' motion (set-points that come late pile up otherwise).
        bound_lead = self.config.timing == REALTIME and self._raw_a is not None
        for _ in range(6 if bound_lead else 4):  # shrink until the limits are kept
            tip = goal if step >= distance else self.setpoint_tip + offset * (step / distance)
            q = self._solve(tip)
            a = joints_to_actuators(q, self.model)
            excess = float(np.max(np.abs(a - self.setpoint_a) / self._period_speed_step()))
            if bound_lead:
                excess = max(excess, self._lead(a) / MAX_LEAD_PERIODS)
            if excess <= 1.0 + 1e-9:
                break
            step /= excess * 1.05
        else:
            if bound_lead:  # no step keeps the lead: the period waits
                self.waited_periods += 1
                return
            a = self._speed_limited(a)
        self.setpoint_a = np.clip(a, self.model.actuator_lower, self.model.actuator_upper)
        self.setpoint_tip = tip

    def _speed_limited(self, a: np.ndarray) -> np.ndarray:
        """Actuators `a` moved from the set-point by at most a period's speed step each."""
        step = self._period_speed_step()
        return self.setpoint_a + np.clip(a - self.setpoint_a, -step, step)

    def _period_speed_step(self) -> np.ndarray:
        """How far each actuator may move in this period: actuator_speed_share of its top
        speed (in realtime 1 / LATE_SET_POINTS of it) for as long as the period lasted (in
        lockstep, always control_period_s)."""
        if self.period_s == self.config.control_period_s:
            return self._speed_step
        return self._follow_speed * self.period_s

    def _commanded_error(self) -> float:
        """Distance from the commanded joints' tip to the reference [m]."""
        q = actuators_to_joints(self.setpoint_a, self.model)
        return float(np.linalg.norm(forward(q, self.model)[:3, 3] - self.setpoint_tip))

    def _step_entry(self) -> None:
        """Move the actuators linearly along the entry waypoints, each in its duration."""
        self.entry_elapsed += self.period_s
        while self.entry:
            waypoint = self.entry[0]
            target = joints_to_actuators(waypoint.q, self.model)
            fraction = 1.0 if waypoint.duration_s <= 0 else \
                min(1.0, self.entry_elapsed / waypoint.duration_s)
            self.setpoint_a = self.entry_start_a + fraction * (target - self.entry_start_a)
            if fraction < 1.0:
                return
            self.entry.pop(0)
            self.entry_start_a = target
            self.entry_elapsed -= waypoint.duration_s
        self._adopt_setpoint(self.setpoint_a)
        if self.tip_error() <= self.config.reach_tolerance_m:
            if self.state == State.RETRACTING:
                self._outside_safe = self._on_retina = False
                self._set_state(State.IDLE, 'out of the eye: retract done')
                return
            self._set_state(State.IDLE, 'inside the eye: entry done')
            if self.trace_after_entry:
                try:
                    self.start_path(self.path_count)
                except Refused as error:
                    self.text = f'inside the eye: entry done; not tracing: {error}'
        else:
            self.entry_elapsed = 0.0  # wait at the end for the robot to arrive


def line_distance(point: list[float], T: np.ndarray) -> float:
    """Distance of `point` (3 floats) from the needle line of tip pose T (4, 4) [m]: the
    RCM error of eyerobot_kinematics.rcm_error, on plain floats for one pose."""
    tx, ty, tz = T[:3, 3].tolist()
    ax, ay, az = T[:3, 2].tolist()
    ox, oy, oz = point[0] - tx, point[1] - ty, point[2] - tz
    return math.sqrt((oy * az - oz * ay) ** 2 + (oz * ax - ox * az) ** 2 +
                     (ox * ay - oy * ax) ** 2)


LATE_FORMAT = '{missed} periods missed, longest gap {gap_ms:.1f} ms'
_LATE_PATTERN = r'(\d+) periods missed, longest gap ([0-9.]+) ms'


def late_summary(missed: int, longest_gap_s: float) -> str:
    """'3 periods missed, longest gap 6.0 ms': what the status text ends with in realtime
    when the loop was late."""
    return LATE_FORMAT.format(missed=missed, gap_ms=longest_gap_s * 1e3)


def parse_late_summary(text: str) -> tuple[int, float] | None:
    """(missed periods, longest gap [s]) from a status text, or None if it names none."""
    found = re.findall(_LATE_PATTERN, text)
    if not found:
        return None
    missed, gap_ms = found[-1]
    return int(missed), float(gap_ms) * 1e-3
