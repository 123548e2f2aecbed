"""`eyerobot-bag`: look into a recorded bag (a bag directory or a bare .mcap file).

    eyerobot-bag info BAG                          # topics, counts, rates, duration
    eyerobot-bag export BAG --topic T --csv FILE   # one topic as CSV
    eyerobot-bag plot BAG -o FILE.png [--scene F]  # planned vs tip path, the errors
    eyerobot-bag report BAG [--scene F]            # the run's figures as JSON
    eyerobot-bag diff BAG_A BAG_B                  # the same run? (exit 0) or where not (1)

A file whose writer was killed is read up to its last complete record and said
to be recovered. Exits 0 on success, 2 on a user error (the message says what).
"""

import argparse
import json
import sys

from eyerobot_kinematics import SceneFileError, load_scene

from .analysis import report
from .bag_format import BagError
from .contents import export_csv, info
from .diff import differences
from .plot import plot
from .reader import open_bag

PROG = 'eyerobot-bag'


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _UsageError(f'{message}\n{self.format_usage().rstrip()}')


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0],
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     epilog='\n'.join(__doc__.splitlines()[2:]))
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND',
                                     parser_class=_Parser)
    c = commands.add_parser('info', help='topics, message counts, rates, duration, size')
    c.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    c = commands.add_parser('export', help='write one topic as CSV')
    c.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    c.add_argument('--topic', required=True, help='topic to export, e.g. /eyerobot/sim/tip_pose')
    c.add_argument('--csv', required=True, metavar='FILE', help='CSV file to write')
    c = commands.add_parser('plot', help='PNG of the planned and tip path and the errors')
    c.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    c.add_argument('-o', '--output', required=True, metavar='FILE.png', help='PNG to write')
    c.add_argument('--scene', metavar='FILE', help='scene file (default: the package scene)')
    c = commands.add_parser('diff', help='two runs message for message from the entry on '
                            '(eyerobot_recording.diff): exit 0 if the same, 1 if not')
    c.add_argument('bag', metavar='BAG_A', help='bag directory or .mcap file')
    c.add_argument('other', metavar='BAG_B', help='bag directory or .mcap file')
    c = commands.add_parser('report', help="the run's figures as JSON")
    c.add_argument('bag', metavar='BAG', help='bag directory or .mcap file')
    c.add_argument('--scene', metavar='FILE', help='scene file (default: the package scene)')
    return parser


def _number(value, digits: int = 1) -> str:
    return '-' if value is None else f'{value:.{digits}f}'


def format_info(summary: dict) -> str:
    """The info dict as a readable table."""
    size = summary['file_size_bytes']
    lines = [
        f"bag:        {summary['path']}",
        f"files:      {', '.join(summary['files'])}",
        f'size:       {size} bytes ({size / 1e6:.3f} MB)',
        f"start:      {summary['start_time'] or '-'}"
        + (f" ({summary['start_time_ns']} ns)" if summary['start_time_ns'] is not None else ''),
        'duration:   ' + ('-' if summary['duration_s'] is None
                           else f"{summary['duration_s']:.3f} s"),
        f"messages:   {summary['message_count']}",
        f"recovered:  {'yes' if summary['recovered'] else 'no'}",
    ]
    for problem in summary['problems']:
        lines.append(f'  {problem}')
    recorder = summary['recorder_metadata']
    if recorder:
        lines.append('recorder:   ' + ', '.join(f'{k}={v}' for k, v in recorder.items()))
    else:
        lines.append('recorder:   no recorder metadata record')
    topics = summary['topics']
    if not topics:
        lines.append('topics:     none')
        return '\n'.join(lines)
    width = max(len('topic'), *(len(name) for name in topics))
    type_width = max(len('type'), *(len(t['type']) for t in topics.values()))
    lines.append('')
    lines.append(f"{'topic':<{width}}  {'type':<{type_width}}  {'count':>9}  {'rate [Hz]':>10}")
    lines.append(f"{'-' * width}  {'-' * type_width}  {'-' * 9}  {'-' * 10}")
    for name, topic in topics.items():
        lines.append(f"{name:<{width}}  {topic['type']:<{type_width}}  {topic['count']:>9}  "
                     f"{_number(topic['rate_hz'], 1):>10}")
    return '\n'.join(lines)


def _scene(path):
    return None if path is None else load_scene(path)


def _run(args) -> int:
    if args.command == 'diff':
        found = differences(open_bag(args.bag), open_bag(args.other))
        for difference in found:
            print(difference)
        if not found:
            print('the same run: every message of the loop from the entry on')
        return 1 if found else 0
    if args.command == 'info':
        print(format_info(info(open_bag(args.bag))))
    elif args.command == 'export':
        bag = open_bag(args.bag)
        rows = export_csv(bag, args.topic, args.csv)
        print(f'{args.csv}: {rows} rows of {args.topic}')
        _warn_recovered(bag)
    elif args.command == 'plot':
        if not args.output.lower().endswith('.png'):
            raise _UsageError(f'the output must be a .png file, got {args.output!r}')
        scene = _scene(args.scene)
        bag = open_bag(args.bag)
        print(plot(bag, args.output, scene=scene))
        _warn_recovered(bag)
    elif args.command == 'report':
        scene = _scene(args.scene)
        bag = open_bag(args.bag)
        print(json.dumps(report(bag, scene=scene), indent=2))
        _warn_recovered(bag)
    return 0


def _warn_recovered(bag) -> None:
    for problem in bag.problems:
        print(f'{PROG}: warning: {problem}', file=sys.stderr)


def main(argv=None) -> int:
    try:
        args = _parser().parse_args(argv)
        code = _run(args)
    except SystemExit as exit_:  # --help
        return exit_.code if isinstance(exit_.code, int) else 0
    except (_UsageError, BagError, SceneFileError) as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2
    except OSError as error:  # e.g. the CSV or PNG cannot be written there
        where = f'{error.filename}: ' if error.filename else ''
        print(f'{PROG}: {where}{error.strerror or error}', file=sys.stderr)
        return 2
    return code


if __name__ == '__main__':
    sys.exit(main())
