"""Placing a shape in the eye and checking every point before anything moves.

A shape (in shape units) is scaled (the seed's gain) [m per unit], turned about
the trocar axis, and put in the plane perpendicular to the trocar axis through
`centre` (default: the scene's shape centre, `shape_plane.depth` past the RCM).
A shape's z becomes height along the trocar axis. Then it is resampled so that
no two samples are more than `step_m` apart, and every sample is checked: in
the eye's safe region (a margin inside the wall) and reachable with the needle
through the RCM within the actuator limits.
"""

import math
from dataclasses import dataclass

import numpy as np

from eyerobot_kinematics import (
    RobotModel,
    Scene,
    UnreachableTarget,
    as_float_array,
    default_model,
    limit_violations,
    rcm_inverse,
    within_limits,
)

from .shapes import Shape, collapse, midpoints, resample

DEFAULT_STEP_M = 50e-6
MAX_SAMPLES = 200_000
MAX_PROBLEMS_SHOWN = 5
RESAMPLE, MIDPOINT, NO_DENSIFY = 'resample', 'midpoint', 'none'
DENSIFY_MODES = (RESAMPLE, MIDPOINT, NO_DENSIFY)


class PlacementError(ValueError):
    """A placed path with points that are unsafe or unreachable; names each one."""

    def __init__(self, message: str, problems=()):
        super().__init__(message)
        self.problems = tuple(problems)  # (sample index, point (3,) [m], reason)


@dataclass(frozen=True)
class PlannedPath:
    """Samples of a tip path in `base` [m], and the joints that reach each with the RCM."""

    shape: str
    points: np.ndarray  # (N, 3) [m]
    joints: np.ndarray  # (N, 6)
    scale_m: float
    centre: np.ndarray  # (3,) [m]
    rotation_rad: float
    loops: int

    @property
    def count(self) -> int:
        return len(self.points)


def place(shape_points, scene: Scene, scale_m: float, centre=None,
          rotation_rad: float = 0.0) -> np.ndarray:
    """Shape points (N, 3) in shape units to base [m] in the plane of `scene`."""
    points = as_float_array(shape_points, (3,), 'shape points')
    if not (math.isfinite(scale_m) and scale_m > 0):
        raise PlacementError(f'scale must be > 0 m per unit, got {scale_m}')
    if not math.isfinite(rotation_rad):
        raise PlacementError(f'rotation must be finite, got {rotation_rad}')
    metres = points * scale_m
    base = scene.plane_to_base(metres[:, :2], centre, rotation_rad)
    return base + metres[:, 2:3] * scene.trocar_axis


def check_points(points: np.ndarray, scene: Scene, model: RobotModel | None = None,
                 roll: float = 0.0) -> np.ndarray:
    """Joints (N, 6) for the samples, or PlacementError naming the bad samples."""
    m = model or default_model()
    problems = []
    for index in np.flatnonzero(~scene.is_safe(points)):
        problems.append((int(index), points[index], scene.safety_problem(points[index])))
    try:
        joints = rcm_inverse(points, scene.rcm_point, roll=roll, model=m, check=False)
    except UnreachableTarget as error:
        for (index,) in error.indices:
            problems.append((int(index), points[index], str(error)))
        joints = None
    if joints is not None:
        for index in np.flatnonzero(~within_limits(joints, m)):
            broken = '; '.join(str(v) for v in limit_violations(joints[index], m))
            problems.append((int(index), points[index],
                             f'not reachable through the RCM within the limits: {broken}'))
    if problems:
        merged = {}
        for index, point, reason in problems:  # one line per sample, every reason on it
            merged.setdefault(index, (point, []))[1].append(reason)
        problems = [(i, p, '; '.join(reasons)) for i, (p, reasons) in sorted(merged.items())]
        shown = '\n'.join(f'  sample {i} at ({", ".join(f"{v * 1e3:.4f}" for v in p)}) mm: '
                          f'{reason}' for i, p, reason in problems[:MAX_PROBLEMS_SHOWN])
        more = len(problems) - MAX_PROBLEMS_SHOWN
        raise PlacementError(
            f'{len(problems)} sample(s) refused, nothing planned:\n{shown}'
            + (f'\n  ... and {more} more' if more > 0 else ''), problems)
    return joints


def plan_path(shape: Shape, scene: Scene, model: RobotModel | None = None,
              scale_m: float | None = None, centre=None, rotation_rad: float = 0.0,
              step_m: float = DEFAULT_STEP_M, loops: int = 1,
              densify: str = RESAMPLE) -> PlannedPath:
    """Place `shape`, densify it, repeat it `loops` times and check every sample."""
    scale = scene.shape_scale if scale_m is None or scale_m == 0 else float(scale_m)
    if not (isinstance(loops, int) and 1 <= loops <= 1000):
        raise PlacementError(f'loops must be a whole number in 1..1000, got {loops}')
    if densify not in DENSIFY_MODES:
        raise PlacementError(f"densify must be '{RESAMPLE}', '{MIDPOINT}' or '{NO_DENSIFY}'")
    if not (math.isfinite(step_m) and step_m > 0):
        raise PlacementError(f'step_m must be > 0, got {step_m}')
    centre_base = scene.shape_centre if centre is None or len(centre) == 0 else \
        as_float_array(centre, (3,), 'centre')
    if centre_base.shape != (3,):
        raise PlacementError('centre needs exactly 3 values [m] in base')
    points = place(shape.points, scene, scale, centre_base, rotation_rad)
    segments = np.linalg.norm(np.diff(points, axis=0), axis=1)
    per_loop = int(np.ceil(segments / step_m).sum()) + 1 if densify == RESAMPLE else len(points)
    if per_loop * loops > MAX_SAMPLES:  # before any large array is made
        raise PlacementError(f'about {per_loop * loops} samples is more than {MAX_SAMPLES}: '
                             'use a larger step_m or fewer loops')
    if densify == RESAMPLE:
        points = resample(points, step_m)
    elif densify == MIDPOINT:
        points = midpoints(points)
    if loops > 1:
        closed = len(points) > 2 and np.abs(points[0] - points[-1]).max() < 1e-12
        one_loop = points[1:] if closed else points
        points = np.concatenate([points, *([one_loop] * (loops - 1))])
    points = collapse(points, 1e-12)
    if len(points) > MAX_SAMPLES:
        raise PlacementError(f'{len(points)} samples is more than {MAX_SAMPLES}: use a larger '
                             'step_m or fewer loops')
    joints = check_points(points, scene, model)
    return PlannedPath(shape.name, points, joints, scale, centre_base, float(rotation_rad),
                       loops)
