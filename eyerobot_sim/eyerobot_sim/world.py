"""The bodies of a PyBullet world: the robot, the eyeball, the retina, the trocar, path markers.

`load_robot(client)` loads the robot's URDF (eyerobot_sim.urdf) with visuals PyBullet
draws at true size; `add_scene_bodies(client, scene)` adds the eye and the trocar, static
and visual only; `add_contact_bodies` the meshes of the contacts and `needle_probe` the
needle to query them with; `add_path_markers` draws a path as a thin tube. Positions in
`base` [m], the simulator's world frame. Why meshes: docs/architecture.md, "eyerobot_sim".
"""

import math
import tempfile
from pathlib import Path

import numpy as np

from eyerobot_kinematics import (
    JOINT_NAMES,
    RobotModel,
    Scene,
    as_float_array,
    quaternion_from_rotation,
)
from eyerobot_kinematics.contacts import EYE_WALL, RETINA, TROCAR

from .bullet import pybullet
from .physics_model import PhysicsModel
from .urdf import cylinder_mesh, robot_urdf

EYE_RGBA = (1.0, 1.0, 1.0, 0.25)       # semi-transparent white
RETINA_RGBA = (0.80, 0.22, 0.18, 1.0)  # reddish
TROCAR_RGBA = (0.55, 0.56, 0.60, 1.0)  # grey metal
PATH_RGBA = (0.10, 0.75, 0.20, 1.0)
# Resolution of the meshes: rings from a pole, points per ring (eye and retina),
# sides of the trocar.
SPHERE_RINGS = 32
SPHERE_SEGMENTS = 64
RETINA_RINGS = 32
RETINA_SEGMENTS = 64
TROCAR_SIDES = 24
# Resolution of the contact meshes (add_contact_bodies): rings per zone and points per
# ring. On the 12 mm eye a facet lies at most R (1 - cos(pi / segments)) = 3.6 um inside
# the sphere.
CONTACT_RINGS = 64
CONTACT_SEGMENTS = 128
# Sides of the polygon that a path tube's cross-section is.
TUBE_SIDES = 8
# PyBullet takes at most this many vertices for one mesh shape; longer tubes are split.
_MAX_MESH_VERTICES = 8192


def frame_with_z(axis) -> np.ndarray:
    """A rotation (3, 3) whose z axis is the unit vector along `axis` (3,)."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _static_body(client: int, visual: int, position, rotation=None, collision: int = -1) -> int:
    orientation = (0.0, 0.0, 0.0, 1.0) if rotation is None else \
        tuple(float(v) for v in quaternion_from_rotation(rotation))
    return pybullet.createMultiBody(
        baseMass=0.0, baseCollisionShapeIndex=collision, baseVisualShapeIndex=visual,
        basePosition=[float(v) for v in position], baseOrientation=orientation,
        physicsClientId=client)


def _for_queries_only(client: int, body: int) -> int:
    """Make `body` one for contact queries only: collision margin 0 (PyBullet's default
    margin is of the order of a millimetre here) and in no collision group, so it never
    pushes on the robot."""
    if body >= 0:
        pybullet.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=client)
        pybullet.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=client)
    return body


def sphere_mesh(radius_m: float, rings: int = SPHERE_RINGS, segments: int = SPHERE_SEGMENTS
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sphere about the origin as a triangle mesh [m]: vertices (V, 3), triangle
    indices (T, 3), counter-clockwise seen from outside, and normals (V, 3)."""
    polar = np.linspace(0.0, math.pi, rings + 1)[1:-1]
    azimuth = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    theta, phi = np.meshgrid(polar, azimuth, indexing='ij')
    ring_points = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                            np.cos(theta)], axis=-1).reshape(-1, 3)
    directions = np.vstack([[0.0, 0.0, 1.0], ring_points, [0.0, 0.0, -1.0]])
    south = len(directions) - 1

    def ring(i, j):  # vertex of ring i (0 = the one nearest the north pole), point j
        return 1 + i * segments + j % segments

    triangles = []
    for j in range(segments):
        triangles += [(0, ring(0, j), ring(0, j + 1)),
                      (south, ring(rings - 2, j + 1), ring(rings - 2, j))]
    for i in range(rings - 2):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            triangles += [(a, c, d), (a, d, b)]
    return radius_m * directions, np.array(triangles, dtype=np.int64), directions


def _mesh_visual(client: int, mesh, rgba) -> int:
    vertices, triangles, normals = mesh
    return pybullet.createVisualShape(
        pybullet.GEOM_MESH, vertices=np.asarray(vertices, float).tolist(),
        indices=np.asarray(triangles).ravel().tolist(), normals=np.asarray(normals).tolist(),
        rgbaColor=[float(v) for v in rgba], physicsClientId=client)


def retina_mesh(scene: Scene, rings: int = RETINA_RINGS,
                segments: int = RETINA_SEGMENTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The retina as a triangle mesh relative to the eye centre [m].

    The spherical cap of radius scene.inner_radius within scene.retina_half_angle of
    the posterior pole. Returns vertices (V, 3), triangle indices (T, 3) and vertex
    normals (V, 3); the triangles face the eye centre (counter-clockwise seen from
    inside), so a renderer that culls back faces shows the far side of the cap
    through its near side.
    """
    R = frame_with_z(scene.trocar_axis)  # z: from the eye centre to the posterior pole
    polar = np.linspace(0.0, scene.retina_half_angle, rings + 1)[1:]
    azimuth = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    theta, phi = np.meshgrid(polar, azimuth, indexing='ij')
    local = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                      np.cos(theta)], axis=-1).reshape(-1, 3)
    directions = np.vstack([[0.0, 0.0, 1.0], local]) @ R.T  # the pole, then ring by ring
    vertices = scene.inner_radius * directions

    def ring(i, j):  # vertex index of ring i (0 = first ring around the pole), point j
        return 1 + i * segments + j % segments

    triangles = []
    for j in range(segments):  # the fan around the pole
        triangles.append((0, ring(0, j + 1), ring(0, j)))
    for i in range(rings - 1):
        for j in range(segments):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            triangles += [(a, b, d), (a, d, c)]
    return vertices, np.array(triangles, dtype=np.int64), -directions


def zone_mesh(radius_m: float, axis, from_angle: float, to_angle: float, rings: int,
              segments: int) -> tuple[np.ndarray, np.ndarray]:
    """The zone of a sphere about the origin between two polar angles [rad] from `axis`
    (3,), as a triangle mesh [m]: vertices (V, 3) and triangle indices (T, 3). A zone
    from 0 or to pi ends in a point; degenerate triangles are left out."""
    R = frame_with_z(axis)
    polar = np.linspace(from_angle, to_angle, rings + 1)
    azimuth = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    theta, phi = np.meshgrid(polar, azimuth, indexing='ij')
    local = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                      np.cos(theta)], axis=-1).reshape(-1, 3)
    vertices = radius_m * local @ R.T
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing='ij')
    a, b = i * segments + j, i * segments + (j + 1) % segments
    c, d = a + segments, b + segments
    triangles = np.concatenate([np.stack([a, c, d], -1).reshape(-1, 3),
                                np.stack([a, d, b], -1).reshape(-1, 3)])
    corners = vertices[triangles]
    area = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                          axis=1)
    return vertices, triangles[area > 1e-6 * radius_m ** 2 / (rings * segments)]


def _contact_body(client: int, meshes, position, rotation=None) -> int:
    """A static body of concave triangle meshes (vertices, triangles) for contact queries
    only (`_for_queries_only`)."""
    vertices = np.concatenate([m[0] for m in meshes])
    offsets = np.cumsum([0] + [len(m[0]) for m in meshes[:-1]])
    triangles = np.concatenate([m[1] + offset for m, offset in zip(meshes, offsets,
                                                                    strict=True)])
    shape = pybullet.createCollisionShape(
        pybullet.GEOM_MESH, vertices=vertices.tolist(), indices=triangles.ravel().tolist(),
        flags=pybullet.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
    return _for_queries_only(client, _static_body(client, -1, position, rotation, shape))


def add_contact_bodies(client: int, scene: Scene) -> dict[str, int]:
    """The surfaces the needle can touch, as PyBullet collision meshes (no visuals), for
    PyBullet's contact queries: 'eye_wall' (the outer surface and the inner one outside
    the retina, both with the hole the cannula fills), 'retina' (the cap of the inner
    surface within scene.retina_half_angle of the posterior pole) and 'trocar' (the
    cannula's bore). Each is a surface, not a solid: a needle is in contact where it
    crosses one. Returns the body ids by the names of eyerobot_kinematics.contacts.
    """
    axis = scene.trocar_axis  # from the trocar to the posterior pole
    front = -axis             # from the eye centre to the trocar's hole
    retina_from = math.pi - scene.retina_half_angle

    def hole(radius):  # polar angle of the hole's rim on a sphere of `radius`
        return math.asin(min(1.0, scene.trocar_outer_radius / radius))

    inner, outer = scene.inner_radius, scene.eye_radius
    wall = [zone_mesh(outer, front, hole(outer), math.pi, CONTACT_RINGS, CONTACT_SEGMENTS),
            zone_mesh(inner, front, hole(inner), retina_from, CONTACT_RINGS, CONTACT_SEGMENTS)]
    retina = [zone_mesh(inner, front, retina_from, math.pi, CONTACT_RINGS // 2,
                        CONTACT_SEGMENTS)]
    # The bore: a tube of the bore radius along the cannula (z of its frame).
    angles = np.linspace(0.0, 2 * math.pi, CONTACT_SEGMENTS, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], -1) * scene.trocar_bore_radius
    half = scene.trocar_length / 2
    bore_vertices = np.concatenate([np.column_stack([ring, np.full(len(ring), z)])
                                    for z in (-half, half)])
    j = np.arange(CONTACT_SEGMENTS)
    k = (j + 1) % CONTACT_SEGMENTS
    bore = [(bore_vertices, np.concatenate([np.stack([j, k, k + CONTACT_SEGMENTS], -1),
                                            np.stack([j, k + CONTACT_SEGMENTS,
                                                      j + CONTACT_SEGMENTS], -1)]))]
    bodies = {
        EYE_WALL: _contact_body(client, wall, scene.eye_centre),
        RETINA: _contact_body(client, retina, scene.eye_centre),
        TROCAR: _contact_body(client, bore, (scene.trocar_outer + scene.trocar_inner) / 2,
                              frame_with_z(axis)),
    }
    if min(bodies.values()) < 0:
        raise RuntimeError(f'PyBullet refused a contact body: {bodies}')
    return bodies


def needle_probe(client: int, model: RobotModel) -> int:
    """The needle's shaft for contact queries: a capsule of the needle's radius that ends
    at the tip and is the needle's length long, its body frame at the shaft's middle, z
    along the needle. Margin 0 and in no collision group (like the contact bodies): the
    simulator places it on the needle's ground-truth pose before each query."""
    radius = model.needle_diameter / 2
    shape = pybullet.createCollisionShape(pybullet.GEOM_CAPSULE, radius=radius,
                                          height=model.needle_length - 2 * radius,
                                          physicsClientId=client)
    body = _for_queries_only(client, _static_body(client, -1, (0.0, 0.0, 0.0), collision=shape))
    if body < 0:
        raise RuntimeError('PyBullet refused the needle probe')
    return body


def add_scene_bodies(client: int, scene: Scene) -> dict[str, int]:
    """Add the eyeball, the retina and the trocar to PyBullet client `client`.

    Returns the body ids by name: 'eye' (a sphere of scene.eye_radius, its body
    frame at the eye centre), 'retina' (the cap on the inner wall, its body frame at
    the eye centre too) and 'trocar' (a cylinder of scene.trocar_outer_radius from
    the outer to the inner end, its body frame at the midpoint, z along
    scene.trocar_axis). The eye is semi-transparent (EYE_RGBA): PyBullet's GUI
    blends it, and render.render_png composites it (TinyRenderer draws it opaque).
    """
    bodies = {
        'eye': _static_body(client, _mesh_visual(client, sphere_mesh(scene.eye_radius),
                                                 EYE_RGBA), scene.eye_centre),
        'retina': _static_body(client, _mesh_visual(client, retina_mesh(scene), RETINA_RGBA),
                               scene.eye_centre),
        'trocar': _static_body(
            client, _mesh_visual(client, cylinder_mesh(scene.trocar_outer_radius,
                                                       scene.trocar_length, TROCAR_SIDES),
                                 TROCAR_RGBA),
            (scene.trocar_outer + scene.trocar_inner) / 2, frame_with_z(scene.trocar_axis)),
    }
    if min(bodies.values()) < 0:
        raise RuntimeError(f'PyBullet refused a scene body: {bodies}')
    return bodies


def _decimate(points: np.ndarray, spacing: float) -> np.ndarray:
    """The points of a polyline that lie at least `spacing` from the previous one kept
    (the first and the last always kept)."""
    kept = [points[0]]
    for point in points[1:-1]:
        if np.linalg.norm(point - kept[-1]) >= spacing:
            kept.append(point)
    if len(points) > 1 and np.linalg.norm(points[-1] - kept[-1]) > 0:
        if len(kept) > 1 and np.linalg.norm(points[-1] - kept[-1]) < spacing:
            kept[-1] = points[-1]
        else:
            kept.append(points[-1])
    return np.array(kept)


def tube_mesh(points, radius_m: float,
              sides: int = TUBE_SIDES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tube of radius `radius_m` along the polyline `points` (N >= 2, 3) [m].

    Returns vertices (N * sides, 3), triangle indices (T, 3) facing outwards and
    vertex normals (N * sides, 3). The cross-sections are carried along the line
    by parallel transport, so the tube does not twist.
    """
    points = np.asarray(points, float)
    tangents = np.gradient(points, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-300)
    frame = frame_with_z(tangents[0])
    normal = frame[:, 0]
    angles = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    normals = []
    for tangent in tangents:
        normal = normal - (normal @ tangent) * tangent
        if np.linalg.norm(normal) < 1e-9:  # the line turned back on itself
            normal = frame_with_z(tangent)[:, 0]
        normal /= np.linalg.norm(normal)
        binormal = np.cross(tangent, normal)
        normals.append(np.outer(np.cos(angles), normal) + np.outer(np.sin(angles), binormal))
    normals = np.concatenate(normals)
    vertices = np.repeat(points, sides, axis=0) + radius_m * normals
    triangles = []
    for i in range(len(points) - 1):
        for j in range(sides):
            a, b = i * sides + j, i * sides + (j + 1) % sides
            c, d = a + sides, b + sides
            triangles += [(a, b, d), (a, d, c)]
    return vertices, np.array(triangles, dtype=np.int64), normals


def add_path_markers(client: int, points, rgba=PATH_RGBA, radius_m: float = 5e-5) -> list[int]:
    """Show a polyline of base-frame points (N, 3) [m] as a thin tube of radius `radius_m`.

    Visual-only static bodies (TinyRenderer draws no debug lines): the tube is one
    mesh (split into several for long paths), with a sphere at each end. Points
    closer than `radius_m` to the previous one are skipped. Returns the body ids.
    """
    points = as_float_array(points, (3,), 'points').reshape(-1, 3)
    if len(points) == 0:
        return []
    if not radius_m > 0:
        raise ValueError(f'radius_m must be > 0, got {radius_m}')
    rgba = [float(v) for v in rgba]
    points = _decimate(points, radius_m)
    sphere = _mesh_visual(client, sphere_mesh(radius_m, 8, 16), rgba)
    bodies = [_static_body(client, sphere, points[0])]
    if len(points) == 1:
        return bodies
    per_mesh = _MAX_MESH_VERTICES // TUBE_SIDES
    for start in range(0, len(points) - 1, per_mesh - 1):
        chunk = points[start:start + per_mesh]
        bodies.append(_static_body(client, _mesh_visual(client, tube_mesh(chunk, radius_m),
                                                        rgba), (0.0, 0.0, 0.0)))
    bodies.append(_static_body(client, sphere, points[-1]))
    if min(bodies) < 0:
        raise RuntimeError('PyBullet refused a path marker body')
    return bodies


def load_robot(client: int, model: RobotModel | None = None, q=None,
               physics: PhysicsModel | None = None) -> tuple[int, list[int]]:
    """Load the robot's URDF into `client` with true-size visuals (cylinders as meshes,
    see eyerobot_sim.urdf), fixed base, at joints `q` (6,) [m, rad] (default: 0).

    Returns the body id and the joint indices of q0 .. q5.
    """
    values = None
    if q is not None:
        values = np.asarray(q, dtype=float).reshape(-1)
        if values.shape != (6,) or not np.all(np.isfinite(values)):
            raise ValueError(f'q must be 6 finite joint values, got {q!r}')
    with tempfile.TemporaryDirectory(prefix='eyerobot-urdf-') as directory:
        urdf = Path(directory) / 'eyerobot.urdf'
        urdf.write_text(robot_urdf(model, mesh_dir=directory, physics=physics),
                        encoding='utf-8')
        body = pybullet.loadURDF(str(urdf), useFixedBase=True, physicsClientId=client,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    joints = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode(): i
              for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    indices = [joints[name] for name in JOINT_NAMES]
    if values is not None:
        for index, value in zip(indices, values.tolist(), strict=True):
            pybullet.resetJointState(body, index, value, physicsClientId=client)
    return body, indices


__all__ = ['EYE_RGBA', 'PATH_RGBA', 'RETINA_RGBA', 'TROCAR_RGBA', 'add_contact_bodies',
           'add_path_markers', 'add_scene_bodies', 'frame_with_z', 'load_robot', 'needle_probe',
           'retina_mesh', 'sphere_mesh', 'tube_mesh', 'zone_mesh']
