"""A sweep's results: the table of its runs (results.csv, results.parquet), the summary
figure (summary.png) and the summary table printed at its end.

One row per finished run: its id and status (`ok`, `failed`) and a failed run's error,
the settings that make it repeatable (law, shape, fidelity, task, seed, each swept
parameter, and every parameter as JSON in `settings`), then the figures of
`Experiment.run()`, the worker that ran it and the attempt. Both files hold the same
table: a column of numbers is a column of numbers in both, one of lists or mixed values
JSON text in both.
"""

import csv
import json
import math
import os
from pathlib import Path

import numpy as np

from .experiment import KEYWORDS
from .sweep_file import Sweep

OK, FAILED = 'ok', 'failed'
UM, MN = 1e-6, 1e-3
# The settings' columns: the keywords' parameters as the run's settings hold them, and
# its task.
SETTING_COLUMNS = ('law', 'shape', 'fidelity', 'task', 'seed')
# What Experiment.run() returns that is a setting of the row, not a figure of it.
NOT_FIGURES = ('settings', 'seed', 'task')
# The summary figure's panels: (figure key, title, kind).
PANELS = (('tip_error_rms_m', 'tip error RMS', 'length'),
          ('tip_error_max_m', 'tip error max', 'length'),
          ('rcm_error_max_m', 'RCM error max', 'length'),
          ('trocar_force_max_n', 'trocar force max', 'force'),
          ('trace_sim_duration_s', 'trace time', 'time'))
CSV_NAME, PARQUET_NAME, FIGURE_NAME = 'results.csv', 'results.parquet', 'summary.png'


def setting(run, name: str):
    """A setting column of a run: a keyword's parameter from its settings, or its task."""
    if name == 'task':
        return run.task
    node, _, parameter = KEYWORDS[name].partition('.')
    return run.settings[node][parameter]


def rows(sweep: Sweep, records: dict[str, dict]) -> list[dict]:
    """A row per run of the sweep that finished (its latest record), in the sweep's order."""
    figure_keys = list(dict.fromkeys(key for run in sweep.runs if run.run_id in records
                                     for key in records[run.run_id]['figures']))
    swept = [key for key in sweep.swept if key not in SETTING_COLUMNS]
    found = []
    for run in sweep.runs:
        record = records.get(run.run_id)
        if record is None:
            continue
        row = {'run_id': run.run_id, 'status': record['status'], 'error': record['error']}
        row.update({name: setting(run, name) for name in SETTING_COLUMNS})
        row.update({key: run.swept[key] for key in swept})
        row.update({key: record['figures'].get(key) for key in figure_keys})
        row.update({'worker': record['worker'], 'attempt': record['attempt'],
                    'settings': json.dumps(run.settings, sort_keys=True)})
        found.append(row)
    return found


def _kind(values) -> str:
    """The type of a column: bool, int, float, str, or json (lists, mixed values)."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return 'bool'
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return 'int' if present else 'str'
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return 'float'
    if all(isinstance(v, str) for v in present):
        return 'str'
    return 'json'


def typed_columns(table: list[dict]) -> dict[str, tuple[str, list]]:
    """{column: (kind, values)}, the values as that kind (JSON text for json)."""
    columns = {}
    for name in (table[0] if table else {}):
        values = [row[name] for row in table]
        kind = _kind(values)
        if kind == 'float':
            values = [None if v is None else float(v) for v in values]
        elif kind == 'json':
            values = [None if v is None else json.dumps(v) for v in values]
        columns[name] = (kind, values)
    return columns


def _cell(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same float
    return str(value)


def write_tables(out: Path, table: list[dict]) -> tuple[Path, Path]:
    """results.csv and results.parquet in `out`, each written whole before it replaces
    the last (an interrupted write leaves the one before)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = typed_columns(table)
    csv_path, parquet_path = out / CSV_NAME, out / PARQUET_NAME
    partial = csv_path.with_name(csv_path.name + '.partial')
    with open(partial, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for i in range(len(table)):
            writer.writerow([_cell(values[i]) for _, values in columns.values()])
    os.replace(partial, csv_path)
    types = {'bool': pa.bool_(), 'int': pa.int64(), 'float': pa.float64(),
             'str': pa.string(), 'json': pa.string()}
    arrow = pa.table({name: pa.array(values, type=types[kind])
                      for name, (kind, values) in columns.items()})
    partial = parquet_path.with_name(parquet_path.name + '.partial')
    pq.write_table(arrow, partial)
    os.replace(partial, parquet_path)
    return csv_path, parquet_path


def read_rows(out: Path) -> list[dict]:
    """The rows of results.parquet, typed as they were written."""
    import pyarrow.parquet as pq

    return pq.read_table(out / PARQUET_NAME).to_pylist()


def _finite(values) -> np.ndarray:
    array = np.array([v for v in values if v is not None], dtype=float)
    return array[np.isfinite(array)]


def laws_of(table: list[dict]) -> list[str]:
    return list(dict.fromkeys(row['law'] for row in table))


def summary_lines(table: list[dict]) -> list[str]:
    """Per law: its runs ok and failed, the median and max of the tip figures [um]."""
    laws = laws_of(table)
    width = max([3, *map(len, laws)]) + 2
    lines = [f"{'':<{width}}{'runs':^14}  {'tip error RMS [um]':^20}  {'tip error max [um]':^20}",
             f"{'law':<{width}}{'ok':>6}{'failed':>8}  {'median':>10}{'max':>10}  "
             f"{'median':>10}{'max':>10}"]
    for law in laws:
        runs = [row for row in table if row['law'] == law]
        ok = [row for row in runs if row['status'] == OK]
        cells = []
        for key in ('tip_error_rms_m', 'tip_error_max_m'):
            values = _finite(row.get(key) for row in ok) / UM
            cells += [f'{np.median(values):10.4f}', f'{values.max():10.4f}'] if len(values) \
                else [f"{'-':>10}", f"{'-':>10}"]
        lines.append(f'{law:<{width}}{len(ok):>6}{len(runs) - len(ok):>8}  {cells[0]}{cells[1]}'
                     f'  {cells[2]}{cells[3]}')
    return [line.rstrip() for line in lines]


def summary_figure(path: Path, sweep: Sweep, table: list[dict]) -> Path:
    """Each figure's distribution per law: a box of the ok runs and each run a point,
    a panel per figure, each in the unit that shows it; matplotlib's Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from eyerobot_recording.plot import length_unit

    laws = laws_of(table)
    ok = [row for row in table if row['status'] == OK]
    failed = len(table) - len(ok)
    fig = Figure(figsize=(11.0, 7.0), dpi=110, layout='constrained')
    FigureCanvasAgg(fig)
    fig.suptitle(f'sweep {sweep.name}: {len(table)} of {len(sweep.runs)} runs, {len(ok)} ok, '
                 f'{failed} failed  ({sweep.layout})', fontsize=10.5)
    axes = fig.subplots(2, 3).ravel()
    for ax, (key, title, kind) in zip(axes[:len(PANELS)], PANELS, strict=True):
        groups = [_finite(row.get(key) for row in ok if row['law'] == law) for law in laws]
        every = np.concatenate(groups) if groups else np.empty(0)
        if kind == 'length':
            unit, factor = length_unit(every)
        else:
            unit, factor = ('mN', 1 / MN) if kind == 'force' else ('s, sim', 1.0)
        ax.set_title(f'{title} [{unit}]', fontsize=10)
        filled = [i for i, values in enumerate(groups) if len(values)]
        if filled:
            ax.boxplot([groups[i] * factor for i in filled], positions=filled, widths=0.5,
                       showfliers=False)
        for i in filled:  # each run a point, spread across the box
            spread = np.linspace(-0.15, 0.15, len(groups[i])) if len(groups[i]) > 1 else [0.0]
            ax.plot(i + np.asarray(spread), groups[i] * factor, 'o', color='C0', ms=4,
                    alpha=0.6)
        ax.set_xticks(range(len(laws)), laws, fontsize=9)
        ax.set_xlim(-0.6, len(laws) - 0.4)
        ax.grid(axis='y', alpha=0.3)
        if not filled:
            ax.text(0.5, 0.5, 'no value', transform=ax.transAxes, ha='center', color='C3')
    counts = axes[len(PANELS)]
    counts.axis('off')
    counts.text(0.0, 1.0, '\n'.join(summary_lines(table)), family='monospace', fontsize=7,
                va='top', transform=counts.transAxes)
    fig.savefig(path, format='png')
    return path


def same_figure(a, b) -> bool:
    """Two figures of a run alike: equal, or both NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
