"""Benchmark: a soak of the whole graph, recorded: many laps of a small heart on the
realistic simulator with sensor noise, then the bag of the whole soak judged.

Starts the graph as the demo does (eyerobot_bringup.launch.Launcher with the graph's
params file and the demo's changes: sim, planner, delta, controller, viz and the
recorder; the sensor noise is the simulator's sensor_noise_std on L1..L5, as the demo's
--noise-um sets it, and the controller's measurement filter is --filter-s, none by
default), enters the eye, traces the heart once per lap (the controller's
`trace` service again after each DONE, as bench/control.py --laps) and takes each node's
resident memory after every lap. Then it stops the graph (the recorder last: the bag is
closed), reads the bag back and prints, per lap: the samples reached, the true tip's
error RMS and max against the plan and the RCM error max and mean (from the bag, as
`eyerobot-bag report` computes them: eyerobot_recording.analysis; a lap runs from its
sample 0 reached to its DONE, by the statuses' stamps), and each node's memory. Then
the checks, each with its verdict:

- drift: the RCM error (max and mean per lap) and the tip error (RMS and max per lap)
  of the last lap against the first's, within the noise: |last - first| <= 3 sqrt(2) s,
  s the standard deviation of that figure over the laps (the scatter the noise makes
  from lap to lap; the difference of two laps has sqrt(2) s); and no trend over the laps:
  the least-squares slope within 3 of its standard errors of zero;
- memory: each node's growth per lap, the least-squares slope over laps 2..N (lap 1 has
  the start-up and the entry), steady if below MAX_GROWTH_MIB_PER_LAP;
- the bag: read whole (no recovery, no problem, nothing lost), every message read and
  decoded; per topic the messages read = the index's count = what the recorder says it
  received, and none dropped (the recorder counts drops from the publishers' sequence
  numbers); every lap's samples all reached, and every control period of every lap in it
  (measured_js's stamps step by exactly one period).

Printed, never asserted.

    .venv/bin/python bench/soak.py [--laps 20] [--scale-m 0.0002] [--noise-um 0.1]
                                   [--filter-s 0] [--fidelity realistic] [--out DIR]
                                   [--set NODE.NAME=VALUE ...]
"""

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

from _processes import call_service, claim_domain, require_venv, rss_bytes

PROGRAM = 'bench/soak.py'
NAMES = ('sim', 'planner', 'delta', 'controller', 'viz', 'recorder')
COME_UP_S = 60.0
LAP_TIMEOUT_S = 600.0        # the longest one lap may take [s]
HOLD_GIVE_UP_S = 10.0        # a hold this long (wall clock) ends the soak
RECORDER_MATCH_S = 0.5       # for the publishers to match the recorder [s], as the demo
MAX_GROWTH_MIB_PER_LAP = 0.05  # steady: at most 1 MiB in 20 laps
SIGMAS = 3.0
MIB = 2**20
UM = 1e-6


def run_soak(laps: int, scale_m: float, noise_um: float, filter_s: float, fidelity: str,
             out: Path, sets: list[str] = ()) -> dict:
    """The graph up, the entry and `laps` laps; per lap its wall seconds and each node's
    rss [bytes]. The bag is in out/bag when this returns (the graph stopped)."""
    import rclpy
    from nav_msgs.msg import Path as PathMessage
    from std_srvs.srv import Trigger

    from eyerobot_bringup.demo import demo_changes, parse_args
    from eyerobot_bringup.launch import (
        Launcher,
        apply_changes,
        default_params_file,
        load_params,
        write_params,
    )
    from eyerobot_common import graph
    from eyerobot_common.status import state_name
    from eyerobot_msgs.msg import ControllerStatus
    from eyerobot_msgs.srv import EnterEye
    from eyerobot_recording.recorder import READER_NODE

    demo = parse_args(['--shape', 'heart', '--fidelity', fidelity, '--out', str(out)])
    bag = out / 'bag'
    changes = [*demo_changes(demo, bag), f'planner.scale_m={scale_m!r}', 'planner.loops=1']
    if noise_um > 0:  # what the demo's --noise-um sets, its floats written for YAML 1.1
        noise = _yaml_float(noise_um * UM)
        changes.append(f'sim.sensor_noise_std=[{", ".join([noise] * 5)}, 0.0]')
    changes.append(f'controller.measurement_filter_s={filter_s!r}')
    changes.extend(sets)  # the user's --set, last: they win
    params = write_params(apply_changes(load_params(default_params_file()), changes),
                          out / 'params.yaml')
    recorded = [graph.SERVO_JP, graph.MEASURED_JS, graph.CONTROLLER_STATUS, graph.DELTA,
                graph.REQUEST_NEXT_SAMPLE, graph.PATH_SAMPLE, graph.MEASURED_CP,
                graph.SETPOINT_CP, graph.SIM_TIP_POSE, graph.JOINT_STATES, graph.TF]
    rclpy.init()
    node = rclpy.create_node('bench_soak')
    seen = {'state': None, 'text': '', 'done': 0, 'ready': False, 'holding_since': None}
    plans = []

    def on_status(status: ControllerStatus) -> None:
        if status.state == ControllerStatus.DONE and seen['state'] != ControllerStatus.DONE:
            seen['done'] += 1
        seen['state'], seen['text'] = status.state, status.text
        seen['ready'] = math.isfinite(status.tip_error) and \
            status.state != ControllerStatus.HOLDING

    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, on_status,
                             graph.qos(graph.CONTROLLER_STATUS, 100))
    node.create_subscription(PathMessage, graph.PLANNED_PATH.name, plans.append,
                             graph.qos(graph.PLANNED_PATH))
    children = None

    def spin_until(condition, what: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if (name := children.dead()) is not None:
                raise RuntimeError(f'{name} died:\n{children.last_words(name)}')
            if time.monotonic() > deadline:
                raise RuntimeError(f'{what}: not within {timeout_s:.0f} s (the controller: '
                                   f"{state_name(seen['state']) if seen['state'] else '-'}: "
                                   f"{seen['text']})")
            if seen['state'] == ControllerStatus.FAULT:
                raise RuntimeError(f"the controller is FAULT: {seen['text']}")
            # A hold on state late for a moment passes by itself (resume_on_fresh_state, as
            # in the demo); one that lasts ends the soak.
            if seen['state'] != ControllerStatus.HOLDING:
                seen['holding_since'] = None
            elif seen['holding_since'] is None:
                seen['holding_since'] = time.monotonic()
            elif time.monotonic() - seen['holding_since'] > HOLD_GIVE_UP_S:
                raise RuntimeError(f"HOLDING for {HOLD_GIVE_UP_S:.0f} s: {seen['text']}")
            rclpy.spin_once(node, timeout_sec=0.05)

    def recorder_ready() -> bool:
        return all(any(i.node_name == READER_NODE for i in
                       node.get_subscriptions_info_by_topic(spec.name)) for spec in recorded)

    def rss() -> dict:
        return {name: rss_bytes(proc.pid) for name, proc in children.procs.items()}

    figures = []
    try:
        children = Launcher(NAMES, params, out / 'logs')
        enter = node.create_client(EnterEye, graph.ENTER_EYE.name)
        trace = node.create_client(Trigger, graph.TRACE.name)
        spin_until(lambda: seen['ready'] and plans and enter.service_is_ready() and
                   trace.service_is_ready() and recorder_ready(), 'the graph up', COME_UP_S)
        end = time.monotonic() + RECORDER_MATCH_S
        spin_until(lambda: time.monotonic() > end, 'the recorder matched', COME_UP_S)
        answer = call_service(node, enter, EnterEye.Request(), 'enter_eye')
        if not answer.accepted:
            raise RuntimeError(f'enter_eye: {answer.message}')
        print(f'  {len(plans[-1].poses)} samples a lap; {answer.message}', file=sys.stderr,
              flush=True)
        lap_start = time.monotonic()
        for k in range(1, laps + 1):
            spin_until(lambda k=k: seen['done'] >= k, f'lap {k}', LAP_TIMEOUT_S)
            now = time.monotonic()
            figures.append({'seconds': now - lap_start, 'rss': rss()})
            print(f'  lap {k} of {laps} done in {now - lap_start:.1f} s', file=sys.stderr,
                  flush=True)
            lap_start = now
            if k < laps:
                answer = call_service(node, trace, Trigger.Request(), 'trace')
                if not answer.success:
                    raise RuntimeError(f'trace refused: {answer.message}')
        end = time.monotonic() + 1.0  # the last messages reach the recorder
        spin_until(lambda: time.monotonic() > end, 'the last messages', COME_UP_S)
    finally:
        if children is not None:
            children.stop()  # the recorder last: the bag is closed
        node.destroy_node()
        rclpy.try_shutdown()
    return {'laps': figures, 'period_s': demo.control_period}


def _yaml_float(value: float) -> str:
    """A float as YAML 1.1 reads a float: '1.0e-07', not '1e-07' (a string to it)."""
    text = repr(float(value))
    mantissa, e, exponent = text.partition('e')
    return f"{mantissa if '.' in mantissa else mantissa + '.0'}{e}{exponent}"


def lap_windows(bag) -> list[dict]:
    """Per lap, from the controller's statuses in the bag (by stamp: sim time): the stamp
    of its sample 0 reached, of its DONE [ns], and the planner samples reached in it."""
    from eyerobot_common import graph
    from eyerobot_common.messages import stamp_nanoseconds
    from eyerobot_msgs.msg import ControllerStatus, TaskDelta
    from eyerobot_recording import read_messages

    rows = []
    for _, _, log_ns, status in read_messages(bag, [graph.CONTROLLER_STATUS.name]):
        rows.append((stamp_nanoseconds(status.header.stamp), log_ns, status.state,
                     status.event == ControllerStatus.EVENT_REACHED and
                     status.event_source == TaskDelta.SOURCE_PLANNER, status.event_index))
    rows.sort(key=lambda r: (r[0], r[1]))
    laps, lap = [], None
    for stamp, _, state, reached, index in rows:
        if lap is None and reached and index == 0:
            lap = {'start_ns': stamp, 'reached': set()}
        if lap is not None:
            if reached:
                lap['reached'].add(index)
            if state == ControllerStatus.DONE:
                lap['end_ns'] = stamp
                laps.append(lap)
                lap = None
    return laps


def judge_bag(path: Path, period_s: float, laps_run: int, scene) -> dict:
    """Read the bag back: completeness, and the per-lap errors."""
    import numpy as np

    from eyerobot_common import graph
    from eyerobot_recording import open_bag
    from eyerobot_recording.analysis import analyse
    from eyerobot_recording.reader import deserialize, header_stamps_ns, iter_messages

    started = time.monotonic()
    bag = open_bag(path)
    meta = bag.recorder_metadata or {}
    received = json.loads(meta.get('received', '{}'))
    dropped = json.loads(meta.get('dropped', '{}'))
    read, errors, measured = {}, [], []
    for raw in iter_messages(bag):
        read[raw.topic] = read.get(raw.topic, 0) + 1
        try:
            deserialize(raw.type, raw.data)
        except Exception as error:  # noqa: BLE001 (a read error is what is counted here)
            errors.append(f'{raw.topic}: {error}')
        if raw.topic == graph.MEASURED_JS.name:
            measured.append(raw.data)
    topics = sorted(set(read) | set(received) | set(bag.topics))
    counts = {t: (read.get(t, 0), bag.topics[t].count if t in bag.topics else None,
                  received.get(t), dropped.get(t)) for t in topics}
    run = analyse(bag, scene)
    windows = lap_windows(bag)
    stamps = np.unique(header_stamps_ns(measured, graph.MEASURED_JS.type))
    period_ns = round(period_s * 1e9)
    planned = 0 if run.planned is None else len(run.planned)
    per_lap = []
    for w in windows:
        poses = (run.pose_stamp_ns >= w['start_ns']) & (run.pose_stamp_ns <= w['end_ns'])
        tip, rcm = run.tip_error[poses], run.rcm_error[poses]
        tip, rcm = tip[np.isfinite(tip)], rcm[np.isfinite(rcm)]
        inside = stamps[(stamps >= w['start_ns']) & (stamps <= w['end_ns'])]
        periods = np.diff(inside) / period_ns  # 1.0 each: every period there
        per_lap.append({
            'reached': len(w['reached'] & set(range(planned))),
            'tip_rms': float(np.sqrt(np.mean(tip * tip))) if len(tip) else math.nan,
            'tip_max': float(tip.max()) if len(tip) else math.nan,
            'rcm_max': float(rcm.max()) if len(rcm) else math.nan,
            'rcm_mean': float(rcm.mean()) if len(rcm) else math.nan,
            'poses': int(len(tip)),
            'periods': int(len(inside)),
            'missing_periods': int(np.sum(np.round(periods) - 1)),
            'irregular': int(np.sum(np.abs(periods - np.round(periods)) > 1e-3)),
            'sim_s': (w['end_ns'] - w['start_ns']) * 1e-9})
    return {'bag': bag, 'counts': counts, 'errors': errors, 'per_lap': per_lap,
            'planned': planned, 'laps_run': laps_run, 'read_s': time.monotonic() - started,
            'size_bytes': bag.size_bytes}


def drift(values) -> dict:
    """The last lap against the first, and the trend, against the laps' own scatter."""
    import numpy as np

    x = np.asarray(values, dtype=np.float64)
    k = np.arange(1, len(x) + 1, dtype=np.float64)
    s = float(np.std(x, ddof=1)) if len(x) > 1 else math.nan
    difference = float(x[-1] - x[0])
    result = {'first': float(x[0]), 'last': float(x[-1]), 'difference': difference, 's': s,
              'within': abs(difference) <= SIGMAS * math.sqrt(2) * s}
    if len(x) > 2:
        slope, intercept = np.polyfit(k, x, 1)
        residual = x - (slope * k + intercept)
        se = math.sqrt(float(np.sum(residual ** 2)) / (len(x) - 2) /
                       float(np.sum((k - k.mean()) ** 2)))
        result.update(slope=float(slope), se=se, no_trend=abs(slope) <= SIGMAS * se)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--laps', type=int, default=20, help='laps of the heart (default 20)')
    parser.add_argument('--scale-m', type=float, default=0.0002,
                        help="the heart's size, the planner's scale_m [m] (default 0.0002: "
                             'a small heart, short laps)')
    parser.add_argument('--noise-um', type=float, default=0.1,
                        help='sensor noise sigma per linear actuator [um], as the demo\'s '
                             '(default 0.1; on top of the realistic sensors\' own 3 nm)')
    parser.add_argument('--filter-s', type=float, default=0.0,
                        help="the controller's measurement_filter_s [s] (default 0: none; "
                             "the demo's --noise-um sets 0.05, which at 0.1 um makes a lap "
                             'of this heart five times longer)')
    parser.add_argument('--fidelity', default='realistic',
                        help="the simulator's fidelity (default realistic)")
    parser.add_argument('--out', type=Path, default=None,
                        help='keep the run (bag/, logs/, params.yaml) in this new directory '
                             '(default: a temporary one, removed at the end)')
    parser.add_argument('--set', action='append', default=[], metavar='NODE.NAME=VALUE',
                        help="change a node's parameter, as the demo's --set (repeatable), "
                             "e.g. viz.max_traced_points=1000")
    args = parser.parse_args()
    if args.laps < 2:
        parser.error('--laps must be >= 2 (the last lap is held to the first)')
    if not (math.isfinite(args.noise_um) and args.noise_um >= 0 and
            math.isfinite(args.filter_s) and args.filter_s >= 0):
        parser.error('--noise-um and --filter-s must be >= 0')
    require_venv(PROGRAM, ('eyerobot-sim', 'eyerobot-record'))
    import numpy as np

    from eyerobot_kinematics import default_scene
    _lock = claim_domain()  # held while the run lasts
    out = args.out or Path(tempfile.mkdtemp(prefix='eyerobot-soak-'))
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    try:
        soak = run_soak(args.laps, args.scale_m, args.noise_um, args.filter_s, args.fidelity,
                        out, args.set)
        soak_s = time.monotonic() - started
        judged = judge_bag(out / 'bag', soak['period_s'], args.laps, default_scene())
    finally:
        if args.out is None:
            shutil.rmtree(out, ignore_errors=True)
    per_lap, laps = judged['per_lap'], soak['laps']
    names = [n for n in NAMES if n in laps[0]['rss']]

    print(f'soak: {args.laps} laps of the heart at scale_m {args.scale_m:g} m '
          f"({judged['planned']} samples a lap), {args.fidelity}, lockstep, sensor noise "
          f'{args.noise_um:g} um on L1..L5, measurement filter {args.filter_s:g} s; '
          f'{soak_s:.0f} s of soak, the bag '
          f"({judged['size_bytes'] / MIB:.0f} MiB) read back in {judged['read_s']:.0f} s"
          + (f'; kept in {out}' if args.out else ''))
    header = (f"{'lap':>4}{'wall s':>8}{'sim s':>7}{'reached':>9}{'tip RMS':>9}{'tip max':>9}"
              f"{'RCM max':>9}{'RCM mean':>10}" + ''.join(f'{n:>11}' for n in names))
    print(f'{header}\n{"":>37}[um]{"":>5}[um]{"":>5}[um]{"":>6}[um]'
          + ''.join(f"{'[MiB]':>11}" for _ in names))
    for k, (lap, figures) in enumerate(zip(per_lap, laps, strict=False), 1):
        print(f"{k:>4}{figures['seconds']:>8.1f}{lap['sim_s']:>7.2f}"
              f"{lap['reached']:>5}/{judged['planned']:<3}{lap['tip_rms'] / UM:>9.4f}"
              f"{lap['tip_max'] / UM:>9.4f}{lap['rcm_max'] / UM:>9.4f}"
              f"{lap['rcm_mean'] / UM:>10.4f}"
              + ''.join(f"{figures['rss'][n] / MIB:>11.1f}" for n in names))
    print()

    verdicts = []

    def verdict(ok: bool, text: str) -> None:
        verdicts.append(ok)
        print(f"  [{'ok' if ok else 'NOT MET'}] {text}")

    print(f'checks (within the noise: |last - first| <= {SIGMAS:g} sqrt(2) s, s the '
          f'standard deviation over the laps; no trend: the slope within {SIGMAS:g} standard '
          'errors of zero):')
    if len(per_lap) == args.laps:
        for key, label in (('rcm_max', 'RCM error max'), ('rcm_mean', 'RCM error mean'),
                           ('tip_rms', 'tip error RMS'), ('tip_max', 'tip error max')):
            d = drift([lap[key] for lap in per_lap])
            verdict(d['within'], f"{label}: lap {args.laps} {d['last'] / UM:.4f} um, lap 1 "
                    f"{d['first'] / UM:.4f} um, difference {d['difference'] / UM:+.4f} um, "
                    f"s {d['s'] / UM:.4f} um: "
                    f"{'within' if d['within'] else 'NOT within'} the noise")
            if 'no_trend' not in d:
                continue  # two laps: no trend to fit
            verdict(d['no_trend'], f"{label}: trend {d['slope'] / UM:+.5f} um a lap "
                    f"(standard error {d['se'] / UM:.5f}): "
                    f"{'no trend' if d['no_trend'] else 'a TREND'}")
    else:
        verdict(False, f'{len(per_lap)} laps found in the bag, {args.laps} run')
    for name in names:
        mib = np.array([lap['rss'][name] for lap in laps]) / MIB
        slope = float(np.polyfit(np.arange(2, len(mib) + 1), mib[1:], 1)[0]) \
            if len(mib) > 2 else math.nan
        verdict(slope <= MAX_GROWTH_MIB_PER_LAP,
                f'memory of {name}: {mib[0]:.1f} MiB after lap 1, {mib[-1]:.1f} after lap '
                f'{len(mib)} ({mib[-1] - mib[0]:+.1f}); over laps 2..{len(mib)} '
                f'{slope:+.3f} MiB a lap (steady: <= {MAX_GROWTH_MIB_PER_LAP} MiB a lap)')
    bag = judged['bag']
    verdict(not bag.recovered and not bag.problems and bag.lost_messages == 0,
            f'the bag read whole: {len(bag.files)} file(s), recovered {bag.recovered}, '
            f'problems {bag.problems or "none"}, lost {bag.lost_messages}')
    errors = judged['errors']
    verdict(not errors, 'every message read and decoded: '
            f"{sum(c[0] for c in judged['counts'].values())} messages, {len(errors)} errors"
            + (f' (first: {errors[0]})' if errors else ''))
    counts = judged['counts']
    mismatched = [f'{t} {counts[t][:3]}' for t, (r, index, got, _) in counts.items()
                  if not r == index == got]
    lost = {t: c[3] for t, c in counts.items() if c[3]}
    verdict(not mismatched, "per topic, read = the index's count = the recorder's received "
            f'({len(counts)} topics)' + (f": NOT for {', '.join(mismatched)}" if mismatched
                                         else ''))
    verdict(not lost and all(c[3] is not None for c in judged['counts'].values()),
            'none dropped by the publishers\' sequence numbers'
            + (f': {lost}' if lost else ''))
    short = [k for k, lap in enumerate(per_lap, 1) if lap['reached'] != judged['planned']]
    verdict(not short and len(per_lap) == args.laps,
            f"every lap's samples reached in the bag ({len(per_lap)} laps of "
            f"{judged['planned']})" + (f': NOT laps {short}' if short else ''))
    missing = sum(lap['missing_periods'] for lap in per_lap)
    irregular = sum(lap['irregular'] for lap in per_lap)
    verdict(missing == 0 and irregular == 0, 'every control period of every lap in the bag: '
            f"{sum(lap['periods'] for lap in per_lap)} measured states, {missing} missing, "
            f'{irregular} steps not a whole period')
    print(f"{sum(verdicts)} of {len(verdicts)} checks met")
    print('measured_js, servo_jp and the ground truth per topic [read / index / received / '
          'dropped]:')
    for topic in (t for t in judged['counts'] if t.endswith(('measured_js', 'servo_jp',
                                                               'tip_pose', 'status'))):
        print(f'  {topic}: {" / ".join(str(v) for v in judged["counts"][topic])}')


if __name__ == '__main__':
    main()
