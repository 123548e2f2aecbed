"""`eyerobot-bag`: look into a recorded bag (a bag directory or a bare .mcap file).

    eyerobot-bag info BAG                          # topics, counts, rates, duration
    eyerobot-bag export BAG --topic T --csv FILE   # one topic as CSV (--csv -: to stdout)
    eyerobot-bag plot BAG -o FILE.png [--scene F]  # planned vs tip path, the errors (.svg...)
    eyerobot-bag report BAG [--scene F]            # the run's figures as JSON
    eyerobot-bag diff BAG_A BAG_B                  # the same run? (exit 0) or where not (1)
    eyerobot-bag play BAG [--rate R] [--loop] ...  # publish it again, at the recorded timing
    eyerobot-bag reindex BAG [-o OUT] [--force]    # repair: index, summary, metadata.yaml
    eyerobot-bag compare A B [B ...] [-o FILE]     # figures side by side; exit 1: B worse

A file whose writer was killed is read up to its last complete record and said
to be recovered. Exits 0 on success (diff: the same run; compare: no run worse
than A), 1 for diff's different runs and compare's worse ones, 2 on a user error
(the message says what),
141 when the reader of stdout has gone (`eyerobot-bag info BAG | head -1`; 128 +
SIGPIPE, as the shell reports for seq or cat there), without a traceback.
"""

import argparse
import json
import math
import sys
from pathlib import Path

from eyerobot_common import graph
from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_common.figures import figure_format
from eyerobot_kinematics import SceneFileError, load_scene

from .analysis import analyse, figures_of, report
from .bag_format import BagError
from .compare import (
    DEFAULT_TOLERANCE,
    FIGURES,
    comparison_table,
    different_plans,
    parse_floor,
    regressions,
)
from .contents import export_csv, info
from .diff import differences
from .play import CLOCK_RATE_HZ, DEFAULT_DELAY_S, PlayError, check_rate
from .plot import plot, plot_runs
from .reader import open_bag
from .reindex import SUFFIX, reindex

PROG = 'eyerobot-bag'
STDOUT = '-'           # as the --csv file: write to stdout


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

    def command(name, summary, description):
        sub = commands.add_parser(name, help=summary, description=description)
        sub.add_argument('bag', metavar='BAG_A' if name == 'diff' else 'BAG',
                         help='bag directory or .mcap file')
        return sub

    def scene_option(sub):
        sub.add_argument('--scene', metavar='FILE',
                         help='scene file (default: the packaged scene.yaml)')

    command('info', 'topics, message counts, rates, duration, size',
            'Print what is in the bag: its files and size, start and duration, the message '
            'count, whether it was recovered (and what was wrong), the recorder\'s metadata '
            '(received and dropped messages), and each topic with its type, count and rate.')
    c = command('export', 'write one topic as CSV',
                'Write one topic as CSV: a row per message, the columns log_time_ns (when the '
                'recorder received it) and every field flattened (header.stamp.sec, '
                'pose.position.x, name.0, ...: the union over the messages, in field order). '
                'With --csv - the CSV goes to stdout and the line that counts the rows to '
                'stderr.')
    c.add_argument('--topic', required=True,
                   help='topic to export, e.g. /eyerobot/sim/tip_pose (required)')
    c.add_argument('--csv', required=True, metavar='FILE',
                   help=f'CSV file to write, {STDOUT} for stdout (required)')
    c = command('plot', 'a picture of the planned and tip path and the errors',
                'Draw the run (PNG, SVG, PDF, ...: the extension of -o), titled with its '
                'shape, control law, simulator and date: the planned and the traced tip path '
                'in the drawing plane, and the tip and RCM errors against time.')
    c.add_argument('-o', '--output', required=True, metavar='FILE',
                   help='the picture to write: .png, .svg, .pdf or any format matplotlib '
                   'writes (required)')
    scene_option(c)
    c = command('diff', 'two runs message for message from the entry on: exit 0 if the '
                'same, 1 if not',
                'Compare two runs message for message from the entry on, leaving out what '
                'the wall clock decides: the start before the entry, the keep-alive repeats, '
                'the controller\'s status heartbeat (only its states and events count) and '
                'sim/status. Exit 0: the same run; 1: it prints, per topic, the first message '
                'where they part.')
    c.add_argument('other', metavar='BAG_B', help='bag directory or .mcap file')
    c = commands.add_parser(
        'compare', help="runs' figures side by side; exit 1 if a later run is worse than A",
        description='Print the report figures of each run side by side, A first, with each '
        "later run's difference from A, and (-o) draw their tip paths over the planned path "
        'and their tip and RCM errors along the path. Exit 1 when a later run is worse '
        'than A in a figure (the lines say which) by more than --tolerance of A\'s value '
        'plus the figure\'s floor: tip error RMS and max, RCM error max, trocar force RMS '
        'and max, time to trace; one sample reached fewer is worse. A figure A has and a '
        'run lacks is worse; one A lacks is not judged. A CI job can hold the controller '
        'to a stored reference bag this way.')
    c.add_argument('bag', metavar='A', help='the reference run: bag directory or .mcap file')
    c.add_argument('others', metavar='B', nargs='+', help='the runs to hold to A')
    c.add_argument('--tolerance', metavar='PERCENT', type=float,
                   default=DEFAULT_TOLERANCE * 100,
                   help='how much worse than A a figure may be, in per cent of A\'s value '
                   f'(default: {DEFAULT_TOLERANCE * 100:g})')
    floors = ', '.join(f'{f.key} {f.floor:g}' for f in FIGURES if not f.count)
    c.add_argument('--floor', metavar='FIGURE=VALUE', action='append', default=[],
                   help='an absolute amount (SI units) a figure may be worse on top of the '
                   f'tolerance, repeatable (default: {floors})')
    c.add_argument('-o', '--output', metavar='FILE',
                   help='also draw the runs, laid over each other (any format matplotlib '
                   'writes: .png, .svg, .pdf, ...) (default: no picture)')
    c.add_argument('--json', action='store_true',
                   help='print the figures and what is worse as JSON instead of the table')
    scene_option(c)
    c = command('reindex', 'repair a bag whose writer died: a complete copy with its index '
                'and metadata.yaml',
                'Write every message that can be read from BAG (a recorder that was killed: '
                'no summary, no index, a torn last chunk; or a damaged chunk, skipped) into a '
                'new, complete bag: its chunk indexes, summary and statistics, the same '
                'schemas, channels and metadata records, the messages unchanged (log and '
                'publish times, bytes, order), and a metadata.yaml with the counts, start, '
                'duration and each topic\'s QoS and type hash, so that ros2 bag, rosbags and '
                'Foxglove open it. BAG itself is left as it is. A bag with nothing to repair '
                '(each file whole, with its index; a directory\'s metadata.yaml agreeing) is '
                'left alone unless --force. A split bag becomes one file.')
    c.add_argument('-o', '--output', metavar='OUT',
                   help=f'the repaired bag directory, which must not exist (default: '
                   f'BAG{SUFFIX}/ next to the bag directory; for a bare FILE.mcap, '
                   f'FILE{SUFFIX}/ next to it)')
    c.add_argument('-f', '--force', action='store_true',
                   help='rewrite a bag that has nothing to repair as well')
    c = command('report', "the run's figures as JSON",
                "Print the run's figures as JSON, in SI units, each named with its clock: "
                'samples planned and reached, while tracking the tip error to the segment '
                'being traced and the distance to the whole path (RMS, max) and the RCM '
                'error (max), the wall and sim durations and their ratio, servo_jp per wall '
                'second, dropped messages, the sim time to trace, the plan\'s digest, and '
                'from a realistic run the trocar force.')
    scene_option(c)
    _play_parser(command)
    return parser


def _play_parser(command) -> None:
    c = command('play', 'publish the recorded messages again, at the recorded timing',
                'Publish the recorded messages on their topics, as the CDR bytes recorded, '
                'with the QoS the recorder stored (reliability and durability as recorded; '
                'transient-local topics reach late joiners), each at its recorded receive '
                'time from the start, scaled by --rate. On a terminal: space pauses and '
                'resumes, s or the right arrow steps one message while paused, q quits '
                '(Ctrl-C: exit 130); a status line on stderr says the time in the bag. The '
                'player node /eyerobot/player serves std_srvs/Trigger services player/pause, '
                'player/resume and player/step (under /eyerobot). A topic whose type cannot '
                'be loaded is skipped with a warning. Exit 0 at the bag\'s end (or q), 2 on '
                'a user error, 130 on Ctrl-C. Put BAG before --topics and --exclude.')
    c.add_argument('--rate', type=float, default=1.0, metavar='R',
                   help='speed: 2.0 plays twice as fast, 0.5 at half speed (> 0) (default 1.0)')
    c.add_argument('--loop', action='store_true',
                   help='play the bag again and again until q or Ctrl-C (default: once)')
    c.add_argument('--start-offset', type=float, default=0.0, metavar='SECONDS',
                   help="skip the bag's first SECONDS (default 0)")
    c.add_argument('--topics', nargs='+', metavar='T',
                   help="play only these topics (default: all of the bag's)")
    c.add_argument('--exclude', nargs='+', metavar='T', default=[],
                   help='do not play these topics (default: none)')
    c.add_argument('--clock', action='store_true',
                   help=f'publish /clock (rosgraph_msgs/Clock) {CLOCK_RATE_HZ} times a second '
                   "with the bag's time: the recorded log time, i.e. the recorder's receive "
                   "time (the run's wall-clock time), going at --rate, standing while "
                   "paused, so that nodes with use_sim_time follow the playback; the bag's "
                   "own /clock (the simulator's time) is then not played (default: no clock)")
    c.add_argument('--start-paused', action='store_true',
                   help='start paused: step, or resume with space or player/resume '
                   '(default: play at once)')
    c.add_argument('--delay', type=float, default=DEFAULT_DELAY_S, metavar='SECONDS',
                   help='wait this long before the first message, so that nodes already up '
                   f"discover the player's publishers first (default {DEFAULT_DELAY_S})")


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
                           else f"{summary['duration_s']:.3f} s (log time: the wall clock)"),
        f"messages:   {summary['message_count']}",
        f"recovered:  {'yes' if summary['recovered'] else 'no'}",
    ]
    for problem in summary['problems']:
        lines.append(f'  {problem}')
    recorder = summary['recorder_metadata'] or {}
    per_topic = {key: counts for key, counts in ((k, _topic_counts(v))
                                                for k, v in recorder.items())
                 if counts is not None}  # the recorder's counts by topic: columns below
    scalars = {k: v for k, v in recorder.items() if k not in per_topic}
    if recorder:
        lines.append('recorder:   ' + ', '.join(f'{k}={v}' for k, v in scalars.items()))
    else:
        lines.append('recorder:   no recorder metadata record')
    topics = summary['topics']
    if not topics:
        lines.append('topics:     none')
        return '\n'.join(lines)
    width = max(len('topic'), *(len(name) for name in topics))
    type_width = max(len('type'), *(len(t['type']) for t in topics.values()))
    extra = ''.join(f'  {key:>9}' for key in per_topic)
    lines.append('')
    lines.append(f"{'topic':<{width}}  {'type':<{type_width}}  {'count':>9}  {'rate [Hz]':>10}"
                 + extra)
    lines.append(f"{'-' * width}  {'-' * type_width}  {'-' * 9}  {'-' * 10}"
                 + ''.join(f"  {'-' * 9}" for _ in per_topic))
    for name, topic in topics.items():
        lines.append(f"{name:<{width}}  {topic['type']:<{type_width}}  {topic['count']:>9}  "
                     f"{_number(topic['rate_hz'], 1):>10}"
                     + ''.join(f"  {counts.get(name, '-'):>9}" for counts in per_topic.values()))
    return '\n'.join(lines)


def _topic_counts(text) -> dict | None:
    """A recorder metadata value that is a JSON object of counts by topic, else None."""
    try:
        value = json.loads(text) if isinstance(text, str) else None
    except ValueError:
        return None
    if isinstance(value, dict) and value and all(
            isinstance(k, str) and k.startswith('/') and isinstance(v, int) and
            not isinstance(v, bool) for k, v in value.items()):
        return value
    return None


def _scene(path):
    return None if path is None else load_scene(path)


def _label(path: str) -> str:
    """A bag as the table names it: 'runs/demo/bag' -> 'demo/bag' (its last two parts,
    a demo's bag directory being always 'bag')."""
    parts = Path(path).parts
    return '/'.join(parts[-2:]) if parts and parts[-1] == 'bag' and len(parts) > 1 \
        else (parts[-1] if parts else path)


def _compare(args) -> int:
    if not (args.tolerance >= 0 and math.isfinite(args.tolerance)):
        raise _UsageError(f'--tolerance must be a finite percentage >= 0, got {args.tolerance}')
    try:
        floors = dict(parse_floor(text) for text in args.floor)
        fmt = None if args.output is None else figure_format(args.output)
    except ValueError as error:
        raise _UsageError(str(error)) from None
    scene = _scene(args.scene)
    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    paths = [args.bag, *args.others]
    bags = [_run_bag(path) for path in paths]
    analysed = [analyse(bag, scene) for bag in bags]
    figures = [figures_of(bag, run) for bag, run in zip(bags, analysed, strict=True)]
    labels = [_label(path) for path in paths]
    worse = {i: regressions(figures[0], f, args.tolerance / 100, floors)
             for i, f in enumerate(figures) if i}
    others = different_plans(figures)
    for i in others:
        print(f'eyerobot-bag compare: warning: {chr(65 + i) if i < 26 else i} ({labels[i]}) '
              f"traced another plan than A ({figures[i]['samples_planned']} samples, A "
              f"{figures[0]['samples_planned']}): its figures are not of the same path",
              file=sys.stderr)
    if args.json:
        print(json.dumps({'runs': [{'bag': str(p), 'figures': f}
                                   for p, f in zip(paths, figures, strict=True)],
                          'tolerance': args.tolerance / 100,
                          'different_plans': [str(paths[i]) for i in others],
                          'worse': {str(paths[i]): [str(w) for w in found]
                                    for i, found in worse.items()}}, indent=2))
    else:
        print(comparison_table(labels, figures))
        for i, found in worse.items():
            name = f'{chr(65 + i) if i < 26 else i} ({labels[i]})'
            if found:
                print(f'\n{name} is worse than A:')
                for item in found:
                    print(f'  {item}')
            else:
                print(f'\n{name}: no figure worse than A beyond {args.tolerance:g} % '
                      'and the floors')
    if fmt is not None:
        plot_runs(list(zip(labels, analysed, strict=True)), args.output, scene)
        print(f'wrote {args.output}', file=sys.stderr if args.json else sys.stdout)
    for bag in bags:
        _warn_recovered(bag)
    return 1 if any(worse.values()) else 0


def _run(args) -> int:
    if args.command == 'compare':
        return _compare(args)
    if args.command == 'reindex':
        return _reindex(args)
    if args.command == 'play':
        return _play(args)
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
        if args.csv == STDOUT:  # stdout carries the CSV alone; the count goes to stderr
            rows = export_csv(bag, args.topic, sys.stdout)
            print(f'stdout: {rows} rows of {args.topic}', file=sys.stderr)
        else:
            rows = export_csv(bag, args.topic, args.csv)
            print(f'{args.csv}: {rows} rows of {args.topic}')
        _warn_recovered(bag)
    elif args.command == 'plot':
        try:
            figure_format(args.output)
        except ValueError as error:
            raise _UsageError(str(error)) from None
        scene = _scene(args.scene)
        bag = _run_bag(args.bag)
        print(plot(bag, args.output, scene=scene))
        _warn_recovered(bag)
    elif args.command == 'report':
        scene = _scene(args.scene)
        bag = _run_bag(args.bag)
        print(json.dumps(report(bag, scene=scene), indent=2))
        _warn_recovered(bag)
    return 0


def _run_bag(path):
    """The bag at `path`, which must hold a topic of the graph: figures of another
    recording would all be null (BagError says so)."""
    bag = open_bag(path)
    if not any(graph.in_graph(topic) for topic in bag.topics):
        names = ', '.join(sorted(bag.topics)[:5]) + (', ...' if len(bag.topics) > 5 else '')
        raise BagError(f'{path}: no eyerobot run: none of its topics ({names or "none"}) is '
                       "of the graph's")
    return bag


def _reindex(args) -> int:
    done = reindex(args.bag, args.output, force=args.force)
    bag = done.source
    if done.output is None:
        print(f'{args.bag}: nothing to repair: every file is whole with its index'
              + (' and metadata.yaml agrees' if bag.path.is_dir() else '')
              + ' (--force rewrites it anyway)')
        return 0
    lost = bag.lost_messages
    print(f'{done.output}: {done.messages} messages on {len(bag.topics)} topics, with '
          f'its index and metadata.yaml (from {args.bag}; '
          + ('nothing lost' if lost == 0 else 'what was lost: unknown, the file was cut short'
             if lost is None else f'{lost} messages lost') + ')')
    for reason in done.reasons:
        if reason not in bag.problems:
            print(f'  repaired: {reason}')
    _warn_recovered(bag)
    return 0


def _play(args) -> int:
    try:
        from .player import play_bag  # rclpy: only when playing
        try:
            check_rate(args.rate)  # before reading the bag through
            bag = open_bag(args.bag)
            _warn_recovered(bag)
            return play_bag(bag, rate=args.rate, loop=args.loop,
                            start_offset_s=args.start_offset, topics=args.topics,
                            exclude=args.exclude, clock=args.clock,
                            start_paused=args.start_paused,
                            delay_s=args.delay,
                            warn=lambda text: print(f'{PROG}: warning: {text}',
                                                    file=sys.stderr))
        except PlayError as error:
            raise _UsageError(str(error)) from None
    except KeyboardInterrupt:  # Ctrl-C before the player's own handler is in place
        return 130


def _warn_recovered(bag) -> None:
    for problem in bag.problems:
        print(f'{PROG}: warning: {problem}', file=sys.stderr)




@quiet_on_closed_pipe
def main(argv=None) -> int:
    try:
        args = _parser().parse_args(argv)
        code = _run(args)
    except SystemExit as exit_:  # --help
        return exit_.code if isinstance(exit_.code, int) else 0
    except (_UsageError, BagError, SceneFileError) as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2
    except BrokenPipeError:
        raise  # the reader has gone: quiet_on_closed_pipe
    except OSError as error:  # e.g. the CSV or PNG cannot be written there
        where = f'{error.filename}: ' if error.filename else ''
        print(f'{PROG}: {where}{error.strerror or error}', file=sys.stderr)
        return 2
    return code


if __name__ == '__main__':
    sys.exit(main())
