"""PyBullet, imported without its build banner: `from eyerobot_sim.bullet import pybullet`.

pybullet's C module prints "pybullet build time: <date> <time>" when it is imported
(3.2.7 on stderr; older builds on stdout). The line is not ours and has no place in
the nodes' logs or the tools' output, so every module of ours imports pybullet from
here and nowhere else (a test checks). The line is printed from C, beneath
sys.stdout and sys.stderr, so the import runs with file descriptors 1 and 2 pointed at
temporary files (`lines_dropped`); afterwards they are restored, also when the import
fails, and whatever else was printed meanwhile goes on to where it was going.
"""

import contextlib
import ctypes
import os
import sys
import tempfile

BANNER = b'pybullet build time'
OUTPUT_FDS = (1, 2)  # stdout, stderr


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers: printf into a file is buffered until then."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered by it
        pass


def _flush_python_streams() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):  # None, a closed pipe, closed
            pass


def _write_all(fd: int, data: bytes) -> None:
    try:
        while data:
            data = data[os.write(fd, data):]
    except OSError:  # the reader has gone: nothing to pass on to
        pass


@contextlib.contextmanager
def lines_dropped(prefix: bytes, fds=OUTPUT_FDS):
    """While the block runs, what is written to `fds` (by Python or by C) is held back;
    after it, each fd gets what was written to it less the lines starting with
    `prefix`. The fds are restored however the block ends."""
    _flush_python_streams()
    saved, held = {}, {}
    try:
        for fd in fds:
            try:
                saved[fd] = os.dup(fd)
            except OSError:  # closed: nothing can be written there to hide
                continue
            held[fd] = tempfile.TemporaryFile()
            os.dup2(held[fd].fileno(), fd)
        yield
    finally:
        _flush_python_streams()
        _flush_c_stdio()
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        for fd, file in held.items():
            with file:
                file.seek(0)
                kept = b''.join(line for line in file.read().splitlines(keepends=True)
                                if not line.startswith(prefix))
            _write_all(fd, kept)


with lines_dropped(BANNER):
    import pybullet  # noqa: E402 (the one import of pybullet in our packages)

__all__ = ['pybullet']
