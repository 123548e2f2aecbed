"""PyBullet's build banner stays out of our output: every module of ours imports pybullet
through eyerobot_sim.bullet, which drops that one line and passes on the rest."""

import ast
import ctypes
import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from eyerobot_sim import bullet

REPO = Path(__file__).resolve().parents[2]
BANNER = 'pybullet build time'
HELPER = REPO / 'eyerobot_sim' / 'eyerobot_sim' / 'bullet.py'


@pytest.mark.parametrize('module', ['eyerobot_sim.bullet', 'eyerobot_sim.simulator',
                                    'eyerobot_sim.world', 'eyerobot_sim.render',
                                    'eyerobot_sim.render_cli'])
def test_importing_our_pybullet_modules_prints_nothing(module):
    result = subprocess.run([sys.executable, '-c', f'import {module}'], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert BANNER not in result.stdout and BANNER not in result.stderr
    assert result.stdout == '' and result.stderr == ''


def test_the_bare_pybullet_import_does_print_the_banner():
    # What the helper is for: if a new pybullet stops printing it, the helper can go.
    result = subprocess.run([sys.executable, '-c', 'import pybullet'], capture_output=True,
                            text=True, timeout=60)
    assert BANNER in result.stdout + result.stderr


def test_the_helper_gives_pybullet_itself():
    assert bullet.pybullet is sys.modules['pybullet']
    client = bullet.pybullet.connect(bullet.pybullet.DIRECT)
    bullet.pybullet.disconnect(client)


def _noisy_module(tmp_path, monkeypatch, name, body):
    (tmp_path / f'{name}.py').write_text(body, encoding='utf-8')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)


def test_only_the_banner_lines_are_dropped_from_both_streams(tmp_path):
    # In a process of its own: pytest's capture replaces sys.stdout with one that does
    # not write through file descriptor 1.
    (tmp_path / 'noisy_ok.py').write_text(
        'import os, sys\n'
        "os.write(1, b'pybullet build time: Jan 29 2025\\nkept on stdout\\n')\n"
        "os.write(2, b'kept on stderr\\npybullet build time: Jan 29 2025\\n')\n"
        "print('printed by Python')\n"
        "print('and to stderr', file=sys.stderr)\n", encoding='utf-8')
    script = ('import sys\n'
              f'sys.path.insert(0, {str(tmp_path)!r})\n'
              'from eyerobot_sim.bullet import lines_dropped\n'
              "print('before')\n"
              "with lines_dropped(b'pybullet build time'):\n"
              '    import noisy_ok\n'
              "print('after')\n")
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout == 'before\nkept on stdout\nprinted by Python\nafter\n'
    assert result.stderr == 'kept on stderr\nand to stderr\n'


def test_a_line_buffered_by_c_stdio_is_dropped_too(capfd):
    # printf into a file waits in C's buffer; the helper flushes it before it restores.
    libc = ctypes.CDLL(None)
    with bullet.lines_dropped(b'pybullet build time'):
        libc.printf(b'pybullet build time: from C\nkept from C\n')
    libc.fflush(None)
    out, err = capfd.readouterr()
    assert out == 'kept from C\n' and err == ''


def test_the_streams_are_restored_when_the_import_fails(tmp_path, monkeypatch, capfd):
    _noisy_module(tmp_path, monkeypatch, 'noisy_broken', (
        'import os\n'
        "os.write(1, b'pybullet build time: x\\nhalf done\\n')\n"
        "raise RuntimeError('broken module')\n"))
    with pytest.raises(RuntimeError, match='broken module'):
        with bullet.lines_dropped(b'pybullet build time'):
            importlib.import_module('noisy_broken')
    os.write(1, b'stdout works\n')
    os.write(2, b'stderr works\n')
    out, err = capfd.readouterr()
    assert out == 'half done\nstdout works\n' and err == 'stderr works\n'


def _our_python_files():
    for package in sorted(REPO.glob('eyerobot_*')):
        if (package / 'package.xml').exists():
            yield from sorted(package.rglob('*.py'))


def test_no_module_of_ours_imports_pybullet_but_the_helper():
    direct = []
    for path in _our_python_files():
        if path == HELPER:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 else []
            if any(name.split('.')[0] == 'pybullet' for name in names if name):
                direct.append(f'{path.relative_to(REPO)}:{node.lineno}')
    assert direct == [], 'import pybullet through eyerobot_sim.bullet: ' + ', '.join(direct)
