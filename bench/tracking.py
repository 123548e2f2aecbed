"""Benchmark: how well the rcm law traces a shape on the realistic simulator, in-process.

An experiment (eyerobot_bringup.experiment: the controller core and the simulator core in
one loop, no ROS; the planner's path and the delta node's rule in between) as the demo
runs it, 2 ms control periods, once per actuator speed share (the controller's
`actuator_speed_share`: the set-points move each actuator at most at this share of its
max speed). Prints the demo report's figures of the trace (the bent tip to the segment
traced, RMS and max; the RCM point to the needle line, max; the trocar force, max; the
sim time to trace) against the issue's targets for the rcm law (tip RMS <= 5 um, max <=
15 um, force max <= 2 mN), with the ratio to each, and the control periods per second of
CPU.

    .venv/bin/python bench/tracking.py [--shape heart] [--shares 1.0,0.8,0.6]
"""

import argparse

TARGETS = {'tip RMS [um]': 5.0, 'tip max [um]': 15.0, 'force max [mN]': 2.0}
UM, MN = 1e-6, 1e-3


def trace(shape: str, share: float) -> dict:
    from eyerobot_bringup.experiment import Experiment

    figures = Experiment(shape=shape, law='rcm', fidelity='realistic', params={
        'controller.actuator_speed_share': share}).run()
    if figures['final_state'] != 'DONE':
        return {'samples': f"{figures['samples_reached']} / {figures['samples_planned']}",
                'ended': f"{figures['final_state']} at {figures['sim_duration_s']:.2f} s: "
                         f"{figures['text']}"}
    return {'samples': f"{figures['samples_reached']} / {figures['samples_planned']}",
            'tip RMS [um]': figures['tip_error_rms_m'] / UM,
            'tip max [um]': figures['tip_error_max_m'] / UM,
            'RCM max [um]': figures['rcm_error_max_m'] / UM,
            'force max [mN]': figures['trocar_force_max_n'] / MN,
            'time to trace [s]': figures['trace_sim_duration_s'],
            'periods / CPU s': figures['periods'] / figures['cpu_duration_s'],
            'wall [s]': figures['wall_duration_s']}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--shape', default='heart')
    parser.add_argument('--shares', default='1.0,0.8,0.6',
                        help='actuator speed shares, comma-separated')
    args = parser.parse_args()
    shares = [float(v) for v in args.shares.split(',')]
    rows = {share: trace(args.shape, share) for share in shares}
    for share, row in list(rows.items()):
        if 'ended' in row:
            print(f"actuator_speed_share {share}: {row['samples']} samples, {row['ended']}")
            del rows[share]
    if not rows:
        return
    shares = list(rows)
    keys = list(next(iter(rows.values())))
    print(f'rcm law, {args.shape}, realistic simulator, in-process, the shipped control '
          'period')
    print(f"{'actuator_speed_share':<22}" + ''.join(f'{s:>12}' for s in shares)
          + f"{'target':>10}")
    for key in keys:
        cells = ''.join(f'{r[key]:>12}' if isinstance(r[key], str) else f'{r[key]:>12.2f}'
                        for r in rows.values())
        print(f'{key:<22}{cells}' + (f'{TARGETS[key]:>10.1f}' if key in TARGETS else ''))
    for key, target in TARGETS.items():
        print(f'{key:<22}' + ''.join(f'{rows[s][key] / target:>12.2f}' for s in shares)
              + '  ratio to target (<= 1 meets it)')


if __name__ == '__main__':
    main()
