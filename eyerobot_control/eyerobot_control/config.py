"""The controller's configuration: its parameters (`ControllerConfig`, SI units, built from
the controller's schema file, controller.params.yaml), checked together once, and which
of them take a new value at run time and when (`Controller.reconfigure`: at once, at the
next rest, or only at a restart)."""

from dataclasses import replace

# How long a period lasts (the loop-wide `timing`, one home: eyerobot_common.schema).
# `lockstep`: control_period_s, always (the simulator advances one period per set-point,
# and time waits while nothing is sent). `realtime`: as long as the measured state's time
# advanced since the last period, at most CATCH_UP_PERIODS periods (eyerobot_control.pacing).
from eyerobot_common.schema import LOCKSTEP, REALTIME, TIMINGS, beside, config_class  # noqa: F401

# Tuning at run time (Controller.reconfigure). A new value of these needs a restart: the
# period is the simulator's (lockstep pairs one servo_jp with one of its periods), and the
# timing decides how the node subscribes to the measured state.
RESTART_FIELDS = ('control_period_s', 'timing')
# These are taken only at rest (IDLE, HOLDING with no move by hand, DONE, FAULT): a new law
# or a new sensor offset mid-motion changes the set-point's course within one period.
AT_REST_FIELDS = ('law', 'measurement_offset')
WAITS_FOR_REST = 'waits for the next rest (IDLE, HOLDING, DONE or FAULT)'


# The controller node's parameters (controller.params.yaml); the core's are those its
# config holds, in the schema's order: the control law, its period and timing, its limits,
# gains, speeds, tolerances and watches (the others are the node's: its topics, the entry's
# options, the progress file).
PARAMETERS = beside(__file__, 'controller')
CONFIG_FIELDS = ('law', 'control_period_s', 'max_tip_speed_mps', 'reach_tolerance_m',
                 'max_delta_m', 'max_manual_delta_m', 'jacobian_gain_per_s',
                 'actuator_speed_share', 'request_timeout_s', 'state_timeout_s',
                 'resume_on_fresh_state', 'stall_tolerance_m', 'stall_time_s',
                 'max_rcm_error_m', 'max_tip_error_m', 'max_trocar_force_n', 'max_tip_force_n',
                 'freeze_periods', 'freeze_motion_m', 'sensor_jump_m', 'measurement_offset',
                 'measurement_filter_s', 'timing')
CONFIG_PARAMETERS = tuple(p for p in PARAMETERS if p.name in CONFIG_FIELDS)


class _Checks:
    """What ControllerConfig checks once made: each field as its parameter allows (an
    integer taken for a float), then how they fit together."""

    def __post_init__(self):
        for param in CONFIG_PARAMETERS:
            value = getattr(self, param.name)
            if param.element is float:  # 1 for 1.0 from Python (not from a params file)
                value = [float(v) if _whole(v) else v for v in value] if param.is_list and \
                    isinstance(value, list | tuple) else float(value) if _whole(value) else value
            try:
                param.check(value)
            except ValueError as error:
                raise ValueError(str(error).removeprefix('parameter ')) from None
            object.__setattr__(self, param.name, tuple(value) if param.is_list else value)
        if self.jacobian_gain_per_s * self.control_period_s > 1.0:
            raise ValueError('jacobian_gain_per_s * control_period_s must be <= 1 (stability)')


def _whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# The controller's parameters, checked once (SI units): a frozen dataclass of the fields
# CONFIG_FIELDS names, each with its schema's default (`ControllerConfig()`: the shipped
# defaults; `replace(config, name=value)` checks again).
ControllerConfig = config_class('ControllerConfig', CONFIG_PARAMETERS, _Checks,
                                "The controller's parameters, checked once (SI units).")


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
