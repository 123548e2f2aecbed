"""Comparing runs' figures: what counts as worse, and the table."""

import pytest

from eyerobot_recording.compare import (
    comparison_table,
    different_plans,
    parse_floor,
    regressions,
)

A = {'samples_planned': 100, 'samples_reached': 100, 'tip_error_rms_m': 1.0e-6,
     'tip_error_max_m': 2.0e-6, 'rcm_error_max_m': 0.5e-6, 'trocar_force_rms_n': 1e-3,
     'trocar_force_max_n': 2e-3, 'trace_sim_duration_s': 10.0, 'control_rate_wall_hz': 600.0,
     'dropped_messages': 0}


def worse_keys(b, **options):
    return [w.figure.key for w in regressions(A, b, **options)]


def test_the_same_run_is_not_worse():
    assert worse_keys(dict(A)) == []


def test_worse_beyond_the_share_and_the_floor_counts():
    # tip RMS: allowed 1.0 um + 10 % + 0.01 um = 1.11 um
    assert worse_keys({**A, 'tip_error_rms_m': 1.109e-6}) == []
    assert worse_keys({**A, 'tip_error_rms_m': 1.111e-6}) == ['tip_error_rms_m']
    # time to trace: 10 s + 1 s + 0.01 s
    assert worse_keys({**A, 'trace_sim_duration_s': 11.02}) == ['trace_sim_duration_s']
    # better is never worse, however far
    assert worse_keys({**A, 'tip_error_max_m': 0.0, 'trace_sim_duration_s': 1.0}) == []


def test_a_tolerance_of_zero_leaves_only_the_floor():
    assert worse_keys({**A, 'rcm_error_max_m': 0.509e-6}, tolerance=0.0) == []
    assert worse_keys({**A, 'rcm_error_max_m': 0.511e-6}, tolerance=0.0) == ['rcm_error_max_m']
    assert worse_keys({**A, 'rcm_error_max_m': 0.511e-6}, tolerance=0.0,
                      floors={'rcm_error_max_m': 0.02e-6}) == []


def test_one_sample_fewer_is_worse_whatever_the_tolerance():
    assert worse_keys({**A, 'samples_reached': 99}, tolerance=0.5) == ['samples_reached']
    assert worse_keys({**A, 'samples_reached': 101}) == []


def test_a_figure_the_run_lacks_is_worse_and_one_the_reference_lacks_is_not_judged():
    found = regressions(A, {**A, 'tip_error_rms_m': None})
    assert [w.figure.key for w in found] == ['tip_error_rms_m']
    assert 'the run has no such figure' in str(found[0])
    assert worse_keys({**A, 'trocar_force_max_n': 5.0}) == ['trocar_force_max_n']
    reference = {**A, 'trocar_force_max_n': None}  # an ideal run has no trocar force
    assert [w.figure.key for w in regressions(reference, {**A, 'trocar_force_max_n': 5.0})] \
        == []


def test_the_message_says_the_value_the_reference_and_the_bound():
    (worse,) = regressions(A, {**A, 'tip_error_max_m': 3.0e-6})
    assert str(worse) == 'tip error max [um]: 3.0000, A 2.0000; allowed at most 2.2100'


def test_the_table_puts_each_run_in_a_column_and_the_differences_after():
    table = comparison_table(['ref', 'new'], [A, {**A, 'tip_error_rms_m': 1.5e-6}])
    lines = table.splitlines()
    assert lines[0].split() == ['figure', 'A:', 'ref', 'B:', 'new', 'B', '-', 'A']
    row = next(line for line in lines if line.startswith('tip error RMS [um]'))
    assert row.split()[-5:] == ['1.0000', '1.5000', '+0.5000', '(+50.0', '%)']
    samples = next(line for line in lines if line.startswith('samples reached'))
    assert samples.split()[-3:] == ['100', '100', '+0']


def test_no_share_of_a_base_below_what_counts():
    """(A trocar force max of 7e-11 N against 1 mN printed +14349426.8 %.) A base at or
    below the figure's floor (0.01 mN) gets the difference alone; above it, the share."""
    table = comparison_table(['a', 'b'], [{**A, 'trocar_force_max_n': 7e-11},
                                          {**A, 'trocar_force_max_n': 1e-3}])
    row = next(line for line in table.splitlines() if line.startswith('trocar force max'))
    assert row.split()[-3:] == ['0.0000', '1.0000', '+1.0000'] and '%' not in row
    table = comparison_table(['a', 'b'], [A, {**A, 'trocar_force_max_n': 3e-3}])
    row = next(line for line in table.splitlines() if line.startswith('trocar force max'))
    assert row.split()[-2:] == ['(+50.0', '%)']


def test_runs_of_another_plan_are_named():
    runs = [{**A, 'plan_digest': 'aa'}, {**A, 'plan_digest': 'aa'}, {**A, 'plan_digest': 'bb'},
            {**A, 'plan_digest': None}]
    assert different_plans(runs) == [2, 3]
    assert different_plans([A, A]) == []  # neither says: nothing to tell apart


@pytest.mark.parametrize('text, message', [
    ('tip_error_rms_m', 'expected FIGURE=VALUE'),
    ('speed=1', "no figure 'speed'"),
    ('tip_error_rms_m=abc', 'is not a number'),
    ('tip_error_rms_m=-1', 'finite value >= 0'),
    ('tip_error_rms_m=nan', 'finite value >= 0'),
])
def test_bad_floors_are_refused_with_the_reason(text, message):
    with pytest.raises(ValueError, match=message):
        parse_floor(text)
    assert parse_floor('tip_error_rms_m=2e-8') == ('tip_error_rms_m', 2e-8)


def test_a_bad_tolerance_is_refused():
    with pytest.raises(ValueError, match='finite share'):
        regressions(A, A, tolerance=float('nan'))
