"""The robot's URDF, generated from the eyerobot_kinematics model (one source of truth).

Each DH row becomes a URDF joint q{i} and the links carry the DH frames (link `base` is
DH frame 0, `tip` DH frame 6), so the simulated tip pose is forward(q). Every link has
visual and collision geometry sized like the real parts, and a mass and inertia from
their volumes. `robot_urdf(mesh_dir=...)` writes the cylinders' visuals as OBJ meshes.
How and why: docs/architecture.md, "eyerobot_sim".
"""

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eyerobot_kinematics import JOINT_NAMES, RobotModel, default_model, dh_transform
from eyerobot_kinematics.transforms import rpy_from_rotation

from .physics_model import PhysicsModel, default_physics

BASE_LINK = 'base'
TIP_LINK = 'tip'
# The links that the six joints move, in chain order (child of joint q0 .. q5).
MOVING_LINKS = ('pcjm_a_stage', 'pcjm_a_rotor', 'pcjm_b_stage', 'pcjm_b_rotor',
                'needle_carriage', 'needle')
TIP_MASS_KG = 1e-6  # the tip link: a point of the needle, all but massless

# The needle: a 27 G cannula (0.4 mm) whose shaft ends at the tip (the `tip` frame).
# The default model's needle (robot.yaml): diameter and shaft length [m].
NEEDLE_DIAMETER_M = default_model().needle_diameter
NEEDLE_LENGTH_M = default_model().needle_length
NEEDLE_HUB_DIAMETER_M = 0.002

# Sizes of the other parts [m].
_MM = 1e-3
BASE_PLATE_SIZE_M = (44 * _MM, 36 * _MM, 4 * _MM)   # x, y, z; its top face is z = 0
STAGE_SIZE_M = (26 * _MM, 10 * _MM, 8 * _MM)        # PCJM stage: across, along y, height
COLUMN_DEPTH_M = 6 * _MM                            # the first PCJM's guide column, along y
ROTOR_SHAFT_RADIUS_M = 3 * _MM                      # the first PCJM's rotor axle
ARM_WIDTH_M = 8 * _MM                               # both PCJM arms
ARM_DEPTH_M = 6 * _MM                               # first arm, along y
ARM_B_HEIGHT_M = 8 * _MM                            # second arm, along z
GUIDE_THICKNESS_M = 3 * _MM                         # the second PCJM's guide plate
PIVOT_RADIUS_M = 4 * _MM                            # the second PCJM's rotor pivot
PIVOT_HEIGHT_M = 10 * _MM
CARRIAGE_SIZE_M = (10 * _MM, 8 * _MM, 8 * _MM)      # along the needle, across, height
RAIL_SIZE_M = (5 * _MM, 3 * _MM)                    # insertion rail: width, height
CYLINDER_SIDES = 32                                 # of the cylinders' visual meshes

# URDF materials (name: rgba).
MATERIALS = {
    'dark_metal': (0.30, 0.31, 0.34, 1.0),
    'metal': (0.62, 0.63, 0.66, 1.0),
    'light_metal': (0.80, 0.81, 0.83, 1.0),
    'hub': (0.15, 0.35, 0.80, 1.0),
    'needle': (0.95, 0.65, 0.10, 1.0),
}


@dataclass(frozen=True)
class Part:
    """One box, cylinder or sphere of a link: its pose in the link frame and size [m].

    A box has size (x, y, z); a cylinder (radius, length), its axis along the pose's
    z; a sphere (radius,).
    """

    name: str
    shape: str                 # 'box', 'cylinder' or 'sphere'
    size: tuple[float, ...]    # [m]
    T_link_part: np.ndarray    # (4, 4)
    material: str


def home_link_poses(model: RobotModel | None = None) -> dict[str, np.ndarray]:
    """T_base_link (4, 4) of every link at q = 0: link MOVING_LINKS[i] has DH frame i."""
    m = model or default_model()
    poses, T = {BASE_LINK: np.eye(4)}, np.eye(4)
    for i, row in enumerate(m.dh):
        poses[MOVING_LINKS[i]] = T
        T = T @ dh_transform(row.theta, row.d, row.a, row.alpha)
    poses[TIP_LINK] = T
    return poses


def _pose(rotation: np.ndarray, position) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, position
    return T


def _z_to(axis) -> np.ndarray:
    """A rotation whose z axis is the base axis `axis` ('x', 'y' or 'z')."""
    return {'x': np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
            'y': np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
            'z': np.eye(3)}[axis]


def _box_between(lower, upper) -> tuple[tuple[float, ...], np.ndarray]:
    """Size and base pose of the axis-aligned box with corners lower, upper [m]."""
    lower, upper = np.minimum(lower, upper), np.maximum(lower, upper)
    return tuple(float(v) for v in upper - lower), _pose(np.eye(3), (lower + upper) / 2)


def robot_parts(model: RobotModel | None = None) -> dict[str, list[Part]]:
    """The geometry of every link (name: parts, in the link frame), from the model."""
    m = model or default_model()
    homes = home_link_poses(m)
    p1, p2, p3, p4 = (homes[MOVING_LINKS[i]][:3, 3] for i in (1, 2, 3, 4))
    parts: dict[str, list[Part]] = {name: [] for name in homes}

    def box(link, name, lower, upper, material):
        size, T_base_part = _box_between(np.asarray(lower, float), np.asarray(upper, float))
        parts[link].append(Part(name, 'box', size, np.linalg.inv(homes[link]) @ T_base_part,
                                material))

    def cylinder(link, name, radius, start, end, axis, material):
        start, end = np.asarray(start, float), np.asarray(end, float)
        T_base_part = _pose(_z_to(axis), (start + end) / 2)
        parts[link].append(Part(name, 'cylinder', (radius, float(np.linalg.norm(end - start))),
                                np.linalg.inv(homes[link]) @ T_base_part, material))

    sx, sy, sz = (v / 2 for v in STAGE_SIZE_M)  # half sizes
    bx, by, bz = BASE_PLATE_SIZE_M
    # base: the plate (top face at z = 0) and the first PCJM's column behind its stage,
    # tall enough to guide the stage over the whole travel of q0.
    box(BASE_LINK, 'base_plate', (p1[0] - bx / 2, p1[1] - by / 2, -bz),
        (p1[0] + bx / 2, p1[1] + by / 2, 0.0), 'dark_metal')
    column_top = p1[2] + max(float(m.joint_upper[0]), 0.0) + sz
    box(BASE_LINK, 'column', (p1[0] - sx, p1[1] - sy - COLUMN_DEPTH_M, 0.0),
        (p1[0] + sx, p1[1] - sy, column_top), 'dark_metal')
    # First PCJM: its stage (moves along z) and its rotor (turns about y through p1):
    # an axle along y to the elbow, the arm l1 up to below the second PCJM's guide.
    box(MOVING_LINKS[0], 'stage', p1 - (sx, sy, sz), p1 + (sx, sy, sz), 'metal')
    elbow = np.array([p1[0], p2[1], p1[2]])
    cylinder(MOVING_LINKS[1], 'axle', ROTOR_SHAFT_RADIUS_M, p1, elbow, 'y', 'light_metal')
    guide_top = p2[2] - sz
    box(MOVING_LINKS[1], 'arm', elbow - (ARM_WIDTH_M / 2, ARM_DEPTH_M / 2, ARM_WIDTH_M / 2),
        (p2[0] + ARM_WIDTH_M / 2, p2[1] + ARM_DEPTH_M / 2, guide_top - GUIDE_THICKNESS_M),
        'light_metal')
    box(MOVING_LINKS[1], 'guide', (p2[0] - sx, p2[1] - ARM_DEPTH_M / 2,
                                   guide_top - GUIDE_THICKNESS_M),
        (p2[0] + sx, p3[1] + PIVOT_RADIUS_M, guide_top), 'metal')
    # Second PCJM: its stage (moves along y) from p2 to the pivot, its rotor (turns
    # about z through p3): the pivot and the arm l3 along y to the carriage.
    stage_x = (p2[0] + p3[0]) / 2
    box(MOVING_LINKS[2], 'stage', (stage_x - sx, p2[1], p2[2] - sz),
        (stage_x + sx, p3[1] - PIVOT_RADIUS_M, p2[2] + sz), 'metal')
    cylinder(MOVING_LINKS[3], 'pivot', PIVOT_RADIUS_M, p3 - (0, 0, PIVOT_HEIGHT_M / 2),
             p3 + (0, 0, PIVOT_HEIGHT_M / 2), 'z', 'light_metal')
    box(MOVING_LINKS[3], 'arm', p3 + (-ARM_WIDTH_M / 2, PIVOT_RADIUS_M, -ARM_B_HEIGHT_M / 2),
        p4 + (ARM_WIDTH_M / 2, ARM_WIDTH_M / 2, ARM_B_HEIGHT_M / 2), 'light_metal')
    # The insertion rail under the carriage, over the carriage's travel (q4) along -x.
    cl, cw, ch = CARRIAGE_SIZE_M
    rail_w, rail_h = RAIL_SIZE_M
    travel = max(float(m.joint_upper[4]), 0.0)
    box(MOVING_LINKS[3], 'rail', p4 + (cl / 2, -rail_w / 2, -ch / 2 - rail_h),
        p4 + (-travel - cl / 2, rail_w / 2, -ch / 2), 'metal')
    # The needle carriage (slides along the needle with q4) and the hub from its front
    # face to the back end of the needle shaft, in the carriage frame (z along the needle).
    carriage = MOVING_LINKS[4]
    box(carriage, 'carriage', p4 - (cl / 2, cw / 2, ch / 2), p4 + (cl / 2, cw / 2, ch / 2),
        'metal')
    hub_start, hub_end = cl / 2, m.d4 - m.needle_length
    if hub_end > hub_start:
        parts[carriage].append(Part('hub', 'cylinder', (NEEDLE_HUB_DIAMETER_M / 2,
                                                        hub_end - hub_start),
                                    _pose(np.eye(3), (0, 0, (hub_start + hub_end) / 2)), 'hub'))
    # The needle shaft ends at the tip: the needle frame is the tip frame turned by q5.
    parts[MOVING_LINKS[5]].append(Part(
        'shaft', 'cylinder', (m.needle_diameter / 2, m.needle_length),
        _pose(np.eye(3), (0, 0, -m.needle_length / 2)), 'needle'))
    # The tip link: a sphere of the needle's radius inside the shaft's end, so that it
    # has geometry without changing the needle's outline.
    parts[TIP_LINK].append(Part('point', 'sphere', (m.needle_diameter / 2,),
                                _pose(np.eye(3), (0, 0, -m.needle_diameter / 2)), 'needle'))
    return parts


def cylinder_mesh(radius_m: float, length_m: float, sides: int = CYLINDER_SIDES
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed cylinder about z, centred on the origin, as a triangle mesh [m].

    Returns vertices (V, 3), triangle indices (T, 3), counter-clockwise seen from
    outside, and vertex normals (V, 3) (the caps have vertices of their own, so the
    edges stay sharp).
    """
    angle = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    radial = np.stack([np.cos(angle), np.sin(angle), np.zeros(sides)], axis=-1)
    half = length_m / 2
    ring = radius_m * radial
    bottom, top = ring - (0, 0, half), ring + (0, 0, half)
    j = np.arange(sides)
    k = (j + 1) % sides
    # The side: bottom ring 0..n-1, top ring n..2n-1.
    side = np.concatenate([np.stack([j, k, k + sides], -1),
                           np.stack([j, k + sides, j + sides], -1)])
    # The caps: a centre vertex and a ring each.
    b0, t0 = 2 * sides, 3 * sides + 1
    bottom_cap = np.stack([np.full(sides, b0), b0 + 1 + k, b0 + 1 + j], -1)
    top_cap = np.stack([np.full(sides, t0), t0 + 1 + j, t0 + 1 + k], -1)
    vertices = np.concatenate([bottom, top, [(0, 0, -half)], bottom, [(0, 0, half)], top])
    down, up = np.tile((0.0, 0.0, -1.0), (sides + 1, 1)), np.tile((0.0, 0.0, 1.0), (sides + 1, 1))
    normals = np.concatenate([radial, radial, down, up])
    return vertices, np.concatenate([side, bottom_cap, top_cap]), normals


def obj_text(vertices, triangles, normals) -> str:
    """A Wavefront OBJ file of a triangle mesh with vertex normals."""
    lines = [f'v {x!r} {y!r} {z!r}' for x, y, z in np.asarray(vertices, float).tolist()]
    lines += [f'vn {x!r} {y!r} {z!r}' for x, y, z in np.asarray(normals, float).tolist()]
    lines += ['f ' + ' '.join(f'{i + 1}//{i + 1}' for i in triangle)
              for triangle in np.asarray(triangles, int).tolist()]
    return '\n'.join(lines) + '\n'


def _number(v: float) -> str:
    return repr(round(float(v), 12) + 0.0)  # to the picometre; + 0.0 turns -0.0 into 0.0


def _origin(parent: ET.Element, T: np.ndarray, exact: bool = True) -> None:
    number = (lambda v: repr(float(v))) if exact else _number
    xyz = ' '.join(number(v) for v in T[:3, 3])
    rpy = ' '.join(number(v) for v in rpy_from_rotation(T[:3, :3]))
    ET.SubElement(parent, 'origin', xyz=xyz, rpy=rpy)


def _geometry(parent: ET.Element, part: Part, mesh: Path | None = None) -> None:
    geometry = ET.SubElement(parent, 'geometry')
    if mesh is not None:
        ET.SubElement(geometry, 'mesh', filename=str(mesh), scale='1 1 1')
    elif part.shape == 'box':
        ET.SubElement(geometry, 'box', size=' '.join(_number(v) for v in part.size))
    elif part.shape == 'cylinder':
        ET.SubElement(geometry, 'cylinder', radius=_number(part.size[0]),
                      length=_number(part.size[1]))
    else:
        ET.SubElement(geometry, 'sphere', radius=_number(part.size[0]))


def part_mass_properties(part: Part, density_kgpm3: float):
    """(mass [kg], centre (3,) and inertia (3, 3) about the centre, in the link frame)
    of a solid part."""
    if part.shape == 'box':
        x, y, z = part.size
        mass = density_kgpm3 * x * y * z
        inertia = mass / 12 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    elif part.shape == 'cylinder':
        r, h = part.size
        mass = density_kgpm3 * math.pi * r * r * h
        side = mass * (3 * r * r + h * h) / 12
        inertia = np.diag([side, side, mass * r * r / 2])
    else:
        (r,) = part.size
        mass = density_kgpm3 * 4 / 3 * math.pi * r ** 3
        inertia = np.eye(3) * (0.4 * mass * r * r)
    R = part.T_link_part[:3, :3]
    return mass, part.T_link_part[:3, 3].copy(), R @ inertia @ R.T


def link_mass_properties(parts: list[Part], density_kgpm3: float, about_origin: bool = False):
    """(mass, centre of mass (3,), inertia (3, 3) about it) of a link's parts; with
    `about_origin`, about the link frame's origin instead (parallel axes)."""
    props = [part_mass_properties(p, density_kgpm3) for p in parts]
    mass = sum(m for m, _, _ in props)
    centre = np.zeros(3) if about_origin or mass == 0 else \
        sum(m * c for m, c, _ in props) / mass
    inertia = np.zeros((3, 3))
    for m, c, part_inertia in props:
        r = c - centre
        inertia += part_inertia + m * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, centre, inertia


def _link(robot: ET.Element, name: str, parts: list[Part], physics: PhysicsModel,
          mesh_dir: Path | None = None) -> ET.Element:
    link = ET.SubElement(robot, 'link', name=name)
    inertial = ET.SubElement(link, 'inertial')
    mass, centre, inertia = link_mass_properties(parts, physics.density_kgpm3,
                                           about_origin=name == TIP_LINK)
    if name == TIP_LINK:
        mass, inertia = TIP_MASS_KG, inertia * (TIP_MASS_KG / mass)
    ET.SubElement(inertial, 'origin', xyz=' '.join(_number(v) for v in centre), rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=repr(float(mass)))
    i = inertia
    ET.SubElement(inertial, 'inertia', ixx=repr(i[0, 0]), iyy=repr(i[1, 1]), izz=repr(i[2, 2]),
                  ixy=repr(i[0, 1]), ixz=repr(i[0, 2]), iyz=repr(i[1, 2]))
    for part in parts:
        visual = ET.SubElement(link, 'visual', name=f'{name}_{part.name}')
        _origin(visual, part.T_link_part, exact=False)
        mesh = None
        if mesh_dir is not None and part.shape == 'cylinder':
            mesh = mesh_dir / f'{name}_{part.name}.obj'
            mesh.write_text(obj_text(*cylinder_mesh(*part.size)), encoding='utf-8')
        _geometry(visual, part, mesh)
        ET.SubElement(visual, 'material', name=part.material)
    for part in parts:
        collision = ET.SubElement(link, 'collision', name=f'{name}_{part.name}')
        _origin(collision, part.T_link_part, exact=False)
        _geometry(collision, part)
    return link


def _joint_speed_limit(model: RobotModel, joint: int) -> float:
    """Joint speed limit [m/s or rad/s] from the actuators that drive the joint."""
    speeds = model.actuator_max_speed
    if joint in (1, 3):  # a PCJM angle: both actuators at full speed, opposite ways, at q = 0
        return float(2 * speeds[joint - 1] / model.pcjm_spacing)
    return float(speeds[(1, None, 3, None, 4, 5)[joint]])


def joint_effort_limits(model: RobotModel, physics: PhysicsModel) -> np.ndarray:
    """The joints' force [N] and torque [N m] limits from the actuators' blocking force:
    q0, q2, q4 one actuator's force; q1, q3 that force on the PCJM's arm d; q5 the roll's
    torque (docs/physics.md)."""
    f, d = physics.piezo.blocking_force_n, model.pcjm_spacing
    return np.array([f, f * d, f, f * d, f, physics.roll_torque_nm])


def robot_urdf(model: RobotModel | None = None, mesh_dir: str | Path | None = None,
               physics: PhysicsModel | None = None) -> str:
    """The URDF (XML text) of the robot described by `model` (default: robot.yaml).

    With `mesh_dir` (an existing directory), the cylinders' visuals are written there
    as OBJ files and the URDF refers to them by absolute path, so that PyBullet draws
    them at their true size (see the module docstring); the collision geometry stays
    primitive. Without it the URDF has primitive geometry only, and writes no file.
    """
    m = model or default_model()
    physics = physics or default_physics()
    parts = robot_parts(m)
    efforts = joint_effort_limits(m, physics)
    mesh_dir = None if mesh_dir is None else Path(mesh_dir).resolve()
    robot = ET.Element('robot', name='eyerobot')
    for name, rgba in MATERIALS.items():
        material = ET.SubElement(robot, 'material', name=name)
        ET.SubElement(material, 'color', rgba=' '.join(repr(v) for v in rgba))
    _link(robot, BASE_LINK, parts[BASE_LINK], physics, mesh_dir)
    parent, origin = BASE_LINK, np.eye(4)
    for i, row in enumerate(m.dh):
        child = MOVING_LINKS[i]
        _link(robot, child, parts[child], physics, mesh_dir)
        joint = ET.SubElement(robot, 'joint', name=JOINT_NAMES[i], type=row.kind)
        _origin(joint, origin)
        ET.SubElement(joint, 'parent', link=parent)
        ET.SubElement(joint, 'child', link=child)
        ET.SubElement(joint, 'axis', xyz='0 0 1')
        ET.SubElement(joint, 'limit', lower=repr(float(m.joint_lower[i])),
                      upper=repr(float(m.joint_upper[i])), effort=repr(float(efforts[i])),
                      velocity=repr(_joint_speed_limit(m, i)))
        parent, origin = child, dh_transform(row.theta, row.d, row.a, row.alpha)
    _link(robot, TIP_LINK, parts[TIP_LINK], physics, mesh_dir)
    tip = ET.SubElement(robot, 'joint', name='tip_joint', type='fixed')
    _origin(tip, origin)
    ET.SubElement(tip, 'parent', link=parent)
    ET.SubElement(tip, 'child', link=TIP_LINK)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


__all__ = ['BASE_LINK', 'MATERIALS', 'MOVING_LINKS', 'NEEDLE_DIAMETER_M',
           'NEEDLE_HUB_DIAMETER_M', 'NEEDLE_LENGTH_M', 'TIP_LINK', 'Part', 'cylinder_mesh',
           'home_link_poses', 'joint_effort_limits', 'link_mass_properties', 'obj_text',
           'part_mass_properties', 'robot_parts', 'robot_urdf']
