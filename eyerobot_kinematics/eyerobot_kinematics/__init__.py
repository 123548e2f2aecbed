"""Kinematics of the eyerobot ophthalmic robot, in pure Python and numpy.

It imports nothing of ROS and nothing else of eyerobot, so every other package may import
it. Its functions take and return numpy arrays in SI units (m, rad) in the frames `base`
and `tip` (docs/architecture.md), one input (q of shape (6,)) or a batch ((N, 6), ...):
FK, IK and RCM IK (`forward`, `inverse`, `rcm_inverse`, `rcm_error`), the Jacobian, the
PCJM maps, the limits, the entry angles (`trocar_alignment`), rotations, and the scene
(`load_scene`). Bad input raises InvalidInput; a target outside the limits,
UnreachableTarget. docs/guides/kinematics.md has examples.
"""

from ._arrays import as_float_array, clip_float
from .entry import TrocarAlignment, trocar_alignment, trocar_axis
from .errors import InvalidInput, UnreachableTarget
from .kinematics import (
    dh_transform,
    forward,
    forward_dh,
    forward_floats,
    inverse,
    jacobian,
    rcm_depth,
    rcm_error,
    rcm_inverse,
    rcm_inverse_floats,
)
from .limits import LimitViolation, check_limits, limit_violations, within_limits
from .model import (
    ACTUATOR_NAMES,
    JOINT_NAMES,
    Actuator,
    DHRow,
    ModelFileError,
    RobotModel,
    default_model,
    load_model,
)
from .pcjm import (
    actuators_to_joints,
    actuators_to_joints_floats,
    joints_to_actuators,
    joints_to_actuators_floats,
)
from .scene import Scene, SceneFileError, default_scene, load_scene
from .transforms import (
    quaternion_from_rotation,
    rotation_from_quaternion,
    rotation_from_rpy,
    rpy_from_rotation,
)

__all__ = [
    'ACTUATOR_NAMES', 'JOINT_NAMES', 'Actuator', 'DHRow', 'InvalidInput', 'LimitViolation',
    'ModelFileError', 'RobotModel', 'Scene', 'SceneFileError', 'TrocarAlignment',
    'UnreachableTarget', 'default_scene', 'load_scene',
    'actuators_to_joints', 'actuators_to_joints_floats', 'as_float_array', 'check_limits',
    'clip_float',
    'default_model', 'dh_transform',
    'forward', 'forward_floats',
    'forward_dh', 'inverse', 'jacobian', 'joints_to_actuators',
    'joints_to_actuators_floats', 'limit_violations',
    'load_model', 'quaternion_from_rotation', 'rcm_depth', 'rcm_error', 'rcm_inverse',
    'rcm_inverse_floats',
    'rotation_from_quaternion', 'rotation_from_rpy', 'rpy_from_rotation', 'trocar_alignment',
    'trocar_axis', 'within_limits',
]
