"""The keys of `eyerobot-jog --keyboard` (no ROS): the key table. The terminal in
character mode and reading keys are eyerobot_common.terminal's (eyerobot-bag play reads
its keys there too); their names are here as well, for the jog's session.
"""

from eyerobot_common.terminal import (
    CTRL_C,
    CTRL_D,
    ESC,
    ESC_WAIT_S,
    KeyboardTerminal,
    NotATerminal,
    read_keys,
    split_keys,
)

__all__ = ['CTRL_C', 'CTRL_D', 'ESC', 'ESC_WAIT_S', 'KeyboardTerminal', 'NotATerminal',
           'read_keys', 'split_keys']

STEPS_UM = {'1': 1, '2': 5, '3': 10, '4': 50}  # key: step [um]
DEFAULT_STEP_UM = 10
# key: (axis 0..2, sign); the upper key of each pair is +, the one below it -.
MOVES = {'u': (0, +1), 'j': (0, -1), 'i': (1, +1), 'k': (1, -1), 'o': (2, +1), 'l': (2, -1)}
FRAME_KEY = 'f'
HELP_KEYS = ('h', '?')
QUIT_KEYS = ('q', ESC, CTRL_C, CTRL_D)
BASE, NEEDLE = 'base', 'needle'
FRAMES = (BASE, NEEDLE)
FRAME_TEXT = {BASE: 'base', NEEDLE: 'needle (tip)'}

KEY_HELP = (
    '  u / j  +x / -x     i / k  +y / -y     o / l  +z / -z     (one step per key)',
    '  f  frame: base <-> needle (tip; z along the needle, to its tip)',
    '  1 2 3 4  step 1, 5, 10, 50 um     h  these keys again     q, Esc, Ctrl-C: quit',
)
