"""Fault injection: a link's delay (DelayLine, LinkDelay), worked out by hand."""

import threading
import time

import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from eyerobot_common.faults import DelayLine, LinkDelay

MS = 1_000_000  # [ns]


def test_each_item_comes_out_its_delay_after_it_went_in_in_order():
    # A 2 ms line; a in at 0 ms, b at 0.5 ms, c at 3 ms: due at 2, 2.5 and 5 ms.
    line = DelayLine(2 * MS)
    assert line.wait_ns(0) is None  # empty
    line.put('a', 0)
    line.put('b', MS // 2)
    line.put('c', 3 * MS)
    assert line.take(2 * MS - 1) == []  # 1 ns before a is due
    assert line.wait_ns(2 * MS - 1) == 1
    assert line.take(2 * MS) == ['a']
    assert line.wait_ns(2 * MS) == MS // 2  # b at 2.5 ms
    assert line.take(4 * MS) == ['b']  # c (5 ms) not yet
    assert len(line) == 1
    assert line.take(6 * MS) == ['c']
    assert line.take(7 * MS) == [] and line.wait_ns(7 * MS) is None


def test_items_late_together_come_out_together_oldest_first():
    # Taken only at 10 ms, all three (due at 2, 2.5 and 5 ms) come at once, in order.
    line = DelayLine(2 * MS)
    for i, t in enumerate((0, MS // 2, 3 * MS)):
        line.put(i, t)
    assert line.wait_ns(10 * MS) == 0
    assert line.take(10 * MS) == [0, 1, 2]


def test_no_delay_gives_each_item_back_at_once():
    line = DelayLine(0)
    line.put('a', 5)
    assert line.take(5) == ['a']


@pytest.mark.parametrize('delay', [-1e-3, float('nan'), float('inf'), '0.002'])
def test_a_bad_delay_is_refused(delay):
    with pytest.raises(ValueError, match='link_delay_s'):
        LinkDelay(delay)


class Recorder:
    """A publisher that notes when each message came and what it was."""

    def __init__(self):
        self.got = []  # (time [ns], message)
        self.done = threading.Event()

    def publish(self, data: bytes) -> None:
        self.got.append((time.monotonic_ns(), deserialize_message(data, JointState)))
        if len(self.got) == 20:
            self.done.set()


def test_no_delay_is_the_publisher_itself():
    publisher = Recorder()
    assert LinkDelay(0.0).delayed(publisher) is publisher


def test_every_message_leaves_the_delay_later_in_order_as_it_was_when_published():
    # 20 messages 1 ms apart on a 5 ms link, one message object filled anew each time (as
    # the nodes do): each arrives no sooner than 5 ms after it was published, in order,
    # with the values it had then.
    link = LinkDelay(0.005)
    publisher = Recorder()
    delayed = link.delayed(publisher)
    message, sent = JointState(name=['L1']), []
    for i in range(20):
        message.position = [float(i)]
        sent.append(time.monotonic_ns())
        delayed.publish(message)
        time.sleep(0.001)
    assert publisher.done.wait(10.0)
    link.close()
    assert [m.position[0] for _, m in publisher.got] == [float(i) for i in range(20)]
    late_ns = [got - then for (got, _), then in zip(publisher.got, sent, strict=True)]
    assert min(late_ns) >= 5 * MS
    assert link.sent == 20 and link.failed == 0


def test_a_publisher_that_fails_is_counted_and_the_link_goes_on():
    class Destroyed:
        def publish(self, _data):
            raise RuntimeError('publisher destroyed')

    link, publisher = LinkDelay(0.001), Recorder()
    link.delayed(Destroyed()).publish(JointState())
    for _ in range(20):
        link.delayed(publisher).publish(JointState())
    assert publisher.done.wait(10.0)
    link.close()
    assert link.failed == 1 and link.sent == 20


def test_what_is_on_the_line_at_close_is_not_sent():
    link, publisher = LinkDelay(10.0), Recorder()
    link.delayed(publisher).publish(JointState())
    link.close()
    link.delayed(publisher).publish(JointState())  # after close: dropped
    assert publisher.got == [] and link.sent == 0
