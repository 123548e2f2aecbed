"""Foxglove's own decoders (npm, pinned in tools/foxglove/) for the tests: installed once
into build/foxglove-decoders/ with `npm ci`, again when the pinned versions change."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / 'tools' / 'foxglove'
INSTALL = ROOT / 'build' / 'foxglove-decoders'
NPM_TIMEOUT_S = 300


def install() -> Path:
    """The installed decode_bag.mjs; skips the test where node or npm is missing."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('node and npm are needed to run Foxglove\'s decoders (Debian: nodejs, npm)')
    INSTALL.mkdir(parents=True, exist_ok=True)
    lock = (SOURCE / 'package-lock.json').read_text()
    installed = INSTALL / 'node_modules' / '.package-lock.json'
    if not installed.is_file() or (INSTALL / 'package-lock.json').read_text() != lock:
        for name in ('package.json', 'package-lock.json'):
            shutil.copy(SOURCE / name, INSTALL / name)
        result = subprocess.run([npm, 'ci', '--no-audit', '--no-fund'], cwd=INSTALL,
                                capture_output=True, text=True, timeout=NPM_TIMEOUT_S,
                                stdin=subprocess.DEVNULL)
        assert result.returncode == 0, f'npm ci failed:\n{result.stdout}\n{result.stderr}'
    shutil.copy(SOURCE / 'decode_bag.mjs', INSTALL / 'decode_bag.mjs')
    return INSTALL / 'decode_bag.mjs'


def decode(script: Path, mcap: Path) -> tuple[int, dict, str]:
    """(exit code, what decode_bag.mjs printed, its stderr) for one MCAP file."""
    result = subprocess.run(['node', str(script), str(mcap)], capture_output=True, text=True,
                            timeout=300, stdin=subprocess.DEVNULL)
    printed = json.loads(result.stdout) if result.stdout.strip() else {}
    return result.returncode, printed, result.stderr
