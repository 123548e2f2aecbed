"""The Foxglove bridge (`eyerobot-foxglove`): the graph over Foxglove's WebSocket protocol.

A foxglove-sdk WebSocket server (default ws://127.0.0.1:8765) with every topic of the
graph as its CDR bytes with the ros2msg schema bags carry (a latched topic's last message
again to a late subscriber), the table's services, the nodes' parameters as
`<node>.<parameter>`, and client publishing of manual deltas. Read-only unless
`allow_control`; then a client commands once it has set CONTROL_TOKEN to the run's token
(foxglove-sdk shows the server no Origin or URL: docs/security.md). Bad client input
changes nothing and is answered with an error.
"""

import threading
import time
from collections import deque

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import (
    Capability,
    MessageSchema,
    Parameter,
    ServerListener,
    Service,
    ServiceSchema,
    StatusLevel,
)
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message

from eyerobot_common import access, graph, parameters, schema
from eyerobot_common.definitions import (
    DefinitionError,
    message_definition,
    service_definitions,
)
from eyerobot_common.messages import message_class
from eyerobot_common.nodes import run_node, wait_for_service
from eyerobot_common.parameters import named

SUBSCRIPTION_DEPTH = 100
SCHEMA_ENCODING, MESSAGE_ENCODING = 'ros2msg', 'cdr'
BRIDGE_NODE = 'foxglove_bridge'
# The graph's nodes whose parameters the bridge serves (full names): all but itself.
PARAMETER_NODES = tuple(graph.node_name(name) for name in graph.NODES
                        if name != BRIDGE_NODE)
# What a client sets to the run's token to command (with allow_control); read, it is empty.
CONTROL_TOKEN = f'{graph.node_name(BRIDGE_NODE)}.control_token'
CONTROL_OPTION = 'eyerobot-launch --foxglove-control'
PARAMETERS = schema.beside(__file__, 'foxglove_bridge')  # foxglove_bridge.params.yaml


class Refused(Exception):
    """A client request the bridge does not carry out, with the reason."""


class BridgeNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__(BRIDGE_NODE, namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        self.call_timeout_s = values['call_timeout_s']
        self.max_calls_per_s = values['max_calls_per_s']
        self.allow_control = values['allow_control']
        self._token = access.run_token() if self.allow_control else None
        if self.allow_control:
            check_control_token(self._token)
        self._controllers: set[int] = set()  # ids of the clients that gave the token
        self._told: set[tuple[int, int]] = set()  # client channels refused already
        self._bridge_lock = threading.Lock()  # channels and last messages, between threads
        self._channels: dict[str, Channel] = {}
        self._forwarded = {}
        self._latched: dict[str, bytes] = {}  # topic -> last message, for latched topics
        self._calls: dict[int, deque] = {}    # client id -> times of its recent calls
        self._client_channels: dict[tuple[int, int], tuple] = {}  # -> (publisher, ...)
        # topic -> publisher, for client publishing: made now, not at a client's
        # advertisement, for a volatile writer drops what it writes before it has found the
        # subscribers (a client's first manual delta would be lost)
        self._client_publishers = {spec.name: self.create_publisher(
            message_class(spec.type), spec.name, graph.qos(spec))
            for spec in graph.CLIENT_PUBLISHABLE}
        self._parameter_clients = {}   # (node, service) -> client
        try:
            self.server = foxglove.start_server(
                name='eyerobot', host=values['host'], port=values['port'],
                capabilities=[Capability.Services, Capability.Parameters,
                              Capability.ClientPublish],
                supported_encodings=[MESSAGE_ENCODING], server_listener=_Listener(self),
                services=[self._service(spec) for spec in graph.SERVICES])
        except RuntimeError as error:  # foxglove-sdk's FoxgloveError (a port in use, ...)
            raise ValueError(f'cannot serve on {values["host"]}:{values["port"]}: '
                             f'{str(error).removeprefix("FoxgloveError: ")}') from None
        self.port = self.server.port
        self.create_timer(values['discovery_period_s'], self.discover)
        self.discover()
        url = f'ws://{access.url_host(values["host"])}:{self.port}'
        self.get_logger().info(
            f'Foxglove bridge on {url}, control on: a client commands once it has set '
            f'{CONTROL_TOKEN} to {self._token}' if self.allow_control else
            f'Foxglove bridge on {url}, read-only ({CONTROL_OPTION} to command)')

    # Topics ---------------------------------------------------------------------------
    def discover(self) -> None:
        for topic, type_name, publishers in graph.new_topics(self, self._forwarded):
            try:
                cls = message_class(type_name)
                schema = Schema(name=type_name, encoding=SCHEMA_ENCODING,
                                data=message_definition(type_name).encode())
            except (DefinitionError, ValueError) as error:
                self.get_logger().warning(f'cannot serve {topic}: {error}')
                continue
            qos = graph.matching_qos(publishers, SUBSCRIPTION_DEPTH)
            latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
            with self._bridge_lock:
                channel = Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING)
                self._channels[topic] = channel
            self._forwarded[topic] = self.create_subscription(
                cls, topic, self._forwarder(topic, channel, latched), qos, raw=True)

    def _forwarder(self, topic: str, channel: Channel, latched: bool):
        def forward(data: bytes) -> None:
            if latched:
                with self._bridge_lock:
                    self._latched[topic] = data
            channel.log(data, log_time=time.time_ns())
        return forward

    def on_subscribe(self, client, channel) -> None:
        """A late subscriber to a latched topic gets its last message (the others
        subscribed get it again: latched messages are states, not events)."""
        with self._bridge_lock:
            data = self._latched.get(channel.topic)
            target = self._channels.get(channel.topic)
        if data is not None and target is not None:
            target.log(data, log_time=time.time_ns())

    # Services -------------------------------------------------------------------------
    def _service(self, spec) -> Service:
        request, response = service_definitions(spec.type)

        def schema(text: str, part: str) -> MessageSchema:
            return MessageSchema(encoding=MESSAGE_ENCODING, schema=Schema(
                name=f'{spec.type}_{part}', encoding=SCHEMA_ENCODING, data=text.encode()))

        srv = message_class(spec.type)
        client = self.create_client(srv, spec.name)

        def handle(call) -> bytes:
            self._count_call(call.client_id)
            self._check_control(call.client_id, f'calling {spec.name}')
            if call.encoding != MESSAGE_ENCODING:
                raise Refused(f'{spec.name}: encoding {call.encoding!r}; expected '
                              f'{MESSAGE_ENCODING!r}')
            try:
                request_message = deserialize_message(bytes(call.payload), srv.Request)
            except Exception as error:  # rclpy raises several kinds on junk bytes
                raise Refused(f'{spec.name}: the request does not decode as '
                              f'{spec.type} request ({error})') from None
            answer = self._call(client, request_message, spec.name)
            return serialize_message(answer)

        return Service(name=spec.name, schema=ServiceSchema(
            spec.type, request=schema(request, 'Request'), response=schema(response,
                                                                           'Response')),
            handler=handle)

    # Control ----------------------------------------------------------------------------
    def _check_control(self, client_id: int, what: str) -> None:
        """Refused unless control is on and this client has given the run's token."""
        if not self.allow_control:
            raise Refused(_read_only(what))
        with self._bridge_lock:
            if client_id in self._controllers:
                return
        raise Refused(f"{what}: refused, this client has not given the run's token (set the "
                      f'parameter {CONTROL_TOKEN} to the token the bridge was started with)')

    def _give_token(self, client, value) -> None:
        """A client's control_token: the run's, and it may command; else refused."""
        if not self.allow_control:
            raise Refused(_read_only(CONTROL_TOKEN))
        self._count_call(client.id)  # guesses are calls: max_calls_per_s of them a second
        if not isinstance(value, str) or not access.token_matches(value, self._token):
            raise Refused(f"{CONTROL_TOKEN}: refused, not the run's token")
        with self._bridge_lock:
            self._controllers.add(client.id)
        self.get_logger().info(f'client {client.id} gave the token: it may command')
        self.server.publish_status(f'client {client.id} may command the graph',
                                   StatusLevel.Info)

    def _count_call(self, client_id: int) -> None:
        now = time.monotonic()
        with self._bridge_lock:
            calls = self._calls.setdefault(client_id, deque())
            while calls and now - calls[0] > 1.0:
                calls.popleft()
            if len(calls) >= self.max_calls_per_s:
                raise Refused(f'more than {self.max_calls_per_s} service calls in a second '
                              '(max_calls_per_s): refused')
            calls.append(now)

    def _call(self, client, request, name: str):
        """Call a ROS service from the server's thread; the node's executor answers."""
        if not wait_for_service(client, self.call_timeout_s):
            raise Refused(f'{name}: no server')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _future: done.set())
        if not done.wait(self.call_timeout_s):
            future.cancel()
            raise Refused(f'{name}: no answer within {self.call_timeout_s} s')
        if future.exception() is not None:
            raise Refused(f'{name}: {future.exception()}')
        return future.result()

    # Parameters -----------------------------------------------------------------------
    def _parameter_client(self, node_name: str, srv, suffix: str):
        key = (node_name, suffix)
        with self._bridge_lock:
            client = self._parameter_clients.get(key)
            if client is None:
                client = self._parameter_clients[key] = self.create_client(
                    srv, f'{node_name}/{suffix}')
        return client

    def on_get_parameters(self, client, param_names, request_id=None) -> list:
        wanted = set(param_names)
        found = [Parameter(CONTROL_TOKEN, value='')] if self.allow_control and (
            not wanted or CONTROL_TOKEN in wanted) else []
        wanted.discard(CONTROL_TOKEN)
        if param_names and not wanted:
            return found
        running = graph.running_nodes(self)
        for node_name in (n for n in PARAMETER_NODES if n in running):
            names = [n.split('.', 1)[1] for n in wanted if n.split('.', 1)[0] == node_name] \
                if wanted else None
            if names == []:
                continue
            try:
                if names is None:
                    listed = self._call(self._parameter_client(
                        node_name, ListParameters, 'list_parameters'),
                        ListParameters.Request(), f'{node_name} list_parameters')
                    names = list(listed.result.names)
                got = self._call(self._parameter_client(node_name, GetParameters,
                                                        'get_parameters'),
                                 GetParameters.Request(names=names),
                                 f'{node_name} get_parameters')
            except Refused:
                continue  # that node is not running
            for name, value in zip(names, got.values, strict=True):
                native = parameters.native_value(value)
                if native is not None:
                    found.append(Parameter(f'{node_name}.{name}', value=native))
        return found

    def on_set_parameters(self, client, changes, request_id=None) -> list:
        for parameter in changes:
            try:
                if parameter.name == CONTROL_TOKEN:
                    self._give_token(client, parameter.get_value())
                    continue
                self._check_control(client.id, f'setting {named(parameter.name)}')
            except Refused as error:
                self._refuse(str(error))
                continue
            node_name, _, name = parameter.name.partition('.')
            if node_name not in PARAMETER_NODES or not name:
                self._refuse(f'parameter {named(parameter.name)}: not a parameter of the graph '
                             '(<node>.<parameter>)')
                continue
            value = parameters.ros_value(parameter.get_value())
            if value is None:
                self._refuse(f'parameter {named(parameter.name)}: value '
                             f'{parameters.shown(parameter.get_value())} '
                             'is not a ROS parameter value')
                continue
            try:
                result = self._call(
                    self._parameter_client(node_name, SetParameters, 'set_parameters'),
                    SetParameters.Request(parameters=[RosParameter(name=name, value=value)]),
                    f'{node_name} set_parameters').results[0]
            except Refused as error:
                self._refuse(str(error))
                continue
            if not result.successful:
                self._refuse(f'parameter {named(parameter.name)} refused: {result.reason}')
        return self.on_get_parameters(client, [p.name for p in changes])

    # Client publishing ----------------------------------------------------------------
    def on_client_advertise(self, client, channel) -> None:
        spec = next((s for s in graph.CLIENT_PUBLISHABLE if s.name == channel.topic), None)
        if spec is None:
            self._refuse(f'publishing on {named(channel.topic)}: clients may publish only on '
                         f'{[s.name for s in graph.CLIENT_PUBLISHABLE]}')
            return
        if channel.encoding != MESSAGE_ENCODING or channel.schema_name not in (
                spec.type, spec.type.replace('/msg/', '/')):
            self._refuse(f'publishing on {named(channel.topic)}: {named(channel.encoding)} '
                         f'{named(channel.schema_name)}; expected {MESSAGE_ENCODING} {spec.type}')
            return
        publisher = self._client_publishers[spec.name]
        with self._bridge_lock:
            self._client_channels[(client.id, channel.id)] = (
                publisher, message_class(spec.type), spec.name)

    def on_client_unadvertise(self, client, client_channel_id) -> None:
        with self._bridge_lock:
            self._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id, data) -> None:
        with self._bridge_lock:
            entry = self._client_channels.get((client.id, client_channel_id))
        if entry is None:
            return  # a refused channel: refused when advertised
        publisher, cls, topic = entry
        try:
            self._check_control(client.id, f'publishing on {topic}')
        except Refused as error:
            key = (client.id, client_channel_id)
            with self._bridge_lock:
                told = key in self._told
                self._told.add(key)
            if not told:  # once a channel: a stream of messages is one refusal
                self._refuse(str(error))
            return
        try:
            deserialize_message(bytes(data), cls)  # junk is refused, not passed on
        except Exception as error:
            self._refuse(f'{topic}: the message does not decode as {cls.__name__} ({error})')
            return
        publisher.publish(bytes(data))

    def _refuse(self, text: str) -> None:
        self.get_logger().warning(text)
        self.server.publish_status(text, StatusLevel.Error)

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def check_control_token(token: str | None, server: str = 'allow_control') -> None:
    """AccessError unless there is a token: the bridge cannot see a page's origin, so with
    control on and no token any web page could command the robot."""
    if token is None:
        raise access.AccessError(
            f'{server} needs a token ({access.TOKEN_ENV} is set to nothing): the bridge '
            "cannot see a page's origin, so without one any web page could command the "
            'robot; unset it for a new one')


def _read_only(what: str) -> str:
    return (f'{what}: refused, the bridge is read-only (allow_control false; '
            f'{CONTROL_OPTION} lets clients command)')


class _Listener(ServerListener):
    """The server's callbacks (from its own threads), handed to the bridge; the others
    keep ServerListener's defaults (do nothing)."""

    def __init__(self, bridge: BridgeNode):
        self.bridge = bridge

    def on_subscribe(self, client, channel) -> None:
        self.bridge.on_subscribe(client, channel)

    def on_get_parameters(self, client, param_names, request_id=None) -> list:
        return self.bridge.on_get_parameters(client, param_names, request_id)

    def on_set_parameters(self, client, parameters, request_id=None) -> list:
        return self.bridge.on_set_parameters(client, parameters, request_id)

    def on_client_advertise(self, client, channel) -> None:
        self.bridge.on_client_advertise(client, channel)

    def on_client_unadvertise(self, client, client_channel_id) -> None:
        self.bridge.on_client_unadvertise(client, client_channel_id)

    def on_message_data(self, client, client_channel_id, data) -> None:
        self.bridge.on_message_data(client, client_channel_id, data)


def main(args=None) -> None:
    run_node(BridgeNode, 'eyerobot-foxglove', args)
