"""A fault of the robot injected in the realistic simulator node, found by the controller
node over topics: the graph's wiring of the watches (eyerobot_bringup/test/
test_fault_detection.py checks each fault on the cores)."""

import pytest
import rclpy
from graph_testing import STARTUP_TIMEOUT_S, TRACE_TIMEOUT_S, node_commands, running_graph
from ros_testing import spin_until
from std_srvs.srv import Trigger

from eyerobot_common import graph
from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse
from eyerobot_msgs.msg import ControllerStatus

pytestmark = pytest.mark.ros

FAULT_TIMEOUT_S = TRACE_TIMEOUT_S  # 0.4 s of sim time, in lockstep on a loaded machine


def test_the_trocar_pushed_sideways_is_a_fault_the_controller_says():
    scene = default_scene()
    inside = joints_to_actuators(rcm_inverse(scene.shape_centre, scene.rcm_point))
    where = ','.join(repr(float(v)) for v in inside)
    commands = node_commands(extra={
        # The needle through the RCM at the shape's centre from the start; 0.2 s into the
        # trace the trocar moves 0.2 mm sideways (the force passes 7.5 mN at 75 um).
        'sim': ['fidelity:=realistic', f'initial_actuators:=[{where}]',
                'faults:=trocar_shift at 0.2 by 0 2e-4 0 over 0.2'],
        'controller': ['actuator_speed_share:=0.6'],
    })
    with running_graph('fault_graph_test', commands) as (node, running):
        trace = node.create_client(Trigger, graph.TRACE.name)
        spin_until(node, trace.service_is_ready, STARTUP_TIMEOUT_S, 'the trace service')
        future = trace.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=STARTUP_TIMEOUT_S)
        assert future.result() is not None and future.result().success, future.result()
        spin_until(node, lambda: running.status and
                   running.status[-1].state == ControllerStatus.FAULT, FAULT_TIMEOUT_S,
                   'the controller to fault')
        running.alive()
        text = running.status[-1].text
        assert 'the needle pushes the trocar with' in text and \
            '(max_trocar_force_n 7.50 mN)' in text, text
