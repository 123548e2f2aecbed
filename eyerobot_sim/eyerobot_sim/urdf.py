"""The robot's URDF, generated from the eyerobot_kinematics model (one source of truth).

Each DH row i becomes a URDF joint q{i} about or along its frame's z axis,
followed by the row's constant transform Rz(theta) Tz(d) Tx(a) Rx(alpha) as the
origin of the next joint; a fixed joint to the `tip` link closes the chain. The
links therefore carry the DH frames: link `base` is DH frame 0 and `tip` is DH
frame 6 (z along the needle), so the simulated tip pose is forward(q).
"""

import xml.etree.ElementTree as ET

import numpy as np

from eyerobot_kinematics import JOINT_NAMES, RobotModel, default_model, dh_transform
from eyerobot_kinematics.transforms import rpy_from_rotation

BASE_LINK = 'base'
TIP_LINK = 'tip'
# The links that the six joints move, in chain order (child of joint q0 .. q5).
MOVING_LINKS = ('pcjm_a_stage', 'pcjm_a_rotor', 'pcjm_b_stage', 'pcjm_b_rotor',
                'needle_carriage', 'needle')
LINK_MASS_KG = 0.01
LINK_INERTIA_KG_M2 = 1e-6


def _origin(parent: ET.Element, T: np.ndarray) -> None:
    xyz = ' '.join(repr(float(v)) for v in T[:3, 3])
    rpy = ' '.join(repr(float(v)) for v in rpy_from_rotation(T[:3, :3]))
    ET.SubElement(parent, 'origin', xyz=xyz, rpy=rpy)


def _link(robot: ET.Element, name: str) -> ET.Element:
    link = ET.SubElement(robot, 'link', name=name)
    inertial = ET.SubElement(link, 'inertial')
    ET.SubElement(inertial, 'origin', xyz='0 0 0', rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=repr(LINK_MASS_KG))
    i = repr(LINK_INERTIA_KG_M2)
    ET.SubElement(inertial, 'inertia', ixx=i, iyy=i, izz=i, ixy='0', ixz='0', iyz='0')
    return link


def _joint_speed_limit(model: RobotModel, joint: int) -> float:
    """Joint speed limit [m/s or rad/s] from the actuators that drive the joint."""
    speeds = model.actuator_max_speed
    if joint in (1, 3):  # a PCJM angle: both actuators at full speed, opposite ways, at q = 0
        return float(2 * speeds[joint - 1] / model.pcjm_spacing)
    return float(speeds[(1, None, 3, None, 4, 5)[joint]])


def robot_urdf(model: RobotModel | None = None) -> str:
    """The URDF (XML text) of the robot described by `model` (default: robot.yaml)."""
    m = model or default_model()
    robot = ET.Element('robot', name='eyerobot')
    _link(robot, BASE_LINK)
    parent, origin = BASE_LINK, np.eye(4)
    for i, row in enumerate(m.dh):
        child = MOVING_LINKS[i]
        _link(robot, child)
        joint = ET.SubElement(robot, 'joint', name=JOINT_NAMES[i], type=row.kind)
        _origin(joint, origin)
        ET.SubElement(joint, 'parent', link=parent)
        ET.SubElement(joint, 'child', link=child)
        ET.SubElement(joint, 'axis', xyz='0 0 1')
        ET.SubElement(joint, 'limit', lower=repr(float(m.joint_lower[i])),
                      upper=repr(float(m.joint_upper[i])), effort='10',
                      velocity=repr(_joint_speed_limit(m, i)))
        parent, origin = child, dh_transform(row.theta, row.d, row.a, row.alpha)
    _link(robot, TIP_LINK)
    tip = ET.SubElement(robot, 'joint', name='tip_joint', type='fixed')
    _origin(tip, origin)
    ET.SubElement(tip, 'parent', link=parent)
    ET.SubElement(tip, 'child', link=TIP_LINK)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


__all__ = ['BASE_LINK', 'MOVING_LINKS', 'TIP_LINK', 'robot_urdf']
