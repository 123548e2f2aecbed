"""Every eyerobot_msgs message and service crosses a process boundary intact.

This process publishes one sample of each message type, with every field set
to a distinct value, and calls each service; a peer process
(peers/interface_echo.py) echoes the messages back and answers each service
call with the repr of the request it received.
"""

import time

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_testing import (
    PEERS_DIR,
    STARTUP_TIMEOUT_S,
    ChildProcess,
    message_classes,
    sample_message,
    service_classes,
    spin_until,
)

import eyerobot_msgs.msg
import eyerobot_msgs.srv

pytestmark = pytest.mark.ros

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
REPLY_TIMEOUT_S = 10.0
RESEND_PERIOD_S = 0.5  # a message lost before the peer matched is sent again

# The types this test covers must be every type the package has: a type added
# to eyerobot_msgs without being listed here fails the test.
MESSAGE_TYPES = {'PathSample', 'SampleRequest', 'TaskDelta', 'ControllerStatus'}
SERVICE_TYPES = {'StartPath', 'EnterEye'}


def test_every_interface_type_is_covered():
    assert set(message_classes(eyerobot_msgs.msg)) == MESSAGE_TYPES
    assert set(service_classes(eyerobot_msgs.srv)) == SERVICE_TYPES


@pytest.mark.parametrize('cls', [
    *message_classes(eyerobot_msgs.msg).values(),
    *(s.Request for s in service_classes(eyerobot_msgs.srv).values()),
], ids=lambda cls: cls.__name__)
def test_samples_set_every_field(cls):
    # A field left at its default would pass the round trip even if it were lost.
    sample, default = sample_message(cls, seed=3), cls()
    for field in cls.get_fields_and_field_types():
        assert getattr(sample, field) != getattr(default, field), field


@pytest.fixture(scope='module')
def node():
    rclpy.init()
    node = rclpy.create_node('interface_roundtrip_test')
    yield node
    node.destroy_node()
    rclpy.shutdown()


@pytest.fixture(scope='module')
def peer():
    with ChildProcess([str(PEERS_DIR / 'interface_echo.py')]) as child:
        yield child


def _assert_peer_alive(peer):
    assert peer.proc.poll() is None, f'peer exited early:\n{peer.output()}'


@pytest.mark.parametrize('type_name', sorted(MESSAGE_TYPES))
def test_message_round_trip(node, peer, type_name):
    cls = getattr(eyerobot_msgs.msg, type_name)
    sent = sample_message(cls, seed=len(type_name))
    received = []
    publisher = node.create_publisher(cls, f'/roundtrip/{type_name}', RELIABLE)
    subscription = node.create_subscription(
        cls, f'/roundtrip/{type_name}/echo', received.append, RELIABLE)
    try:
        spin_until(node, lambda: (publisher.get_subscription_count() > 0
                                  and subscription.get_publisher_count() > 0),
                   STARTUP_TIMEOUT_S, f'the peer to match /roundtrip/{type_name}')
        # Matched on our side is not yet matched on the peer's (discovery is not symmetric
        # in time): send again until the echo comes; every echo must be what was sent.
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        while not received:
            _assert_peer_alive(peer)
            assert time.monotonic() < deadline, \
                f'no echo of {type_name} within {REPLY_TIMEOUT_S} s'
            publisher.publish(sent)
            resend_at = time.monotonic() + RESEND_PERIOD_S
            while not received and time.monotonic() < resend_at:
                rclpy.spin_once(node, timeout_sec=0.05)
        _assert_peer_alive(peer)
        assert received and all(message == sent for message in received)
    finally:
        node.destroy_publisher(publisher)
        node.destroy_subscription(subscription)


@pytest.mark.parametrize('type_name', sorted(SERVICE_TYPES))
def test_service_round_trip(node, peer, type_name):
    cls = getattr(eyerobot_msgs.srv, type_name)
    request = sample_message(cls.Request, seed=len(type_name))
    client = node.create_client(cls, f'/roundtrip/{type_name}')
    try:
        spin_until(node, client.service_is_ready, STARTUP_TIMEOUT_S,
                   f'the peer to serve /roundtrip/{type_name}')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=REPLY_TIMEOUT_S)
        _assert_peer_alive(peer)
        assert future.done(), f'no answer from {type_name} within {REPLY_TIMEOUT_S} s'
        response = future.result()
        assert response.accepted is True
        assert response.message == repr(request)
    finally:
        node.destroy_client(client)
