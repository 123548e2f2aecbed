"""Benchmark: how well the rcm law traces a shape on the realistic simulator, in-process.

The controller core and the simulator core in one loop (eyerobot_bringup.in_process, no
ROS: the planner's path and the delta node's rule in between),
2 ms control periods as in the demo, once per actuator speed share (the controller's
`actuator_speed_share`: the set-points move each actuator at most at this share of its
max speed). Prints, while tracing: the bent tip's distance to the path (RMS, max), the
RCM point's distance to the needle line (max), the trocar force (max) and the sim time
to trace, against the issue's targets for the rcm law (tip RMS <= 5 um, max <= 15 um,
force max <= 2 mN), with the ratio to each.

    .venv/bin/python bench/tracking.py [--shape heart] [--shares 1.0,0.8,0.6]
"""

import argparse
import time

import numpy as np

TARGETS = {'tip RMS [um]': 5.0, 'tip max [um]': 15.0, 'force max [mN]': 2.0}
CONTROL_PERIOD_S = 0.002
UM, MN = 1e-6, 1e-3


def trace(shape: str, share: float) -> dict:
    from eyerobot_bringup.in_process import InProcessLoop
    from eyerobot_control.control import Controller, ControllerConfig, Event, Source, State
    from eyerobot_control.deltas import DeltaMaker
    from eyerobot_kinematics import actuators_to_joints, default_scene, rcm_error
    from eyerobot_planner.entry import entry_plan
    from eyerobot_planner.placement import plan_path
    from eyerobot_planner.shapes import built_in
    from eyerobot_recording.analysis import polyline_distance
    from eyerobot_sim.simulator import REALISTIC, EyeRobotSim

    scene = default_scene()
    path = plan_path(built_in(shape), scene)
    controller = Controller(ControllerConfig(control_period_s=CONTROL_PERIOD_S,
                                             actuator_speed_share=share), scene)
    deltas = DeltaMaker()
    tips, rcm, force = [], [], []
    started = time.perf_counter()
    with EyeRobotSim(fidelity=REALISTIC) as sim:
        loop, tracing = InProcessLoop(controller, sim), False
        loop.measure()
        controller.start_entry(entry_plan(controller.setpoint_q, scene,
                                          insertion_speed_mps=0.004),
                               trace_after_entry=True, path_count=path.count)
        while controller.state not in (State.DONE, State.FAULT, State.HOLDING):
            out = loop.period()
            tracing |= any(e[0] == Event.REACHED and e[2] == 0 for e in out.events)
            if out.request is not None:  # the planner and the delta node, at once
                k = out.request
                controller.accept_delta(deltas.sample(k, path.points[k], controller.measured_tip),
                                        k, Source.PLANNER)
            if tracing and controller.state == State.TRACKING:
                tips.append(sim.tip_pose()[:3, 3])
                rcm.append(rcm_error(actuators_to_joints(sim.actuator_positions()),
                                     scene.rcm_point))
                force.append(sim.needle.force_magnitude_n)
    tip = polyline_distance(np.array(tips), path.points)
    return {'samples': f'{controller.next_sample} / {path.count}',
            'tip RMS [um]': float(np.sqrt(np.mean(tip ** 2))) / UM,
            'tip max [um]': float(tip.max()) / UM, 'RCM max [um]': max(rcm) / UM,
            'force max [mN]': max(force) / MN, 'time to trace [s]': len(tip) * CONTROL_PERIOD_S,
            'wall [s]': time.perf_counter() - started}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--shape', default='heart')
    parser.add_argument('--shares', default='1.0,0.8,0.6',
                        help='actuator speed shares, comma-separated')
    args = parser.parse_args()
    shares = [float(v) for v in args.shares.split(',')]
    rows = {share: trace(args.shape, share) for share in shares}
    keys = list(next(iter(rows.values())))
    print(f'rcm law, {args.shape}, realistic simulator, in-process, '
          f'{CONTROL_PERIOD_S * 1e3:.0f} ms control period')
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
