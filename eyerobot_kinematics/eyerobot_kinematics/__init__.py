"""Kinematics of the eyerobot ophthalmic robot, in pure Python and numpy.

This package imports nothing of ROS and nothing else of eyerobot: every other
package may import it, and its functions take and return numpy arrays in SI
units (m, rad) in the frames named by DESIGN.md (`base`, `tip`, `eye`).
Every function takes one input (q of shape (6,)) or a batch ((N, 6), ...).

    forward(q) -> T_base_tip            inverse(T_base_tip) -> q
    jacobian(q) -> J (6x6, base, [v; w])
    actuators_to_joints(a) -> q         joints_to_actuators(q) -> a
    ..._floats(values, spacing): the same for one pose of plain floats (inner loops)
    rcm_inverse(tip_position, rcm_point, roll=0.0) -> q
    rcm_error(q, rcm_point) -> distance of the RCM point from the needle line [m]
    trocar_alignment(outer, inner) -> the PCJM angles and actuator differences
    check_limits(q) / limit_violations(q) / within_limits(q)
    quaternion_from_rotation(R) -> (x, y, z, w), and back; URDF rpy and back
    load_scene(path) / default_scene() -> Scene: eye, trocar (RCM), shape plane

as_float_array(value, tail, name) -> a checked float array (for other packages' input)

Bad input raises InvalidInput; a target outside the limits, UnreachableTarget.
"""

from ._arrays import as_float_array
from .entry import TrocarAlignment, trocar_alignment, trocar_axis
from .errors import InvalidInput, UnreachableTarget
from .kinematics import (
    dh_transform,
    forward,
    forward_dh,
    inverse,
    jacobian,
    rcm_depth,
    rcm_error,
    rcm_inverse,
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
    'default_model', 'dh_transform',
    'forward',
    'forward_dh', 'inverse', 'jacobian', 'joints_to_actuators',
    'joints_to_actuators_floats', 'limit_violations',
    'load_model', 'quaternion_from_rotation', 'rcm_depth', 'rcm_error', 'rcm_inverse',
    'rotation_from_quaternion', 'rotation_from_rpy', 'rpy_from_rotation', 'trocar_alignment',
    'trocar_axis', 'within_limits',
]
