"""The panel's protocol, no ROS: every command the page may send is checked on the
server (the expected refusals worked out by hand), and the views' geometry."""

import json
import math
import random
from collections import Counter

import numpy as np
import pytest

from eyerobot_kinematics import default_scene
from eyerobot_panel.protocol import (
    MAX_FILENAME_BYTES,
    MAX_JOG_UM,
    MAX_MESSAGE_BYTES,
    OPS,
    SHAPES,
    Command,
    ProtocolError,
    RateLimit,
    Series,
    Trace,
    Views,
    parse_command,
)

SCENE = default_scene()


@pytest.mark.parametrize('message, command', [
    ({'id': 1, 'op': 'enter'}, Command(1, 'enter')),
    ({'id': 0, 'op': 'retract'}, Command(0, 'retract')),
    ({'id': 2, 'op': 'shape', 'name': 'heart'}, Command(2, 'shape', name='heart')),
    ({'id': 3, 'op': 'shape', 'file': '0 0 1 0\n', 'filename': 'a.txt'},
     Command(3, 'shape', file_text='0 0 1 0\n', filename='a.txt')),
    ({'id': 4, 'op': 'jog', 'dx_um': 10}, Command(4, 'jog', delta_um=(10.0, 0.0, 0.0))),
    ({'id': 5, 'op': 'jog', 'dy_um': -2.5, 'dz_um': 1},
     Command(5, 'jog', delta_um=(0.0, -2.5, 1.0))),
    ({'id': 6, 'op': 'manual', 'on': True}, Command(6, 'manual', on=True)),
    ({'id': 7, 'op': 'manual', 'on': False}, Command(7, 'manual', on=False)),
])
def test_commands_are_read(message, command):
    assert parse_command(json.dumps(message)) == command


@pytest.mark.parametrize('text, words, id_', [
    ('junk', 'not JSON', None),
    ('[1, 2]', 'a JSON object', None),
    ('{"op": "enter"}', '"id" must be an integer', None),
    ('{"id": true, "op": "enter"}', '"id" must be an integer', None),
    ('{"id": -1, "op": "enter"}', '"id" must be an integer', None),
    ('{"id": 1.5, "op": "enter"}', '"id" must be an integer', None),
    ('{"id": 7, "op": "launch"}', "unknown op 'launch'", 7),
    ('{"id": 7, "op": "enter", "now": 1}', 'enter: unknown field(s) now', 7),
    ('{"id": 7, "op": "shape"}', 'give "name"', 7),
    ('{"id": 7, "op": "manual"}', 'manual: "on" must be true or false', 7),
    ('{"id": 7, "op": "manual", "on": 1}', 'manual: "on" must be true or false', 7),
    ('{"id": 7, "op": "manual", "on": true, "off": 1}', 'manual: unknown field(s) off', 7),
    ('{"id": 7, "op": "shape", "name": "heart", "file": "0 0"}', 'give "name"', 7),
    ('{"id": 7, "op": "shape", "name": "star"}', "unknown shape 'star'", 7),
    ('{"id": 7, "op": "shape", "file": "  "}', 'the text of a shape file', 7),
    ('{"id": 7, "op": "shape", "file": 12}', 'the text of a shape file', 7),
    ('{"id": 7, "op": "jog", "dx_um": NaN}', '"dx_um" must be a finite number', 7),
    ('{"id": 7, "op": "jog", "dy_um": "10"}', '"dy_um" must be a finite number', 7),
    ('{"id": 7, "op": "jog", "dz_um": true}', '"dz_um" must be a finite number', 7),
    ('{"id": 7, "op": "jog"}', 'no move', 7),
    # 600 and 800 um: a 1,000 um move is the most (the controller's max_manual_delta_m).
    ('{"id": 7, "op": "jog", "dx_um": 600, "dy_um": 800.1}', 'the move is 1000.1 um long',
     7),
    # Each of these left the page without an answer (an exception in the server's task).
    ('{"id": 7, "op": "jog", "dx_um": 1' + '0' * 400 + '}', '"dx_um" must be a finite number',
     7),
    ('[' * 100_000 + ']' * 100_000, 'not JSON: nested too deeply', None),
    ('{"id": 7, "op": "shape", "file": "0 0\\n1 1", "filename": "a\\u0000b.txt"}',
     '"filename" must be a short text', 7),
    ('{"id": 7, "op": "shape", "file": "0 0\\n1 1", "filename": "' + '\\u00e9' * 101 + '"}',
     '"filename" must be a short text', 7),  # 202 bytes of UTF-8
    ('{"id": 7, "op": "shape", "file": "0 0\\n1 1", "filename": "\\ud800.txt"}',
     '"filename" must be a short text', 7),
    ('{"id": 7, "op": "shape", "file": "0 0\\n\\ud800"}', 'the text of a shape file', 7),
    # A name with a line break: the planner's refusal, which names the file, was two lines.
    ('{"id": 7, "op": "shape", "file": "nan", "filename": "a\\nb.txt"}',
     '"filename" must be a short text', 7),
])
def test_junk_is_refused_with_the_reason(text, words, id_):
    with pytest.raises(ProtocolError, match=words.replace('(', r'\(').replace(')', r'\)')) \
            as refused:
        parse_command(text)
    assert refused.value.id == id_


def test_a_message_too_large_is_refused_unread():
    text = json.dumps({'id': 1, 'op': 'shape', 'file': 'x' * MAX_MESSAGE_BYTES})
    with pytest.raises(ProtocolError, match='more than'):
        parse_command(text)
    with pytest.raises(ProtocolError, match='JSON text frames'):
        parse_command(b'{"id": 1, "op": "enter"}')


def test_the_rate_limit_allows_so_many_a_second():
    limit = RateLimit(3)
    assert [limit.allow(t) for t in (0.0, 0.1, 0.2, 0.3, 0.9)] == [True, True, True,
                                                                 False, False]
    assert limit.allow(1.05)  # the first has left the last second


def test_the_plots_keep_at_most_their_rate_and_hand_out_each_point_once():
    series = Series(rate_hz=50.0)
    for k in range(100):  # a status every 2 ms of sim time for 0.2 s
        series.add(k * 0.002, tip_error_um=k, rcm_error_um=0.5, force_mn=None)
    taken = series.take()
    assert taken['t'] == pytest.approx([0.02 * k for k in range(10)])  # every 10th: 50 Hz
    assert taken['tip_error_um'] == [10 * k for k in range(10)]
    assert taken['force_mn'] == [None] * 10
    assert series.take() == {}
    series.add(0.0, tip_error_um=math.nan)  # time went back (a new run): taken again
    assert series.take() == {'t': [0.0], 'tip_error_um': [None], 'rcm_error_um': [None],
                             'force_mn': [None]}


def test_the_trace_keeps_a_point_when_the_tip_moved_its_step():
    trace = Trace(step_mm=0.002)
    for x in (0.0, 0.001, 0.0021, 0.003, 0.0045):
        trace.add((x, 0.0))
    assert trace.take() == [[0.0, 0.0], [0.0021, 0.0], [0.0045, 0.0]]
    assert trace.take() == []


def test_the_views_put_the_shape_centre_at_the_origin_and_the_trocar_before_it():
    views = Views(SCENE)
    np.testing.assert_allclose(views.plane(SCENE.shape_centre), [0, 0], atol=1e-12)
    # Along the trocar axis the RCM is shape_depth before the shape centre, the outer end
    # another trocar length before it; both on the axis, so at height 0.
    depth, length = SCENE.shape_depth * 1e3, SCENE.trocar_length * 1e3
    np.testing.assert_allclose(views.side(SCENE.rcm_point), [-depth, 0], atol=1e-9)
    np.testing.assert_allclose(views.side(SCENE.trocar_outer), [-depth - length, 0],
                               atol=1e-9)
    up = SCENE.shape_centre + 1e-3 * SCENE.shape_plane_axes[1]  # 1 mm up in the plane
    np.testing.assert_allclose(views.plane(up), [0, 1], atol=1e-9)
    np.testing.assert_allclose(views.side(up), [0, 1], atol=1e-9)
    hello = views.hello()
    assert hello['side']['eye_radius_mm'] == pytest.approx(SCENE.eye_radius * 1e3)
    assert hello['side']['rcm'] == pytest.approx([-depth, 0], abs=1e-6)
    json.dumps(hello)  # plain JSON


def test_a_late_page_gets_the_last_window_of_the_plots_and_the_whole_trace():
    series = Series(rate_hz=10.0, window_s=1.0)
    for k in range(31):  # 3 s at 10 points a second
        series.add(k * 0.1, tip_error_um=k)
    series.take()
    history = series.history()
    assert history['t'] == pytest.approx([2.0 + 0.1 * k for k in range(11)])  # the last 1 s
    assert history['tip_error_um'] == list(range(20, 31))
    trace = Trace(step_mm=0.001)
    for k in range(5):
        trace.add((0.01 * k, 0.0))
    trace.take()
    assert trace.history() == [[0.01 * k, 0.0] for k in range(5)]


# Fuzzed: what a page (or anything else on the WebSocket) may send. ----------------------
FUZZ_MESSAGES = 3000
KEYS = ('id', 'op', 'name', 'file', 'filename', 'dx_um', 'dy_um', 'dz_um', 'now', '')
NASTY_NUMBERS = (math.nan, math.inf, -math.inf, 1e308, -0.0, 5e-324, 2 ** 53, 2 ** 64,
                 10 ** 400, -1, 0, 1000, 1000.0001, 999.9999)
NASTY_TEXT = ('', ' ', '\x00', '\ud800', '..', '.', '/', '../../etc/passwd', 'heart', 'star',
              '0 0\n1 1\n', '\u00e9' * 150, 'x' * 5000, '{"id": 1}', 'NaN')


def _fuzz_value(rng, depth=0):
    kind = rng.randrange(8 if depth < 3 else 5)
    if kind == 0:
        return rng.choice(NASTY_NUMBERS)
    if kind == 1:
        return rng.uniform(-2000, 2000) if rng.random() < 0.5 else rng.randrange(-5, 2 ** 54)
    if kind == 2:
        return rng.choice(NASTY_TEXT)
    if kind == 3:
        return ''.join(chr(rng.choice([rng.randrange(32, 127), rng.randrange(0x10ffff)]))
                       for _ in range(rng.randrange(12)))
    if kind == 4:
        return rng.choice([None, True, False, OPS[rng.randrange(len(OPS))]])
    if kind == 5:
        return [_fuzz_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {rng.choice(KEYS): _fuzz_value(rng, depth + 1) for _ in range(rng.randrange(4))}


def fuzz_message(rng) -> str:
    """A seeded message: mostly a command with some fields wrong, else anything at all."""
    kind = rng.random()
    if kind < 0.75:
        message = {'id': rng.choice([rng.randrange(1000), _fuzz_value(rng)]),
                   'op': rng.choice([*OPS, *OPS, _fuzz_value(rng)])}
        for key in rng.sample(KEYS[2:], rng.randrange(4)):
            message[key] = _fuzz_value(rng) if rng.random() < 0.7 else \
                {'name': rng.choice(SHAPES), 'file': '0 0\n1 1\n', 'filename': 'a.txt'}.get(
                    key, rng.uniform(-600, 600))
        text = json.dumps(message)  # NaN and Infinity as JSON's extensions, as Python reads
        if rng.random() < 0.1:
            text = text[:rng.randrange(len(text))]  # cut short
        return text
    if kind < 0.85:
        return json.dumps(_fuzz_value(rng))
    if kind < 0.95:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(64))).decode('latin-1')
    depth = rng.randrange(1, 200_000)
    return '[' * depth + ']' * rng.choice([depth, 0])


def _check_command(command: Command) -> None:
    """A command the server carries out is one the protocol allows."""
    assert command.op in OPS and 0 <= command.id < 2 ** 53
    if command.op == 'jog':
        assert all(math.isfinite(v) for v in command.delta_um)
        assert 0 < math.sqrt(sum(v * v for v in command.delta_um)) <= MAX_JOG_UM
    elif command.op == 'shape':
        if command.name:
            assert command.name in SHAPES and not command.file_text
        else:
            name = command.filename.encode('utf-8')
            assert command.file_text.strip() and command.file_text.encode('utf-8')
            assert len(name) <= MAX_FILENAME_BYTES and command.filename.isprintable()


def test_fuzzed_messages_are_commands_the_protocol_allows_or_refused_in_one_short_line():
    rng = random.Random(20261217)
    outcomes = Counter()
    for _ in range(FUZZ_MESSAGES):
        text = fuzz_message(rng)
        try:
            command = parse_command(text)
        except ProtocolError as refused:
            reason = str(refused)
            assert reason and '\n' not in reason and len(reason) <= 300, (text[:200], reason)
            outcomes['refused'] += 1
            continue
        _check_command(command)
        outcomes[command.op] += 1
    print(f'\npanel protocol fuzz: {FUZZ_MESSAGES} messages: {dict(outcomes)}')
    assert outcomes['refused'] > FUZZ_MESSAGES // 2 and len(outcomes) > 5
