"""The controller core, with no ROS, driven one control period at a time: the measured
state in, the watches on it, the supervisor's decision, the set-points out.

Each concern has a module of its own: the status codes (`codes`: State, Event, Source
and Fault), the parameters (`config`), the states, holds, handshake and entry
(`supervisor`), the watches on the measured state (`watches`), how far set-points may
move in a period (`shaping`), how long a period lasts and the periods missed (`pacing`);
the control law is a plug-in (`laws`): `rcm` (default: the tip on the path with the needle
line through the trocar's RCM point), the seed's `jacobian` and `delta_ik` (section VII),
or another package's. This module puts them together (`Controller`) and names what the
others import from it as before. Set-points move towards the goal within the tip's and
the actuators' speed limits and never leave the actuator limits; a bad delta is refused, a
fault latches until `resume`. The laws, refusals, faults and timing: docs/guides/control.md;
design: docs/architecture.md.
"""

import math
from dataclasses import replace

import numpy as np

from eyerobot_kinematics import (
    InvalidInput,
    RobotModel,
    Scene,
    actuators_to_joints,
    actuators_to_joints_floats,
    default_model,
    forward,
    forward_floats,
    rcm_error,
)

from . import laws
from .codes import FAULT_TEXTS, Event, Fault, Source, State
from .config import (
    AT_REST_FIELDS,
    LOCKSTEP,
    REALTIME,
    RESTART_FIELDS,
    TIMINGS,
    WAITS_FOR_REST,
    ControllerConfig,
    reconfigured,
)
from .laws import DELTA_IK, JACOBIAN, RCM
from .pacing import CATCH_UP_PERIODS, LATE_FORMAT, MISSED_AFTER_PERIODS, Pacing, late_summary
from .shaping import LATE_SET_POINTS, MAX_LEAD_PERIODS, Shaper
from .supervisor import Command, Refused, StepOutput, Supervisor
from .watches import (
    DIAGNOSIS_STATES,
    JUMP_TOLERANCE,
    ActuatorWatch,
    Alarm,
    LimitWatch,
    SensorWatch,
    line_distance,
    state_age,
)

# What others import from here (the modules' names, as before the split).
__all__ = [
    'AT_REST_FIELDS', 'CATCH_UP_PERIODS', 'DELTA_IK', 'DIAGNOSIS_STATES', 'FAULT_TEXTS',
    'JACOBIAN', 'JUMP_TOLERANCE', 'LATE_FORMAT', 'LATE_SET_POINTS', 'LOCKSTEP',
    'MAX_LEAD_PERIODS', 'MISSED_AFTER_PERIODS', 'RCM', 'REALTIME', 'RESTART_FIELDS',
    'TIMINGS', 'WAITS_FOR_REST', 'Command', 'Controller', 'ControllerConfig', 'Event',
    'Fault', 'Refused', 'Source', 'State', 'StepOutput', 'late_summary', 'line_distance',
]


class Controller(Supervisor):
    """One control law, the measured state and its watches, the set-points of each period
    (the states, holds, handshake and entry: the base, `supervisor.Supervisor`)."""

    def __init__(self, config: ControllerConfig, scene: Scene, model: RobotModel | None = None,
                 path_count: int | None = None):
        super().__init__(path_count)
        self.config = config
        self.scene = scene
        self.model = model or default_model()
        self._spacing = self.model.pcjm_spacing
        self.measured_q: np.ndarray | None = None
        self._offset_of = None  # (config, its measurement_offset as floats): measure()
        self.measured_time = -math.inf
        self._raw_a: np.ndarray | None = None  # the last measured actuators, unfiltered
        self._filtered_a: np.ndarray | None = None
        self.setpoint_a: np.ndarray | None = None   # last commanded actuators
        self.setpoint_tip: np.ndarray | None = None  # tip set-point in base [m]
        self.orientation: np.ndarray | None = None   # R_base_tip kept by delta_ik, jacobian
        self._sent_a: np.ndarray | None = None  # the last set-points step() sent
        self.inside_eye = False
        self.trocar_force_n = 0.0  # the force-sensing tool's last reading [N] (measure_force)
        self.tip_force_n = 0.0  # ... of the retina's force on its tip [N]
        self._rcm_point = self.scene.rcm_point.tolist()
        self._pending: dict = {}  # new values of AT_REST_FIELDS, taken at the next rest
        self.sensor_watch = SensorWatch(self.model.actuator_max_speed)
        self.actuator_watch = ActuatorWatch()
        self.limit_watch = LimitWatch()
        self.shaper = Shaper(self.model, config)
        self.pacing = Pacing(config.control_period_s)

    # The measured joints, and their tip pose once per measurement ------------------------
    @property
    def measured_q(self) -> np.ndarray | None:
        """The joints of the measured actuators (filtered), None until a state came."""
        return self._measured_q

    @measured_q.setter
    def measured_q(self, q: np.ndarray | None) -> None:
        self._measured_q = q
        self._measured_rows = None  # forward(q)'s rows, when first asked for

    def _measured_pose(self) -> list[list[float]]:
        """forward(measured_q) as rows of plain floats (the watches and the tip error of a
        period read it; computed once per measurement)."""
        if self._measured_rows is None:
            self._measured_rows = forward_floats(self._measured_q.tolist(), self.model)
        return self._measured_rows

    def _tip_of(self, a: np.ndarray) -> list[float]:
        """The tip position (3 floats) [m] of actuators `a` (6,): forward(actuators_to_joints(
        a))[:3, 3] on plain floats."""
        rows = forward_floats(actuators_to_joints_floats(a.tolist(), self._spacing), self.model)
        return [rows[0][3], rows[1][3], rows[2][3]]

    # The periods as they came (pacing) ----------------------------------------------------
    @property
    def period_s(self) -> float:
        """How long the last period lasted [s] (in lockstep, always control_period_s)."""
        return self.pacing.period_s

    @property
    def missed_periods(self) -> int:
        """Periods missed since the start (realtime: a gap of n periods misses n - 1)."""
        return self.pacing.missed_periods

    @property
    def longest_gap_s(self) -> float:
        """The longest gap between two periods that missed any [s] (0: none)."""
        return self.pacing.longest_gap_s

    @property
    def waited_periods(self) -> int:
        """Realtime: periods that waited for the robot (shaping's MAX_LEAD_PERIODS)."""
        return self.pacing.waited_periods

    @property
    def late_text(self) -> str:
        """The missed periods (and those that waited for the robot) as the status says
        them ('' if none)."""
        return self.pacing.late_text

    @property
    def _speed_step(self) -> np.ndarray:
        """How far each actuator may move in one control period (shaping) [m, rad]."""
        return self.shaper.speed_step

    # Tuning at run time -----------------------------------------------------------------
    def reconfigure(self, changes: dict) -> str:
        """New values for fields of the config, checked together with the others as at
        start-up (ValueError, and nothing changes). Limits, gains, speeds and tolerances
        are taken at once; AT_REST_FIELDS at once at rest, else at the next rest; a field
        of RESTART_FIELDS is refused. Returns what was done, in words."""
        self.config, later = reconfigured(self.config, self._pending, changes)
        self.shaper.configure(self.config)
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

    # Measurements -----------------------------------------------------------------------
    def measure(self, actuators, now: float) -> None:
        """A measured actuator vector (6,) at time `now` [s]."""
        values = _six_floats(actuators)
        if values is not None:  # the loop's case: on plain floats, numpy's sums
            values = [v + o for v, o in zip(values, self._offset(), strict=True)]
            if not all(map(math.isfinite, values)):
                raise InvalidInput('measured actuators must be 6 finite values')
            a = np.array(values)
        else:
            a = np.asarray(actuators, dtype=float) + np.asarray(self.config.measurement_offset)
            if a.shape != (6,) or not np.all(np.isfinite(a)):
                raise InvalidInput('measured actuators must be 6 finite values')
            values = a.tolist()
        if self.stale and self.setpoint_a is not None and self.state != State.FAULT:
            alarm = SensorWatch.moved_while_lost(a, self.setpoint_a, self._raw_a)
            if alarm is not None:
                self.fault(*alarm)
                self._adopt_setpoint(self.shaper.within_limits(a))  # hold where it is
        if self._raw_a is not None and now > self.measured_time and not self.stale and \
                self.state != State.FAULT:
            self._act_on(self.sensor_watch.check(a, self._raw_a, self.setpoint_a,
                                                 now - self.measured_time, self.config))
        if self.setpoint_a is not None:
            self.actuator_watch.note(a, self.setpoint_a)
        self._raw_a = a
        tau = self.config.measurement_filter_s
        if tau > 0 and self._filtered_a is not None and not self.stale:
            dt = max(0.0, now - self.measured_time)
            self._filtered_a = self._filtered_a + (a - self._filtered_a) * (dt / (tau + dt))
            values = self._filtered_a.tolist()
        else:
            self._filtered_a = a
        self.measured_q = np.array(actuators_to_joints_floats(values, self._spacing))
        self.measured_time = now
        if self.setpoint_a is None:  # first contact: hold where the robot is
            self._adopt_setpoint(self.shaper.within_limits(a))
            self.text = 'measured state received; holding'

    def _offset(self) -> list[float]:
        """config.measurement_offset as floats (the config's, once per config)."""
        if self._offset_of is None or self._offset_of[0] is not self.config:
            self._offset_of = (self.config, [float(v) for v in self.config.measurement_offset])
        return self._offset_of[1]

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

    def note_state_age(self, age_s: float) -> bool:
        """The node's wall-clock watch on the measured state: hold while it is older than
        state_timeout_s (in lockstep no message, no step: step() cannot see it). Returns
        True if the controller is (now) holding for stale state."""
        alarm = state_age(age_s, self.config.state_timeout_s)
        if alarm is not None and not self.stale and self.setpoint_a is not None:
            self._state_lost(alarm[1])
        return self.stale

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
        return None if self.measured_q is None else np.array(self._measured_tip())

    def _measured_tip(self) -> list[float]:
        rows = self._measured_pose()
        return [rows[0][3], rows[1][3], rows[2][3]]

    def tip_error(self) -> float:
        """Distance of the measured tip from the current goal (or set-point) [m]; during
        an entry or retract, from where the set-point is now on its way."""
        if self.state in (State.ENTERING, State.RETRACTING) and self.setpoint_a is not None:
            target = self._tip_of(self.setpoint_a)
        else:
            target = self.command.goal if self.command is not None else self.setpoint_tip
            target = None if target is None else np.asarray(target, dtype=float).tolist()
        if self.measured_q is None or target is None:
            return math.nan
        # On floats: numpy's norm of three values is this sum, in this order.
        dx, dy, dz = (m - t for m, t in zip(self._measured_tip(), target, strict=True))
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    def rcm_error(self) -> float:
        if self.measured_q is None or not self.inside_eye:
            return 0.0
        return float(rcm_error(self.measured_q, self.scene.rcm_point, self.model))

    def _commanded_error(self) -> float:
        """Distance from the commanded joints' tip to the reference [m]."""
        dx, dy, dz = (c - t for c, t in zip(self._tip_of(self.setpoint_a),
                                            self.setpoint_tip.tolist(), strict=True))
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    @property
    def law(self) -> laws.ControlLaw:
        """The control law config.law names."""
        return laws.get(self.config.law)

    def _solve(self, tip: np.ndarray) -> np.ndarray:
        """Joints for the tip set-point `tip` by the control law."""
        return self.law.solve(self, tip)

    def _solve_floats(self, tip: list[float]) -> list[float]:
        """`_solve` on plain floats (3 in, 6 out): the set-point shaping's, every period."""
        return self.law.solve_floats(self, tip)

    def roll(self) -> float:
        """The needle's roll q5 of the set-point [rad]."""
        return float(self.setpoint_a[5])  # q5 is R6 (the PCJM maps)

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
            self.pacing.time_period(now)
            if self.shaper.leads_too_far(self.setpoint_a, self._raw_a):
                self.pacing.wait()  # the robot is behind: it catches up before the next step
        out = self._period(now)
        if self.stale:
            return out
        if out.actuators is None and not np.array_equal(self.setpoint_a, self._sent_a):
            out.actuators = self.setpoint_a.copy()
        if out.actuators is not None:
            self._sent_a = out.actuators.copy()
        return out

    def _period(self, now: float) -> StepOutput:
        alarm = state_age(now - self.measured_time, self.config.state_timeout_s)
        if alarm is not None:
            if not self.stale:
                self._state_lost(alarm[1])
            return StepOutput(None)
        if self.stale:  # fresh again
            self._state_back()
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
        out.request = self._next_request(now)
        return out

    def _watch(self, now: float) -> None:
        """The watches on the measured state. The actuators (a stall, a slip, a frozen
        sensor) while something may move; the needle (its task-space limits, the safe
        region, the retina) also while holding. Each holds (or faults) once, when it
        starts."""
        if self.state == State.FAULT or self._raw_a is None:
            self.actuator_watch.reset()
            return
        config = self.config
        if self.state == State.HOLDING and not self.moving_by_hand:
            self.actuator_watch.reset()
        elif self._act_on(self.actuator_watch.check(self._raw_a, self.setpoint_a, now, config)
                          or self.sensor_watch.frozen(self.setpoint_a, config)):
            return
        if not self.inside_eye or self.state == State.RETRACTING:  # on the way out: through
            return                                                # the wall, by plan
        # The readings as they came (not low-passed: the filter lags a moving robot).
        filtered = config.measurement_filter_s != 0
        raw = forward_floats(actuators_to_joints_floats(self._raw_a.tolist(), self._spacing),
                             self.model) if filtered else self._measured_pose()
        raw_tip = [raw[0][3], raw[1][3], raw[2][3]]
        alarm = self.limit_watch.check(
            raw_tip, [raw[0][2], raw[1][2], raw[2][2]], self._rcm_point, self.setpoint_tip,
            self.trocar_force_n, self.tip_force_n, config, rcm_on=self.law.holds_rcm,
            tip_on=self.state != State.ENTERING,
            diagnosis=lambda: self.actuator_watch.diagnosis(self._raw_a, self.setpoint_a,
                                                            config.freeze_motion_m))
        if self._act_on(alarm) or self.state == State.FAULT:
            return
        self._act_on(self.limit_watch.region(self._measured_tip() if filtered else raw_tip,
                                             self.measured_q, self.scene, self.model,
                                             holding=self.state == State.HOLDING))

    def _act_on(self, alarm: Alarm | None) -> bool:
        """A watch's alarm, if any: HOLDING for a stall (the set-point moved to where the
        robot is) or the tip beyond the safe region, FAULT for the others. True if there
        was one."""
        if alarm is None:
            return False
        code, text = alarm
        if code == Fault.ACTUATOR_STALL:
            self.hold(text, code)
            self._adopt_setpoint(self.shaper.within_limits(self._raw_a))
        elif code == Fault.OUTSIDE_SAFE_REGION:
            self.hold(text, code)
        else:
            self.fault(code, text)
        return True

    def _step_towards(self, goal: np.ndarray) -> None:
        """Move the tip set-point towards `goal` within the tip and actuator speed limits:
        the law's own step, or along the straight line by the law's solve (shaping)."""
        a = self.law.step(self, goal)
        if a is not None:
            a = self.shaper.speed_limited(np.asarray(a, dtype=float), self.setpoint_a,
                                          self.period_s)
            self.setpoint_a = self.shaper.within_limits(a)
            self.setpoint_tip = forward(actuators_to_joints(self.setpoint_a, self.model),
                                        self.model)[:3, 3]
            return
        shaped = self.shaper.towards(goal, self.setpoint_a, self.setpoint_tip,
                                     self.config.max_tip_speed_mps * self.period_s,
                                     self.period_s, self._solve_floats, self._raw_a)
        if shaped is None:  # no step keeps the lead: the period waits
            self.pacing.waited_periods += 1
        else:
            self.setpoint_a, self.setpoint_tip = shaped


def _six_floats(values) -> list[float] | None:
    """`values` as 6 plain floats if they are simply that (a float array of shape (6,), or a
    list or tuple of 6 floats), else None (then numpy's conversion decides)."""
    if type(values) is np.ndarray:
        return values.tolist() if values.shape == (6,) and values.dtype == np.float64 else None
    if type(values) in (list, tuple) and len(values) == 6 and \
            all(type(v) is float for v in values):
        return list(values)
    return None
