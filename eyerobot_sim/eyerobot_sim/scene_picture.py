"""The scene of a run as a picture a user reads (the demo's scene.png).

    scene_picture('scene.png', scene, q=q_end, planned=planned, traced=traced,
                  title='heart, rcm, realistic')

Two views rendered by PyBullet (render.render_rgb) and labelled by matplotlib: the eye
along the trocar with the needle through it, and a close-up of the path; the planned
and the traced path drawn over both with the views' cameras (render.project), each view
with a scale bar. The format follows the file's extension (eyerobot_common.figures).
"""

import math
from pathlib import Path

import numpy as np

from eyerobot_common.figures import figure_format
from eyerobot_kinematics import Scene

from .bullet import pybullet
from .render import (
    CameraView,
    camera_matrices,
    default_views,
    pixels_per_metre,
    project,
    render_rgb,
)
from .world import add_scene_bodies, load_robot

PLANNED_RGBA = (0.1, 0.4, 1.0)
TRACED_RGBA = (0.2, 1.0, 0.3)     # not the needle's yellow
WIDTH, HEIGHT = 900, 675          # pixels of each view
CLOSE_UP_FILL = 0.6               # the share of the close-up's height the path spans
NEEDLE_LABEL_OUTSIDE_M = 8e-3     # where the needle is named: this far out of the trocar


def scene_picture(path: str | Path, scene: Scene, q=None, planned=None, traced=None,
                  model=None, title: str = '') -> Path:
    """Write the picture of the scene with the robot at joints `q` (default: home), the
    planned path (M, 3) and the traced tip positions (N, 3) [m, base] (only those inside
    the eye are drawn)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    fmt = figure_format(path)
    planned = None if planned is None else np.asarray(planned, dtype=np.float64).reshape(-1, 3)
    traced = np.empty((0, 3)) if traced is None else \
        np.asarray(traced, dtype=np.float64).reshape(-1, 3)
    traced = traced[np.linalg.norm(traced - scene.eye_centre, axis=1) < scene.inner_radius]
    overview = default_views(scene)['axis']
    close = _close_up(overview, scene, planned, traced)
    client = pybullet.connect(pybullet.DIRECT)
    try:
        load_robot(client, model, q)
        add_scene_bodies(client, scene)
        pictures = [render_rgb(client, WIDTH, HEIGHT, **view._asdict())
                    for view in (overview, close)]
    finally:
        pybullet.disconnect(client)

    fig = Figure(figsize=(14.0, 5.9), dpi=100, layout='constrained')
    FigureCanvasAgg(fig)
    ax_eye, ax_close = fig.subplots(1, 2)
    # The paths are drawn over the rendered views (projected): the traced tip lies within
    # nanometres of the plan, so tubes in the world would hide one in the other, and the
    # needle would hide both.
    for ax, rgb, view in zip((ax_eye, ax_close), pictures, (overview, close), strict=True):
        ax.imshow(rgb)
        ax.set_axis_off()
        ax.autoscale(False)
        if planned is not None and len(planned):
            ax.plot(*project(view, WIDTH, HEIGHT, planned).T, '-', color=PLANNED_RGBA,
                    lw=4.0, alpha=0.55, solid_capstyle='round')
        if len(traced):
            ax.plot(*project(view, WIDTH, HEIGHT, traced).T, '-', color=TRACED_RGBA, lw=1.0)
    right = _camera_axes(overview)[0]
    _label(ax_eye, overview, scene.eye_centre + scene.eye_radius * right, 'eye (sclera)',
           (60, -40))
    _label(ax_eye, overview, scene.rcm_point, 'trocar: the remote centre of motion',
           (-150, 60))
    _label(ax_eye, overview, scene.rcm_point - NEEDLE_LABEL_OUTSIDE_M * scene.trocar_axis,
           'needle', (-80, -30))
    _label(ax_eye, overview, scene.posterior_pole, 'retina', (90, 50))
    corners = project(overview, WIDTH, HEIGHT, _view_box(close))
    low, high = corners.min(axis=0), corners.max(axis=0)
    ax_eye.add_patch(Rectangle(low, *(high - low), fill=False, lw=1.0, ls='--', color='0.15'))
    ax_eye.set_title('along the trocar: the dashed box is the close-up', fontsize=10)
    ax_close.set_title('close-up of the path', fontsize=10)
    if len(traced):
        _label(ax_close, close, traced[-1], 'the tip at the end', (50, -50))
    ax_close.legend(handles=[Patch(color=PLANNED_RGBA, alpha=0.55, label='planned path'),
                             Patch(color=TRACED_RGBA, label='traced tip (true, inside the eye)')],
                    loc='upper right', fontsize=9, framealpha=0.85)
    for ax, view in ((ax_eye, overview), (ax_close, close)):
        _scale_bar(ax, pixels_per_metre(view, HEIGHT))
    if title:
        fig.suptitle(title, fontsize=11)
    path = Path(path)
    fig.savefig(path, format=fmt)
    return path


def _camera_axes(camera: CameraView) -> tuple[np.ndarray, np.ndarray]:
    """The camera's right and up directions in base."""
    view, _ = camera_matrices(camera, WIDTH, HEIGHT)
    rotation = np.asarray(view, dtype=np.float64).reshape(4, 4).T[:3, :3]
    return rotation[0], rotation[1]


def _close_up(overview: CameraView, scene: Scene, planned, traced) -> CameraView:
    """The overview's camera moved in on the path (the planned one, else the traced
    one, else the scene's shape centre), so that it spans CLOSE_UP_FILL of the view."""
    points = planned if planned is not None and len(planned) else traced
    if points is None or not len(points):
        points = scene.shape_centre[None, :]
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    right, up = _camera_axes(overview)
    offsets = points - centre
    span = max(np.ptp(offsets @ right) * HEIGHT / WIDTH, np.ptp(offsets @ up), 0.5e-3)
    distance = span / (CLOSE_UP_FILL * 2 * math.tan(math.radians(overview.fov_deg) / 2))
    return overview._replace(target=tuple(float(v) for v in centre), distance_m=distance)


def _view_box(camera: CameraView) -> np.ndarray:
    """The corners (4, 3) [m] of what `camera` shows at the depth of its target."""
    right, up = _camera_axes(camera)
    half_h = HEIGHT / 2 / pixels_per_metre(camera, HEIGHT)
    half_w = half_h * WIDTH / HEIGHT
    target = np.asarray(camera.target)
    return np.array([target + sx * half_w * right + sy * half_h * up
                     for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def _label(ax, camera: CameraView, point, text: str, offset) -> None:
    (x, y), = project(camera, WIDTH, HEIGHT, [point])
    ax.annotate(text, (x, y), xytext=offset, textcoords='offset points', fontsize=9,
                arrowprops={'arrowstyle': '->', 'color': '0.15', 'lw': 0.8},
                bbox={'boxstyle': 'round,pad=0.25', 'fc': 'white', 'ec': '0.6', 'alpha': 0.85})


def nice_length(largest_m: float) -> float:
    """The longest 1, 2 or 5 x 10^k m not above `largest_m` (> 0)."""
    exponent = math.floor(math.log10(largest_m))
    for mantissa in (5.0, 2.0, 1.0):
        length = mantissa * 10.0 ** exponent
        if length <= largest_m * (1 + 1e-12):
            return length
    return 10.0 ** exponent


def _scale_bar(ax, ppm: float) -> None:
    """A bar about a fifth of the view's width at the lower left, with its length."""
    length = nice_length(0.2 * WIDTH / ppm)
    pixels = length * ppm
    x0, y0 = 0.95 * WIDTH - pixels, 0.93 * HEIGHT
    ax.plot([x0, x0 + pixels], [y0, y0], '-', color='0.1', lw=3, solid_capstyle='butt')
    text = f'{length * 1e3:g} mm' if length >= 1e-3 else f'{length * 1e6:g} \u00b5m'
    ax.text(x0 + pixels / 2, y0 - 12, text, ha='center', va='bottom', fontsize=9,
            color='0.1')
