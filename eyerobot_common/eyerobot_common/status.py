"""The names of the message constants, read from the message classes (never retyped).

    STATE_NAMES[ControllerStatus.TRACKING] == 'TRACKING'
    EVENT_NAMES[ControllerStatus.EVENT_REACHED] == 'REACHED'
    SOURCE_NAMES[TaskDelta.SOURCE_MANUAL] == 'MANUAL'
    FAULT_NAMES[ControllerStatus.FAULT_SENSOR_JUMP] == 'SENSOR_JUMP'

The controller core, which imports no ROS, owns the same values as enums
(eyerobot_control.codes.State, Event, Source, Fault); a test proves they equal these.
"""

from eyerobot_msgs.msg import ControllerStatus, TaskDelta


def constants(message_class) -> dict[str, int]:
    """The integer constants of a message class, by name ({'IDLE': 0, ...})."""
    return {name: value for name in dir(message_class)
            if name.isupper() and isinstance(value := getattr(message_class, name), int)}


def _by_value(message_class, prefix: str = '',
              exclude: tuple[str, ...] = ()) -> dict[int, str]:
    """{value: name without `prefix`} of the constants that start with `prefix` (and with
    none of `exclude`)."""
    found = {name[len(prefix):]: value for name, value in constants(message_class).items()
             if name.startswith(prefix) and not (exclude and name.startswith(exclude))}
    return {value: name for name, value in sorted(found.items(), key=lambda item: item[1])}


STATE_NAMES = _by_value(ControllerStatus, exclude=('EVENT_', 'FAULT_'))
EVENT_NAMES = _by_value(ControllerStatus, 'EVENT_')
FAULT_NAMES = _by_value(ControllerStatus, 'FAULT_')
SOURCE_NAMES = _by_value(TaskDelta, 'SOURCE_')


def state_name(state: int) -> str:
    """'TRACKING' for ControllerStatus.TRACKING; 'state 9' for a value it does not have."""
    return STATE_NAMES.get(state, f'state {state}')


def fault_name(code: int) -> str:
    """'SENSOR_JUMP' for ControllerStatus.FAULT_SENSOR_JUMP; 'fault 99' for a value it
    does not have."""
    return FAULT_NAMES.get(code, f'fault {code}')
