"""Sweeps (eyerobot-sweep): the sweep file expanded and checked, runs in parallel worker
processes and on a real Dask cluster, the tables, going on after an interruption, a
failed run recorded, a run repeated from its row.

The runs are tiny: a square 0.2 mm wide on the ideal simulator, about a second each.
"""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from eyerobot_bringup import sweep
from eyerobot_bringup.sweep_file import read
from eyerobot_bringup.sweep_results import typed_columns

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / 'eyerobot_bringup' / 'config' / 'sweeps' / 'example.yaml'
GUIDE = ROOT / 'docs' / 'guides' / 'sweeps.md'
PROGRAM = Path(sys.executable).parent / 'eyerobot-sweep'
DASK = Path(sys.executable).parent / 'dask'
FIXED = {'shape': 'square', 'fidelity': 'ideal',
         'params': {'planner.scale_m': 0.1e-3, 'planner.step_m': 5e-5}}
# A setting every table takes but the run refuses when it starts, as the controller node
# refuses the entry when it is asked for: insertion 24 mm past the RCM would touch the
# retina. The run fails in its worker.
FAILING = 0.024
WAIT_S = 120.0  # for a run, a cluster, a journal line, on a loaded machine


def _write(folder: Path, data: dict, name: str = 'sweep.yaml') -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return path


def _journal(out: Path) -> list[dict]:
    path = out / sweep.JOURNAL_NAME
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.endswith('}')]


# The sweep file. ---------------------------------------------------------------------

def test_a_grid_makes_every_combination_first_axis_slowest(tmp_path, capsys):
    path = _write(tmp_path, {'fixed': FIXED, 'grid': {
        'law': ['rcm', 'jacobian'], 'seed': [0, 1],
        'params': {'controller.measurement_filter_s': [0.0, 0.02]}}})
    runs = read(path).runs
    # 2 laws x 2 seeds x 2 filters = 8 runs, the law varying slowest, the filter fastest.
    expected = [(law, seed, f) for law in ('rcm', 'jacobian') for seed in (0, 1)
                for f in (0.0, 0.02)]
    assert [r.run_id for r in runs] == [f'r{i:04d}' for i in range(1, 9)]
    assert [(r.swept['law'], r.swept['seed'], r.swept['controller.measurement_filter_s'])
            for r in runs] == expected
    assert [(r.settings['controller']['law'], r.settings['sim']['sensor_seed'],
             r.settings['controller']['measurement_filter_s']) for r in runs] == expected
    assert {r.settings['sim']['fidelity'] for r in runs} == {'ideal'}
    assert {r.settings['planner']['scale_m'] for r in runs} == {0.1e-3}
    assert sweep.main([str(path), '--check']) == 0
    listed = capsys.readouterr().out
    assert '8 runs (grid law 2 x grid seed 2 x grid controller.measurement_filter_s 2)' in listed
    assert 'r0008  law jacobian, seed 1, controller.measurement_filter_s 0.02' in listed


def _monte_carlo(seed: int, runs: int = 4, **draw) -> dict:
    return {'fixed': FIXED, 'grid': {'law': ['rcm', 'jacobian']},
            'monte_carlo': {'runs': runs, 'seed': seed, 'draw': {
                'seed': {'integers': [0, 9]},
                'params': {'planner.rotation_rad': {'uniform': [0.0, 1.5]},
                           'controller.measurement_filter_s': {'choice': [0.0, 0.01, 0.02]},
                           **draw}}}}


def test_monte_carlo_draws_repeat_with_the_sweeps_seed(tmp_path):
    def drawn(data, name):
        return [run.swept for run in read(_write(tmp_path, data, name)).runs]

    first, again = drawn(_monte_carlo(7), 'a.yaml'), drawn(_monte_carlo(7), 'b.yaml')
    assert len(first) == 8 and first == again
    assert drawn(_monte_carlo(8), 'c.yaml') != first
    for values in first:
        assert isinstance(values['seed'], int) and 0 <= values['seed'] <= 9
        assert 0.0 <= values['planner.rotation_rad'] <= 1.5
        assert values['controller.measurement_filter_s'] in (0.0, 0.01, 0.02)
    # Draw i is the same for each law (the laws compared on the same draws) ...
    strip = [{k: v for k, v in values.items() if k != 'law'} for values in first]
    assert strip[:4] == strip[4:]
    assert len({v['planner.rotation_rad'] for v in strip[:4]}) == 4
    # ... and stays what it was with more runs, or another setting drawn besides.
    more = drawn(_monte_carlo(7, runs=6), 'd.yaml')
    assert more[:4] == first[:4]
    noisy = drawn(_monte_carlo(7, **{'sim.sensor_noise_std': [{'uniform': [0.0, 1e-6]}] * 5 +
                                     [0.0]}), 'e.yaml')
    assert [{k: v for k, v in n.items() if k != 'sim.sensor_noise_std'} for n in noisy] == first
    noise = np.array([n['sim.sensor_noise_std'] for n in noisy])
    assert noise.shape == (8, 6) and (noise[:, 5] == 0).all() and len(set(noise[:, 0])) == 4


BAD = [
    ({'fixed': FIXED, 'grdi': {}}, "unknown key 'grdi'; the keys: name, fixed, grid, "
     'monte_carlo'),
    ({'grid': {'lwa': ['rcm']}}, "grid: unknown setting 'lwa'"),
    ({'fixed': FIXED, 'grid': {'params': {'controller.max_tip_speed': [0.001]}}},
     "grid.params.controller.max_tip_speed[0]: params: /eyerobot/controller has no parameter "
     "'max_tip_speed'"),
    ({'fixed': {'params': {'controller.max_tip_speed_mps': -1.0}}},
     'fixed.params.controller.max_tip_speed_mps: params: /eyerobot/controller: parameter '
     'max_tip_speed_mps:=-1.0 refused: out of range'),
    ({'grid': {'law': ['rcm', 'rmc']}}, "grid.law[1]: params: /eyerobot/controller: parameter "
     "law:='rmc' refused: not one of the choices"),
    ({'fixed': FIXED, 'grid': {'law': []}}, 'grid.law: an empty list: a grid axis needs one '
     'value or more'),
    ({'fixed': FIXED, 'grid': {'seed': 3}}, 'grid.seed: expected a list of values, got 3'),
    ({'fixed': {'law': 'rcm'}, 'grid': {'law': ['jacobian']}},
     'grid.law: also in fixed: give each setting in one section'),
    ({'monte_carlo': {'runs': 2, 'draw': {'seed': {'integers': [0, 9]}}}},
     "monte_carlo: no seed: the sweep's own seed"),
    ({'monte_carlo': {'runs': 2, 'seed': 1, 'draw': {'seed': {'gauss': [0, 1]}}}},
     'monte_carlo.draw.seed: expected a distribution, one of uniform, log_uniform, normal, '
     'integers, choice'),
    ({'monte_carlo': {'runs': 2, 'seed': 1, 'draw': {'params': {
        'controller.measurement_filter_s': {'normal': [-1.0, 0.1]}}}}},
     'monte_carlo.draw.params.controller.measurement_filter_s (draw 0: -'),
    ({'monte_carlo': {'runs': 0, 'seed': 1, 'draw': {'seed': {'integers': [0, 9]}}}},
     'monte_carlo.runs: expected an integer in [1, 1000000], got 0'),
    ({'fixed': {'params': {'controller.control_period_s': 0.001}}},
     "params 'controller.control_period_s': loop-wide, every node's: give it as "
     "'control_period_s'"),
    ({'grid': {'task': ['trace', 'dance']}}, "grid.task[1]: task must be one of ('trace', "
     "'path', 'hold'), got 'dance'"),
    ('[unclosed', 'not YAML:'),
    (['rcm'], 'expected a mapping of name, fixed, grid, monte_carlo; got a list'),
]


@pytest.mark.parametrize('data, words', BAD, ids=[w.split(':')[0][:40] for _, w in BAD])
def test_a_bad_sweep_file_is_refused_in_one_line_before_anything_runs(tmp_path, capsys, data,
                                                                      words):
    path = tmp_path / 'bad.yaml'
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding='utf-8')
    out = tmp_path / 'out'
    assert sweep.main([str(path), '--out', str(out)]) == sweep.BAD_INPUT
    said = capsys.readouterr().err
    assert said.count('\n') == 1 and said.startswith(f'eyerobot-sweep: {path}: '), said
    assert words in said, said
    assert not out.exists()  # nothing written, nothing run


def test_a_missing_file_and_bad_options_are_refused(tmp_path, capsys):
    assert sweep.main([str(tmp_path / 'missing.yaml')]) == sweep.BAD_INPUT
    assert 'missing.yaml: cannot read it: No such file or directory' in capsys.readouterr().err
    for options, words in ((['--workers', '0'], '--workers must be >= 1'),
                           (['--scheduler', '127.0.0.1:8786'], 'tcp://127.0.0.1:8786'),
                           (['--scheduler', 'tcp://x:1', '--cluster', 'local'], 'not allowed')):
        with pytest.raises(SystemExit) as exit_:
            sweep.main([str(EXAMPLE), *options])
        assert exit_.value.code == 2 and words in capsys.readouterr().err


def test_numbers_are_read_as_yaml_12_reads_them(tmp_path):
    """PyYAML alone reads 5e-5 as a string, which the planner would refuse."""
    path = tmp_path / 'numbers.yaml'
    path.write_text('fixed:\n  shape: square\n  params:\n    planner.scale_m: 1e-4\n'
                    '    planner.step_m: 5E-5\n', encoding='utf-8')
    planner = read(path).runs[0].settings['planner']
    assert (planner['scale_m'], planner['step_m']) == (1e-4, 5e-5)


# Running it: the example, on two local worker processes. ---------------------------

@pytest.fixture(scope='module')
def example(tmp_path_factory):
    """The example sweep (the guide's) run as the guide runs it, on 2 local workers."""
    out = tmp_path_factory.mktemp('sweeps') / 'sweep-example'
    done = subprocess.run([str(PROGRAM), str(EXAMPLE), '--out', str(out), '--workers', '2'],
                          capture_output=True, text=True, timeout=WAIT_S)
    assert 'Traceback' not in done.stderr, done.stderr
    return done.returncode, out


def _csv_rows(out: Path) -> list[dict]:
    with open(out / 'results.csv', newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def test_the_example_runs_on_local_workers_into_a_csv_and_a_parquet_that_agree(example):
    code, out = example
    assert code == 0
    table = sweep.read_rows(out)
    assert [row['run_id'] for row in table] == [f'r{i:04d}' for i in range(1, 7)]
    assert {row['status'] for row in table} == {'ok'}
    assert [row['law'] for row in table] == ['rcm'] * 3 + ['jacobian'] * 3
    assert all(row['samples_reached'] == row['samples_planned'] > 10 for row in table)
    assert len({row['worker'] for row in table}) == 2  # two processes, none this one
    assert all(not row['worker'].endswith(f':{os.getpid()}') for row in table)
    # The CSV holds the same table: its text reads back as the Parquet's values.
    columns = typed_columns(table)
    rows = _csv_rows(out)
    assert list(rows[0]) == list(columns)
    for name, (kind, values) in columns.items():
        read_back = [row[name] for row in rows]
        if kind == 'float':
            assert [float(v) for v in read_back] == values, name
        elif kind == 'int':
            assert [int(v) for v in read_back] == values, name
        elif kind == 'json':
            assert [json.loads(v) for v in read_back] == [json.loads(v) for v in values], name
        else:
            assert read_back == ['' if v is None else str(v) for v in values], name
    # The swept parameters' own columns, and every parameter in settings.
    assert len(json.loads(rows[0]['sim.sensor_noise_std'])) == 6
    settings = json.loads(rows[0]['settings'])
    assert settings['planner']['scale_m'] == 0.1e-3
    assert settings['sim']['sensor_seed'] == int(rows[0]['seed'])
    assert (out / 'summary.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_run_is_repeated_exactly_from_its_row(example, capsys, monkeypatch, tmp_path):
    code, out = example
    assert sweep.main(['repeat', str(out), 'r0005']) == 0
    said = capsys.readouterr().out
    assert re.search(r'r0005: the same \d+ figures', said), said
    # The guide's Python, in a directory where runs/sweep-example is the example's.
    (tmp_path / 'runs').mkdir()
    (tmp_path / 'runs' / 'sweep-example').symlink_to(out)
    monkeypatch.chdir(tmp_path)
    code_blocks = re.findall(r'```python\n(.*?)```', GUIDE.read_text(encoding='utf-8'), re.S)
    assert code_blocks
    scope = {}
    exec(compile(code_blocks[0], str(GUIDE), 'exec'), scope)
    row, figures = scope['row'], scope['figures']
    assert row['run_id'] == 'r0003'
    for key in ('tip_error_rms_m', 'tip_error_max_m', 'rcm_error_max_m', 'periods',
                'plan_digest'):
        assert figures[key] == row[key], key
    assert sweep.main(['repeat', str(out), 'r0099']) == sweep.BAD_INPUT
    assert "no run 'r0099'; the runs: r0001 .. r0006" in capsys.readouterr().err


def test_the_same_out_with_a_changed_sweep_file_is_refused(example, tmp_path, capsys):
    code, out = example
    data = yaml.safe_load(EXAMPLE.read_text(encoding='utf-8'))
    data['monte_carlo']['runs'] = 4
    changed = _write(tmp_path, data)
    assert sweep.main([str(changed), '--out', str(out)]) == sweep.BAD_INPUT
    said = capsys.readouterr().err
    assert f'--out {out} holds the runs of another sweep ({EXAMPLE} as it was then; ' \
        'differs in 6 runs there, 8 in this file)' in said
    # The file as it was: nothing to run again.
    assert sweep.main([str(EXAMPLE), '--out', str(out)]) == 0
    assert 'sweep example, 6 runs (grid law 2 x monte carlo 3) into' in capsys.readouterr().err
    assert len(_journal(out)) == 6


def test_the_guide_shows_the_example_sweep_file_as_it_is():
    assert EXAMPLE.read_text(encoding='utf-8') in GUIDE.read_text(encoding='utf-8')


# Interrupted, then again. ----------------------------------------------------------

def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([str(PROGRAM), *args], cwd=cwd, text=True, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _stop_after(process: subprocess.Popen, out: Path, lines: int, how: int) -> str:
    deadline = time.monotonic() + WAIT_S
    while len(_journal(out)) < lines:
        assert process.poll() is None, process.communicate()[0]
        assert time.monotonic() < deadline, f'no {lines} journal lines in {WAIT_S} s'
        time.sleep(0.05)
    os.killpg(process.pid, how)  # the sweep and its workers, as a terminal's Ctrl-C does
    return process.communicate(timeout=WAIT_S)[0]


def test_an_interrupted_sweep_goes_on_without_running_a_finished_run_again(tmp_path):
    """Ctrl-C after the first run, SIGKILL (the sweep and its workers) after the second,
    then the rest, on a Dask LocalCluster the sweep starts this time: each run is in the
    journal once, and the tables hold them all."""
    path = _write(tmp_path, {'fixed': FIXED, 'grid': {'seed': [0, 1, 2, 3]}})
    out = tmp_path / 'out'
    args = [str(path), '--out', str(out), '--workers', '2']
    first = _start(args, tmp_path)
    said = _stop_after(first, out, 1, signal.SIGINT)
    assert first.returncode == sweep.INTERRUPTED, said
    done = re.search(r'eyerobot-sweep: interrupted: (\d+) of 4 runs done; the same command '
                     r'again goes on \(--out (.+)\)', said)
    assert done and done.group(2) == str(out), said
    # The tables hold what had ended when it stopped, and the line says so; a run that
    # ended as it stopped may be in the journal only (its result came back on another
    # thread as the Ctrl-C came; kept, not run again, below).
    tables = len(_csv_rows(out)) if (out / 'results.csv').exists() else 0
    assert int(done.group(1)) == tables <= len(_journal(out))
    second = _start(args, tmp_path)
    _stop_after(second, out, 2, signal.SIGKILL)
    kept = _journal(out)
    third = _start([*args, '--cluster', 'local'], tmp_path)
    said = third.communicate(timeout=WAIT_S)[0]
    assert third.returncode == 0, said
    assert f'; {len(kept)} done before' in said
    assert 'on a local Dask cluster at tcp://127.0.0.1:' in said and 'Warning' not in said
    journal = _journal(out)
    assert journal[:len(kept)] == kept
    assert sorted(r['run_id'] for r in journal) == [f'r{i:04d}' for i in range(1, 5)]
    assert [row['run_id'] for row in _csv_rows(out)] == [f'r{i:04d}' for i in range(1, 5)]
    assert 'Traceback' not in said


# On a Dask cluster. -----------------------------------------------------------------

@pytest.fixture(scope='module')
def dask_cluster(tmp_path_factory):
    """A Dask scheduler and two worker processes of one thread each, on 127.0.0.1, as the
    guide starts them (`dask scheduler`, `dask worker`); its address."""
    from distributed import Client

    folder = tmp_path_factory.mktemp('dask')
    address_file = folder / 'scheduler.json'
    scheduler = subprocess.Popen(
        [str(DASK), 'scheduler', '--host', '127.0.0.1', '--port', '0', '--no-dashboard',
         '--scheduler-file', str(address_file)], cwd=folder, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers = None
    try:
        deadline = time.monotonic() + WAIT_S
        while not address_file.exists() or not address_file.read_text().strip():
            assert scheduler.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        address = json.loads(address_file.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:')
        workers = subprocess.Popen(
            [str(DASK), 'worker', address, '--nworkers', '2', '--nthreads', '1', '--host',
             '127.0.0.1', '--no-dashboard'], cwd=folder, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with Client(address, timeout=WAIT_S) as client:
            client.wait_for_workers(2, timeout=WAIT_S)
        yield address
    finally:
        for process in (workers, scheduler):
            if process is not None and process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in (workers, scheduler):
            if process is not None:
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()


def test_on_a_dask_cluster_a_failed_run_is_recorded_and_the_others_finish(dask_cluster,
                                                                         tmp_path, capsys):
    path = _write(tmp_path, {'fixed': FIXED, 'grid': {
        'params': {'controller.entry_depth_m': [0.0, FAILING]}, 'seed': [0, 1, 2]}})
    out = tmp_path / 'out'
    assert sweep.main([str(path), '--out', str(out), '--scheduler', dask_cluster]) == 1
    said = capsys.readouterr()
    table = sweep.read_rows(out)
    assert [(row['run_id'], row['status']) for row in table] == [
        ('r0001', 'ok'), ('r0002', 'ok'), ('r0003', 'ok'),
        ('r0004', 'failed'), ('r0005', 'failed'), ('r0006', 'failed')]
    for row in table[3:]:
        assert row['error'] == "EntryError: entry step 'insert' would touch the retina " \
            '(439.2 um deep)'
        assert row['controller.entry_depth_m'] == FAILING and row['tip_error_rms_m'] is None
    assert all(row['final_state'] == 'DONE' for row in table[:3])
    # Two worker processes ran them, neither this one.
    pids = {record['worker'].rsplit(':', 1)[1] for record in _journal(out)}
    assert len(pids) == 2 and str(os.getpid()) not in pids
    assert 'the Dask cluster at tcp://127.0.0.1:' in said.err
    assert all('EntryError' in r['traceback'] for r in _journal(out)
               if r['status'] == 'failed')
    assert re.search(r'^\S+ +3 +3 ', said.out, re.M), said.out  # rcm: 3 ok, 3 failed
    # --retry-failed runs only the failed ones again (here: to fail again).
    assert sweep.main([str(path), '--out', str(out), '--scheduler', dask_cluster,
                       '--retry-failed']) == 1
    attempts = {row['run_id']: row['attempt'] for row in sweep.read_rows(out)}
    assert attempts == {'r0001': 1, 'r0002': 1, 'r0003': 1, 'r0004': 2, 'r0005': 2,
                        'r0006': 2}
    assert len(_journal(out)) == 9


def test_an_unreachable_scheduler_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, 'CONNECT_TIMEOUT_S', 1.0)
    path = _write(tmp_path, {'fixed': FIXED})
    code = sweep.main([str(path), '--out', str(tmp_path / 'out'), '--scheduler',
                       'tcp://127.0.0.1:9'])
    assert code == sweep.BAD_INPUT
    assert 'cannot reach the Dask scheduler at tcp://127.0.0.1:9' in capsys.readouterr().err


# The progress bar. ------------------------------------------------------------------

class _Terminal:
    def __init__(self, tty: bool):
        self.tty, self.text = tty, ''

    def isatty(self) -> bool:
        return self.tty

    def write(self, text: str) -> None:
        self.text += text

    def flush(self) -> None:
        pass


def test_progress_is_a_bar_on_a_terminal_and_a_line_per_run_elsewhere():
    record = {'run_id': 'r0002', 'status': 'failed', 'error': 'ValueError: no', 'worker': 'h:1'}
    bar = _Terminal(tty=True)
    progress = sweep.Progress(4, 1, 0, bar)
    progress.ended(record)
    progress.close()
    assert bar.text.startswith('\r[############............] 2/4 runs, 1 failed, 0:00')
    assert 'about 0:00 to go' in bar.text and bar.text.endswith('\n')
    lines = _Terminal(tty=False)
    progress = sweep.Progress(4, 1, 0, lines)
    progress.draw()
    progress.ended(record)
    progress.close()
    assert lines.text.splitlines() == [
        'eyerobot-sweep: r0002 failed: ValueError: no (h:1; 2/4 runs, 1 failed, 0:00, about '
        '0:00 to go)']


def test_the_journal_skips_a_line_cut_short_by_a_kill(tmp_path):
    path = tmp_path / 'journal.jsonl'
    path.write_text(json.dumps({'run_id': 'r0001', 'status': 'ok', 'attempt': 1}) + '\n' +
                    '{"run_id": "r0002", "sta')
    journal = sweep.Journal(path)
    assert list(journal.records) == ['r0001']
    journal.add({'run_id': 'r0002', 'status': 'failed'})
    journal.add({'run_id': 'r0001', 'status': 'failed'})
    journal.close()
    again = sweep.Journal(path)
    assert [(r['status'], r['attempt']) for r in again.records.values()] == [
        ('failed', 2), ('failed', 1)]
    again.close()
    path.write_text('{"run_id": "r0001"}\nnot a record\n')
    with pytest.raises(ValueError, match='journal.jsonl: line 2 is no record of a run'):
        sweep.Journal(path)

