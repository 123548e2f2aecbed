"""Playing a bag back: which topics, with what QoS, when each message goes out, and the
commands (pause, resume, step, quit). No ROS here: `player` is the node and the shell.

Each message is due on an absolute schedule from the bag's log times, scaled by the rate,
on a monotonic clock, so time spent publishing never adds up (docs/architecture.md,
"eyerobot_recording").

    player = Player(lambda: iter(messages), origin_ns=bag.start_ns, publish=publish,
                    now_ns=time.monotonic_ns, wait=wait)
    code = player.run()
"""

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

NS_PER_S = 1_000_000_000
DEFAULT_DEPTH = 10  # keep-last depth of a topic outside the graph's table
MAX_DEPTH = 2 ** 31 - 1  # the largest keep-last depth a publisher takes (an int32)
DEFAULT_DELAY_S = 0.5  # before the first message: subscribers up discover the publishers
CLOCK_RATE_HZ = 100    # --clock: /clock messages a second of wall time
# While due messages go out back to back, the commands are still looked at this often.
POLL_PERIOD_NS = 10_000_000

# Commands: PAUSE, RESUME, TOGGLE (space), STEP (one message while paused), QUIT.
PAUSE, RESUME, TOGGLE, STEP, QUIT = 'pause', 'resume', 'toggle', 'step', 'quit'


class PlayError(ValueError):
    """Options that cannot play this bag, with the reason."""


def check_rate(rate: float) -> float:
    if not (math.isfinite(rate) and rate > 0):
        raise PlayError(f'--rate {rate}: expected a finite number > 0 (2.0: twice as fast)')
    return rate


def check_start_offset(offset_s: float, duration_s: float) -> int:
    """The start offset [ns]; refused if negative or past the bag's end."""
    if not (math.isfinite(offset_s) and 0 <= offset_s <= duration_s):
        raise PlayError(f'--start-offset {offset_s}: expected seconds in [0, {duration_s:.3f}] '
                        "(the bag's duration)")
    return round(offset_s * NS_PER_S)


def select_topics(available: Iterable[str], topics: Iterable[str] | None = None,
                  exclude: Iterable[str] | None = None,
                  clock_topic: str | None = None) -> list[str]:
    """The bag's topics to play, in name order: `topics` (all if None) less `exclude`,
    and less `clock_topic` (the bag's own clock, when the player publishes one).
    A name the bag does not have is refused with the bag's topics."""
    available = sorted(available)
    topics, exclude = list(topics or ()), list(exclude or ())
    for name in (*topics, *exclude):
        if name not in available:
            raise PlayError(f'no topic {name} in the bag; its topics: {", ".join(available)}')
    if clock_topic is not None and clock_topic in topics:
        raise PlayError(f'--clock publishes {clock_topic} itself: the bag\'s {clock_topic} '
                        'is not played with it')
    chosen = [t for t in available if (not topics or t in topics) and t not in exclude
              and t != clock_topic]
    if not chosen:
        raise PlayError(f'nothing left to play of the bag\'s topics: {", ".join(available)}')
    return chosen


@dataclass(frozen=True)
class PlayQoS:
    """The QoS a topic is played with: reliable or best effort, transient local or
    volatile, the keep-last depth (0: keep all)."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = DEFAULT_DEPTH


def play_qos(profiles: Iterable[dict], fallback: PlayQoS) -> PlayQoS:
    """The QoS to offer from the recorded publishers' profiles (dicts as
    writer.qos_dict writes them): reliable and transient local only if every recorded
    publisher was (what each subscriber of the run matched stays matched); the depth as
    recorded, or the fallback's where the recorder only saw the history as 'unknown'
    (a discovered publisher's). Nothing recorded: the fallback (the graph's table)."""
    profiles = [p for p in profiles if isinstance(p, dict)]
    if not profiles:
        return fallback
    reliable = all(p.get('reliability') == 'reliable' for p in profiles)
    latched = all(p.get('durability') == 'transient_local' for p in profiles)
    if any(p.get('history') == 'keep_all' for p in profiles):
        depth = 0
    else:
        depths = [_depth(p.get('depth')) for p in profiles if p.get('history') == 'keep_last']
        depth = max(depths) if depths and max(depths) > 0 else fallback.depth
    return PlayQoS(reliable, latched, depth)


def _depth(value) -> int:
    """A recorded keep-last depth: a whole number in [1, MAX_DEPTH] (the YAML may give it
    as text); 0 for anything else (another writer's bag, or a damaged one), as unknown."""
    if isinstance(value, str):
        try:
            value = int(value) if len(value) <= 20 else 0
        except ValueError:
            return 0
    return value if type(value) is int and 0 < value <= MAX_DEPTH else 0


class Schedule:
    """Bag time [ns] to monotonic time [ns] and back, at `rate`, with pauses and steps.

    Playing, bag time b is due at anchor_mono + (b - anchor_bag) / rate. Paused, the bag
    time stands at `position`; a resume anchors there, at the time of the resume.
    """

    def __init__(self, rate: float, origin_ns: int, start_ns: int, paused: bool = False):
        self.rate = rate
        self._anchor_bag, self._anchor_mono = origin_ns, start_ns
        self.position = origin_ns
        self.paused = paused

    def due_ns(self, bag_ns: int) -> int:
        return self._anchor_mono + round((bag_ns - self._anchor_bag) / self.rate)

    def bag_time_ns(self, now_ns: int) -> int:
        if self.paused:
            return self.position
        return self._anchor_bag + max(0, round((now_ns - self._anchor_mono) * self.rate))

    def pause(self, now_ns: int, limit_ns: int | None = None) -> None:
        """Stop the bag time at now's, or at `limit_ns` (the message not yet out)."""
        if not self.paused:
            position = self.bag_time_ns(now_ns)
            self.position = position if limit_ns is None else min(position, limit_ns)
            self.paused = True

    def resume(self, now_ns: int) -> None:
        if self.paused:
            self._anchor_bag, self._anchor_mono = self.position, now_ns
            self.paused = False

    def step(self, bag_ns: int) -> None:
        """A message at `bag_ns` went out while paused: the bag time is there now."""
        self.position = max(self.position, bag_ns)

    def restart(self, origin_ns: int, last_ns: int) -> None:
        """The next pass of --loop: its origin is due when `last_ns` was."""
        if self.paused:
            self.position = origin_ns
        else:
            self._anchor_mono, self._anchor_bag = self.due_ns(last_ns), origin_ns


@dataclass
class Command:
    """A command to the player; `reply(ok, text)` answers it (a service's response)."""

    kind: str
    reply: Callable[[bool, str], None] | None = None
    exit_code: int = 0  # QUIT: what run() returns (130 for Ctrl-C)

    def answer(self, ok: bool, text: str) -> None:
        if self.reply is not None:
            self.reply(ok, text)


@dataclass(frozen=True)
class Status:
    """What the status line shows: bag time since the bag's start [s], paused or not."""

    time_s: float
    paused: bool
    published: int
    passes: int


class Player:
    """The loop: each message out when due, the commands between them.

    `messages()` gives a fresh iterator of (topic, log_time_ns, data) for each pass;
    `publish(topic, data)` sends one; `now_ns()` is a monotonic clock [ns];
    `wait(timeout_s)` (None: until a command) returns the commands that came meanwhile,
    possibly early. `publish_clock(bag_ns)` (optional) gets the bag time every
    `clock_period_ns`, `on_status(Status)` every `status_period_ns`.
    """

    def __init__(self, messages: Callable[[], Iterator[tuple[str, int, bytes]]], *,
                 origin_ns: int, publish: Callable[[str, bytes], None],
                 now_ns: Callable[[], int], wait: Callable[[float | None], list[Command]],
                 rate: float = 1.0, start_offset_ns: int = 0, loop: bool = False,
                 start_paused: bool = False, delay_s: float = 0.0,
                 publish_clock: Callable[[int], None] | None = None,
                 clock_period_ns: int = NS_PER_S // 100,
                 on_status: Callable[[Status], None] | None = None,
                 status_period_ns: int = NS_PER_S // 10):
        self._messages, self._publish, self._now, self._wait = messages, publish, now_ns, wait
        self.rate = check_rate(rate)
        self.bag_start_ns = origin_ns
        self.begin_ns = origin_ns + start_offset_ns
        self.loop, self.start_paused, self.delay_s = loop, start_paused, delay_s
        self._timers = []  # [next due ns, period ns, what]
        if publish_clock is not None:
            self._timers.append([0, clock_period_ns, self._publish_clock])
            self._clock_out = publish_clock
        if on_status is not None:
            self._timers.append([0, status_period_ns, self._status])
            self._status_out = on_status
        self.schedule: Schedule | None = None
        self.published = 0
        self.passes = 0  # passes played to their end
        self._pending_ns: int | None = None  # the log time of the message not yet out
        self._steps: list[Command] = []
        self._quit: Command | None = None
        self._last_poll = None

    # What the loop calls ------------------------------------------------------------
    def run(self) -> int:
        """Play until the bag's end (every pass with --loop) or a quit; the exit code."""
        start = self._now() + round(self.delay_s * NS_PER_S)
        self.schedule = Schedule(self.rate, self.begin_ns, start, paused=self.start_paused)
        now = self._now()
        for timer in self._timers:
            timer[0] = now
        while True:
            played, last_ns = 0, None
            for topic, log_ns, data in self._messages():
                if log_ns < self.begin_ns:
                    continue
                if not self._deliver(topic, log_ns, data):
                    return self._quit.exit_code
                played, last_ns = played + 1, log_ns
            if not self.loop or played == 0:
                break
            self.passes += 1
            self.schedule.restart(self.begin_ns, last_ns)
        if played:
            self.passes += 1
        now = self._now()  # the clock and the status end at the last message's time
        for timer in self._timers:
            timer[2](now)
        self.finish(self._steps)
        self._steps = []
        return 0

    def finish(self, commands: Iterable[Command]) -> None:
        """Answer commands that came after the end."""
        for command in commands:
            command.answer(False, 'the end of the bag: nothing left to play')

    def status(self, now_ns: int) -> Status:
        return Status(self._seconds(self._bag_time(now_ns)), self.schedule.paused,
                      self.published, self.passes)

    # The loop -----------------------------------------------------------------------
    def _deliver(self, topic: str, log_ns: int, data: bytes) -> bool:
        """Wait until the message is due (or stepped), then publish it; False on quit."""
        self._pending_ns = log_ns
        schedule = self.schedule
        while True:
            now = self._now()
            self._tick(now)
            if self._quit is not None:
                return False
            if schedule.paused:
                if self._steps:
                    self._send(topic, data)
                    schedule.step(log_ns)
                    self._steps.pop(0).answer(
                        True, f'stepped: {topic} at {self._seconds(log_ns):.6f} s')
                    return True
                timeout_ns = self._until_tick(now)
            else:
                due = schedule.due_ns(log_ns)
                if now >= due:
                    if self._last_poll is not None and now - self._last_poll < POLL_PERIOD_NS:
                        self._send(topic, data)
                        return True
                    timeout_ns = 0
                else:
                    tick = self._until_tick(now)
                    timeout_ns = due - now if tick is None else min(due - now, tick)
            self._last_poll = now
            for command in self._wait(None if timeout_ns is None else timeout_ns / NS_PER_S):
                self._apply(command)

    def _send(self, topic: str, data: bytes) -> None:
        self._publish(topic, data)
        self.published += 1

    def _apply(self, command: Command) -> None:
        now, schedule = self._now(), self.schedule
        kind = command.kind
        if kind == TOGGLE:
            kind = RESUME if schedule.paused else PAUSE
        if kind == PAUSE:
            was = schedule.paused
            schedule.pause(now, self._pending_ns)
            command.answer(True, f'{"already " if was else ""}paused at '
                           f'{self._seconds(schedule.position):.3f} s')
        elif kind == RESUME:
            was = not schedule.paused
            schedule.resume(now)
            command.answer(True, f'{"already " if was else ""}playing from '
                           f'{self._seconds(schedule.bag_time_ns(now)):.3f} s')
        elif kind == STEP:
            if schedule.paused:
                self._steps.append(command)
            else:
                command.answer(False, 'playing: pause first, then step')
        elif kind == QUIT:
            self._quit = command
            command.answer(True, 'quitting')
        else:
            command.answer(False, f'unknown command {command.kind!r}')

    def _seconds(self, bag_ns: int) -> float:
        """A bag time as seconds since the bag's start."""
        return (bag_ns - self.bag_start_ns) / NS_PER_S

    def _bag_time(self, now_ns: int) -> int:
        """Now's bag time, never past the message not yet out (a late player's clock
        waits for its messages), never before the origin."""
        bag = self.schedule.bag_time_ns(now_ns)
        if self._pending_ns is not None and not self.schedule.paused:
            bag = min(bag, self._pending_ns)
        return max(bag, self.begin_ns)

    # Timers: the clock and the status -----------------------------------------------
    def _tick(self, now_ns: int) -> None:
        for timer in self._timers:
            if now_ns >= timer[0]:
                timer[2](now_ns)
                timer[0] += timer[1]
                if timer[0] <= now_ns:  # far behind: the next one a period from now
                    timer[0] = now_ns + timer[1]

    def _until_tick(self, now_ns: int) -> int | None:
        if not self._timers:
            return None
        return max(0, min(t[0] for t in self._timers) - now_ns)

    def _publish_clock(self, now_ns: int) -> None:
        self._clock_out(self._bag_time(now_ns))

    def _status(self, now_ns: int) -> None:
        self._status_out(self.status(now_ns))
