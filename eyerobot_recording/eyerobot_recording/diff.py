"""Two runs compared message for message: `eyerobot-bag diff A B`.

A seeded lockstep run is deterministic, so two of them give the same messages in the same
order from the entry on. What the wall clock decides is left out (the start before the
entry, the keep-alive repeats, all of controller/status but its sequence of states and
events, topics without a sim-time stamp, log times); the rest is compared decoded, field
by field. Why each: docs/architecture.md, "eyerobot_recording".
"""

from collections.abc import Iterable
from dataclasses import dataclass

from eyerobot_common.messages import (
    UnknownMessageType,
    message_class,
    stamp_nanoseconds,
    stamp_seconds,
)
from eyerobot_msgs.msg import ControllerStatus

from .reader import as_bag, deserialize, header_stamps_ns, iter_messages

CONTROLLER_STATUS_TYPE = 'eyerobot_msgs/msg/ControllerStatus'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'  # its first field is its time, like a header's stamp


@dataclass(frozen=True)
class Difference:
    """Where two runs part: the topic, the index of the first differing message (after
    the rules of this module), and what differs."""

    topic: str
    index: int | None
    text: str

    def __str__(self) -> str:
        where = '' if self.index is None else f' (message {self.index})'
        return f'{self.topic}{where}: {self.text}'


def _stamped(type_name: str) -> bool:
    if type_name == CLOCK_TYPE:
        return True
    try:
        fields = message_class(type_name).get_fields_and_field_types()
    except UnknownMessageType:
        return False
    return next(iter(fields.values()), None) == 'std_msgs/Header'


def _dedupe(items: list) -> list:
    return [item for i, item in enumerate(items) if i == 0 or item != items[i - 1]]


def run_sequences(bag) -> dict[str, list]:
    """The run's messages per topic, by the rules of this module."""
    bag = as_bag(bag)
    # Each topic's type, the definition it was recorded with (a bag of an older eyerobot
    # is decoded with its own) and its messages.
    raw: dict[str, tuple[str, str, list[bytes]]] = {}
    for message in iter_messages(bag):
        raw.setdefault(message.topic, (message.type, message.definition, []))[2].append(
            message.data)
    entry_ns, sequences = 0, {}
    for topic, (type_name, definition, datas) in raw.items():
        if type_name == CONTROLLER_STATUS_TYPE:
            decoded = [deserialize(type_name, d, definition) for d in datas]
            entry = next((i for i, s in enumerate(decoded)
                          if s.state == ControllerStatus.ENTERING), None)
            if entry is not None:  # e.g. a hold for a late state while the nodes start
                entry_ns = stamp_nanoseconds(decoded[entry].header.stamp)
                decoded = decoded[entry:]
            sequences[topic] = _dedupe([(s.state, s.event, s.event_source, s.event_index)
                                        for s in decoded])
    for topic, (type_name, definition, datas) in raw.items():
        if type_name == CONTROLLER_STATUS_TYPE or not _stamped(type_name):
            continue
        # Compared decoded: rclpy's CDR leaves its alignment padding uninitialised, so
        # equal messages can differ in their bytes.
        stamps = header_stamps_ns(datas, type_name)
        sequences[topic] = _dedupe([deserialize(type_name, d, definition)
                                    for d, t in zip(datas, stamps, strict=True)
                                    if t >= entry_ns])
    return sequences


def differences(bag_a, bag_b, topics: Iterable[str] | None = None) -> list[Difference]:
    """How run B differs from run A (empty: the same run), per topic (default: all)."""
    a, b = run_sequences(bag_a), run_sequences(bag_b)
    names = sorted(set(a) | set(b)) if topics is None else list(topics)
    found = []
    for topic in names:
        if topic not in a or topic not in b:
            found.append(Difference(topic, None, f"only in {'B' if topic in b else 'A'}"
                                    if topic in a or topic in b else 'in neither'))
            continue
        x, y = a[topic], b[topic]
        first = next((i for i, (p, q) in enumerate(zip(x, y, strict=False)) if p != q), None)
        if first is not None:
            found.append(Difference(topic, first, 'the messages differ' + _stamps(x[first],
                                                                                  y[first])))
        elif len(x) != len(y):
            found.append(Difference(topic, min(len(x), len(y)),
                                    f'A has {len(x)} messages, B {len(y)}'))
    return found


def _stamps(a, b) -> str:
    """' (A stamped .. s, B .. s)' for two messages (' (A .., B ..)' for status tuples)."""
    if isinstance(a, tuple):
        return f' (A {a}, B {b})'  # (state, event, source, index)

    def seconds(message) -> float:
        return stamp_seconds(message.clock if hasattr(message, 'clock') else
                             message.header.stamp)
    return f' (A stamped {seconds(a):.6f} s, B {seconds(b):.6f} s)'
