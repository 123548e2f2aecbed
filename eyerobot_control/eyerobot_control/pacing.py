"""The control periods as they came: how long each lasted, and the periods missed and the
longest gap when the loop was late (realtime). In lockstep every period lasts
control_period_s and none is missed.
"""

# In realtime a late period moves at most as far as this many periods would. The
# set-point it sends is followed during the next period, which is one period long when
# the loop is on time: a late loop slows the robot down and never asks the actuators for
# more than actuator_speed_share of their speed (why 1: docs/guides/control.md, "Real
# time").
CATCH_UP_PERIODS = 1.0
# A gap between two periods longer than this many periods counts as missed periods
# (round(gap / period) - 1 of them).
MISSED_AFTER_PERIODS = 1.5

LATE_FORMAT = '{missed} periods missed, longest gap {gap_ms:.1f} ms'


def late_summary(missed: int, longest_gap_s: float) -> str:
    """'3 periods missed, longest gap 6.0 ms': what the status text ends with in realtime
    when the loop was late (ControllerStatus.missed_periods and longest_gap carry it)."""
    return LATE_FORMAT.format(missed=missed, gap_ms=longest_gap_s * 1e3)


class Pacing:
    """How long the last period lasted (`period_s` [s]), the periods missed since the start
    (a gap of n periods misses n - 1), the longest such gap [s], and the periods that
    waited for the robot (set-point shaping's lead limit)."""

    def __init__(self, control_period_s: float):
        self.control_period_s = control_period_s
        self.period_s = control_period_s
        self.missed_periods = 0
        self.longest_gap_s = 0.0
        self.waited_periods = 0
        self._last: float | None = None  # the last period's time [s]

    def time_period(self, now: float) -> None:
        """Realtime: the period at `now` [s] lasts as long as the measured state's time
        advanced since the last one (0 for a second period on the same state), at most
        CATCH_UP_PERIODS periods; a longer gap is counted as missed periods."""
        period = self.control_period_s
        if self._last is not None:
            gap = now - self._last
            self.period_s = min(max(gap, 0.0), CATCH_UP_PERIODS * period)
            if gap > MISSED_AFTER_PERIODS * period:
                self.missed_periods += round(gap / period) - 1
                self.longest_gap_s = max(self.longest_gap_s, gap)
        self._last = now

    def wait(self) -> None:
        """This period moves nothing: the robot catches up before the next step."""
        self.period_s = 0.0
        self.waited_periods += 1

    @property
    def late_text(self) -> str:
        """The missed periods (and those that waited for the robot) as the status says
        them ('' if none)."""
        parts = [late_summary(self.missed_periods, self.longest_gap_s)] \
            if self.missed_periods else []
        if self.waited_periods:
            parts.append(f'{self.waited_periods} periods waited for the robot')
        return '; '.join(parts)
