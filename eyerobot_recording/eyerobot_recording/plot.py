"""The picture of a run: planned and traced path in the drawing plane, the errors in time."""

from pathlib import Path

import numpy as np

from eyerobot_common import graph
from eyerobot_common.figures import figure_format

from .analysis import analyse, figures_of, finite_values
from .reader import as_bag


def _runs(mask: np.ndarray, values: np.ndarray) -> np.ndarray:
    """values with NaN where mask is False, so that a line breaks between the runs."""
    out = np.array(values, dtype=np.float64, copy=True)
    out[~mask] = np.nan
    return out


def _note(ax, lines: list[str]) -> None:
    ax.text(0.5, 0.5, '\n'.join(lines), transform=ax.transAxes, ha='center', va='center',
            fontsize=9.5, color='C3', linespacing=1.6)


def _summary_line(figures: dict) -> str:
    def value(key, unit, digits):
        v = figures[key]
        return 'n/a' if v is None else f'{v:.{digits}f} {unit}'
    dropped = figures['dropped_messages']
    return (f"wall {value('wall_duration_s', 's', 3)}, sim {value('sim_duration_s', 's', 3)}   "
            f"samples reached "
            f"{figures['samples_reached']} of {figures['samples_planned']} planned   servo_jp "
            f"{value('control_rate_wall_hz', 'per wall s', 1)}   dropped "
            f"{'n/a' if dropped is None else dropped}")


def plot(bag, png_path: str | Path, scene=None, run=None) -> Path:
    """A picture of the run, titled with it (analysis.run_title: shape, law, simulator,
    date): planned and tip path in the drawing plane [mm], then tip error and RCM error
    against time [s] while TRACKING, each in the unit that shows it (length_unit). Says
    on the figure what the bag lacks. The format follows the file's extension
    (eyerobot_common.figures); matplotlib's Agg canvas directly (no pyplot, no display).
    `run`: the bag's analysis (analysis.analyse) if the caller has it already."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .analysis import run_title

    fmt = figure_format(png_path)
    bag = as_bag(bag)
    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    if run is None:
        run = analyse(bag, scene)
    figures = figures_of(bag, run)
    fig = Figure(figsize=(8.0, 10.5), dpi=110, layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 1, height_ratios=[3.2, 1, 1])
    ax_path = fig.add_subplot(grid[0])
    ax_tip = fig.add_subplot(grid[1])
    ax_rcm = fig.add_subplot(grid[2], sharex=ax_tip)
    title = ' \u00b7 '.join(t for t in (run_title(run), bag.path.name) if t)
    if bag.recovered:
        title += (f'  (recovered from a truncated or damaged file: {bag.message_count} '
                  'messages kept)')
    fig.suptitle(f'{title}\n{_summary_line(figures)}', fontsize=10.5)

    # The drawing plane. Only the plan and the tracked tip set the limits; the tip's
    # approach and holds are drawn but may leave the frame.
    tip_label = {graph.SIM_TIP_POSE.name: 'true tip (sim/tip_pose)',
                 graph.MEASURED_CP.name: 'measured tip (measured_cp)'}.get(run.tip_topic, 'tip')
    has_plan = run.planned is not None and len(run.planned) > 0
    if has_plan:
        xy = scene.base_to_plane(run.planned)[:, :2] * 1e3
        ax_path.plot(xy[:, 0], xy[:, 1], '-', color='C0', lw=2.4, alpha=0.5,
                     label=f'planned path ({len(xy)} samples)')
        ax_path.plot(xy[:1, 0], xy[:1, 1], 'o', color='C0', ms=6, label='first sample')
    if len(run.positions):
        tip_xy = scene.base_to_plane(run.positions)[:, :2] * 1e3
        tracked = run.tracking.any()
        if (~run.tracking).any():
            ax_path.plot(*_runs(~run.tracking, tip_xy).T, '-', color='0.6', lw=0.8,
                         label=f'{tip_label}, not tracking',
                         scalex=not (has_plan or tracked), scaley=not (has_plan or tracked))
        if tracked:
            ax_path.plot(*_runs(run.tracking, tip_xy).T, '-', color='C3', lw=0.9,
                         label=f'{tip_label}, tracking')
    path_missing = []
    if not has_plan:
        path_missing.append(f'no {graph.PLANNED_PATH.name} in the bag')
    if run.tip_topic is None:
        path_missing.append(f'no {graph.SIM_TIP_POSE.name} nor {graph.MEASURED_CP.name} in the bag')
    if has_plan or len(run.positions):
        ax_path.set_aspect('equal', adjustable='datalim')
        ax_path.margins(0.08)
        ax_path.legend(loc='upper center', bbox_to_anchor=(0.5, -0.09), ncols=2, fontsize=8,
                       frameon=False)
        if path_missing:
            ax_path.set_title('; '.join(path_missing), fontsize=9, color='C3')
    else:
        ax_path.set_xticks([])
        ax_path.set_yticks([])
        _note(ax_path, ['nothing to draw in the drawing plane:'] + path_missing)
    ax_path.grid(True, alpha=0.3)
    ax_path.set_xlabel('drawing plane x [mm]')
    ax_path.set_ylabel('drawing plane y [mm]')

    # The errors against time.
    t = (run.pose_ns - (run.start_ns or 0)) * 1e-9
    for ax, values, name, colour in ((ax_tip, run.tip_error, 'tip error', 'C3'),
                                     (ax_rcm, run.rcm_error, 'RCM error', 'C2')):
        ax.grid(True, alpha=0.3)
        unit, factor = length_unit(values)
        ax.set_ylabel(f'{name} [{unit}]')
        finite = finite_values(values)
        if len(finite):
            ax.plot(t, values * factor, '-', color=colour, lw=0.9)
            rms = float(np.sqrt(np.mean(finite ** 2)))
            ax.set_title(f'{name} while tracking: rms {rms * factor:.3g} {unit}, max '
                         f'{finite.max() * factor:.3g} {unit} ({len(finite)} poses)',
                         fontsize=9)
            ax.set_ylim(bottom=0)
            continue
        why = []
        if run.tip_topic is None:
            why.append(f'no {graph.SIM_TIP_POSE.name} nor {graph.MEASURED_CP.name}')
        if graph.CONTROLLER_STATUS.name in run.missing:
            why.append(f'no {graph.CONTROLLER_STATUS.name}: cannot tell when the controller '
                       'was tracking')
        elif run.tip_topic and not run.tracking.any():
            why.append('no tip pose logged while the controller was TRACKING')
        if name == 'tip error' and not has_plan:
            why.append(f'no {graph.PLANNED_PATH.name} to measure against')
        ax.set_yticks([])
        _note(ax, [f'no {name} to show:'] + (why or ['nothing to show']))
    if run.start_ns is not None:
        ax_tip.set_xlim(0, max((run.end_ns - run.start_ns) * 1e-9, 1e-9))
    ax_rcm.set_xlabel('time since the start of the bag [s]')
    png_path = Path(png_path)
    fig.savefig(png_path, format=fmt)
    return png_path


def length_unit(values_m) -> tuple[str, float]:
    """The unit that shows lengths of this size: (name, factor from m): nm below 1 um,
    um below 1 mm, else mm (by the largest finite value)."""
    finite = finite_values(np.abs(np.asarray(values_m, dtype=np.float64)))
    largest = float(finite.max()) if len(finite) else 0.0
    if largest < 1e-6:
        return 'nm', 1e9
    if largest < 1e-3:
        return '\u00b5m', 1e6
    return 'mm', 1e3


def _draw_paths(ax, labelled_runs, scene) -> None:
    """The planned path (of the first run that has one) and each run's tip while
    TRACKING, in the drawing plane [mm]."""
    planned_drawn = False
    for i, (label, run) in enumerate(labelled_runs):
        if run.planned is not None and len(run.planned) and not planned_drawn:
            xy = scene.base_to_plane(run.planned)[:, :2] * 1e3
            ax.plot(xy[:, 0], xy[:, 1], '-', color='0.55', lw=3.0, alpha=0.5,
                    label='planned path')
            planned_drawn = True
        if run.tracking.any():
            tip_xy = scene.base_to_plane(run.positions)[:, :2] * 1e3
            ax.plot(*_runs(run.tracking, tip_xy).T, '-', color=f'C{i % 10}', lw=0.9,
                    label=label)
    ax.set_aspect('equal', adjustable='datalim')
    ax.grid(True, alpha=0.3)
    ax.set_xlabel('drawing plane x [mm]')
    ax.set_ylabel('drawing plane y [mm]')
    ax.legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.08), ncols=2,
              frameon=False)


def plot_runs(runs: list[tuple[str, object]], path: str | Path, scene=None) -> Path:
    """A figure comparing runs (label, Analysis) of one plan (`eyerobot-bag compare`):
    their tip paths while TRACKING over the planned path in the drawing plane [mm],
    then the tip error and the RCM error against how far along the planned path the
    tip is (analysis.path_positions: the same scale for every run) [mm], laid over each
    other. The format follows the file's extension (figure_format)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .analysis import path_positions, run_title

    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    fmt = figure_format(path)
    fig = Figure(figsize=(8.0, 11.0), dpi=110, layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 1, height_ratios=[2.6, 1, 1])
    ax_path = fig.add_subplot(grid[0])
    ax_tip = fig.add_subplot(grid[1])
    ax_rcm = fig.add_subplot(grid[2], sharex=ax_tip)
    _draw_paths(ax_path, runs, scene)
    ax_path.set_title('the true tip while tracing', fontsize=10)
    fig.suptitle('\n'.join(f'{chr(65 + i) if i < 26 else i}: {label} ({run_title(run)})'
                           for i, (label, run) in enumerate(runs)), fontsize=9.5)
    for ax, attribute, name in ((ax_tip, 'tip_error', 'tip error'),
                                (ax_rcm, 'rcm_error', 'RCM error')):
        unit, factor = length_unit(np.concatenate([getattr(run, attribute)
                                                   for _, run in runs]))
        for i, (label, run) in enumerate(runs):
            along = path_positions(run) * 1e3
            values = getattr(run, attribute)
            keep = np.isfinite(along) & np.isfinite(values)
            if keep.any():
                ax.plot(along[keep], values[keep] * factor, '-', lw=0.8, color=f'C{i % 10}',
                        label=label)
        ax.set_ylabel(f'{name} [{unit}]')
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, ncols=3)
    ax_rcm.set_xlabel('along the planned path [mm]')
    path = Path(path)
    fig.savefig(path, format=fmt)
    return path


def plot_comparison(runs: list[tuple[str, object]], png_path: str | Path, scene=None,
                    steps: list[tuple[str, object, object]] = ()) -> Path:
    """A PNG comparing runs (label, bag) of one plan: each run's tip path while TRACKING
    over the planned path in the drawing plane [mm], then the trocar force [mN] against
    the time since each run began tracking [s], with the 7.5 mN threshold; and, given
    `steps` (label, times [s], distance past the goal [m]), the step responses."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .analysis import FORCE_THRESHOLD_N

    if scene is None:
        from eyerobot_kinematics import default_scene
        scene = default_scene()
    fig = Figure(figsize=(8.0, 13.0 if steps else 10.0), dpi=110, layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3 if steps else 2, 1, height_ratios=[2.6, 1, 1][:3 if steps else 2])
    ax_path, ax_force = fig.add_subplot(grid[0]), fig.add_subplot(grid[1])
    analysed = [(label, analyse(as_bag(bag), scene)) for label, bag in runs]
    for i, (label, run) in enumerate(analysed):
        if len(run.force_n):
            tracking = run.force_tracking
            stamps = run.force_stamp_ns
            start = stamps[tracking].min() if tracking.any() else stamps.min()
            t = (stamps - start) * 1e-9
            ax_force.plot(t, _runs(tracking, run.force_n * 1e3), '-', color=f'C{i % 10}',
                          lw=0.8, label=label)
    _draw_paths(ax_path, analysed, scene)
    ax_path.set_title('the true tip while tracing (the needle bent in the trocar)', fontsize=10)
    ax_force.axhline(FORCE_THRESHOLD_N * 1e3, color='C3', lw=0.8, ls='--',
                     label=f'{FORCE_THRESHOLD_N * 1e3:.1f} mN')
    ax_force.set_yscale('symlog', linthresh=0.1)
    ax_force.set_ylim(bottom=0)
    ax_force.grid(True, alpha=0.3)
    ax_force.set_xlabel('time since tracing began (the stamps: sim time in lockstep) [s]')
    ax_force.set_ylabel('trocar force [mN]')
    ax_force.legend(fontsize=8, ncols=3)
    if steps:
        ax_step = fig.add_subplot(grid[2])
        labels = [label for label, _ in runs]
        for label, times, progress in steps:
            colour = f'C{labels.index(label) % 10}' if label in labels else None
            ax_step.plot(np.asarray(times) * 1e3, np.asarray(progress) * 1e6, '-', lw=1.0,
                         color=colour, label=label)
        ax_step.axhline(0.0, color='0.3', lw=0.8)
        ax_step.set_ylim(-6.0, 3.0)  # the approach's last um: where an overshoot shows
        ax_step.grid(True, alpha=0.3)
        ax_step.set_xlabel('time since the step was given [ms]')
        ax_step.set_ylabel('robot tip past the goal [um]')
        ax_step.set_title('a 50 um step (in-process; the tip of the rigid needle): the '
                          'approach, the overshoot, where it settles', fontsize=10)
        ax_step.legend(fontsize=8, ncols=3)
    png_path = Path(png_path)
    fig.savefig(png_path, format='png')
    return png_path
