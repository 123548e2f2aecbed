"""The shared terminal keys: escape sequences are no keys, unless named."""

from eyerobot_common import terminal


def test_a_named_escape_sequence_is_its_key_and_the_others_are_none():
    data = b's\x1b[C\x1bOC\x1b[A \x1b'  # s, right (normal, application mode), up, space, Esc
    assert terminal.split_keys(data) == ['s', ' ', terminal.ESC]
    assert terminal.split_keys(data, terminal.RIGHT_ARROW) == \
        ['s', terminal.RIGHT, terminal.RIGHT, ' ', terminal.ESC]
