"""The one way an eyerobot node declares its parameters: a table of `Param`s.

`declare_parameters(node, table)` declares each with a full ParameterDescriptor
(description, unit, range or choices, read-only flag) and returns the values; a value
of the wrong type or out of range raises ParameterError, one line naming the parameter,
the value and what is allowed. `on_set_callback(table, accept)` checks run-time changes
the same way, then calls the node's `accept(changes)`, which refuses by raising
ValueError. A parameter that took a new name is in RENAMED: its old name, given to a
node, the launcher or eyerobot-ctl, is refused in one line with the new one (`renamed`).
docs/architecture.md, "Parameters".
"""

import array
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    ParameterValue,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

Value = bool | int | float | str | list
SHOWN_CHARACTERS = 80  # of a refused value, in its one-line refusal
HINT_VALUES = 6        # of a list of integers written as floats, in the refusal's hint
INT64 = (-2 ** 63, 2 ** 63 - 1)  # what an integer parameter holds


class ParameterError(ValueError):
    """A parameter value that is refused, with one line saying why."""


def _noun(value) -> str:
    """The parameter type of a value as a user would name it, without an article."""
    for kind, noun in ((bool, 'boolean'), (int, 'integer'), (float, 'float'), (str, 'string'),
                       (list, 'list')):
        if isinstance(value, kind):
            return noun
    return type(value).__name__


def _kind(value) -> str:
    """The parameter type of a value as a user would name it: 'an integer', 'a list of
    floats'. A list's elements are named one level down only: a params file may hold a
    list of millions, lists in lists, or a list that holds itself (a YAML alias)."""
    if isinstance(value, list):
        nouns = {_noun(v) for v in value}
        return f'a list of {", ".join(sorted(n + "s" for n in nouns))}' if nouns \
            else 'an empty list'
    noun = _noun(value)
    return f'an {noun}' if noun[0] in 'aeiou' else f'a {noun}'


def plain(value):
    """A parameter value as bool, int, float, str or list (rclpy may give arrays as
    array.array or tuples)."""
    return list(value) if isinstance(value, list | tuple | array.array) else value


def _number(value: float) -> str:
    return repr(float(value)) if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Param:
    """One parameter: its name, default (which fixes its type), meaning and limits.

    Numbers (and lists of numbers) carry a unit ('1' for counts and ratios) and a
    range [low, high] (`low_open`: low itself is not allowed); strings may carry
    `choices` (or a function that gives them when asked: the control laws registered by
    then); lists carry their allowed `lengths`.
    """

    name: str
    default: Value
    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] = ()
    lengths: tuple[int, ...] = ()
    read_only: bool = True

    def __post_init__(self):
        if isinstance(self.default, tuple):
            object.__setattr__(self, 'default', list(self.default))
        problem = self.problem(self.default)
        if problem is not None:  # a mistake in the table, not the user's
            raise AssertionError(f'default of {self.name}: {problem}')

    # The type --------------------------------------------------------------------------
    @property
    def options(self) -> tuple[str, ...]:
        """The choices now."""
        return tuple(self.choices()) if callable(self.choices) else self.choices

    @property
    def is_list(self) -> bool:
        return isinstance(self.default, list)

    @property
    def element(self):
        """The Python type of the value (of each element, for a list)."""
        sample = self.default[0] if self.is_list else self.default
        return type(sample)

    @property
    def numeric(self) -> bool:
        return self.element in (int, float)

    # What is allowed -------------------------------------------------------------------
    def allowed(self) -> str:
        """What the parameter takes, in words: 'a float in (0.0, 0.05] m'."""
        noun = {bool: 'boolean', int: 'integer', float: 'float', str: 'string'}[self.element]
        unit = f' {self.unit}' if self.unit and self.unit != '1' else ''
        if self.is_list:
            count = ' or '.join(str(n) for n in self.lengths) if self.lengths else 'any number of'
            text = f'a list of {count} {noun}s'
        else:
            text = f'an {noun}' if noun[0] in 'aeiou' else f'a {noun}'
        if self.low is not None or self.high is not None:
            low = '-inf' if self.low is None else _number(self.low)
            high = 'inf' if self.high is None else _number(self.high)
            text += f"{' each' if self.is_list else ''} in {'(' if self.low_open else '['}" \
                    f'{low}, {high}]'
        if options := self.options:
            text += ': ' + ', '.join(repr(c) for c in options)
        return text + unit

    def problem(self, value) -> str | None:
        """Why `value` is not allowed, or None."""
        value = plain(value)
        values = value if isinstance(value, list) else [value]
        if isinstance(value, list) != self.is_list or not all(
                type(v) is self.element for v in values):
            hint = ''
            if self.element is float and all(type(v) is int and v.bit_length() <= 256
                                             for v in values):
                more = ', ...' if len(values) > HINT_VALUES else ''
                hint = f" (write {', '.join(f'{v}.0' for v in values[:HINT_VALUES])}{more})"
            return f'{_kind(value)}; expected {self.allowed()}{hint}'
        if self.is_list and self.lengths and len(values) not in self.lengths:
            return f'{len(values)} values; expected {self.allowed()}'
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                return f'not finite; expected {self.allowed()}'
            if isinstance(v, int) and not _int64(v):  # (and beyond a float, maybe)
                return f'beyond 64 bits; expected {self.allowed()}'
            if self.element is str and not _utf8(v):  # a YAML escape or a shell's bytes
                return f'not UTF-8 text; expected {self.allowed()}'
            if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
                return f'out of range; expected {self.allowed()}'
            if self.high is not None and v > self.high:
                return f'out of range; expected {self.allowed()}'
            if self.choices and v not in self.options:
                return f'not one of the choices; expected {self.allowed()}'
        return None

    def check(self, value) -> None:
        value = plain(value)
        problem = self.problem(value)
        if problem is not None:
            raise ParameterError(f'parameter {self.name}:={shown(value)} refused: {problem}')

    def descriptor(self) -> ParameterDescriptor:
        unit = f' [{self.unit}]' if self.unit else ''
        descriptor = ParameterDescriptor(description=self.description + unit,
                                         additional_constraints=self.allowed(),
                                         read_only=self.read_only)
        if not self.is_list and self.numeric and self.low is not None and \
                self.high is not None:
            if self.element is float:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
            else:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=0)]
        return descriptor


@dataclass(frozen=True)
class Renamed:
    """A node's parameter that took a new name. The old one given (`-p`, a params file,
    `eyerobot-launch --set`, `eyerobot-ctl param`) is refused with the new one: an unknown
    name is not taken, and a node run on its default instead would say nothing of it."""

    node: str  # the node's name under the graph's namespace: 'controller'
    old: str
    new: str
    what: str  # the parameter, in a few words

    def refusal(self, example: str) -> str:
        """One line: the old name, the new one and `example`, the new one as the tool
        that refuses writes it ('law:=jacobian', '--set controller.law=jacobian')."""
        return f'{self.node} parameter {self.old!r} is now {self.new!r} ({self.what}): ' \
            f'{example}'


# Every parameter that took a new name, in one place: each tool that takes parameter
# names (the node main, the launcher, eyerobot-ctl) refuses the old names with these.
RENAMED = (
    # The simulator's `mode` (lockstep or realtime) is its own; the controller's was its
    # control law.
    Renamed('controller', 'mode', 'law', 'the control law'),
)


def renamed(name: str, declared: Iterable[str]) -> Renamed | None:
    """The rename of `name` on a node that declares `declared` (the new name, and not
    the old one, among them), or None."""
    declared = set(declared)
    return next((r for r in RENAMED if r.old == name and r.new in declared and
                 name not in declared), None)


def as_given(value) -> str:
    """A value as a user writes it after `:=` or `=`: text as it is (short and
    printable), anything else as shown()."""
    return value if isinstance(value, str) and value.isprintable() and \
        len(value) <= SHOWN_CHARACTERS else shown(value)


def named(text) -> str:
    """A client's name (a topic, a header, a path) in a one-line refusal: as it is, or
    quoted and cut short (shown) where it would not keep the line one short line."""
    text = str(text)
    return text if text.isprintable() and len(text) <= SHOWN_CHARACTERS else shown(text)


def shown(value) -> str:
    """The value as `-p name:=value` writes it, cut at SHOWN_CHARACTERS (built no further
    than that: a value may be a list of millions, or hold itself)."""
    text, size = [], 0
    for part in _shown_parts(value):
        text.append(part)
        size += len(part)
        if size > SHOWN_CHARACTERS:
            return ''.join(text)[:SHOWN_CHARACTERS - 3] + '...'
    return ''.join(text)


def _shown_parts(value):
    if isinstance(value, list):
        yield '['
        for i, v in enumerate(value):
            if i:
                yield ','
            yield from _shown_parts(v)
        yield ']'
    elif isinstance(value, str):
        yield repr(value[:SHOWN_CHARACTERS + 1])
    elif isinstance(value, bool):
        yield str(value).lower()
    elif isinstance(value, int) and value.bit_length() > 256:  # Python writes no more
        yield f'<an integer of {value.bit_length()} bits>'      # than 4,300 digits
    else:
        yield str(value)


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
            value = node.declare_parameter(param.name, param.default, param.descriptor()).value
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


def _int64(value: int) -> bool:
    return INT64[0] <= value <= INT64[1]


def _utf8(text: str) -> bool:
    """True if the text is UTF-8 text (a lone surrogate is not: rcl cannot read it)."""
    try:
        text.encode('utf-8')
    except UnicodeEncodeError:
        return False
    return True


# Parameters that several nodes have, written once. ------------------------------------

EVENTS_EXECUTOR, SINGLE_THREADED_EXECUTOR = 'events', 'single_threaded'


def executor() -> Param:
    """The executor that spins the node (eyerobot_common.nodes.run_node)."""
    return Param('executor', EVENTS_EXECUTOR, "the executor that spins the node: 'events' "
                 "(rclpy's EventsExecutor) or 'single_threaded' (rclpy's default, the "
                 'fallback)', choices=(EVENTS_EXECUTOR, SINGLE_THREADED_EXECUTOR))


def scene_file() -> Param:
    return Param('scene_file', '', 'scene YAML file; empty = the default scene of '
                 'eyerobot_kinematics')


def server_address(port: int, server: str) -> tuple[Param, Param]:
    """host and port of a server a node runs (the Foxglove bridge's, the panel's)."""
    return (Param('host', '127.0.0.1', f'address the {server} listens on (127.0.0.1: this '
                  'machine only)'),
            Param('port', port, f'port of the {server} (0: any free port, logged)', '1', 0,
                  65535))


def control_period(default: float, description: str) -> Param:
    return Param('control_period_s', default, description, 's', 1e-5, 1.0)


def fault_injection(what: str, seed: int) -> tuple[Param, Param]:
    """drop_share and drop_seed (eyerobot_common.faults.Dropper) of a node."""
    return (Param('drop_share', 0.0, f'fault injection: share of {what} not sent', '1',
                  0.0, 0.99),
            Param('drop_seed', seed, 'seed of the drop_share random choice', '1', 0, 2 ** 31))


def link_delay(what: str) -> Param:
    """link_delay_s (eyerobot_common.faults.LinkDelay) of a node: `what` leaves this late."""
    return Param('link_delay_s', 0.0, f'fault injection: every message on {what} leaves this '
                 "much later, in order (a network link's delay); 0 = at once", 's', 0.0, 1.0)
