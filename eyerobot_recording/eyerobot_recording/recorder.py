"""The recorder node (`eyerobot-record`): every /eyerobot topic and /clock into one bag.

Subscribes raw (serialized) to each topic it finds in the graph (or to a given
list), with a QoS that matches its publishers, so every message is stored as
the CDR bytes that arrived, never re-encoded (writer.BagWriter: rosbag2's
MCAP layout and metadata.yaml). Log time is the receive time. The bag is flushed
every `flush_period_s` (at most a second), so a killed recorder loses at most
that much; SIGINT and SIGTERM close it properly. Drops are counted from the
publishers' sequence numbers and written into the bag with the counts.
"""

import json
import sys
import time
from datetime import datetime
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from eyerobot_common import graph, parameters
from eyerobot_common.messages import message_class
from eyerobot_common.nodes import run_node
from eyerobot_common.parameters import Param

from .bag_format import BagError
from .writer import BagWriter, qos_dict

MAX_FLUSH_PERIOD_S = 1.0
SUBSCRIPTION_DEPTH = 1000  # keep-last history: room for bursts without drops
DRAIN_LIMIT = 1000  # messages taken per callback, so that timers still run

PARAMETERS = (
    Param('output', '', 'bag directory to write; empty = runs/<date-time>'),
    Param('topics', [''], "topics to record; [''] = every /eyerobot topic and /clock"),
    Param('discovery_period_s', 0.5, 'how often the graph is searched for new topics', 's',
          0.01, 60.0),
    Param('flush_period_s', 0.5, 'how often the bag is flushed', 's', 0.0, MAX_FLUSH_PERIOD_S,
          low_open=True),
)


def default_bag_directory(root: str = 'runs') -> Path:
    return Path(root) / datetime.now().strftime('%Y%m%d-%H%M%S')


class SequenceWatch:
    """Counts messages lost between a publisher and us from its sequence numbers."""

    def __init__(self):
        self.last: int | None = None
        self.dropped = 0

    def see(self, sequence: int | None) -> None:
        if sequence is None or sequence <= 0:
            return
        if self.last is not None and sequence > self.last + 1:
            self.dropped += sequence - self.last - 1
        self.last = sequence  # a restarted publisher starts again from 1


class RecorderNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('recorder', namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        output = values['output']
        self.wanted = [t for t in values['topics'] if t]
        discovery, flush = values['discovery_period_s'], values['flush_period_s']
        self.bag = BagWriter(Path(output) if output else default_bag_directory())
        self.received: dict[str, int] = {}
        self.watches: dict[str, SequenceWatch] = {}
        self._recorded = {}
        self.create_timer(discovery, self.discover)
        self.create_timer(flush, self.bag.flush)
        self.discover()
        self.get_logger().info(f'recording to {self.bag.directory}')

    def _wants(self, topic: str) -> bool:
        if self.wanted:
            return topic in self.wanted
        return topic.startswith(graph.NAMESPACE + '/') or topic == graph.CLOCK.name

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self._wants(topic) or len(types) != 1:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # no offered QoS to match yet
            try:
                cls = message_class(types[0])
                self.bag.add_topic(topic, types[0], [qos_dict(p.qos_profile) for p in publishers],
                                   str(publishers[0].topic_type_hash))
            except (BagError, ValueError) as error:
                self.get_logger().warning(f'cannot record {topic}: {error}')
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for p in publishers)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for p in publishers)
            profile = QoSProfile(
                depth=SUBSCRIPTION_DEPTH,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE)
            self.received[topic] = 0
            self.watches[topic] = SequenceWatch()
            self._recorded[topic] = self.create_subscription(
                cls, topic, lambda data, info, topic=topic: self._on_message(topic, data, info),
                profile, raw=True)

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Store one message, then take what else is waiting on this subscription: the
        executor's cost per callback is many times that of storing a message."""
        subscription, write, watch = self._recorded[topic], self.bag.write, self.watches[topic]
        taken = 0
        while True:
            write(topic, data, time.time_ns(), info.get('source_timestamp'))
            watch.see(info.get('publication_sequence_number'))
            taken += 1
            if taken >= DRAIN_LIMIT:
                break
            with subscription.handle:
                next_message = subscription.handle.take_message(subscription.msg_type, True)
            if next_message is None:
                break
            data, info = next_message
        self.received[topic] += taken

    def summary(self) -> dict[str, str]:
        dropped = {t: w.dropped for t, w in self.watches.items()}
        return {'received_total': str(sum(self.received.values())),
                'dropped_total': str(sum(dropped.values())),
                'received': json.dumps(self.received), 'dropped': json.dumps(dropped)}

    def close(self) -> None:
        if not self.bag.closed:
            summary = self.summary()
            self.bag.close(summary)
            # print, not the node's logger: after a signal the ROS context is gone
            print(f'eyerobot-record: bag closed: {self.bag.directory} '
                  f"({summary['received_total']} messages, {summary['dropped_total']} dropped)",
                  file=sys.stderr)


def main(args=None) -> None:
    run_node(RecorderNode, 'eyerobot-record', args, before_destroy=RecorderNode.close)
