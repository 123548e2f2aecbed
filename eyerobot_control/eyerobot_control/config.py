"""The controller's configuration: its parameters (`ControllerConfig`, SI units), checked
together once, and which of them take a new value at run time and when
(`Controller.reconfigure`: at once, at the next rest, or only at a restart)."""

import math
from dataclasses import dataclass, replace

from . import laws
from .laws import RCM

# How long a period lasts. `lockstep`: control_period_s, always (the simulator advances
# one period per set-point, and time waits while nothing is sent). `realtime`: as long
# as the measured state's time advanced since the last period, at most CATCH_UP_PERIODS
# periods (eyerobot_control.pacing).
LOCKSTEP, REALTIME = 'lockstep', 'realtime'
TIMINGS = (LOCKSTEP, REALTIME)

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


def reconfigured(config: ControllerConfig, pending: dict,
                 changes: dict) -> tuple[ControllerConfig, dict]:
    """(`config` with the `changes` that are taken at once, the new values of
    AT_REST_FIELDS among them, which wait for the next rest). Every field is checked
    together with the others and with the `pending` values still waiting, as at start-up;
    an unknown field or one of RESTART_FIELDS is refused (ValueError)."""
    unknown = sorted(set(changes) - set(ControllerConfig.__dataclass_fields__))
    if unknown:
        raise ValueError(f'{unknown[0]} is no field of the controller\'s config')
    restart = [name for name in RESTART_FIELDS if name in changes and
               changes[name] != getattr(config, name)]
    if restart:
        raise ValueError(f'{restart[0]} takes a new value only when the controller '
                         'starts (it must match the simulator\'s)')
    wanted = replace(config, **{**pending, **changes})  # checks them all (ValueError)
    now = replace(config, **{k: getattr(wanted, k) for k in changes
                             if k not in AT_REST_FIELDS})
    return now, {k: getattr(wanted, k) for k in changes if k in AT_REST_FIELDS}
