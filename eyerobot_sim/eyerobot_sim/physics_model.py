"""The simulator's physical parameters, read from a model file (`physics.yaml` here).

Every entry of the file is `{value, unit, source}`; the loader checks that each entry
is there, in the unit the code works in, with a source, and within what is physically
possible. The equations that use them are in docs/physics.md.

    physics = load_physics()          # or load_physics('my_robot.yaml')
    physics.piezo.step_m, physics.needle.bending_stiffness_nm2, ...
"""

import functools
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

DEFAULT_PHYSICS_FILE = resources.files(__package__) / 'physics.yaml'


class PhysicsFileError(ValueError):
    """A physics model file that cannot be read or holds an impossible value."""


@dataclass(frozen=True)
class PiezoModel:
    """A stick-slip positioner (docs/physics.md, 'Piezo actuators')."""

    step_m: float              # nominal coarse step
    step_spread: float         # +- relative spread of a step (uniform)
    asymmetry: float           # backward steps are (1 - asymmetry) of forward ones
    max_step_rate_hz: float
    fine_range_m: float        # fine (scan) mode within this of the target
    fine_resolution_m: float
    blocking_force_n: float    # a step shrinks by (1 - F_load / F_block)
    holding_force_n: float     # beyond this axial load the slider slips
    slip_speed_mps: float
    load_filter_s: float = 0.0  # time constant of the load the drive feels


@dataclass(frozen=True)
class NeedleModel:
    """The needle's cross-section and material (a cantilever clamped at its hub)."""

    outer_diameter_m: float
    inner_diameter_m: float
    youngs_modulus_pa: float

    @property
    def area_moment_m4(self) -> float:
        """I = pi (D^4 - d^4) / 64 of the tube [m^4]."""
        return math.pi * (self.outer_diameter_m ** 4 - self.inner_diameter_m ** 4) / 64

    @property
    def bending_stiffness_nm2(self) -> float:
        """E I [N m^2]."""
        return self.youngs_modulus_pa * self.area_moment_m4


@dataclass(frozen=True)
class SensorNoise:
    """The linear actuators' own position sensors (fidelity realistic)."""

    noise_std_m: float
    quantisation_m: float
    latency_s: float


@dataclass(frozen=True)
class PhysicsModel:
    piezo: PiezoModel
    needle: NeedleModel
    sensor: SensorNoise
    trocar_stiffness_npm: float       # lateral spring of the trocar in the sclera [N/m]
    retina_stiffness_npm: float       # the retina under the needle's tip [N/m]
    density_kgpm3: float              # of the robot's parts
    motor_position_gain: float        # PyBullet POSITION_CONTROL kp of the joint motors
    roll_torque_nm: float             # torque limit of R6
    source: str = '<memory>'


# (section, key, unit, lowest allowed, highest allowed): the file's entries.
_ENTRIES = {
    'piezo': [('step', 'm', 1e-9, 1e-4), ('step_spread', '1', 0.0, 0.5),
              ('asymmetry', '1', 0.0, 0.5), ('max_step_rate', 'Hz', 1.0, 1e6),
              ('fine_range', 'm', 0.0, 1e-3), ('fine_resolution', 'm', 0.0, 1e-6),
              ('blocking_force', 'N', 1e-3, 1e3), ('holding_force', 'N', 1e-3, 1e3),
              ('slip_speed', 'm/s', 0.0, 1.0), ('load_filter', 's', 0.0, 1.0)],
    'links': [('density', 'kg/m^3', 1.0, 3e4)],
    'motors': [('position_gain', '1', 1e-3, 1.0), ('roll_torque', 'N m', 1e-6, 100.0)],
    'sensor': [('noise_std', 'm', 0.0, 1e-3), ('quantisation', 'm', 0.0, 1e-3),
               ('latency', 's', 0.0, 1.0)],
    'needle': [('outer_diameter', 'm', 1e-5, 5e-3), ('inner_diameter', 'm', 0.0, 5e-3),
               ('youngs_modulus', 'Pa', 1e6, 1e13)],
    'trocar': [('lateral_stiffness', 'N/m', 1e-3, 1e7)],
    'retina': [('stiffness', 'N/m', 1e-3, 1e7)],
}


def _entry(data: dict, section: str, key: str, unit: str, low: float, high: float,
           where: str) -> float:
    name = f'{section}.{key}'
    entry = (data.get(section) or {}).get(key)
    if not isinstance(entry, dict) or not {'value', 'unit', 'source'} <= entry.keys():
        raise PhysicsFileError(f'{where}: {name} needs value, unit and source')
    if str(entry['unit']) != unit:
        raise PhysicsFileError(f"{where}: {name} must be given in {unit}, not {entry['unit']}")
    if not str(entry['source']).strip():
        raise PhysicsFileError(f'{where}: {name} needs a source (or "assumed: ...")')
    value = entry['value']
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or not low <= value <= high:
        raise PhysicsFileError(f'{where}: {name} = {value!r} {unit} is not in [{low}, {high}]')
    return float(value)


def physics_from_dict(data: dict, source: str = '<memory>') -> PhysicsModel:
    if not isinstance(data, dict):
        raise PhysicsFileError(f'{source}: expected a mapping of sections')
    v = {f'{section}.{key}': _entry(data, section, key, unit, low, high, source)
         for section, entries in _ENTRIES.items() for key, unit, low, high in entries}
    piezo = PiezoModel(v['piezo.step'], v['piezo.step_spread'], v['piezo.asymmetry'],
                       v['piezo.max_step_rate'], v['piezo.fine_range'],
                       v['piezo.fine_resolution'], v['piezo.blocking_force'],
                       v['piezo.holding_force'], v['piezo.slip_speed'],
                       v['piezo.load_filter'])
    if piezo.fine_range_m < piezo.step_m * (1 + piezo.step_spread):
        raise PhysicsFileError(f'{source}: piezo.fine_range must be at least the largest coarse '
                               'step, or the coarse steps could overshoot it')
    if piezo.holding_force_n > piezo.blocking_force_n:
        raise PhysicsFileError(f'{source}: piezo.holding_force cannot exceed '
                               'piezo.blocking_force')
    needle = NeedleModel(v['needle.outer_diameter'], v['needle.inner_diameter'],
                         v['needle.youngs_modulus'])
    if needle.inner_diameter_m >= needle.outer_diameter_m:
        raise PhysicsFileError(f'{source}: needle.inner_diameter must be below outer_diameter')
    sensor = SensorNoise(v['sensor.noise_std'], v['sensor.quantisation'], v['sensor.latency'])
    return PhysicsModel(piezo, needle, sensor, v['trocar.lateral_stiffness'],
                        v['retina.stiffness'], v['links.density'],
                        v['motors.position_gain'], v['motors.roll_torque'], source)


def load_physics(path: str | Path | None = None) -> PhysicsModel:
    """The physics model of `path` (default: this package's physics.yaml)."""
    if path is None:
        return default_physics()
    return _load(str(path))


@functools.cache
def default_physics() -> PhysicsModel:
    return _load(str(DEFAULT_PHYSICS_FILE))


def _load(path: str) -> PhysicsModel:
    try:
        text = Path(path).read_text(encoding='utf-8')
        data = yaml.safe_load(text)
    except OSError as error:
        raise PhysicsFileError(f'{path}: cannot read: {error.strerror or error}') from None
    except yaml.YAMLError as error:
        raise PhysicsFileError(f'{path}: not valid YAML: {error}') from None
    return physics_from_dict(data, path)
