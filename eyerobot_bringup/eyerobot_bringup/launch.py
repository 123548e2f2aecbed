"""The launcher (`eyerobot-launch`): the whole graph from one command, as separate processes.

The nodes' parameters come from one params file (default `config/eyerobot.yaml` of this
package) with `--set NODE.NAME=VALUE` changes on top, checked against the nodes' tables
before any node starts and merged into the run's `params.yaml`, which every node reads
with `--ros-args --params-file`. Each node's output goes to `logs/<node>.log` and the
terminal. Ctrl-C or SIGTERM stops every node, the recorder last; a node that dies stops
the others. The guide: docs/guides/operating.md, "Launching the graph".
"""

import argparse
import difflib
import functools
import importlib
import importlib.util
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import yaml

from eyerobot_common import access
from eyerobot_common.cli import YAML_ERRORS, discard_stdout, load_yaml, quiet_on_closed_pipe
from eyerobot_common.graph import node_name
from eyerobot_common.parameters import as_given, renamed, shown
from eyerobot_common.schema import LOOP_WIDE, beside

LAST_WORDS = 15
STOP_TIMEOUT_S = 10.0
ALL_NODES = '/**'
ROS_KEY = 'ros__parameters'
# rclpy's own parameters, on every node.
ROS_OWN = {'use_sim_time': bool, 'start_type_description_service': bool}


@dataclass(frozen=True)
class NodeSpec:
    """A node the launcher can start: its short name, console script, full node name,
    and the module whose PARAMETERS table it declares."""

    name: str
    script: str
    node: str
    module: str

    @property
    def table(self):
        """The node's parameters, read from its schema file beside its module (the file the
        node declares them from), without importing the node."""
        return _schema_table(self.module, self.name)


@functools.cache
def _schema_table(module: str, node: str):
    return beside(importlib.util.find_spec(module).origin, node)


NODES = {spec.name: spec for spec in (
    NodeSpec('sim', 'eyerobot-sim', node_name('sim'), 'eyerobot_sim.sim_node'),
    NodeSpec('planner', 'eyerobot-planner', node_name('planner'),
             'eyerobot_planner.planner_node'),
    NodeSpec('delta', 'eyerobot-delta', node_name('delta'), 'eyerobot_control.delta_node'),
    NodeSpec('controller', 'eyerobot-controller', node_name('controller'),
             'eyerobot_control.controller_node'),
    NodeSpec('viz', 'eyerobot-viz', node_name('viz'), 'eyerobot_viz.viz_node'),
    NodeSpec('recorder', 'eyerobot-record', node_name('recorder'),
             'eyerobot_recording.recorder'),
    NodeSpec('foxglove_bridge', 'eyerobot-foxglove', node_name('foxglove_bridge'),
             'eyerobot_foxglove.bridge_node'),
    NodeSpec('panel', 'eyerobot-panel', node_name('panel'), 'eyerobot_panel.panel_node'),
)}
GRAPH = ('sim', 'planner', 'delta', 'controller', 'viz')  # the nodes always started
# Stopped in this order: the commands' source first, the recorder last (it hears all).
STOP_ORDER = ('panel', 'foxglove_bridge', 'controller', 'delta', 'planner', 'viz', 'sim',
              'recorder')


class LaunchError(ValueError):
    """Something the launcher refuses before it starts a node, with the reason."""


def default_params_file() -> Path:
    """config/eyerobot.yaml, from the installed share directory (or the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        installed = Path(get_package_share_directory('eyerobot_bringup')) / 'config' / \
            'eyerobot.yaml'
        if installed.is_file():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    return Path(__file__).resolve().parents[1] / 'config' / 'eyerobot.yaml'


# Parameters ---------------------------------------------------------------------------
def load_params(path: Path) -> dict[str, dict]:
    """The sections of a params file, {node or '/**': {name: value}}, checked."""
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as error:
        raise LaunchError(f'params file {path}: {error.strerror or error}') from None
    except UnicodeDecodeError as error:
        raise LaunchError(f'params file {path}: not UTF-8 text (byte {error.start})') from None
    try:
        data = load_yaml(text)
    except YAML_ERRORS as error:
        reason = 'nested too deeply' if isinstance(error, RecursionError) else \
            ' '.join(str(error).split())
        raise LaunchError(f'params file {path}: not valid YAML ({reason})') from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise LaunchError(f'params file {path}: expected sections `<node>:` or `/**:`, '
                          f'got {type(data).__name__}')
    sections = {}
    for key, section in data.items():
        if not isinstance(section, dict) or set(section) != {ROS_KEY} or \
                not isinstance(section[ROS_KEY], dict):
            raise LaunchError(f'params file {path}: section {shown(key)} must hold exactly '
                              f'`{ROS_KEY}:` with the parameters under it')
        sections[str(key)] = dict(section[ROS_KEY])
    check_params(sections, str(path))
    return sections


def _node_by_full_name(full: str) -> NodeSpec | None:
    return next((spec for spec in NODES.values() if spec.node == full), None)


def check_params(sections: dict[str, dict], where: str) -> None:
    """Each section names a node of the graph (or `/**`), each name a parameter of that
    node (of some node, for `/**`; an old name is refused with its new one), each value
    one its table allows."""
    for key, values in sections.items():
        if key == ALL_NODES:
            specs = list(NODES.values())
        else:
            spec = _node_by_full_name(key)
            if spec is None:
                raise LaunchError(f'{where}: unknown node {shown(key)}; the nodes are '
                                  f'{[s.node for s in NODES.values()]} (or {ALL_NODES!r})')
            specs = [spec]
        for name, value in values.items():
            if name in ROS_OWN:
                if not isinstance(value, ROS_OWN[name]):
                    raise LaunchError(f'{where}: {key} {name}: {shown(value)} is not a '
                                      f'{ROS_OWN[name].__name__}')
                continue
            # An old name (parameters.RENAMED) on any node it reaches: its new one.
            for spec in specs:
                if (rename := renamed(name, (p.name for p in spec.table))) is not None:
                    raise LaunchError(f'{where}: ' + rename.refusal(
                        f'{rename.new}: {as_given(value)}' + (
                            f' under {ALL_NODES}' if rename.new in LOOP_WIDE else '')))
            if name in LOOP_WIDE and key != ALL_NODES:
                raise LaunchError(f'{where}: {key} {name}: loop-wide, set once for every node '
                                  f'(under {ALL_NODES}; eyerobot-launch --set '
                                  f'{name}={as_given(value)})')
            params = [p for spec in specs for p in spec.table if p.name == name]
            if not params:
                raise LaunchError(f'{where}: {key} has no parameter {shown(name)}')
            for param in params:
                try:
                    param.check(value)
                except ValueError as error:
                    raise LaunchError(f'{where}: {key}: {error}') from None


def _setting(sections: dict[str, dict], node: str, name: str):
    """A node's parameter as the sections give it (its own section first), else its
    table's default."""
    return node_values(sections, node)[name]


def node_values(sections: dict[str, dict], node: str) -> dict:
    """Every parameter of `node` (a short name) by name: as its own section gives it,
    else as `/**` does, else its table's default."""
    spec = NODES[node]
    given = {**sections.get(ALL_NODES, {}), **sections.get(spec.node, {})}
    return {p.name: given.get(p.name, p.default) for p in spec.table}


def apply_changes(sections: dict[str, dict], changes: list[str]) -> dict[str, dict]:
    """`NODE.NAME=VALUE` changes (NODE: a short name such as `controller`; VALUE read
    as YAML: 0.002, true, [1.0, 2.0], text), and `NAME=VALUE` of a loop-wide setting
    (LOOP_WIDE: every node's), on top of the sections, checked."""
    merged = {key: dict(values) for key, values in sections.items()}
    for change in changes:
        target, equals, text = change.partition('=')
        node, dot, name = target.partition('.')
        if equals and not dot and target in LOOP_WIDE:
            merged.setdefault(ALL_NODES, {})[target] = _yaml_value(text)
            continue
        if not equals or not dot or not name:
            raise LaunchError(f'--set {change!r}: expected NODE.NAME=VALUE, for example '
                              'controller.max_tip_speed_mps=0.0005, or a loop-wide NAME=VALUE '
                              f"({', '.join(LOOP_WIDE)})")
        if name in LOOP_WIDE and node in NODES:
            raise LaunchError(f'--set {change!r}: {name} is loop-wide, set once for every '
                              f'node: --set {name}={as_given(text)}')
        if node not in NODES:
            closest = difflib.get_close_matches(node, NODES, n=1, cutoff=0.5)
            hint = f'; did you mean {closest[0]!r}?' if closest else ''
            raise LaunchError(f'--set {change!r}: unknown node {node!r}{hint} (the nodes: '
                              f"{', '.join(NODES)})")
        rename = renamed(name, (p.name for p in NODES[node].table))
        if rename is not None:
            target = rename.new if rename.new in LOOP_WIDE else f'{node}.{rename.new}'
            raise LaunchError(f'--set {change!r}: ' + rename.refusal(
                f'--set {target}={as_given(text)}'))
        merged.setdefault(NODES[node].node, {})[name] = _yaml_value(text)
    check_params(merged, '--set')
    return merged


def _yaml_value(text: str):
    """A --set value as YAML reads it (0.002, true, [1.0, 2.0]), else the text itself."""
    try:
        return load_yaml(text) if text.strip() else ''
    except YAML_ERRORS:
        return text


def write_params(sections: dict[str, dict], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump({key: {ROS_KEY: values} for key, values in
                                    sections.items()}, sort_keys=False), encoding='utf-8')
    return path


# Processes ----------------------------------------------------------------------------
class Launcher:
    """The node processes, each reading `params_file`, its output in `logs/<name>.log`
    (and, with `echo`, on our stdout prefixed `[name]`); stopped in STOP_ORDER."""

    def __init__(self, names, params_file: Path, logs: Path, echo: bool = False,
                 env: dict | None = None):
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self._threads = []
        self._print_lock = threading.Lock()
        self.echo = echo  # on our stdout, until its reader goes
        bin_dir = Path(sys.executable).parent
        logs.mkdir(parents=True, exist_ok=True)
        # The recorder first, so that it hears everything from the start.
        ordered = sorted(names, key=lambda n: n != 'recorder')
        try:
            self._start(ordered, bin_dir, params_file, logs, env)
        except BaseException:  # Ctrl-C (KeyboardInterrupt) half-way: none left running
            self.stop()
            raise

    def _start(self, ordered, bin_dir, params_file, logs, env) -> None:
        for name in ordered:
            spec = NODES[name]
            script = bin_dir / spec.script
            if not script.is_file():
                raise LaunchError(f'{spec.script} is not installed in {bin_dir} '
                                  '(run make setup)')
            self.logs[name] = logs / f'{name}.log'
            command = [sys.executable, str(script), '--ros-args', '--params-file',
                       str(params_file)]
            log = open(self.logs[name], 'w', encoding='utf-8')
            if self.echo:
                proc = subprocess.Popen(command, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        env=env, text=True, bufsize=1,
                                        preexec_fn=_ignore_sigint)
                thread = threading.Thread(target=self._copy, args=(name, proc.stdout, log),
                                          daemon=True)
                thread.start()
                self._threads.append(thread)
            else:
                proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, env=env,
                                        preexec_fn=_ignore_sigint)
                log.close()
            self.procs[name] = proc

    def _copy(self, name: str, stream, log) -> None:
        width = max(len(n) for n in NODES)
        with log:
            for line in stream:
                log.write(line)
                log.flush()
                if not self.echo:
                    continue
                with self._print_lock:
                    try:
                        print(f'[{name:<{width}}] {line}', end='', flush=True)
                    except BrokenPipeError:  # `eyerobot-launch | head`: the logs go on
                        self.echo = False
                        discard_stdout()

    def dead(self) -> str | None:
        """The first node that has exited, or None."""
        return next((name for name, proc in self.procs.items() if proc.poll() is not None),
                    None)

    def last_words(self, name: str) -> str:
        lines = self.logs[name].read_text(errors='replace').splitlines()
        return '\n'.join(f'  {name}> {line}' for line in lines[-LAST_WORDS:])

    def stop(self) -> None:
        """SIGTERM to each node still running (rclpy's clean shutdown; a node still
        importing just ends), SIGKILL after STOP_TIMEOUT_S; the recorder last."""
        for name in sorted(self.procs, key=lambda n: STOP_ORDER.index(n)):
            proc = self.procs[name]
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for thread in self._threads:
            thread.join(timeout=2.0)


def _ignore_sigint() -> None:
    """In a node process before it runs: a terminal's Ctrl-C reaches the whole process
    group, and a node still importing would die of it with a traceback. Ignored until
    rclpy.init installs rclpy's own handler (which it does also over an ignored
    SIGINT); the launcher stops the nodes with SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exited with code {code}'


# The operator's views started on request (an option each, for the launcher and the demo):
# the node, its option, its default port, what it serves there.
VIEWS = (('foxglove_bridge', 'foxglove', 8765, 'the Foxglove bridge on ws://127.0.0.1:PORT'),
         ('panel', 'panel', 8080, 'the web panel on http://127.0.0.1:PORT/'))


def add_view_options(parser) -> None:
    """--foxglove [PORT], --foxglove-control and --panel [PORT]."""
    for _, option, port, what in VIEWS:
        parser.add_argument(f'--{option}', type=int, nargs='?', const=port, default=None,
                            metavar='PORT', help=f'also start {what} (default {port})')
    parser.add_argument('--foxglove-control', action='store_true',
                        help='let Foxglove clients command the graph (services, parameter '
                        "sets, manual deltas), each once it has given the run's token; "
                        'starts the bridge if --foxglove is not given (default: the bridge '
                        'is read-only)')


def view_nodes(args) -> tuple[list[str], list[str]]:
    """The views asked for by add_view_options' options: (their nodes, their
    parameter changes)."""
    ports = {name: getattr(args, option) for name, option, _, _ in VIEWS}
    if args.foxglove_control and ports['foxglove_bridge'] is None:
        ports['foxglove_bridge'] = next(port for name, _, port, _ in VIEWS
                                        if name == 'foxglove_bridge')
    asked = [(name, port) for name, port in ports.items() if port is not None]
    changes = [f'{name}.port={port}' for name, port in asked]
    if args.foxglove_control:
        changes.append('foxglove_bridge.allow_control=true')
    return [name for name, _ in asked], changes


def check_ports(names, sections: dict[str, dict]) -> None:
    """The servers' ports are free (a LaunchError names the one that is not): found
    before any node starts, not when the server's node dies of it."""
    for name, option, _, _ in (view for view in VIEWS if view[0] in names):
        host, port = _setting(sections, name, 'host'), _setting(sections, name, 'port')
        if not port:
            continue  # any free port
        family = socket.AF_INET6 if ':' in host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the servers
            try:
                probe.bind((host.strip('[]'), port))
            except OSError as error:
                raise LaunchError(f'{name}.port {port}: cannot listen on {host}:{port}: '
                                  f'{error.strerror or error} (another server there? '
                                  f'--{option} PORT for another)') from None


def server_access(names, sections: dict[str, dict], environ=os.environ
                  ) -> tuple[dict | None, list[str]]:
    """The run's token for the servers started that can command the graph (the panel;
    the bridge with allow_control), checked against where they listen: (the nodes'
    environment with it, or None where no server needs it; a line to show per server,
    its address with what a client needs)."""
    from eyerobot_foxglove.bridge_node import CONTROL_TOKEN, check_control_token
    control = 'foxglove_bridge' in names and \
        _setting(sections, 'foxglove_bridge', 'allow_control')
    commanding = 'panel' in names or control
    try:
        token = access.run_token(environ) if commanding else None
        if 'panel' in names:
            access.check_binding(_setting(sections, 'panel', 'host'), token,
                                 'the panel (panel.host)')
        if control:
            check_control_token(token, 'the Foxglove bridge with control')
    except access.AccessError as error:
        raise LaunchError(str(error)) from None
    lines = []
    for name in (view[0] for view in VIEWS if view[0] in names):
        host, port = _setting(sections, name, 'host'), _setting(sections, name, 'port')
        where = f'{access.url_host(host)}:{port}' if port else \
            f'{access.url_host(host)}:<the port its log names>'
        if name == 'panel':
            query = '' if token is None else f'?token={token}'
            lines.append(f'the web panel: http://{where}/{query}')
        elif control:
            lines.append(f'the Foxglove bridge: ws://{where}; to command, set its parameter '
                         f'{CONTROL_TOKEN} to {token}')
        else:
            lines.append(f'the Foxglove bridge: ws://{where} (read-only; --foxglove-control '
                         'to command)')
    if not commanding:
        return None, lines
    return {**environ, access.TOKEN_ENV: token or ''}, lines


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog='eyerobot-launch', description='Start the eyerobot graph (sim, planner, delta, '
        'controller, viz; optionally the recorder and the Foxglove bridge) as separate '
        'processes, with the parameters of one params file; Ctrl-C stops them all. Exit codes: '
        '0 stopped by Ctrl-C or SIGTERM, 1 a node died (named, with its last lines), 2 bad '
        'arguments or parameters (nothing started).')
    parser.add_argument('--params-file', type=Path, default=None, metavar='FILE',
                        help='the nodes\' parameters, ROS 2 --params-file format (default: '
                        'the packaged config/eyerobot.yaml)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.NAME=VALUE',
                        help=f'change one parameter (NODE one of {", ".join(NODES)}), or a '
                        f'loop-wide one, every node\'s, as NAME=VALUE ({", ".join(LOOP_WIDE)}); '
                        'may be repeated (default: none)')
    parser.add_argument('--manual', action='store_true',
                        help='manual control: the delta node passes jogs (delta.source='
                        'manual) and the entry does not go on to trace '
                        '(controller.trace_after_entry=false); default: trace the path')
    parser.add_argument('--record', action='store_true',
                        help='also record every topic to OUT/bag (default: no recorder)')
    add_view_options(parser)
    parser.add_argument('--out', type=Path, default=None, metavar='DIR',
                        help='the run\'s directory: params.yaml, logs/, bag/ (default: '
                        'runs/launch-<date-time>)')
    add_run_id_option(parser)
    return parser.parse_args(argv)


def add_run_id_option(parser) -> None:
    parser.add_argument('--run-id', default=None, metavar='ID',
                        help="the run's identity, which every node checks (eyerobot_common."
                        'runs): give the same one to the part of a run on each machine '
                        '(default: a new one)')


def with_run_id(sections: dict[str, dict], run_id: str | None) -> tuple[dict[str, dict], str]:
    """The sections with the run's identity for every node ('/**' run_id: `run_id`, or a
    new one), and the identity."""
    from eyerobot_common.runs import RUN_ID, new_run_id
    run_id = new_run_id() if run_id is None else run_id
    try:
        RUN_ID.check(run_id)
    except ValueError as error:
        raise LaunchError(f'--run-id: {error}') from None
    sections = {key: dict(values) for key, values in sections.items()}
    sections.setdefault(ALL_NODES, {})[RUN_ID.name] = run_id
    return sections, run_id


def prepare(args) -> tuple[list[str], dict[str, dict], Path]:
    """The nodes to start, their checked parameters and the run's directory."""
    sections = load_params(args.params_file or default_params_file())
    out = args.out or Path('runs') / datetime.now().strftime('launch-%Y%m%d-%H%M%S')
    names = list(GRAPH)
    changes = ['delta.source=manual', 'controller.trace_after_entry=false'] \
        if args.manual else []
    changes += args.set  # after --manual's: the user's own win
    if args.record:
        names.append('recorder')
        changes.append(f'recorder.output={json.dumps(str((out / "bag").resolve()))}')
    views, view_changes = view_nodes(args)
    names += views
    sections = apply_changes(sections, changes + view_changes)
    sections, _ = with_run_id(sections, args.run_id)
    check_nodes(sections)
    if out.exists() and not out.is_dir():
        raise LaunchError(f'--out {out}: exists and is not a directory')
    if args.record and (out / 'bag').exists():
        raise LaunchError(f'--out {out}: {out / "bag"} exists; choose a new directory')
    return names, sections, out


def check_nodes(sections: dict[str, dict]) -> None:
    """What a node would refuse at its start, found before any node starts (a
    LaunchError says what): the planner's plan as the planner makes it (the shape read,
    placed in the scene, reachable with the needle through the trocar), the simulator's
    injected faults."""
    from eyerobot_kinematics import load_scene
    from eyerobot_planner.planner_node import PLAN_PARAMETERS, plan_request
    from eyerobot_sim.faults import parse_faults
    try:
        scene = load_scene(_setting(sections, 'planner', 'scene_file') or None)
        plan_request({p.name: _setting(sections, 'planner', p.name)
                      for p in PLAN_PARAMETERS}).plan(scene)
    except (ValueError, TypeError) as error:  # one line: the first refused sample's reason
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        raise LaunchError(f'the planner: {" ".join(lines[:2])}') from None
    try:
        parse_faults(_setting(sections, 'sim', 'faults'))
    except ValueError as error:
        raise LaunchError(f'sim.faults: {error}') from None


def _terminate(*_) -> None:
    raise KeyboardInterrupt  # SIGTERM stops the graph as Ctrl-C does


@quiet_on_closed_pipe
def main(argv=None) -> int:
    # Ctrl-C and SIGTERM stop the graph, also when this process was started with SIGINT
    # ignored (a background job of a shell passes that on; Python keeps it).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminate)
    args = parse_args(argv)
    try:
        names, sections, out = prepare(args)
        check_ports(names, sections)
        env, view_lines = server_access(names, sections)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise LaunchError(f'--out {out}: cannot make it: {error.strerror or error}'
                              ) from None
        params_file = write_params(sections, out / 'params.yaml')
        launcher = Launcher(names, params_file, out / 'logs', echo=True, env=env)
    except (LaunchError, OSError) as error:
        print(f'eyerobot-launch: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C (or SIGTERM) before every node was started:
        print('[launch] stopped before every node was started', flush=True)  # none runs
        return 0
    print(f'[launch] {", ".join(names)} started; parameters {params_file}; '
          f'ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", "0")}; run '
          f'{sections[ALL_NODES]["run_id"]}; Ctrl-C stops them',
          flush=True)
    for line in view_lines:
        print(f'[launch] {line}', flush=True)
    code = 0
    try:
        while (name := launcher.dead()) is None:
            time.sleep(0.2)
        proc = launcher.procs[name]
        time.sleep(0.3)  # its last lines reach the log
        print(f'[launch] {name} {describe_exit(proc.returncode)}; stopping the others. '
              f'Its last lines:\n{launcher.last_words(name)}', flush=True)
        code = 1
    except KeyboardInterrupt:
        print('[launch] stopping', flush=True)
    finally:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: let us finish
            launcher.stop()
        finally:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    print(f'[launch] stopped; logs in {out / "logs"}' +
          (f', bag in {out / "bag"}' if 'recorder' in names else ''), flush=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
