"""The one way an eyerobot node declares its parameters: a table of `Param`s (the
node's schema file, eyerobot_common.schema).

`declare_parameters(node, table)` declares each with a full ParameterDescriptor
(description, unit, range or choices, read-only flag) and returns the values; a value
of the wrong type or out of range raises ParameterError, one line naming the parameter,
the value and what is allowed. `on_set_callback(table, accept)` checks run-time changes
the same way, then calls the node's `accept(changes)`, which refuses by raising
ValueError. An old name (schema.RENAMED) given to a node is refused in one line with the
new one. docs/architecture.md, "Parameters".
"""

from collections.abc import Callable, Iterable

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    ParameterValue,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

from .schema import (  # noqa: F401 (what the nodes and tools import from here)
    EVENTS_EXECUTOR,
    EXECUTORS,
    HINT_VALUES,
    INT64,
    RENAMED,
    SHOWN_CHARACTERS,
    SINGLE_THREADED_EXECUTOR,
    Param,
    ParameterError,
    Renamed,
    Value,
    _int64,
    as_given,
    named,
    plain,
    renamed,
    shown,
)


def descriptor(param: Param) -> ParameterDescriptor:
    """The ParameterDescriptor of `param`: its description and unit, what it takes, its
    range for `ros2 param describe`, read-only or not."""
    unit = f' [{param.unit}]' if param.unit else ''
    descriptor = ParameterDescriptor(description=param.description + unit,
                                     additional_constraints=param.allowed(),
                                     read_only=param.read_only)
    if not param.is_list and param.numeric and param.low is not None and \
            param.high is not None:
        if param.element is float:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(param.low), to_value=float(param.high), step=0.0)]
        else:
            descriptor.integer_range = [IntegerRange(
                from_value=int(param.low), to_value=int(param.high), step=0)]
    return descriptor


def declare_parameters(node, table: Iterable[Param]) -> dict[str, Value]:
    """Declare every parameter of `table` on `node`; their values by name.

    Raises ParameterError (one line) for a value of the wrong type or out of range, and
    for a parameter's old name (RENAMED) among the overrides (a params file's).
    """
    table = list(table)
    # rclpy has no public reader of the --ros-args overrides; it keeps them here.
    overrides = getattr(node, '_parameter_overrides', {})
    names = [param.name for param in table]
    for name, override in overrides.items():
        if (rename := renamed(name, names)) is not None:
            raise ParameterError(rename.refusal(
                f'{rename.new}:={as_given(plain(override.value))}'))
    values = {}
    for param in table:
        if param.name in overrides:
            param.check(overrides[param.name].value)
        try:
            value = node.declare_parameter(param.name, param.default, descriptor(param)).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            raise ParameterError(f'parameter {param.name} refused: {error}; expected '
                                 f'{param.allowed()}') from None
        values[param.name] = plain(value)
    return values


def on_set_callback(table: Iterable[Param],
                    accept: Callable[[dict[str, Value]], object]) -> Callable:
    """A callback for `node.add_on_set_parameters_callback`: each change to a parameter
    of `table` is checked as at start-up, then `accept(changes)` takes them (or raises
    ValueError to refuse them all; what it returns is not passed on: rclpy answers a set
    that is taken with no reason). Changes to other parameters pass."""
    by_name = {param.name: param for param in table}

    def callback(parameters) -> SetParametersResult:
        changes = {}
        try:
            for parameter in parameters:
                param = by_name.get(parameter.name)
                if param is None:
                    continue
                value = plain(parameter.value)
                param.check(value)
                changes[param.name] = value
            if changes:
                accept(changes)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    return callback


# Parameter values as the parameter services carry them (rcl_interfaces), both ways:
# for the tools that read and set other nodes' parameters.

def native_value(value: ParameterValue):
    """A ROS parameter value as a Python value (None: not set)."""
    t = value.type
    return {ParameterType.PARAMETER_BOOL: lambda: value.bool_value,
            ParameterType.PARAMETER_INTEGER: lambda: value.integer_value,
            ParameterType.PARAMETER_DOUBLE: lambda: value.double_value,
            ParameterType.PARAMETER_STRING: lambda: value.string_value,
            ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(value.bool_array_value),
            ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(value.integer_array_value),
            ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(value.double_array_value),
            ParameterType.PARAMETER_STRING_ARRAY: lambda: list(value.string_array_value),
            }.get(t, lambda: None)()


def ros_value(native) -> ParameterValue | None:
    """A Python value as a ROS parameter value (None: no ROS type holds it)."""
    if isinstance(native, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=native)
    if isinstance(native, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=native) \
            if _int64(native) else None
    if isinstance(native, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=native)
    if isinstance(native, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=native)
    if isinstance(native, list) and native:
        kinds = {type(v) for v in native}
        if kinds == {bool}:
            return ParameterValue(type=ParameterType.PARAMETER_BOOL_ARRAY,
                                  bool_array_value=native)
        if kinds <= {int, float} and not all(_int64(v) for v in native if type(v) is int):
            return None  # an integer beyond 64 bits (and beyond a float's range, maybe)
        if kinds == {int}:
            return ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY,
                                  integer_array_value=native)
        if kinds <= {int, float}:
            return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                  double_array_value=[float(v) for v in native])
        if kinds == {str}:
            return ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY,
                                  string_array_value=native)
    return None
