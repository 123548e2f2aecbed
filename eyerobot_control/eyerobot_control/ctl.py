"""`eyerobot-ctl`: the graph's services, status and parameters from the shell (there is no
ros2cli on PyPI).

    eyerobot-ctl enter | trace | hold | resume | stop | retract  # the controller's services
    eyerobot-ctl enter --no-wait                      # return once it is accepted
    eyerobot-ctl shape heart                          # the planner plans a new shape
    eyerobot-ctl manual on | off                      # the delta node passes manual moves
    eyerobot-ctl status [--follow]                    # state, index, errors, force
    eyerobot-ctl param list controller
    eyerobot-ctl param get controller max_tip_speed_mps
    eyerobot-ctl param set planner step_m 1e-5        # read as the parameter's type

`enter`, `trace` and `retract` wait until the task ends, with a progress line a second.
Exit codes: 0 done (or accepted), 1 refused, faulted or stopped (the answer says why), 2
bad arguments or no answer within --timeout (is the graph running, on this
ROS_DOMAIN_ID?).
"""

import argparse
import difflib
import math
import sys
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Parameter, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.executors import ExternalShutdownException
from std_srvs.srv import Trigger

from eyerobot_common import graph
from eyerobot_common.cli import YAML_ERRORS, load_yaml, quiet_on_closed_pipe
from eyerobot_common.nodes import wait_for_service
from eyerobot_common.parameters import (
    SHOWN_CHARACTERS,
    as_given,
    native_value,
    renamed,
    ros_value,
    shown,
)
from eyerobot_common.schema import LOOP_WIDE
from eyerobot_common.status import fault_name, state_name
from eyerobot_msgs.msg import ControllerStatus
from eyerobot_msgs.srv import EnterEye, StartPath

from .config import AT_REST_FIELDS, WAITS_FOR_REST

UM = 1e-6
TRIGGERS = {'trace': graph.TRACE, 'hold': graph.HOLD, 'resume': graph.RESUME,
            'stop': graph.STOP, 'retract': graph.RETRACT}
DONE, REFUSED, FAILED = 0, 1, 2
PROGRESS_PERIOD_S = 1.0  # a progress line at most this often while a task runs
# The tasks ctl waits for: (the status while it runs, the status it ends in when done).
TASKS = {
    'enter': (lambda s: s.state == ControllerStatus.ENTERING,
              lambda s: s.state in (ControllerStatus.IDLE, ControllerStatus.TRACKING)),
    'trace': (lambda s: s.tracing_path, lambda s: s.state == ControllerStatus.DONE),
    'retract': (lambda s: s.state == ControllerStatus.RETRACTING,
                lambda s: s.state == ControllerStatus.IDLE),
}
PENDING_WAIT_S = 2.0  # longest wait for the controller's word on a value for its next rest
MAX_TIMEOUT_S = 86_400.0  # a day (rclpy's waits overflow beyond 2^63 ns, 292 years)


class NoAnswer(Exception):
    """The graph did not answer in time; the text says what was asked."""


def _sentence(text: str) -> str:
    return text[0].upper() + text[1:] + '.'


def build_parser() -> argparse.ArgumentParser:
    """eyerobot-ctl's parser, its commands and their arguments."""
    summary, _, rest = __doc__.partition('\n\n')
    parser = argparse.ArgumentParser(
        prog='eyerobot-ctl',
        description=_sentence(' '.join(summary.split()).removeprefix('`eyerobot-ctl`: ')
                              .rstrip('.')),
        epilog=rest, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--timeout', type=float, default=10.0,
                        help='how long to wait for an answer (default 10 s)')
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    helps = {'enter': 'enter the eye through the trocar (then trace, unless the controller\'s '
             'trace_after_entry is false)',
             **{name: spec.meaning for name, spec in TRIGGERS.items()}}
    for name, text in helps.items():
        sub = commands.add_parser(name, help=text, description=_sentence(text))
        if name in TASKS:
            sub.add_argument('--no-wait', action='store_true',
                             help='return once the controller has accepted it (default: '
                             'wait until it is done, faulted or stopped)')
    text = "the planner plans another shape and serves its samples (its start_path service)"
    shape = commands.add_parser('shape', help=text, description=_sentence(text))
    shape.add_argument('shape', help='square, circle, heart, point or a shape file')
    text = ('switch the delta node\'s source: on, it passes manual moves (eyerobot-jog, the '
            'panel) and holds back path samples; off, the other way round')
    manual = commands.add_parser('manual', help=text, description=_sentence(text))
    manual.add_argument('switch', choices=('on', 'off'),
                        help='on: manual moves pass (source manual); off: path samples pass '
                        '(source planner)')
    text = "print the controller's status: state, index, tip and RCM error, trocar force, text"
    status = commands.add_parser('status', help=text, description=_sentence(text))
    status.add_argument('--follow', action='store_true',
                        help='print every status until Ctrl-C (default: the next one)')
    text = "list, read or set a node's parameters through its parameter services"
    param = commands.add_parser('param', help=text, description=_sentence(text))
    actions = param.add_subparsers(dest='action', required=True, metavar='ACTION')
    for action, extra, text in (
            ('list', (), 'print every parameter of the node: its value, live (takes a new '
             'value at run time) or read-only, what it takes (type, range, unit)'),
            ('get', ('name',), "print one parameter's value"),
            ('set', ('name', 'value'), 'set one parameter (the node checks it; a read-only '
             'one is refused)')):
        sub = actions.add_parser(action, help=text, description=_sentence(text))
        sub.add_argument('node', choices=graph.NODES, metavar='NODE',
                         help=f"the node: {', '.join(graph.NODES)}")
        if 'name' in extra:
            sub.add_argument('name', metavar='NAME', help='the parameter')
        if 'value' in extra:
            sub.add_argument('value', metavar='VALUE', help="the value, read as the "
                             "parameter's type: 1e-5 or -1 for a number, true/false, text as "
                             'it is, [1, 2] for a list')
    return parser


def parse_args(argv):
    parser = build_parser()
    for text in argv:  # a shell passes bytes; Python keeps undecodable ones as surrogates
        try:
            text.encode('utf-8')
        except UnicodeEncodeError:
            parser.error(f'{ascii(text[:SHOWN_CHARACTERS])}: not UTF-8 text')
    args = parser.parse_args(argv)
    if not (math.isfinite(args.timeout) and 0 < args.timeout <= MAX_TIMEOUT_S):
        parser.error(f'--timeout must be > 0 and at most {MAX_TIMEOUT_S:g} s')
    return args


class Ctl:
    def __init__(self, node, timeout_s: float):
        self.node, self.timeout_s = node, timeout_s
        self._clients = {}

    def call(self, srv, name: str, request):
        client = self._clients.get((srv, name))
        if client is None:  # one client per service, however often it is called
            client = self._clients[(srv, name)] = self.node.create_client(srv, name)
        if not wait_for_service(client, self.timeout_s):
            raise NoAnswer(f'no service {name} within {self.timeout_s:g} s')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout_s)
        if not future.done():
            raise NoAnswer(f'{name} did not answer within {self.timeout_s:g} s')
        return future.result()

    def delta_source(self) -> str | None:
        """The delta node's `source` parameter (None: it did not answer)."""
        try:
            values = self.call(GetParameters, f'{graph.node_name("delta")}/get_parameters',
                               GetParameters.Request(names=['source'])).values
        except NoAnswer:
            return None
        return (values[0].string_value or None) if values else None

    def service(self, command: str, shape: str | None = None, wait: bool = False) -> int:
        seen = []
        if wait:  # before the call: the status of the task's start is not missed
            self.node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                          seen.append, graph.qos(graph.CONTROLLER_STATUS))
        if command == 'enter':
            answer = self.call(EnterEye, graph.ENTER_EYE.name, EnterEye.Request())
            ok = answer.accepted
        elif command == 'shape':
            answer = self.call(StartPath, graph.START_PATH.name, StartPath.Request(shape=shape))
            ok = answer.accepted
        else:
            answer = self.call(Trigger, TRIGGERS[command].name, Trigger.Request())
            ok = answer.success
        print(answer.message if ok else f'refused: {answer.message}', flush=True)
        if not ok:
            return REFUSED
        return self._wait_for(command, seen) if wait else DONE

    def _wait_for(self, command: str, seen: list) -> int:
        """Until the task `command` ends: 0 done, 1 faulted, stopped or held off it; a
        progress line (the status) a second meanwhile."""
        running, done = TASKS[command]
        started, printed, heard = False, -math.inf, time.monotonic()
        while True:
            rclpy.spin_once(self.node, timeout_sec=0.1)
            if seen:
                heard = time.monotonic()
            elif time.monotonic() - heard > self.timeout_s:
                raise NoAnswer(f'no status on {graph.CONTROLLER_STATUS.name} for '
                               f'{self.timeout_s:g} s while waiting for {command}')
            for status in seen:
                if running(status):
                    started = True
                    if time.monotonic() - printed >= PROGRESS_PERIOD_S:
                        print(status_line(status), flush=True)
                        printed = time.monotonic()
                elif started:
                    ok = done(status)
                    print(status_line(status) if ok else f'{command} ended: '
                          f'{status_line(status)}', flush=True)
                    return DONE if ok else REFUSED
            seen.clear()

    def status(self, follow: bool) -> int:
        seen, force = [], {}
        self.node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                      seen.append, graph.qos(graph.CONTROLLER_STATUS))

        def on_force(message: WrenchStamped) -> None:  # the realistic simulator's
            f = message.wrench.force
            force['n'] = math.sqrt(f.x * f.x + f.y * f.y + f.z * f.z)

        self.node.create_subscription(WrenchStamped, graph.SIM_TROCAR_FORCE.name, on_force,
                                      graph.qos(graph.SIM_TROCAR_FORCE))
        deadline = time.monotonic() + self.timeout_s
        while not seen:
            if time.monotonic() > deadline:
                raise NoAnswer(f'no status on {graph.CONTROLLER_STATUS.name} within '
                               f'{self.timeout_s:g} s')
            rclpy.spin_once(self.node, timeout_sec=0.1)
        while True:
            for status in seen:
                print(status_line(status, force.get('n')), flush=True)
            if not follow:
                return DONE
            seen.clear()
            rclpy.spin_once(self.node, timeout_sec=0.5)

    def manual(self, on: bool) -> int:
        """The delta node's source: manual moves (on) or path samples (off)."""
        source = graph.MANUAL_SOURCE if on else graph.PLANNER_SOURCE
        if not self._set_parameter('delta', 'source', ros_value(source)):
            return REFUSED
        print('manual moves on: the delta node passes manual moves, no path samples (source '
              'manual)' if on else 'manual moves off: the delta node passes path samples, no '
              'manual moves (source planner)')
        return DONE

    def _parameter_service(self, srv, node: str, suffix: str, request):
        return self.call(srv, f'{graph.node_name(node)}/{suffix}', request)

    def _set_parameter(self, node: str, name: str, value) -> bool:
        """Set one parameter (a ParameterValue): True if taken, False if refused (the
        node's reason printed)."""
        result = self._parameter_service(
            SetParameters, node, 'set_parameters',
            SetParameters.Request(parameters=[Parameter(name=name, value=value)])).results[0]
        if not result.successful:
            print(f'refused: {result.reason}')
        return result.successful

    def _names(self, node: str) -> list[str]:
        return sorted(self._parameter_service(ListParameters, node, 'list_parameters',
                                              ListParameters.Request()).result.names)

    def _describe(self, node: str, names: list[str]) -> list:
        """The parameters' descriptors (empty if one of the names is not declared)."""
        return list(self._parameter_service(DescribeParameters, node, 'describe_parameters',
                                            DescribeParameters.Request(names=names))
                    .descriptors)

    def param(self, action: str, node: str, name: str | None, text: str | None) -> int:
        if action == 'list':
            names = self._names(node)
            values = self._parameter_service(GetParameters, node, 'get_parameters',
                                             GetParameters.Request(names=names)).values
            descriptors = self._describe(node, names)
            rows = [(key, shown(native_value(value)), 'read-only' if d.read_only else 'live',
                     d.additional_constraints)
                    for key, value, d in zip(names, values, descriptors, strict=True)]
            print(f'{node}: each parameter, its value, whether it takes a new value at run '
                  'time (live) or only at start (read-only), what it takes')
            widths = [max((len(row[i]) for row in rows), default=0) for i in range(3)]
            for row in rows:
                print('  '.join(cell.ljust(width) for cell, width in
                                zip(row, [*widths, 0], strict=True)).rstrip())
            return DONE
        if action == 'get':
            value = self._parameter_service(GetParameters, node, 'get_parameters',
                                            GetParameters.Request(names=[name])).values
            if not value or native_value(value[0]) is None:
                print(f'refused: {self._no_parameter(node, name, action, text)}')
                return REFUSED
            print(repr(native_value(value[0])))
            return DONE
        described = self._describe(node, [name])
        if not described:
            print(f'refused: {self._no_parameter(node, name, action, text, closest=True)}')
            return REFUSED
        descriptor = described[0]
        if descriptor.read_only:
            target = name if name in LOOP_WIDE else f'{node}.{name}'  # every node's, once
            print(f'refused: {node} {name} is read-only: it takes a new value only when the '
                  f'node starts (eyerobot-launch --set {target}=VALUE)')
            return REFUSED
        try:
            parsed = parse_value(text, descriptor.type)
        except ValueError as error:
            print(f'eyerobot-ctl: {node} {name}: {error} ({name} takes '
                  f'{descriptor.additional_constraints})', file=sys.stderr)
            return FAILED
        waits = node == 'controller' and name in AT_REST_FIELDS
        seen = []
        if waits:  # the controller says in its status when such a value waits
            self.node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                          seen.append, graph.qos(graph.CONTROLLER_STATUS))
        if not self._set_parameter(node, name, ros_value(parsed)):
            return REFUSED
        print(f'{node} {name} = {parsed!r} ({self._when_taken(seen) if waits else "taken"})')
        return DONE

    def _no_parameter(self, node: str, name: str, action: str, text: str | None,
                      closest: bool = False) -> str:
        """Why `name` is no parameter of `node`, in words: an old name's new one
        (parameters.RENAMED), else the closest name (with `closest`)."""
        names = self._names(node)
        if (rename := renamed(name, names)) is not None:
            value = '' if text is None else f' {as_given(text)}'
            return rename.refusal(f'eyerobot-ctl param {action} {node} {rename.new}{value}')
        known = difflib.get_close_matches(name, names, n=1) if closest else []
        return f'{node} has no parameter {shown(name)}' + \
            (f' (the closest: {known[0]})' if known else '')

    def _when_taken(self, seen: list) -> str:
        """'taken', or the controller's words on the value that waits for its next rest
        (from its status, which it sends on each set)."""
        deadline = time.monotonic() + PENDING_WAIT_S
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.1)
            for status in seen:
                head, marked, tail = status.text.partition(WAITS_FOR_REST)
                if marked:  # '<text>; <values> waits for ...; now TRACKING'
                    return head.rpartition('; ')[2] + marked + tail
            seen.clear()
        return 'taken'


# A parameter value from the shell, read as the parameter's type wants it (YAML 1.1 would
# read 1e-5 as text and -1 as an integer for a float).
_ELEMENTS = {ParameterType.PARAMETER_BOOL_ARRAY: ParameterType.PARAMETER_BOOL,
             ParameterType.PARAMETER_INTEGER_ARRAY: ParameterType.PARAMETER_INTEGER,
             ParameterType.PARAMETER_DOUBLE_ARRAY: ParameterType.PARAMETER_DOUBLE,
             ParameterType.PARAMETER_STRING_ARRAY: ParameterType.PARAMETER_STRING}
_NOUNS = {ParameterType.PARAMETER_BOOL: 'true or false',
          ParameterType.PARAMETER_INTEGER: 'an integer',
          ParameterType.PARAMETER_DOUBLE: 'a number',
          ParameterType.PARAMETER_STRING: 'text'}
_LISTS = {ParameterType.PARAMETER_BOOL: 'a list of true/false values',
          ParameterType.PARAMETER_INTEGER: 'a list of integers',
          ParameterType.PARAMETER_DOUBLE: 'a list of numbers',
          ParameterType.PARAMETER_STRING: 'a list of texts'}


def _element(value, kind: int):
    """One value (text, or a list's element as YAML read it) as a `kind` parameter
    wants it; ValueError if it is none."""
    text = value.strip() if isinstance(value, str) else value
    if kind == ParameterType.PARAMETER_DOUBLE:
        if isinstance(text, bool) or not isinstance(text, int | float | str):
            raise ValueError
        return float(text)  # '1e-5', '-1', '2', 'inf' (refused by the node: not finite)
    if kind == ParameterType.PARAMETER_INTEGER:
        if isinstance(text, bool) or not isinstance(text, int | str):
            raise ValueError
        number = int(text)
        if ros_value(number) is None:
            raise ValueError
        return number
    if kind == ParameterType.PARAMETER_BOOL:
        if isinstance(text, bool):
            return text
        if isinstance(text, str) and text.lower() in ('true', 'false'):
            return text.lower() == 'true'
        raise ValueError
    if isinstance(value, str):
        return value
    raise ValueError


def parse_value(text: str, kind: int):
    """`text` as a value of a parameter of type `kind` (rcl_interfaces ParameterType);
    ValueError with one line saying why it is none."""
    element = _ELEMENTS.get(kind)
    if element is None and kind in _NOUNS:
        try:
            return _element(text, kind)
        except (ValueError, OverflowError):
            raise ValueError(f'{shown(text)} is not {_NOUNS[kind]}') from None
    if element is None:  # a type eyerobot's nodes do not declare: as YAML
        try:
            return load_yaml(text)
        except YAML_ERRORS:
            return text
    try:
        values = load_yaml(text)
    except YAML_ERRORS:
        values = None
    if not isinstance(values, list) or not values:
        raise ValueError(f'{shown(text)} is not {_LISTS[element]}, e.g. [1.0, 2.0]')
    try:
        return [_element(value, element) for value in values]
    except (ValueError, OverflowError):
        raise ValueError(f'{shown(text)} is not {_LISTS[element]}') from None


def status_line(status: ControllerStatus, force_n: float | None = None) -> str:
    """One line: state (and why, by its fault code's name, when faulted or held for
    safety), index, tip and RCM error [um], trocar force [mN] (if the simulator gives
    one), the controller's text."""
    error = 'n/a' if not math.isfinite(status.tip_error) else f'{status.tip_error / UM:.3f}'
    force = '' if force_n is None else f'  trocar force {force_n * 1e3:.3f} mN'
    state = state_name(status.state)
    if status.fault_code != ControllerStatus.FAULT_NONE:
        state = f'{state} {fault_name(status.fault_code)}'
    return (f'{state:<9} index {status.index:<5} tip error {error} um  '
            f'RCM error {status.rcm_error / UM:.3f} um{force}  {status.text}')


def run(ctl: Ctl, args) -> int:
    """Carry out the parsed command `args` with `ctl`; the exit code."""
    try:
        if args.command == 'status':
            return ctl.status(args.follow)
        if args.command == 'manual':
            return ctl.manual(args.switch == 'on')
        if args.command == 'param':
            return ctl.param(args.action, args.node, getattr(args, 'name', None),
                             getattr(args, 'value', None))
        return ctl.service(args.command, getattr(args, 'shape', None),
                           wait=args.command in TASKS and not args.no_wait)
    except NoAnswer as error:
        print(f'eyerobot-ctl: {error} (is the graph running, on ROS_DOMAIN_ID this shell '
              'uses?)', file=sys.stderr)
        return FAILED


@quiet_on_closed_pipe
def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init()  # its Ctrl-C handler shuts the context down: every wait then ends
    node = None
    try:
        node = rclpy.create_node('ctl')
        return run(Ctl(node, args.timeout), args)
    except (KeyboardInterrupt, ExternalShutdownException):
        return DONE
    except Exception:
        if not rclpy.ok():  # Ctrl-C shut the context down: a wait or a message being
            return DONE     # converted when it came fails with rclpy's error
        raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
