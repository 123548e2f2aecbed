"""Fuzz: the graph's topics, services and parameters, while the needle is in the eye.

Thousands of malformed messages, service calls and parameter changes: every node stays up
and refuses; no set-point leaves the actuator limits, no tip set-point the eye's safe
region; a normal trace passes afterwards (the rule for bad input: tests/fuzzing.py).
"""

import math
import random

import numpy as np
import pytest
import rclpy
from fuzzing import BAD_NUMBERS, bad_delta, bad_joint_state
from fuzzing import fuzz_graph as fuzz_graph
from geometry_msgs.msg import PoseStamped
from graph_testing import SQUARE_SCALE_M, WATCH_DEPTH
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_testing import STARTUP_TIMEOUT_S, spin_until
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from test_control_graph import enter_eye, wait_finished

from eyerobot_common.graph import (
    DELTA,
    ENTER_EYE,
    MANUAL_DELTA,
    MEASURED_JS,
    NAMESPACE,
    PATH_SAMPLE,
    REQUEST_NEXT_SAMPLE,
    RESUME,
    SERVO_JP,
    SETPOINT_CP,
    START_PATH,
    STOP,
    TRACE,
    qos,
)
from eyerobot_kinematics import default_model, default_scene
from eyerobot_msgs.msg import ControllerStatus, PathSample, SampleRequest, TaskDelta
from eyerobot_msgs.srv import EnterEye, StartPath

pytestmark = pytest.mark.ros

PER_TOPIC = 400
CALLS_PER_SERVICE = 40
MODEL, SCENE = default_model(), default_scene()


def _bad_sample(rng: random.Random) -> PathSample:
    message = PathSample(index=rng.choice([0, 1, 3, 999, 2 ** 32 - 1]), count=rng.randrange(5),
                         last=rng.random() < 0.5, shape='fuzz')
    message.position.x, message.position.y, message.position.z = (
        rng.choice(BAD_NUMBERS) for _ in range(3))
    return message


def _call(node, client, request, timeout_s=10.0):
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    assert future.done(), f'{client.srv_name} did not answer'
    return future.result()


def _parameter(name, value) -> Parameter:
    if isinstance(value, str):
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    elif isinstance(value, int):
        v = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    return Parameter(name=name, value=v)


def test_fuzzed_input_is_refused_and_a_trace_passes_afterwards(fuzz_graph, tmp_path):
    rng = random.Random(20261213)
    corrupt = tmp_path / 'corrupt.txt'
    corrupt.write_bytes(bytes(rng.randrange(256) for _ in range(300)))
    node, graph = fuzz_graph
    bad_setpoints, unsafe_tips, tried = [], [], {}
    tracking_started = []

    def check_servo(message: JointState) -> None:
        if message.header.frame_id == 'fuzz':
            return
        a = np.array(message.position)
        beyond = np.any(a < MODEL.actuator_lower - 1e-12) or \
            np.any(a > MODEL.actuator_upper + 1e-12)
        if a.shape != (6,) or not np.all(np.isfinite(a)) or beyond:
            bad_setpoints.append(a)

    def check_setpoint(pose: PoseStamped) -> None:
        p = pose.pose.position
        if tracking_started and not SCENE.is_safe([p.x, p.y, p.z]):
            unsafe_tips.append((p.x, p.y, p.z))

    node.create_subscription(JointState, SERVO_JP.name, check_servo,
                             qos(SERVO_JP, WATCH_DEPTH))
    node.create_subscription(PoseStamped, SETPOINT_CP.name, check_setpoint,
                             qos(SETPOINT_CP, WATCH_DEPTH))

    def publisher(message_class, spec):
        return node.create_publisher(message_class, spec.name, qos(spec, WATCH_DEPTH))

    publishers = {
        'servo_jp': (publisher(JointState, SERVO_JP), bad_joint_state),
        'measured_js': (publisher(JointState, MEASURED_JS), bad_joint_state),
        'delta': (publisher(TaskDelta, DELTA), bad_delta),
        'manual_delta': (publisher(TaskDelta, MANUAL_DELTA), bad_delta),
        'path_sample': (publisher(PathSample, PATH_SAMPLE), _bad_sample),
        'request_next_sample': (publisher(SampleRequest, REQUEST_NEXT_SAMPLE),
                                lambda r: SampleRequest(index=r.choice(
                                    [0, 3, 10 ** 6, 2 ** 32 - 1]))),
    }
    enter_eye(node)
    spin_until(node, lambda: len(graph.reached_in_order()) >= 3, STARTUP_TIMEOUT_S, 'tracing')
    tracking_started.append(True)
    spin_until(node, lambda: all(p.get_subscription_count() > 0
                                 for p, _ in publishers.values()), 10.0, 'subscribers')
    for _ in range(PER_TOPIC):
        for name, (publisher, make) in publishers.items():
            publisher.publish(make(rng))
            tried[name] = tried.get(name, 0) + 1
        rclpy.spin_once(node, timeout_sec=0.0)

    start_path = node.create_client(StartPath, START_PATH.name)
    enter = node.create_client(EnterEye, ENTER_EYE.name)
    set_planner = node.create_client(SetParameters, f'{NAMESPACE}/planner/set_parameters')
    for client in (start_path, enter, set_planner):
        spin_until(node, client.service_is_ready, 10.0, client.srv_name)
    for _ in range(CALLS_PER_SERVICE):
        request = StartPath.Request(
            shape=rng.choice(['star', '', str(corrupt), '/nonexistent.txt', 'circle']),
            scale=rng.choice([math.nan, -1.0, 0.5, 1e9]), rotation=rng.choice([0.0, math.inf]),
            centre=rng.choice([[], [1.0], [math.nan] * 3, [0.0, 0.0, 0.0]]))
        assert not _call(node, start_path, request).accepted
        points = [[rng.choice(BAD_NUMBERS) for _ in range(3)]
                  for _ in range(rng.choice([1, 2, 3]))]
        request = EnterEye.Request()
        for x, y, z in points:
            request.trocar_points.append(type(PoseStamped().pose.position)(x=x, y=y, z=z))
        assert not _call(node, enter, request).accepted
        change = rng.choice([('step_m', -1.0), ('loops', 0), ('shape', 'nope'),
                             ('scale_m', 1.0), ('densify', 'spline')])
        result = _call(node, set_planner, SetParameters.Request(
            parameters=[_parameter(*change)]))
        assert not result.results[0].successful
    tried.update(start_path=CALLS_PER_SERVICE, enter_eye=CALLS_PER_SERVICE,
                 planner_parameters=CALLS_PER_SERVICE)
    for publisher, _ in publishers.values():  # no late fuzz into the trace below
        node.destroy_publisher(publisher)
    quiet_until = node.get_clock().now().nanoseconds + 2e9
    spin_until(node, lambda: node.get_clock().now().nanoseconds > quiet_until, 5.0, 'quiet')
    graph.alive()
    assert bad_setpoints == [], bad_setpoints[:3]
    assert unsafe_tips == [], unsafe_tips[:3]

    # Still working: stop (it holds until resume), re-plan the default square, trace it
    # from the start.
    stop = node.create_client(Trigger, STOP.name)
    resume = node.create_client(Trigger, RESUME.name)
    trace = node.create_client(Trigger, TRACE.name)
    for client in (stop, resume, trace):
        spin_until(node, client.service_is_ready, 10.0, client.srv_name)
    assert _call(node, stop, Trigger.Request()).success
    assert _call(node, resume, Trigger.Request()).success
    replan = StartPath.Request(shape='square', scale=SQUARE_SCALE_M)
    assert _call(node, start_path, replan).accepted
    graph.status.clear()
    assert _call(node, trace, Trigger.Request()).success
    wait_finished(node, graph)
    assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
    order = graph.reached_in_order()
    assert order == list(range(len(order))) and len(order) > 15
    graph.alive()
    assert bad_setpoints == [] and unsafe_tips == []
    print(f'\nfuzz: {sum(tried.values())} inputs tried: {tried}; all refused or harmless; '
          'no set-point out of limits, no tip set-point out of the safe region')

