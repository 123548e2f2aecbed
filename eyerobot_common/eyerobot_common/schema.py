"""A node's parameters: `Param` (name, default, description, unit, range or choices,
read-only flag; how a value is checked and refused in one line) and the schema files they
are read from, in generate_parameter_library's YAML format. No ROS: the nodes declare
them (eyerobot_common.parameters), and the pure cores build their config from them.

    PARAMETERS = schema.beside(__file__, 'sim')   # sim.params.yaml, next to the module

A schema file has one root key, the node's name, and under it an entry per parameter:

    sim:
      physics_rate_hz:
        type: double                 # bool, int, double, string, or <one of them>_array
        default_value: 1000.0
        description: physics steps per simulated second
        unit: Hz                     # ours: the unit of the value ('1': a count or ratio)
        read_only: true              # taken at start only (default: false)
        validation:
          bounds<>: [1.0, 100000.0]

The validators are generate_parameter_library's: `bounds<>`, `gt<>`, `gt_eq<>`, `lt_eq<>`,
`one_of<>`, `fixed_size<>`, `element_bounds<>`, `lower_element_bounds<>`,
`upper_element_bounds<>`, and two of ours, `eyerobot::size_one_of<>` (the list's length
is one of these) and `eyerobot::one_of_from<>` (a string one of the names that
`module:NAME` holds, a tuple of the code, or a function asked each time: the control laws
installed), so that the code's choices are not written again here. An entry `shared: NAME`
is the entry NAME of `shared.params.yaml` here (what several nodes have, written once),
with its description or default replaced if the entry gives them. A parameter that took
a new name is in RENAMED: its old name is refused in one line with the new one
(`renamed`). docs/architecture.md, "Parameters".
"""

import array
import dataclasses
import importlib
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import yaml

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
    Renamed('sim', 'mode', 'timing', 'lockstep or realtime, loop-wide'),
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
# How a loop's periods are timed (the loop-wide `timing`): `lockstep`, the simulator
# advances one control period per set-point; `realtime`, it steps on the wall clock.
LOCKSTEP, REALTIME = 'lockstep', 'realtime'
TIMINGS = (LOCKSTEP, REALTIME)
# The settings of the whole loop, written once for every node that has them (a params
# file's `/**` section): a node's own value is refused.
LOOP_WIDE = ('control_period_s', 'timing')
EXECUTORS = (EVENTS_EXECUTOR, SINGLE_THREADED_EXECUTOR)


# The schema files ------------------------------------------------------------------

SHARED = Path(__file__).with_name('shared.params.yaml')
TYPES = {'bool': bool, 'int': int, 'double': float, 'string': str}
FIELDS = {'type', 'default_value', 'description', 'unit', 'read_only', 'validation',
          'shared'}
ELEMENT = ('element_bounds<>', 'lower_element_bounds<>', 'upper_element_bounds<>')


class SchemaError(ValueError):
    """A schema file that does not say what a parameter is (the project's mistake)."""


def _read(path: Path) -> tuple[str, dict]:
    data = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
    if not isinstance(data, dict) or len(data) != 1:
        raise SchemaError(f'{path}: one root key, the node\'s name, expected')
    (node, entries), = data.items()
    if not isinstance(entries, dict) or not entries:
        raise SchemaError(f'{path}: {node}: no parameters')
    return str(node), entries


@cache
def _shared() -> dict:
    return _read(SHARED)[1]


def _choices(target: str, where: str):
    """The choices `module:NAME` holds: a tuple of strings, or a function that gives them."""
    module, _, name = str(target).partition(':')
    try:
        choices = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as error:
        raise SchemaError(f'{where}: no choices at {target!r} ({error})') from None
    if not callable(choices) and not (isinstance(choices, tuple) and all(
            isinstance(c, str) for c in choices)):
        raise SchemaError(f'{where}: {target} is neither a tuple of strings nor a function')
    return choices


def param(name: str, entry: dict, where: str = '') -> Param:
    """One entry of a schema file as a Param."""
    where = f'{where}{name}'
    if not isinstance(entry, dict):
        raise SchemaError(f'{where}: an entry (type, default_value, ...) expected')
    unknown = set(entry) - FIELDS
    if unknown:
        raise SchemaError(f'{where}: unknown fields {sorted(unknown)}; known: {sorted(FIELDS)}')
    if 'shared' in entry:
        if entry['shared'] in LOOP_WIDE and set(entry) != {'shared'}:
            raise SchemaError(f"{where}: {entry['shared']} is loop-wide: the shared entry "
                              'as it is, nothing of its own')
        base = _shared().get(entry['shared'])
        if base is None:
            raise SchemaError(f"{where}: no shared entry {entry['shared']!r} in {SHARED.name}")
        entry = {**base, **{k: v for k, v in entry.items() if k != 'shared'}}
    kind = str(entry.get('type', ''))
    element = TYPES.get(kind.removesuffix('_array'))
    if element is None:
        raise SchemaError(f'{where}: type {kind!r}; expected one of '
                          f"{sorted(TYPES) + [t + '_array' for t in TYPES]}")
    is_list = kind.endswith('_array')
    if 'default_value' not in entry:
        raise SchemaError(f'{where}: no default_value')
    default = entry['default_value']
    if element is float:  # YAML writes 1000.0 as a float, and 0 as an int
        default = [float(v) for v in default] if is_list else float(default)
    options = dict(low=None, high=None, low_open=False, choices=(), lengths=())
    for validator, arguments in (entry.get('validation') or {}).items():
        arguments = list(arguments or [])
        if is_list != (validator in ELEMENT or validator in (
                'fixed_size<>', 'eyerobot::size_one_of<>')):
            raise SchemaError(f'{where}: {validator} is not for a {kind}')
        if validator in ('bounds<>', 'element_bounds<>'):
            options['low'], options['high'] = arguments
        elif validator in ('gt_eq<>', 'lower_element_bounds<>'):
            options['low'], = arguments
        elif validator == 'gt<>':
            (options['low'],), options['low_open'] = arguments, True
        elif validator in ('lt_eq<>', 'upper_element_bounds<>'):
            options['high'], = arguments
        elif validator == 'one_of<>':
            options['choices'] = tuple(arguments[0])
        elif validator == 'fixed_size<>':
            options['lengths'] = (int(arguments[0]),)
        elif validator == 'eyerobot::size_one_of<>':
            options['lengths'] = tuple(int(n) for n in arguments[0])
        elif validator == 'eyerobot::one_of_from<>':
            options['choices'] = _choices(arguments[0], where)
        else:
            raise SchemaError(f'{where}: validator {validator!r} is not one this loader knows')
    for bound in ('low', 'high'):
        if options[bound] is not None:
            options[bound] = element(options[bound]) if element in (int, float) else \
                options[bound]
    return Param(name, default, str(entry.get('description', '')).strip(),
                 str(entry.get('unit', '')), read_only=bool(entry.get('read_only', False)),
                 **options)


def load(path: Path) -> tuple[Param, ...]:
    """The parameters of a node's schema file, in the file's order."""
    node, entries = _read(path)
    return tuple(param(name, entry, f'{Path(path).name}: {node}.')
                 for name, entry in entries.items())


def beside(module_file: str, node: str) -> tuple[Param, ...]:
    """The parameters of `node` from its schema file next to the module that runs it
    (`<node>.params.yaml`)."""
    return load(Path(module_file).with_name(f'{node}.params.yaml'))


def shared(name: str) -> Param:
    """The entry `name` of shared.params.yaml as a Param."""
    return param(name, {'shared': name}, f'{SHARED.name}: ')


def config_class(name: str, table, base: type, doc: str) -> type:
    """A frozen dataclass `name` with a field per parameter of `table`, in its order, each
    with the parameter's default (a list's as a tuple) and of its type; `base` gives its
    methods (its __post_init__ checks the values). The config of a core, whose fields and
    defaults are then written only in the schema file."""
    fields = [(p.name, tuple[p.element, ...] if p.is_list else p.element,
               dataclasses.field(default=tuple(p.default) if p.is_list else p.default))
              for p in table]
    made = dataclasses.make_dataclass(name, fields, bases=(base,), frozen=True)
    made.__doc__ = doc
    made.__module__ = base.__module__
    return made
