"""`eyerobot-shapes`: list the built-in shapes, write shape files, draw a planned path.

    eyerobot-shapes list
    eyerobot-shapes write heart heart.txt               # the seed's "index x y z" format
    eyerobot-shapes write circle fine.txt --step 0.005  # resampled [shape units]
    eyerobot-shapes draw heart -o heart.png
    eyerobot-shapes draw my_shape.txt -o mine.png --scale 0.001 --rotation 0.3

SHAPE is a built-in name (square, circle, heart, point) or the path of a shape
file (lines of "x y z", "x y" or the seed's "index x y z", or CSV; UTF-8, one
header line of column names allowed). `draw` plans the path as the planner does
(placement in the scene's shape plane, resampling, the safety and reachability
check of every sample) and draws it in the shape plane [mm], with a side view
along the trocar. Exit code 2, with one line on stderr, for an unknown shape, a
shape or scene file that cannot be used, a placement that is refused, or a file
that cannot be written; 141 (128 + SIGPIPE, as the shell reports for seq or cat)
when the reader of stdout has gone (`eyerobot-shapes list | head -1`).
"""

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from eyerobot_common.cli import quiet_on_closed_pipe
from eyerobot_common.figures import figure_format
from eyerobot_kinematics import InvalidInput, SceneFileError, default_scene, load_scene

from .placement import DEFAULT_STEP_M, MAX_SAMPLES, PlacementError, plan_path
from .shapes import (
    BUILT_IN,
    MAX_FILE_POINTS,
    SEED_STEPS,
    ShapeError,
    area,
    built_in,
    load_shape,
    perimeter,
    resample,
    write_seed_file,
)

PROG = 'eyerobot-shapes'
DPI = 150
ARROWS = 8           # direction arrows along one loop of the path
LABELS = 8           # numbered samples along one loop of the path
MIN_CLOSE_UP_MM = 0.5


class CliError(Exception):
    """A user error: printed as `eyerobot-shapes: <message>`, exit code 2."""


# -- list -------------------------------------------------------------------------------------


def _list(args) -> int:
    print(f'{"shape":<8} {"points":>6} {"x step":>7} {"perimeter":>10} {"area":>8}  closed')
    for name in BUILT_IN:
        shape = built_in(name)
        points = shape.points
        step = f'{SEED_STEPS[name]:g}' if name in SEED_STEPS else '-'
        print(f'{name:<8} {len(points):>6} {step:>7} {perimeter(points):>10.4f} '
              f'{area(points):>8.4f}  {"yes" if shape.closed else "no"}')
    print('(perimeter and area in shape units; x step: the seed\'s sampling)')
    return 0


# -- write ------------------------------------------------------------------------------------


def _write(args) -> int:
    shape = load_shape(args.shape)
    points = shape.points
    if args.step is not None:
        if not (math.isfinite(args.step) and args.step > 0):
            raise CliError(f'--step must be > 0 shape units, got {args.step}')
        estimate = perimeter(points) / args.step + len(points)
        if estimate > MAX_FILE_POINTS:
            raise CliError(f'--step {args.step:g} gives about {estimate:.0f} points, more than '
                           f'{MAX_FILE_POINTS}: use a larger step')
        points = resample(points, args.step)
    try:
        path = write_seed_file(points, args.file)
    except OSError as error:
        raise CliError(f'cannot write {args.file}: {error}') from None
    how = f', resampled at {args.step:g} units' if args.step is not None else ''
    print(f'wrote {shape.name}: {len(points)} points{how} ({2 * len(points)} lines, '
          f'every point twice) to {path}')
    return 0


# -- draw -------------------------------------------------------------------------------------


def _plan(args):
    """The scene and the planned path, as the planner would make them."""
    scene = load_scene(args.scene)
    shape = load_shape(args.shape)
    if args.scale is not None and not (math.isfinite(args.scale) and args.scale > 0):
        raise CliError(f'--scale must be > 0 m per shape unit, got {args.scale}')
    if not (math.isfinite(args.step) and args.step > 0):
        raise CliError(f'--step must be > 0 m, got {args.step}')
    scale = scene.shape_scale if args.scale is None else args.scale
    # plan_path resamples before it counts: refuse a step that would make millions first.
    estimate = (perimeter(shape.points) * scale / args.step + len(shape.points)) * args.loops
    if estimate > MAX_SAMPLES:
        raise CliError(f'--step {args.step:g} m gives about {estimate:.0f} samples, more than '
                       f'{MAX_SAMPLES}: use a larger --step or fewer --loops')
    path = plan_path(shape, scene, scale_m=scale, centre=args.centre,
                     rotation_rad=args.rotation, step_m=args.step, loops=args.loops)
    return scene, path


def _samples(count: int) -> str:
    return f'{count} sample{"" if count == 1 else "s"}'


def _circle(ax, centre, radius, **style):
    from matplotlib.patches import Circle
    ax.add_patch(Circle(centre, radius, **style))


def _section(radius: float, h: float) -> float | None:
    """Radius of a sphere's section [same units] by a plane `h` from its centre, if any."""
    return math.sqrt(radius * radius - h * h) if abs(h) < radius else None


def _arrow_indices(points: np.ndarray, per_loop: int, extent: float):
    """Pairs (i, j) along the first loop: j the first sample far enough from i to show
    a direction."""
    if per_loop < 2:
        return []
    pairs = []
    for i in np.linspace(0, per_loop - 1, ARROWS, endpoint=False).astype(int)[1:]:
        far = np.linalg.norm(points[i + 1:per_loop] - points[i], axis=1) > 0.06 * extent
        if far.any():
            pairs.append((int(i), int(i + 1 + np.argmax(far))))
    return pairs


def _draw(args) -> int:
    try:
        fmt = figure_format(args.output)
    except ValueError as error:
        raise CliError(str(error)) from None
    scene, path = _plan(args)
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as error:  # pragma: no cover - matplotlib is in requirements.txt
        raise CliError(f'drawing needs matplotlib: {error}') from None

    mm = 1e3
    pts = scene.base_to_plane(path.points) * mm          # (N, 3): x, y, height [mm]
    eye = scene.base_to_plane(scene.eye_centre) * mm
    rcm = scene.base_to_plane(scene.rcm_point) * mm
    outer = scene.base_to_plane(scene.trocar_outer) * mm
    plane_h = float(scene.base_to_plane(path.centre)[2] * mm)  # the path's plane
    h = plane_h - eye[2]                                        # from the eye centre
    sections = [(scene.eye_radius, 'eye (outer wall)', dict(fc='#fbeee6', ec='#8c4a2f', lw=1.5)),
                (scene.inner_radius, 'inner wall', dict(fill=False, ec='#c07a5a', lw=1, ls=':')),
                (scene.safe_radius, f'safe radius ({scene.safe_radius * mm:.2f} mm)',
                 dict(fill=False, ec='#2a9d3a', lw=1.5, ls='--'))]
    per_loop = max(1, (path.count - 1) // path.loops + 1)
    distances = scene.distance_from_centre(path.points)
    clearance = (scene.safe_radius - distances.max()) * mm
    extent = float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), MIN_CLOSE_UP_MM))

    fig = Figure(figsize=(17, 6.2), layout='constrained')
    FigureCanvasAgg(fig)
    whole, close, side = fig.subplots(1, 3, width_ratios=(1, 1.15, 1))

    # 1. The section of the eye by the path's plane, and the path in it.
    for radius, label, style in sections:
        r = _section(radius * mm, h)
        if r is not None:
            _circle(whole, eye[:2], r, label=label, **style)
    for ax in (whole, close):  # in the default scene the two project to one point
        ax.plot(*rcm[:2], 'X', color='#b9a3d6', mec='#6a3d9a', ms=13, zorder=4,
                label='RCM (projection)')
        ax.plot(*eye[:2], '+', color='#5a2a12', ms=11, mew=2, zorder=4,
                label='eye centre (projection)')
    whole.plot(pts[:, 0], pts[:, 1], '-', color='#1f5fbf', lw=1.2, label='path')
    whole.plot(*pts[0, :2], 'o', color='#e07000', ms=6, label='start')
    r_eye = _section(scene.eye_radius * mm, h) or scene.eye_radius * mm
    whole.set_xlim(eye[0] - 1.08 * r_eye, eye[0] + 1.08 * r_eye)
    whole.set_ylim(eye[1] - 1.08 * r_eye, eye[1] + 1.08 * r_eye)
    whole.set_title(f'in the shape plane ({abs(h):.2f} mm '
                    f'{"past" if h >= 0 else "before"} the eye centre)')

    # 2. Close-up: the samples, the start, the direction of travel.
    for radius, _label, style in sections[1:]:
        r = _section(radius * mm, h)
        if r is not None:
            _circle(close, eye[:2], r, **style)
    close.plot(pts[:, 0], pts[:, 1], '-', color='#1f5fbf', lw=1, alpha=0.6, zorder=2)
    close.plot(pts[:, 0], pts[:, 1], '.', color='#1f5fbf', ms=3,
               label=_samples(path.count), zorder=3)
    for i, j in _arrow_indices(pts[:, :2], per_loop, extent):
        close.annotate('', xy=pts[j, :2], xytext=pts[i, :2], zorder=5,
                       arrowprops=dict(arrowstyle='-|>,head_width=0.35,head_length=0.8',
                                       color='#d62728', lw=1.8, shrinkA=0, shrinkB=0))
    if per_loop > 1:
        middle = pts[:per_loop, :2].mean(axis=0)
        for i in np.linspace(0, per_loop - 1, LABELS, endpoint=False).astype(int)[1:]:
            away = pts[i, :2] - middle
            away = away / (np.linalg.norm(away) or 1.0)
            close.annotate(str(i), pts[i, :2], xytext=away * 14, textcoords='offset points',
                           ha='center', va='center', fontsize=8, color='#333333')
    close.plot(*pts[0, :2], 'o', color='#e07000', ms=10, mec='k', zorder=6,
               label='start (sample 0)')
    if path.count > 1 and np.abs(pts[-1] - pts[0]).max() > 1e-9:
        close.plot(*pts[-1, :2], 's', color='#e07000', ms=8, mec='k', zorder=6,
                   label=f'end (sample {path.count - 1})')
    close.plot([], [], color='#d62728', marker=r'$\rightarrow$', ms=14, ls='',
               label='direction of travel')
    centre = (pts[:, :2].min(axis=0) + pts[:, :2].max(axis=0)) / 2
    half = 0.62 * extent
    close.set_xlim(centre[0] - half, centre[0] + half)
    close.set_ylim(centre[1] - half, centre[1] + half)
    close.set_title(f'close-up: path length {perimeter(path.points) * mm:.2f} mm, farthest '
                    f'sample {distances.max() * mm:.2f} mm\nfrom the eye centre, '
                    f'{clearance:.2f} mm inside the safe radius', fontsize=11)

    # 3. Side view: the trocar axis runs left to right, plane y up.
    _circle(side, (eye[2], eye[1]), scene.eye_radius * mm, fc='#fbeee6', ec='#8c4a2f',
            lw=1.5, label='eye (section through its centre)')
    _circle(side, (eye[2], eye[1]), scene.inner_radius * mm, fill=False, ec='#c07a5a',
            lw=1, ls=':')
    _circle(side, (eye[2], eye[1]), scene.safe_radius * mm, fill=False, ec='#2a9d3a',
            lw=1.5, ls='--', label='safe radius')
    w = scene.trocar_outer_radius * mm
    side.fill([outer[2], rcm[2], rcm[2], outer[2]], [rcm[1] - w, rcm[1] - w, rcm[1] + w,
              rcm[1] + w], color='#777777', label='trocar')
    side.plot([outer[2] - 3, eye[2] + scene.eye_radius * mm + 1], [rcm[1], rcm[1]], '-.',
              color='#999999', lw=0.8, label='trocar axis')
    r = _section(scene.eye_radius * mm, h)
    if r is not None:
        side.plot([plane_h, plane_h], [eye[1] - r, eye[1] + r], '-', color='#1f5fbf', lw=0.8,
                  alpha=0.6, label='shape plane')
    side.plot(pts[:, 2], pts[:, 1], '-', color='#1f5fbf', lw=3, label='path')
    side.plot([rcm[2], pts[0, 2]], [rcm[1], pts[0, 1]], '-', color='#444444', lw=1,
              label='needle to the start')
    side.plot(rcm[2], rcm[1], 'X', color='#b9a3d6', mec='#6a3d9a', ms=11, label='RCM')
    side.plot(eye[2], eye[1], '+', color='#5a2a12', ms=11, mew=2, label='eye centre')
    side.plot(*pts[0, [2, 1]], 'o', color='#e07000', ms=7, mec='k', label='start')
    side.set_xlim(outer[2] - 3, eye[2] + scene.eye_radius * mm + 1)
    side.set_ylim(eye[1] - 1.12 * scene.eye_radius * mm, eye[1] + 1.12 * scene.eye_radius * mm)
    side.set_title('side view (trocar axis left to right)')
    side.set_xlabel('along the trocar axis, from the default shape plane [mm]')
    side.set_ylabel('plane y [mm]')

    for ax in (whole, close):
        ax.set_xlabel('plane x [mm]')
        ax.set_ylabel('plane y [mm]')
    for ax in (whole, close, side):
        ax.set_aspect('equal', adjustable='box')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=3, fontsize=8,
                  frameon=False)
    loops = f', {path.loops} loops' if path.loops > 1 else ''
    fig.suptitle(f'{path.shape}: {_samples(path.count)}, scale {path.scale_m * mm:g} mm per '
                 f'unit, step {args.step * 1e6:g} µm, rotation {path.rotation_rad:g} rad{loops}',
                 fontsize=13)
    try:
        fig.savefig(args.output, dpi=DPI, format=fmt)
    except OSError as error:
        raise CliError(f'cannot write {args.output}: {error}') from None
    print(f'wrote {args.output}: {path.shape}, {_samples(path.count)}, {clearance:.2f} mm inside '
          'the safe radius')
    return 0


# -- main -------------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='\n'.join(__doc__.splitlines()[2:]))
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    shapes = f'{", ".join(BUILT_IN)} or a shape file'
    commands.add_parser('list', help='the built-in shapes: points, perimeter, area, closed',
                        description='Print the built-in shapes: each one\'s number of points, '
                        'the seed\'s x step, perimeter and area (in shape units) and whether '
                        'it is a closed loop.')

    write = commands.add_parser('write', help='write a shape in the seed\'s "index x y z" '
                                'format (every point twice)',
                                description='Write a shape, built-in or from a file, in the '
                                'seed\'s "index x y z" format: every point twice, the index '
                                'counting the lines from 0. With --step it is resampled first.')
    write.add_argument('shape', metavar='SHAPE', help=shapes)
    write.add_argument('file', metavar='FILE', type=Path, help='the file to write')
    write.add_argument('--step', metavar='UNITS', type=float,
                       help='resample first: no two points more than UNITS apart '
                       '[shape units] (default: the seed\'s sampling, or the file\'s points)')

    draw = commands.add_parser('draw', help='plan a path and draw it in the eye (PNG, SVG, ...)',
                               description='Plan the path as the planner does (placed in the '
                               'scene\'s shape plane, resampled, every sample checked for '
                               'safety and reach) and draw it (in the format of the '
                               'extension of -o): in the shape plane with '
                               'the eye\'s section, a close-up with the samples and the '
                               'direction of travel, and a side view along the trocar [mm].')
    draw.add_argument('shape', metavar='SHAPE', help=shapes)
    draw.add_argument('-o', '--output', metavar='FILE', type=Path, required=True,
                      help='the picture to write: .png, .svg, .pdf or any format matplotlib '
                      'writes (required)')
    draw.add_argument('--scale', metavar='M', type=float,
                      help='size of one shape unit [m] (default: the scene\'s '
                      f'shape_plane.scale, {default_scene().shape_scale:g} m in the packaged '
                      'scene)')
    draw.add_argument('--step', metavar='M', type=float, default=DEFAULT_STEP_M,
                      help='largest distance between samples [m] (default %(default)g m)')
    draw.add_argument('--centre', metavar=('X', 'Y', 'Z'), type=float, nargs=3,
                      help='centre of the shape in base [m] (default: the scene\'s shape '
                      'centre, shape_plane.depth past the RCM)')
    draw.add_argument('--rotation', metavar='RAD', type=float, default=0.0,
                      help='turn the shape about the trocar axis [rad] (default %(default)g rad)')
    draw.add_argument('--scene', metavar='FILE', type=Path,
                      help='scene file (default: the packaged scene.yaml)')
    draw.add_argument('--loops', metavar='N', type=int, default=1,
                      help='trace the shape N times (default %(default)d)')
    return parser




@quiet_on_closed_pipe
def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exit_:  # argparse: usage errors (2, message printed) and --help (0)
        return exit_.code if isinstance(exit_.code, int) else 2
    try:
        return {'list': _list, 'write': _write, 'draw': _draw}[args.command](args)
    except (CliError, ShapeError, PlacementError, SceneFileError, InvalidInput) as error:
        print(f'{PROG}: {error}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
