"""Benchmark: the demo with the PyBullet window (`--gui`) against the demo without it.

Runs `eyerobot-demo --shape SHAPE --fidelity FIDELITY` headless and with `--gui` under
`xvfb-run` (a virtual display with software rendering: a machine without a GPU, the
worst case), alternately for --rounds, and prints each run's control rate (from its
report) and the real-time factor (sim time per wall second: the rate times the 2 ms
control period), against the target of at least 1 (real time) with the window.

    .venv/bin/python bench/gui.py [--shape square] [--fidelity realistic] [--rounds 2]
"""

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CONTROL_PERIOD_S = 0.002  # the demo's default


def run(shape: str, fidelity: str, gui: bool, out: Path) -> float | None:
    demo = str(Path(sys.executable).parent / 'eyerobot-demo')
    command = [sys.executable, demo, '--shape', shape, '--fidelity', fidelity, '--out',
               str(out), '--timeout', '600']
    if gui:
        command = ['xvfb-run', '-a', '-s', '-screen 0 1280x800x24', *command, '--gui']
    result = subprocess.run(command, capture_output=True, text=True, timeout=900,
                            stdin=subprocess.DEVNULL)
    report = out / 'report.json'
    if result.returncode != 0 or not report.exists():
        print(f'  failed ({result.returncode}): {result.stderr.strip()[-300:]}')
        return None
    return json.loads(report.read_text())['control_rate_wall_hz']


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--shape', default='square', help='(default square)')
    parser.add_argument('--fidelity', default='realistic', help='(default realistic)')
    parser.add_argument('--rounds', type=int, default=2, help='(default 2)')
    args = parser.parse_args()
    if shutil.which('xvfb-run') is None:
        print('bench/gui.py needs xvfb-run (Debian: apt-get install xvfb)', file=sys.stderr)
        return 2
    rates = {False: [], True: []}
    with tempfile.TemporaryDirectory(prefix='eyerobot-bench-gui-') as directory:
        for round_ in range(args.rounds):
            for gui in (False, True):
                out = Path(directory) / f'{round_}-{"gui" if gui else "headless"}'
                rate = run(args.shape, args.fidelity, gui, out)
                label = 'with the window' if gui else 'headless'
                if rate is not None:
                    rates[gui].append(rate)
                    print(f'round {round_ + 1}, {label:<15} {rate:6.0f} periods/s, '
                          f'real-time factor {rate * CONTROL_PERIOD_S:.2f}', flush=True)
    if not rates[True] or not rates[False]:
        return 1
    gui, headless = statistics.median(rates[True]), statistics.median(rates[False])
    print(f'median: with the window {gui:.0f} periods/s (real-time factor '
          f'{gui * CONTROL_PERIOD_S:.2f}, target >= 1), headless {headless:.0f}; '
          f'window / headless {gui / headless:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
