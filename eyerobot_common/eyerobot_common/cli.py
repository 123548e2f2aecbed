"""What every eyerobot command-line tool shares: ending quietly when the reader of its
stdout has gone; reading the YAML a user gives (a file, a value, a bag's metadata).

`eyerobot-urdf | head -1`: once head has read its line and gone, the next write fails
(EPIPE, BrokenPipeError: Python ignores SIGPIPE). A tool decorated with
`quiet_on_closed_pipe` then points stdout at devnull, as Python's docs on SIGPIPE
advise (so the flush at exit does not fail again), and exits CLOSED_PIPE_EXIT without
a traceback.
"""

import functools
import os
import sys

import yaml

CLOSED_PIPE_EXIT = 141  # 128 + SIGPIPE, the status the shell reports for `seq | head -1`
# What load_yaml raises on text it cannot read: YAML's errors, and Python's on text nested
# too deeply (RecursionError) or an integer of more than 4,300 digits (ValueError).
YAML_ERRORS = (yaml.YAMLError, ValueError, RecursionError)
# libyaml's parser, where PyYAML was built with it: PyYAML's own takes time quadratic in
# the nesting of flow collections (9 s for a 10 kB file of '['), libyaml refuses nesting
# beyond 1,000 at once; both build the same values (SafeLoader's constructor).
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def load_yaml(text: str):
    """yaml.safe_load(text), quick on any text; raises one of YAML_ERRORS."""
    return yaml.load(text, Loader=_SAFE_LOADER)


def quiet_on_closed_pipe(main):
    """`main(argv)`, returning CLOSED_PIPE_EXIT if stdout's reader has gone."""
    @functools.wraps(main)
    def run(argv=None) -> int:
        try:
            try:
                return main(argv)
            finally:
                sys.stdout.flush()  # a closed pipe shows here, not at the exit
        except BrokenPipeError:
            discard_stdout()
            return CLOSED_PIPE_EXIT
    return run


def discard_stdout() -> None:
    """Point stdout at devnull: its reader has gone, and later writes (the flush at
    exit too) would fail again."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # stdout has no file descriptor (a test's capture)
        pass
