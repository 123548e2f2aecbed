"""A small client of Foxglove's WebSocket protocol (subprotocol foxglove.sdk.v1) for the
tests: what the Foxglove app sends and reads, on the `websockets` library; messages
decoded with the schema the server gave (rosbags' type system reads the ros2msg text)."""

import json
import struct
import time

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from websockets.sync.client import connect

DELIMITER = '=' * 80
MESSAGE_DATA, SERVICE_CALL_RESPONSE = 1, 3   # server -> client binary opcodes
CLIENT_MESSAGE_DATA, SERVICE_CALL_REQUEST = 1, 2  # client -> server


def schema_types(name: str, text: str) -> dict:
    """The rosbags types of a ros2msg schema: the root type, then each `MSG: pkg/Type`."""
    parts = text.split(f'\n{DELIMITER}\n')
    types = get_types_from_msg(parts[0], name)
    for part in parts[1:]:
        header, _, body = part.partition('\n')
        assert header.startswith('MSG: '), header
        dependency = header[len('MSG: '):]
        if dependency.count('/') == 1:
            dependency = dependency.replace('/', '/msg/')
        types.update(get_types_from_msg(body, dependency))
    return types


class FoxgloveClient:
    def __init__(self, url: str, timeout_s: float = 30.0):
        self.ws = connect(url, subprotocols=['foxglove.sdk.v1'], open_timeout=timeout_s,
                          max_size=None, legacy=True)
        self.channels, self.services, self.statuses = {}, {}, []
        self.messages: dict[int, list[bytes]] = {}   # subscription id -> payloads
        self.responses, self.failures, self.parameters = {}, {}, {}
        self.server_info = None
        self._next_id = 1

    @classmethod
    def connect_to(cls, port: int, timeout_s: float) -> 'FoxgloveClient':
        """A client of the bridge on 127.0.0.1:`port`, tried again until it listens (a
        bridge just started); OSError after `timeout_s`."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                return cls(f'ws://127.0.0.1:{port}')
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)

    def close(self) -> None:
        self.ws.close()

    def pump(self, timeout_s: float = 0.1) -> None:
        """Read what the server sent within `timeout_s`."""
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            if isinstance(frame, bytes):
                self._binary(frame)
            else:
                self._text(json.loads(frame))

    def _text(self, message: dict) -> None:
        op = message['op']
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            for channel in message['channels']:
                self.channels[channel['topic']] = channel
        elif op == 'advertiseServices':
            for service in message['services']:
                self.services[service['name']] = service
        elif op == 'serviceCallFailure':
            self.failures[message['callId']] = message['message']
        elif op == 'parameterValues':
            self.parameters[message.get('id')] = {p['name']: p.get('value')
                                                  for p in message['parameters']}
        elif op == 'status':
            self.statuses.append(message)

    def _binary(self, frame: bytes) -> None:
        if frame[0] == MESSAGE_DATA:
            subscription, _log_time = struct.unpack_from('<IQ', frame, 1)
            self.messages.setdefault(subscription, []).append(frame[13:])
        elif frame[0] == SERVICE_CALL_RESPONSE:
            _service, call, length = struct.unpack_from('<III', frame, 1)
            self.responses[call] = frame[13 + length:]

    def wait(self, predicate, timeout_s: float, what: str) -> None:
        end = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > end:
                raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')
            self.pump(0.05)

    def subscribe(self, topic: str) -> int:
        subscription, self._next_id = self._next_id, self._next_id + 1
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': subscription, 'channelId': self.channels[topic]['id']}]}))
        return subscription

    def decode(self, topic: str, payload: bytes):
        channel = self.channels[topic]
        return self._decode(channel['schemaName'], channel['schema'], payload)

    @staticmethod
    def _decode(name: str, schema: str, payload: bytes):
        name = name.replace('/srv/', '/msg/')  # rosbags names every type pkg/msg/Type
        store = get_typestore(Stores.EMPTY)
        store.register(schema_types(name, schema))
        return store.deserialize_cdr(payload, name)

    def call(self, service: str, payload: bytes, encoding: str = 'cdr',
             service_id: int | None = None) -> int:
        call, self._next_id = self._next_id, self._next_id + 1
        sid = self.services[service]['id'] if service_id is None else service_id
        data = encoding.encode()
        self.ws.send(struct.pack('<BIII', SERVICE_CALL_REQUEST, sid, call, len(data)) + data +
                     payload)
        return call

    def decode_response(self, service: str, payload: bytes):
        response = self.services[service]['response']
        return self._decode(response['schemaName'], response['schema'], payload)

    def get_parameters(self, names: list[str]) -> str:
        request, self._next_id = f'get{self._next_id}', self._next_id + 1
        self.ws.send(json.dumps({'op': 'getParameters', 'parameterNames': names,
                                 'id': request}))
        return request

    def set_parameters(self, values: dict) -> str:
        request, self._next_id = f'set{self._next_id}', self._next_id + 1
        self.ws.send(json.dumps({'op': 'setParameters', 'id': request, 'parameters': [
            {'name': k, 'value': v} for k, v in values.items()]}))
        return request

    def advertise(self, topic: str, schema_name: str, encoding: str = 'cdr') -> int:
        channel, self._next_id = self._next_id, self._next_id + 1
        self.ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': channel, 'topic': topic, 'encoding': encoding, 'schemaName': schema_name}]}))
        return channel

    def publish(self, channel: int, payload: bytes) -> None:
        self.ws.send(struct.pack('<BI', CLIENT_MESSAGE_DATA, channel) + payload)
