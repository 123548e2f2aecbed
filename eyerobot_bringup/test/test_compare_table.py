"""The comparison's table and gains, from figures made up by hand."""

from eyerobot_bringup.compare import LAWS, markdown_table


def test_the_jacobian_gains_are_the_discrete_loop_s_at_the_control_period():
    # g = K T: at T = 2 ms, 0.1 -> 50 /s, 0.25 -> 125 /s (critical), 0.6 -> 300 /s
    # The seed's laws push the needle through the trocar by design: their force limit off.
    off = 'controller.max_trocar_force_n=0.0'
    gains = {law.name: law.parameters(0.002) for law in LAWS}
    assert gains['jacobian_overdamped'] == [off, 'controller.jacobian_gain_per_s=50.0']
    assert gains['jacobian_critical'] == [off, 'controller.jacobian_gain_per_s=125.0']
    assert gains['jacobian_overshooting'] == [off,
                                              f'controller.jacobian_gain_per_s={0.6 / 0.002!r}']
    assert gains['rcm'] == [] and gains['delta_ik'] == [off]


def test_the_table_has_a_row_per_law_in_the_units_of_its_headings():
    figures = {'samples_planned': 305, 'samples_reached': 305, 'tip_error_rms_m': 2.5e-6,
               'tip_error_max_m': 14e-6, 'rcm_error_max_m': 1.5e-5,
               'trocar_force_rms_n': 2.1e-4, 'trocar_force_max_n': 1.36e-3,
               'trocar_force_above_share': 0.0, 'trace_sim_duration_s': 23.5}
    table = markdown_table([
        {'law': 'rcm', 'description': 'through the RCM', 'figures': figures},
        {'law': 'delta_ik', 'description': '', 'figures': None}])
    lines = table.splitlines()
    assert lines[0].startswith('| law | samples reached | tip RMS [um] |')
    assert lines[2] == ('| rcm (through the RCM) | 305 / 305 | 2.50 | 14.00 | 15.00 | 0.210 | '
                        '1.360 | 0.0 % | 23.50 |')
    assert lines[3].startswith('| delta_ik | failed | failed |')
    assert len(lines) == 4


def test_every_law_compared_is_one_of_the_seeds_laws_and_the_rcm_law():
    from eyerobot_control import laws
    assert {law.law for law in LAWS} == {laws.RCM, laws.JACOBIAN, laws.DELTA_IK}
    assert all(law.law in laws.law_names() for law in LAWS)


def test_the_step_columns_come_after_the_tracing_ones_in_their_units():
    figures = {'samples_planned': 2, 'samples_reached': 2}
    step = {'step_m': 5e-5, 'reach_time_s': 0.052, 'overshoot_m': 1.21e-6, 'final_m': 1.21e-6}
    lines = markdown_table([{'law': 'jacobian', 'description': '', 'figures': figures,
                             'step': step},
                            {'law': 'rcm', 'description': '', 'figures': figures}]).splitlines()
    assert lines[0].endswith('| 50 um step: reached [ms] | overshoot [um] | settled at [um] |')
    assert lines[2].endswith('| 52 | 1.21 | 1.21 |')
    assert lines[3].endswith('| - | - | - |')  # a run without a step response
