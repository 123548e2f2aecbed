"""The simulator node in its own process, driven over topics in lockstep."""

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, ChildProcess, spin_until
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from eyerobot_common.graph import CLOCK, MEASURED_JS, SERVO_JP, SIM_STATUS, SIM_TIP_POSE, qos
from eyerobot_common.messages import stamp_nanoseconds, stamp_seconds
from eyerobot_kinematics import ACTUATOR_NAMES, actuators_to_joints, forward, joints_to_actuators

pytestmark = pytest.mark.ros

STEPS = 1000
CONTROL_PERIOD_S = 0.001
REPLY_TIMEOUT_S = 5.0
MM = 1e-3


def _sim_command() -> str:
    script = shutil.which('eyerobot-sim', path=str(Path(sys.executable).parent))
    assert script, 'eyerobot-sim is not installed in this venv (make setup)'
    return script


class LockstepClient:
    def __init__(self, node):
        self.node = node
        self.measured, self.clock, self.tip, self.status = [], [], [], []
        self.publisher = node.create_publisher(JointState, SERVO_JP.name, qos(SERVO_JP))
        node.create_subscription(JointState, MEASURED_JS.name, self.measured.append,
                                 qos(MEASURED_JS))
        node.create_subscription(Clock, CLOCK.name, self.clock.append, qos(CLOCK))
        node.create_subscription(PoseStamped, SIM_TIP_POSE.name, self.tip.append,
                                 qos(SIM_TIP_POSE))
        node.create_subscription(DiagnosticStatus, SIM_STATUS.name, self.status.append,
                                 qos(SIM_STATUS))

    def command(self, names, positions, stamp=None):
        """A servo_jp answering the newest state (stamped with its stamp, as the lockstep
        protocol asks), or stamped `stamp`; returns the state that answers it: the first
        one stamped after the command (a keep-alive repeats the state before it, with
        its stamp, when the loop stalls for 0.2 s on a loaded machine)."""
        count = len(self.measured)
        message = JointState(name=list(names), position=list(positions))
        message.header.stamp = stamp if stamp is not None else self.measured[-1].header.stamp
        sent = stamp_nanoseconds(message.header.stamp)

        def answered() -> bool:
            return any(stamp_nanoseconds(m.header.stamp) > sent for m in self.measured[count:])

        self.publisher.publish(message)
        spin_until(self.node, answered, REPLY_TIMEOUT_S, 'measured_js after a servo_jp')
        return next(m for m in self.measured[count:] if stamp_nanoseconds(m.header.stamp) > sent)


def _status_value(status: DiagnosticStatus, key: str) -> str:
    return {kv.key: kv.value for kv in status.values}[key]


def test_lockstep_over_topics_for_1000_steps_and_bad_commands():
    rclpy.init()
    node = rclpy.create_node('sim_node_test')
    args = [_sim_command(), '--ros-args', '-p', 'timing:=lockstep', '-p', 'fidelity:=ideal',
            '-p', f'control_period_s:={CONTROL_PERIOD_S}', '-p', 'physics_rate_hz:=1000.0']
    try:
        with ChildProcess(args) as sim:
            client = LockstepClient(node)
            spin_until(node, lambda: client.publisher.get_subscription_count() > 0
                       and bool(client.measured) or sim.proc.poll() is not None,
                       STARTUP_TIMEOUT_S, 'the simulator to come up')
            assert sim.proc.poll() is None, sim.output()
            # The state is there before any command (published at start and while idle).
            np.testing.assert_allclose(client.measured[-1].position, np.zeros(6), atol=1e-15)

            # L5 ramps to 1 mm over the run: 1 um per step, below the 5 um/step speed limit.
            target = joints_to_actuators([0.5 * MM, 0.01, -0.5 * MM, 0.02, 0.0, 0.0])
            clock_before = len(client.clock)
            for step in range(1, STEPS + 1):
                target[4] = step * 1e-6
                reply = client.command(ACTUATOR_NAMES, target)
            stamp = reply.header.stamp
            spin_until(node, lambda: client.tip and client.tip[-1].header.stamp == stamp and
                       len(client.clock) >= clock_before + STEPS, REPLY_TIMEOUT_S,
                       'the tip pose and /clock of the last step')
            final = np.array(reply.position)
            assert final[4] == pytest.approx(1 * MM, abs=1e-12)
            assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(STEPS * CONTROL_PERIOD_S,
                                                                       abs=1e-9)
            last_clock = client.clock[-1].clock
            assert (last_clock.sec, last_clock.nanosec) == (stamp.sec, stamp.nanosec)
            p = client.tip[-1].pose.position
            np.testing.assert_allclose([p.x, p.y, p.z],
                                       forward(actuators_to_joints(final))[:3, 3], atol=1e-9)

            # Bad commands: refused and counted; the last valid target stands.
            bad = [(['L1', 'L2'], [0.0, 0.0]),
                   (ACTUATOR_NAMES, [0.0] * 5),
                   (ACTUATOR_NAMES, [np.nan] + [0.0] * 5),
                   (['X1', 'L2', 'L3', 'L4', 'L5', 'R6'], [0.0] * 6)]
            for names, positions in bad:
                reply = client.command(names, positions)
                np.testing.assert_allclose(reply.position, final, atol=1e-12)
            # A command stamped with the current state's time steps once; sent again (now
            # stamped before the current state: its period is simulated) it is skipped.
            now = reply.header.stamp
            answer = client.command(ACTUATOR_NAMES, final, stamp=now)
            assert stamp_seconds(answer.header.stamp) == pytest.approx(
                stamp_seconds(now) + CONTROL_PERIOD_S, abs=1e-9)
            count = len(client.measured)
            client.publisher.publish(JointState(header=Header(stamp=now),
                                                name=list(ACTUATOR_NAMES), position=list(final)))
            # sim/status comes once a second: wait for one that counts the repeat (an
            # earlier one can go out before the repeat arrived).
            spin_until(node, lambda: bool(client.status) and _status_value(
                client.status[-1], 'repeated_commands') == '1', STARTUP_TIMEOUT_S,
                'sim/status counting the repeated command')
            assert _status_value(client.status[-1], 'rejected_commands') == str(len(bad))
            # No state answered the repeat (at most keep-alives of the same state came).
            assert all(m.header.stamp == answer.header.stamp for m in client.measured[count:])
            assert sim.proc.poll() is None, sim.output()
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_bad_parameters_are_refused_at_start_with_a_message():
    with ChildProcess([_sim_command(), '--ros-args', '-p', 'timing:=fast']) as sim:
        assert sim.proc.wait(EXIT_TIMEOUT_S) == 2
        assert "parameter timing:='fast' refused: not one of the choices; expected a string: " \
            "'lockstep', 'realtime'" in sim.output()


@pytest.mark.parametrize('args, words', [
    (['-p', 'faults:=melt L1 at 0'], "fault 'melt L1 at 0': unknown kind 'melt'"),
    (['-p', 'fidelity:=ideal', '-p', 'faults:=stall L1 at 0'],
     "faults are injected in fidelity 'realistic' only"),
])
def test_a_bad_fault_is_refused_at_start_with_a_message(args, words):
    with ChildProcess([_sim_command(), '--ros-args', *args]) as sim:
        assert sim.proc.wait(EXIT_TIMEOUT_S) == 2
        assert words in sim.output()


def test_an_injected_fault_shows_in_the_readings_and_the_status():
    """A sensor that jumps by 0.2 mm from the start: measured_js reads it (the true tip
    stays), sim/status names it."""
    rclpy.init()
    node = rclpy.create_node('sim_node_fault_test')
    args = [_sim_command(), '--ros-args', '-p', 'fidelity:=realistic',
            '-p', 'faults:=sensor_jump L4 at 0 by 2e-4']
    try:
        with ChildProcess(args) as sim:
            client = LockstepClient(node)
            spin_until(node, lambda: client.measured and client.status
                       or sim.proc.poll() is not None, STARTUP_TIMEOUT_S, 'state and status')
            assert sim.proc.poll() is None, sim.output()
            assert abs(client.measured[-1].position[3] - 0.2 * MM) < 1e-7  # 3 nm of noise
            client.command(ACTUATOR_NAMES, [0.0] * 6)  # a step: the fault takes effect
            spin_until(node, lambda: _status_value(client.status[-1], 'faults_active') ==
                       'sensor_jump L4 at 0 by 0.0002', REPLY_TIMEOUT_S, 'the fault in status')
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_realtime_mode_steps_on_the_wall_clock():
    rclpy.init()
    node = rclpy.create_node('sim_node_realtime_test')
    args = [_sim_command(), '--ros-args', '-p', 'timing:=realtime', '-p', 'control_period_s:=0.01',
            '-p', 'fidelity:=ideal']
    try:
        with ChildProcess(args) as sim:
            client = LockstepClient(node)
            spin_until(node, lambda: len(client.measured) >= 5 or sim.proc.poll() is not None,
                       STARTUP_TIMEOUT_S, 'measured_js without any command')
            assert sim.proc.poll() is None, sim.output()
            assert client.clock == []  # realtime: the nodes use the wall clock
            target = [0.0, 0.0, 0.0, 0.0, 0.1 * MM, 0.0]
            client.publisher.publish(JointState(name=list(ACTUATOR_NAMES), position=target))
            spin_until(node, lambda: abs(client.measured[-1].position[4] - 0.1 * MM) < 1e-12,
                       REPLY_TIMEOUT_S, 'L5 to reach 0.1 mm')
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_realistic_fidelity_publishes_the_trocar_force_and_the_tip_deflection():
    """The needle 50 um off the RCM at the shape centre: the force the core computes
    (eyerobot_sim/test/test_fidelity.py works it out by hand) reaches the topics."""
    from geometry_msgs.msg import Vector3Stamped, WrenchStamped

    from eyerobot_common.graph import SIM_TIP_DEFLECTION, SIM_TROCAR_FORCE
    from eyerobot_kinematics import default_model, default_scene, inverse, rcm_inverse
    from eyerobot_sim.needle import needle_load
    from eyerobot_sim.physics_model import default_physics

    scene, physics = default_scene(), default_physics()
    T = forward(rcm_inverse(scene.shape_centre, scene.rcm_point))
    across = np.cross(T[:3, 2], [0.0, 0.0, 1.0])
    T[:3, 3] += 50e-6 * across / np.linalg.norm(across)
    a = joints_to_actuators(inverse(T))
    expected = needle_load(T, default_model().needle_length, scene.rcm_point, physics.needle,
                           physics.trocar_stiffness_npm)
    rclpy.init()
    node = rclpy.create_node('sim_node_realistic_test')
    forces, deflections = [], []
    node.create_subscription(WrenchStamped, SIM_TROCAR_FORCE.name, forces.append,
                             qos(SIM_TROCAR_FORCE))
    node.create_subscription(Vector3Stamped, SIM_TIP_DEFLECTION.name, deflections.append,
                             qos(SIM_TIP_DEFLECTION))
    where = ','.join(repr(float(v)) for v in a)
    args = [_sim_command(), '--ros-args', '-p', 'fidelity:=realistic',
            '-p', f'initial_actuators:=[{where}]']
    try:
        with ChildProcess(args) as sim:
            client = LockstepClient(node)
            spin_until(node, lambda: forces and deflections and client.status
                       or sim.proc.poll() is not None, STARTUP_TIMEOUT_S, 'the needle topics')
            assert sim.proc.poll() is None, sim.output()
            f = forces[-1].wrench.force
            # the needle pushes the trocar away from the RCM: minus the force on the needle
            np.testing.assert_allclose([f.x, f.y, f.z], -expected.force_n, rtol=1e-3,
                                       atol=1e-6)
            assert forces[-1].header.frame_id == 'base'
            d = deflections[-1].vector
            np.testing.assert_allclose([d.x, d.y, d.z], expected.tip_deflection_m, rtol=1e-3,
                                       atol=1e-8)
            assert _status_value(client.status[-1], 'fidelity') == 'realistic'
    finally:
        node.destroy_node()
        rclpy.shutdown()
