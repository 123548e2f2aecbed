"""The player's schedule and loop (eyerobot_recording.play), on a fake clock: no ROS.

The bag of these tests: five messages one second apart (log times ORIGIN + 0..4 s), so
each publish time below is worked out by hand from start + (log - origin) / rate.
"""

import math

import pytest

from eyerobot_recording.play import (
    MAX_DEPTH,
    PAUSE,
    QUIT,
    RESUME,
    STEP,
    TOGGLE,
    Command,
    Player,
    PlayError,
    PlayQoS,
    Schedule,
    check_rate,
    check_start_offset,
    play_qos,
    select_topics,
)

S = 1_000_000_000  # ns per s
ORIGIN = 1_700_000_000 * S  # the bag's first log time [ns] (an epoch time, as recorded)
START = 50 * S              # the monotonic clock when the player starts [ns]
BAG = [('/a' if i % 2 == 0 else '/b', ORIGIN + i * S, bytes([i])) for i in range(5)]


class FakeTime:
    """A monotonic clock that moves only when the player waits (or publishes, by
    `publish_s`), and commands that come at given times."""

    def __init__(self, commands=(), publish_s=0.0):
        """`commands`: (at [s after START], kind[, exit code]) each."""
        self.now = START
        self.commands = sorted((self.command(*c) for c in commands), key=lambda c: c[0])
        self.publish_s = publish_s
        self.published = []  # (topic, log_ns, data, now)
        self.clock = []       # (now, clock value)
        self.replies = []     # (now, ok, text)

    def now_ns(self):
        return self.now

    def wait(self, timeout_s):
        if self.commands and (timeout_s is None or
                              self.commands[0][0] <= self.now + round(timeout_s * S)):
            at, command = self.commands.pop(0)
            self.now = max(self.now, at)
            return [command]
        assert timeout_s is not None, 'the player would wait for ever'
        self.now += round(timeout_s * S)
        return []

    def publish(self, topic, data):
        self.published.append((topic, data, self.now))
        self.now += round(self.publish_s * S)

    def command(self, at_s, kind, exit_code=0):
        """(when [ns], the Command) whose answer goes to `replies`."""
        def reply(ok, text):
            self.replies.append((self.now, ok, text))
        return START + round(at_s * S), Command(kind, reply, exit_code)


def play(time_, messages=BAG, **options):
    player = Player(lambda: iter(messages), origin_ns=ORIGIN, publish=time_.publish,
                    now_ns=time_.now_ns, wait=time_.wait, **options)
    return player, player.run()


def times_s(time_):
    """When each message went out, in s after START."""
    return [round((now - START) / S, 6) for _, _, now in time_.published]


def test_every_message_goes_out_at_its_recorded_time_scaled_by_the_rate():
    for rate, expected in ((1.0, [0, 1, 2, 3, 4]), (2.0, [0, 0.5, 1, 1.5, 2]),
                           (0.5, [0, 2, 4, 6, 8])):
        time_ = FakeTime()
        _, code = play(time_, rate=rate)
        assert code == 0
        assert times_s(time_) == expected
        assert [(t, d) for t, d, _ in time_.published] == [(t, d) for t, _, d in BAG]


def test_a_delay_moves_the_whole_schedule():
    time_ = FakeTime()
    play(time_, delay_s=0.5)
    assert times_s(time_) == [0.5, 1.5, 2.5, 3.5, 4.5]


def test_the_schedule_never_drifts_when_publishing_takes_time():
    # Each publish takes 0.3 s: the next message is still due on the absolute schedule
    # (1, 2, ...), not 0.3 s later each time (1.3, 2.6, ...).
    time_ = FakeTime(publish_s=0.3)
    play(time_)
    assert times_s(time_) == [0, 1, 2, 3, 4]


def test_a_late_player_catches_up_and_keeps_the_schedule():
    # Publishing takes 1.5 s: each message is late; it goes out at once, and the ones
    # due meanwhile follow without waiting: 0, 1.5 (due 1), 3 (due 2), 4.5, 6.
    time_ = FakeTime(publish_s=1.5)
    play(time_)
    assert times_s(time_) == [0, 1.5, 3, 4.5, 6]


def test_the_start_offset_skips_the_first_seconds_and_the_rest_keeps_its_gaps():
    # Offset 1.5 s: the messages at 2, 3, 4 s; the schedule starts at the offset's bag
    # time, so they go out 0.5, 1.5, 2.5 s after the start (at rate 2: 0.25, 0.75, 1.25).
    time_ = FakeTime()
    play(time_, start_offset_ns=round(1.5 * S))
    assert times_s(time_) == [0.5, 1.5, 2.5]
    time_ = FakeTime()
    play(time_, start_offset_ns=round(1.5 * S), rate=2.0)
    assert times_s(time_) == [0.25, 0.75, 1.25]


def test_loop_plays_the_bag_again_right_after_its_last_message():
    # Pass 1 at 0..4 s; pass 2 starts when pass 1's last message was due (4 s): 4..8.
    # Quit at 6.5 s: pass 2 got out its messages at 4, 5, 6.
    time_ = FakeTime([(6.5, QUIT, 130)])
    player, code = play(time_, loop=True)
    assert code == 130
    assert times_s(time_) == [0, 1, 2, 3, 4, 4, 5, 6]
    assert [d for _, d, _ in time_.published] == [bytes([i]) for i in (0, 1, 2, 3, 4, 0, 1, 2)]
    assert player.passes == 1 and player.published == 8


def test_loop_with_a_start_offset_starts_each_pass_at_the_offset():
    time_ = FakeTime([(5.0, QUIT)])
    play(time_, loop=True, start_offset_ns=2 * S)
    # Pass 1: 2, 3, 4 s of the bag at 0, 1, 2; pass 2 from 2 s again: at 2, 3, 4; pass 3
    # at 4, 5, ...: its first message is out when the quit comes at 5 s.
    assert times_s(time_) == [0, 1, 2, 2, 3, 4, 4]


def test_a_pause_shifts_the_rest_of_the_schedule_by_the_paused_time():
    # Paused from 1.5 s to 3.5 s: messages 2..4 go out 2 s later than recorded.
    time_ = FakeTime([(1.5, PAUSE), (3.5, RESUME)])
    play(time_)
    assert times_s(time_) == [0, 1, 4, 5, 6]
    assert [ok for _, ok, _ in time_.replies] == [True, True]
    assert 'paused at 1.500 s' in time_.replies[0][2]


def test_space_toggles_pause_and_resume():
    time_ = FakeTime([(0.5, TOGGLE), (1.5, TOGGLE)])
    play(time_)
    assert times_s(time_) == [0, 2, 3, 4, 5]


def test_start_paused_then_step_one_message_at_a_time_then_resume():
    # Steps at 1 and 2 s publish messages 0 and 1 at once. Resumed at 5 s from the bag
    # time of message 1 (1 s): message 2 (2 s) is due 1 s later, at 6; then 7, 8.
    time_ = FakeTime([(1, STEP), (2, STEP), (5, RESUME)])
    player, code = play(time_, start_paused=True)
    assert code == 0
    assert times_s(time_) == [1, 2, 6, 7, 8]
    assert [(round((t - START) / S, 6), ok) for t, ok, _ in time_.replies] == \
        [(1, True), (2, True), (5, True)]
    assert time_.replies[0][2] == 'stepped: /a at 0.000000 s'


def test_step_while_playing_is_refused_and_nothing_extra_goes_out():
    time_ = FakeTime([(0.5, STEP)])
    play(time_)
    assert times_s(time_) == [0, 1, 2, 3, 4]
    assert time_.replies[0][1:] == (False, 'playing: pause first, then step')


def test_stepping_through_the_whole_bag_ends_it_and_a_step_past_the_end_is_refused():
    time_ = FakeTime([(i + 1, STEP) for i in range(5)])
    _, code = play(time_, start_paused=True)
    assert code == 0 and times_s(time_) == [1, 2, 3, 4, 5]
    player = Player(lambda: iter(BAG[:1]), origin_ns=ORIGIN, publish=time_.publish,
                    now_ns=time_.now_ns, wait=time_.wait, start_paused=True)
    time_.commands = [time_.command(6, STEP), time_.command(6, STEP)]
    time_.replies.clear()
    player.run()
    player.finish([c for _, c in time_.commands])  # the step that came after the end
    assert [ok for _, ok, _ in time_.replies] == [True, False]
    assert 'the end of the bag' in time_.replies[1][2]


def test_quit_ends_at_once_even_while_paused():
    time_ = FakeTime([(1.5, PAUSE), (2, QUIT)])
    _, code = play(time_)
    assert code == 0 and times_s(time_) == [0, 1]


def test_the_clock_follows_the_bag_time_at_the_rate_and_stands_still_while_paused():
    time_ = FakeTime([(1.0, PAUSE), (2.0, RESUME)])
    player = Player(lambda: iter(BAG[:3]), origin_ns=ORIGIN, publish=time_.publish,
                    now_ns=time_.now_ns, wait=time_.wait, rate=2.0,
                    publish_clock=lambda ns: time_.clock.append((time_.now, ns)),
                    clock_period_ns=S // 4)
    player.run()
    ticks = {round((now - START) / S, 6): round((value - ORIGIN) / S, 6)
             for now, value in time_.clock}
    # Rate 2: bag time 2 x wall time; paused from 1 s to 2 s, at bag time 2 s.
    assert ticks[0] == 0 and ticks[0.25] == 0.5 and ticks[0.5] == 1.0
    assert ticks[1.25] == ticks[1.5] == 2.0
    values = list(ticks.values())
    assert values == sorted(values)


def test_the_clock_never_runs_ahead_of_the_message_not_yet_out():
    # Publishing takes 1.5 s; the clock ticks at most at the pending message's time.
    time_ = FakeTime(publish_s=1.5)
    player = Player(lambda: iter(BAG), origin_ns=ORIGIN, publish=time_.publish,
                    now_ns=time_.now_ns, wait=time_.wait,
                    publish_clock=lambda ns: time_.clock.append((time_.now, ns)),
                    clock_period_ns=S // 10)
    player.run()
    out = {log: now for (_, _, now), (_, log, _) in zip(time_.published, BAG, strict=True)}
    for now, value in time_.clock:
        assert all(log >= value or out[log] <= now for log in out), (now, value)


def test_the_status_says_the_bag_time_from_the_bag_start_and_whether_paused():
    time_ = FakeTime([(1.25, PAUSE), (2.0, QUIT)])
    seen = []
    player = Player(lambda: iter(BAG), origin_ns=ORIGIN, publish=time_.publish,
                    now_ns=time_.now_ns, wait=time_.wait, start_offset_ns=S,
                    on_status=seen.append, status_period_ns=S // 4)
    player.run()
    assert seen[0].time_s == pytest.approx(1.0) and not seen[0].paused
    paused = [s for s in seen if s.paused]
    assert paused and all(s.time_s == pytest.approx(2.25) for s in paused)


def test_schedule_arithmetic():
    schedule = Schedule(rate=4.0, origin_ns=ORIGIN, start_ns=START)
    assert schedule.due_ns(ORIGIN + 2 * S) == START + S // 2
    assert schedule.bag_time_ns(START + S) == ORIGIN + 4 * S
    schedule.pause(START + S)
    schedule.resume(START + 3 * S)
    assert schedule.due_ns(ORIGIN + 8 * S) == START + 4 * S  # 1 s + the 2 s paused + 1 s


def test_topics_are_chosen_by_name_and_unknown_names_are_refused_with_the_bags():
    bag = ['/time', '/x/a', '/x/b', '/x/c']
    assert select_topics(bag) == bag
    assert select_topics(bag, topics=['/x/a', '/x/b'], exclude=['/x/b']) == ['/x/a']
    assert select_topics(bag, exclude=['/x/c']) == ['/time', '/x/a', '/x/b']
    assert select_topics(bag, clock_topic='/time') == ['/x/a', '/x/b', '/x/c']
    with pytest.raises(PlayError, match=r'no topic /x/d in the bag; its topics: /time, '
                                        r'/x/a, /x/b, /x/c'):
        select_topics(bag, topics=['/x/d'])
    with pytest.raises(PlayError, match='no topic /y'):
        select_topics(bag, exclude=['/y'])
    with pytest.raises(PlayError, match='nothing left to play'):
        select_topics(bag, topics=['/x/a'], exclude=['/x/a'])
    with pytest.raises(PlayError, match='--clock'):
        select_topics(bag, topics=['/time'], clock_topic='/time')


def test_the_qos_is_the_recorded_one_with_the_tables_depth_when_none_was_recorded():
    fallback = PlayQoS(reliable=True, transient_local=False, depth=7)
    discovered = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
                  'durability': 'transient_local'}
    assert play_qos((discovered,), fallback) == PlayQoS(True, True, 7)
    assert play_qos(({**discovered, 'history': 'keep_last', 'depth': 3},), fallback) == \
        PlayQoS(True, True, 3)
    best_effort = {**discovered, 'reliability': 'best_effort', 'durability': 'volatile'}
    assert play_qos((discovered, best_effort), fallback) == PlayQoS(False, False, 7)
    assert play_qos(({**discovered, 'history': 'keep_all'},), fallback).depth == 0
    assert play_qos((), PlayQoS(True, True, 1)) == PlayQoS(True, True, 1)
    # Another writer's or a damaged bag's depth (the player died of each): as if unknown.
    for depth in ('abc', '²', '1' * 5000, [1], 2 ** 70, -3, 1.5, True, None, MAX_DEPTH + 1):
        assert play_qos(({**discovered, 'history': 'keep_last', 'depth': depth},),
                        fallback).depth == 7, depth
    assert play_qos(({**discovered, 'history': 'keep_last', 'depth': '12'},),
                    fallback).depth == 12


def test_the_rate_and_the_start_offset_are_checked():
    assert check_rate(2.0) == 2.0
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(PlayError, match='--rate'):
            check_rate(bad)
    assert check_start_offset(1.5, 4.0) == round(1.5 * S)
    for bad in (-1.0, math.nan, 4.5):
        with pytest.raises(PlayError, match='--start-offset'):
            check_start_offset(bad, 4.0)
