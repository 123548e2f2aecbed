"""The controller's supervisor: its states and holds, the handshake with the planner
(`request_next_sample`: a sample asked for, taken, reached, asked for again when late),
deltas checked or refused, and the entry and the way out along a plan's waypoints.

`Supervisor` is the base of the controller (`control.Controller`), which measures, runs
the watches and shapes the set-points: the supervisor decides what the robot does next.
Of the controller it reads the config, model and scene; the set-point (`setpoint_a`,
`setpoint_tip`, `_adopt_setpoint`); the measured state (`measured_time`, `_raw_a`,
`inside_eye`, `tip_error`, `_commanded_error`); the law (`law`, `_solve`); the period
(`period_s`); the watches' latches (`sensor_watch`, `actuator_watch`, `limit_watch`); and
the new values that wait for a rest (`_pending`, `_take_pending`).
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from eyerobot_kinematics import (
    InvalidInput,
    UnreachableTarget,
    joints_to_actuators,
    limit_violations,
    within_limits,
)

from .codes import Event, Fault, Source, State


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


def _distance(a: np.ndarray, b) -> float:
    """|a - b| of two points (3,): numpy's norm, on floats (three values: this sum)."""
    dx, dy, dz = (x - y for x, y in zip(a.tolist(), np.asarray(b, dtype=float).tolist(),
                                        strict=True))
    return math.sqrt(dx * dx + dy * dy + dz * dz)


class Refused(ValueError):
    """A delta (or a command) the controller will not execute, with the reason."""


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


class Supervisor:
    """The states, the holds, the handshake's controller side and the entry."""

    def __init__(self, path_count: int | None = None):
        self.state = State.IDLE
        self._held_state = State.IDLE
        self.text = 'waiting for the measured state'
        self._fault = Fault.NONE  # why it is in FAULT
        self.command: Command | None = None
        self.last_goal: np.ndarray | None = None     # goal of the last delta, base [m]
        self.next_sample = 0                          # index the handshake wants next
        self.requested_at: float | None = None
        self.path_count = path_count
        self.entry: list = []
        self._entry_steps = 0
        self.entry_start_a: np.ndarray | None = None
        self.entry_elapsed = 0.0
        self.tracking_path = False
        self.trace_after_entry = False
        # The delta node passes manual moves, not path samples (its delta/source): no
        # trace can go on meanwhile. False until it is heard.
        self.manual_moves_on = False
        self.last_event = (Event.NONE, 0, 0)
        self.stale = False  # the measured state is late (held for it until it is back)
        self._stale_from = -math.inf  # the measured state's time when it went stale
        # Why the controller holds: 'stale' (the state is late) passes when the state is
        # back; 'operator' (the hold service) takes moves by hand; 'stop' and 'safety'
        # (another watch's or a refused sample's) do not. _hold_code: its Fault.
        self._hold_kind = None
        self._hold_code = Fault.NONE
        self._hold_reason = ''
        self._held_command: Command | None = None  # a sample's, while a hand move runs
        self._hand_move: np.ndarray | None = None  # that hand move's delta [m], base

    @property
    def fault_code(self) -> Fault:
        """Why the controller is in FAULT or holds on its own (Fault.NONE otherwise: also
        in a hold or a stop the operator asked for)."""
        if self.state == State.FAULT:
            return self._fault
        if self.state == State.HOLDING:
            return self._hold_code
        return Fault.NONE

    @property
    def at_rest(self) -> bool:
        """Nothing moves on the controller's own course: IDLE, HOLDING (no move by hand
        under way), DONE or FAULT."""
        return self.state in (State.IDLE, State.HOLDING, State.DONE, State.FAULT) and \
            self._hand_move is None

    def _set_state(self, state: State, text: str) -> None:
        self.state, self.text = state, text
        if self._pending and self.at_rest:
            self._take_pending()  # the controller's new values that waited for a rest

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

    def hold(self, reason: str = 'hold requested', code: Fault = Fault.NONE) -> None:
        """Hold the set-point, saying `reason`: the operator's hold (Fault.NONE) or the
        controller's own, for `code` (a watch's, a refused sample's)."""
        if self.state == State.FAULT:
            return  # a fault outranks a hold; resume clears it
        kind = 'operator' if code == Fault.NONE else \
            'stale' if code == Fault.STATE_STALE else 'safety'
        self._hold_here()
        if kind != 'operator' and self._hand_move is not None:  # a watch ends a hand move:
            self.command, self._held_command = self._held_command, None  # the sample waits
            self._hand_move = None
        if self.state != State.HOLDING:
            self._held_state = self.state
            self._hold_kind, self._hold_code, self._hold_reason = kind, code, reason
        elif kind != 'stale':  # stays after a stale one
            self._hold_kind, self._hold_code, self._hold_reason = kind, code, reason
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
        problem = self.sensor_watch.release(self._raw_a, self.config.sensor_jump_m)
        if problem is not None:  # a sensor that jumped still reads off
            raise Refused(problem)
        self.actuator_watch.reset()
        if self.state == State.FAULT:
            self._drop_task()
            self._set_state(State.IDLE, f'resumed after the fault ({self.text}); idle where '
                            'the robot is')
        else:
            self._set_state(self._held_state, 'resumed')
        self._hold_kind, self._hold_code = None, Fault.NONE

    def stop(self) -> None:
        """Drop the task and hold: nothing moves until resume (then IDLE)."""
        self._hold_here()
        self._drop_task()
        if self.state == State.FAULT:
            return
        self._held_state, self._hold_kind, self._hold_code = State.IDLE, 'stop', Fault.NONE
        self._set_state(State.HOLDING, 'stopped: the task is dropped and nothing moves '
                        'until resume')

    def fault(self, code: Fault, text: str) -> None:
        """Stop (FAULT, the task dropped) for `code`, saying `text`: a watch's finding, or
        one from outside the loop (another run on the domain)."""
        self._drop_task()
        self._fault = code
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

    # Holds ------------------------------------------------------------------------------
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

    def _passing_stale_hold(self) -> bool:
        return self.state == State.HOLDING and self._hold_kind == 'stale' and \
            self._stale_hold_passes()

    def _stale_hold_passes(self) -> bool:
        """A hold on late state ends by itself when the state is back: unattended
        (resume_on_fresh_state), or nothing was moving (no fault to confirm)."""
        idle = self._held_state in (State.IDLE, State.DONE) and self.command is None
        return self.config.resume_on_fresh_state or idle

    def _state_lost(self, text: str) -> None:
        """The measured state is late (the sensor watch's STATE_STALE, saying `text`): hold
        until it is back."""
        self.stale, self._stale_from = True, self.measured_time
        self.hold(text, Fault.STATE_STALE)

    def _state_back(self) -> None:
        """The measured state is fresh again: a hold on it passes by itself, or says that
        it waits for resume; another hold says its own reason again."""
        self.stale = False
        if self.state == State.HOLDING and self._hold_kind == 'stale':
            if self._stale_hold_passes():
                self.resume()
            else:
                self.text = f'{self.text}; the measured state is back where it was ' \
                    'left: holding, resume to go on'
        elif self.state == State.HOLDING:
            self.text = self._hold_reason  # the hold it was before the state went stale

    # The handshake ----------------------------------------------------------------------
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
                self.hold(event[3], Fault.SAMPLE_REFUSED)
            return StepOutput(None, events=[event])
        if goal is None:
            return None  # a repeat of what was done or is being done: ignored
        if source == Source.MANUAL and self._takes_hand_moves():
            # The sample being moved to waits; the path goes on from where the hand puts it.
            self._held_command, self.command = self.command, None
            self._hand_move = np.asarray(delta, dtype=float).copy()  # [m], base
        elif self.state == State.HOLDING:  # a hold on late state that passes by itself:
            self._set_state(self._held_state, '')  # the move waits for the state, as a
            self._hold_kind, self._hold_code = None, Fault.NONE  # start does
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
    def awaiting_sample(self) -> bool:
        """True while a requested path sample has not come yet."""
        return (self.state == State.TRACKING and self.tracking_path and self.command is None
                and self.requested_at is not None)

    def _next_request(self, now: float) -> int | None:
        """While a path is traced and no sample is under way, at `now` [s]: the sample to
        ask the planner for (again after request_timeout_s), or None; DONE after the
        last."""
        if not (self.state == State.TRACKING and self.command is None and self.tracking_path):
            return None
        if self.path_count is not None and self.next_sample >= self.path_count:
            self.tracking_path = False
            self._set_state(State.DONE, f'path done: {self.path_count} samples reached')
        elif self.requested_at is None or \
                now - self.requested_at >= self.config.request_timeout_s:
            self.requested_at = now
            return self.next_sample
        return None

    def _reached(self, goal: np.ndarray) -> bool:
        # The seed's rule: reached when the measured tip is within the tolerance. The
        # set-point must have arrived there too, unless the law steers the measured tip
        # onto the goal with no reference of its own (jacobian).
        at_goal = self.law.steers_measured_tip or (
            _distance(self.setpoint_tip, goal) <= 1e-12 and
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

    # The entry and the way out ----------------------------------------------------------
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
                self.limit_watch.leave_the_eye()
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
