"""The robot model: DH table, PCJM spacing, actuator limits and named poses.

One parameter file (`robot.yaml` in this package) holds every number; this
module loads and checks it. SI units throughout (m, rad, s).
"""

import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

DEFAULT_MODEL_FILE = resources.files(__package__) / 'robot.yaml'

JOINT_NAMES = ('q0', 'q1', 'q2', 'q3', 'q4', 'q5')
ACTUATOR_NAMES = ('L1', 'L2', 'L3', 'L4', 'L5', 'R6')
REVOLUTE, PRISMATIC = 'revolute', 'prismatic'

# The structure of the DH table that the closed forms of this package are derived
# for: per row the joint type, the constant theta [rad] and alpha [rad], and which
# lengths are structurally zero. The lengths themselves (l1, l2, l3, d1..d4) are
# free parameters of the file.
_HALF_PI = math.pi / 2
_STRUCTURE = (
    # type,      theta,     alpha,     a is 0, d is 0
    (PRISMATIC,  0.0,       -_HALF_PI, True,   False),
    (REVOLUTE,   -_HALF_PI, 0.0,       False,  False),
    (PRISMATIC,  _HALF_PI,  _HALF_PI,  False,  False),
    (REVOLUTE,   _HALF_PI,  -_HALF_PI, False,  True),
    (PRISMATIC,  0.0,       0.0,       True,   False),
    (REVOLUTE,   0.0,       0.0,       True,   True),
)
_STRUCTURE_TOLERANCE = 1e-12


class ModelFileError(ValueError):
    """A robot model file that cannot be read or does not describe this robot."""


@dataclass(frozen=True)
class DHRow:
    """One row of the standard DH table; `theta` and `d` are the constant parts."""

    joint: str
    kind: str     # REVOLUTE (q adds to theta) or PRISMATIC (q adds to d)
    theta: float  # [rad]
    d: float      # [m]
    a: float      # [m]
    alpha: float  # [rad]


@dataclass(frozen=True)
class Actuator:
    """One actuator: travel, speed limit and resolution, in m (linear) or rad (R6)."""

    name: str
    lower: float
    upper: float
    max_speed: float   # [m/s] or [rad/s]
    resolution: float  # [m] or [rad]

    @property
    def unit(self) -> str:
        return 'rad' if self.name.startswith('R') else 'm'


@dataclass(frozen=True)
class RobotModel:
    """The eyerobot: DH table, PCJM spacing, actuators and named poses."""

    dh: tuple[DHRow, ...]
    pcjm_spacing: float  # d [m], between the two actuators of each PCJM
    actuators: tuple[Actuator, ...]
    needle_diameter: float  # [m]
    needle_length: float    # shaft from the hub to the tip [m]
    named_poses: dict[str, tuple[float, ...]] = field(default_factory=dict)
    source: str = '<memory>'

    def __post_init__(self):
        _check_structure(self.dh, self.source)
        if not self.pcjm_spacing > 0:
            raise ModelFileError(f'{self.source}: pcjm_spacing must be > 0 m')
        if tuple(a.name for a in self.actuators) != ACTUATOR_NAMES:
            raise ModelFileError(f'{self.source}: actuators must be {ACTUATOR_NAMES} in order')
        for actuator in self.actuators:
            if not (actuator.lower < actuator.upper and actuator.max_speed > 0
                    and actuator.resolution > 0):
                raise ModelFileError(
                    f'{self.source}: actuator {actuator.name} needs lower < upper, '
                    'max_speed > 0 and resolution > 0')
        l5, r6 = self.actuators[4], self.actuators[5]
        if l5.lower < 0 or r6.lower < -math.pi or r6.upper > math.pi:
            raise ModelFileError(f'{self.source}: L5 must not go below 0 m and R6 must stay '
                                 'within [-pi, pi] rad')
        if not (0 < self.needle_diameter < 0.01 and 0 < self.needle_length < self.d4):
            raise ModelFileError(f'{self.source}: the needle needs 0 < diameter < 10 mm and '
                                 '0 < length < d4')
        for name, pose in self.named_poses.items():
            if len(pose) != 6 or not all(math.isfinite(v) for v in pose):
                raise ModelFileError(f'{self.source}: named pose {name!r} needs 6 finite values')

    # Lengths of the closed forms, by their names in the seed's table [m].
    @property
    def d1(self) -> float:
        return self.dh[0].d

    @property
    def d2(self) -> float:
        return self.dh[1].d

    @property
    def d3(self) -> float:
        return self.dh[2].d

    @property
    def d4(self) -> float:
        return self.dh[4].d

    @property
    def l1(self) -> float:
        return self.dh[1].a

    @property
    def l2(self) -> float:
        return self.dh[2].a

    @property
    def l3(self) -> float:
        return self.dh[3].a

    @functools.cached_property
    def lengths(self) -> tuple[float, ...]:
        """(l1, l2, l3, d1, d2, d3, d4) [m], the lengths of the closed forms."""
        return (self.l1, self.l2, self.l3, self.d1, self.d2, self.d3, self.d4)

    @functools.cached_property
    def actuator_lower(self) -> np.ndarray:
        """Lower travel limits (L1..L5 [m], R6 [rad]), shape (6,)."""
        return _read_only(np.array([a.lower for a in self.actuators]))

    @functools.cached_property
    def actuator_upper(self) -> np.ndarray:
        """Upper travel limits (L1..L5 [m], R6 [rad]), shape (6,)."""
        return _read_only(np.array([a.upper for a in self.actuators]))

    @functools.cached_property
    def actuator_max_speed(self) -> np.ndarray:
        """Speed limits (L1..L5 [m/s], R6 [rad/s]), shape (6,)."""
        return _read_only(np.array([a.max_speed for a in self.actuators]))

    @functools.cached_property
    def joint_lower(self) -> np.ndarray:
        """Lower joint limits implied by the actuator travel, shape (6,) [m, rad, ...]."""
        return self._joint_box()[0]

    @functools.cached_property
    def joint_upper(self) -> np.ndarray:
        """Upper joint limits implied by the actuator travel, shape (6,) [m, rad, ...]."""
        return self._joint_box()[1]

    @functools.cached_property
    def bounds_as_floats(self) -> tuple[tuple[float, ...], ...]:
        """(joint lower, joint upper, actuator lower, actuator upper) as tuples of floats,
        for limit checks of one configuration without numpy's per-call overhead."""
        return tuple(tuple(v.tolist()) for v in (
            self.joint_lower, self.joint_upper, self.actuator_lower, self.actuator_upper))

    def _joint_box(self) -> tuple[np.ndarray, np.ndarray]:
        # q0 = L2, q2 = L4, q4 = L5, q5 = R6; q1 = atan((L2 - L1)/d) spans the
        # differences the two travels allow, q3 = atan((L3 - L4)/d) likewise.
        lo, hi, d = self.actuator_lower, self.actuator_upper, self.pcjm_spacing
        lower = np.array([lo[1], math.atan((lo[1] - hi[0]) / d), lo[3],
                          math.atan((lo[2] - hi[3]) / d), lo[4], lo[5]])
        upper = np.array([hi[1], math.atan((hi[1] - lo[0]) / d), hi[3],
                          math.atan((hi[2] - lo[3]) / d), hi[4], hi[5]])
        return _read_only(lower), _read_only(upper)

    def pose(self, name: str) -> np.ndarray:
        """The named joint configuration `name` (e.g. 'home'), shape (6,)."""
        try:
            return np.array(self.named_poses[name], dtype=np.float64)
        except KeyError:
            raise KeyError(f'no named pose {name!r}; known: {sorted(self.named_poses)}') from None


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _check_structure(dh: tuple[DHRow, ...], source: str) -> None:
    if len(dh) != 6:
        raise ModelFileError(f'{source}: the DH table needs 6 rows, got {len(dh)}')
    for i, (row, (kind, theta, alpha, a_zero, d_zero)) in enumerate(
            zip(dh, _STRUCTURE, strict=True)):
        where = f'{source}: DH row {i + 1} ({row.joint})'
        if row.joint != JOINT_NAMES[i]:
            raise ModelFileError(f'{where}: joint must be {JOINT_NAMES[i]}')
        if row.kind != kind:
            raise ModelFileError(f'{where}: must be {kind}, the closed forms assume it')
        if abs(row.theta - theta) > _STRUCTURE_TOLERANCE or \
                abs(row.alpha - alpha) > _STRUCTURE_TOLERANCE:
            raise ModelFileError(f'{where}: theta must be {theta!r} and alpha {alpha!r} rad '
                                 '(the closed forms are derived for that structure)')
        if (a_zero and row.a != 0.0) or (d_zero and row.d != 0.0):
            raise ModelFileError(f'{where}: a must be 0' if a_zero and row.a != 0.0
                                 else f'{where}: d must be 0')


def load_model(path: str | Path | None = None) -> RobotModel:
    """Load a robot model file (default: this package's robot.yaml)."""
    source = DEFAULT_MODEL_FILE if path is None else Path(path)
    try:
        data = yaml.safe_load(source.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError) as error:
        raise ModelFileError(f'{source}: cannot read the robot model: {error}') from None
    try:
        dh = tuple(DHRow(str(j), str(k), float(t), float(d), float(a), float(al))
                   for j, k, t, d, a, al in data['dh'])
        actuators = tuple(Actuator(str(n), float(lo), float(hi), float(v), float(r))
                          for n, lo, hi, v, r in data['actuators'])
        named = {str(k): tuple(float(x) for x in v)
                 for k, v in (data.get('named_poses') or {}).items()}
        spacing = float(data['pcjm_spacing'])
        needle = (float(data['needle']['diameter']), float(data['needle']['length']))
    except (KeyError, TypeError, ValueError) as error:
        raise ModelFileError(f'{source}: malformed robot model ({error!r}); expected keys '
                             'dh, pcjm_spacing, actuators, needle, named_poses') from None
    values = [spacing, *needle, *(getattr(r, f) for r in dh for f in ('theta', 'd', 'a', 'alpha'))]
    if not all(math.isfinite(v) for v in values):
        raise ModelFileError(f'{source}: every number must be finite')
    return RobotModel(dh, spacing, actuators, *needle, named, str(source))


@functools.cache
def default_model() -> RobotModel:
    """The model of this package's robot.yaml, loaded once."""
    return load_model()
