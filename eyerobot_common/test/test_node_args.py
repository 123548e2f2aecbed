"""A node's command line, checked before rclpy starts."""

import pytest

from eyerobot_common.node_args import (
    NodeArgumentError,
    check_arguments,
    usage,
    wants_help,
)
from eyerobot_common.parameters import Param

TABLE = (Param('fidelity', 'realistic', 'the physics', choices=('ideal', 'realistic')),
         Param('control_period_s', 0.002, 'one control period', 's', 1e-5, 1.0,
               read_only=False))


def test_help_is_asked_for_before_the_ros_arguments_only():
    assert wants_help(['--help']) and wants_help(['-h', '--ros-args', '-p', 'a:=1'])
    assert not wants_help(['--ros-args', '-p', 'x:=--help']) and not wants_help([])


@pytest.mark.parametrize('argv', [[], ['--ros-args'], ['--ros-args', '-p', 'fidelity:=ideal'],
                                  ['--ros-args', '--param', 'control_period_s:=0.001',
                                   '-p', 'use_sim_time:=true', '-r', '__node:=other'],
                                  ['--ros-args', '-p', 'qos_overrides./clock.depth:=5']])
def test_what_a_node_takes(argv):
    check_arguments(argv, TABLE)


@pytest.mark.parametrize('argv, words', [
    (['--bogus'], "unknown argument '--bogus'"),
    (['--ros-args', '-p', 'fidelty:=ideal'], "no parameter 'fidelty'; did you mean 'fidelity'?"),
    (['--ros-args', '-p', 'colour:=red'], "no parameter 'colour' (--help lists them)"),
    (['--ros-args', '-p', 'fidelity'], '-p needs NAME:=VALUE'),
    (['--ros-args', '-p'], '-p needs NAME:=VALUE'),
    (['--ros-args', '--params-file', '/no/such.yaml'], '--params-file /no/such.yaml: no such '
     'file'),
    (['--ros-args', '--params-file', '/'], '--params-file /: not a readable file'),
])
def test_what_a_node_refuses_in_one_line(argv, words):
    with pytest.raises(NodeArgumentError) as refusal:
        check_arguments(argv, TABLE)
    assert words in str(refusal.value) and '\n' not in str(refusal.value)


def test_an_old_parameter_name_is_refused_with_its_new_one():
    table = (Param('law', 'rcm', 'the control law', choices=('rcm', 'jacobian')),)
    with pytest.raises(NodeArgumentError) as refusal:
        check_arguments(['--ros-args', '-p', 'mode:=jacobian'], table)
    assert str(refusal.value) == ("controller parameter 'mode' is now 'law' (the control law): "
                                  'law:=jacobian')
    check_arguments(['--ros-args', '-p', 'mode:=lockstep'],  # the simulator's own mode
                    (Param('mode', 'lockstep', 'timing', choices=('lockstep', 'realtime')),))


def test_the_usage_lists_each_parameter_with_default_range_unit_and_when_it_may_change():
    text = usage('eyerobot-sim', 'The simulator node.', TABLE)
    assert text.startswith('usage: eyerobot-sim [--ros-args [-p NAME:=VALUE ...] '
                           '[--params-file FILE]]\n\nThe simulator node.')
    assert "  fidelity          default 'realistic'; a string: 'ideal', 'realistic'; " \
        'read-only' in text
    assert '  control_period_s  default 0.002; a float in [1e-05, 1.0] s; live' in text
    assert '                    one control period' in text
