"""Fuzz: the launcher's params file (`eyerobot-launch --params-file`).

Mutated values, sections and structure of the packaged file, and garbled, truncated, binary
and hostile YAML: each the nodes' tables refuse is refused in one line, exit 2, before
anything starts; each taken is one rcl reads (the rule for bad input: tests/fuzzing.py).
No graph: the launcher is stopped where it would start the nodes.
"""

import random
import signal
import subprocess
import sys
import time
from collections import Counter

import pytest
import rclpy
import yaml
from fuzzing import NASTY_VALUES, nasty_text, one_line
from graph_testing import script
from rclpy.signals import SignalHandlerOptions

from eyerobot_bringup import launch
from eyerobot_common.graph import NAMESPACE
from eyerobot_planner.shapes import load_shape

pytestmark = pytest.mark.ros

PARAMS_FILES = 300  # seeded cases, besides the hand-picked ones


class _Started(Exception):
    """The launcher took the file: it would start the nodes now."""


class _NoLaunch:
    def __init__(self, names, params_file, *args, **kwargs):
        raise _Started(params_file)


def _rcl_cannot_read(params_file) -> str | None:
    """Why rcl (every node, at its start) cannot read the params file; None if it can."""
    context = rclpy.Context()
    try:
        rclpy.init(args=['--ros-args', '--params-file', str(params_file)], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as error:  # noqa: BLE001 (rclpy raises its RCLError)
        return str(error)
    rclpy.shutdown(context=context)
    return None


def _bad_by_the_tables(sections: dict) -> bool:
    """True if a section, name or value is one the nodes' tables (or the planner's shapes)
    refuse: what the launcher must refuse."""
    for key, values in sections.items():
        specs = list(launch.NODES.values()) if key == launch.ALL_NODES else \
            [s for s in launch.NODES.values() if s.node == key]
        if not specs or not isinstance(values, dict):
            return True
        for name, value in values.items():
            if name in launch.ROS_OWN:
                if not isinstance(value, bool):
                    return True
                continue
            params = [p for spec in specs for p in spec.table if p.name == name]
            if not params or any(p.problem(value) is not None for p in params):
                return True
            if key.endswith('/planner') and name == 'shape':
                try:
                    load_shape(value)
                except ValueError:
                    return True
    return False


def _mutated_values(rng, base: dict) -> tuple[str, bool]:
    """The packaged file with one section, name or value changed: its text, and whether
    the tables refuse it."""
    sections = {key: dict(section[launch.ROS_KEY]) for key, section in base.items()}
    key = rng.choice([*sections, *sections, f'{NAMESPACE}/arm', 'eyerobot/sim', '/**/sim',
                      f'{NAMESPACE}/sim/', ''])
    spec = next((s for s in launch.NODES.values() if s.node == key), None)
    names = [p.name for p in spec.table] if spec else ['executor', 'use_sim_time']
    name = rng.choice(names) if rng.random() < 0.8 else nasty_text(rng)
    value = rng.choice(NASTY_VALUES) if rng.random() < 0.7 else \
        yaml.safe_load(rng.choice(['1', '0.001', 'true', 'lockstep', 'ideal', '[0.0, 0.0]']))
    sections.setdefault(key, {})[name] = value
    text = yaml.safe_dump({k: {launch.ROS_KEY: v} for k, v in sections.items()})
    return text, _bad_by_the_tables(sections)


def _mutated_structure(rng, base: dict) -> str:
    data = {key: dict(section) for key, section in base.items()}
    key = rng.choice(list(data))
    data[key] = rng.choice([None, [], 'ros__parameters', {'ros__parameters': None},
                            {'ros__parameters': [1, 2]}, {'parameters': {}},
                            {'ros__parameters': {}, 'extra': 1},
                            {'ros__parameters': {'a': {'b': {'c': 1}}}}, 1.5])
    return yaml.safe_dump(rng.choice([data, [data], 'text', 1, {1: data}]))


def _garbled(rng, text: str) -> bytes:
    data = bytearray(text.encode('utf-8'))
    kind = rng.randrange(7)
    if kind == 0:
        return bytes(data[:rng.randrange(len(data))])  # cut short
    if kind == 1:
        for _ in range(rng.randrange(1, 20)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    if kind == 2:
        at = rng.randrange(len(data))
        return bytes(data[:at] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
                     + data[at:])
    if kind == 3:
        lines = text.splitlines(keepends=True)
        at = rng.randrange(len(lines))
        lines[at] = rng.choice(['', '\t' + lines[at], lines[at] * 2, '  ' + lines[at],
                                lines[at].replace(':', '')])
        return ''.join(lines).encode('utf-8')
    if kind == 4:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 2000)))
    if kind == 5:
        return b'\xef\xbb\xbf' + bytes(data)  # a byte-order mark
    return bytes(data).replace(b' ', b'\x00', rng.randrange(1, 5))


def _hostile_params_files() -> list[bytes]:
    bomb = '&a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]'
    for level in 'bcdefg':
        bomb = f'&{level} [' + ','.join([bomb] + [f'*{chr(ord(level) - 1)}'] * 8) + ']'
    section = '/**:\n  ros__parameters:\n    executor: '
    return [b'', b'\n', b'# only a comment\n', b'\xff\xfe\x00\x00', b'[' * 10_000,
            b'{' * 10_000, ('a: ' + '[' * 3000).encode(), (section + bomb).encode(),
            (section + '&a [*a]').encode(), (section + '1' * 5000).encode(),
            (section + '0x' + 'f' * 5000).encode(), (section + '!!python/object/apply:os.'
                                                     'system ["echo pwned"]').encode(),
            (f'{NAMESPACE}/sim:\n  ros__parameters:\n    sensor_noise_std: ['
             + ','.join(['0.0'] * 5_000) + ']').encode(),
            (f'{NAMESPACE}/planner:\n  ros__parameters:\n    shape: ' + 'x' * 300).encode(),
            (f'{NAMESPACE}/planner:\n  ros__parameters:\n    shape: /dev/zero').encode(),
            b'/**:\n  ros__parameters:\n    executor: events\n' * 3]


def test_fuzzed_params_files_are_refused_in_one_line_before_anything_starts(
        tmp_path, monkeypatch, capsys):
    rng = random.Random(20261217)
    base_text = launch.default_params_file().read_text(encoding='utf-8')
    base = yaml.safe_load(base_text)
    cases = [(data, False, ()) for data in _hostile_params_files()]
    # A change on top of the file: from a shell (undecodable bytes: surrogates), nested too
    # deeply, an integer of 5,000 digits.
    changes = ('sim.scene_file=\udcff', 'planner.shape=' + '[' * 5000,
               'controller.max_tip_speed_mps=' + '1' * 5000, 'sim.sensor_bias=&a [*a]')
    cases += [(base_text.encode('utf-8'), True, ('--set', change)) for change in changes]
    for _ in range(PARAMS_FILES):
        kind = rng.random()
        if kind < 0.5:
            text, bad = _mutated_values(rng, base)
            cases.append((text.encode('utf-8'), bad, ()))
        elif kind < 0.65:
            cases.append((_mutated_structure(rng, base).encode('utf-8'), True, ()))
        else:
            cases.append((_garbled(rng, base_text), False, ()))
    monkeypatch.setattr(launch, 'Launcher', _NoLaunch)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    path, out = tmp_path / 'params.yaml', tmp_path / 'run'
    outcome = Counter()
    started = time.monotonic()
    try:
        for data, bad, options in cases:
            path.write_bytes(data)
            capsys.readouterr()
            try:
                code = launch.main(['--params-file', str(path), '--out', str(out), *options])
            except _Started as taken:
                assert not bad, f'a params file the tables refuse was taken: {data[:300]!r}'
                unread = _rcl_cannot_read(taken.args[0])  # what the nodes would read
                assert unread is None, f'taken, but no node could read it: {unread}'
                outcome['taken (and rcl reads what the nodes get)'] += 1
                continue
            captured = capsys.readouterr()
            assert code == 2 and captured.out == '', (data[:300], captured)
            one_line(captured.err, 'eyerobot-launch: ')
            outcome['refused'] += 1
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
    took_s = time.monotonic() - started
    # The same in a process of its own, as a shell runs it: exit 2 and one line.
    path.write_bytes(b'\x00\xff\xfe binary \x89PNG')
    result = subprocess.run([sys.executable, script('eyerobot-launch'), '--params-file',
                             str(path), '--out', str(out)], capture_output=True, text=True,
                            timeout=60, stdin=subprocess.DEVNULL)
    assert result.returncode == 2 and result.stdout == '', result
    assert 'not UTF-8 text' in one_line(result.stderr, 'eyerobot-launch: ')
    assert outcome['refused'] > len(cases) // 2
    print(f'\nfuzz: eyerobot-launch, {len(cases)} params files and changes '
          f'({len(_hostile_params_files())} hand-picked files, {len(changes)} --set changes, '
          f'{PARAMS_FILES} seeded) and 1 in a process: {dict(outcome)}, in {took_s:.1f} s; '
          'every refusal one line, exit 2, nothing started')

