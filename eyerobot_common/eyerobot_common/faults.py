"""Fault injection: drop a share of what a node sends, or send it late.

A node with the parameter `drop_share` > 0 passes each outgoing message of the
handshake (samples, deltas, requests) through `Dropper.keep()`; the seeded
random choice makes a run repeatable. 0 (the default) drops nothing.

A node with the parameter `link_delay_s` > 0 sends what it publishes on the topics that
cross a network link (the simulator's, the controller's servo_jp) through a `LinkDelay`:
each message leaves that much later, in the order published, as over a link with that
delay (the kernel of the test machine has no netem to delay packets). 0 (the default)
publishes at once, through the publisher itself.
"""

import collections
import math
import random
import threading
import time

from rclpy.serialization import serialize_message


class Dropper:

    def __init__(self, share: float = 0.0, seed: int = 0):
        if not (isinstance(share, int | float) and math.isfinite(share) and 0 <= share < 1):
            raise ValueError(f'drop_share must be in [0, 1), got {share!r}')
        self.share = float(share)
        self._random = random.Random(seed)
        self.dropped = 0

    def keep(self) -> bool:
        """False for the messages to drop."""
        if self.share and self._random.random() < self.share:
            self.dropped += 1
            return False
        return True


class DelayLine:
    """A first-in first-out line that gives each item back `delay_ns` after it was put
    in. Times are integers [ns] of one monotonic clock, so "due" is exact; items come
    out in the order they went in (each is due a constant delay after it entered)."""

    def __init__(self, delay_ns: int):
        if not (isinstance(delay_ns, int) and delay_ns >= 0):
            raise ValueError(f'the delay must be a whole number of ns >= 0, got {delay_ns!r}')
        self.delay_ns = delay_ns
        self._items = collections.deque()  # (due [ns], item), due never decreasing

    def __len__(self) -> int:
        return len(self._items)

    def put(self, item, now_ns: int) -> None:
        self._items.append((now_ns + self.delay_ns, item))

    def take(self, now_ns: int) -> list:
        """The items due at `now_ns` (at or before it), the oldest first."""
        due = []
        while self._items and self._items[0][0] <= now_ns:
            due.append(self._items.popleft()[1])
        return due

    def wait_ns(self, now_ns: int) -> int | None:
        """How long until the next item is due (0: one is due now; None: the line is empty)."""
        return max(0, self._items[0][0] - now_ns) if self._items else None


class LinkDelay:
    """A network link's delay for what a node publishes: each message given to a
    `delayed(publisher)` leaves `delay_s` later, in the order published, from a thread of
    its own. A message is serialized when published (the node may fill the same object
    anew); what is still on the line when the context ends (or `close()`) is lost, as on
    a cut link. `delay_s` 0: `delayed` returns the publisher itself.
    """

    def __init__(self, delay_s: float, context=None, clock_ns=time.monotonic_ns):
        if not (isinstance(delay_s, int | float) and math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f'link_delay_s must be a finite number >= 0, got {delay_s!r}')
        self.delay_s = float(delay_s)
        self._line = DelayLine(round(self.delay_s * 1e9))
        self._clock_ns = clock_ns
        self._ready = threading.Condition()
        self._thread = None
        self._closed = False
        self.sent = 0  # messages published by the thread
        self.failed = 0  # messages whose publisher refused them (destroyed)
        if context is not None:
            context.on_shutdown(self.close)

    def delayed(self, publisher):
        """`publisher`, or (delay > 0) one whose `publish` puts the message on the line."""
        return _DelayedPublisher(self, publisher) if self.delay_s > 0 else publisher

    def put(self, publisher, data: bytes) -> None:
        with self._ready:
            if self._closed:
                return
            self._line.put((publisher, data), self._clock_ns())
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name='link_delay',
                                                daemon=True)
                self._thread.start()
            self._ready.notify()

    def close(self) -> None:
        """Stop the thread; what is on the line is not sent."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)

    def _run(self) -> None:
        while True:
            with self._ready:
                while not self._closed and not (due := self._line.take(self._clock_ns())):
                    wait_ns = self._line.wait_ns(self._clock_ns())
                    self._ready.wait(None if wait_ns is None else wait_ns / 1e9)
                if self._closed:
                    return
            for publisher, data in due:  # outside the lock: the node publishes on meanwhile
                try:
                    publisher.publish(data)
                    self.sent += 1
                except Exception:  # a destroyed publisher or context: the link is cut
                    self.failed += 1


class _DelayedPublisher:
    """A publisher whose `publish` sends through a LinkDelay; anything else is the
    publisher's own."""

    def __init__(self, link: LinkDelay, publisher):
        self._link, self._publisher = link, publisher

    def publish(self, message) -> None:
        self._link.put(self._publisher, message if isinstance(message, bytes)
                       else serialize_message(message))

    def __getattr__(self, name):
        return getattr(self._publisher, name)
