"""The simulator node (`eyerobot-sim`): the PyBullet eye robot behind ROS topics.

Takes all six actuator set-points in one `actuators/servo_jp` and publishes
`actuators/measured_js` (sensor model applied), the ground truth (`sim/tip_pose`,
`sim/trocar_force`, `sim/tip_force`, `sim/tip_deflection`), `sim/status`, `/clock` and
`/joint_states`; `fidelity` picks the physics (eyerobot_sim.simulator). In `lockstep`
each servo_jp advances one control period; in `realtime` a timer steps the periods the
wall clock has passed. docs/guides/simulator.md; the design: docs/architecture.md.
"""

import math
import time
from dataclasses import dataclass, replace

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Path as PathMessage
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eyerobot_common import graph, parameters, schema
from eyerobot_common.faults import LinkDelay
from eyerobot_common.messages import (
    JointStateCdr,
    StampedCdr,
    actuators_in_order,
    clock_cdr,
    finite,
    pose_values,
    seconds_stamp,
    stamp_nanoseconds,
    stamp_of,
    time_message,
)
from eyerobot_common.nodes import run_node
from eyerobot_common.schema import LOCKSTEP, REALTIME, TIMINGS
from eyerobot_kinematics import ACTUATOR_NAMES, JOINT_NAMES, actuators_to_joints, load_scene

from .faults import Fault, parse_faults
from .simulator import REALISTIC, EyeRobotSim, SensorModel

STATUS_PERIOD_S = 1.0  # sim/status [s] (wall)
# In lockstep, the state again when no command came for this long [s] (wall): shorter
# than the controller's state_timeout_s (0.5 s), so a lost servo_jp (a node just
# started, not yet matched) restarts the loop before the controller calls it stale.
IDLE_REPUBLISH_PERIOD_S = 0.2
PER_ACTUATOR = 'm for L1..L5, rad for R6'
# In realtime, at most this much simulated time in one tick [s]: a machine stalled for
# longer loses the rest (the world pauses, as lockstep's does) instead of a long burst
# of physics that would make it later still.
MAX_CATCH_UP_S = 0.02
COMMANDS_NODE = 'sim_commands'  # realtime: owns the servo_jp subscription, never spun

PARAMETERS = schema.beside(__file__, 'sim')  # sim.params.yaml
# A live parameter's name -> the SensorModel field it sets.
SENSOR_FIELDS = {'sensor_noise_std': 'noise_std', 'sensor_bias': 'bias',
                 'sensor_quantisation': 'quantisation'}


@dataclass(frozen=True)
class SimParameters:
    timing: str  # lockstep or realtime (loop-wide)
    physics_rate_hz: float
    control_period_s: float
    sensor: SensorModel
    scene_file: str
    gui: bool
    initial_actuators: tuple[float, ...] | None = None  # None: the home pose
    fidelity: str = REALISTIC
    faults: tuple[Fault, ...] = ()  # eyerobot_sim.faults

    def __post_init__(self):
        if self.timing not in TIMINGS:
            raise ValueError(f"timing must be '{LOCKSTEP}' or '{REALTIME}', got {self.timing!r}")
        if not (math.isfinite(self.physics_rate_hz) and self.physics_rate_hz > 0):
            raise ValueError('physics_rate_hz must be > 0')
        if not (math.isfinite(self.control_period_s) and self.control_period_s > 0):
            raise ValueError('control_period_s must be > 0')
        steps = self.control_period_s * self.physics_rate_hz
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(f'control_period_s ({self.control_period_s} s) must be a whole '
                             f'number (>= 1) of physics periods (1/{self.physics_rate_hz} s)')
        if self.initial_actuators is not None and len(self.initial_actuators) != 6:
            raise ValueError(f'initial_actuators needs 6 values (or [0.0] for the home pose), '
                             f'got {list(self.initial_actuators)}')

    @property
    def steps_per_period(self) -> int:
        return round(self.control_period_s * self.physics_rate_hz)


def sim_parameters(v: dict) -> SimParameters:
    """The simulator's settings from PARAMETERS' values by name (as the node declares
    them, or as a params file gives them: an in-process experiment builds its simulator
    from the same table)."""
    initial = list(v['initial_actuators'])
    return SimParameters(v['timing'], v['physics_rate_hz'], v['control_period_s'],
                         SensorModel(tuple(v['sensor_noise_std']), tuple(v['sensor_bias']),
                                     tuple(v['sensor_quantisation']), v['sensor_seed']),
                         v['scene_file'], v['gui'],
                         None if initial == [0.0] else tuple(initial), v['fidelity'],
                         parse_faults(v['faults']))


class SimNode(Node):
    """Wires the simulator core to topics; the core does the work."""

    def __init__(self, **node_kwargs):
        super().__init__('sim', namespace=graph.NAMESPACE, **node_kwargs)
        self.params = self._declare_parameters()
        self.link = LinkDelay(self.get_parameter('link_delay_s').value, self.context)
        scene = load_scene(self.params.scene_file or None)
        self.sim = EyeRobotSim(scene=scene, physics_rate_hz=self.params.physics_rate_hz,
                               sensor=self.params.sensor,
                               initial_actuators=self.params.initial_actuators,
                               fidelity=self.params.fidelity, faults=self.params.faults)
        # The window is a view of the physics, never its client (eyerobot_sim.gui).
        self.view = None
        if self.params.gui:
            from .gui import GuiView
            self.view = GuiView(scene, self.sim.model)
            self.create_subscription(PathMessage, graph.PLANNED_PATH.name, self._on_plan,
                                     graph.qos(graph.PLANNED_PATH))
        self._foreign: str | None = None  # another run on the domain, once heard
        self.rejected_commands = 0
        self.repeated_commands = 0
        self.clamped_commands = 0
        self.accepted_commands = 0
        self._last_clamped: tuple[str, ...] = ()
        self._measured_pub = self._publisher(JointState, graph.MEASURED_JS)
        self._tip_pub = self._publisher(PoseStamped, graph.SIM_TIP_POSE)
        self._status_pub = self._publisher(DiagnosticStatus, graph.SIM_STATUS)
        self._force_pub = self._deflection_pub = None
        if self.params.fidelity == REALISTIC:
            self._force_pub = self._publisher(WrenchStamped, graph.SIM_TROCAR_FORCE)
            self._tip_force_pub = self._publisher(WrenchStamped, graph.SIM_TIP_FORCE)
            self._deflection_pub = self._publisher(Vector3Stamped, graph.SIM_TIP_DEFLECTION)
        self._joint_states_pub = self._publisher(JointState, graph.JOINT_STATES)
        # Streams published once every so many control periods (of sim time, so the same
        # periods in every run; eyerobot_sim.sim_node._due) and the block each was last in.
        self._every = {name: self.get_parameter(f'{name}_every').value
                       for name in ('joint_states', 'ground_truth', 'clock')}
        self._blocks = dict.fromkeys(self._every, -1)
        self._clock_pub = self._publisher(Clock, graph.CLOCK) \
            if self.params.timing == LOCKSTEP else None
        # In realtime the set-points are taken at each tick, the newest last, from a
        # subscription of a second node that no executor spins: a late tick timer that is
        # always ready starved the subscription's callbacks, so the robot stood while the
        # controller's set-points queued (a stall, on a loaded machine).
        self._commands = None
        if self.params.timing == REALTIME:
            self._commands_node = Node(COMMANDS_NODE, namespace=graph.NAMESPACE,
                                       context=self.context)
            self._commands = self._commands_node.create_subscription(
                JointState, graph.SERVO_JP.name, lambda _message: None,
                graph.qos(graph.SERVO_JP))
        else:
            self.create_subscription(JointState, graph.SERVO_JP.name, self._on_servo_jp,
                                     graph.qos(graph.SERVO_JP), raw=True)
        self._commands_since_status = 0
        # The every-period messages as their bytes (eyerobot_common.messages: building and
        # converting message objects costs more than the DDS's work): servo_jp taken raw,
        # measured_js, /clock and the ground truth sent so; other bytes decoded by rclpy.
        self._joint_states = JointStateCdr(ACTUATOR_NAMES)
        self._pose = StampedCdr(7, graph.BASE_FRAME)
        self._wrench = StampedCdr(6, graph.BASE_FRAME)
        self._vector = StampedCdr(3, graph.BASE_FRAME)
        # measured_js as last sent: its bytes, stamp [s] and positions; None before the first.
        self._measured: bytes | None = None
        self._measured_stamp_s: float | None = None
        self._measured_positions: list[float] | None = None
        # Realtime: the wall clock [ns, monotonic] at which the world's time was 0 (moved on
        # by the time lost to a stall), the control periods stepped since, those lost.
        self._wall_origin_ns = time.monotonic_ns()
        self._realtime_periods = 0
        self.lost_periods = 0
        self.late_ticks = 0
        if self.params.timing == REALTIME:
            self.create_timer(self.params.control_period_s, self._on_realtime_tick)
        self.create_timer(STATUS_PERIOD_S, self._publish_status)
        if self.params.timing == LOCKSTEP:
            self.create_timer(IDLE_REPUBLISH_PERIOD_S, self._on_idle_timer)
        self._last_joint_states: JointState | None = None
        self.add_on_set_parameters_callback(parameters.on_set_callback(
            [p for p in PARAMETERS if p.name in SENSOR_FIELDS], self._retune_sensor))
        self.publish_state()
        self.get_logger().info(
            f'simulator up: fidelity {self.params.fidelity}, timing {self.params.timing}, '
            f'physics {self.params.physics_rate_hz} Hz, '
            f'control period {self.params.control_period_s} s, scene {scene.source}')

    def _publisher(self, message_type, topic: graph.TopicSpec):
        """A publisher of the graph's `topic`, sending through the link (link_delay_s)."""
        return self.link.delayed(self.create_publisher(message_type, topic.name,
                                                       graph.qos(topic)))

    def _declare_parameters(self) -> SimParameters:
        return sim_parameters(parameters.declare_parameters(self, PARAMETERS))

    def _retune_sensor(self, changes: dict) -> None:
        """The sensor model's new values (a parameter set), from the next physics step."""
        self.sim.sensor = replace(self.sim.sensor, **{SENSOR_FIELDS[name]: tuple(value)
                                                      for name, value in changes.items()})
        self.get_logger().info(f'new sensor values {changes}: from the next physics step')

    # Commands -------------------------------------------------------------------------
    def _on_servo_jp(self, message: JointState | bytes) -> None:
        read = self._joint_states.read(message) if isinstance(message, bytes) else None
        if read is not None and finite(read[3]) and self._foreign is None:
            targets, problem = read[3], None  # the controller's: the actuators in order
            stamp_ns = read[0] * 1_000_000_000 + read[1]
        else:
            if isinstance(message, bytes):
                try:
                    message = deserialize_message(message, JointState)
                except Exception as error:  # rclpy raises what its C layer gives
                    message, targets, problem = None, None, f'not a JointState: {error}'
            if message is not None:
                targets, problem = self._parse_command(message)
            stamp_ns = None if message is None else stamp_nanoseconds(message.header.stamp)
        if problem is None and self.params.timing == LOCKSTEP and \
                stamp_ns < self._stamp_nanoseconds():
            # A servo_jp stamped with the time of a state before the current one: it
            # answers a period already simulated (the controller sent it again when the
            # state repeated, and the first one did arrive). In lockstep every command
            # carries the stamp of the state it answers, also at time 0 (so an unstamped
            # one is a repeat after that).
            self.repeated_commands += 1  # its period is simulated: no second step for it
            return
        if problem is None:
            self._set_targets(targets)
        else:
            self.rejected_commands += 1
            self.get_logger().warning(
                f'servo_jp refused ({self.rejected_commands} so far): {problem}; '
                'the last valid target stands', throttle_duration_sec=1.0)
        if self.params.timing == LOCKSTEP:
            steps = self.params.steps_per_period
            if self.sim.readable_ahead >= steps:
                # The sensors' latency is at least the period: what they will read after
                # it is known now. The controller gets it first and works while the
                # physics runs; the ground truth follows (the same messages either way).
                self._publish_measured(*self._stamp(ahead=steps),
                                       self.sim.measured_positions(ahead=steps))
                self.sim.step(steps)
                self.publish_state(measured=False)
            else:
                self.sim.step(steps)
                self.publish_state()
            self._commands_since_status += 1

    def on_foreign_run(self, text: str) -> None:
        """Another run on the domain (eyerobot_common.runs): its set-points cannot be told
        from this run's; every one is refused from now on (the last target stands)."""
        self._foreign = text

    def _parse_command(self, message: JointState):
        """(targets, None) of a valid servo_jp, or (None, a description of the problem)."""
        if self._foreign is not None:
            return None, self._foreign
        if (targets := actuators_in_order(message)) is not None:  # the controller's
            return targets, None
        names = list(message.name)
        if sorted(names) != sorted(ACTUATOR_NAMES):
            return None, f'names must be the six actuators {list(ACTUATOR_NAMES)}, got {names}'
        if len(message.position) != len(names):
            return None, f'{len(names)} names but {len(message.position)} positions'
        by_name = dict(zip(names, message.position, strict=True))
        targets = [float(by_name[name]) for name in ACTUATOR_NAMES]
        if not all(math.isfinite(v) for v in targets):
            return None, f'positions must be finite, got {targets}'
        return targets, None

    def _set_targets(self, targets) -> None:
        result = self.sim.set_targets(targets)
        self.accepted_commands += 1
        if result.clamped:
            self.clamped_commands += 1
            if result.clamped != self._last_clamped:
                self.get_logger().warning(f'servo_jp beyond the travel of {result.clamped}: '
                                          'clamped to the limits')
        self._last_clamped = result.clamped

    def _on_realtime_tick(self) -> None:
        """Step the whole control periods the wall clock has passed since the last tick (a
        late tick steps more, an early one none and publishes nothing), and put the
        set-points that came meanwhile in one per period, the oldest first (one too many
        for the periods is dropped). Why: docs/architecture.md, "The handshake"."""
        commands = []
        with self._commands.handle:
            while (taken := self._commands.handle.take_message(JointState, False)) is not None:
                commands.append(taken[0])
        period_ns = round(self.params.control_period_s * 1e9)
        # Whole periods passed since the origin (taken before the timer started, so a tick
        # on time is at or after its period's start: rounding down steps one period).
        due = (time.monotonic_ns() - self._wall_origin_ns) // period_ns - self._realtime_periods
        most = max(1, round(MAX_CATCH_UP_S / self.params.control_period_s))
        if due > most:  # a stall: the time beyond MAX_CATCH_UP_S is lost
            self.lost_periods += due - most
            self._wall_origin_ns += (due - most) * period_ns
            due = most
        if due <= 0:
            for message in commands:  # none stepped: the newest stands for the next tick
                self._on_servo_jp(message)
            return
        if due > 1:
            self.late_ticks += 1
        skipped = max(0, len(commands) - due)
        for message in commands[:skipped]:  # superseded, but checked and counted
            self._on_servo_jp(message)
        for period in range(due):
            if skipped + period < len(commands):
                self._on_servo_jp(commands[skipped + period])
            self.sim.step(self.params.steps_per_period)
        self._realtime_periods += due
        self.publish_state()

    def _on_idle_timer(self) -> None:
        if self._commands_since_status == 0:
            self.publish_state(again=True)  # idle: let late joiners see the state
            # The last joint state again, not a new one: what a run records stays the
            # same however long the loop waited.
            if self._last_joint_states is not None:
                self._joint_states_pub.publish(self._last_joint_states)
        self._commands_since_status = 0

    # State ----------------------------------------------------------------------------
    def sim_stamp(self, ahead: int = 0):
        """The sim time of the state now (or `ahead` physics steps on) as a stamp."""
        return time_message((self.sim.steps + ahead) * self.sim.dt)

    def _stamp(self, ahead: int = 0) -> tuple[int, int]:
        """sim_stamp's (sec, nanosec)."""
        return seconds_stamp((self.sim.steps + ahead) * self.sim.dt)

    def _stamp_nanoseconds(self) -> int:
        """sim_stamp() in integer nanoseconds."""
        sec, nanosec = self._stamp()
        return sec * 1_000_000_000 + nanosec

    def publish_state(self, measured: bool = True, again: bool = False) -> None:
        """The state now: measured_js (unless it went out already); /clock, the ground
        truth and /joint_states each every so many control periods (`_due`). `again`: a
        keep-alive, which sends /clock and the ground truth whatever their periods.

        /clock and the ground truth go to their subscribers: a topic that has none at the
        time is neither computed nor sent (they are volatile: a subscriber that comes later
        gets none of the past ones either way)."""
        sec, nanosec = self._stamp() if self.params.timing == LOCKSTEP else \
            self.get_clock().now().seconds_nanoseconds()  # (to_msg()'s)
        if measured:
            self._publish_measured(sec, nanosec, self.sim.measured_positions())
        if self._clock_pub is not None and (self._due('clock') or again) and \
                _heard(self._clock_pub):
            self._clock_pub.publish(clock_cdr(sec, nanosec))
        if self._due('ground_truth') or again:
            if _heard(self._tip_pub):
                self._tip_pub.publish(self._pose.pack(sec, nanosec,
                                                      pose_values(self.sim.tip_pose())))
            if self._force_pub is not None:
                self._publish_needle(sec, nanosec)
        if self._due('joint_states'):
            self._publish_joint_states(stamp_of(sec, nanosec))
        if self.view is not None:
            self.view.show(actuators_to_joints(self.sim.actuator_positions(), self.sim.model))

    def _due(self, stream: str) -> bool:
        """Whether `stream`, published once every `<stream>_every` control periods, is due
        now: once in each block of that many periods of sim time (period 0's block
        first), so the same periods in every run, and once when a late realtime tick
        steps several periods at once."""
        block = self.sim.steps // self.params.steps_per_period // self._every[stream]
        if block == self._blocks[stream]:
            return False
        self._blocks[stream] = block
        return True

    def _on_plan(self, message: PathMessage) -> None:
        self.view.show_path([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                             for p in message.poses])

    def _publish_joint_states(self, stamp) -> None:
        """The joints as the robot has them (ground truth), with the URDF's names."""
        state = JointState()
        state.header.stamp, state.header.frame_id = stamp, graph.BASE_FRAME
        state.name = list(JOINT_NAMES)
        state.position = actuators_to_joints(self.sim.actuator_positions(),
                                             self.sim.model).tolist()
        self._last_joint_states = state
        self._joint_states_pub.publish(state)

    def _publish_measured(self, sec: int, nanosec: int, positions) -> None:
        """measured_js stamped (sec, nanosec): the sensors' reading; the velocities are the
        measured positions' change over the last control period."""
        now, then = sec + nanosec * 1e-9, self._measured_stamp_s  # stamp_seconds'
        if then == now:
            self._measured_pub.publish(self._measured)  # the same state again
            return
        values = positions.tolist()
        if then is None or then > now:
            velocity = [0.0] * len(values)
        else:
            dt = now - then
            velocity = [(p - q) / dt for p, q in
                        zip(values, self._measured_positions, strict=True)]
        self._measured_stamp_s, self._measured_positions = now, values
        self._measured = self._joint_states.pack(sec, nanosec, values, velocity)
        self._measured_pub.publish(self._measured)

    def _publish_needle(self, sec: int, nanosec: int) -> None:
        """The needle's force on the trocar (minus the trocar's on the needle) at the RCM,
        the retina's on the tip, and the tip's bending, in base."""
        force, deflection = self.sim.needle_vectors()
        if _heard(self._force_pub):
            self._force_pub.publish(self._wrench.pack(
                sec, nanosec, [-force[0], -force[1], -force[2], 0.0, 0.0, 0.0]))
        if _heard(self._tip_force_pub):
            self._tip_force_pub.publish(self._wrench.pack(
                sec, nanosec, self.sim.retina_force().tolist() + [0.0, 0.0, 0.0]))
        if _heard(self._deflection_pub):
            self._deflection_pub.publish(self._vector.pack(sec, nanosec, deflection))

    def _publish_status(self) -> None:
        contacts = self.sim.contacts()  # PyBullet's collision detection
        geometric = self.sim.geometric_contacts()  # its cross-check
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if contacts or self.rejected_commands
            else DiagnosticStatus.OK,
            name='eyerobot simulator', hardware_id='pybullet',
            message=', '.join(f'{c.body} contact {c.depth * 1e6:.1f} um' for c in contacts)
            or 'no contacts')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in (
            ('sim_time_s', f'{self.sim.time_s:.6f}'), ('steps', self.sim.steps),
            ('accepted_commands', self.accepted_commands),
            ('rejected_commands', self.rejected_commands),
            ('repeated_commands', self.repeated_commands),
            ('clamped_commands', self.clamped_commands),
            ('contacts', ' '.join(c.body for c in contacts)),
            ('contacts_geometric', ' '.join(c.body for c in geometric)),
            ('fidelity', self.sim.fidelity), ('stalled_steps', self.sim.stalled_steps),
            ('slipped_steps', self.sim.slipped_steps),
            ('trocar_force_n', f'{self.sim.needle.force_magnitude_n:.9f}'),
            ('faults_active', '; '.join(str(f) for f in self.sim.active_faults)),
            # realtime only (lockstep's status stays as it was): ticks that stepped more
            # than one control period, simulated time lost to stalls
            *((('late_ticks', self.late_ticks),
               ('lost_time_s', f'{self.lost_periods * self.params.control_period_s:.6f}'))
              if self.params.timing == REALTIME else ()))]
        self._status_pub.publish(status)

    def destroy_node(self) -> None:
        if self._commands is not None:
            self._commands_node.destroy_node()
        self.sim.close()
        if self.view is not None:
            self.view.close()
        super().destroy_node()


def _heard(publisher) -> bool:
    """Whether `publisher`'s topic has a subscriber now."""
    return publisher.get_subscription_count() > 0


def main(args=None) -> None:
    run_node(SimNode, 'eyerobot-sim', args)
