"""Pictures of a PyBullet world as PNG files, headless (TinyRenderer, DIRECT mode).

`render_png(client, path, ...)` renders one camera view and writes an RGB PNG
(zlib and struct only, no imaging library); `default_views(scene)` gives camera
settings that show the robot and the eye, or the needle entering the eye;
the world's bodies (the robot, the eye, path markers) come from eyerobot_sim.world.
Positions in `base` [m], angles in degrees as PyBullet's camera functions take them.

TinyRenderer draws every shape opaque. Semi-transparent shapes (alpha < 1, like the
eye) are composited: the picture is rendered once with them and once without, and
where one of them is in front the two are blended with its alpha.
"""

import math
import struct
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np

from eyerobot_kinematics import Scene, default_scene

from .bullet import pybullet


class CameraView(NamedTuple):
    """A camera looking at `target` from `distance_m` away, placed as PyBullet's
    computeViewMatrixFromYawPitchRoll places it (z up; yaw 0 looks along +y, yaw
    90 along -x; negative pitch looks down). `render_png(c, path, **view._asdict())`."""

    target: tuple[float, float, float]  # [m] in base
    distance_m: float
    yaw_deg: float
    pitch_deg: float
    fov_deg: float                       # vertical field of view


# Near and far clipping planes [m]: the scene is millimetre-sized.
NEAR_PLANE_M = 1e-3
FAR_PLANE_M = 2.0
# Light: from above, towards -x (the needle's way), and a strong ambient term so
# that faces turned away from the light stay readable.
LIGHT_DIRECTION = (-0.3, -0.5, 1.0)
LIGHT_AMBIENT = 0.55
LIGHT_DIFFUSE = 0.45
LIGHT_SPECULAR = 0.05
BACKGROUND_RGB = (236, 239, 243)


def trocar_yaw_deg(scene: Scene) -> float:
    """The camera yaw [deg] that looks along the trocar axis (projected on base xy)."""
    axis = scene.trocar_axis
    return math.degrees(math.atan2(-axis[0], axis[1]))


def default_views(scene: Scene | None = None) -> dict[str, CameraView]:
    """Camera settings for `scene` (default: the packaged scene), by name.

    'overview': the whole robot and the eye, from the front right, above.
    'eye': a close-up of the eye and the trocar from the side (+y), across the
    trocar axis: the needle in profile entering the trocar, its tip seen through
    the semi-transparent eye against the retina.
    'axis': into the eye along the trocar axis, from above and beside the needle.
    """
    s = scene or default_scene()
    along = trocar_yaw_deg(s)
    entry = s.trocar_inner + 0.35 * (s.eye_centre - s.trocar_inner)  # a little into the eye
    robot_and_eye = (s.eye_centre + (0.0, 0.045, 0.03)) / 2

    def point(p) -> tuple[float, float, float]:
        return tuple(float(v) for v in p)

    return {
        'overview': CameraView(point(robot_and_eye), 0.16, along + 120.0, -28.0, 40.0),
        'eye': CameraView(point(entry), 0.05, along + 110.0, -22.0, 40.0),
        'axis': CameraView(point(s.eye_centre), 0.065, along + 30.0, -35.0, 35.0),
    }


def write_png(path, rgb: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG (no filtering, zlib level 6)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f'rgb must have shape (H, W, 3) with H, W > 0, got {rgb.shape}')
    height, width = rgb.shape[:2]
    rows = np.zeros((height, 1 + 3 * width), dtype=np.uint8)  # filter type 0 per row
    rows[:, 1:] = rgb.reshape(height, -1)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack('>I', len(data)) + kind + data
                + struct.pack('>I', zlib.crc32(kind + data) & 0xFFFFFFFF))

    header = struct.pack('>IIBBBBB', width, height, 8, 2, 0, 0, 0)  # 8-bit RGB, no interlace
    png = (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', header)
           + chunk(b'IDAT', zlib.compress(rows.tobytes(), 6)) + chunk(b'IEND', b''))
    path = Path(path)
    path.write_bytes(png)
    return path


def _transparent_shapes(client: int) -> list[tuple[int, int, tuple[float, ...]]]:
    """(body, link, rgba) of every visual shape with 0 < alpha < 1."""
    shapes = []
    for i in range(pybullet.getNumBodies(physicsClientId=client)):
        body = pybullet.getBodyUniqueId(i, physicsClientId=client)
        for shape in pybullet.getVisualShapeData(body, physicsClientId=client):
            if 0.0 < shape[7][3] < 1.0:
                shapes.append((body, shape[1], tuple(shape[7])))
    return shapes


def _camera_image(client: int, width: int, height: int, view, projection):
    _, _, pixels, _, segmentation = pybullet.getCameraImage(
        width, height, viewMatrix=view, projectionMatrix=projection,
        renderer=pybullet.ER_TINY_RENDERER, lightDirection=list(LIGHT_DIRECTION),
        lightAmbientCoeff=LIGHT_AMBIENT, lightDiffuseCoeff=LIGHT_DIFFUSE,
        lightSpecularCoeff=LIGHT_SPECULAR, shadow=0, physicsClientId=client)
    rgb = np.asarray(pixels, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    bodies = np.asarray(segmentation, dtype=np.int64).reshape(height, width)
    rgb[bodies < 0] = BACKGROUND_RGB
    return rgb, bodies


def _view_settings(target, distance_m, yaw_deg, pitch_deg, fov_deg) -> CameraView:
    default = default_views()['eye']
    return CameraView(
        tuple(float(v) for v in (default.target if target is None else target)),
        float(default.distance_m if distance_m is None else distance_m),
        float(default.yaw_deg if yaw_deg is None else yaw_deg),
        float(default.pitch_deg if pitch_deg is None else pitch_deg),
        float(default.fov_deg if fov_deg is None else fov_deg))


def camera_matrices(camera: CameraView, width: int, height: int) -> tuple[list, list]:
    """PyBullet's (view, projection) matrices of `camera` for a width x height picture."""
    if not (camera.distance_m > 0 and 0 < camera.fov_deg < 180):
        raise ValueError(f'distance_m must be > 0 and fov_deg in (0, 180), got {camera}')
    view = pybullet.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=[float(v) for v in camera.target],
        distance=float(camera.distance_m), yaw=float(camera.yaw_deg),
        pitch=float(camera.pitch_deg), roll=0.0, upAxisIndex=2)
    projection = pybullet.computeProjectionMatrixFOV(
        fov=float(camera.fov_deg), aspect=width / height, nearVal=NEAR_PLANE_M,
        farVal=FAR_PLANE_M)
    return view, projection


def project(camera: CameraView, width: int, height: int, points) -> np.ndarray:
    """Pixel coordinates (N, 2) (x right, y down, from the picture's top left corner) of
    base points (N, 3) [m] in a width x height picture of `camera`: PyBullet's view and
    projection matrices (column-major) applied as OpenGL does."""
    view, projection = camera_matrices(camera, width, height)
    V = np.asarray(view, dtype=np.float64).reshape(4, 4).T
    P = np.asarray(projection, dtype=np.float64).reshape(4, 4).T
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    clip = (P @ V @ np.concatenate([p, np.ones((len(p), 1))], axis=1).T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) * 0.5 * width, (1 - ndc[:, 1]) * 0.5 * height], axis=1)


def pixels_per_metre(camera: CameraView, height: int) -> float:
    """How many pixels a metre across the line of sight at the camera's target spans."""
    return height / (2.0 * camera.distance_m * math.tan(math.radians(camera.fov_deg) / 2))


def render_rgb(client: int, width: int = 800, height: int = 600, target=None,
               distance_m: float | None = None, yaw_deg: float | None = None,
               pitch_deg: float | None = None, fov_deg: float | None = None) -> np.ndarray:
    """The picture (H, W, 3) uint8 of the world of `client`; the arguments as render_png."""
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise ValueError(f'width and height must be > 0, got {width} x {height}')
    camera = _view_settings(target, distance_m, yaw_deg, pitch_deg, fov_deg)
    view, projection = camera_matrices(camera, width, height)
    rgb, bodies = _camera_image(client, width, height, view, projection)
    transparent = _transparent_shapes(client)
    if not transparent:
        return rgb
    alpha = np.ones((height, width))
    for body, _, rgba in transparent:
        alpha[bodies == body] = rgba[3]
    if np.all(alpha == 1.0):  # none of them in sight
        return rgb
    try:  # the same picture without them: alpha 0 hides a shape from TinyRenderer
        for body, link, rgba in transparent:
            pybullet.changeVisualShape(body, link, rgbaColor=[*rgba[:3], 0.0],
                                       physicsClientId=client)
        behind, _ = _camera_image(client, width, height, view, projection)
    finally:
        for body, link, rgba in transparent:
            pybullet.changeVisualShape(body, link, rgbaColor=list(rgba), physicsClientId=client)
    blended = alpha[..., None] * rgb + (1.0 - alpha[..., None]) * behind
    return np.clip(np.rint(blended), 0, 255).astype(np.uint8)


def render_png(client: int, path, width: int = 800, height: int = 600, target=None,
               distance_m: float | None = None, yaw_deg: float | None = None,
               pitch_deg: float | None = None, fov_deg: float | None = None) -> Path:
    """Render the world of PyBullet client `client` to the PNG file `path`; returns it.

    The camera looks at `target` (base [m]) from `distance_m` [m] away, turned
    `yaw_deg` about base z and `pitch_deg` about its horizontal axis (negative:
    from above), with a vertical field of view of `fov_deg` (see CameraView). Every
    setting left None is that of default_views()['eye'] (the packaged scene's
    close-up of the eye and the trocar). TinyRenderer works headless (DIRECT mode);
    the near plane is NEAR_PLANE_M, 1 mm, for the millimetre-sized scene.
    """
    return write_png(path, render_rgb(client, width, height, target, distance_m, yaw_deg,
                                      pitch_deg, fov_deg))


__all__ = ['CameraView', 'camera_matrices', 'default_views', 'pixels_per_metre', 'project',
           'render_png',
           'render_rgb', 'trocar_yaw_deg', 'write_png']
