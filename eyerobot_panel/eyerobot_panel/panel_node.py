"""The web panel (`eyerobot-panel`): the seed's GUI in a browser, served by the graph.

An aiohttp server (default http://127.0.0.1:8080/, this machine only) serves the page
(`web/`) and a WebSocket (`/ws`) that speaks `protocol`: about 25 times a second it sends
what changed, and it checks each of the page's commands and answers it with the graph's
answer. Only the run's pages may command (Origin, Host and token checked:
docs/security.md). The server runs in a thread of its own with its own asyncio loop; the
ROS callbacks only store what came, under a lock, so the graph never waits for a page,
and a slow or closed page only loses its own updates.
"""

import asyncio
import itertools
import os
import tempfile
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np
from aiohttp import WSMsgType, web
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path as PathMessage
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from eyerobot_common import access, graph, parameters, schema
from eyerobot_common.messages import stamp_seconds
from eyerobot_common.nodes import run_node
from eyerobot_common.parameters import named
from eyerobot_common.status import state_name
from eyerobot_kinematics import default_model, load_scene, rotation_from_quaternion
from eyerobot_msgs.msg import ControllerStatus, TaskDelta
from eyerobot_msgs.srv import EnterEye, StartPath

from . import protocol
from .protocol import UM, Command, ProtocolError, RateLimit, Series, Trace, Views

PANEL_NODE = 'panel'
# The nodes the panel needs to be useful; the page says which are missing.
NEEDED = ('sim', 'planner', 'delta', 'controller')
STATUS_QUEUE = 100
WEB_FILES = {'/': ('index.html', 'text/html'), '/panel.js': ('panel.js', 'text/javascript'),
             '/panel.css': ('panel.css', 'text/css')}
PARAMETERS = schema.beside(__file__, 'panel')  # panel.params.yaml


class PanelNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__(PANEL_NODE, namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        self.call_timeout_s = values['call_timeout_s']
        self.max_pages = values['max_pages']
        self.views = Views(load_scene(values['scene_file'] or None))
        self.needle_length = default_model().needle_length
        self._lock = threading.Lock()  # what the callbacks store, read by the server
        self._status: ControllerStatus | None = None
        self._status_wall: float | None = None
        self._sim: dict | None = None
        self._force_mn: float | None = None
        self._delta_source: str | None = None
        self._plan: list | None = None
        self._plan_version = 0
        self._tip_pose: PoseStamped | None = None  # the last one
        self._series, self._trace = Series(), Trace()
        self._missing: list[str] = list(NEEDED)
        self._pending_jogs: dict[int, tuple] = {}  # TaskDelta index -> (loop, future)
        self._indices = itertools.count((os.getpid() * 1000 + int(time.time())) % 2 ** 31)
        self._upload_dir = tempfile.TemporaryDirectory(prefix='eyerobot-panel-')
        self._uploads = itertools.count()
        qos = graph.qos
        self.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                 self._on_status, qos(graph.CONTROLLER_STATUS))
        self.create_subscription(PathMessage, graph.PLANNED_PATH.name, self._on_plan,
                                 qos(graph.PLANNED_PATH))
        self.create_subscription(PoseStamped, graph.SIM_TIP_POSE.name, self._on_tip,
                                 qos(graph.SIM_TIP_POSE))
        self.create_subscription(WrenchStamped, graph.SIM_TROCAR_FORCE.name, self._on_force,
                                 qos(graph.SIM_TROCAR_FORCE))
        self.create_subscription(DiagnosticStatus, graph.SIM_STATUS.name, self._on_sim,
                                 qos(graph.SIM_STATUS))
        self.create_subscription(String, graph.DELTA_SOURCE.name, self._on_delta_source,
                                 qos(graph.DELTA_SOURCE))
        self._jog_pub = self.create_publisher(TaskDelta, graph.MANUAL_DELTA.name,
                                              qos(graph.MANUAL_DELTA))
        self._triggers = {op: self.create_client(Trigger, spec.name) for op, spec in (
            ('trace', graph.TRACE), ('hold', graph.HOLD), ('resume', graph.RESUME),
            ('stop', graph.STOP), ('retract', graph.RETRACT))}
        self._enter = self.create_client(EnterEye, graph.ENTER_EYE.name)
        self._start_path = self.create_client(StartPath, graph.START_PATH.name)
        self._delta_parameters = self.create_client(
            GetParameters, f'{graph.node_name("delta")}/get_parameters')
        self._set_delta_parameters = self.create_client(
            SetParameters, f'{graph.node_name("delta")}/set_parameters')
        self.create_timer(1.0, self._watch_graph)
        self._watch_graph()
        token = access.run_token()
        access.check_binding(values['host'], token, 'the panel')
        allowed = access.parse_allowed_origins(values['allowed_origins'])
        self.server = PanelServer(self, values['host'], values['port'],
                                  values['update_rate_hz'], token, allowed)
        self.server.start()
        query = '' if token is None else f'?token={token}'
        self.get_logger().info(f'panel on http://{access.url_host(values["host"])}:'
                               f'{self.server.port}/{query}')
        if not access.is_loopback(values['host']):
            self.get_logger().warning(f'the panel listens on {values["host"] or "every address"}'
                                      ': other machines reach it, and plain http shows the '
                                      'token to the network between')

    # What the graph says (executor thread) ----------------------------------------------
    def _on_status(self, status: ControllerStatus) -> None:
        with self._lock:
            self._status, self._status_wall = status, time.monotonic()
            self._series.add(stamp_seconds(status.header.stamp),
                             tip_error_um=status.tip_error / UM,
                             rcm_error_um=status.rcm_error / UM, force_mn=self._force_mn)
            if status.event_source == TaskDelta.SOURCE_MANUAL and \
                    status.event != ControllerStatus.EVENT_NONE:
                waiting = self._pending_jogs.pop(status.event_index, None)
            else:
                waiting = None
        if waiting is not None:
            ok = status.event == ControllerStatus.EVENT_REACHED
            text = (f'reached; tip error {status.tip_error / UM:.3f} um' if ok
                    else status.text)
            _resolve(waiting, (ok, text))

    def _on_plan(self, message: PathMessage) -> None:
        points = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                           for p in message.poses]).reshape(-1, 3)
        plane = np.round(self.views.plane(points), 5).tolist()
        with self._lock:
            self._plan, self._plan_version = plane, self._plan_version + 1
            self._trace = Trace()

    def _on_tip(self, message: PoseStamped) -> None:
        """Every control period: the trace's point (the views of the needle are worked
        out from the last pose only when a state goes out, in snapshot())."""
        p = message.pose.position
        tip = np.array([p.x, p.y, p.z])
        inside = float(self.views.scene.distance_from_centre(tip)) < self.views.scene.eye_radius
        with self._lock:
            if inside:  # the path traced in the eye, not the way there
                self._trace.add(self.views.plane(tip))
            self._tip_pose = message

    def _needle_views(self, message: PoseStamped | None) -> tuple[dict | None, list | None]:
        """The needle seen from the side and the tip in plane coordinates, of a tip pose."""
        if message is None:
            return None, None
        p, o = message.pose.position, message.pose.orientation
        tip = np.array([p.x, p.y, p.z])
        axis = rotation_from_quaternion([o.x, o.y, o.z, o.w])[:, 2]  # the needle, to its tip
        side = self.views.side(np.stack([tip, tip - self.needle_length * axis]))
        return ({'tip': np.round(side[0], 5).tolist(), 'tail': np.round(side[1], 5).tolist()},
                np.round(self.views.plane3(tip), 7).tolist())

    def _on_delta_source(self, message: String) -> None:
        with self._lock:
            self._delta_source = message.data

    def _on_force(self, message: WrenchStamped) -> None:
        f = message.wrench.force
        with self._lock:
            self._force_mn = float(np.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)) * 1e3

    def _on_sim(self, message: DiagnosticStatus) -> None:
        values = {kv.key: kv.value for kv in message.values}
        level = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
                 DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}
        with self._lock:
            self._sim = {'level': level.get(message.level, str(message.level)),
                         'message': message.message, 'contacts': values.get('contacts', ''),
                         'stalled_steps': _int(values.get('stalled_steps')),
                         'slipped_steps': _int(values.get('slipped_steps'))}

    def _watch_graph(self) -> None:
        running = graph.running_nodes(self)
        missing = [name for name in NEEDED if graph.node_name(name) not in running]
        with self._lock:
            self._missing = missing

    def snapshot(self, seen_plan: int) -> tuple[dict, int]:
        """What changed for a page that has seen plan version `seen_plan`."""
        with self._lock:
            tip_pose = self._tip_pose
            status, age = self._status, (None if self._status_wall is None else
                                         time.monotonic() - self._status_wall)
            state = {
                'type': 'state',
                'graph': {'up': not self._missing, 'missing': list(self._missing),
                          'status_age_s': None if age is None else round(age, 3)},
                'controller': None if status is None else {
                    'state': state_name(status.state), 'index': int(status.index),
                    'text': status.text, 'tip_error_um': _finite(status.tip_error / UM),
                    'rcm_error_um': _finite(status.rcm_error / UM)},
                'sim': self._sim, 'force_mn': self._force_mn,
                'delta_source': self._delta_source,
            }
            version, plan = self._plan_version, self._plan
        state['side'], state['tip'] = self._needle_views(tip_pose)
        if version != seen_plan and plan is not None:
            state['plan'] = plan
        return state, version

    def take_new(self) -> tuple[dict, list]:
        """The rolling plots' and the trace's points since the last call (all pages)."""
        with self._lock:
            return self._series.take(), self._trace.take()

    def history(self) -> tuple[dict, list]:
        """The plots' last window and the trace so far, for a page's first state."""
        with self._lock:
            return self._series.history(), self._trace.history()

    # Commands (the server's thread) -------------------------------------------------------
    async def run(self, command: Command) -> tuple[bool, str]:
        """Carry out a checked command; (accepted or reached, the graph's text)."""
        if command.op in self._triggers:
            answer = await self._call(self._triggers[command.op], Trigger.Request(),
                                      command.op)
            return answer.success, answer.message
        if command.op == 'enter':
            answer = await self._call(self._enter, EnterEye.Request(), 'enter_eye')
            return answer.accepted, answer.message
        if command.op == 'shape':
            try:
                shape = command.name or self._upload(command)
            except OSError as error:
                return False, f'the shape file could not be stored: {error.strerror or error}'
            answer = await self._call(self._start_path, StartPath.Request(shape=shape),
                                      'start_path')
            return answer.accepted, answer.message
        if command.op == 'manual':
            return await self._manual(command.on)
        return await self._jog(command)

    async def _manual(self, on: bool) -> tuple[bool, str]:
        """The delta node's source: manual moves (on) or path samples (off)."""
        source = graph.MANUAL_SOURCE if on else graph.PLANNER_SOURCE
        answer = await self._call(self._set_delta_parameters, SetParameters.Request(
            parameters=[RosParameter(name='source', value=parameters.ros_value(source))]),
            'the delta node')
        result = answer.results[0]
        if not result.successful:
            return False, result.reason
        return True, ('manual moves on: the delta node passes manual moves, no path samples'
                      if on else 'manual moves off: the delta node passes path samples, no '
                      'manual moves')

    def _upload(self, command: Command) -> str:
        """The uploaded text as a file the planner reads, under the user's file name (a
        folder per upload: the planner names its shape after the file)."""
        name = Path(command.filename).name
        if name in ('', '.', '..'):  # no file's name ('..' named the folder above)
            name = 'shape.txt'
        folder = Path(self._upload_dir.name) / str(next(self._uploads))
        folder.mkdir()
        (folder / name).write_text(command.file_text, encoding='utf-8')
        return str(folder / name)

    async def _jog(self, command: Command) -> tuple[bool, str]:
        got = await self._call(self._delta_parameters, GetParameters.Request(names=['source']),
                               'the delta node')
        source = got.values[0].string_value if got.values else ''
        if source != graph.MANUAL_SOURCE:
            return False, (f'the delta node takes its deltas from the {source or "?"} (source '
                           f'{source or "?"}), not from manual moves: switch manual moves on')
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        index = next(self._indices) % 2 ** 32
        with self._lock:
            self._pending_jogs[index] = (loop, future)
        message = TaskDelta(index=index, source=TaskDelta.SOURCE_MANUAL)
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = graph.BASE_FRAME
        message.delta.x, message.delta.y, message.delta.z = (v * UM for v in command.delta_um)
        self._jog_pub.publish(message)
        try:
            return await asyncio.wait_for(future, self.call_timeout_s)
        except TimeoutError:
            return False, f'no answer from the controller within {self.call_timeout_s:g} s'
        finally:
            with self._lock:
                self._pending_jogs.pop(index, None)

    async def _call(self, client, request, what: str):
        if not client.service_is_ready():
            raise GraphAbsent(f'{what}: not there (is the graph running, on this '
                              'ROS_DOMAIN_ID?)')
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        ros_future = client.call_async(request)
        ros_future.add_done_callback(lambda done: _resolve((loop, future), done))
        try:
            done = await asyncio.wait_for(future, self.call_timeout_s)
        except TimeoutError:
            ros_future.cancel()
            raise GraphAbsent(f'{what}: no answer within {self.call_timeout_s:g} s') from None
        if done.exception() is not None:
            raise GraphAbsent(f'{what}: {done.exception()}')
        return done.result()

    def destroy_node(self):
        self.server.stop()
        self._upload_dir.cleanup()
        return super().destroy_node()


class GraphAbsent(Exception):
    """The graph did not answer a command, with the reason."""


def _resolve(waiting, value) -> None:
    loop, future = waiting

    def set_result() -> None:
        if not future.done():
            future.set_result(value)
    try:
        loop.call_soon_threadsafe(set_result)
    except RuntimeError:  # the loop has closed: nobody waits any more
        pass


def _finite(value: float) -> float | None:
    return round(value, 6) if np.isfinite(value) else None


def _int(text) -> int | None:
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


class PanelServer:
    """The aiohttp server, in a thread of its own."""

    def __init__(self, node: PanelNode, host: str, port: int, rate_hz: float,
                 token: str | None, allowed_origins=frozenset()):
        self.node, self.host, self.port, self.period_s = node, host, port, 1.0 / rate_hz
        self.token, self.allowed_origins = token, allowed_origins
        self.policy: access.OriginPolicy | None = None  # once the port is known
        self.pages: dict[web.WebSocketResponse, int] = {}  # page -> plan version it has
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, name='panel-server', daemon=True)

    def start(self) -> None:
        self._thread.start()
        self._ready.wait(30.0)
        if self._error is not None:
            raise ValueError(f'cannot serve on {self.host}:{self.port}: {self._error}')

    def stop(self) -> None:
        if self._loop.is_running():
            self._loop.call_soon_threadsafe(self._stopping.set)
            self._thread.join(10.0)

    def _serve(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._main())
        except BaseException as error:  # noqa: BLE001 (reported to start())
            self._error = error
            self._ready.set()
        finally:
            self._loop.close()

    async def _main(self) -> None:
        self._stopping = asyncio.Event()
        app = web.Application(client_max_size=protocol.MAX_MESSAGE_BYTES + 1024,
                              middlewares=[self._guard])
        for route in WEB_FILES:
            app.router.add_get(route, self._file)
        app.router.add_get('/ws', self._websocket)
        runner = web.AppRunner(app, access_log=None)
        await runner.setup()
        await web.TCPSite(runner, self.host, self.port).start()
        self.port = runner.addresses[0][1]
        self.policy = access.OriginPolicy(self.host, self.port, self.allowed_origins)
        self._ready.set()
        broadcaster = asyncio.create_task(self._broadcast())
        try:
            await self._stopping.wait()
        finally:
            broadcaster.cancel()
            for page in list(self.pages):
                await page.close()
            await runner.cleanup()

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        """Every request: refused with 403 (and a log line) unless it may in."""
        refusal = self.refusal(request)
        if refusal is not None:
            self.node.get_logger().warning(f'refused {request.method} {named(request.path)} '
                                           f'from {request.remote}: {refusal}')
            raise web.HTTPForbidden(text=f'refused: {refusal}\n')
        return await handler(request)

    def refusal(self, request: web.Request) -> str | None:
        """Why a request may not in, or None: its Host is not this panel's, its Origin
        is not the panel's own, or it can command (the WebSocket, anything but a GET)
        without the run's token."""
        host, origin = request.headers.get('Host'), request.headers.get('Origin')
        if not self.policy.host_allowed(host):
            return (f'Host {named(host)} is not this machine\'s (the panel on '
                    f'{self.host} answers to 127.0.0.1, localhost and ::1)')
        if origin is not None and not self.policy.allows(origin, host):
            return (f'origin {named(origin)} is not the panel\'s own '
                    f'({self.policy.describe()}): a page of another site')
        commands = request.path == '/ws' or request.method not in ('GET', 'HEAD')
        if not commands or self.token is None:
            return None
        given = request.query.get('token')
        scheme, _, value = request.headers.get('Authorization', '').partition(' ')
        if given is None and scheme.lower() == 'token':
            given = value.strip()
        if not given:
            return (f'no token (origin {named(origin) if origin else "none"}): open the '
                    'address eyerobot-launch printed, /?token=...')
        if not access.token_matches(given, self.token):
            return f'a wrong token (origin {named(origin) if origin else "none"})'
        return None

    async def _file(self, request: web.Request) -> web.Response:
        name, content_type = WEB_FILES[request.path]
        text = resources.files(__package__).joinpath('web', name).read_text(encoding='utf-8')
        return web.Response(text=text, content_type=content_type,
                            headers={'Cache-Control': 'no-store'})

    async def _websocket(self, request: web.Request) -> web.WebSocketResponse:
        page = web.WebSocketResponse(heartbeat=10.0, max_msg_size=protocol.MAX_MESSAGE_BYTES)
        if len(self.pages) >= self.node.max_pages:
            raise web.HTTPServiceUnavailable(text=f'more than {self.node.max_pages} pages')
        await page.prepare(request)
        limit, tasks = RateLimit(), set()
        try:
            await page.send_json({'type': 'hello', 'views': self.node.views.hello()})
            self.pages[page] = -1
            async for message in page:
                if message.type != WSMsgType.TEXT:
                    if message.type == WSMsgType.BINARY:
                        await page.send_json({'type': 'error', 'id': None,
                                              'text': 'commands are JSON text frames'})
                    continue
                task = asyncio.create_task(self._command(page, message.data, limit))
                tasks.add(task)
                task.add_done_callback(tasks.discard)
        finally:
            self.pages.pop(page, None)
            for task in tasks:
                task.cancel()
        return page

    async def _command(self, page, text: str, limit: RateLimit) -> None:
        try:
            if not limit.allow(time.monotonic()):
                raise ProtocolError(f'more than {protocol.MAX_COMMANDS_PER_S} commands a '
                                    'second: refused')
            command = protocol.parse_command(text)
        except ProtocolError as error:
            await _send(page, {'type': 'error', 'id': error.id, 'text': str(error)})
            return
        try:
            ok, text = await self.node.run(command)
        except GraphAbsent as error:
            ok, text = False, str(error)
        await _send(page, {'type': 'answer', 'id': command.id, 'op': command.op, 'ok': ok,
                           'text': text})

    async def _broadcast(self) -> None:
        """Every period, to every page at once: the state, with the new points of the plots
        and the trace (taken once for all). A page too slow for its send is closed."""
        while True:
            started = time.monotonic()
            series, trace = self.node.take_new()
            sends = []
            for page, seen_plan in list(self.pages.items()):
                state, self.pages[page] = self.node.snapshot(seen_plan)
                # A page's first state: what it missed (the new points are in it).
                state['series'], state['trace'] = self.node.history() if seen_plan < 0 \
                    else (series, trace)
                sends.append(_send(page, state, timeout_s=max(1.0, 4 * self.period_s)))
            await asyncio.gather(*sends)
            await asyncio.sleep(max(0.0, self.period_s - (time.monotonic() - started)))


async def _send(page, message: dict, timeout_s: float = 5.0) -> bool:
    """Send to one page; a page that is gone or too slow is closed (never waited for)."""
    try:
        await asyncio.wait_for(page.send_json(message), timeout_s)
        return True
    except (ConnectionError, RuntimeError, TimeoutError):
        if not page.closed:
            await page.close()
        return False


def main(args=None) -> None:
    run_node(PanelNode, 'eyerobot-panel', args)
