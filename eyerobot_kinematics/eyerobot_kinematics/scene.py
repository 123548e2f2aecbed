"""The scene: the eye, the trocar (its inner end is the RCM) and the shape plane.

One YAML file (`scene.yaml` in this package by default) describes it in `base`
[m]; every node loads it with `load_scene`. Geometry helpers here answer where a
point is: inside the eye, inside the safe region, in the wall, on the retina.
"""

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from ._arrays import as_float_array, check_finite

DEFAULT_SCENE_FILE = resources.files(__package__) / 'scene.yaml'
_BASE_Z = np.array([0.0, 0.0, 1.0])


MAX_SCENE_BYTES = 1 << 20  # a scene file larger than this is refused unread [bytes]


class SceneFileError(ValueError):
    """A scene file that cannot be read or describes an impossible scene."""


def _read_only(array) -> np.ndarray:
    array = np.array(array, dtype=np.float64)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Scene:
    """Eye, trocar and shape plane, in `base` [m, rad]."""

    eye_centre: np.ndarray          # (3,) [m]
    eye_radius: float               # outer radius [m]
    wall_thickness: float           # [m]
    retina_half_angle: float        # [rad], about the posterior pole
    safety_margin: float            # [m], inside the inner wall
    trocar_outer: np.ndarray        # (3,) outer end [m]
    trocar_inner: np.ndarray        # (3,) inner end = RCM [m]
    trocar_bore_radius: float       # [m]
    trocar_outer_radius: float      # [m]
    shape_depth: float              # [m] past the RCM along the trocar axis
    shape_scale: float              # [m per shape unit]
    source: str = '<memory>'

    def __post_init__(self):
        for name in ('eye_centre', 'trocar_outer', 'trocar_inner'):
            object.__setattr__(self, name, _read_only(getattr(self, name)))
        if self.trocar_length < 1e-4:  # everything below needs the trocar axis
            raise SceneFileError(f'{self.source}: the trocar points must be at least 0.1 mm '
                                 'apart')
        problems = []
        if not 0 < self.wall_thickness < self.eye_radius:
            problems.append('wall_thickness must be in (0, radius)')
        if not 0 < self.retina_half_angle <= math.pi:
            problems.append('retina_half_angle must be in (0, pi] rad')
        if not 0 <= self.safety_margin < self.inner_radius:
            problems.append('safety_margin must be in [0, radius - wall_thickness)')
        if not 0 < self.trocar_bore_radius < self.trocar_outer_radius:
            problems.append('trocar radii need 0 < bore_radius < outer_radius')
        if np.linalg.norm(self.trocar_outer - self.eye_centre) <= self.eye_radius:
            problems.append('the trocar outer end must lie outside the eye')
        if np.linalg.norm(self.trocar_inner - self.eye_centre) >= self.eye_radius:
            problems.append('the trocar inner end (the RCM) must lie inside the eye')
        if not self.shape_scale > 0:
            problems.append('shape_plane.scale must be > 0')
        if not self.is_safe(self.shape_centre):
            problems.append('the shape plane centre must lie in the safe region of the eye')
        if problems:
            raise SceneFileError(f'{self.source}: ' + '; '.join(problems))

    @property
    def rcm_point(self) -> np.ndarray:
        """The remote centre of motion: the trocar's inner end, base [m]."""
        return self.trocar_inner

    @functools.cached_property
    def trocar_axis(self) -> np.ndarray:
        """Unit vector from the trocar's outer to its inner end (into the eye)."""
        u = self.trocar_inner - self.trocar_outer
        return _read_only(u / np.linalg.norm(u))

    @property
    def trocar_length(self) -> float:
        return float(np.linalg.norm(self.trocar_inner - self.trocar_outer))

    @property
    def inner_radius(self) -> float:
        """Radius of the eye's inner wall [m]."""
        return self.eye_radius - self.wall_thickness

    @property
    def safe_radius(self) -> float:
        """Tip targets must lie within this distance of the eye centre [m]."""
        return self.inner_radius - self.safety_margin

    @functools.cached_property
    def posterior_pole(self) -> np.ndarray:
        """Centre of the retina: the eye's inner wall straight on along the trocar axis."""
        return _read_only(self.eye_centre + self.inner_radius * self.trocar_axis)

    @functools.cached_property
    def shape_centre(self) -> np.ndarray:
        """Default centre of the shapes: `shape_depth` past the RCM on the trocar axis."""
        return _read_only(self.rcm_point + self.shape_depth * self.trocar_axis)

    @functools.cached_property
    def shape_plane_axes(self) -> np.ndarray:
        """(3, 3) rows: the plane's x and y axes and its normal (the trocar axis).

        y is base z projected onto the plane ("up" as the robot stands), x = y x axis,
        so (x, y, normal) is right-handed.
        """
        normal = self.trocar_axis
        up = _BASE_Z - (_BASE_Z @ normal) * normal
        up /= np.linalg.norm(up)
        return _read_only(np.stack([np.cross(up, normal), up, normal]))

    def plane_to_base(self, xy, centre=None, rotation: float = 0.0) -> np.ndarray:
        """Points (..., 2) in the shape plane [m] to base [m], rotated by `rotation` [rad]
        about the normal and centred on `centre` (default: shape_centre)."""
        xy = as_float_array(xy, (2,), 'xy')
        centre = self.shape_centre if centre is None else as_float_array(centre, (3,), 'centre')
        c, s = math.cos(rotation), math.sin(rotation)
        x = c * xy[..., 0] - s * xy[..., 1]
        y = s * xy[..., 0] + c * xy[..., 1]
        axes = self.shape_plane_axes
        return centre + x[..., None] * axes[0] + y[..., None] * axes[1]

    def base_to_plane(self, points) -> np.ndarray:
        """Points (..., 3) in base [m] to (x, y, height above the plane) in the default
        shape plane [m], for plots."""
        points = as_float_array(points, (3,), 'points')
        return (points - self.shape_centre) @ self.shape_plane_axes.T

    def distance_from_centre(self, points) -> np.ndarray:
        points = as_float_array(points, (3,), 'points')
        return np.linalg.norm(points - self.eye_centre, axis=-1)

    @functools.cached_property
    def _centre_floats(self) -> list[float]:
        return self.eye_centre.tolist()

    def is_safe(self, points) -> np.ndarray:
        """True where points (..., 3) lie in the safe region (safety_margin inside the wall)."""
        return self.distance_from_centre(points) <= self.safe_radius

    def safety_problem(self, point) -> str | None:
        """Why one tip target (3,) is unsafe, or None if it is safe."""
        if type(point) is list and len(point) == 3:  # 3 floats: the controller's, each period
            check_finite(point, 'points')
            (x, y, z), (cx, cy, cz) = point, self._centre_floats
            dx, dy, dz = x - cx, y - cy, z - cz
            # distance_from_centre's, on floats: numpy's norm of three values is this sum.
            distance = math.sqrt(dx * dx + dy * dy + dz * dz)
        else:
            distance = float(self.distance_from_centre(point))
        if distance <= self.safe_radius:
            return None
        where = 'outside the eye' if distance > self.eye_radius else (
            'in the eye wall' if distance > self.inner_radius else 'too close to the wall')
        return (f'{where}: {distance * 1e3:.3f} mm from the eye centre, beyond the safe '
                f'radius {self.safe_radius * 1e3:.3f} mm (inner wall {self.inner_radius * 1e3:.3f}'
                f' mm, margin {self.safety_margin * 1e3:.3f} mm)')

    def on_retina_side(self, points) -> np.ndarray:
        """True where points (..., 3) lie within retina_half_angle of the posterior pole,
        seen from the eye centre."""
        offset = as_float_array(points, (3,), 'points') - self.eye_centre
        norm = np.linalg.norm(offset, axis=-1)
        cosine = (offset @ self.trocar_axis) / np.maximum(norm, 1e-15)
        return cosine >= math.cos(self.retina_half_angle)


def load_scene(path: str | Path | None = None) -> Scene:
    """Load a scene file (default: this package's scene.yaml)."""
    source = DEFAULT_SCENE_FILE if path is None or str(path) == '' else Path(path)
    try:
        if not source.is_file():  # a device (/dev/zero) or a pipe would be read for ever
            raise SceneFileError(f'{source}: cannot read the scene: not a regular file')
        with source.open('rb') as stream:
            raw = stream.read(MAX_SCENE_BYTES + 1)
        if len(raw) > MAX_SCENE_BYTES:
            raise SceneFileError(f'{source}: cannot read the scene: more than '
                                 f'{MAX_SCENE_BYTES} bytes (a scene file is a few kB)')
        data = yaml.safe_load(raw.decode('utf-8'))
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as error:
        raise SceneFileError(f'{source}: cannot read the scene: {error}') from None
    try:
        if data.get('frame', 'base') != 'base':
            raise SceneFileError(f"{source}: frame must be 'base', got {data['frame']!r}")
        eye, trocar, plane = data['eye'], data['trocar'], data['shape_plane']
        values = dict(
            eye_centre=as_float_array(eye['centre'], (3,), 'eye.centre'),
            eye_radius=float(eye['radius']), wall_thickness=float(eye['wall_thickness']),
            retina_half_angle=float(eye['retina_half_angle']),
            safety_margin=float(eye['safety_margin']),
            trocar_outer=as_float_array(trocar['outer'], (3,), 'trocar.outer'),
            trocar_inner=as_float_array(trocar['inner'], (3,), 'trocar.inner'),
            trocar_bore_radius=float(trocar['bore_radius']),
            trocar_outer_radius=float(trocar['outer_radius']),
            shape_depth=float(plane['depth']), shape_scale=float(plane['scale']))
    except SceneFileError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise SceneFileError(f'{source}: malformed scene ({error}); expected eye (centre, '
                             'radius, wall_thickness, retina_half_angle, safety_margin), '
                             'trocar (outer, inner, bore_radius, outer_radius) and '
                             'shape_plane (depth, scale)') from None
    scalars = [v for v in values.values() if isinstance(v, float)]
    if not all(math.isfinite(v) for v in scalars):
        raise SceneFileError(f'{source}: every number must be finite')
    if any(v.shape != (3,) for v in values.values() if isinstance(v, np.ndarray)):
        raise SceneFileError(f'{source}: points must have exactly 3 coordinates')
    return Scene(**values, source=str(source))


@functools.cache
def default_scene() -> Scene:
    """The scene of this package's scene.yaml, loaded once."""
    return load_scene()
