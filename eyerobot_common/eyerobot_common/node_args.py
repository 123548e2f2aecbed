"""What a node's command line may hold, checked before rclpy starts: `--help` (the
node's usage and its parameters), then ROS's own arguments after `--ros-args`. A
misspelt `-p NAME:=VALUE` or a parameter's old name (rclpy takes it silently and the
node runs on its default) and a `--params-file` that cannot be read (an rcl traceback)
are one line each. No ROS: the node main (nodes.run_node) calls it.
"""

import difflib
import os
from collections.abc import Sequence

from .parameters import Param, as_given, renamed, shown

HELP = ('-h', '--help')
ROS_ARGS = '--ros-args'
# rclpy's own parameters, on every node (and QoS overrides, qos_overrides.<topic>...).
ROS_OWN = ('use_sim_time', 'start_type_description_service')
ROS_OWN_PREFIXES = ('qos_overrides.',)
PARAM_FLAGS = ('-p', '--param')
FILE_FLAGS = ('--params-file',)


class NodeArgumentError(ValueError):
    """A node's command line that it does not run with, with the reason."""


def wants_help(argv: Sequence[str]) -> bool:
    """`--help` or `-h` before any `--ros-args`."""
    before = list(argv[:argv.index(ROS_ARGS)]) if ROS_ARGS in argv else list(argv)
    return any(arg in HELP for arg in before)


def check_arguments(argv: Sequence[str], table: Sequence[Param]) -> None:
    """NodeArgumentError for an argument the node does not take: anything but ROS's
    arguments, a `-p` of a parameter it does not declare (the closest named, or the new
    name of an old one: parameters.RENAMED), an unreadable `--params-file`."""
    argv = list(argv)
    start = argv.index(ROS_ARGS) if ROS_ARGS in argv else len(argv)
    if argv[:start]:
        raise NodeArgumentError(f'unknown argument {shown(argv[0])}: a node takes '
                                f'{ROS_ARGS} -p NAME:=VALUE ... (--help lists them)')
    names = [p.name for p in table]
    rest = argv[start + 1:]
    for i, flag in enumerate(rest):
        value = rest[i + 1] if i + 1 < len(rest) else None
        if flag in PARAM_FLAGS:
            if value is None or ':=' not in value:
                raise NodeArgumentError(f'{flag} needs NAME:=VALUE, got {shown(value)}')
            name, _, given = value.partition(':=')
            if name in names or name in ROS_OWN or name.startswith(ROS_OWN_PREFIXES):
                continue
            if (rename := renamed(name, names)) is not None:
                raise NodeArgumentError(rename.refusal(f'{rename.new}:={as_given(given)}'))
            close = difflib.get_close_matches(name, names, n=1)
            hint = f'; did you mean {close[0]!r}?' if close else ''
            raise NodeArgumentError(f'no parameter {shown(name)}{hint} (--help lists them)')
        if flag in FILE_FLAGS:
            if value is None:
                raise NodeArgumentError(f'{flag} needs a FILE')
            if not os.path.isfile(value) or not os.access(value, os.R_OK):
                why = 'no such file' if not os.path.exists(value) else 'not a readable file'
                raise NodeArgumentError(f'{flag} {value}: {why}')


def usage(program: str, description: str, table: Sequence[Param]) -> str:
    """The node's --help: how it is started, what it is, each parameter with its
    default, what it takes (type, range, unit) and whether it may change at run time."""
    lines = [f'usage: {program} [{ROS_ARGS} [-p NAME:=VALUE ...] [--params-file FILE]]', '',
             description.strip(), '',
             'parameters (-p NAME:=VALUE, or a --params-file; "live": takes a new value while '
             'the node runs, eyerobot-ctl param set; "read-only": only at start):']
    width = max((len(p.name) for p in table), default=0)
    for p in table:
        when = 'read-only' if p.read_only else 'live'
        lines.append(f'  {p.name:<{width}}  default {shown(p.default)}; {p.allowed()}; '
                     f'{when}')
        lines.append(f'  {"":<{width}}  {p.description}')
    return '\n'.join(lines)
