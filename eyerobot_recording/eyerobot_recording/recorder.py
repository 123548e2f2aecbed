"""The recorder node (`eyerobot-record`): every /eyerobot topic and the graph's global ones
(/clock, /joint_states, /robot_description, /tf, /tf_static) into one bag.

Subscribes raw to each topic it finds (or is given) with a QoS that matches its
publishers, and stores the CDR bytes as they arrived, stamped with the middleware's
reception time (writer.BagWriter). A second node of the process, `recorder_reader`, holds
the subscriptions and no executor spins it: a timer takes everything waiting every
`take_period_s`. The bag is flushed every `flush_period_s`; drops are counted from the
publishers' sequence numbers. docs/guides/recording.md has the why.
"""

import json
import sys
import time
from datetime import datetime
from pathlib import Path

from rclpy.node import Node

from eyerobot_common import graph, parameters, schema
from eyerobot_common.messages import message_class
from eyerobot_common.nodes import run_node

from .bag_format import BagError
from .writer import BagWriter, qos_dict

SUBSCRIPTION_DEPTH = 5000  # keep-last history: room for bursts without drops
READER_NODE = 'recorder_reader'  # owns the subscriptions (graph tools see it)

PARAMETERS = schema.beside(__file__, 'recorder')  # recorder.params.yaml


def default_bag_directory(root: str = 'runs') -> Path:
    return Path(root) / datetime.now().strftime('%Y%m%d-%H%M%S')


class SequenceWatch:
    """Counts messages lost between a publisher and us from its sequence numbers.

    A missing number that comes later is a repaired message, not a loss; a number below
    the highest seen that was not missing is a restarted publisher, counted from there.
    The last MAX_TRACKED missing numbers wait for a late arrival, older ones are lost
    (a repair comes within the publisher's history depth). docs/architecture.md, "Bags".
    """

    MAX_TRACKED = 1000

    def __init__(self):
        self.last: int | None = None
        self.missing: set[int] = set()
        self.lost = 0  # missing numbers given up on (a restart, beyond MAX_TRACKED)

    @property
    def dropped(self) -> int:
        return self.lost + len(self.missing)

    def see(self, sequence: int | None) -> None:
        if sequence is None or sequence <= 0:
            return
        if self.last is None or sequence == self.last:
            self.last = sequence
        elif sequence > self.last:
            first = max(self.last + 1, sequence - self.MAX_TRACKED)
            self.lost += first - (self.last + 1)
            self.missing.update(range(first, sequence))
            if len(self.missing) > self.MAX_TRACKED:
                oldest = sorted(self.missing)[:len(self.missing) - self.MAX_TRACKED]
                self.missing.difference_update(oldest)
                self.lost += len(oldest)
            self.last = sequence
        elif sequence in self.missing:
            self.missing.discard(sequence)  # late, not lost
        else:  # a restarted publisher starts again from 1
            self.lost += len(self.missing)
            self.missing.clear()
            self.last = sequence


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
        self._reader = Node(READER_NODE, namespace=graph.NAMESPACE, context=self.context)
        self.create_timer(discovery, self.discover)
        self.create_timer(values['take_period_s'], self.take)
        self.create_timer(flush, self.bag.flush)
        self.discover()
        self.get_logger().info(f'recording to {self.bag.directory}')

    def _wants(self, topic: str) -> bool:
        if self.wanted:
            return topic in self.wanted
        return graph.in_graph(topic)

    def discover(self) -> None:
        for topic, type_name, publishers in graph.new_topics(self, self._recorded,
                                                             self._wants):
            try:
                cls = message_class(type_name)
                self.bag.add_topic(topic, type_name, [qos_dict(p.qos_profile) for p in publishers],
                                   str(publishers[0].topic_type_hash))
            except (BagError, ValueError) as error:
                self.get_logger().warning(f'cannot record {topic}: {error}')
                continue
            profile = graph.matching_qos(publishers, SUBSCRIPTION_DEPTH)
            self.received[topic] = 0
            self.watches[topic] = SequenceWatch()
            # Never called: no executor spins the reader node; take() takes the messages.
            self._recorded[topic] = self._reader.create_subscription(
                cls, topic, lambda _data: None, profile, raw=True)

    def take(self) -> int:
        """Store every message waiting on the subscriptions, in order of reception."""
        batch = []
        for topic, subscription in self._recorded.items():
            with subscription.handle:
                while (message := subscription.handle.take_message(subscription.msg_type,
                                                                   True)) is not None:
                    data, info = message
                    batch.append((info.get('received_timestamp') or time.time_ns(), topic,
                                  data, info))
        batch.sort(key=lambda item: item[0])
        write = self.bag.write
        for received, topic, data, info in batch:
            write(topic, data, received, info.get('source_timestamp'))
            self.watches[topic].see(info.get('publication_sequence_number'))
            self.received[topic] += 1
        return len(batch)

    def summary(self) -> dict[str, str]:
        dropped = {t: w.dropped for t, w in self.watches.items()}
        return {'received_total': str(sum(self.received.values())),
                'dropped_total': str(sum(dropped.values())),
                'received': json.dumps(self.received), 'dropped': json.dumps(dropped)}

    def close(self) -> None:
        if not self.bag.closed:
            try:
                self.take()  # what arrived since the last take
            except Exception as error:  # noqa: BLE001 (after a signal the context may be gone)
                _tell(f'eyerobot-record: the last messages could not be taken: {error}')
            summary = self.summary()
            self.bag.close(summary)
            _tell(f'eyerobot-record: bag closed: {self.bag.directory} '
                  f"({summary['received_total']} messages, {summary['dropped_total']} dropped)")

    def destroy_node(self) -> None:
        self._reader.destroy_node()
        super().destroy_node()


def _tell(line: str) -> None:
    """A line on stderr (not the node's logger: after a signal the ROS context is gone),
    dropped if stderr's reader has gone (`eyerobot-record 2>&1 | head -1`): the shutdown
    goes on and the status stays that of a clean stop."""
    try:
        print(line, file=sys.stderr, flush=True)
    except BrokenPipeError:
        pass


def main(args=None) -> None:
    run_node(RecorderNode, 'eyerobot-record', args, before_destroy=RecorderNode.close)
