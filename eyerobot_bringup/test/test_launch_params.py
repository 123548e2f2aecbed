"""The launcher's parameters: the params file and the changes on top, checked against the
nodes' tables before anything starts (the expected messages worked out from the tables)."""

import pytest
import yaml

from eyerobot_bringup.launch import (
    LaunchError,
    apply_changes,
    default_params_file,
    load_params,
    node_values,
    parse_args,
    prepare,
    server_access,
    write_params,
)
from eyerobot_common.graph import NAMESPACE


def _file(tmp_path, text: str):
    path = tmp_path / 'p.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_the_default_file_is_valid_and_says_the_graphs_defaults():
    sections = load_params(default_params_file())
    assert sections['/**'] == {'executor': 'events'}
    # The loop-wide settings: their defaults, every node's, written only in the schema.
    for node in ('sim', 'controller'):
        assert node_values(sections, node)['timing'] == 'lockstep'
        assert node_values(sections, node)['control_period_s'] == 0.002


def test_changes_go_on_top_and_the_file_reads_back(tmp_path):
    merged = apply_changes(load_params(default_params_file()), [
        'sim.fidelity=ideal', 'controller.max_tip_speed_mps=0.0005',
        'sim.sensor_noise_std=[1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 0.0]',
        'planner.shape="yes"'])
    assert merged[f'{NAMESPACE}/sim']['fidelity'] == 'ideal'
    assert merged[f'{NAMESPACE}/controller']['max_tip_speed_mps'] == 0.0005
    assert merged[f'{NAMESPACE}/planner']['shape'] == 'yes'  # quoted: text, not a boolean
    written = write_params(merged, tmp_path / 'out' / 'params.yaml')
    assert load_params(written) == merged
    assert yaml.safe_load(written.read_text())[f'{NAMESPACE}/sim']['ros__parameters'][
        'fidelity'] == 'ideal'


SIM, CONTROLLER, ARM = f'{NAMESPACE}/sim', f'{NAMESPACE}/controller', f'{NAMESPACE}/arm'


def _section(node: str, body: str) -> str:
    return f'{node}:\n  ros__parameters:\n' + ''.join(f'    {line}\n'
                                                     for line in body.splitlines())


@pytest.mark.parametrize('text, words', [
    ('[1, 2]', 'expected sections'),
    (SIM + ': {mode: lockstep}', f"section '{SIM}' must hold exactly"),
    (_section(SIM, 'mode: ['), 'not valid YAML'),
    (ARM + ':\n  ros__parameters: {}', f"unknown node '{ARM}'"),
    (_section(SIM, 'speed: 1.0'), "has no parameter 'speed'"),
    (_section(SIM, 'physics_rate_hz: 1000'), 'physics_rate_hz:=1000 refused: an integer'),
    (_section(CONTROLLER, 'law: fast'), "law:='fast' refused"),
    (_section('/**', 'executor: fast'), "executor:='fast' refused"),
    (_section('/**', 'use_sim_time: 1'), 'use_sim_time: 1 is not a bool'),
])
def test_a_bad_params_file_is_refused_with_the_reason(tmp_path, text, words):
    with pytest.raises(LaunchError, match=words.replace('[', r'\[')):
        load_params(_file(tmp_path, text))


@pytest.mark.parametrize('data, words', [
    (b'/**:\n  ros__parameters:\n    executor: \xff\xfe\n', 'not UTF-8 text (byte 38)'),
    (b'[' * 5000 + b']' * 5000, 'not valid YAML (while increasing flow level exceeded '
     'maximum nesting depth'),  # libyaml's: PyYAML's own took 9 s to find it, for 10 kB
    (b'/**:\n  ros__parameters:\n    executor: &a [*a]\n', 'a list of lists; expected'),
    (b'/**:\n  ros__parameters:\n    executor: ' + b'1' * 5000, 'not valid YAML (Exceeds'),
    (b'/**:\n  ros__parameters:\n    control_period_s: 0x' + b'f' * 5000,
     'control_period_s:=<an integer of 20000 bits> refused: an integer'),
    # UTF-8 text, but YAML's escape of a lone surrogate: taken, it went into the file every
    # node reads, and rcl could not parse it (each node died).
    (b'/eyerobot/sim:\n  ros__parameters:\n    scene_file: "\\udcff"\n',
     'invalid Unicode character escape code'),
])
def test_a_params_file_that_is_not_text_or_nests_too_deeply_is_refused(tmp_path, data, words):
    path = tmp_path / 'p.yaml'
    path.write_bytes(data)
    with pytest.raises(LaunchError, match=words.replace('(', r'\(').replace(')', r'\)')):
        load_params(path)


def test_a_missing_params_file_is_refused(tmp_path):
    with pytest.raises(LaunchError, match='No such file'):
        load_params(tmp_path / 'nope.yaml')


@pytest.mark.parametrize('change, words', [
    ('sim.fidelity', 'expected NODE.NAME=VALUE'),
    ('fidelity=ideal', 'expected NODE.NAME=VALUE'),
    ('arm.speed=1', "unknown node 'arm'"),
    # The launcher's names are the graph's (it said record and foxglove).
    ('record.output=x', "unknown node 'record'; did you mean 'recorder'?"),
    ('sim.fidelity=perfect', "fidelity:='perfect' refused: not one of the choices"),
    ('controller.max_delta_m=1.0', 'max_delta_m:=1.0 refused: out of range'),
    ('delta.nothing=1', "has no parameter 'nothing'"),
    # Nested too deeply for YAML: the text as it is, a string.
    ('controller.max_delta_m=' + '[' * 5000, 'refused: a string; expected a float'),
    # A shell's undecodable bytes (Python's surrogates): rcl cannot read them in the file.
    ('sim.scene_file=\udcff', 'scene_file:=.* refused: not UTF-8 text'),
])
def test_a_bad_change_is_refused_with_the_reason(change, words):
    with pytest.raises(LaunchError, match=words):
        apply_changes(load_params(default_params_file()), [change])


RENAMED = "controller parameter 'mode' is now 'law' (the control law): "


def test_the_controllers_old_law_name_is_refused_with_the_new_one(tmp_path):
    """The controller's `mode` is `law` now (the simulator's `mode` stays): the old name,
    given, is refused with the new one, never dropped as an unknown parameter."""
    defaults = load_params(default_params_file())
    with pytest.raises(LaunchError) as refused:
        apply_changes(defaults, ['controller.mode=jacobian'])
    assert str(refused.value) == \
        f"--set 'controller.mode=jacobian': {RENAMED}--set controller.law=jacobian"
    path = _file(tmp_path, _section(CONTROLLER, 'mode: jacobian'))
    with pytest.raises(LaunchError) as refused:
        load_params(path)
    assert str(refused.value) == f'{path}: {RENAMED}law: jacobian'
    # For every node: the simulator's old name of its timing, refused with the new one.
    path = _file(tmp_path, _section('/**', 'mode: lockstep'))
    with pytest.raises(LaunchError) as refused:
        load_params(path)
    assert str(refused.value) == (f"{path}: sim parameter 'mode' is now 'timing' (lockstep or "
                                  'realtime, loop-wide): timing: lockstep under /**')
    assert apply_changes(defaults, ['controller.law=jacobian'])[CONTROLLER]['law'] == 'jacobian'


def test_manual_sets_up_jogging_and_a_set_change_still_wins(tmp_path):
    names, sections, _ = prepare(parse_args(['--manual', '--out', str(tmp_path / 'run')]))
    assert sections[f'{NAMESPACE}/delta']['source'] == 'manual'
    assert sections[CONTROLLER]['trace_after_entry'] is False
    assert 'recorder' not in names
    _, sections, _ = prepare(parse_args(['--manual', '--set', 'delta.source=planner',
                                         '--out', str(tmp_path / 'run')]))
    assert sections[f'{NAMESPACE}/delta']['source'] == 'planner'


def test_the_loops_timing_and_period_are_set_once_for_every_node(tmp_path):
    defaults = load_params(default_params_file())
    both = apply_changes(defaults, ['timing=realtime', 'control_period_s=0.004'])
    assert both['/**'] == {'executor': 'events', 'timing': 'realtime', 'control_period_s': 0.004}
    for node in ('sim', 'controller'):
        assert node_values(both, node)['timing'] == 'realtime'
        assert node_values(both, node)['control_period_s'] == 0.004
    # A node's own value is refused: the simulator and the controller cannot disagree.
    with pytest.raises(LaunchError) as refused:
        apply_changes(defaults, ['controller.timing=realtime'])
    assert str(refused.value) == ("--set 'controller.timing=realtime': timing is loop-wide, "
                                  'set once for every node: --set timing=realtime')
    path = _file(tmp_path, _section(SIM, 'control_period_s: 0.004'))
    with pytest.raises(LaunchError) as refused:
        load_params(path)
    assert str(refused.value) == (f'{path}: {SIM} control_period_s: loop-wide, set once for '
                                  'every node (under /**; eyerobot-launch --set '
                                  'control_period_s=0.004)')
    # The simulator's old name of it: refused with the new one.
    with pytest.raises(LaunchError) as refused:
        apply_changes(defaults, ['sim.mode=realtime'])
    assert str(refused.value) == ("--set 'sim.mode=realtime': sim parameter 'mode' is now "
                                  "'timing' (lockstep or realtime, loop-wide): --set "
                                  'timing=realtime')
    with pytest.raises(LaunchError, match='expected NODE.NAME=VALUE, .*or a loop-wide '
                       r'NAME=VALUE \(control_period_s, timing\)'):
        apply_changes(defaults, ['timingg=realtime'])


GIVEN = {'EYEROBOT_TOKEN': 'a-given-token-0123456789'}


def _access(tmp_path, *argv, environ=GIVEN):
    names, sections, _ = prepare(parse_args([*argv, '--out', str(tmp_path / 'run')]))
    return server_access(names, sections, environ)


def test_the_panel_gets_the_runs_token_and_its_address_shows_it(tmp_path):
    env, lines = _access(tmp_path, '--panel', '18080')
    assert env['EYEROBOT_TOKEN'] == GIVEN['EYEROBOT_TOKEN']
    assert lines == ['the web panel: http://127.0.0.1:18080/?token=a-given-token-0123456789']
    env, lines = _access(tmp_path, '--panel', environ={})  # none given: a new one per run
    token = env['EYEROBOT_TOKEN']
    assert len(token) == 48 and lines == [f'the web panel: http://127.0.0.1:8080/?token={token}']
    assert _access(tmp_path, '--panel', environ={})[0]['EYEROBOT_TOKEN'] != token


def test_the_bridge_is_read_only_unless_control_is_asked_for(tmp_path):
    env, lines = _access(tmp_path, '--foxglove')
    assert env is None  # no server that commands: no token handed out
    assert lines == ['the Foxglove bridge: ws://127.0.0.1:8765 (read-only; '
                     '--foxglove-control to command)']
    names, sections, _ = prepare(parse_args(['--foxglove-control', '--out',
                                             str(tmp_path / 'run')]))
    assert 'foxglove_bridge' in names and sections[f'{NAMESPACE}/foxglove_bridge']['allow_control']
    env, lines = server_access(names, sections, GIVEN)
    assert env['EYEROBOT_TOKEN'] == GIVEN['EYEROBOT_TOKEN']
    assert lines == ['the Foxglove bridge: ws://127.0.0.1:8765; to command, set its parameter '
                     f'{NAMESPACE}/foxglove_bridge.control_token to a-given-token-0123456789']


@pytest.mark.parametrize('argv, words', [
    (('--panel', '--set', 'panel.host=0.0.0.0'),
     'the panel (panel.host) on 0.0.0.0: an address other than loopback needs a token'),
    (('--foxglove-control',), 'the Foxglove bridge with control needs a token')])
def test_a_commanding_server_without_a_token_is_refused_beyond_what_is_safe(tmp_path, argv,
                                                                            words):
    with pytest.raises(LaunchError, match=words.replace('(', r'\(').replace(')', r'\)')):
        _access(tmp_path, *argv, environ={'EYEROBOT_TOKEN': ''})


def test_no_token_keeps_a_panel_on_loopback_working(tmp_path):
    env, lines = _access(tmp_path, '--panel', environ={'EYEROBOT_TOKEN': ''})
    assert env['EYEROBOT_TOKEN'] == '' and lines == ['the web panel: http://127.0.0.1:8080/']
