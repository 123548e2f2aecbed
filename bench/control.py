"""Benchmark: the closed loop in lockstep over ROS, held to the transport's limit.

Starts the sim (lockstep), planner, delta and controller nodes (the control period the
nodes' default, 2 ms, or --control-period-s), enters the eye, traces the heart, and
prints the control periods per wall second (from the sim's own clock: sim time over the
control period), the latency of the handshake per sample (request_next_sample out to
the delta that answers it), median and p99, the CPU time each node spends per period
and each node's resident memory (VmRSS of the process and its children) at the start
and at the end of the run; once per simulator fidelity (default: ideal and realistic)
and executor of the nodes (default: events and single_threaded). In the same run, the
transport's limit: the round trips per second of a two-process ping-pong of the
loop's own messages and QoS (bench/pingpong.py) on each executor; the loop is printed
as a share of the same executor's limit.

Targets (the realistic loop's): at least 2,500 control periods per second, at least
50 % of the ping-pong limit, a handshake latency p99 of at most 3 ms. Printed with the
ratios to them, never asserted. The ratio of realistic to ideal and to the loop before
the physics (ideal on single_threaded, issue 13's target) are printed too.

With --laps N the loop traces the heart (one loop of it) N times instead of for
--seconds: the entry and the first lap, then the controller's trace service again
after each DONE; each node's resident memory is printed after every lap, so a long
run shows whether it stays steady.

    .venv/bin/python bench/control.py [--seconds 30] [--fidelities ideal,realistic]
                                      [--executors events,single_threaded] [--rounds 1]
                                      [--pingpong-seconds 5] [--laps 0] [--scale-m 0]
                                      [--control-period-s 0.002]
"""

import argparse
import sys
import time

import pingpong
from _processes import (
    call_service,
    claim_domain,
    cpu_seconds,
    require_venv,
    rss_bytes,
    script,
    start,
    stop,
)

PROGRAM = 'bench/control.py'
TARGET_PERIODS_PER_S = 2500.0
TARGET_SHARE_OF_LIMIT = 0.5         # of the same executor's ping-pong round trips per second
TARGET_HANDSHAKE_P99_S = 3e-3
TARGET_FIDELITY = 'realistic'       # the targets are the realistic loop's
ISSUE_13_BASELINE = ('ideal', 'single_threaded')  # the loop before the physics
NODES = ('eyerobot-sim', 'eyerobot-planner', 'eyerobot-delta', 'eyerobot-controller')
COME_UP_S = 60.0
LAP_TIMEOUT_S = 600.0               # the longest one lap of the heart may take [s]
STATE_TIMEOUT_S = 10.0              # the controller's, here [s]
MIN_SAMPLES_FOR_P99 = 100           # fewer handshakes give no p99 to hold to its target
MIB = 2**20


def default_control_period_s() -> float:
    """The loop-wide control period the nodes run with unless told [s]."""
    from eyerobot_common.schema import shared

    return shared('control_period_s').default


def measure(fidelity: str, executor: str, seconds: float, laps: int,
            scale_m: float = 0.0, control_period_s: float | None = None) -> dict:
    """One loop at `control_period_s` (default: the nodes' own): rate (control periods per
    wall second), latencies (of the handshake [s]), cpu (per period of each node [s]),
    rss_start and rss_end (of each node [bytes]), laps (per lap: wall seconds and each
    node's rss)."""
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from std_srvs.srv import Trigger

    from eyerobot_common import graph
    from eyerobot_common.status import state_name
    from eyerobot_msgs.msg import ControllerStatus, SampleRequest, TaskDelta
    from eyerobot_msgs.srv import EnterEye

    loops = 1 if laps else 20  # a lap is one trace of the path
    period_s = control_period_s or default_control_period_s()
    period = ['-p', f'control_period_s:={period_s!r}']  # the same for both: loop-wide
    arguments = {'eyerobot-sim': ['-p', 'timing:=lockstep', '-p', f'fidelity:={fidelity}',
                                  *period],
                 # A stall of the shared machine longer than the controller's default
                 # state_timeout_s (0.5 s) would hold the loop until a resume: a benchmark
                 # measures the speed, not the watchdog.
                 'eyerobot-controller': ['-p', f'state_timeout_s:={STATE_TIMEOUT_S}', *period],
                 'eyerobot-planner': ['-p', 'shape:=heart', '-p', f'loops:={loops}',
                                      '-p', f'scale_m:={scale_m:.9f}']}

    def rss() -> dict:
        return {name: rss_bytes(child.pid) for name, child in children.items()}

    rclpy.init()
    node = rclpy.create_node('bench_control')
    depth = 100  # the watcher's history: room while it does not spin
    # The loop rate from the sim's own clock (sim/status, once a second: its sim time, one
    # control period per period): a subscriber to measured_js here would load the machine
    # it measures.
    steps, requests, deltas = [], {}, {}
    lap = [0]  # the handshake's samples are keyed by (lap, index): each lap has 0, 1, ...
    done = {'count': 0, 'state': None, 'fault': None}

    def on_status(status):
        values = {kv.key: kv.value for kv in status.values}
        steps.append((time.perf_counter(), float(values['sim_time_s'])))

    def on_controller(status):
        if status.state == ControllerStatus.DONE and done['state'] != ControllerStatus.DONE:
            done['count'] += 1
        if status.state == ControllerStatus.FAULT:  # (a hold on late state passes)
            done['fault'] = f'{state_name(status.state)}: {status.text}'
        done['state'], done['text'] = status.state, status.text

    node.create_subscription(DiagnosticStatus, graph.SIM_STATUS.name, on_status,
                             graph.qos(graph.SIM_STATUS, depth))
    node.create_subscription(SampleRequest, graph.REQUEST_NEXT_SAMPLE.name,
                             lambda m: requests.setdefault((lap[0], m.index),
                                                           time.perf_counter()),
                             graph.qos(graph.REQUEST_NEXT_SAMPLE, depth))
    node.create_subscription(TaskDelta, graph.DELTA.name,
                             lambda m: deltas.setdefault((lap[0], m.index), time.perf_counter()),
                             graph.qos(graph.DELTA, depth))
    if laps:  # (only then: the default run measures what it always did)
        node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, on_controller,
                                 graph.qos(graph.CONTROLLER_STATUS, depth))

    def spin_until(condition, deadline: float, what) -> None:  # what: str or its maker
        while not condition():
            if time.monotonic() > deadline:
                raise RuntimeError(f'{what() if callable(what) else what} ({fidelity}, '
                                   f'{executor})')
            if dead := [n for n, c in children.items() if c.poll() is not None]:
                raise RuntimeError(f"{', '.join(dead)} ended early ({fidelity}, {executor})")
            rclpy.spin_once(node, timeout_sec=0.05)

    children = {}
    try:
        for name in NODES:
            children[name] = start([sys.executable, script(name), '--ros-args',
                                    *arguments.get(name, []), '-p', f'executor:={executor}'])
        enter = node.create_client(EnterEye, graph.ENTER_EYE.name)
        trace = node.create_client(Trigger, graph.TRACE.name)
        spin_until(lambda: enter.service_is_ready() and steps, time.monotonic() + COME_UP_S,
                   f'the nodes did not come up within {COME_UP_S:.0f} s')
        rss_start = rss()
        # The controller may not have the simulator's state yet (their discovery of each
        # other can come after this node's): ask again until it has.
        deadline = time.monotonic() + COME_UP_S
        while not (answer := call_service(node, enter, EnterEye.Request(),
                                          'enter_eye')).accepted and \
                'no measured state yet' in answer.message and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.2)
        if not answer.accepted:
            raise RuntimeError(f'enter_eye {answer.message}')
        first = len(steps)
        start_ = time.perf_counter()
        spin_until(lambda: len(steps) > first, time.monotonic() + 10, 'no sim/status')
        cpu0 = {name: cpu_seconds(c.pid) for name, c in children.items()}
        lap_figures = []
        if laps:
            lap_start = time.perf_counter()
            for k in range(1, laps + 1):
                spin_until(lambda k=k: done['count'] >= k or done['fault'],
                           time.monotonic() + LAP_TIMEOUT_S,
                           lambda k=k: f'lap {k} not done within {LAP_TIMEOUT_S:.0f} s '
                           f"(the controller: {done.get('text')})")
                if done['fault']:
                    raise RuntimeError(f"lap {k}: the controller is {done['fault']}")
                now = time.perf_counter()
                lap_figures.append({'seconds': now - lap_start, 'rss': rss()})
                print(f'  {fidelity}, {executor}: lap {k} of {laps} done in '
                      f'{now - lap_start:.1f} s', file=sys.stderr, flush=True)
                lap_start = now
                if k < laps:
                    lap[0] = k
                    answer = call_service(node, trace, Trigger.Request(), 'trace')
                    if not answer.success:
                        raise RuntimeError(f'trace refused: {answer.message}')
        else:
            while time.perf_counter() - start_ < seconds:
                rclpy.spin_once(node, timeout_sec=0.05)
        cpu1 = {name: cpu_seconds(c.pid) for name, c in children.items()}
        rss_end = rss()
        (t0, s0), (t1, s1) = steps[first], steps[-1]
        periods = round((s1 - s0) / period_s)  # (not the physics steps: 2 a period at 2 ms)
        rate = periods / (t1 - t0)
        # The CPU windows are up to a status period wider than the steps'.
        if periods <= 0:
            raise RuntimeError(f'the loop did not step in {t1 - t0:.0f} s of the window '
                               f'({fidelity}, {executor})')
        cpu = {name: (cpu1[name] - cpu0[name]) / periods for name in NODES}
        latencies = np.array([deltas[k] - requests[k] for k in requests if k in deltas])
    finally:
        stop(list(children.values()))  # first: whatever rclpy raises below (a Ctrl-C
        node.destroy_node()            # shut the context down already)
        rclpy.try_shutdown()
    return {'rate': rate, 'latencies': latencies, 'cpu': cpu, 'rss_start': rss_start,
            'rss_end': rss_end, 'laps': lap_figures, 'control_period_s': period_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0,
                        help='wall time to measure, per configuration and round (default '
                             '30 s; with --laps the laps take what they take)')
    parser.add_argument('--fidelities', default='ideal,realistic',
                        help='simulator fidelities to measure, comma-separated (default '
                             'ideal,realistic)')
    parser.add_argument('--executors', default='events,single_threaded',
                        help="the nodes' executors to measure, comma-separated (default "
                             'events,single_threaded; events: the nodes\' default; '
                             'single_threaded: the loop as it was before issue 13 with ideal)')
    parser.add_argument('--rounds', type=int, default=1,
                        help='measure every configuration this many times, interleaved (the '
                             'order reversed every other round), and report medians: on a '
                             'shared machine the load drifts over minutes (default 1)')
    parser.add_argument('--pingpong-seconds', type=float, default=5.0,
                        help='wall time of the ping-pong per executor and round (default 5 s)')
    parser.add_argument('--control-period-s', type=float, default=None,
                        help="the loop's control period, given to the simulator and the "
                             "controller [s] (default: the nodes' own, "
                             f'{default_control_period_s()} s)')
    parser.add_argument('--laps', type=int, default=0,
                        help='trace the heart this many times per configuration instead of '
                             'for --seconds, and print the resident memory after each lap '
                             '(default 0: --seconds)')
    parser.add_argument('--scale-m', type=float, default=0.0,
                        help="the heart's size, the planner's scale_m: one unit of the shape "
                             "[m] (default 0: the scene's, 1.5 mm; a smaller heart makes "
                             'shorter laps)')
    args = parser.parse_args()
    require_venv(PROGRAM, NODES)
    import numpy as np
    _lock = claim_domain()  # held while the run lasts
    executors = args.executors.split(',')
    configurations = [(f, e) for e in executors for f in args.fidelities.split(',')]
    tasks = [('pingpong', e) for e in executors] + [('loop', c) for c in configurations]
    limits = {e: [] for e in executors}       # per executor: pingpong.measure() per round
    runs = {c: [] for c in configurations}    # per configuration: measure() per round
    for round_ in range(args.rounds):
        for kind, what in (tasks if round_ % 2 == 0 else tasks[::-1]):
            if kind == 'pingpong':
                limits[what].append(pingpong.measure(what, args.pingpong_seconds))
            else:
                runs[what].append(measure(*what, args.seconds, args.laps, args.scale_m,
                                          args.control_period_s))

    rates = {c: [r['rate'] for r in runs[c]] for c in configurations}
    limit_rates = {e: [r['round_trips_per_s'] for r in limits[e]] for e in executors}
    p99 = {}
    width = 66
    print(f"{'figure':<{width}}{'value':>10}")
    pingpong.print_figures(limits, width)
    for configuration in configurations:
        name = ', '.join(configuration)
        rate = float(np.median(rates[configuration]))
        each = ', '.join(f'{r:.0f}' for r in rates[configuration])
        period_ms = runs[configuration][0]['control_period_s'] * 1e3
        label = f'control periods per wall second (lockstep; {name}; {period_ms:g} ms)'
        print(f'{label:<{width}}{rate:>10.0f}'
              + (f'   (median of {each})' if args.rounds > 1 else ''))
        for node in NODES:
            cpu = float(np.median([r['cpu'][node] for r in runs[configuration]]))
            print(f"{f'  CPU per period [ms], {node}':<{width}}{cpu * 1e3:>10.3f}")
        latencies = np.concatenate([r['latencies'] for r in runs[configuration]])
        if len(latencies):
            p99[configuration] = float(np.percentile(latencies, 99))
            print(f"{'  samples handshaken':<{width}}{len(latencies):>10d}")
            print(f"{'  handshake latency median [ms]':<{width}}"
                  f'{np.median(latencies) * 1e3:>10.3f}')
            print(f"{'  handshake latency p99 [ms]':<{width}}{p99[configuration] * 1e3:>10.3f}")
        print('  resident memory [MiB]: at the start, at the end, growth')
        for node in NODES:
            before = float(np.median([r['rss_start'][node] for r in runs[configuration]]))
            after = float(np.median([r['rss_end'][node] for r in runs[configuration]]))
            print(f"{f'    {node}':<{width}}{before / MIB:>10.1f}{after / MIB:>10.1f}"
                  f'{(after - before) / MIB:>+10.1f}')
        for round_, run in enumerate(runs[configuration]):
            if not run['laps']:
                continue
            of_round = f' (round {round_ + 1})' if args.rounds > 1 else ''
            print(f"{f'  resident memory [MiB] after each lap{of_round}':<{width - 20}}"
                  + ''.join(f"{n.removeprefix('eyerobot-'):>12}" for n in NODES))
            for k, figures in enumerate(run['laps'], 1):
                label = f"    lap {k}{', with the entry' if k == 1 else ''} " \
                        f"({figures['seconds']:.1f} s)"
                print(f'{label:<{width - 20}}'
                      + ''.join(f"{figures['rss'][n] / MIB:>12.1f}" for n in NODES))
            first, last = run['laps'][0]['rss'], run['laps'][-1]['rss']
            label = f"    growth, lap 1 to lap {len(run['laps'])}"
            print(f'{label:<{width - 20}}'
                  + ''.join(f'{(last[n] - first[n]) / MIB:>+12.1f}' for n in NODES))
    print()

    def ratio(a, b) -> None:
        # Round by round: each pair measured in the same round, under about the same load.
        if a in rates and b in rates:
            ratios = [x / y for x, y in zip(rates[a], rates[b], strict=True)]
            each = ', '.join(f'{r:.2f}' for r in ratios)
            print(f"ratio ({', '.join(a)}) / ({', '.join(b)}) control periods: "
                  f"{np.median(ratios):.2f}" + (f' (rounds: {each})' if args.rounds > 1 else ''))

    for fidelity, executor in configurations:
        if fidelity != 'ideal':
            ratio((fidelity, executor), ('ideal', executor))
    for configuration in configurations:  # issue 13's: no slower than the loop before
        if configuration[0] == 'realistic' and configuration[1] != ISSUE_13_BASELINE[1]:
            ratio(configuration, ISSUE_13_BASELINE)  # (the same executor's: above)
    for configuration in configurations:
        name = ', '.join(configuration)
        rate = float(np.median(rates[configuration]))
        ratio_ = rate / TARGET_PERIODS_PER_S
        print(f'ratio to the target of {TARGET_PERIODS_PER_S:.0f} control periods/s ({name}): '
              f"{ratio_:.2f}x ({'met' if ratio_ >= 1 else 'NOT MET'})")
        executor = configuration[1]
        shares = [x / y for x, y in zip(rates[configuration], limit_rates[executor],
                                        strict=True)]
        share = float(np.median(shares))
        to_target = share / TARGET_SHARE_OF_LIMIT
        print(f'share of the ping-pong limit ({name}): {share * 100:.0f} % of '
              f'{np.median(limit_rates[executor]):.0f} round trips/s; ratio to the target of '
              f'{TARGET_SHARE_OF_LIMIT * 100:.0f} %: {to_target:.2f}x '
              f"({'met' if to_target >= 1 else 'NOT MET'})")
        handshaken = sum(len(r['latencies']) for r in runs[configuration])
        if 0 < handshaken < MIN_SAMPLES_FOR_P99:
            print(f'the handshake p99 ({name}): {handshaken} samples are too few for its '
                  f'target (at least {MIN_SAMPLES_FOR_P99}: a longer --seconds, or --laps)')
        elif configuration in p99:
            over = p99[configuration] / TARGET_HANDSHAKE_P99_S
            print(f'ratio of the handshake p99 to its target of <= '
                  f'{TARGET_HANDSHAKE_P99_S * 1e3:.0f} ms ({name}): {over:.2f}x '
                  f"({'met' if over <= 1 else 'NOT MET'}: {p99[configuration] * 1e3:.2f} ms)")
    print(f'(the targets are the {TARGET_FIDELITY} loop\'s)')


if __name__ == '__main__':
    main()
