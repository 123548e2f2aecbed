"""The parameter table: what is allowed, the one-line refusals, the descriptors."""

import math

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from eyerobot_common.parameters import (
    Param,
    ParameterError,
    Renamed,
    declare_parameters,
    descriptor,
    named,
    on_set_callback,
    renamed,
    ros_value,
)

RATE = Param('physics_rate_hz', 1000.0, 'physics steps per simulated second', 'Hz',
             1.0, 100000.0)
DELTA = Param('max_delta_m', 0.01, 'largest delta taken', 'm', 0.0, 0.05, low_open=True)
LAW = Param('law', 'rcm', 'control law', choices=('rcm', 'jacobian'))
NOISE = Param('noise', [0.0] * 6, 'sensor noise', 'm', 0.0, 1e-3, lengths=(6,))
LOOPS = Param('loops', 1, 'times the shape is traced', '1', 1, 1000, read_only=False)


def test_allowed_says_type_range_and_unit():
    assert RATE.allowed() == 'a float in [1.0, 100000.0] Hz'
    assert DELTA.allowed() == 'a float in (0.0, 0.05] m'
    assert LAW.allowed() == "a string: 'rcm', 'jacobian'"
    assert NOISE.allowed() == 'a list of 6 floats each in [0.0, 0.001] m'
    assert LOOPS.allowed() == 'an integer in [1, 1000]'


@pytest.mark.parametrize('param, value, words', [
    (RATE, 1000, 'an integer; expected a float in [1.0, 100000.0] Hz (write 1000.0)'),
    (RATE, 'abc', 'a string; expected a float'),
    (RATE, 0.5, 'out of range; expected a float in [1.0, 100000.0] Hz'),
    (RATE, math.nan, 'not finite'),
    (DELTA, 1, 'an integer; expected a float in (0.0, 0.05] m (write 1.0)'),
    (DELTA, 0.0, 'out of range'),  # the open end
    (DELTA, 1.0, 'out of range'),
    (LAW, 'fast', "not one of the choices; expected a string: 'rcm', 'jacobian'"),
    (NOISE, [0.0] * 5, '5 values; expected a list of 6 floats'),
    (NOISE, [0, 0, 0, 0, 0, 0], 'a list of integers; expected a list of 6 floats'),
    (NOISE, [0.0] * 5 + [-1e-6], 'out of range'),
    (LOOPS, True, 'a boolean; expected an integer'),
    # A YAML escape (or a shell's undecodable bytes) of a lone surrogate: the launcher
    # wrote it into the params file, and every node died reading it.
    (LAW, '\udcff', 'not UTF-8 text'),
    (LOOPS, 16 ** 2000, 'beyond 64 bits; expected an integer in [1, 1000]'),  # (isfinite
    (LOOPS, -2 ** 63 - 1, 'beyond 64 bits'),                                 # raised)
])
def test_a_refusal_is_one_line_with_the_parameter_the_value_and_what_is_allowed(
        param, value, words):
    with pytest.raises(ParameterError) as refused:
        param.check(value)
    message = str(refused.value)
    assert message.startswith(f'parameter {param.name}:=')
    assert words in message and '\n' not in message


def test_a_refusal_of_a_huge_or_nested_value_stays_short_and_quick():
    """A params file can hold lists of millions, lists in lists, a list that holds itself
    (a YAML alias): the refusal names the kind one level down and shows the value cut
    short, in one short line (it recursed into every element, and printed them all)."""
    itself = []
    itself.append(itself)
    bomb = ['lol'] * 9
    for _ in range(7):  # 9**8 strings, each list shared 9 times (a YAML alias bomb)
        bomb = [bomb] * 9
    for value, words in ((itself, 'a list of lists; expected a string'),
                         (bomb, 'a list of lists; expected a string'),
                         ([[1.0]], 'a list of lists; expected a string'),
                         ([1.0] * 100_000, 'a list of floats; expected a string'),
                         (16 ** 5000, 'an integer; expected a string'),
                         ('x' * 100_000, 'not one of the choices')):
        with pytest.raises(ParameterError) as refused:
            LAW.check(value)
        message = str(refused.value)
        assert words in message and len(message) < 200, message[:300]
    with pytest.raises(ParameterError, match=r'noise:=\[0\.0,0\.0,.*\.\.\. refused: 100000 '
                       'values'):
        NOISE.check([0.0] * 100_000)


def test_a_value_no_ros_parameter_holds_is_none():
    assert ros_value(2 ** 63 - 1).integer_value == 2 ** 63 - 1
    for value in (2 ** 63, -2 ** 63 - 1, [1, 2 ** 70], [0.5, 10 ** 400], {'a': 1}, [],
                  [1, 'a']):
        assert ros_value(value) is None, value


def test_allowed_values_pass_including_the_bounds():
    for param, value in ((RATE, 1.0), (RATE, 100000.0), (DELTA, 0.05), (LAW, 'jacobian'),
                         (NOISE, [1e-3] * 6), (LOOPS, 1000)):
        param.check(value)


def test_a_table_default_that_breaks_its_own_range_is_a_programming_error():
    with pytest.raises(AssertionError, match='default of x'):
        Param('x', 2.0, 'x', 'm', 0.0, 1.0)


def test_the_descriptor_carries_description_unit_range_and_read_only():
    described = descriptor(RATE)
    assert described.description == 'physics steps per simulated second [Hz]'
    assert described.additional_constraints == RATE.allowed()
    assert described.read_only
    (fp_range,) = described.floating_point_range
    assert (fp_range.from_value, fp_range.to_value) == (1.0, 100000.0)
    (int_range,) = descriptor(LOOPS).integer_range
    assert (int_range.from_value, int_range.to_value) == (1, 1000)
    assert not descriptor(LOOPS).read_only


@pytest.fixture
def context():
    rclpy.init()
    yield
    rclpy.shutdown()


def test_declare_parameters_refuses_a_wrong_override_before_anything_starts(context):
    node = Node('parameters_test', parameter_overrides=[Parameter('physics_rate_hz',
                                                                  value=1000)])
    try:
        with pytest.raises(ParameterError, match=r'physics_rate_hz:=1000 refused: an integer'):
            declare_parameters(node, [RATE])
    finally:
        node.destroy_node()


def test_an_old_name_is_found_where_its_new_one_is_declared_and_refused_with_it():
    rename = renamed('mode', ['law', 'timing'])
    assert rename == Renamed('controller', 'mode', 'law', 'the control law')
    assert rename.refusal('law:=jacobian') == ("controller parameter 'mode' is now 'law' "
                                               '(the control law): law:=jacobian')
    assert renamed('mode', ['mode', 'fidelity']) is None  # the simulator's own mode
    assert renamed('mode', ['loops']) is None  # a node that never had it: no such parameter
    assert renamed('law', ['law']) is None


def test_declare_parameters_refuses_an_old_name_with_its_new_one(context):
    """(A params file that says `mode:` for the controller: rclpy keeps it as an override
    that nothing declares, and the controller ran on its default law.)"""
    law = Param('law', 'rcm', 'the control law', choices=('rcm', 'jacobian'))
    node = Node('controller', parameter_overrides=[Parameter('mode', value='jacobian')])
    try:
        with pytest.raises(ParameterError) as refused:
            declare_parameters(node, [law])
        assert str(refused.value) == ("controller parameter 'mode' is now 'law' (the control "
                                      'law): law:=jacobian')
    finally:
        node.destroy_node()


def test_declare_parameters_gives_the_values_and_the_callback_checks_changes(context):
    node = Node('parameters_test', parameter_overrides=[Parameter('physics_rate_hz',
                                                                  value=500.0)])
    accepted = []
    try:
        values = declare_parameters(node, [RATE, NOISE, LOOPS])
        assert values == {'physics_rate_hz': 500.0, 'noise': [0.0] * 6, 'loops': 1}
        callback = on_set_callback([LOOPS], accepted.append)
        node.add_on_set_parameters_callback(callback)
        assert not node.set_parameters([Parameter('loops', value=0)])[0].successful
        assert node.set_parameters([Parameter('loops', value=7)])[0].successful
        assert accepted == [{'loops': 7}]
        assert node.get_parameter('loops').value == 7
    finally:
        node.destroy_node()


def test_a_refusal_of_the_accept_step_refuses_the_change(context):
    node = Node('parameters_test')

    def accept(changes):
        raise ValueError('the new plan is refused')

    try:
        declare_parameters(node, [LOOPS])
        node.add_on_set_parameters_callback(on_set_callback([LOOPS], accept))
        result = node.set_parameters([Parameter('loops', value=3)])[0]
        assert not result.successful and result.reason == 'the new plan is refused'
        assert node.get_parameter('loops').value == 1
    finally:
        node.destroy_node()


def test_a_clients_name_is_shown_as_it_is_or_quoted_and_cut_to_one_short_line():
    assert named('/chatter') == '/chatter'
    assert named('a\nb') == "'a\\nb'"
    long = named('x' * 500)
    assert long.startswith("'xxx") and long.endswith('...') and len(long) == 80
