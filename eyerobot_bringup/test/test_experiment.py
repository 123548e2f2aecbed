"""Experiments from Python (eyerobot_bringup.experiment): the demo's run in one process,
its figures as the demo's report names them, step by step, the same seed the same run,
and clear refusals of what an experiment cannot take."""

import re
from pathlib import Path

import numpy as np
import pytest

from eyerobot_bringup.experiment import Experiment, ExperimentError
from eyerobot_control import laws
from eyerobot_control.control import Event, State
from eyerobot_kinematics import default_scene
from eyerobot_planner.planner_node import plan_request
from eyerobot_recording.analysis import plan_digest

UM = 1e-6
# A small square on the ideal simulator: a run of a few seconds.
SMALL = {'planner.scale_m': 0.1e-3, 'planner.step_m': 5e-5}
NOISY = {**SMALL, 'sim.sensor_noise_std': [0.5e-6] * 5 + [0.0],
         'controller.measurement_filter_s': 0.02, 'controller.reach_tolerance_m': 3e-6}
REPORT_KEYS = ('samples_planned', 'samples_reached', 'tip_error_rms_m', 'tip_error_max_m',
               'path_distance_rms_m', 'path_distance_max_m', 'rcm_error_max_m',
               'trocar_force_rms_n', 'trocar_force_max_n', 'trocar_force_above_share',
               'trace_sim_duration_s', 'plan_digest', 'sim_duration_s', 'wall_duration_s')


@pytest.fixture(scope='module')
def square():
    return Experiment(shape='square', fidelity='ideal', params=SMALL).run()


def test_a_run_enters_traces_and_reports_the_demos_figures(square):
    assert set(REPORT_KEYS) <= set(square)
    assert square['final_state'] == 'DONE', square['text']
    assert square['samples_reached'] == square['samples_planned'] > 10
    assert square['tip_error_max_m'] < 1 * UM  # the reach tolerance, on the ideal robot
    assert square['rcm_error_max_m'] < 0.01 * UM
    assert 0 < square['trace_sim_duration_s'] < square['sim_duration_s']
    assert square['periods'] * 0.002 == pytest.approx(square['sim_duration_s'])
    assert square['settings']['controller']['law'] == 'rcm'  # the shipped file's
    # The plan is the planner node's for the same parameters: the same digest as a bag's.
    plan = plan_request(square['settings']['planner']).plan(default_scene())
    assert square['plan_digest'] == plan_digest(plan.points)


def test_the_same_seed_gives_the_same_run_and_another_a_different_one():
    first = Experiment(shape='square', fidelity='ideal', seed=4, params=NOISY).run()
    again = Experiment(shape='square', fidelity='ideal', seed=4, params=NOISY).run()
    other = Experiment(shape='square', fidelity='ideal', seed=5, params=NOISY).run()
    keys = ('tip_error_rms_m', 'tip_error_max_m', 'rcm_error_max_m', 'periods')
    assert first['final_state'] == other['final_state'] == 'DONE', first['text']
    assert {k: first[k] for k in keys} == {k: again[k] for k in keys}
    assert first['tip_error_rms_m'] != other['tip_error_rms_m']
    assert (first['seed'], other['seed']) == (4, 5)


def test_step_by_step_a_manual_move_goes_where_it_is_sent():
    """Held at the shape's centre, a 20 um move along x: on the ideal robot the tip ends
    20 um along x, within the reach tolerance (1 um), and the experiment is not done."""
    with Experiment(fidelity='ideal', task='hold') as experiment:
        start = experiment.reset()
        assert start.t_s == 0.0 and start.state == State.IDLE
        tip = experiment.tip()
        step = experiment.step(action=[20 * UM, 0.0, 0.0])
        while experiment.controller.command is not None:
            assert step.observation.t_s < 1.0, experiment.controller.text
            step = experiment.step()
        assert any(e[0] == Event.REACHED for e in step.events)
        assert not step.done
        moved = experiment.tip() - tip
        assert np.linalg.norm(moved - [20 * UM, 0.0, 0.0]) < 1 * UM
        assert step.observation.t_s == pytest.approx(experiment.t_s)
        assert experiment.rcm_error_m() < 0.01 * UM


def test_a_move_the_controller_refuses_moves_nothing_and_says_why():
    with Experiment(fidelity='ideal', task='hold') as experiment:
        before = experiment.reset().actuators
        step = experiment.step(action=[0.0, 0.0, float('nan')])
        refused = [e for e in step.events if e[0] == Event.REFUSED]
        assert refused and 'finite' in refused[0][3]
        # The set-point held where the robot is; the robot where it was.
        np.testing.assert_allclose(step.actuators, before, atol=1e-12)
        np.testing.assert_allclose(step.observation.actuators, before, atol=1e-12)


def test_reset_starts_again_from_the_beginning():
    with Experiment(fidelity='ideal', task='hold') as experiment:
        experiment.reset()
        for _ in range(5):
            experiment.step(action=[1 * UM, 0.0, 0.0])
        assert experiment.t_s > 0
        again = experiment.reset(seed=9)
        assert again.t_s == 0.0 and experiment.seed == 9 and experiment.controller.command is None


def test_a_link_between_the_controller_and_the_simulator_decides_what_arrives():
    """A link that loses every set-point: the robot never moves."""
    with Experiment(fidelity='ideal', task='hold', link=lambda setpoint: None) as experiment:
        before = experiment.reset().actuators
        for _ in range(20):
            step = experiment.step(action=[5 * UM, 0.0, 0.0])
        np.testing.assert_array_equal(step.observation.actuators, before)


def test_a_law_registered_in_python_runs_in_an_experiment(monkeypatch):
    monkeypatch.setattr(laws, '_registered', {})

    class Half(laws.RcmLaw):
        name = 'half_rcm_experiment'

        def goal(self, controller, base, delta):
            return base + 0.5 * delta

    laws.register(Half())
    with Experiment(law='half_rcm_experiment', fidelity='ideal', task='hold') as experiment:
        experiment.reset()
        tip = experiment.tip()
        experiment.step(action=[20 * UM, 0.0, 0.0])
        while experiment.controller.command is not None:
            experiment.step()
        assert np.linalg.norm(experiment.tip() - tip - [10 * UM, 0.0, 0.0]) < 1 * UM


@pytest.mark.parametrize('kwargs, words', [
    ({'params': {'controller.max_tip_speed': 1.0}}, "has no parameter 'max_tip_speed'"),
    ({'params': {'controller.max_tip_speed_mps': -1.0}}, 'max_tip_speed_mps'),
    ({'params': {'sim.gui': True}}, "the node graph's, not an in-process experiment's"),
    ({'params': {'recorder.output': 'x'}}, "the node graph's"),
    ({'params': {'simulator.fidelity': 'ideal'}}, 'expected NODE.NAME'),
    ({'params': {'fidelity': 'ideal'}}, 'expected NODE.NAME'),
    ({'law': 'rcm', 'params': {'controller.law': 'jacobian'}}, 'law given twice'),
    ({'law': 'rmc'}, "not one of the choices; expected a string: 'rcm'"),
    ({'params': {'controller.mode': 'rcm'}}, "'mode' is now 'law'"),
    ({'task': 'dance'}, "task must be one of ('trace', 'path', 'hold')"),
    ({'params': {'controller.control_period_s': 0.001}},
     "params 'controller.control_period_s': loop-wide, every node's: give it as "
     "'control_period_s'"),
    ({'max_sim_s': 0.0}, 'max_sim_s must be > 0'),
    # What the nodes check when they start, before anything runs:
    ({'params': {'sim.faults': 'stall L9 at 0.1'}}, "fault 'stall L9 at 0.1': stall needs an"),
    ({'fidelity': 'ideal', 'params': {'sim.faults': 'stall L2 at 0.1'}},
     "sim.faults are injected in fidelity 'realistic' only"),
    ({'params': {'sim.physics_rate_hz': 300.0}}, 'must be a whole number (>= 1) of physics'),
    ({'params': {'sim.initial_actuators': [0.0, 0.0]}}, 'initial_actuators:=[0.0,0.0] refused'),
    ({'params': {'controller.jacobian_gain_per_s': 1000.0}}, 'must be <= 1 (stability)'),
    ({'shape': 'no-such-shape.txt'}, 'no-such-shape.txt'),
])
def test_settings_an_experiment_cannot_take_are_refused_in_one_line(kwargs, words):
    with pytest.raises(ExperimentError) as refused:
        Experiment(**kwargs)
    assert words in str(refused.value) and '\n' not in str(refused.value)


GUIDE = Path(__file__).resolve().parents[2] / 'docs' / 'guides' / 'experiments.md'


def _examples(page: Path) -> list[tuple[str, str]]:
    """(code, what it prints) of each python block that a text block follows."""
    blocks = re.findall(r'```(\w+)\n(.*?)```', page.read_text(encoding='utf-8'), re.S)
    return [(code, blocks[i + 1][1]) for i, (kind, code) in enumerate(blocks)
            if kind == 'python' and i + 1 < len(blocks) and blocks[i + 1][0] == 'text']


@pytest.mark.parametrize('code, prints', _examples(GUIDE),
                         ids=lambda v: v.splitlines()[-1][:30] if '\n' in v else v)
def test_the_guides_examples_print_what_it_says(code, prints, capsys):
    exec(compile(code, str(GUIDE), 'exec'), {})
    assert capsys.readouterr().out == prints
