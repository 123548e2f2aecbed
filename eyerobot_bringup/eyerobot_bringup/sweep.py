"""`eyerobot-sweep SWEEP.yaml`: many experiments, in parallel, into one table.

The sweep file (eyerobot_bringup.sweep_file) gives a grid of settings, a Monte Carlo of
drawn ones, or both; each run is an `Experiment(...).run()` in a worker process: this
machine's (`--workers N`) or a Dask cluster's (`--scheduler tcp://HOST:PORT`, or
`--cluster local` for one of this machine's processes). Each run's record goes into the
output directory's journal as it ends, so a sweep interrupted goes on where it stopped
when run again with the same --out; the tables (results.csv, results.parquet), the
summary figure (summary.png) and the printed summary come from the journal.
`eyerobot-sweep repeat DIR RUN_ID` runs one run again from its row. The guide:
docs/guides/sweeps.md.
"""

import argparse
import concurrent.futures
import json
import multiprocessing
import os
import signal
import socket
import sys
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path

from eyerobot_common.cli import quiet_on_closed_pipe

from .experiment import Experiment
from .sweep_file import Run, Sweep, SweepError, read
from .sweep_results import (
    FAILED,
    FIGURE_NAME,
    NOT_FIGURES,
    OK,
    PARQUET_NAME,
    read_rows,
    rows,
    same_figure,
    summary_figure,
    summary_lines,
    write_tables,
)

PROG = 'eyerobot-sweep'
BAD_INPUT, INTERRUPTED = 2, 130
PLAN_NAME, JOURNAL_NAME, COPY_NAME = 'plan.json', 'journal.jsonl', 'sweep.yaml'
PLAN_FORMAT = 1
# What differs between two runs of the same settings, and is no figure of the run.
TIMES = ('wall_duration_s', 'cpu_duration_s')
REDRAW_S = 1.0  # the progress bar's redraw period, and the longest wait for a run [s]
CONNECT_TIMEOUT_S = 20.0  # to reach a Dask scheduler


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: stop, keep what finished."""


def _stop(*_) -> None:
    raise Interrupted


# The work of a worker process. -------------------------------------------------------

def _ignore_sigint() -> None:
    """A local worker leaves Ctrl-C to the sweep, which ends it (the terminal sends it to
    every process of the group)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_one(run_id: str, kwargs: dict) -> dict:
    """One run, in a worker: its record (status, error, figures, the worker's host and
    pid). A run that raises is a failed run, with its error; this never raises for it."""
    worker = f'{socket.gethostname()}:{os.getpid()}'
    try:
        figures = Experiment(**kwargs).run()
    except Exception as error:  # the run's failure, recorded: the sweep goes on
        return {'run_id': run_id, 'status': FAILED, 'error': _error_text(error),
                'traceback': traceback.format_exc(), 'figures': {}, 'worker': worker}
    return {'run_id': run_id, 'status': OK, 'error': '', 'traceback': '',
            'figures': {k: _plain(v) for k, v in figures.items() if k not in NOT_FIGURES},
            'worker': worker}


def _error_text(error: BaseException) -> str:
    text = ' '.join(str(error).split())
    return f'{type(error).__name__}: {text}' if text else type(error).__name__


def _plain(value):
    """A figure as JSON holds it (numpy's numbers as Python's)."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


# Where the runs run. -----------------------------------------------------------------

class LocalWorkers:
    """Worker processes of this machine (concurrent.futures), each a new interpreter
    (spawned: nothing of this process's state or threads, and nothing left running after
    the pool)."""

    def __init__(self, workers: int):
        self.slots = workers
        self.window = workers  # runs in flight: a worker that dies takes only these along
        self.where = f'{workers} local worker process{"es" if workers > 1 else ""}'
        self._start()

    def _start(self) -> None:
        self.pool = concurrent.futures.ProcessPoolExecutor(
            self.slots, mp_context=multiprocessing.get_context('spawn'),
            initializer=_ignore_sigint)

    def submit(self, run: Run) -> concurrent.futures.Future:
        return self.pool.submit(run_one, run.run_id, run.kwargs)

    def lost(self, error: BaseException) -> str | None:
        """If `error` says the pool broke (a worker died): a new pool, and why."""
        broken = concurrent.futures.process.BrokenProcessPool
        if not isinstance(error, broken):
            return None
        try:  # the pool's runs in flight all say so: a new pool once
            self.pool.submit(int).cancel()
        except broken:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self._start()
        return 'a worker process died while this run was in flight (this run or another ' \
            'in flight killed it)'

    def close(self, now: bool = False) -> None:
        processes = list(getattr(self.pool, '_processes', {}).values())
        self.pool.shutdown(wait=not now, cancel_futures=True)
        if now:  # Python 3.14's terminate_workers(); 3.11 has only the processes
            for process in processes:
                process.kill()


class DaskWorkers:
    """The workers of a Dask cluster, through its scheduler (`address`), or of a
    LocalCluster of `workers` processes on 127.0.0.1, started here."""

    def __init__(self, address: str | None = None, workers: int = 1):
        import logging

        from distributed import Client, LocalCluster

        self.cluster = None
        if address is None:
            # Its worker processes inherit Ctrl-C ignored (the terminal sends it to them
            # too): the sweep stops them.
            before = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self.cluster = LocalCluster(n_workers=workers, processes=True,
                                            threads_per_worker=1, host='127.0.0.1',
                                            dashboard_address='127.0.0.1:0',
                                            silence_logs=logging.ERROR)
            finally:
                signal.signal(signal.SIGINT, before)
            address = self.cluster.scheduler_address
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as error:
            self.close()
            raise ConnectionError(f'cannot reach the Dask scheduler at {address}: '
                                  f'{_error_text(error)}') from None
        self.executor = self.client.get_executor(pure=False)  # a run twice runs twice
        self.slots = sum(self.client.nthreads().values())
        self.window = None  # every run at once: the scheduler spreads them
        kind = 'a local Dask cluster' if self.cluster is not None else 'the Dask cluster'
        self.where = f'{kind} at {address} ({self.slots} worker threads now)'

    def submit(self, run: Run) -> concurrent.futures.Future:
        return self.executor.submit(run_one, run.run_id, run.kwargs)

    def lost(self, error: BaseException) -> None:
        return None  # the scheduler gives a dead worker's runs to others

    def close(self, now: bool = False) -> None:
        for part in ('executor', 'client', 'cluster'):
            thing = getattr(self, part, None)
            if thing is None:
                continue
            try:
                thing.shutdown(wait=False) if part == 'executor' else thing.close()
            except Exception:  # closing after a scheduler that has gone: nothing to keep
                pass


# The output directory: the plan, the journal. ----------------------------------------

def _plan(sweep: Sweep, source: Path) -> dict:
    return {'format': PLAN_FORMAT, 'name': sweep.name, 'sweep_file': str(source),
            'digest': sweep.digest(), 'layout': sweep.layout,
            'runs': [run.plain() for run in sweep.runs]}


def _difference(before: dict, sweep: Sweep) -> str:
    """The first thing that differs between the plan in a directory and this sweep."""
    old = {run['run_id']: run for run in before.get('runs', [])}
    if len(old) != len(sweep.runs):
        return f'{len(old)} runs there, {len(sweep.runs)} in this file'
    for run in sweep.runs:
        was = old.get(run.run_id)
        if was is None:
            return f'no run {run.run_id} there'
        for part in ('kwargs', 'settings'):
            now = json.loads(json.dumps(getattr(run, part)))
            if was.get(part) != now:
                keys = sorted(set(was.get(part, {})) | set(now))
                changed = [k for k in keys if was.get(part, {}).get(k) != now.get(k)]
                return f"run {run.run_id}'s {part} ({', '.join(changed)})"
    return 'its digest'


def prepare_out(out: Path, sweep: Sweep, source: Path) -> bool:
    """The output directory ready for this sweep: new (the plan and a copy of the file
    written), or one of the same sweep's (True: going on). ValueError if it holds
    anything else."""
    plan = out / PLAN_NAME
    if out.exists() and not out.is_dir():
        raise ValueError(f'--out {out}: not a directory')
    if plan.exists():
        try:
            before = json.loads(plan.read_text(encoding='utf-8'))
        except (OSError, ValueError) as error:
            raise ValueError(f'--out {out}: {PLAN_NAME} unreadable ({error})') from None
        if before.get('digest') != sweep.digest():
            raise ValueError(
                f'--out {out} holds the runs of another sweep ({before.get("sweep_file")} as '
                f'it was then; differs in {_difference(before, sweep)}): give a new --out, '
                'or run the sweep file as it was')
        return True
    if out.exists() and any(out.iterdir()):
        raise ValueError(f'--out {out}: not empty and no sweep of ours ({PLAN_NAME}): give '
                         'a new or empty directory')
    out.mkdir(parents=True, exist_ok=True)
    (out / COPY_NAME).write_text(source.read_text(encoding='utf-8'), encoding='utf-8')
    partial = plan.with_name(plan.name + '.partial')
    partial.write_text(json.dumps(_plan(sweep, source), indent=1), encoding='utf-8')
    os.replace(partial, plan)
    return False


class Journal:
    """The records of the runs that ended, one JSON line each, written (and flushed to
    disk) as each ends; a later record of a run replaces its earlier one."""

    def __init__(self, path: Path):
        self.path = path
        self.records: dict[str, dict] = {}
        text = path.read_text(encoding='utf-8') if path.exists() else ''
        if text and not text.endswith('\n'):
            # The last line of a sweep killed while writing it: gone, its run runs again.
            text = text[:text.rfind('\n') + 1]
            path.write_text(text, encoding='utf-8')
        for number, line in enumerate(text.splitlines(), 1):
            try:
                record = json.loads(line)
                self.records[record['run_id']] = record
            except (ValueError, TypeError, KeyError):
                raise ValueError(f'{path}: line {number} is no record of a run') from None
        self._stream = open(path, 'a', encoding='utf-8')

    def add(self, record: dict) -> dict:
        before = self.records.get(record['run_id'])
        record = {**record, 'attempt': (before['attempt'] + 1) if before else 1,
                  'finished': datetime.now(UTC).isoformat(timespec='seconds')}
        # Ctrl-C (SIGINT, SIGTERM: Interrupted) waits until the line is written and the
        # record kept: the journal and what the tables are made from stay the same.
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            self._stream.write(json.dumps(record) + '\n')
            self._stream.flush()
            os.fsync(self._stream.fileno())
            self.records[record['run_id']] = record
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
        return record

    def close(self) -> None:
        self._stream.close()


# Progress. ---------------------------------------------------------------------------

class Progress:
    """Runs done, failed and in all, the time since the start and an estimate of the
    rest: a bar redrawn on a terminal's stderr, else a line per run."""

    def __init__(self, total: int, done: int, failed: int, stream=sys.stderr):
        self.total, self.done, self.failed = total, done, failed
        self.stream = stream
        self.bar = stream.isatty()
        self.started, self.done_here = time.monotonic(), 0

    def _status(self) -> str:
        elapsed = time.monotonic() - self.started
        left = self.total - self.done
        estimate = '' if not self.done_here or not left else \
            f', about {_duration(elapsed / self.done_here * left)} to go'
        return f'{self.done}/{self.total} runs, {self.failed} failed, ' \
            f'{_duration(elapsed)}{estimate}'

    def ended(self, record: dict) -> None:
        self.done += 1
        self.done_here += 1
        self.failed += record['status'] == FAILED
        if self.bar:
            self.draw()
            return
        said = f"{record['run_id']} {record['status']}"
        if record['status'] == FAILED:
            said += f": {record['error']}"
        print(f"{PROG}: {said} ({record['worker'] or 'its worker lost'}; {self._status()})",
              file=self.stream, flush=True)

    def draw(self) -> None:
        if not self.bar:
            return
        width = 24
        filled = width * self.done // max(self.total, 1)
        self.stream.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self._status()}\x1b[K")
        self.stream.flush()

    def close(self) -> None:
        if self.bar:
            self.draw()
            self.stream.write('\n')
            self.stream.flush()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}' \
        if seconds >= 3600 else f'{seconds // 60}:{seconds % 60:02d}'


# The sweep. --------------------------------------------------------------------------

def run_sweep(todo: list[Run], workers, journal: Journal, progress: Progress) -> None:
    """Each run of `todo` on `workers`, its record into the journal as it ends; raises
    Interrupted (from the signal handlers) with the rest left for the next time."""
    pending = list(reversed(todo))
    in_flight: dict[concurrent.futures.Future, Run] = {}
    while pending or in_flight:
        while pending and (workers.window is None or len(in_flight) < workers.window):
            run = pending.pop()
            in_flight[workers.submit(run)] = run
        done, _ = concurrent.futures.wait(in_flight, timeout=REDRAW_S,
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        for future in done:
            run = in_flight.pop(future)
            try:
                record = future.result()
            except Exception as error:  # the worker, not the run: it died, or was lost
                why = workers.lost(error)
                record = {'run_id': run.run_id, 'status': FAILED,
                          'error': f'{type(error).__name__}: {why}' if why else
                          _error_text(error),
                          'traceback': '', 'figures': {}, 'worker': ''}
            progress.ended(journal.add(record))
        progress.draw()


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog=PROG, description='Run the experiments of a sweep file (a grid of settings, a '
        'Monte Carlo of drawn ones, or both) in parallel, into results.csv, '
        'results.parquet and summary.png in --out; interrupted, it goes on where it stopped '
        'when run again with the same --out. Exit codes: 0 every run ok, 1 a run failed '
        '(its error is in the tables), 2 bad input (nothing ran), 130 interrupted.',
        epilog=f'{PROG} repeat DIR RUN_ID runs one run of a sweep again from its row and '
        f'compares the figures ({PROG} repeat --help). The guide: docs/guides/sweeps.md.')
    parser.add_argument('sweep_file', type=Path, metavar='SWEEP.yaml',
                        help='the sweep file (docs/guides/sweeps.md)')
    parser.add_argument('--out', type=Path, default=None, metavar='DIR',
                        help='output directory: new, empty, or one of this sweep to go on '
                        'with (default: runs/sweep-<date-time>)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                       help="a Dask cluster's scheduler, whose workers run the runs "
                       '(default: local worker processes)')
    where.add_argument('--cluster', choices=('local',), default=None,
                       help='local: start a Dask LocalCluster of --workers processes on '
                       '127.0.0.1 and run on it')
    parser.add_argument('--workers', type=int, default=None, metavar='N',
                        help="local worker processes, or the LocalCluster's (default: the "
                        'CPU count); not with --scheduler')
    parser.add_argument('--retry-failed', action='store_true',
                        help='run the failed runs of --out again (default: a run that '
                        'ended, ok or failed, is not run again)')
    parser.add_argument('--check', action='store_true',
                        help='check the sweep file and list its runs; run nothing')
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error('--workers must be >= 1')
    if args.workers is not None and args.scheduler:
        parser.error('--workers is the local processes\' count; the cluster of --scheduler '
                     'has its own')
    if args.scheduler and '://' not in args.scheduler:
        parser.error(f'--scheduler takes an address such as tcp://127.0.0.1:8786, got '
                     f'{args.scheduler!r}')
    if args.out is None:
        args.out = Path('runs') / datetime.now().strftime('sweep-%Y%m%d-%H%M%S')
    return args


def _list_runs(sweep: Sweep) -> None:
    print(f'{sweep.path}: {len(sweep.runs)} runs ({sweep.layout}), sweep {sweep.name}')
    for run in sweep.runs:
        varied = ', '.join(f'{key} {_short(value)}' for key, value in run.swept.items())
        print(f'  {run.run_id}  {varied}')


def _short(value) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, list):
        return '[' + ', '.join(_short(v) for v in value) + ']'
    return str(value)


def sweep_main(argv) -> int:
    args = parse_args(argv)
    try:
        sweep = read(args.sweep_file)
    except SweepError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return BAD_INPUT
    if args.check:
        _list_runs(sweep)
        return 0
    try:
        going_on = prepare_out(args.out, sweep, args.sweep_file)
    except (ValueError, OSError) as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return BAD_INPUT
    try:
        journal = Journal(args.out / JOURNAL_NAME)
    except ValueError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return BAD_INPUT
    records = journal.records
    todo = [run for run in sweep.runs if run.run_id not in records or
            (args.retry_failed and records[run.run_id]['status'] == FAILED)]
    finished = [r for r in records.values() if r['status'] == OK or not args.retry_failed]
    print(f'{PROG}: sweep {sweep.name}, {len(sweep.runs)} runs ({sweep.layout}) into '
          f'{args.out}' + (f'; {len(sweep.runs) - len(todo)} done before' if going_on else ''),
          file=sys.stderr)
    progress = Progress(len(sweep.runs), len(finished),
                        sum(r['status'] == FAILED for r in finished))
    code, workers = 0, None
    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if todo:
            count = min(args.workers or os.cpu_count() or 1, len(todo))
            if args.scheduler or args.cluster:
                workers = DaskWorkers(args.scheduler, count)
            else:
                workers = LocalWorkers(count)
            print(f'{PROG}: {len(todo)} to run on {workers.where}', file=sys.stderr)
            progress.draw()
            run_sweep(todo, workers, journal, progress)
    except Interrupted:
        code = INTERRUPTED
    except ConnectionError as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        code = BAD_INPUT
    finally:
        for number in previous:  # what ended is kept: a second Ctrl-C waits for the tables
            signal.signal(number, signal.SIG_IGN)
        progress.close()
        if workers is not None:
            workers.close(now=code != 0)
        journal.close()
    try:
        return code if code == BAD_INPUT else _finish(sweep, args.out, records, code)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _finish(sweep: Sweep, out: Path, records: dict, code: int) -> int:
    """The tables, the figure and the summary from the journal's records."""
    table = rows(sweep, records)
    paths = write_tables(out, table) if table else ()
    if table:
        summary_figure(out / FIGURE_NAME, sweep, table)
        print('\n'.join(summary_lines(table)))
    failed = sum(row['status'] == FAILED for row in table)
    if code == INTERRUPTED:
        print(f'{PROG}: interrupted: {len(table)} of {len(sweep.runs)} runs done; the '
              f'same command again goes on (--out {out})', file=sys.stderr)
        return code
    names = ', '.join(p.name for p in (*paths, out / FIGURE_NAME))
    print(f'{PROG}: {len(table)} runs, {len(table) - failed} ok, {failed} failed: {names} '
          f'in {out}' + ('; --retry-failed runs the failed ones again' if failed else ''),
          file=sys.stderr)
    return 1 if failed else 0


# Repeating a run. --------------------------------------------------------------------

def repeat_args(argv):
    parser = argparse.ArgumentParser(
        prog=f'{PROG} repeat', description='Run one run of a sweep again, in this process, '
        'from its row of DIR/results.parquet (its settings and task), and compare its '
        'figures with the row\'s (the wall and CPU times aside). Exit codes: 0 the same '
        'figures, 1 not (or the run failed), 2 bad input.')
    parser.add_argument('out', type=Path, metavar='DIR', help="the sweep's output directory")
    parser.add_argument('run_id', metavar='RUN_ID', help='the run, e.g. r0003')
    return parser.parse_args(argv)


def find_row(out: Path, run_id: str) -> dict:
    """The row of a run in DIR/results.parquet; ValueError if there is none."""
    if not (out / PARQUET_NAME).is_file():
        raise ValueError(f"{out}: no {PARQUET_NAME}: is it a sweep's --out, and has a run "
                         'of it ended?')
    try:
        table = read_rows(out)
    except (OSError, ValueError) as error:  # pyarrow's ArrowInvalid is a ValueError
        raise ValueError(f'{out / PARQUET_NAME}: unreadable ({error})') from None
    row = next((r for r in table if r['run_id'] == run_id), None)
    if row is None:
        ids = [r['run_id'] for r in table]
        raise ValueError(f'{out}: no run {run_id!r}; the runs: {ids[0]} .. {ids[-1]}'
                         if ids else f'{out}: no run in {PARQUET_NAME}')
    return row


def repeat(row: dict) -> dict:
    """A run's figures again, from its row: its settings (every parameter) and task."""
    return Experiment(params=json.loads(row['settings']), task=row['task']).run()


def repeat_main(argv) -> int:
    args = repeat_args(argv)
    try:
        row = find_row(args.out, args.run_id)
    except ValueError as error:
        print(f'{PROG} repeat: {error}', file=sys.stderr)
        return BAD_INPUT
    try:
        figures = repeat(row)
    except Exception as error:  # the run failed again, as its row may say
        said = f"failed: {row['error']}" if row['status'] == FAILED else 'ok'
        print(f'{args.run_id} failed: {_error_text(error)} (its row: {said})')
        return 1
    compared = [key for key in row if key in figures and key not in TIMES and
                key not in NOT_FIGURES]
    differ = [key for key in compared if not same_figure(row[key], figures[key])]
    if row['status'] != OK:
        print(f'{args.run_id} ran ({figures["final_state"]}); its row says it failed: '
              f"{row['error']}")
        return 1
    for key in differ:
        print(f'  {key}: {row[key]!r} in the row, {figures[key]!r} again')
    print(f'{args.run_id}: ' + (f'{len(differ)} of {len(compared)} figures differ'
                                if differ else f'the same {len(compared)} figures (the wall '
                                f'and CPU times aside: {figures["wall_duration_s"]:.2f} s '
                                f"now, {row['wall_duration_s']:.2f} s then)"))
    return 1 if differ else 0


@quiet_on_closed_pipe
def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ['repeat']:
        return repeat_main(argv[1:])
    return sweep_main(argv)


if __name__ == '__main__':
    sys.exit(main())
