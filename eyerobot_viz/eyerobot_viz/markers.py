"""The scene as visualization_msgs markers, in base [m]: the eye, the retina, the
trocar, the RCM point, the planned path and the traced path. Colours and meshes are
the simulator's (eyerobot_sim.world), so the 3D view shows what PyBullet has."""

import numpy as np
from geometry_msgs.msg import Point, Pose
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from eyerobot_common.graph import BASE_FRAME
from eyerobot_kinematics import Scene
from eyerobot_kinematics.transforms import quaternion_from_rotation
from eyerobot_sim.world import (
    EYE_RGBA,
    PATH_RGBA,
    RETINA_RGBA,
    TROCAR_RGBA,
    frame_with_z,
    retina_mesh,
)

RCM_RGBA = (0.95, 0.10, 0.10, 1.0)
TRACED_RGBA = (0.15, 0.35, 0.95, 1.0)
RCM_DIAMETER_M = 3e-4
PATH_WIDTH_M = 2e-5
# Marker namespaces (with id 0 each): a viewer lists them and can switch each off.
EYE, RETINA, TROCAR, RCM, PLANNED, TRACED = ('eye', 'retina', 'trocar', 'rcm_point',
                                             'planned_path', 'traced_path')


def _color(rgba) -> ColorRGBA:
    r, g, b, a = (float(v) for v in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _pose(position=(0.0, 0.0, 0.0), rotation=None) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    x, y, z, w = quaternion_from_rotation(np.eye(3) if rotation is None else rotation)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
        float(x), float(y), float(z), float(w)
    return pose


def _points(points) -> list[Point]:
    return [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in np.asarray(points, float)]


def _marker(namespace: str, kind: int, rgba, stamp=None) -> Marker:
    marker = Marker(ns=namespace, id=0, type=kind, action=Marker.ADD, color=_color(rgba))
    marker.header.frame_id = BASE_FRAME
    if stamp is not None:
        marker.header.stamp = stamp
    marker.pose = _pose()
    marker.scale.x = marker.scale.y = marker.scale.z = 1.0
    return marker


def scene_markers(scene: Scene, planned=None) -> MarkerArray:
    """The eye, retina, trocar and RCM point; the planned path if given ((N, 3) [m])."""
    eye = _marker(EYE, Marker.SPHERE, EYE_RGBA)
    eye.pose = _pose(scene.eye_centre)
    eye.scale.x = eye.scale.y = eye.scale.z = 2 * scene.eye_radius
    retina = _marker(RETINA, Marker.TRIANGLE_LIST, RETINA_RGBA)
    vertices, triangles, _ = retina_mesh(scene)
    retina.pose = _pose(scene.eye_centre)
    retina.points = _points(vertices[triangles].reshape(-1, 3))
    trocar = _marker(TROCAR, Marker.CYLINDER, TROCAR_RGBA)  # a cylinder along its z
    trocar.pose = _pose((scene.trocar_outer + scene.trocar_inner) / 2,
                        frame_with_z(scene.trocar_axis))
    trocar.scale.x = trocar.scale.y = 2 * scene.trocar_outer_radius
    trocar.scale.z = scene.trocar_length
    rcm = _marker(RCM, Marker.SPHERE, RCM_RGBA)
    rcm.pose = _pose(scene.rcm_point)
    rcm.scale.x = rcm.scale.y = rcm.scale.z = RCM_DIAMETER_M
    markers = [eye, retina, trocar, rcm]
    if planned is not None and len(planned) >= 2:
        markers.append(path_marker(PLANNED, planned, PATH_RGBA))
    return MarkerArray(markers=markers)


def path_marker(namespace: str, points, rgba, stamp=None) -> Marker:
    """A line through `points` (N >= 2, 3) [m], PATH_WIDTH_M wide."""
    line = _marker(namespace, Marker.LINE_STRIP, rgba, stamp)
    line.scale.x, line.scale.y, line.scale.z = PATH_WIDTH_M, 0.0, 0.0
    line.points = _points(points)
    return line


def traced_markers(points, stamp=None) -> MarkerArray:
    """The traced path so far (nothing to draw below two points)."""
    if len(points) < 2:
        return MarkerArray()
    return MarkerArray(markers=[path_marker(TRACED, points, TRACED_RGBA, stamp)])
