"""`eyerobot-demo`: the main job. Enter the eye through the trocar, trace a shape,
record everything to a bag, and report how well it went.

Starts the graph as separate processes (eyerobot_bringup.launch), enters the eye and
traces the planner's path, then writes into --out the bag, report.json, plot.png,
scene.png and logs/, and judges the run against its limits (--max-*). With --compare it
does this once per control law (eyerobot_bringup.compare). Everything is checked before
any node starts. The guide: docs/getting-started.md.
"""

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_common.schema import shared
from eyerobot_control import laws
from eyerobot_control.control import RCM
from eyerobot_kinematics import default_scene, load_scene
from eyerobot_sim.simulator import FIDELITIES, REALISTIC

from .launch import (
    GRAPH,
    NODES,
    Launcher,
    LaunchError,
    add_run_id_option,
    add_view_options,
    apply_changes,
    check_nodes,
    check_ports,
    default_params_file,
    describe_exit,
    load_params,
    server_access,
    view_nodes,
    with_run_id,
    write_params,
)

UM = 1e-6
MM = 1e-3
CONTROL_PERIOD = shared('control_period_s')  # the loop-wide setting's range and default
STARTUP_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0
LAST_WORDS = 15  # log lines shown of a process that died
DEMO_INSERTION_SPEED_MPS = 0.003  # 0.6 of L5's 5 mm/s: as fast as the piezo follows
# With --noise-um the controller low-passes its measurement this much [s]: a reading
# noisy by 1 um per actuator moves the tip by about 3 um, above the 1 um reach tolerance.
NOISY_FILTER_S = 0.05
HOLD_GIVE_UP_S = 10.0  # a hold this long (wall clock) ends the run
# The run's limits, the defaults of --max-*: the tip within the reach tolerance (1 um,
# the mission's micrometre accuracy), the needle line within 5 um of the RCM (assumed)
# and the trocar force under 7.5 mN (assumed: a safe load on the sclera).
MAX_TIP_ERROR_UM, MAX_RCM_ERROR_UM, MAX_TROCAR_FORCE_MN = 1.0, 5.0, 7.5
# What the rcm law cannot beat, each a looser tip limit, about twice the heart's tip max
# under it (docs/getting-started.md): PyBullet's motors trail their targets (--fidelity
# dynamic), the wall clock's late periods (--realtime) and the sensors' noise, which the
# filtered measurement still passes on (--noise-um: the limit 1 um + 2 sigma).
DYNAMIC_TIP_UM, REALTIME_TIP_UM, NOISE_SIGMAS = 3.0, 6.0, 2.0
# A law that does not hold the needle through the RCM (the seed's two) levers it on the
# trocar, which bends it (docs/architecture.md); with the trocar limit on it stops at the
# entry's end, so for it nothing is judged.
SEED_LAWS = ('jacobian', 'delta_ik')
LIMIT_OPTIONS = (('max_tip_error_um', 'tip error max', 'um'),
                 ('max_rcm_error_um', 'RCM error max', 'um'),
                 ('max_trocar_force_mn', 'trocar force max', 'mN'))
INTERRUPTED = 130  # the shell's code for a run ended by SIGINT
RECORDER_MATCH_S = 0.5  # [s] wall, for the publishers to match the recorder


class _OldLawOption(argparse.Action):
    """--mode, the old name of --law: taken as --law, with a line on stderr saying so."""

    def __call__(self, parser, namespace, value, option_string=None):
        print(f'{parser.prog}: {option_string} is now --law (taking --law {value})',
              file=sys.stderr)
        setattr(namespace, self.dest, value)


def parse_args(argv):
    names = laws.law_names()  # the entry points' laws, and any registered in this process
    parser = argparse.ArgumentParser(
        prog='eyerobot-demo', description='Enter the eye through the trocar, trace a shape, '
        'record everything to a bag and report how well it went (report.json, plot.png, '
        'scene.png). Exit codes: 0 done within the limits, 1 failed or beyond a limit, 2 bad '
        'arguments (nothing started), 130 interrupted (the report of what ran is written).')
    parser.add_argument('--shape', default='heart',
                        help='square, circle, heart, or a shape file (default: heart)')
    parser.add_argument('--scale', type=float, default=None, metavar='MM',
                        help="the size of one shape unit [mm] (default: the scene's, 1.5 mm: "
                        'the built-in shapes 3 mm wide)')
    parser.add_argument('--law', default=RCM, choices=names,
                        help=f"the control law: {', '.join(names)} (default {RCM}; a law of "
                        'your own: docs/guides/control.md)')
    parser.add_argument('--mode', dest='law', choices=names, action=_OldLawOption,
                        help=argparse.SUPPRESS)  # the old name of --law
    parser.add_argument('--fidelity', default=REALISTIC, choices=FIDELITIES,
                        help="the simulator's physics, docs/physics.md (default: realistic)")
    parser.add_argument('--compare', action='store_true',
                        help='trace the shape with every control law (rcm, jacobian at three '
                        'gains, delta_ik) and compare them: compare.md, .json, .png')
    parser.add_argument('--laws', default=None,
                        help='with --compare: these laws, comma-separated, an installed plug-in '
                        "too (default: this package's five: rcm, jacobian at three gains, "
                        'delta_ik)',
                        metavar='LAW,...')
    parser.add_argument('--realtime', action='store_true',
                        help='step the simulator on the wall clock (default: lockstep)')
    parser.add_argument('--gui', action='store_true', help='open the PyBullet window')
    add_view_options(parser)  # --foxglove [PORT], --panel [PORT]: to watch the run
    parser.add_argument('--keep-up', action='store_true',
                        help='after the run, keep the graph and its views (--panel, '
                        '--foxglove) up until Ctrl-C, then write the report (default: stop '
                        'at the end of the run)')
    add_run_id_option(parser)
    parser.add_argument('--noise-um', type=float, default=0.0, metavar='UM',
                        help='sensor noise sigma per linear actuator [um] (default 0: none)')
    parser.add_argument('--out', type=Path, default=None, metavar='DIR',
                        help='output directory, new or empty (default: runs/<date-time>)')
    parser.add_argument('--scene', default='', metavar='FILE',
                        help='scene file (default: the packaged scene)')
    parser.add_argument('--control-period', type=float, default=CONTROL_PERIOD.default,
                        metavar='S', help='simulated time per control period [s] (default '
                        f'{CONTROL_PERIOD.default * 1e3:g} ms, the loop-wide control_period_s)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.NAME=VALUE',
                        help=f'change one parameter on top of the demo\'s (NODE one of '
                        f'{", ".join(NODES)}, or a loop-wide NAME=VALUE), as eyerobot-launch '
                        'does; may be repeated (default: none)')
    parser.add_argument('--without', action='append', default=[], choices=GRAPH,
                        metavar='NODE', help='do not start NODE (one of '
                        f'{", ".join(GRAPH)}) here: it runs on another machine, with the '
                        'same ROS_DOMAIN_ID (docs/guides/operating.md, "Several machines"); '
                        'may be repeated (default: start them all)')
    parser.add_argument('--timeout', type=float, default=600.0, metavar='S',
                        help='give up after this long (wall clock) [s] (default 600 s)')
    for option, default, what in (
            ('--max-tip-error-um', f'{MAX_TIP_ERROR_UM:g}; looser for --fidelity dynamic, '
             '--realtime and --noise-um, as the run says', 'tip error max'),
            ('--max-rcm-error-um', f'{MAX_RCM_ERROR_UM:g}', 'RCM error max'),
            ('--max-trocar-force-mn', f'{MAX_TROCAR_FORCE_MN:g}, the controller stopping '
             'beyond it', 'trocar force max')):
        parser.add_argument(option, type=float, default=None, metavar='LIMIT',
                            help=f'the run fails (exit 1) if its {what} is larger (default '
                            f'{default}; for the seed\'s laws jacobian and delta_ik none; '
                            'not with --compare)')
    args = parser.parse_args(argv)
    for limit, _, _ in LIMIT_OPTIONS:
        value = getattr(args, limit)
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"--{limit.replace('_', '-')} must be > 0")
    if not (math.isfinite(args.noise_um) and args.noise_um >= 0):
        parser.error('--noise-um must be >= 0')
    if (problem := CONTROL_PERIOD.problem(args.control_period)) is not None:
        parser.error(f'--control-period {args.control_period:g}: {problem}')
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        parser.error('--timeout must be > 0')
    if args.laws is not None:
        from .compare import LAW_NAMES
        if not args.compare:
            parser.error('--laws needs --compare')
        unknown = [n for n in args.laws.split(',') if n not in LAW_NAMES]
        if unknown or not args.laws:
            parser.error(f"--laws takes some of {', '.join(LAW_NAMES)}; got {args.laws!r}")
    if args.out is None:
        args.out = Path('runs') / datetime.now().strftime('%Y%m%d-%H%M%S')
    return args


def _yaml_float(value: float) -> str:
    """A float as YAML reads it back as one: '1.0e-07' (YAML takes Python's '1e-07',
    which has no dot, for a string, and the parameter check refused it)."""
    text = repr(float(value))
    return text.replace('e', '.0e') if 'e' in text and '.' not in text else text


def demo_changes(args, bag: Path) -> list[str]:
    """The demo's options as the launcher's parameter changes (NODE.NAME=VALUE) on top
    of the default params file."""
    noise = _yaml_float(args.noise_um * UM)
    lockstep = not args.realtime
    changes = [f'control_period_s={args.control_period}', f'sim.fidelity={args.fidelity}',
               f"timing={'lockstep' if lockstep else 'realtime'}",
               f'sim.gui={str(args.gui).lower()}',
               f'sim.sensor_noise_std=[{noise}, {noise}, {noise}, {noise}, {noise}, 0.0]',
               # In lockstep the planner and the views stamp in sim time: one time base.
               f'planner.shape={json.dumps(args.shape)}',
               *([] if args.scale is None else
                 [f'planner.scale_m={_yaml_float(args.scale * MM)}']),
               f'planner.use_sim_time={str(lockstep).lower()}',
               f'viz.use_sim_time={str(lockstep).lower()}', 'delta.source=planner',
               f'controller.law={args.law}',
               f'controller.insertion_speed_mps={DEMO_INSERTION_SPEED_MPS}',
               # Unattended: a hold on state late for a moment (a loaded machine stalls the
               # lockstep loop; nothing moves meanwhile) passes when the state is back.
               'controller.resume_on_fresh_state=true',
               f'recorder.output={json.dumps(str(bag.resolve()))}']
    if args.noise_um > 0:
        changes.append(f'controller.measurement_filter_s={NOISY_FILTER_S}')
    if args.scene:
        changes += [f'{node}.scene_file={json.dumps(str(Path(args.scene).resolve()))}'
                    for node in ('sim', 'planner', 'delta', 'controller', 'viz')]
    return changes + view_nodes(args)[1] + args.set  # the user's own last: they win


def progress_line(state: str, reached: int, total: int, elapsed: float) -> str:
    width = 30
    done = int(width * reached / total) if total else 0
    return (f'\r[{"#" * done}{"." * (width - done)}] {reached}/{total} samples  '
            f'{state:<9} {elapsed:6.1f} s')


class _ForeignRun(Exception):
    """Another run on the domain (eyerobot_common.runs): the run ends at once."""


def run_graph(args, children, seen: dict | None = None, run_id: str = '') -> tuple[bool, str]:
    """Drive the run over ROS: wait for the nodes, enter, watch. (success, message);
    `seen['status']`: the controller's last status message. Another run heard on the
    domain (run_id not `run_id`) ends it at once, with the reason."""
    import rclpy
    from nav_msgs.msg import Path as PathMessage
    from rclpy.signals import SignalHandlerOptions

    from eyerobot_common import graph
    from eyerobot_common.runs import RunWatch
    from eyerobot_common.status import state_name
    from eyerobot_msgs.msg import ControllerStatus, TaskDelta
    from eyerobot_msgs.srv import EnterEye
    from eyerobot_recording.recorder import READER_NODE
    # Ctrl-C and SIGTERM set STOP while the graph runs (spin() raises it at a safe point);
    # rclpy's own handlers would shut the context down under a callback.
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    ROS_RUNNING.set()

    def spin(seconds: float) -> None:
        """Spin for `seconds`; a Ctrl-C or SIGTERM meanwhile raises KeyboardInterrupt here,
        between rclpy's calls (raised inside one, pybind11 turns it into a RuntimeError)."""
        end = time.monotonic() + seconds
        while True:
            rclpy.spin_once(node, timeout_sec=max(0.0, min(0.1, end - time.monotonic())))
            if STOP.is_set():
                raise KeyboardInterrupt
            if watch.foreign is not None:
                raise _ForeignRun(watch.foreign)
            if time.monotonic() >= end:
                return
    node = rclpy.create_node('demo')
    watch = RunWatch(node, run_id)
    statuses, plans = [], []
    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                             statuses.append, graph.qos(graph.CONTROLLER_STATUS))
    node.create_subscription(PathMessage, graph.PLANNED_PATH.name, plans.append,
                             graph.qos(graph.PLANNED_PATH))
    enter = node.create_client(EnterEye, graph.ENTER_EYE.name)
    start = time.monotonic()
    try:
        recorded = [graph.SERVO_JP, graph.MEASURED_JS, graph.CONTROLLER_STATUS, graph.DELTA,
                    graph.REQUEST_NEXT_SAMPLE, graph.PATH_SAMPLE, graph.MEASURED_CP,
                    graph.SETPOINT_CP, graph.SIM_TIP_POSE, graph.JOINT_STATES,
                    graph.ROBOT_DESCRIPTION, graph.TF, graph.TF_STATIC, graph.VIZ_SCENE,
                    graph.VIZ_TRACED_PATH,
                    *([graph.SIM_TROCAR_FORCE, graph.SIM_TIP_DEFLECTION]
                      if args.fidelity == REALISTIC else [])]

        def recorder_ready() -> bool:  # it records every topic of the loop and the view
            return all(any(i.node_name == READER_NODE for i in
                           node.get_subscriptions_info_by_topic(spec.name))
                       for spec in recorded)

        def controller_ready() -> bool:  # it has the measured state (its tip error is
            # known) and holds for nothing (a loaded machine can make it wait for a state)
            return bool(statuses) and math.isfinite(statuses[-1].tip_error) and \
                statuses[-1].state != ControllerStatus.HOLDING

        while not (controller_ready() and plans and enter.service_is_ready()
                   and recorder_ready()):
            if (name := children.dead()) is not None:
                return False, f'{name} died while starting:\n{children.last_words(name)}'
            if time.monotonic() - start > STARTUP_TIMEOUT_S:
                elsewhere = f'; is {", ".join(args.without)} running on the other machine, ' \
                    'with the same ROS_DOMAIN_ID and discovery that reaches it?' \
                    if args.without else ''
                return False, 'the nodes did not all come up within ' \
                    f'{STARTUP_TIMEOUT_S:.0f} s (see the logs{elsewhere})'
            spin(0.1)
        # The publishers match the recorder's subscriptions as this node saw them; give
        # them a moment. Until the entry the loop waits, so the bag misses nothing of it.
        spin(RECORDER_MATCH_S)
        total = len(plans[-1].poses)
        print(f'nodes up in {time.monotonic() - start:.1f} s; {args.shape}: {total} samples')
        deadline = time.monotonic() + HOLD_GIVE_UP_S
        while True:
            future = enter.call_async(EnterEye.Request())
            asked = time.monotonic()
            while not future.done() and time.monotonic() - asked < 10.0:
                spin(0.1)
            answer = future.result() if future.done() else None
            # A hold on a state late for a moment passes by itself (resume_on_fresh_state):
            # ask again; any other refusal ends the run.
            if answer is not None and not answer.accepted and \
                    'measured state is' in answer.message and time.monotonic() < deadline:
                spin(0.2)
                continue
            break
        if answer is None or not answer.accepted:
            return False, f"enter_eye: {answer.message if answer is not None else 'no answer'}"
        print(answer.message)
        reached, last_print, holding_since = set(), 0.0, None
        while True:
            spin(0.1)
            if (name := children.dead()) is not None:
                return False, f'{name} died during the run:\n{children.last_words(name)}'
            status = statuses[-1]
            for s in statuses:
                if s.event == ControllerStatus.EVENT_REACHED and \
                        s.event_source == TaskDelta.SOURCE_PLANNER:
                    reached.add(s.event_index)
            statuses[:] = [status]
            elapsed = time.monotonic() - start
            if time.monotonic() - last_print > 0.2 and sys.stdout.isatty():
                print(progress_line(state_name(status.state), len(reached), total, elapsed),
                      end='', flush=True)
                last_print = time.monotonic()
            if status.state == ControllerStatus.DONE:
                break
            if status.state == ControllerStatus.FAULT:
                return False, f'the controller is {state_name(status.state)}: {status.text}'
            # A hold can pass: on state gone stale for a moment (a loaded machine stalls the
            # loop) the controller resumes when it is fresh again. One that lasts is the end.
            if status.state != ControllerStatus.HOLDING:
                holding_since = None
            elif holding_since is None:
                holding_since = time.monotonic()
            elif time.monotonic() - holding_since > HOLD_GIVE_UP_S:
                return False, (f'the controller has been HOLDING for {HOLD_GIVE_UP_S:.0f} s: '
                               f'{status.text}')
            if elapsed > args.timeout:
                return False, f'not done within --timeout {args.timeout:.0f} s'
        final = progress_line(state_name(ControllerStatus.DONE), len(reached), total,
                              time.monotonic() - start)
        print(final if sys.stdout.isatty() else final.lstrip('\r'))
        spin(1.0)  # the last messages reach the recorder
        if args.keep_up:
            print('the run is done; the graph and its views stay up (--keep-up): Ctrl-C '
                  'stops them and writes the report', flush=True)
            try:
                while (name := children.dead()) is None:
                    spin(0.5)
            except KeyboardInterrupt:
                return True, 'done'  # the stop asked for: the run itself was done
            return False, f'{name} {describe_exit(children.procs[name].returncode)} while ' \
                'the graph was kept up'
        return True, 'done'
    except _ForeignRun as foreign:
        return False, str(foreign)
    finally:
        if seen is not None and statuses:
            seen['status'] = statuses[-1]
        ROS_RUNNING.clear()
        node.destroy_node()
        rclpy.try_shutdown()


def render_scene(png: Path, bag, scene, run) -> None:
    """The eye, the robot at the end of the run, the planned and the traced path
    (eyerobot_sim.scene_picture: labelled, with scale bars and a close-up). `run`: the
    bag's analysis, which has the plan and the true tip; the bag gives the last joints."""
    from eyerobot_common import graph
    from eyerobot_kinematics import ACTUATOR_NAMES, actuators_to_joints
    from eyerobot_recording import read_messages
    from eyerobot_recording.analysis import run_title
    from eyerobot_sim.scene_picture import scene_picture

    last_js = None
    for _, _, _, message in read_messages(bag, [graph.MEASURED_JS.name]):
        last_js = message
    q = None
    if last_js is not None:
        by_name = dict(zip(last_js.name, last_js.position, strict=True))
        q = actuators_to_joints([by_name[n] for n in ACTUATOR_NAMES])
    traced = run.positions if run.tip_topic == graph.SIM_TIP_POSE.name else None
    scene_picture(png, scene, q=q, planned=run.planned, traced=traced, title=run_title(run))


def summary_table(report: dict) -> str:
    def seconds(value):
        return '-' if value is None else f'{value:.1f}'

    def um(value):
        if value is None:
            return '-'
        return f'{value / UM:.4f}' if value / UM >= 1e-3 else f'{value / UM:.1e}'
    rows = [('samples planned / reached', f"{report['samples_planned']} / "
                                           f"{report['samples_reached']}"),
            ('tip error RMS [um]', um(report['tip_error_rms_m'])),
            ('tip error max [um]', um(report['tip_error_max_m'])),
            ('RCM error max [um]', um(report['rcm_error_max_m'])),
            ('path distance max [um]', um(report['path_distance_max_m'])),
            ('duration wall / sim [s]', f"{seconds(report['wall_duration_s'])} / "
                                        f"{seconds(report['sim_duration_s'])}"),
            ('servo_jp per wall second', '-' if report['control_rate_wall_hz'] is None
             else f"{report['control_rate_wall_hz']:.0f}"),
            ('dropped messages', str(report['dropped_messages']))]
    if report.get('trocar_force_max_n') is not None:
        rows.insert(4, ('trocar force RMS / max [mN]',
                        f"{report['trocar_force_rms_n'] * 1e3:.3f} / "
                        f"{report['trocar_force_max_n'] * 1e3:.3f}"))
    width = max(len(r[0]) for r in rows)
    return '\n'.join(f'  {name:<{width}}  {value}' for name, value in rows)


STOP = threading.Event()  # Ctrl-C or SIGTERM came


def _interrupt(*_) -> None:
    """Ctrl-C and SIGTERM: asked to stop. While rclpy runs, its spin loop raises it (a
    KeyboardInterrupt raised inside rclpy's C++ would become a RuntimeError)."""
    STOP.set()
    if not ROS_RUNNING.is_set():
        raise KeyboardInterrupt


ROS_RUNNING = threading.Event()


@quiet_on_closed_pipe
def main(argv=None) -> int:
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if 'ROS_DOMAIN_ID' not in os.environ:  # a domain of our own: parallel demos stay apart
        from eyerobot_common.domains import claim_domain_id
        domain_id, _lock = claim_domain_id()
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        scene = load_scene(args.scene) if args.scene else default_scene()
    except ValueError as error:
        print(f'eyerobot-demo: {error}', file=sys.stderr)
        return 2
    try:
        # --set's changes, the plan, the faults and the servers' access, checked before
        # anything is written
        params = apply_changes(load_params(default_params_file()),
                               demo_changes(args, args.out / 'bag'))
        check_nodes(params)
        check_ports(view_nodes(args)[0], params)
        server_access(view_nodes(args)[0], params)
        prepare_out(args.out)
    except ValueError as error:
        print(f'eyerobot-demo: {error}', file=sys.stderr)
        return 2
    if args.compare:
        from .compare import compare
        return compare(args, scene)
    return run_demo(args, args.out, scene)[0]


def prepare_out(out: Path) -> None:
    """Make the output directory, which must be new or empty; a ValueError says why
    not."""
    if out.exists() and not out.is_dir():
        raise ValueError(f'--out {out}: exists and is not a directory')
    if out.is_dir():
        if any(out.iterdir()):
            raise ValueError(f'--out {out}: exists and is not empty')
        if not os.access(out, os.W_OK | os.X_OK):
            raise ValueError(f'--out {out}: cannot write there (permission denied)')
        return
    try:
        out.mkdir(parents=True)
    except OSError as error:
        raise ValueError(f'--out {out}: cannot make it: {error.strerror or error}') from None


def run_limits(args) -> tuple[dict, list[str], str]:
    """The run's limits as they follow its law, fidelity, timing and noise (an option
    given wins): ({option's dest: limit or None, not judged}, the controller's parameter
    changes, one line saying them and why)."""
    given = {name: getattr(args, name) for name, _, _ in LIMIT_OPTIONS}
    limits, why, changes = dict(given), [], []
    if not laws.get(args.law).holds_rcm:
        whose = " (the seed's)" if args.law in SEED_LAWS else ''
        why.append(f'law {args.law}{whose} does not hold the needle through the RCM: '
                   'it levers the needle on the trocar, which bends it; its figures are '
                   'shown, not judged')
    else:
        tip = MAX_TIP_ERROR_UM
        for looser, reason in ((DYNAMIC_TIP_UM if args.fidelity == 'dynamic' else 0.0,
                                "fidelity dynamic: PyBullet's motors trail"),
                               (REALTIME_TIP_UM if args.realtime else 0.0,
                                'realtime: late periods'),
                               (MAX_TIP_ERROR_UM + NOISE_SIGMAS * args.noise_um
                                if args.noise_um else 0.0, f'noise {args.noise_um:g} um')):
            if looser > MAX_TIP_ERROR_UM and given['max_tip_error_um'] is None:
                tip = max(tip, looser)
                why.append(reason)
        defaults = {'max_tip_error_um': tip, 'max_rcm_error_um': MAX_RCM_ERROR_UM,
                    'max_trocar_force_mn': MAX_TROCAR_FORCE_MN}
        limits = {name: defaults[name] if value is None else value
                  for name, value in given.items()}
    # The controller stops beyond the trocar limit; none: its watch is off.
    force = limits['max_trocar_force_mn']
    changes.append('controller.max_trocar_force_n='
                   f'{_yaml_float(0.0 if force is None else force * 1e-3)}')
    said = ', '.join(f'{what} {limits[name]:g} {unit}' for name, what, unit in LIMIT_OPTIONS
                     if limits[name] is not None) or 'none'
    line = f"limits: {said}{' (' + '; '.join(why) + ')' if why else ''}; --max-tip-error-um, " \
        '--max-rcm-error-um, --max-trocar-force-mn set them'
    return limits, changes, line


def beyond_limits(figures: dict, limits: dict) -> list[str]:
    """What in the report exceeds the run's limits (run_limits; None: not judged), one
    text each."""
    problems = []
    for key, limit, scale, unit, option in (
            ('tip_error_max_m', limits['max_tip_error_um'], UM, 'um', '--max-tip-error-um'),
            ('rcm_error_max_m', limits['max_rcm_error_um'], UM, 'um', '--max-rcm-error-um'),
            ('trocar_force_max_n', limits['max_trocar_force_mn'], 1e-3, 'mN',
             '--max-trocar-force-mn')):
        value = figures.get(key)
        if value is not None and limit is not None and not value / scale <= limit:
            problems.append(f'{key[:-2].replace("_", " ")} {value / scale:.4g} {unit} is '
                            f'beyond the limit {limit:g} {unit} ({option})')
    return problems


def run_demo(args, out: Path, scene, controller_parameters=(),
             judge: bool = True) -> tuple[int, dict | None]:
    """One run into `out` (the nodes, the entry, the trace, the report); (exit code, the
    report's figures or None). `controller_parameters`: more `controller.name=value`;
    `judge`: a run beyond the limits fails."""
    out.mkdir(parents=True, exist_ok=True)
    bag = out / 'bag'
    elsewhere = f", {', '.join(args.without)} on another machine" if args.without else ''
    print(f"eyerobot demo: {args.shape}, law {args.law}, fidelity {args.fidelity}, "
          f"{'realtime' if args.realtime else 'lockstep'}, out {out}, "
          f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}{elsewhere}")
    limits, limit_changes, limit_line = run_limits(args)
    if judge:
        print(limit_line)
    try:
        params, run_id = with_run_id(apply_changes(
            load_params(default_params_file()), [
                *(limit_changes if judge else []), *demo_changes(args, bag),
                *controller_parameters]), args.run_id)
    except LaunchError as error:
        print(f'eyerobot-demo: {error}', file=sys.stderr)
        return 2, None
    names = [name for name in (*GRAPH, 'recorder', *view_nodes(args)[0])
             if name not in args.without]
    try:
        check_ports(names, params)
        env, view_lines = server_access(names, params)
    except LaunchError as error:
        print(f'eyerobot-demo: {error}', file=sys.stderr)
        return 2, None
    for line in view_lines:
        print(line)
    children = Launcher(names, write_params(params, out / 'params.yaml'), out / 'logs',
                        env=env)
    interrupted, seen = False, {}
    from rclpy.executors import ExternalShutdownException
    try:
        ok, message = run_graph(args, children, seen, run_id)
    except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C; SIGTERM (via rclpy)
        ok, message, interrupted = False, 'interrupted (Ctrl-C or SIGTERM)', True
    finally:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C: finish
        try:
            children.stop()
        finally:
            signal.signal(signal.SIGINT, previous)
    failed = INTERRUPTED if interrupted else 1
    if not ok:
        print(f'\neyerobot-demo: {message}', file=sys.stderr)
        if not (bag / 'metadata.yaml').exists():
            return failed, None
    try:
        figures = write_report(out, bag, scene)
    except KeyboardInterrupt:
        print('eyerobot-demo: interrupted while writing the report', file=sys.stderr)
        return INTERRUPTED, None
    if args.realtime:
        print(realtime_summary(bag, args.control_period, seen.get('status')))
    if ok and judge and (problems := beyond_limits(figures, limits)):
        print(f"eyerobot-demo: the run is beyond its limits: {'; '.join(problems)}",
              file=sys.stderr)
        return 1, figures
    return (0 if ok else failed), figures


def period_figures(stamps_ns, period_s: float) -> dict:
    """The periods between consecutive stamps [ns]: p50, p99, p99.9 and max [s], how many
    were late by more than half a period, and the periods missed (a gap of n periods
    misses n - 1, as the controller counts them)."""
    import numpy as np

    from eyerobot_control.control import MISSED_AFTER_PERIODS
    gaps = np.diff(np.unique(np.asarray(stamps_ns, dtype=np.int64))) * 1e-9
    if not len(gaps):
        return {'periods': 0}
    late = gaps[gaps > MISSED_AFTER_PERIODS * period_s]
    return {'periods': len(gaps), 'p50_s': float(np.percentile(gaps, 50)),
            'p99_s': float(np.percentile(gaps, 99)),
            'p99_9_s': float(np.percentile(gaps, 99.9)), 'max_s': float(gaps.max()),
            'late': len(late), 'missed': int(np.sum(np.round(late / period_s) - 1))}


def realtime_timing(bag: Path, period_s: float):
    """(period_figures of the simulator's periods: measured_js stamps while the
    controller sent set-points; the set-points' latency [ns]: servo_jp's arrival at the
    recorder after the state it answers) of a realtime run's bag, or None if no
    set-point was sent."""
    import numpy as np

    from eyerobot_common import graph
    from eyerobot_recording import open_bag
    from eyerobot_recording.reader import header_stamps_ns, iter_messages
    raws = {graph.MEASURED_JS.name: [], graph.SERVO_JP.name: []}
    for raw in iter_messages(open_bag(bag), list(raws)):
        raws[raw.topic].append(raw)
    servo = raws[graph.SERVO_JP.name]
    if not servo:
        return None
    servo_stamps = header_stamps_ns([r.data for r in servo], graph.SERVO_JP.type)
    latency = np.array([r.log_time_ns for r in servo]) - servo_stamps
    measured = header_stamps_ns([r.data for r in raws[graph.MEASURED_JS.name]],
                                graph.MEASURED_JS.type)
    measured = measured[(measured >= servo_stamps.min()) & (measured <= servo_stamps.max())]
    return period_figures(measured, period_s), latency


def realtime_summary(bag: Path, period_s: float, status=None) -> str:
    """What a realtime run's timing was: the simulator's periods (measured_js stamps,
    while the controller sent set-points), the set-points' latency (servo_jp's arrival at
    the recorder after the state it answers) and the controller's missed periods (its
    last ControllerStatus `status`: missed_periods, longest_gap; None: none heard); a
    line that says so when the machine could not keep up."""
    import numpy as np

    timing = realtime_timing(bag, period_s)
    if timing is None:
        return '  realtime: no set-points were sent'
    sim, latency = timing
    ms = 1e3
    lines = [f'  realtime, {period_s * ms:g} ms periods: the simulator\'s {sim["periods"]} '
             + (f'periods p50 / p99 / p99.9 / max {sim["p50_s"] * ms:.2f} / '
                f'{sim["p99_s"] * ms:.2f} / {sim["p99_9_s"] * ms:.2f} / '
                f'{sim["max_s"] * ms:.2f} ms, {sim["late"]} late by more than half a period'
                if sim['periods'] else 'periods: none'),
             f'  set-point latency (state to set-point at the recorder) p50 / p99 '
             f'{np.percentile(latency, 50) * 1e-9 * ms:.2f} / '
             f'{np.percentile(latency, 99) * 1e-9 * ms:.2f} ms']
    if status is None or status.missed_periods == 0:
        lines.append('  the controller missed no period')
    else:
        lines.append(f'  the machine could not keep up: the controller missed '
                     f'{status.missed_periods} periods of {period_s * ms:g} ms, the worst gap '
                     f'{status.longest_gap * ms:.1f} ms (each late period moved only as far '
                     'as the actuators follow in the time that passed)')
    return '\n'.join(lines)


def write_report(out: Path, bag: Path, scene) -> dict:
    """report.json, plot.png and scene.png of the bag; the report's figures."""
    from eyerobot_recording import open_bag
    from eyerobot_recording.analysis import analyse, figures_of
    from eyerobot_recording.plot import plot
    recorded = open_bag(bag)
    run = analyse(recorded, scene)  # once, for the report and both pictures
    figures = figures_of(recorded, run)
    (out / 'report.json').write_text(json.dumps(figures, indent=2) + '\n')
    plot(recorded, out / 'plot.png', scene, run)
    render_scene(out / 'scene.png', recorded, scene, run)
    print(summary_table(figures))
    print(f'wrote {out}/: bag/, report.json, plot.png, scene.png, logs/')
    return figures


if __name__ == '__main__':
    sys.exit(main())
