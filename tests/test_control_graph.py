"""The node graph in separate processes, in lockstep: sim, planner, delta, controller."""

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_testing import ChildProcess, spin_until

from eyerobot_msgs.msg import ControllerStatus
from eyerobot_msgs.srv import EnterEye

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
UM = 1e-6
STARTUP_TIMEOUT_S = 30.0
TRACE_TIMEOUT_S = 120.0


def _script(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent))
    assert path, f'{name} is not installed in this venv (make setup)'
    return path


def _nodes(delta_source='planner', shape='square'):
    # A 1 mm square (its perimeter 4 mm) and 2 ms control periods keep the run short; the
    # actuators' 5 mm/s bound the tip's sideways speed through the RCM to about 0.6 mm/s.
    period = ['-p', 'control_period_s:=0.002']
    return [
        [_script('eyerobot-sim'), '--ros-args', '-p', 'mode:=lockstep', *period],
        [_script('eyerobot-planner'), '--ros-args', '-p', f'shape:={shape}',
         '-p', 'step_m:=0.0002', '-p', 'scale_m:=0.0005'],
        [_script('eyerobot-delta'), '--ros-args', '-p', f'source:={delta_source}'],
        [_script('eyerobot-controller'), '--ros-args', *period,
         '-p', 'max_tip_speed_mps:=0.002', '-p', 'insertion_speed_mps:=0.004'],
    ]


class Graph:
    def __init__(self, node, children):
        self.node, self.children = node, children
        self.status: list[ControllerStatus] = []
        self.tips: list[PoseStamped] = []
        node.create_subscription(ControllerStatus, '/eyerobot/controller/status',
                                 self.status.append, RELIABLE)
        node.create_subscription(PoseStamped, '/eyerobot/sim/tip_pose', self.tips.append,
                                 RELIABLE)

    def alive(self):
        for child in self.children:
            assert child.proc.poll() is None, child.output()

    def wait_up(self):
        spin_until(self.node, lambda: self.status and self.tips or
                   any(c.proc.poll() is not None for c in self.children), STARTUP_TIMEOUT_S,
                   'the controller and the sim')
        self.alive()


def _start(children_args):
    return [ChildProcess(args) for args in children_args]


def test_the_square_is_traced_through_the_trocar_in_lockstep():
    rclpy.init()
    node = rclpy.create_node('control_graph_test')
    children = _start(_nodes())
    try:
        graph = Graph(node, children)
        graph.wait_up()
        enter = node.create_client(EnterEye, '/eyerobot/enter_eye')
        spin_until(node, enter.service_is_ready, STARTUP_TIMEOUT_S, 'enter_eye')
        future = enter.call_async(EnterEye.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=10)
        assert future.result().accepted, future.result().message
        spin_until(node, lambda: graph.status[-1].state == ControllerStatus.DONE or
                   graph.status[-1].state == ControllerStatus.HOLDING,
                   TRACE_TIMEOUT_S, 'the square to be traced')
        graph.alive()
        assert graph.status[-1].state == ControllerStatus.DONE, graph.status[-1].text
        # The status repeats the last event until the next; each sample's first report is
        # the moment it was reached.
        reached, seen = [], set()
        for s in graph.status:
            if s.event == ControllerStatus.EVENT_REACHED and s.event_source == 0 and \
                    s.event_index not in seen:
                seen.add(s.event_index)
                reached.append(s)
        indexes = [s.event_index for s in reached]
        assert indexes == list(range(len(indexes)))
        assert len(indexes) > 15
        assert max(s.tip_error for s in reached) < 1 * UM
        tracking = [s for s in graph.status if s.state == ControllerStatus.TRACKING]
        assert max(s.rcm_error for s in tracking) < 1 * UM
    finally:
        for child in children:
            child.__exit__(None, None, None)
        node.destroy_node()
        rclpy.shutdown()


def test_jog_moves_the_tip_by_its_delta_and_refusals_exit_non_zero():
    rclpy.init()
    node = rclpy.create_node('jog_test')
    children = _start(_nodes(delta_source='manual'))
    try:
        graph = Graph(node, children)
        graph.wait_up()
        time.sleep(0.5)
        spin_until(node, lambda: len(graph.tips) > 2, 5.0, 'tip poses')
        before = graph.tips[-1].pose.position
        jog = subprocess.run([sys.executable, _script('eyerobot-jog'), '--um', '--dz', '20',
                              '--dx', '-5'], capture_output=True, text=True, timeout=60)
        assert jog.returncode == 0, jog.stdout + jog.stderr
        assert jog.stdout.startswith('reached')
        count = len(graph.tips)
        spin_until(node, lambda: len(graph.tips) > count + 5, 5.0, 'tip poses after the jog')
        after = graph.tips[-1].pose.position
        moved = np.array([after.x - before.x, after.y - before.y, after.z - before.z])
        np.testing.assert_allclose(moved, [-5 * UM, 0, 20 * UM], atol=1e-9)
        refused = subprocess.run([sys.executable, _script('eyerobot-jog'), '--dx', '0.5'],
                                 capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and 'max_delta_m' in refused.stdout, refused.stdout
        bad = subprocess.run([sys.executable, _script('eyerobot-jog'), '--dx', 'nan'],
                             capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and 'finite' in bad.stderr
        graph.alive()
    finally:
        for child in children:
            child.__exit__(None, None, None)
        node.destroy_node()
        rclpy.shutdown()
