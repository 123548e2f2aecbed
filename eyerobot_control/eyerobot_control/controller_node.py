"""The controller node (`eyerobot-controller`): the control core behind ROS topics.

Each `actuators/measured_js` runs one control period of the core (eyerobot_control.control);
a period that moves the robot sends all six set-points in one `actuators/servo_jp`. Its
time is the measured_js stamps (sim time in lockstep; no /clock). It takes `delta` and
`sim/trocar_force`, asks for samples on `request_next_sample`, publishes `measured_cp`,
`setpoint_cp` and `controller/status`, and serves `enter_eye`, `trace`, `hold`,
`resume`, `stop` and `retract`. docs/architecture.md, "The handshake".
"""

import json
import math
import os
import time
from pathlib import Path

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from eyerobot_common import graph, parameters
from eyerobot_common.faults import Dropper, LinkDelay
from eyerobot_common.messages import (
    JointStateCdr,
    StampedCdr,
    actuators_in_order,
    finite,
    pose_values,
)
from eyerobot_common.nodes import run_node
from eyerobot_kinematics import (
    ACTUATOR_NAMES,
    InvalidInput,
    UnreachableTarget,
    actuators_to_joints,
    forward,
    load_scene,
)
from eyerobot_msgs.msg import ControllerStatus, SampleRequest, TaskDelta
from eyerobot_msgs.srv import EnterEye
from eyerobot_planner.entry import (
    entry_plan,
    retract_plan,
)

from .config import CONFIG_PARAMETERS, PARAMETERS
from .control import (
    REALTIME,
    Controller,
    ControllerConfig,
    Event,
    Fault,
    Refused,
    State,
)

STATUS_PERIOD_S = 0.1  # controller/status at least this often [s] (wall clock)
# The entry's options, taken by the next entry or retract.
ENTRY_PARAMETERS = ('trace_after_entry', 'entry_clearance_m', 'entry_depth_m',
                    'insertion_speed_mps')


def entry_options(values: dict, scene, options: dict | None = None) -> dict:
    """The entry plan's options (eyerobot_planner.entry.entry_plan's keywords) from the
    controller's parameters among `values`, on top of `options`: entry_depth_m 0 is the
    scene's shape depth. The node's, and an in-process experiment's."""
    options = dict(options or {})
    for name, key in (('entry_clearance_m', 'clearance_m'), ('entry_depth_m', 'depth_m'),
                      ('insertion_speed_mps', 'insertion_speed_mps')):
        if name in values:
            options[key] = values[name]
    if options.get('depth_m') == 0.0:
        options['depth_m'] = scene.shape_depth
    return options


class ControllerNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('controller', namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        config = ControllerConfig(**{p.name: values[p.name] for p in CONFIG_PARAMETERS})
        self.pose_every = values['pose_publish_every']
        self._pose_block = None  # the block of pose_every periods the poses were last sent in
        self.dropper = Dropper(values['drop_share'], values['drop_seed'])
        self.progress_file = values['progress_file']
        self._resume_at = self._read_progress()
        self.scene = load_scene(values['scene_file'] or None)
        self.entry_options = {}
        self._set_entry_options(values)
        self.core = Controller(config, self.scene)
        self.refused_messages = 0
        self._foreign: str | None = None  # another run on the domain, once heard
        self._last_state_wall = None
        self._last_header = None  # of the newest measured state: its stamp is the time base
        self._paused = False  # the last period sent no set-points
        self._last_servo = None  # the last servo_jp sent (its bytes)
        # The every-period messages as their bytes (eyerobot_common.messages: building and
        # converting message objects costs more than the DDS's work): measured_js and the
        # forces taken raw, servo_jp sent so; other bytes are decoded by rclpy.
        self._joint_states = JointStateCdr(ACTUATOR_NAMES)
        self._wrench = StampedCdr(6)
        self._pose = StampedCdr(7, graph.BASE_FRAME)  # measured_cp, setpoint_cp
        self._requested_wall = 0.0  # when the last sample request went out [s] (monotonic)
        self._last_published_state = None
        self.link = LinkDelay(values['link_delay_s'], self.context)
        self._servo_pub = self.link.delayed(self.create_publisher(
            JointState, graph.SERVO_JP.name, graph.qos(graph.SERVO_JP)))
        self._request_pub = self.create_publisher(SampleRequest, graph.REQUEST_NEXT_SAMPLE.name,
                                                  graph.qos(graph.REQUEST_NEXT_SAMPLE))
        self._status_pub = self.create_publisher(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                                 graph.qos(graph.CONTROLLER_STATUS))
        self._measured_cp_pub = self.create_publisher(PoseStamped, graph.MEASURED_CP.name,
                                                      graph.qos(graph.MEASURED_CP))
        self._setpoint_cp_pub = self.create_publisher(PoseStamped, graph.SETPOINT_CP.name,
                                                      graph.qos(graph.SETPOINT_CP))
        # In realtime only the newest state counts: a queue of older ones (a loaded machine
        # late with its callbacks) would run periods on a past the robot has left.
        self._realtime = config.timing == REALTIME
        self.create_subscription(JointState, graph.MEASURED_JS.name, self._on_measured,
                                 graph.qos(graph.MEASURED_JS, depth=1 if self._realtime
                                           else None), raw=True)
        self._missed_logged = 0
        self.create_subscription(WrenchStamped, graph.SIM_TROCAR_FORCE.name,
                                 self._on_trocar_force, graph.qos(graph.SIM_TROCAR_FORCE),
                                 raw=True)
        self.create_subscription(WrenchStamped, graph.SIM_TIP_FORCE.name,
                                 self._on_tip_force, graph.qos(graph.SIM_TIP_FORCE), raw=True)
        self.create_subscription(TaskDelta, graph.DELTA.name, self._on_delta,
                                 graph.qos(graph.DELTA))
        self.create_subscription(String, graph.DELTA_SOURCE.name, self._on_delta_source,
                                 graph.qos(graph.DELTA_SOURCE))
        self.create_service(EnterEye, graph.ENTER_EYE.name, self._on_enter_eye)
        self.create_service(Trigger, graph.TRACE.name, self._trigger(self._trace))
        self.create_service(Trigger, graph.HOLD.name, self._trigger(self.core.hold))
        self.create_service(Trigger, graph.RESUME.name, self._trigger(self.core.resume))
        self.create_service(Trigger, graph.STOP.name, self._trigger(self.core.stop))
        self.create_service(Trigger, graph.RETRACT.name, self._trigger(self._retract))
        # The watch on the measured state runs on the wall clock: in lockstep, sim time
        # stops when the simulator does.
        self.create_timer(STATUS_PERIOD_S, self._on_watch_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.add_on_set_parameters_callback(parameters.on_set_callback(
            [p for p in PARAMETERS if not p.read_only], self._retune))
        self.get_logger().info(f'controller up: law {config.law}')

    @property
    def config(self) -> ControllerConfig:
        """The law's parameters now (they may change at run time)."""
        return self.core.config

    def _set_entry_options(self, values: dict) -> None:
        if 'trace_after_entry' in values:
            self.trace_after_entry = values['trace_after_entry']
        self.entry_options = entry_options(values, self.scene, self.entry_options)

    def _retune(self, changes: dict) -> None:
        """New values at run time (a parameter set), checked together as at start-up
        (ValueError: none taken); the log and the status say when they take effect."""
        fields = {k: v for k, v in changes.items() if k not in ENTRY_PARAMETERS}
        said = self.core.reconfigure(fields) if fields else 'taken'
        entry = {k: v for k, v in changes.items() if k in ENTRY_PARAMETERS}
        if entry:
            self._set_entry_options(entry)
            said += ' (the entry options by the next entry or retract)'
        self.get_logger().info(f'new values {changes}: {said}')
        self._publish_status(None)  # says what waits for the next rest, if anything

    # The loop ---------------------------------------------------------------------------
    def _on_measured(self, message: JointState | bytes) -> None:
        if self._foreign is not None:
            return  # another run's state, maybe: no period runs on it
        read = self._joint_states.read(message) if isinstance(message, bytes) else None
        try:
            if read is not None:  # the simulator's: its names in their order
                sec, nanosec, frame_id, actuators = read
                if not finite(actuators):
                    raise ValueError('positions are not finite')
                header = StateHeader(sec, nanosec, frame_id)
            else:
                if isinstance(message, bytes):
                    message = _decoded(message, JointState)
                actuators = actuators_in_order(message)  # the simulator's order
                if actuators is None:
                    by_name = dict(zip(message.name, message.position, strict=True))
                    actuators = [float(by_name[name]) for name in ACTUATOR_NAMES]
                    if not finite(actuators):
                        raise ValueError('positions are not finite')
                stamp = message.header.stamp
                header = StateHeader(stamp.sec, stamp.nanosec, message.header.frame_id)
        except (KeyError, ValueError, TypeError) as error:
            self.refused_messages += 1
            self.get_logger().warning(f'measured_js refused: {error}', throttle_duration_sec=1.0)
            return
        self._last_state_wall = time.monotonic()
        if self._last_header is not None and header.seconds <= self._last_header.seconds:
            if self._realtime:
                return  # older than the newest state taken: the past
            # The same state again: the simulator's keep-alive (lockstep, nothing sent for a
            # while). No new period: if this state's set-points went out, they were lost
            # (a peer not matched yet); send them again (the simulator skips a repeat).
            if not self._paused and self._last_servo is not None:
                self._servo_pub.publish(self._last_servo)
            return
        self._last_header = header
        self.core.measure(actuators, header.seconds)
        if self._resume_at is not None:
            if self.core.inside_eye:
                self.core.resume_path(self._resume_at)
                self.get_logger().info(f'{self.core.text} (from {self.progress_file})')
            self._resume_at = None
        self._run_period(header)

    def on_foreign_run(self, text: str) -> None:
        """Another run on the domain (eyerobot_common.runs): its states and commands cannot
        be told from this run's. The robot stops (FAULT) and no period runs again."""
        self._foreign = text
        self.core.fault(Fault.FOREIGN_RUN, text)
        self._publish_status(None)

    def _on_trocar_force(self, message: WrenchStamped) -> None:
        self._take_force(message, graph.SIM_TROCAR_FORCE.name, 'force_n')

    def _on_tip_force(self, message: WrenchStamped) -> None:
        self._take_force(message, graph.SIM_TIP_FORCE.name, 'tip_force_n')

    def _take_force(self, message: WrenchStamped | bytes, topic: str, reading: str) -> None:
        """A force-sensing tool's reading (its force's magnitude) to the core, as its
        measure_force argument `reading`."""
        read = self._wrench.read(message, 3) if isinstance(message, bytes) else None
        if read is not None:
            x, y, z = read[2]
        else:
            try:
                f = (_decoded(message, WrenchStamped) if isinstance(message, bytes)
                     else message).wrench.force
            except ValueError as error:
                self.refused_messages += 1
                self.get_logger().warning(f'{topic} refused: {error}',
                                          throttle_duration_sec=1.0)
                return
            x, y, z = f.x, f.y, f.z
        try:
            self.core.measure_force(**{reading: math.sqrt(x * x + y * y + z * z)})
        except InvalidInput as error:
            self.refused_messages += 1
            self.get_logger().warning(f'{topic} refused: {error}', throttle_duration_sec=1.0)

    def _run_period(self, header: 'StateHeader') -> None:
        """One control period on the newest measured state (`header`: its stamp)."""
        out = self.core.step(header.seconds)
        if self.core.missed_periods > self._missed_logged:
            self._missed_logged = self.core.missed_periods
            self.get_logger().warning(f'the loop is late: {self.core.late_text}',
                                      throttle_duration_sec=1.0)
        self._paused = out.actuators is None
        if self._paused and not out.events and out.request is None and \
                self.core.state == self._last_published_state:
            return  # nothing to do: the period runs again when a delta or a command comes
        if out.actuators is not None:  # the measured state's header, the six set-points
            self._last_servo = self._joint_states.pack(header.sec, header.nanosec,
                                                       out.actuators.tolist(),
                                                       frame_id=header.frame_id)
            self._servo_pub.publish(self._last_servo)
        # The poses' cadence goes by the state's stamp, not by the periods this node ran:
        # those depend on when it first heard the simulator, a race of the start-up, and
        # two lockstep runs of one scene must publish the same messages (diff).
        period_index = math.floor(header.seconds / self.config.control_period_s + 0.5)
        block = period_index // self.pose_every
        # The first period of each block after the first whole one (a realtime loop may
        # not see every period; in lockstep this is every pose_every-th period's stamp).
        regular = block != self._pose_block and (self._pose_block is not None or
                                                 period_index % self.pose_every == 0)
        if regular:
            self._pose_block = block
        if regular or out.events or out.request is not None:
            self._publish_poses(header)  # before the request: see the delta node
        if out.request is not None:
            self._request(out.request, header.stamp)
        if out.events and self.progress_file:
            self._write_progress()
        for event in out.events:
            self._publish_status(event, header.stamp)
        if self.core.state != self._last_published_state:
            self._publish_status(None, header.stamp)

    def _wake(self) -> None:
        """Run the period again now if the last one sent nothing (nothing to do then): a
        delta or a command came. In lockstep sim time waited meanwhile, so the run is the
        same however long the delta took."""
        if self._paused and self._last_header is not None:
            self._run_period(self._last_header)

    def _request(self, index: int, stamp) -> None:
        request = SampleRequest(index=index)
        request.header.stamp = stamp
        self._requested_wall = time.monotonic()
        if self.dropper.keep():
            self._request_pub.publish(request)

    def _read_progress(self) -> int | None:
        """The next sample of an interrupted trace, from the progress file, or None."""
        if not self.progress_file:
            return None
        try:
            data = json.loads(Path(self.progress_file).read_text())
            if data.get('tracking') and int(data['next_sample']) > 0:
                return int(data['next_sample'])
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError) as error:
            self.get_logger().warning(f'progress file {self.progress_file} ignored: {error}')
        return None

    def _write_progress(self) -> None:
        """Atomically: a killed controller leaves the old file or the new one."""
        path = Path(self.progress_file)
        temporary = path.with_name(path.name + '.tmp')
        temporary.write_text(json.dumps({'next_sample': self.core.next_sample,
                                         'tracking': self.core.tracking_path}))
        os.replace(temporary, path)

    def _publish_poses(self, header: 'StateHeader') -> None:
        """measured_cp and setpoint_cp stamped as the measured state (pose_stamped's, as
        bytes)."""
        sec, nanosec = header.sec, header.nanosec
        self._measured_cp_pub.publish(self._pose.pack(sec, nanosec,
                                                      pose_values(forward(self.core.measured_q))))
        T_setpoint = forward(actuators_to_joints(self.core.setpoint_a))
        T_setpoint[:3, 3] = self.core.setpoint_tip
        self._setpoint_cp_pub.publish(self._pose.pack(sec, nanosec, pose_values(T_setpoint)))

    def _on_delta_source(self, message: String) -> None:
        self.core.set_manual_moves(message.data == graph.MANUAL_SOURCE)
        self._publish_status(None)

    def _on_delta(self, message: TaskDelta) -> None:
        delta = (message.delta.x, message.delta.y, message.delta.z)
        out = self.core.accept_delta(delta, int(message.index), int(message.source),
                                     bool(message.last))
        if out is not None:
            for event in out.events:
                self.get_logger().warning(event[3])
                self._publish_status(event)
        else:
            self._wake()

    def _on_watch_timer(self) -> None:
        if self._last_state_wall is not None:
            self.core.note_state_age(time.monotonic() - self._last_state_wall)
        # While the loop waits for a sample, sim time stands still (lockstep): ask again
        # after request_timeout_s of wall time.
        if self._paused and self.core.awaiting_sample and \
                time.monotonic() - self._requested_wall >= self.config.request_timeout_s:
            self._request(self.core.next_sample, self._last_header.stamp)
        self._publish_status(None)

    # Services ---------------------------------------------------------------------------
    def _trace(self) -> None:
        self.core.start_path()

    def _retract(self) -> None:
        if not self.core.inside_eye:
            raise Refused('the needle is not in the eye: nothing to retract')
        self.core.check_can_start()
        try:
            plan = retract_plan(self.core.setpoint_q, self.scene,
                                clearance_m=self.entry_options['clearance_m'],
                                insertion_speed_mps=self.entry_options['insertion_speed_mps'])
        except (UnreachableTarget, InvalidInput, ValueError) as error:
            raise Refused(f'no way out from here: {error}') from None
        self.core.start_entry(plan, state=State.RETRACTING)

    def _trigger(self, action):
        def serve(_request, response):
            if self._foreign is not None:
                response.success, response.message = False, self._foreign
                return response
            try:
                action()
                response.success, response.message = True, self.core.text
            except Refused as error:
                response.success, response.message = False, str(error)
            self._publish_status(None)
            self._wake()
            return response
        return serve

    def _on_enter_eye(self, request: EnterEye.Request, response: EnterEye.Response):
        try:
            points = [(p.x, p.y, p.z) for p in request.trocar_points]
            if len(points) not in (0, 2):
                raise Refused(f'trocar_points needs 0 or 2 points, got {len(points)}')
            if not finite([v for p in points for v in p]):
                raise Refused('trocar_points must be finite')
            if self.core.measured_q is None:
                raise Refused('no measured state yet')
            # From the set-point, where the entry's moves start (kept within the limits):
            # a noisy reading of a pose on a limit (home has L5 = 0) is not out of them.
            plan = entry_plan(self.core.setpoint_q, self.scene,
                              trocar_points=points or None, **self.entry_options)
            self.core.start_entry(plan, trace_after_entry=self.trace_after_entry)
        except (Refused, UnreachableTarget, InvalidInput, ValueError) as error:
            # The reason only, as the Trigger services answer: each client says 'refused'.
            response.accepted, response.message = False, str(error)
            self.get_logger().warning(f'enter_eye refused: {error}')
            return response
        phases = ', '.join(f'{w.phase} {w.duration_s:.2f} s' for w in self.core.entry)  # paced
        response.accepted, response.message = True, f'entering: {phases}'
        self._publish_status(None)
        self._wake()
        return response

    # Status -----------------------------------------------------------------------------
    def _publish_status(self, event, stamp=None) -> None:
        # One time base: the measured state's (sim time in lockstep), also for the statuses
        # of the watch timer and the services; zero ("no time yet") before any state.
        if stamp is None:
            stamp = self._last_header.stamp if self._last_header is not None else Time()
        self._status_pub.publish(status_message(self.core, event, stamp, self._realtime))
        self._last_published_state = self.core.state


class StateHeader:
    """The header of a measured state: its stamp (sec, nanosec; `seconds`; `stamp`, a
    builtin_interfaces Time made when first asked for) and frame."""

    __slots__ = ('sec', 'nanosec', 'frame_id', 'seconds', '_stamp')

    def __init__(self, sec: int, nanosec: int, frame_id: str = ''):
        self.sec, self.nanosec, self.frame_id = sec, nanosec, frame_id
        self.seconds = sec + nanosec * 1e-9  # eyerobot_common.messages.stamp_seconds
        self._stamp = None

    @property
    def stamp(self) -> Time:
        if self._stamp is None:
            self._stamp = Time(sec=self.sec, nanosec=self.nanosec)
        return self._stamp


def _decoded(data: bytes, message_type):
    """The message of `data` (CDR bytes) by rclpy; ValueError if they are none."""
    try:
        return deserialize_message(data, message_type)
    except Exception as error:  # rclpy raises what its C layer gives
        raise ValueError(f'not a {message_type.__name__}: {error}') from None


def status_message(core: Controller, event=None, stamp=None,
                   realtime: bool = False) -> ControllerStatus:
    """The controller/status of `core` now, stamped `stamp` (a builtin_interfaces Time;
    zero if None): `event` (event, source, index, text) is a delta's that just ended
    (None: the last one's, and the core's text); in `realtime` the text ends with the
    missed periods, which the fields carry anyway."""
    # ControllerStatus names the law `mode` still (so do the bags recorded with it).
    status = ControllerStatus(state=core.state, mode=core.config.law, text=core.text)
    status.header.stamp = stamp if stamp is not None else Time()
    status.header.frame_id = graph.BASE_FRAME
    status.index = core.command.index if core.command is not None else core.next_sample
    status.tracing_path = core.tracking_path
    status.tip_error = core.tip_error()
    status.rcm_error = core.rcm_error()
    kind, source, index = core.last_event if event is None else event[:3]
    status.event, status.event_source, status.event_index = kind, source, index
    if event is not None:
        status.text = event[3]
        if kind == Event.REACHED:
            status.index = index
    status.fault_code = core.fault_code
    status.missed_periods = core.missed_periods
    status.longest_gap = core.longest_gap_s
    progress = core.entry_progress()
    if progress is not None and event is None:
        status.text = f'{status.text}; now {progress}'
    if core.pending_text:
        status.text = f'{status.text}; {core.pending_text}'
    if realtime and core.late_text:
        status.text = f'{status.text} ({core.late_text})'
    return status


def main(args=None) -> None:
    run_node(ControllerNode, 'eyerobot-controller', args)
