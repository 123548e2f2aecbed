"""Every node declares its parameters from its table, and a bad one stops it with one line.

A user who types `-p physics_rate_hz:=1000` (an integer for a float), `:=abc` or a value
out of range gets one line naming the parameter, the value and what is allowed, and
exit code 2: no traceback, nothing started.
"""

import subprocess
import sys

import pytest
import rclpy
from graph_testing import script
from rclpy.parameter import Parameter

from eyerobot_common import graph
from eyerobot_control import controller_node, delta_node
from eyerobot_foxglove import bridge_node
from eyerobot_planner import planner_node
from eyerobot_recording import recorder
from eyerobot_sim import sim_node
from eyerobot_viz import viz_node

pytestmark = pytest.mark.ros

ROS_OWN = {'use_sim_time', 'start_type_description_service'}  # rclpy's, on every node
# pybullet's C module prints this line to stderr when it is imported; it is not ours.


@pytest.mark.parametrize('program, setting, words', [
    ('eyerobot-sim', 'physics_rate_hz:=1000',
     ['physics_rate_hz:=1000 refused: an integer', 'a float in [1.0, 100000.0] Hz',
      'write 1000.0']),
    ('eyerobot-sim', 'physics_rate_hz:=abc',
     ["physics_rate_hz:='abc' refused: a string", 'a float in [1.0, 100000.0] Hz']),
    ('eyerobot-sim', 'control_period_s:=0.0015',  # the config object: periods must fit
     ['control_period_s (0.0015 s) must be a whole number (>= 1) of physics periods']),
    ('eyerobot-controller', 'max_delta_m:=1',
     ['max_delta_m:=1 refused: an integer', 'a float in (0.0, 0.05] m']),
    ('eyerobot-controller', 'max_delta_m:=1.0',
     ['max_delta_m:=1.0 refused: out of range', 'a float in (0.0, 0.05] m']),
    ('eyerobot-controller', 'law:=fast', ["law:='fast' refused", "'rcm', 'jacobian'"]),
    ('eyerobot-planner', 'loops:=0', ['loops:=0 refused: out of range', '[1, 1000]']),
    ('eyerobot-delta', 'offset:=[0.0,0.0]', ['offset:=[0.0,0.0] refused: 2 values',
                                            'a list of 3 floats']),
    ('eyerobot-viz', 'traced_path_every:=0', ['traced_path_every:=0 refused: out of range',
                                              '[1, 100000]']),
    ('eyerobot-foxglove', 'port:=70000', ['port:=70000 refused: out of range',
                                          '[0, 65535]']),
    ('eyerobot-delta', 'executor:=fast', ["executor:='fast' refused: not one of the choices",
                                          "'events', 'single_threaded'"]),
    ('eyerobot-record', 'flush_period_s:=2.0', ['flush_period_s:=2.0 refused: out of range',
                                                '(0.0, 1.0] s']),
])
def test_a_bad_parameter_is_refused_with_one_line_and_exit_code_2(program, setting, words):
    result = subprocess.run([sys.executable, script(program), '--ros-args', '-p', setting],
                            capture_output=True, text=True, timeout=60)
    lines = [line for line in result.stderr.splitlines() if line.strip()]  # no banner
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    assert len(lines) == 1 and lines[0].startswith(f'{program}: '), result.stderr
    for word in words:
        assert word in lines[0]


RENAMED = ("eyerobot-controller: controller parameter 'mode' is now 'law' (the control "
           'law): law:=jacobian')


def test_the_controllers_old_law_name_is_refused_with_the_new_one(tmp_path):
    """The controller's `mode` is `law` now: the old name given on the command line or in
    a params file is one line naming the new one, exit 2 (a params file's was kept by
    rclpy as an override nothing declared: the controller ran on its default law)."""
    params = tmp_path / 'params.yaml'
    params.write_text(f'{graph.node_name("controller")}:\n  ros__parameters:\n'
                      '    mode: jacobian\n')
    for arguments in (['-p', 'mode:=jacobian'], ['--params-file', str(params)]):
        result = subprocess.run([sys.executable, script('eyerobot-controller'), '--ros-args',
                                 *arguments], capture_output=True, text=True, timeout=60)
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert result.returncode == 2 and lines == [RENAMED], (arguments, result.stderr)


@pytest.fixture
def nodes(tmp_path):
    rclpy.init()
    made = []
    try:
        made.append((planner_node.PARAMETERS, planner_node.PlannerNode()))
        made.append((delta_node.PARAMETERS, delta_node.DeltaNode()))
        made.append((controller_node.PARAMETERS, controller_node.ControllerNode()))
        made.append((sim_node.PARAMETERS, sim_node.SimNode()))
        made.append((viz_node.PARAMETERS, viz_node.VizNode()))
        made.append((bridge_node.PARAMETERS, bridge_node.BridgeNode(parameter_overrides=[
            Parameter('port', value=0)])))  # any free port
        made.append((recorder.PARAMETERS, recorder.RecorderNode(parameter_overrides=[
            Parameter('output', value=str(tmp_path / 'bag'))])))
        yield made
    finally:
        for _, node in made:
            if isinstance(node, recorder.RecorderNode):
                node.close()
            node.destroy_node()
        rclpy.shutdown()


def test_every_parameter_of_every_node_comes_from_its_table_fully_described(nodes):
    for table, node in nodes:
        declared = set(node.list_parameters([], 0).names) - ROS_OWN
        assert declared == {p.name for p in table}, node.get_name()
        for param, descriptor in zip(table, node.describe_parameters([p.name for p in table]),
                                     strict=True):
            where = f'{node.get_name()}.{param.name}'
            assert descriptor.description.startswith(param.description), where
            assert descriptor.additional_constraints == param.allowed(), where
            assert descriptor.read_only == param.read_only, where
            if param.numeric:
                assert param.unit and (param.low is not None and param.high is not None), where
