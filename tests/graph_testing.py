"""The node graph in child processes for multi-process tests: commands, and a watcher."""

import contextlib
import math
import os
import shutil
import sys
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseStamped
from ros_testing import STARTUP_TIMEOUT_S, ChildProcess, spin_until
from sensor_msgs.msg import JointState

from eyerobot_common import access
from eyerobot_common.graph import CONTROLLER_STATUS, MEASURED_JS, SIM_TIP_POSE, qos
from eyerobot_msgs.msg import ControllerStatus, TaskDelta

WATCH_DEPTH = 100  # the watchers' history: room while a test does not spin
# The controllers' state_timeout_s in these tests [s] (wall clock): four times the
# default, so that a loaded shared machine stalling the lockstep loop for a moment does
# not make them hold in the middle of a test that is about something else.
STATE_TIMEOUT_S = 2.0
# The same for a graph started by eyerobot-launch (the operator's tools' tests).
LAUNCH_ON_A_LOADED_MACHINE = ('--set', f'controller.state_timeout_s={STATE_TIMEOUT_S}')
# For a launched graph on the ideal simulator (sim.fidelity=ideal), as node_commands(): the
# entry's set-points at the actuators' full speed and the insertion at L5's 5 mm/s (the
# shipped 0.6 share and 2 mm/s are for the realistic piezos, which trail; the ideal
# simulator's actuators follow within a period): the entry takes about 5 s of sim time
# instead of about 12.
FAST_IDEAL_ENTRY = ('--set', 'controller.actuator_speed_share=1.0',
                    '--set', 'controller.insertion_speed_mps=0.005')
TRACE_TIMEOUT_S = 300.0  # a trace of seconds alone, ten times slower on a loaded machine
# The graph tests' square: 0.25 mm a unit, 0.5 mm a side (its 81 samples 25 um apart, the
# reach tolerance 1 um). The size is not what they check; the trace's time is the path's
# length at the actuators' speed (a 1 mm square took 7 s of sim time, this one 3.6 s).
SQUARE_SCALE_M = 0.00025
# The run's token the tests give the servers that can command (eyerobot_common.access),
# so that their clients know it; a test of the generated one reads what the launcher prints.
TOKEN = 'eyerobot-tests-0123456789abcdef'


def with_token(env: dict | None = None, token: str = TOKEN) -> dict[str, str]:
    """An environment (default: this process's) that gives the servers `token`."""
    return {**(os.environ if env is None else env), access.TOKEN_ENV: token}


def script(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent))
    assert path, f'{name} is not installed in this venv (make setup)'
    return path


def node_commands(delta_source='planner', shape='square', extra=None) -> dict[str, list[str]]:
    """Commands of sim, planner, delta and controller; `extra` adds parameters per node.

    A 0.5 mm square (its perimeter 2 mm, SQUARE_SCALE_M) and 2 ms control periods keep a
    run short, and so do set-points at the actuators' full speed (5 mm/s; the shipped share
    of it, 0.6, is for the realistic piezos, which trail: the ideal simulator's actuators
    follow within a period) and the insertion at L5's full speed: the run takes 8.6 s of
    sim time (5 of them the entry), not 20.
    """
    period = ['-p', 'control_period_s:=0.002']
    extra = extra or {}
    commands = {
        # ideal: the graph tests check the loop's exactness (tip and RCM within 1 um)
        'sim': [script('eyerobot-sim'), '--ros-args', '-p', 'timing:=lockstep', '-p',
                'fidelity:=ideal', *period],
        'planner': [script('eyerobot-planner'), '--ros-args', '-p', f'shape:={shape}',
                    '-p', 'step_m:=0.0002', '-p', f'scale_m:={SQUARE_SCALE_M}',
                    '-p', 'use_sim_time:=true'],
        'delta': [script('eyerobot-delta'), '--ros-args', '-p', f'source:={delta_source}'],
        'controller': [script('eyerobot-controller'), '--ros-args', *period,
                       '-p', 'max_tip_speed_mps:=0.002', '-p', 'insertion_speed_mps:=0.005',
                       '-p', 'actuator_speed_share:=1.0',
                       '-p', f'state_timeout_s:={STATE_TIMEOUT_S}',
                       # a loaded machine can stall the lockstep loop for a moment
                       '-p', 'resume_on_fresh_state:=true'],
    }
    for name, parameters in extra.items():
        for parameter in parameters:
            commands[name] += ['-p', parameter]
    return commands


def start(commands: dict[str, list[str]]) -> dict[str, ChildProcess]:
    return {name: ChildProcess(args) for name, args in commands.items()}


def reached_in_order(statuses) -> list[int]:
    """Planner samples reached, in the order first reported (the status repeats the
    last event until the next)."""
    order = []
    for s in statuses:
        if s.event == ControllerStatus.EVENT_REACHED and \
                s.event_source == TaskDelta.SOURCE_PLANNER and \
                (not order or order[-1] != s.event_index):
            order.append(s.event_index)
    return order


def bag_statuses_and_plan(bag) -> tuple[list, int | None]:
    """A run's bag: the controller's statuses in order, and the planned path's length
    (None if it has none)."""
    from eyerobot_common import graph
    from eyerobot_recording import read_messages
    statuses, planned = [], None
    for topic, _, _, message in read_messages(bag, [graph.CONTROLLER_STATUS.name,
                                                    graph.PLANNED_PATH.name]):
        if topic == graph.PLANNED_PATH.name:
            planned = len(message.poses)
        else:
            statuses.append(message)
    return statuses, planned


class Graph:
    """Watches the controller status; the true tip (`tips`) and the measured state
    (`measured`) only when asked for (`watch`, or `watch_measured()` later).

    The true tip and the measured state come once per control period: taking them in this
    Python process cost about 6 s of CPU per square traced, a third of the run's, and the
    graph's processes waited for the CPU meanwhile; a test that never reads them leaves
    them alone.
    """

    def __init__(self, node, children: dict[str, ChildProcess], watch: tuple[str, ...] = ()):
        unknown = set(watch) - {'tips', 'measured'}
        assert not unknown, f'Graph cannot watch {sorted(unknown)}'
        self.node, self.children, self.watch = node, children, tuple(watch)
        self.status: list[ControllerStatus] = []
        self.tips: list[PoseStamped] = []
        self.measured: list[JointState] = []
        node.create_subscription(ControllerStatus, CONTROLLER_STATUS.name, self.status.append,
                                 qos(CONTROLLER_STATUS, WATCH_DEPTH))
        if 'tips' in watch:
            node.create_subscription(PoseStamped, SIM_TIP_POSE.name, self.tips.append,
                                     qos(SIM_TIP_POSE, WATCH_DEPTH))
        if 'measured' in watch:
            self.watch_measured()

    def watch_measured(self) -> None:
        """From now on keep the last measured state (`measured[-1]`)."""
        self.node.create_subscription(JointState, MEASURED_JS.name, self._keep_last,
                                      qos(MEASURED_JS, WATCH_DEPTH))

    def _keep_last(self, message: JointState) -> None:
        self.measured[:] = [message]

    def alive(self, *except_for: str) -> None:
        for name, child in self.children.items():
            if name not in except_for:
                assert child.proc.poll() is None, f'{name} died:\n{child.output()}'

    def wait_up(self) -> None:
        # The controller is ready when it has the measured state (its tip error is known);
        # a watched true tip has come too.
        spin_until(self.node, lambda: self.status and math.isfinite(self.status[-1].tip_error)
                   and (self.tips or 'tips' not in self.watch)
                   or any(c.proc.poll() is not None for c in self.children.values()),
                   STARTUP_TIMEOUT_S, 'the controller and the sim')
        self.alive()

    def reached_in_order(self) -> list[int]:
        return reached_in_order(self.status)

    def stop(self) -> None:
        for child in self.children.values():
            child.__exit__(None, None, None)


@contextlib.contextmanager
def running_graph(node_name: str, commands: dict[str, list[str]], watch: tuple[str, ...] = ()):
    """rclpy up, a test node, the graph started and watched (`watch`: see Graph), all
    stopped at the end. Yields (node, graph) once the controller has the measured state."""
    rclpy.init()
    node = rclpy.create_node(node_name)
    graph = Graph(node, start(commands), watch)
    try:
        graph.wait_up()
        yield node, graph
    finally:
        graph.stop()
        node.destroy_node()
        rclpy.shutdown()
