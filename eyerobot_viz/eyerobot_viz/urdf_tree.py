"""A URDF's kinematic tree and its links' transforms for given joint positions: what
robot_state_publisher does (it has no Jazzy wheel), for any tree of revolute,
continuous, prismatic and fixed joints.

A joint's transform from its parent link to its child link is its origin (xyz, then
rpy as fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)) followed by its
motion: a rotation by the position about the unit axis (revolute, continuous) or a
translation by it along the axis (prismatic); a fixed joint has only its origin.
"""

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from eyerobot_kinematics.transforms import rotation_from_rpy

MOVING_TYPES = ('revolute', 'continuous', 'prismatic')
KNOWN_TYPES = (*MOVING_TYPES, 'fixed')


class UrdfError(ValueError):
    """A URDF that cannot be used, with the reason."""


@dataclass(frozen=True)
class Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) parent link -> joint frame at position 0
    axis: np.ndarray    # (3,) unit, in the joint frame

    def transform(self, position: float = 0.0) -> np.ndarray:
        """Parent link -> child link at `position` [rad or m]."""
        if self.type == 'fixed':
            return self.origin.copy()
        motion = np.eye(4)
        if self.type == 'prismatic':
            motion[:3, 3] = self.axis * position
        else:  # Rodrigues: rotation by `position` about the axis
            x, y, z = self.axis
            k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
            motion[:3, :3] = np.eye(3) + math.sin(position) * k + \
                (1.0 - math.cos(position)) * (k @ k)
        return self.origin @ motion


def _floats(text: str | None, count: int, default: str, what: str) -> np.ndarray:
    try:
        values = [float(v) for v in (text or default).split()]
    except ValueError:
        raise UrdfError(f'{what} must be {count} numbers, got {text!r}') from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UrdfError(f'{what} must be {count} finite numbers, got {text!r}')
    return np.array(values)


class UrdfTree:
    """The joints of a URDF, parents before children."""

    def __init__(self, urdf_text: str):
        try:
            robot = ET.fromstring(urdf_text)
        except ET.ParseError as error:
            raise UrdfError(f'not valid XML: {error}') from None
        if robot.tag != 'robot':
            raise UrdfError(f"the root element is <{robot.tag}>, not <robot>")
        links = [link.get('name') for link in robot.findall('link')]
        joints = [self._joint(element) for element in robot.findall('joint')]
        for joint in joints:
            for link in (joint.parent, joint.child):
                if link not in links:
                    raise UrdfError(f'joint {joint.name} names an unknown link {link!r}')
        children = {joint.child for joint in joints}
        roots = [link for link in links if link not in children]
        if len(roots) != 1:
            raise UrdfError(f'a URDF needs exactly one root link, found {roots}')
        self.root = roots[0]
        by_parent: dict[str, list[Joint]] = {}
        for joint in joints:
            by_parent.setdefault(joint.parent, []).append(joint)
        ordered, todo = [], [self.root]
        while todo:  # breadth first from the root: parents before children
            for joint in by_parent.get(todo.pop(0), []):
                ordered.append(joint)
                todo.append(joint.child)
        self.joints: tuple[Joint, ...] = tuple(ordered)
        self._by_child = {joint.child: joint for joint in ordered}

    @staticmethod
    def _joint(element) -> Joint:
        name, kind = element.get('name'), element.get('type')
        if kind not in KNOWN_TYPES:
            raise UrdfError(f'joint {name}: type {kind!r} is not one of {list(KNOWN_TYPES)}')
        parent, child = element.find('parent'), element.find('child')
        if parent is None or child is None:
            raise UrdfError(f'joint {name} needs a <parent> and a <child>')
        origin_element = element.find('origin')
        xyz = _floats(None if origin_element is None else origin_element.get('xyz'), 3,
                      '0 0 0', f'joint {name}: origin xyz')
        rpy = _floats(None if origin_element is None else origin_element.get('rpy'), 3,
                      '0 0 0', f'joint {name}: origin rpy')
        origin = np.eye(4)
        origin[:3, :3], origin[:3, 3] = rotation_from_rpy(rpy), xyz
        axis_element = element.find('axis')
        axis = _floats(None if axis_element is None else axis_element.get('xyz'), 3, '1 0 0',
                       f'joint {name}: axis')
        if kind != 'fixed':
            norm = float(np.linalg.norm(axis))
            if norm == 0.0:
                raise UrdfError(f'joint {name}: the axis is zero')
            axis = axis / norm
        return Joint(name, kind, parent.get('link'), child.get('link'), origin, axis)

    @property
    def moving_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.type in MOVING_TYPES)

    @property
    def fixed_joints(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.type == 'fixed')

    def moving_transforms(self, positions: dict[str, float]) -> list[tuple[str, str, np.ndarray]]:
        """(parent, child, transform) of each moving joint at `positions` (by joint name;
        every moving joint must be given, finite)."""
        missing = [j.name for j in self.moving_joints if j.name not in positions]
        if missing:
            raise UrdfError(f'no position for the joints {missing}')
        bad = [name for name, v in positions.items() if not math.isfinite(v)]
        if bad:
            raise UrdfError(f'positions must be finite: {bad}')
        return [(j.parent, j.child, j.transform(positions[j.name])) for j in self.moving_joints]

    def link_pose(self, link: str, positions: dict[str, float]) -> np.ndarray:
        """Root -> `link` at `positions` (the moving joints on its way must be given)."""
        T, name = np.eye(4), link
        while name != self.root:
            joint = self._by_child.get(name)
            if joint is None:
                raise UrdfError(f'unknown link {link!r}')
            position = 0.0 if joint.type == 'fixed' else positions[joint.name]
            T = joint.transform(position) @ T
            name = joint.parent
        return T
