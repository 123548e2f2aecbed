"""Benchmark: the control periods per second, in-process and over ROS, in one run.

Issue 30's two speed targets, measured in the same run and printed with the ratio to each:

1. In-process: the realistic heart of the rcm law as an experiment
   (eyerobot_bringup.experiment: the controller core and the simulator core in one process,
   no ROS; the shipped params file, 2 ms periods), `--runs` times (default 3): the control
   periods per second of CPU, the experiment's own `periods` over its `cpu_duration_s`
   (the run's reset and loop, not the imports), the median of the runs. Target: 2,500.
2. Over ROS: the 4-node lockstep loop as bench/control.py runs it (sim in lockstep at the
   realistic fidelity, planner, delta, controller, each on the EventsExecutor; the entry,
   then the heart) for `--seconds` (default 30) at each control period of
   `--control-periods` (default 0.001,0.002: the nodes' default when the target was set,
   1 ms, and the graph's 2 ms, their default now, two physics steps a period): the
   control periods per wall second (the sim's own clock), the CPU per period of each
   node; and the ping-pong limit of the same executor in the same run (bench/pingpong.py,
   `--pingpong-seconds`, default 5). Target: the loop at least 50 % of the limit's round
   trips per second.

`--rounds N` measures the ROS figures N times, interleaved (the order reversed every other
round), and takes the medians of the loop's share of the limit round by round. Printed,
never asserted.

    .venv/bin/python bench/periods.py [--runs 3] [--seconds 30] [--pingpong-seconds 5]
                                      [--rounds 1] [--control-periods 0.001,0.002]
                                      [--skip-in-process] [--skip-ros]
"""

import argparse
import statistics
import time

PROGRAM = 'bench/periods.py'
TARGET_IN_PROCESS_PER_CPU_S = 2500.0  # control periods per second of CPU
TARGET_SHARE_OF_LIMIT = 0.5           # of the same executor's ping-pong round trips/s
FIDELITY, EXECUTOR = 'realistic', 'events'
WIDTH = 66


def in_process(runs: int) -> list[dict]:
    """`runs` experiments of the realistic heart (rcm law): each one's periods, CPU and
    wall seconds and final state."""
    from eyerobot_bringup.experiment import Experiment

    results = []
    for _ in range(runs):
        figures = Experiment(shape='heart', law='rcm', fidelity=FIDELITY).run()
        results.append({key: figures[key] for key in
                        ('periods', 'cpu_duration_s', 'wall_duration_s', 'final_state',
                         'samples_reached', 'samples_planned', 'sim_duration_s')})
    return results


def over_ros(seconds: float, pingpong_seconds: float, rounds: int,
             periods_s: list[float]) -> list[tuple[dict, dict]]:
    """Per round: ({control period: the loop's figures}, the ping-pong's) (bench/control.py's
    measure, bench/pingpong.py's), interleaved (the order reversed every other round)."""
    import control
    import pingpong

    measured = []
    for round_ in range(rounds):
        tasks = [None, *periods_s] if round_ % 2 == 0 else [*periods_s[::-1], None]
        loops, limit = {}, None
        for period_s in tasks:
            if period_s is None:
                limit = pingpong.measure(EXECUTOR, pingpong_seconds)
            else:
                loops[period_s] = control.measure(FIDELITY, EXECUTOR, seconds, 0, 0.0,
                                                  period_s)
        measured.append((loops, limit))
    return measured


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=3,
                        help='in-process experiments of the heart (default 3; the median)')
    parser.add_argument('--seconds', type=float, default=30.0,
                        help='wall time of the loop over ROS per round (default 30 s)')
    parser.add_argument('--pingpong-seconds', type=float, default=5.0,
                        help='wall time of the ping-pong per round (default 5 s)')
    parser.add_argument('--rounds', type=int, default=1,
                        help='measure the ROS figures this many times, interleaved, and '
                             'take the medians (default 1)')
    parser.add_argument('--control-periods', default='0.001,0.002',
                        help="the loop over ROS's control periods, comma-separated [s] "
                             '(default 0.001,0.002; the in-process heart runs the shipped '
                             "params file's, 2 ms)")
    parser.add_argument('--skip-in-process', action='store_true',
                        help='only the figures over ROS')
    parser.add_argument('--skip-ros', action='store_true', help='only the in-process figures')
    args = parser.parse_args()
    ros = not args.skip_ros
    if ros:
        import control
        from _processes import claim_domain, require_venv
        require_venv(PROGRAM, control.NODES)
        _lock = claim_domain()  # held while the run lasts
    started = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    with open('/proc/loadavg') as f:
        load = f.read().split()[:3]
    print(f'{PROGRAM}, {started}, load average {" ".join(load)}')
    print(f"{'figure':<{WIDTH}}{'value':>10}")
    rate = None
    if not args.skip_in_process:
        runs = in_process(args.runs)
        rates = [r['periods'] / r['cpu_duration_s'] for r in runs]
        rate = statistics.median(rates)
        each = ', '.join(f'{r:.0f}' for r in rates)
        print(f"{'in-process heart (rcm, realistic): periods per CPU second':<{WIDTH}}"
              f'{rate:>10.0f}' + (f'   (median of {each})' if len(runs) > 1 else ''))
        first = runs[0]
        print(f"{'  periods of a run':<{WIDTH}}{first['periods']:>10d}")
        print(f"{'  control period [ms]':<{WIDTH}}"
              f"{first['sim_duration_s'] / first['periods'] * 1e3:>10.3f}")
        print(f"{'  CPU seconds of a run (median)':<{WIDTH}}"
              f"{statistics.median(r['cpu_duration_s'] for r in runs):>10.2f}")
        print(f"{'  wall seconds of a run (median)':<{WIDTH}}"
              f"{statistics.median(r['wall_duration_s'] for r in runs):>10.2f}")
        print(f"{'  final state, samples reached':<{WIDTH}}{first['final_state']:>10} "
              f"{first['samples_reached']} / {first['samples_planned']}")
    shares = {}
    if ros:
        import control
        periods_s = [float(v) for v in args.control_periods.split(',')]
        measured = over_ros(args.seconds, args.pingpong_seconds, args.rounds, periods_s)
        limits = [limit['round_trips_per_s'] for _, limit in measured]
        several = args.rounds > 1

        def each(values, form='.0f'):
            return f"   (median of {', '.join(format(v, form) for v in values)})" \
                if several else ''

        print(f"{f'ping-pong round trips per second ({EXECUTOR})':<{WIDTH}}"
              f'{statistics.median(limits):>10.0f}' + each(limits))
        print(f"{'  round trip median [ms]':<{WIDTH}}"
              f"{statistics.median(p['median_s'] for _, p in measured) * 1e3:>10.3f}")
        both = statistics.median(p['cpu_ping_s'] + p['cpu_echo_s'] for _, p in measured)
        print(f"{'  CPU per round trip [ms], ping side + echo side':<{WIDTH}}"
              f'{both * 1e3:>10.3f}')
        for period_s in periods_s:
            loops = [loops_[period_s]['rate'] for loops_, _ in measured]
            per_round = [a / b for a, b in zip(loops, limits, strict=True)]
            shares[period_s] = statistics.median(per_round)
            label = f'loop over ROS (lockstep; {FIDELITY}, {EXECUTOR}; ' \
                    f'{period_s * 1e3:g} ms): periods/wall s'
            print(f'{label:<{WIDTH}}{statistics.median(loops):>10.0f}' + each(loops))
            for node in control.NODES:
                cpu = statistics.median(loops_[period_s]['cpu'][node] for loops_, _ in measured)
                print(f"{f'  CPU per period [ms], {node}':<{WIDTH}}{cpu * 1e3:>10.3f}")
            label = "  the loop's share of the ping-pong limit [%]"
            print(f'{label:<{WIDTH}}{shares[period_s] * 100:>10.0f}'
                  + each([v * 100 for v in per_round]))
    print()
    if rate is not None:
        ratio = rate / TARGET_IN_PROCESS_PER_CPU_S
        print(f'ratio to the target of {TARGET_IN_PROCESS_PER_CPU_S:.0f} in-process control '
              f"periods per CPU second: {ratio:.2f}x ({'met' if ratio >= 1 else 'NOT MET'})")
    for period_s, share in shares.items():
        ratio = share / TARGET_SHARE_OF_LIMIT
        print(f'ratio to the target of {TARGET_SHARE_OF_LIMIT * 100:.0f} % of the ping-pong '
              f'limit (the lockstep loop over ROS, {FIDELITY}, {EXECUTOR}, '
              f"{period_s * 1e3:g} ms periods): {ratio:.2f}x "
              f"({'met' if ratio >= 1 else 'NOT MET'}: {share * 100:.0f} %)")


if __name__ == '__main__':
    main()
