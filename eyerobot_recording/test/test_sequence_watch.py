"""The recorder's count of lost messages, from the publishers' sequence numbers."""

import pytest

from eyerobot_recording.recorder import SequenceWatch


def watched(*sequences: int) -> SequenceWatch:
    watch = SequenceWatch()
    for sequence in sequences:
        watch.see(sequence)
    return watch


@pytest.mark.parametrize('sequences, dropped', [
    ((1, 2, 3, 4), 0),
    ((1, 2, 5, 6), 2),            # 3 and 4 never came
    ((7, 8, 9), 0),               # joined late: what was before is not ours to count
    ((1, 3, 2, 4), 0),            # 2 came late (a repair), after 3: nothing lost
    ((1, 4, 3, 5), 1),            # 3 late, 2 lost
    ((1, 2, 3, 1, 2, 4), 1),      # the publisher restarted at 1; 3 of its second run lost
    ((1, 2, 5, 1, 2), 2),         # 3 and 4 of the first run stay lost after a restart
    ((1, 2, 2, 3), 0),            # a repeat is no loss
    ((0, None, 1, 2), 0),         # no sequence numbers (the middleware gives none): none
])
def test_dropped_counts_what_never_came(sequences, dropped):
    assert watched(*sequences).dropped == dropped


def test_a_huge_jump_is_counted_without_keeping_each_number():
    watch = watched(1, 10_000_002)
    assert watch.dropped == 10_000_000
    assert len(watch.missing) <= SequenceWatch.MAX_TRACKED
