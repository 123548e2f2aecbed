"""eyerobot-ctl reads a parameter value from the shell as the parameter's type."""

import pytest
from rcl_interfaces.msg import ParameterType as T

from eyerobot_control.ctl import parse_value


@pytest.mark.parametrize('text, kind, value', [
    ('1e-5', T.PARAMETER_DOUBLE, 1e-5),    # YAML 1.1 reads it as text
    ('-1', T.PARAMETER_DOUBLE, -1.0),      # a float, so the node's refusal is its range
    ('2', T.PARAMETER_DOUBLE, 2.0),
    (' 0.5 ', T.PARAMETER_DOUBLE, 0.5),
    ('7', T.PARAMETER_INTEGER, 7),
    ('True', T.PARAMETER_BOOL, True),
    ('false', T.PARAMETER_BOOL, False),
    ('1e-5', T.PARAMETER_STRING, '1e-5'),  # text stays as it is
    ('manual', T.PARAMETER_STRING, 'manual'),
    ('[1, 2e-5, -3]', T.PARAMETER_DOUBLE_ARRAY, [1.0, 2e-5, -3.0]),
    ('[0.0]', T.PARAMETER_DOUBLE_ARRAY, [0.0]),
    ('[1, 2]', T.PARAMETER_INTEGER_ARRAY, [1, 2]),
    ('[a, b]', T.PARAMETER_STRING_ARRAY, ['a', 'b']),
])
def test_a_value_is_read_as_its_parameters_type(text, kind, value):
    parsed = parse_value(text, kind)
    assert parsed == value and type(parsed) is type(value)


@pytest.mark.parametrize('text, kind, words', [
    ('fast', T.PARAMETER_DOUBLE, "'fast' is not a number"),
    ('1.5', T.PARAMETER_INTEGER, "'1.5' is not an integer"),
    ('9' * 30, T.PARAMETER_INTEGER, 'is not an integer'),  # beyond 64 bits
    ('yes', T.PARAMETER_BOOL, "'yes' is not true or false"),
    ('1', T.PARAMETER_DOUBLE_ARRAY, "'1' is not a list of numbers"),
    ('[1, x]', T.PARAMETER_DOUBLE_ARRAY, 'is not a list of numbers'),
    ('[]', T.PARAMETER_DOUBLE_ARRAY, 'is not a list'),
    ('[true]', T.PARAMETER_DOUBLE_ARRAY, 'is not a list'),
])
def test_a_value_that_is_not_of_the_type_says_so_in_one_line(text, kind, words):
    with pytest.raises(ValueError, match=words) as error:
        parse_value(text, kind)
    assert '\n' not in str(error.value)
