"""The demo's options become the launcher's parameter changes, which the params check takes;
--set adds the user's own, --without leaves a node to another machine
(tests/test_cross_machine.py runs them across a link)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from eyerobot_bringup.demo import beyond_limits, demo_changes, parse_args, run_limits
from eyerobot_bringup.launch import apply_changes, default_params_file, load_params
from eyerobot_common.graph import NAMESPACE
from eyerobot_control import laws


@pytest.mark.parametrize('noise_um', [0.0, 0.1, 1.0, 2.5, 1e-5])
def test_the_sensor_noise_reaches_the_simulator_as_a_float(noise_um):
    # 0.1 um was written 1e-07, which YAML reads as a string: every --noise-um was refused.
    args = parse_args(['--noise-um', str(noise_um)])
    sections = apply_changes(load_params(default_params_file()),
                             demo_changes(args, Path('bag')))
    noise = sections[f'{NAMESPACE}/sim']['sensor_noise_std']
    assert noise == pytest.approx([noise_um * 1e-6] * 5 + [0.0], rel=1e-12, abs=0.0)
    assert all(isinstance(v, float) for v in noise)


@pytest.mark.parametrize('scale_mm, scale_m', [(None, None), (0.5, 0.0005), (1e-2, 1e-5)])
def test_the_shape_scale_reaches_the_planner_in_metres(scale_mm, scale_m):
    args = parse_args([] if scale_mm is None else ['--scale', str(scale_mm)])
    planner = apply_changes(load_params(default_params_file()),
                            demo_changes(args, Path('bag'))).get(f'{NAMESPACE}/planner', {})
    if scale_m is None:
        assert 'scale_m' not in planner  # the scene's default
    else:
        assert planner['scale_m'] == pytest.approx(scale_m, rel=1e-12)
        assert isinstance(planner['scale_m'], float)


def test_a_set_change_goes_after_the_demos_own_so_it_wins(tmp_path):
    args = parse_args(['--realtime', '--set', 'controller.link_delay_s=0.002',
                       '--set', 'controller.insertion_speed_mps=0.001', '--out', str(tmp_path)])
    changes = demo_changes(args, tmp_path / 'bag')
    assert changes[-2:] == ['controller.link_delay_s=0.002',
                            'controller.insertion_speed_mps=0.001']
    sections = apply_changes(load_params(default_params_file()), changes)
    controller = sections[f'{NAMESPACE}/controller']
    # the demo's own insertion speed is 0.003 m/s: the user's change came after it
    assert controller['insertion_speed_mps'] == 0.001 and controller['link_delay_s'] == 0.002


def test_without_takes_the_graphs_nodes_only(tmp_path):
    assert parse_args(['--without', 'sim', '--out', str(tmp_path)]).without == ['sim']
    with pytest.raises(SystemExit) as exit_:
        parse_args(['--without', 'recorder', '--out', str(tmp_path)])  # the report needs it
    assert exit_.value.code == 2


def test_a_bad_set_change_is_refused_before_anything_is_written(tmp_path):
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    out = tmp_path / 'run'
    result = subprocess.run([demo, '--set', 'controller.no_such=1', '--out', str(out)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip() == "eyerobot-demo: --set: /eyerobot/controller has no " \
        "parameter 'no_such'"
    assert not out.exists()


@pytest.mark.parametrize('options, tip_um, reason', [
    ([], 1.0, None),
    (['--fidelity', 'dynamic'], 3.0, "fidelity dynamic: PyBullet's motors trail"),
    (['--realtime'], 6.0, 'realtime: late periods'),
    (['--noise-um', '1'], 3.0, 'noise 1 um'),        # 1 um + 2 sigma
    (['--noise-um', '0.25'], 1.5, 'noise 0.25 um'),
    (['--realtime', '--noise-um', '4'], 9.0, 'realtime: late periods; noise 4 um'),
    (['--fidelity', 'dynamic', '--max-tip-error-um', '2'], 2.0, None),  # given: it wins
])
def test_the_rcm_laws_tip_limit_follows_the_physics_and_the_timing(options, tip_um, reason):
    limits, changes, line = run_limits(parse_args(options))
    assert limits == {'max_tip_error_um': tip_um, 'max_rcm_error_um': 5.0,
                      'max_trocar_force_mn': 7.5}
    assert changes == ['controller.max_trocar_force_n=0.0075']  # the controller stops there
    assert line.startswith(f'limits: tip error max {tip_um:g} um, RCM error max 5 um, '
                           'trocar force max 7.5 mN')
    assert (reason is None) == ('(' not in line) and (reason is None or f'({reason})' in line)


@pytest.mark.parametrize('law', ['jacobian', 'delta_ik'])
def test_a_seed_law_runs_as_a_demonstration_with_nothing_judged_but_what_is_asked(law):
    limits, changes, line = run_limits(parse_args(['--law', law]))
    assert limits == dict.fromkeys(('max_tip_error_um', 'max_rcm_error_um',
                                    'max_trocar_force_mn'))
    assert changes == ['controller.max_trocar_force_n=0.0']  # its watch off: no stop
    assert line.startswith(f"limits: none (law {law} (the seed's) does not hold the needle "
                           'through the RCM')
    figures = {'tip_error_max_m': 1.8e-3, 'rcm_error_max_m': 1.1e-3, 'trocar_force_max_n': 0.11}
    assert beyond_limits(figures, limits) == []
    limits, changes, _ = run_limits(parse_args(['--law', law, '--max-trocar-force-mn', '50']))
    assert changes == ['controller.max_trocar_force_n=0.05']
    assert beyond_limits(figures, limits) == [
        'trocar force max 110 mN is beyond the limit 50 mN (--max-trocar-force-mn)']


def test_the_law_reaches_the_controller(tmp_path):
    args = parse_args(['--law', 'delta_ik', '--out', str(tmp_path)])
    assert args.law == 'delta_ik'
    sections = apply_changes(load_params(default_params_file()),
                             demo_changes(args, tmp_path / 'bag'))
    assert sections[f'{NAMESPACE}/controller']['law'] == 'delta_ik'


def test_the_old_mode_option_is_taken_as_law_with_a_note(tmp_path, capsys):
    args = parse_args(['--mode', 'jacobian', '--out', str(tmp_path)])
    assert args.law == 'jacobian'
    assert capsys.readouterr().err == \
        'eyerobot-demo: --mode is now --law (taking --law jacobian)\n'
    with pytest.raises(SystemExit) as exit_:
        parse_args(['--mode', 'pid', '--out', str(tmp_path)])  # checked as --law is
    assert exit_.value.code == 2 and "invalid choice: 'pid'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(['--help'])
    shown = capsys.readouterr().out
    assert f"--law {{{','.join(laws.law_names())}}}" in shown and '--mode' not in shown
