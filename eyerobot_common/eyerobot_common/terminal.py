"""A plain terminal (a local console, an ssh session; no X, no curses) in character
mode, and the keys typed on it: what `eyerobot-jog --keyboard` and `eyerobot-bag play`
share.

Keys are read as typed and not echoed, and Ctrl-C, Ctrl-Z and Ctrl-\\ arrive as keys
instead of signals (so Ctrl-C quits like a quit key, and Ctrl-Z cannot stop the program
with the terminal in this mode). `KeyboardTerminal` puts the settings back on every way
out of its `with` block: a return, an exception, and SIGTERM, SIGHUP or SIGINT (from
`kill`), which it notes (`stop_signal`) for the session's loop to end on, rather than
raising them in the middle of whatever runs (rclpy's executor, a message callback).
"""

import os
import select
import signal
import termios

ESC, CTRL_C, CTRL_D = '\x1b', '\x03', '\x04'
# An Esc followed this soon by more bytes starts an escape sequence (an arrow key sends
# Esc [ A at once, also over ssh), not a lone Esc [s].
ESC_WAIT_S = 0.05
# The right arrow's escape sequences (normal and application cursor mode), for a caller
# that wants it as a key (split_keys' `named`).
RIGHT = 'right'
RIGHT_ARROW = {b'\x1b[C': RIGHT, b'\x1bOC': RIGHT}


class NotATerminal(Exception):
    """stdin is not a terminal (a pipe, a file, /dev/null)."""


class KeyboardTerminal:
    """The terminal on `fd` in character mode while the `with` block runs.

    Typed-ahead input is dropped on entry (keys pressed before the session was ready do
    not become moves). SIGTERM, SIGHUP and SIGINT set `stop_signal` (the signal's name)
    inside the block; the settings and the signal handlers are put back on leaving it,
    however it is left.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)

    def __init__(self, fd: int):
        if not os.isatty(fd):
            raise NotATerminal(f'fd {fd} is not a terminal')
        self.fd = fd
        self.stop_signal: str | None = None
        self._saved = None
        self._handlers = {}

    def __enter__(self) -> 'KeyboardTerminal':
        self._saved = termios.tcgetattr(self.fd)
        mode = termios.tcgetattr(self.fd)
        mode[3] &= ~(termios.ECHO | termios.ICANON | termios.ISIG | termios.IEXTEN)
        mode[6][termios.VMIN], mode[6][termios.VTIME] = 1, 0
        for signum in self.SIGNALS:
            self._handlers[signum] = signal.signal(signum, self._on_signal)
        try:
            termios.tcsetattr(self.fd, termios.TCSAFLUSH, mode)
        except BaseException:
            self._restore_handlers()
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
        except termios.error:
            pass  # the terminal is gone (a hang-up): nothing to put back
        finally:
            self._restore_handlers()

    def _restore_handlers(self) -> None:
        for signum, handler in self._handlers.items():
            signal.signal(signum, handler)
        self._handlers = {}

    def _on_signal(self, signum, _frame) -> None:
        self.stop_signal = signal.Signals(signum).name


def split_keys(data: bytes, named: dict[bytes, str] | None = None) -> list[str]:
    """The keys in `data` as one-character strings. An escape sequence (an arrow or
    function key: Esc [ ... or Esc O x) and Alt+key (Esc, then the key) are no keys,
    except the sequences in `named`, which are the key named there (RIGHT_ARROW); an
    Esc at the end or before another Esc is ESC."""
    keys, i = [], 0
    while i < len(data):
        byte = data[i]
        if byte == 0x1b and i + 1 < len(data) and data[i + 1] != 0x1b:
            j = i + 1
            if data[j] in b'[O':  # CSI or SS3: up to the final byte, 0x40..0x7e
                j += 1
                while j < len(data) and not 0x40 <= data[j] <= 0x7e:
                    j += 1
            if named and data[i:j + 1] in named:
                keys.append(named[data[i:j + 1]])
            i = j + 1
            continue
        keys.append(chr(byte))
        i += 1
    return keys


def read_keys(fd: int, timeout_s: float, named: dict[bytes, str] | None = None) -> list[str]:
    """The keys typed on `fd` within `timeout_s` (none: []; `named`: as for split_keys).
    EOFError when the terminal is closed."""
    ready, _, _ = select.select([fd], [], [], timeout_s)
    if not ready:
        return []
    try:
        data = os.read(fd, 1024)
    except OSError as error:  # EIO: the terminal hung up
        raise EOFError(str(error)) from None
    if not data:
        raise EOFError('end of input')
    if data.endswith(b'\x1b'):  # a lone Esc, or the start of a sequence on its way
        more, _, _ = select.select([fd], [], [], ESC_WAIT_S)
        if more:
            data += os.read(fd, 1024)
    return split_keys(data, named)
