"""Each test run talks on its own ROS domain, on this machine only."""

import os

import pytest
import rclpy
from ros_testing import PEERS_DIR, ChildProcess, spin_until
from std_msgs.msg import String

DISCOVERY_TIMEOUT_S = 30.0
LISTEN_AFTER_FIRST_S = 3.0  # 60 messages of the heard talker: time enough to hear the other


def test_this_process_is_isolated():
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 101
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in os.environ


def test_child_processes_inherit_the_isolation():
    code = ('import os; print(os.environ["ROS_DOMAIN_ID"], '
            'os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"])')
    with ChildProcess(['-c', code]) as child:
        assert child.proc.wait(30) == 0, child.output()
        last_line = child.output().strip().splitlines()[-1]
    assert last_line == f"{os.environ['ROS_DOMAIN_ID']} LOCALHOST"


@pytest.mark.ros
def test_a_talker_on_another_domain_is_not_heard():
    topic = f'/isolation_probe_{os.getpid()}'
    own_domain = int(os.environ['ROS_DOMAIN_ID'])
    other_env = dict(os.environ, ROS_DOMAIN_ID=str(own_domain % 101 + 1))
    heard = []
    rclpy.init()
    node = rclpy.create_node('isolation_listener')
    node.create_subscription(String, topic, lambda m: heard.append(m.data), 10)
    try:
        with ChildProcess([str(PEERS_DIR / 'talker.py'), topic, 'same-domain']) as same, \
                ChildProcess([str(PEERS_DIR / 'talker.py'), topic, 'other-domain'],
                             env=other_env) as other:
            spin_until(node, lambda: 'same-domain' in heard, DISCOVERY_TIMEOUT_S,
                       'the talker on this domain')
            heard_before = len(heard)
            spin_until_time = node.get_clock().now().nanoseconds + LISTEN_AFTER_FIRST_S * 1e9
            spin_until(node, lambda: node.get_clock().now().nanoseconds > spin_until_time,
                       LISTEN_AFTER_FIRST_S + 5.0, 'the listening window')
            assert other.proc.poll() is None, other.output()
            assert same.proc.poll() is None, same.output()
    finally:
        node.destroy_node()
        rclpy.shutdown()
    assert len(heard) > heard_before, 'the talker on this domain went quiet'
    assert 'other-domain' not in heard
