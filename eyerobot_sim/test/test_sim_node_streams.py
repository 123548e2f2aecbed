"""The sim node's decimated streams, in-process: which control periods publish /clock and
the ground truth, worked out by hand from the parameters."""

import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eyerobot_common import graph
from eyerobot_common.messages import stamp_nanoseconds
from eyerobot_kinematics import ACTUATOR_NAMES
from eyerobot_sim.sim_node import SimNode

PERIOD_NS = 2_000_000  # 2 ms control periods
COMMANDS = 20


@pytest.fixture
def graph_of_one():
    context = rclpy.Context()
    rclpy.init(context=context)
    sim = SimNode(context=context, parameter_overrides=[
        Parameter('control_period_s', value=PERIOD_NS * 1e-9),
        Parameter('ground_truth_every', value=5), Parameter('clock_every', value=3)])
    listener = rclpy.create_node('listener', namespace=graph.NAMESPACE, context=context)
    got = {name: [] for name in ('measured', 'tip', 'force', 'clock')}
    for key, kind, spec in (('measured', JointState, graph.MEASURED_JS),
                            ('tip', PoseStamped, graph.SIM_TIP_POSE),
                            ('force', WrenchStamped, graph.SIM_TROCAR_FORCE),
                            ('clock', Clock, graph.CLOCK)):
        listener.create_subscription(kind, spec.name, got[key].append, graph.qos(spec))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    yield sim, listener, executor, got
    executor.shutdown()
    listener.destroy_node()
    sim.destroy_node()
    rclpy.shutdown(context=context)


def _stamps_ms(messages, field='header') -> list[float]:
    return [stamp_nanoseconds(getattr(m, field).stamp if field == 'header' else m.clock)
            / 1e6 for m in messages]


def _spin_until(executor, done, timeout_s=20.0):
    end = time.monotonic() + timeout_s
    while not done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert done(), 'the messages did not all arrive'


def test_clock_and_ground_truth_come_once_every_so_many_periods_and_with_each_keep_alive(
        graph_of_one):
    sim, listener, executor, got = graph_of_one
    # Matched before anything counts: the node published period 0 when it started, before
    # the listener was there; the keep-alive sends the whole state again.
    _spin_until(executor, lambda: sim.count_subscribers(graph.SIM_TIP_POSE.name) > 0 and
                sim.count_subscribers(graph.CLOCK.name) > 0 and
                sim.count_subscribers(graph.MEASURED_JS.name) > 0)
    sim._on_idle_timer()  # no command since the start: the state of period 0 again
    for _ in range(COMMANDS):  # periods 1 .. 20, each answering the newest state
        command = JointState(name=list(ACTUATOR_NAMES),
                             position=sim.sim.actuator_positions().tolist())
        command.header.stamp = sim.sim_stamp()
        sim._on_servo_jp(command)
    sim._commands_since_status = 0
    sim._on_idle_timer()  # a keep-alive of period 20: the clock and the ground truth too
    _spin_until(executor, lambda: len(got['measured']) == 1 + COMMANDS + 1 and
                len(got['tip']) == 1 + 4 + 1 and len(got['clock']) == 1 + 6 + 1)
    # Every period's state; the keep-alives repeat the state they follow.
    assert _stamps_ms(got['measured']) == [0.0] + [2.0 * k for k in range(1, 21)] + [40.0]
    # The ground truth in the blocks of 5 periods: 5, 10, 15, 20 (period 0's block was
    # the start, before the listener matched); the trocar force with it.
    assert _stamps_ms(got['tip']) == [0.0, 10.0, 20.0, 30.0, 40.0, 40.0]
    assert _stamps_ms(got['force']) == _stamps_ms(got['tip'])
    # /clock every 3 periods: 3, 6, ..., 18.
    assert _stamps_ms(got['clock'], 'clock') == [0.0, 6.0, 12.0, 18.0, 24.0, 30.0, 36.0, 40.0]
