"""The sweep file of `eyerobot-sweep`: which runs a sweep makes, checked whole before any
run starts.

    name: laws-on-a-square        # optional (default: the file's name)
    fixed:                        # every run's settings
      shape: square
      params: {planner.scale_m: 0.1e-3}
    grid:                         # every combination of these values
      law: [rcm, jacobian]
      params: {controller.measurement_filter_s: [0.0, 0.02]}
    monte_carlo:                  # this many runs of each combination, each drawing anew
      runs: 4
      seed: 7                     # the sweep's own: the same draws every time
      draw:
        seed: {integers: [0, 999999]}
        params: {planner.rotation_rad: {uniform: [0.0, 1.5708]}}

A setting is one of SETTINGS (Experiment's keywords) or, under `params`, a node's
parameter as `NODE.NAME`; each is given in one section. Each entry is checked against the
nodes' tables as it is read, then every run is built as `Experiment(...)` builds it, so a
sweep that would refuse one of its runs runs none; a refusal is one line naming the file
and the entry. The guide: docs/guides/sweeps.md.
"""

import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from eyerobot_common.cli import YAML_ERRORS
from eyerobot_common.parameters import shown
from eyerobot_common.schema import LOOP_WIDE

from .experiment import IN_PROCESS, KEYWORDS, TASKS, Experiment, ExperimentError, settings

SECTIONS = ('name', 'fixed', 'grid', 'monte_carlo')
MONTE_CARLO = ('runs', 'seed', 'draw')
# The settings beside the nodes' parameters: Experiment's keywords (each a parameter,
# experiment.KEYWORDS) and its task. A later axis (the robot instance, the eye's motion)
# is one more name here, and one more keyword of Experiment.
SETTINGS = (*KEYWORDS, 'task')
PARAMS = 'params'
# The distributions of monte_carlo.draw, each {NAME: [its two numbers]} or, for choice,
# {choice: [the values]}.
DISTRIBUTIONS = {
    'uniform': 'uniform: [low, high], any number between',
    'log_uniform': 'log_uniform: [low, high], 0 < low: uniform in the logarithm',
    'normal': 'normal: [mean, standard deviation]',
    'integers': 'integers: [low, high], an integer from low to high, both included',
    'choice': 'choice: [a, b, ...], one of the values, each as likely',
}
MAX_RUNS = 1_000_000  # a sweep larger than this is a typo


class SweepError(ValueError):
    """A sweep file refused: one line naming the file and the entry."""


@dataclass(frozen=True)
class Run:
    """One run of a sweep: Experiment(**kwargs); what the sweep varies, and every
    parameter it runs with (by node, as Experiment.run() reports them)."""

    run_id: str
    kwargs: dict
    swept: dict
    settings: dict

    @property
    def task(self) -> str:
        return self.kwargs.get('task', 'trace')

    def plain(self) -> dict:
        return {'run_id': self.run_id, 'kwargs': self.kwargs, 'swept': self.swept,
                'settings': self.settings}


@dataclass(frozen=True)
class Sweep:
    """A sweep file read and expanded: its runs in order."""

    path: Path
    name: str
    runs: tuple[Run, ...]
    swept: tuple[str, ...]  # the settings it varies (grid, then draws), as the file names them
    layout: str             # how the runs come about, e.g. 'grid law 2 x monte carlo 3'

    def digest(self) -> str:
        """Of every run's id, keywords and settings: two sweeps of the same digest make the
        same runs."""
        text = json.dumps([run.plain() for run in self.runs], sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Draw:
    """A distribution of monte_carlo.draw."""

    kind: str
    args: tuple

    def sample(self, rng: np.random.Generator):
        if self.kind == 'uniform':
            return float(rng.uniform(*self.args))
        if self.kind == 'log_uniform':
            return float(math.exp(rng.uniform(*map(math.log, self.args))))
        if self.kind == 'normal':
            return float(rng.normal(*self.args))
        if self.kind == 'integers':
            return int(rng.integers(self.args[0], self.args[1], endpoint=True))
        return self.args[int(rng.integers(len(self.args)))]


# YAML 1.2's numbers: PyYAML (YAML 1.1) reads 5e-5 as a string, and a sweep file is full
# of small SI values. libyaml's parser where PyYAML has it (eyerobot_common.cli).
class _Loader(getattr(yaml, 'CSafeLoader', yaml.SafeLoader)):
    pass


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'), list('-+0123456789'))


def read(path: str | Path) -> Sweep:
    """The sweep file at `path`, checked and expanded; SweepError says what is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else error
        raise SweepError(f'{path}: cannot read it: {reason}') from None
    try:
        data = yaml.load(text, Loader=_Loader)
    except YAML_ERRORS as error:
        raise SweepError(f'{path}: not YAML: {" ".join(str(error).split())}') from None
    return parse(data, path)


def parse(data, path: Path) -> Sweep:
    """A sweep from the sweep file's contents (`path` names it in messages)."""
    return _Reader(path).sweep(data)


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def refuse(self, entry: str, problem: str) -> SweepError:
        return SweepError(f'{self.path}: {entry}: {problem}' if entry else
                          f'{self.path}: {problem}')

    def sweep(self, data) -> Sweep:
        if not isinstance(data, Mapping):
            raise self.refuse('', 'expected a mapping of ' + ', '.join(SECTIONS) +
                              f'; got {_kind(data)}')
        for key in data:
            if key not in SECTIONS:
                raise self.refuse('', f'unknown key {shown(key)}; the keys: '
                                  f"{', '.join(SECTIONS)}")
        name = data.get('name', self.path.stem)
        if not isinstance(name, str) or not name.strip():
            raise self.refuse('name', f'expected a text, got {shown(name)}')
        fixed = self.section(data, 'fixed')
        grid = self.section(data, 'grid')
        for key, values in grid.items():
            if not isinstance(values, list):
                raise self.refuse(_entry('grid', key), 'expected a list of values, got '
                                  f'{shown(values)}')
            if not values:
                raise self.refuse(_entry('grid', key), 'an empty list: a grid axis needs '
                                  'one value or more')
        runs, seed, draws = self.monte_carlo(data.get('monte_carlo'))
        given = {}
        for section, values in (('fixed', fixed), ('grid', grid),
                                ('monte_carlo.draw', draws)):
            for key in values:
                if key in given:
                    raise self.refuse(_entry(section, key), f'also in {given[key]}: give '
                                      'each setting in one section')
                given[key] = section
        self.check_fixed(fixed)
        for key, values in grid.items():
            for i, value in enumerate(values):
                self.check({**fixed, key: value}, f'{_entry("grid", key)}[{i}]')
        count = math.prod(len(v) for v in grid.values()) * runs
        if count > MAX_RUNS:
            raise self.refuse('', f'{count} runs; at most {MAX_RUNS}')
        combinations = [dict(zip(grid, values, strict=True)) for values in
                        itertools.product(*grid.values())]
        width = max(4, len(str(count)))
        expanded, built = [], {}
        for combination in combinations:
            for i in range(runs if draws else 1):
                drawn = {key: _draw(spec, seed, i, key) for key, spec in draws.items()}
                for key, value in drawn.items():
                    self.check({**fixed, key: value}, f'{_entry("monte_carlo.draw", key)} '
                               f'(draw {i}: {shown(value)})')
                values = {**fixed, **combination, **drawn}
                run_id = f'r{len(expanded) + 1:0{width}d}'
                expanded.append(self.run(run_id, values, (*grid, *draws), built))
        layout = ' x '.join([f'grid {key} {len(v)}' for key, v in grid.items()] +
                            ([f'monte carlo {runs}'] if draws else [])) or 'one run'
        return Sweep(self.path, name.strip(), tuple(expanded), (*grid, *draws), layout)

    def section(self, data, section: str) -> dict:
        """A section's settings as {name: value}: SETTINGS by name, params as NODE.NAME."""
        values = data.get(section)
        if values is None:
            return {}
        if not isinstance(values, Mapping):
            raise self.refuse(section, 'expected a mapping of settings (' +
                              ', '.join((*SETTINGS, PARAMS)) + f'); got {_kind(values)}')
        found = {}
        for key, value in values.items():
            if key == PARAMS:
                if not isinstance(value, Mapping):
                    raise self.refuse(f'{section}.{PARAMS}', 'expected a mapping of NODE.NAME: '
                                      f'value; got {_kind(value)}')
                for name, v in value.items():
                    if not isinstance(name, str) or ('.' not in name and
                                                     name not in LOOP_WIDE):
                        raise self.refuse(f'{section}.{PARAMS}', f'{shown(name)}: expected '
                                          'NODE.NAME, NODE one of '
                                          f"{', '.join(n for n in IN_PROCESS if n != 'loop')}"
                                          f", or a loop-wide NAME ({', '.join(LOOP_WIDE)})")
                    found[name] = v
            elif key in SETTINGS:
                found[key] = value
            else:
                raise self.refuse(section, f'unknown setting {shown(key)}; the settings: '
                                  f"{', '.join(SETTINGS)}, and {PARAMS} (NODE.NAME: value)")
        return found

    def monte_carlo(self, section) -> tuple[int, int, dict]:
        """(runs, seed, {name: Draw or a list of them and values}); (1, 0, {}) without."""
        if section is None:
            return 1, 0, {}
        if not isinstance(section, Mapping):
            raise self.refuse('monte_carlo', 'expected a mapping of ' +
                              ', '.join(MONTE_CARLO) + f'; got {_kind(section)}')
        for key in section:
            if key not in MONTE_CARLO:
                raise self.refuse('monte_carlo', f'unknown key {shown(key)}; the keys: '
                                  f"{', '.join(MONTE_CARLO)}")
        for key in MONTE_CARLO:
            if key not in section:
                raise self.refuse('monte_carlo', f'no {key}: ' + {
                    'runs': 'how many runs of each combination',
                    'seed': "the sweep's own seed (an integer >= 0): the draws repeat with it",
                    'draw': 'the settings each run draws'}[key])
        runs, seed = section['runs'], section['seed']
        if not _integer(runs) or not 1 <= runs <= MAX_RUNS:
            raise self.refuse('monte_carlo.runs', f'expected an integer in [1, {MAX_RUNS}], '
                              f'got {shown(runs)}')
        if not _integer(seed) or seed < 0:
            raise self.refuse('monte_carlo.seed', f'expected an integer >= 0, got {shown(seed)}')
        draws = self.section(section, 'draw')
        if not draws:
            raise self.refuse('monte_carlo.draw', 'nothing to draw: name a setting or more '
                              '(a value that does not vary goes in fixed)')
        return runs, seed, {key: self.distribution(spec, _entry('monte_carlo.draw', key))
                            for key, spec in draws.items()}

    def distribution(self, spec, entry: str):
        """A Draw, or a list of Draws and values (each element drawn on its own)."""
        if isinstance(spec, list) and spec:
            elements = [self.distribution(s, f'{entry}[{i}]') if isinstance(s, Mapping)
                        else s for i, s in enumerate(spec)]
            if not any(isinstance(e, Draw) for e in elements):
                raise self.refuse(entry, 'a list of values, none drawn; a value that does '
                                  'not vary goes in fixed, one that a grid gives in grid')
            return elements
        kinds = ', '.join(DISTRIBUTIONS)
        if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in \
                DISTRIBUTIONS:
            raise self.refuse(entry, f'expected a distribution, one of {kinds} (e.g. '
                              f'{{uniform: [0.0, 1.0]}}); got {shown(spec)}')
        kind, args = next(iter(spec.items()))
        usage = DISTRIBUTIONS[kind]
        if kind == 'choice':
            if not isinstance(args, list) or not args:
                raise self.refuse(entry, f'{usage}; got {shown(args)}')
            return Draw(kind, tuple(args))
        numbers = isinstance(args, list) and len(args) == 2 and all(
            isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a)
            for a in args)
        if not numbers:
            raise self.refuse(entry, f'{usage}; got {shown(args)}')
        low, high = args
        wrong = {'uniform': not low < high, 'log_uniform': not 0 < low < high,
                 'normal': high < 0,
                 'integers': not (_integer(low) and _integer(high) and low <= high)}[kind]
        if wrong:
            raise self.refuse(entry, f'{usage}; got {shown(args)}')
        return Draw(kind, (low, high))

    def check_fixed(self, fixed: dict) -> None:
        """The fixed settings together; if refused, the first entry refused on its own."""
        try:
            _settings(fixed)
        except ExperimentError as error:
            for key, value in fixed.items():
                try:
                    _settings({key: value})
                except ExperimentError as alone:
                    raise self.refuse(_entry('fixed', key), str(alone)) from None
            raise self.refuse('fixed', str(error)) from None

    def check(self, values: dict, entry: str) -> None:
        """One entry's value with the fixed settings: its name, type and range."""
        try:
            _settings(values)
        except ExperimentError as error:
            raise self.refuse(entry, str(error)) from None

    def run(self, run_id: str, values: dict, swept: tuple, built: dict) -> Run:
        """A run of these settings, built as Experiment builds it (once for settings that
        differ only in the sensor seed: the rest of its checks do not see the seed)."""
        kwargs = _arguments(values)
        swept_values = {key: values[key] for key in swept}
        try:
            every = _settings(values)
            key = json.dumps({**every, 'sim': {**every['sim'], 'sensor_seed': None},
                              'task': kwargs.get('task')}, sort_keys=True, default=str)
            if key not in built:
                Experiment(**kwargs)
                built[key] = True
        except ExperimentError as error:
            varied = ', '.join(f'{k} {shown(v)}' for k, v in swept_values.items())
            raise self.refuse(f'run {run_id}' + (f' ({varied})' if varied else ''),
                              str(error)) from None
        return Run(run_id, kwargs, swept_values,
                   {node: {k: v for k, v in every[node].items() if k in IN_PROCESS[node]}
                    for node in IN_PROCESS})


def _arguments(values: dict) -> dict:
    """Experiment's keyword arguments for a run's settings {name: value}."""
    kwargs = {key: values[key] for key in SETTINGS if key in values}
    params = {key: value for key, value in values.items() if key not in SETTINGS}
    if params:
        kwargs['params'] = params
    return kwargs


def _settings(values: dict) -> dict:
    """experiment.settings() of a run's settings; the task checked as Experiment checks it."""
    kwargs = _arguments(values)
    task = kwargs.pop('task', 'trace')
    if task not in TASKS:
        raise ExperimentError(f'task must be one of {TASKS}, got {shown(task)}')
    return settings(**kwargs)


def _draw(spec, seed: int, i: int, key: str):
    """Draw `i` of a setting: from a stream of its own (the sweep's seed, the draw, the
    setting's name), so a setting's draws stay what they were when another is added or
    more runs are asked for, and draw i is the same in every combination of the grid."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(
        i, zlib.crc32(key.encode()))))
    if isinstance(spec, list):
        return [e.sample(rng) if isinstance(e, Draw) else e for e in spec]
    return spec.sample(rng)


def _entry(section: str, key: str) -> str:
    return f'{section}.{key}' if key in SETTINGS else f'{section}.{PARAMS}.{key}'


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _kind(value) -> str:
    return {list: 'a list', dict: 'a mapping', str: 'a text', type(None): 'nothing'}.get(
        type(value), shown(value))
