"""The controller's watches on the measured state: the sensors (a late state, one that came
back elsewhere, a jump, a frozen reading), the actuators against their set-points (a
stall, a slip) and the needle's limits in the eye (off the RCM, the tip off its set-point,
the forces, the retina, the safe region).

Each watch says what it found as an alarm, `(Fault, text)`, or None; the controller acts
on it (FAULT, or HOLDING for the codes that hold). A watch that latches (the limits: once,
when crossed) keeps its latch here.
"""

import math
from collections import deque

import numpy as np

from eyerobot_kinematics import ACTUATOR_NAMES, RobotModel, Scene
from eyerobot_kinematics.contacts import RETINA, contacts_at

from .codes import Fault
from .config import ControllerConfig

Alarm = tuple[Fault, str]  # what a watch found: its code and the status text

# Measured actuators this far from the set-point after a loss of state mean the robot
# moved meanwhile [m or rad].
JUMP_TOLERANCE = 1e-5
# What a fault's text says of the actuator that trails most is read off the last this
# many fresh states (20 ms at 2 ms periods): whether it stood while its set-point moved
# (blocked), moved away from its set-point (slipping) or only trails.
DIAGNOSIS_STATES = 10


def state_age(age_s: float, state_timeout_s: float) -> Alarm | None:
    """A measured state `age_s` [s] old: late beyond state_timeout_s (HOLDING)."""
    if age_s <= state_timeout_s:
        return None
    return Fault.STATE_STALE, (f'measured state is {age_s:.3f} s old '
                               f'(state_timeout_s {state_timeout_s} s)')


class SensorWatch:
    """The sensors' readings: a state that comes back elsewhere after a loss, a reading
    that jumps faster than its actuator moves (latched until it reads where it was), and
    readings that stay exactly the same while their set-points move (frozen)."""

    def __init__(self, top_speed: np.ndarray):
        self._top_speed = top_speed.tolist()  # each actuator's [m/s, rad/s]
        # Fresh states in a row in which each sensor read exactly the same, and the
        # set-points when each reading last changed.
        self._same = [0] * 6
        self._same_from: list[float] | None = None
        # After a jump: (actuator, its last trusted reading); resume waits for it.
        self._jumped: tuple[int, float] | None = None

    @staticmethod
    def moved_while_lost(a: np.ndarray, setpoint_a: np.ndarray,
                         last_a: np.ndarray | None) -> Alarm | None:
        """The state `a` back after a loss: neither where it was last measured (`last_a`)
        nor where it was sent. A real robot lags its set-point while it moves, so the
        set-point alone is not enough."""
        jump = min(float(np.max(np.abs(a - setpoint_a))),
                   float(np.max(np.abs(a - last_a))) if last_a is not None else np.inf)
        if jump <= JUMP_TOLERANCE:
            return None
        # Moving on from the old set-point could sweep the needle through the eye.
        return Fault.STATE_MOVED, (f'the measured state came back {jump * 1e3:.3f} mm away '
                                   'from where it was and from the set-point (actuators): '
                                   'stopped; check the robot')

    def check(self, a: np.ndarray, last_a: np.ndarray, setpoint_a: np.ndarray, dt: float,
              config: ControllerConfig) -> Alarm | None:
        """A fresh reading `a`, `dt` [s] after `last_a`: a sensor that jumped (faster than
        its actuator moves) at once; the freeze watch counts the equal readings."""
        # On plain floats: numpy's cost per call on six values is many times the arithmetic.
        new, old = a.tolist(), last_a.tolist()
        jump = config.sensor_jump_m
        if jump > 0:
            for i, (value, last, top) in enumerate(zip(new, old, self._top_speed, strict=True)):
                change, allowed = abs(value - last), top * dt + jump
                if change > allowed:
                    self._jumped = (i, last)
                    return Fault.SENSOR_JUMP, (
                        f'the sensor of {ACTUATOR_NAMES[i]} jumped {change * 1e6:.1f} um in '
                        f'{dt * 1e3:.1f} ms (its actuator moves at most {allowed * 1e6:.1f} '
                        'um in that time, sensor_jump_m included): stopped; resume when it '
                        'reads within sensor_jump_m of its last trusted reading again')
        if config.freeze_periods > 0:
            same, since = self._same, self._same_from
            if since is None:  # the first: every count starts here
                self._same, self._same_from = [0] * 6, setpoint_a.tolist()
                return None
            setpoint = None
            for i in range(6):  # a reading that changed: its count and set-point anew
                if new[i] == old[i]:
                    same[i] += 1
                else:
                    same[i] = 0
                    if setpoint is None:
                        setpoint = setpoint_a.tolist()
                    since[i] = setpoint[i]
        return None

    def frozen(self, setpoint_a: np.ndarray, config: ControllerConfig) -> Alarm | None:
        """A sensor that read the same for freeze_periods states while its set-point moved
        by more than freeze_motion_m (the counts start afresh once it is found)."""
        if not (config.freeze_periods > 0 and self._same_from is not None and
                max(self._same) >= config.freeze_periods):
            return None
        for i, count in enumerate(self._same):
            moved = abs(float(setpoint_a[i]) - self._same_from[i])
            if count >= config.freeze_periods and moved > config.freeze_motion_m:
                self._same = [0] * 6
                return Fault.SENSOR_FROZEN, (
                    f'the sensor of {ACTUATOR_NAMES[i]} read the same for {count} states '
                    f'while its set-point moved {moved * 1e6:.1f} um: the sensor is frozen '
                    '(or the actuator blocked): stopped')
        return None

    def release(self, a: np.ndarray, sensor_jump_m: float) -> str | None:
        """Before a resume, with the reading `a`: why not (a sensor that jumped still reads
        more than sensor_jump_m off its last trusted reading), or None, and the watch
        starts afresh."""
        if self._jumped is not None:
            i, trusted = self._jumped
            off = abs(float(a[i]) - trusted)
            if off > sensor_jump_m:
                return (f'cannot resume: the sensor of {ACTUATOR_NAMES[i]} reads '
                        f'{off * 1e6:.1f} um off its last trusted reading (more than '
                        'sensor_jump_m): check it, then restart the controller')
            self._jumped = None
        self._same = [0] * 6
        return None


class ActuatorWatch:
    """The actuators against their set-points: one that trails by more than
    stall_tolerance_m for stall_time_s (a stall: HOLDING where it is), or moves away from
    its set-point by more than half that while trailing (a slip); and what the one that
    trails most did over the last fresh states, for the faults' texts."""

    def __init__(self):
        self._lag_since: float | None = None  # since when an actuator trails [s]
        self._lag_from: list[float] | None = None  # the reading when each last kept up
        # (reading, set-point) of the last fresh states, for the diagnosis.
        self._recent: deque = deque(maxlen=DIAGNOSIS_STATES)

    def note(self, a: np.ndarray, setpoint_a: np.ndarray) -> None:
        """A reading `a` with the set-point it was read under."""
        self._recent.append((a, setpoint_a))

    def reset(self) -> None:
        """No stall counts from before (nothing was meant to move, or a resume)."""
        self._lag_since = None

    def check(self, a: np.ndarray, setpoint_a: np.ndarray, now: float,
              config: ControllerConfig) -> Alarm | None:
        """The reading `a` at `now` [s] against `setpoint_a`: a slip or a stall."""
        # On plain floats: numpy's cost per call on six values is many times the arithmetic.
        reading, setpoint = a.tolist(), setpoint_a.tolist()
        lag = [abs(r - s) for r, s in zip(reading, setpoint, strict=True)]
        worst = lag.index(max(lag))  # the first of the largest, as np.argmax
        if lag[worst] <= config.stall_tolerance_m or self._lag_from is None:
            self._lag_since, self._lag_from = None, reading
            return None
        name = ACTUATOR_NAMES[worst]
        # Away from the set-point since it last kept up: no lag does that, a slip does.
        moved = reading[worst] - self._lag_from[worst]
        towards = setpoint[worst] - reading[worst]
        if moved * towards < 0 and abs(moved) > config.stall_tolerance_m / 2:
            return Fault.ACTUATOR_SLIP, (f'actuator {name} slipped: it moved '
                                         f'{abs(moved) * 1e6:.1f} um away from its set-point '
                                         f'(now {lag[worst] * 1e6:.1f} um from it): stopped; '
                                         'check its load')
        if self._lag_since is None:
            self._lag_since = now
        elif now - self._lag_since >= config.stall_time_s:
            text = (f'actuator {name} stalled: {lag[worst] * 1e6:.1f} um behind its '
                    f'set-point for {now - self._lag_since:.3f} s (stall_tolerance_m '
                    f'{config.stall_tolerance_m * 1e6:.1f} um); holding where it is, '
                    'resume to go on')
            self._lag_since = None
            return Fault.ACTUATOR_STALL, text
        return None

    def diagnosis(self, a: np.ndarray, setpoint_a: np.ndarray, freeze_motion_m: float) -> str:
        """What the actuator that trails its set-point most did over the last fresh
        states (DIAGNOSIS_STATES): stood while its set-point moved (blocked), moved away
        from its set-point (slipping), or trails it."""
        lag = setpoint_a - a
        i = int(np.argmax(np.abs(lag)))
        name, um = ACTUATOR_NAMES[i], 1e6
        if len(self._recent) < 2:
            return f'actuator {name} is {abs(lag[i]) * um:.1f} um from its set-point'
        (r_old, s_old), (r_now, s_now) = self._recent[0], self._recent[-1]
        moved, asked = float(r_now[i] - r_old[i]), float(s_now[i] - s_old[i])
        if abs(asked) > 2 * abs(moved) and abs(asked) > freeze_motion_m:
            return (f'actuator {name} stalled: it moved {abs(moved) * um:.1f} um while its '
                    f'set-point moved {abs(asked) * um:.1f} um (now {abs(lag[i]) * um:.1f} um '
                    'behind it)')
        if moved * lag[i] < 0:
            return (f'actuator {name} slipped: it moved {abs(moved) * um:.1f} um away from its '
                    f'set-point (now {abs(lag[i]) * um:.1f} um from it)')
        return f'actuator {name} is {abs(lag[i]) * um:.1f} um from its set-point'


# The task-space limits: their config fields and codes.
_LIMITS = {'rcm': ('max_rcm_error_m', Fault.RCM_ERROR),
           'tip': ('max_tip_error_m', Fault.TIP_ERROR),
           'force': ('max_trocar_force_n', Fault.TROCAR_FORCE),
           'retina': ('max_tip_force_n', Fault.TIP_FORCE)}


class LimitWatch:
    """The needle in the eye: its task-space limits (the needle line off the RCM, the tip
    off its set-point, the force on the trocar, the retina's on the tip), each a FAULT once,
    when it is crossed (a jog back afterwards is taken); a touch of the retina (FAULT) and
    the tip beyond the eye's safe region (HOLDING), each once, when it starts."""

    def __init__(self):
        # The limits beyond which the last period was.
        self._beyond = dict.fromkeys(_LIMITS, False)
        self._outside_safe = False  # the measured tip was beyond the safe region
        self._on_retina = False

    def leave_the_eye(self) -> None:
        """Out of the eye (a retract done): the next time in starts afresh."""
        self._outside_safe = self._on_retina = False

    def check(self, tip: list[float], axis: list[float], rcm_point: list[float],
              setpoint_tip: np.ndarray, trocar_force_n: float, tip_force_n: float,
              config: ControllerConfig, *, rcm_on: bool, tip_on: bool,
              diagnosis) -> Alarm | None:
        """The limits on the measured tip pose (its position `tip` and the needle's `axis`,
        its z, 3 floats each): the RCM's with `rcm_on` (the law holds the RCM), the tip's
        with `tip_on` (not while entering); each also off at 0. `diagnosis()`: what the
        actuators did, for the text."""
        values = {
            'rcm': _line_distance(rcm_point, tip, axis) if config.max_rcm_error_m > 0 and
            rcm_on else 0.0,
            'tip': math.dist(tip, setpoint_tip.tolist())
            if config.max_tip_error_m > 0 and tip_on else 0.0,
            'force': trocar_force_n if config.max_trocar_force_n > 0 else 0.0,
            'retina': tip_force_n if config.max_tip_force_n > 0 else 0.0,
        }
        crossed, latched = None, self._beyond
        for key, value in values.items():
            beyond = value > getattr(config, _LIMITS[key][0])
            if beyond and not latched[key] and crossed is None:
                crossed = key
            latched[key] = beyond
        if crossed is None:
            return None
        what = {'rcm': f'the needle line is {values["rcm"] * 1e6:.1f} um off the RCM '
                       f'(max_rcm_error_m {config.max_rcm_error_m * 1e6:.1f} um)',
                'tip': f'the measured tip is {values["tip"] * 1e6:.1f} um from its set-point '
                       f'(max_tip_error_m {config.max_tip_error_m * 1e6:.1f} um)',
                'force': f'the needle pushes the trocar with {values["force"] * 1e3:.2f} mN '
                         f'(max_trocar_force_n {config.max_trocar_force_n * 1e3:.2f} mN)',
                'retina': f'the needle touches the retina: its tip feels '
                          f'{values["retina"] * 1e3:.2f} mN (max_tip_force_n '
                          f'{config.max_tip_force_n * 1e3:.2f} mN)'}
        return _LIMITS[crossed][1], (f'{what[crossed]}; {diagnosis()}: stopped; resume, then '
                                     'move it back or retract')

    def region(self, tip, q: np.ndarray, scene: Scene, model: RobotModel, *,
               holding: bool) -> Alarm | None:
        """The measured `tip` (base [m], 3 floats) beyond the eye's safe region (not while
        `holding`), and the needle at joints `q` touching the retina (only there can it
        reach the wall)."""
        problem = scene.safety_problem(tip)
        on_retina = []
        if problem is not None:
            on_retina = [c for c in contacts_at(q, scene, model) if c.body == RETINA]
        alarm = None
        if on_retina and not self._on_retina:
            alarm = Fault.RETINA_CONTACT, (f'the needle touches the retina '
                                           f'({on_retina[0].depth * 1e6:.1f} um deep): '
                                           'stopped; resume, then move it back')
        elif problem is not None and not self._outside_safe and not holding:
            alarm = Fault.OUTSIDE_SAFE_REGION, (f'the needle left the safe region: the '
                                                f'measured tip is {problem}; resume, then '
                                                'move it back')
        self._on_retina, self._outside_safe = bool(on_retina), problem is not None
        return alarm


def line_distance(point: list[float], T: np.ndarray) -> float:
    """Distance of `point` (3 floats) from the needle line of tip pose T (4, 4) [m]: the
    RCM error of eyerobot_kinematics.rcm_error, on plain floats for one pose."""
    return _line_distance(point, T[:3, 3].tolist(), T[:3, 2].tolist())


def _line_distance(point: list[float], tip: list[float], axis: list[float]) -> float:
    """line_distance of the line through `tip` along `axis` (3 floats each)."""
    tx, ty, tz = tip
    ax, ay, az = axis
    ox, oy, oz = point[0] - tx, point[1] - ty, point[2] - tz
    return math.sqrt((oy * az - oz * ay) ** 2 + (oz * ax - ox * az) ** 2 +
                     (ox * ay - oy * ax) ** 2)
