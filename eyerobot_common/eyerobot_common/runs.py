"""Which run a node belongs to: two graphs on one ROS_DOMAIN_ID find each other out.

A node with a `run_id` (RUN_ID; eyerobot-launch and eyerobot-demo give all of a run's
nodes one) announces itself on the graph's `run` topic and listens there: a run_id not
its own is another graph on the domain, whose messages it cannot tell from its own.
`RunWatch` logs it once as an error and calls the node's `on_foreign(text)`, where the
nodes that move the robot refuse to go on. docs/architecture.md, "Processes".
"""

import json
import os
import secrets
import socket
import time

from rclpy.node import Node
from std_msgs.msg import String

from . import graph
from .schema import shared

RUN_ID = shared('run_id')  # shared.params.yaml


def new_run_id() -> str:
    """A run's identity: when it started and a random part ('20261216-210512-3fa9c1')."""
    return f"{time.strftime('%Y%m%d-%H%M%S')}-{secrets.token_hex(3)}"


def announcement(run_id: str, node: str) -> String:
    """The `run` message of a node: its run_id, full name, process and host (JSON)."""
    return String(data=json.dumps({'run_id': run_id, 'node': node, 'pid': os.getpid(),
                                   'host': socket.gethostname()}))


def describe_other(text: str) -> tuple[str, str] | None:
    """(run_id, who) of a `run` message's text ('/eyerobot/sim, pid 12 on host'), or None
    if it is not one (another program's String on the topic)."""
    try:
        seen = json.loads(text)
        run_id = seen['run_id']
        who = f"{seen['node']}, pid {seen['pid']} on {seen['host']}"
    except (ValueError, TypeError, KeyError):
        return None
    return (run_id, who) if isinstance(run_id, str) and run_id else None


def foreign_text(run_id: str, who: str) -> str:
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    return (f'another eyerobot run is on ROS_DOMAIN_ID {domain}: run {run_id} ({who}); its '
            "messages cannot be told from this run's, so this run does not go on: give "
            'each run a ROS_DOMAIN_ID of its own (eyerobot-demo takes a free one unless '
            'ROS_DOMAIN_ID is set)')


class RunWatch:
    """Announces `node` as a member of run `run_id` and hears the others on `run`."""

    def __init__(self, node: Node, run_id: str, on_foreign=None):
        self.node, self.run_id, self.on_foreign = node, run_id, on_foreign
        self.foreign: str | None = None  # who else is on the domain, once heard
        self.ignored = 0  # `run` messages that are no announcement
        if not run_id:
            return
        self._publisher = node.create_publisher(String, graph.RUN.name, graph.qos(graph.RUN))
        self._publisher.publish(announcement(run_id, node.get_fully_qualified_name()))
        node.create_subscription(String, graph.RUN.name, self._on_run, graph.qos(graph.RUN))

    def _on_run(self, message: String) -> None:
        seen = describe_other(message.data)
        if seen is None:
            self.ignored += 1
            self.node.get_logger().warning(f'{graph.RUN.name}: not a run announcement, '
                                           f'ignored: {message.data[:80]!r}',
                                           throttle_duration_sec=5.0)
            return
        run_id, who = seen
        if run_id == self.run_id or self.foreign is not None:
            return
        self.foreign = foreign_text(run_id, who)
        self.node.get_logger().error(self.foreign)
        if self.on_foreign is not None:
            self.on_foreign(self.foreign)
