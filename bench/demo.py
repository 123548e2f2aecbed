"""Benchmark: the demo as a user runs it, in lockstep and in realtime at 1 kHz.

1. `eyerobot-demo` (the heart, lockstep, the recorder and the views on): the control
   periods per wall second over the run (report.json's control_rate_wall_hz: set-points per
   second of the bag), against the target of 1,000 (2x real time at 2 ms periods).
2. `eyerobot-demo --realtime --control-period 0.001` (default the square): the
   simulator's periods from the bag's measured_js stamps, p50 / p99 / p99.9 / max, against
   the target that at p99.9 no period is missed by more than one period (a gap of at most
   two periods), and the run's tip and RCM errors.

Printed with the ratios to the targets, never asserted. Each run writes into a temporary
directory that is removed afterwards.

    .venv/bin/python bench/demo.py [--shape heart] [--realtime-shape square]
                                   [--skip-lockstep] [--skip-realtime]
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _processes import claim_domain, require_venv, script

PROGRAM = 'bench/demo.py'
TARGET_LOCKSTEP_HZ = 1000.0
REALTIME_PERIOD_S = 0.001
TARGET_P99_9_PERIODS = 2.0  # missed by at most one period: a gap of at most two
UM = 1e-6


def run_demo(args: list[str], out: Path) -> tuple[int, dict, str]:
    """(exit code, report.json, the demo's output) of one demo run into `out`."""
    done = subprocess.run([script('eyerobot-demo'), '--out', str(out), *args],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL)
    report = out / 'report.json'
    return done.returncode, json.loads(report.read_text()) if report.is_file() else {}, \
        done.stdout


def lockstep(shape: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        code, report, output = run_demo(['--shape', shape], Path(tmp) / 'run')
    rate = report.get('control_rate_wall_hz')
    print(f'demo, lockstep, {shape}: exit {code}, '
          f"{report.get('samples_reached')} / {report.get('samples_planned')} samples")
    if rate is None:
        print(output[-2000:])
        return
    print(f'  control periods per wall second (with the recorder)        {rate:10.0f}')
    print(f"  tip error max / RCM error max [um]               "
          f"{report['tip_error_max_m'] / UM:10.4f} / {report['rcm_error_max_m'] / UM:.4f}")
    verdict = 'met' if rate >= TARGET_LOCKSTEP_HZ else 'NOT MET'
    print(f'ratio to the target of {TARGET_LOCKSTEP_HZ:.0f} periods/s (lockstep demo): '
          f'{rate / TARGET_LOCKSTEP_HZ:.2f}x ({verdict})')


def realtime(shape: str) -> None:
    from eyerobot_bringup.demo import realtime_timing

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        code, report, output = run_demo(['--realtime', '--shape', shape, '--control-period',
                                         str(REALTIME_PERIOD_S)], out)
        timing = realtime_timing(out / 'bag', REALTIME_PERIOD_S)
    if timing is None:
        print(f'demo, realtime: no set-points were sent (exit {code})\n{output[-2000:]}')
        return
    sim = timing[0]  # the simulator's periods while the controller sent set-points
    ms = 1e3
    print(f'demo, realtime, {shape}, {REALTIME_PERIOD_S * ms:g} ms periods: exit {code}, '
          f"{report.get('samples_reached')} / {report.get('samples_planned')} samples")
    print(f"  the simulator's periods p50 / p99 / p99.9 / max [ms]        "
          f"{sim['p50_s'] * ms:.2f} / {sim['p99_s'] * ms:.2f} / {sim['p99_9_s'] * ms:.2f} / "
          f"{sim['max_s'] * ms:.2f}")
    print(f"  periods late by more than half a period, missed          {sim['late']:8d} "
          f"{sim['missed']:8d} of {sim['periods']}")
    if report:
        print(f"  tip error RMS / max, RCM error max [um]                  "
              f"{report['tip_error_rms_m'] / UM:.3f} / {report['tip_error_max_m'] / UM:.3f}, "
              f"{report['rcm_error_max_m'] / UM:.3f}")
    p999 = sim['p99_9_s'] / REALTIME_PERIOD_S
    print(f'ratio to the target of at most {TARGET_P99_9_PERIODS:g} periods at p99.9 '
          f'(missed by at most one): {p999 / TARGET_P99_9_PERIODS:.2f}x '
          f"({'met' if p999 <= TARGET_P99_9_PERIODS else 'NOT MET'})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--shape', default='heart', help='the lockstep run (default heart)')
    parser.add_argument('--realtime-shape', default='square',
                        help='the realtime run (default square)')
    parser.add_argument('--skip-lockstep', action='store_true')
    parser.add_argument('--skip-realtime', action='store_true')
    args = parser.parse_args()
    require_venv(PROGRAM, ['eyerobot-demo'])
    _lock = claim_domain()  # noqa: F841 (held for the run)
    if not args.skip_lockstep:
        lockstep(args.shape)
    if not args.skip_realtime:
        realtime(args.realtime_shape)
    sys.stdout.flush()


if __name__ == '__main__':
    main()
