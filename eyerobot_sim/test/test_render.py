"""Headless pictures: valid PNG files of the requested size, showing the scene, from
cameras that look at the robot, the eye and the trocar; and eyerobot-render."""

import struct
import zlib

import numpy as np
import pytest

from eyerobot_kinematics import default_scene, rcm_inverse
from eyerobot_sim import render_cli
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.render import (
    NEAR_PLANE_M,
    CameraView,
    camera_matrices,
    default_views,
    pixels_per_metre,
    project,
    render_png,
    render_rgb,
    write_png,
)
from eyerobot_sim.scene_picture import nice_length, scene_picture
from eyerobot_sim.world import EYE_RGBA, add_path_markers, add_scene_bodies, load_robot

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def read_png(path) -> tuple[dict, np.ndarray]:
    """IHDR fields and the pixels (H, W, 3) of an 8-bit RGB PNG with filter type 0
    (what write_png writes), checking every chunk's CRC."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    chunks, offset = [], 8
    while offset < len(data):
        (length,) = struct.unpack('>I', data[offset:offset + 4])
        kind, body = data[offset + 4:offset + 8], data[offset + 8:offset + 8 + length]
        (crc,) = struct.unpack('>I', data[offset + 8 + length:offset + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        chunks.append((kind, body))
        offset += 12 + length
    assert chunks[0][0] == b'IHDR' and chunks[-1][0] == b'IEND'
    width, height, depth, colour, compression, filtering, interlace = struct.unpack(
        '>IIBBBBB', chunks[0][1])
    header = dict(width=width, height=height, depth=depth, colour=colour, interlace=interlace)
    raw = zlib.decompress(b''.join(body for kind, body in chunks if kind == b'IDAT'))
    rows = np.frombuffer(raw, dtype=np.uint8).reshape(height, 1 + 3 * width)
    assert np.all(rows[:, 0] == 0)
    return header, rows[:, 1:].reshape(height, width, 3)


@pytest.fixture(scope='module')
def world():
    client = pybullet.connect(pybullet.DIRECT)
    scene = default_scene()
    q = rcm_inverse(scene.rcm_point + 0.003 * scene.trocar_axis, scene.rcm_point)
    robot, _ = load_robot(client, q=q)  # the needle 3 mm into the eye, through the trocar
    bodies = add_scene_bodies(client, scene)
    yield client, scene, robot, bodies
    pybullet.disconnect(client)


def test_write_png_round_trips(tmp_path):
    rgb = np.random.default_rng(1).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    header, pixels = read_png(write_png(tmp_path / 'noise.png', rgb))
    assert header == dict(width=7, height=5, depth=8, colour=2, interlace=0)
    np.testing.assert_array_equal(pixels, rgb)
    with pytest.raises(ValueError):
        write_png(tmp_path / 'bad.png', np.zeros((4, 4)))


def test_render_png_writes_a_picture_of_the_requested_size(world, tmp_path):
    client = world[0]
    path = render_png(client, tmp_path / 'eye.png', width=160, height=120)
    assert path == tmp_path / 'eye.png'
    header, pixels = read_png(path)
    assert (header['width'], header['height'], header['depth'], header['colour']) == \
        (160, 120, 8, 2)
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 10  # not uniform


def test_render_keeps_the_eye_semi_transparent(world):
    client, _, _, bodies = world
    render_rgb(client, 80, 60)
    [shape] = pybullet.getVisualShapeData(bodies['eye'], physicsClientId=client)
    np.testing.assert_allclose(shape[7], EYE_RGBA, atol=1e-6)  # colour restored


def _visible(client, camera: CameraView, width=200, height=150):
    """{body id: {link index, ...}} of what the camera sees."""
    view, projection = camera_matrices(camera, width, height)
    segmentation = np.asarray(pybullet.getCameraImage(
        width, height, view, projection, renderer=pybullet.ER_TINY_RENDERER,
        flags=pybullet.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=client)[4]).reshape(-1)
    seen = {}
    for value in np.unique(segmentation[segmentation >= 0]):
        seen.setdefault(int(value) & ((1 << 24) - 1), set()).add((int(value) >> 24) - 1)
    return seen


def test_default_views_show_the_robot_the_eye_and_the_trocar(world):
    client, scene, robot, bodies = world
    views = default_views(scene)
    assert set(views) >= {'overview', 'eye'}
    seen = _visible(client, views['overview'])
    assert {robot, bodies['eye']} <= set(seen)
    assert {-1, 0, 1, 2, 3, 4} <= seen[robot]  # base, both PCJMs, the carriage
    # The close-up: the eye, the trocar and the needle (link 5) entering it.
    seen = _visible(client, views['eye'])
    assert {robot, bodies['eye'], bodies['trocar']} <= set(seen)
    assert 5 in seen[robot]


def test_cameras_sit_outside_the_eye(world):
    scene = world[1]
    for camera in default_views(scene).values():
        view, _ = camera_matrices(camera, 4, 3)
        position = np.linalg.inv(np.asarray(view).reshape(4, 4).T)[:3, 3]
        assert np.linalg.norm(position - scene.eye_centre) > scene.eye_radius + NEAR_PLANE_M


def test_path_markers_show_in_a_picture(tmp_path):
    client = pybullet.connect(pybullet.DIRECT)
    try:
        scene = default_scene()
        add_scene_bodies(client, scene)
        camera = default_views(scene)['axis']
        before = render_rgb(client, 160, 120, **camera._asdict())
        t = np.linspace(0, 2 * np.pi, 60)
        add_path_markers(client, scene.plane_to_base(
            1.5e-3 * np.stack([np.cos(t), np.sin(t)], axis=-1)), (0, 1, 0, 1), 1e-4)
        after = render_rgb(client, 160, 120, **camera._asdict())
        assert np.any(np.abs(after.astype(int) - before).sum(axis=-1) > 60)
    finally:
        pybullet.disconnect(client)


def test_render_rejects_bad_sizes(world, tmp_path):
    with pytest.raises(ValueError):
        render_png(world[0], tmp_path / 'x.png', width=0, height=10)
    with pytest.raises(ValueError):
        render_png(world[0], tmp_path / 'x.png', 10, 10, distance_m=0.0)


def test_eyerobot_render_writes_a_png(tmp_path, capsys):
    path = tmp_path / 'cli.png'
    code = render_cli.main(['-o', str(path), '--view', 'eye', '--width', '64', '--height',
                            '48', '--joints', '0', '0.05', '0', '-0.05', '0.01', '0'])
    assert code == 0
    header, _ = read_png(path)
    assert (header['width'], header['height']) == (64, 48)
    assert str(path) in capsys.readouterr().out


def test_eyerobot_render_refuses_a_bad_scene_file(tmp_path, capsys):
    bad = tmp_path / 'scene.yaml'
    bad.write_text('eye: 3\n')
    with pytest.raises(SystemExit) as exit_:
        render_cli.main(['-o', str(tmp_path / 'x.png'), '--scene', str(bad)])
    assert exit_.value.code == 2
    assert 'scene.yaml' in capsys.readouterr().err
    assert not (tmp_path / 'x.png').exists()


def test_a_point_above_the_target_projects_above_the_centre_by_its_size_in_pixels():
    camera = CameraView((0.01, 0.02, 0.03), 0.05, 30.0, -35.0, 40.0)
    width, height = 400, 300
    ppm = pixels_per_metre(camera, height)
    assert ppm == pytest.approx(300 / (2 * 0.05 * np.tan(np.radians(20.0))))
    view, _ = camera_matrices(camera, width, height)
    up = np.asarray(view).reshape(4, 4).T[1, :3]  # the camera's up, in base
    right = np.asarray(view).reshape(4, 4).T[0, :3]
    target = np.array(camera.target)
    pixels = project(camera, width, height, [target, target + 1e-3 * up,
                                             target + 2e-3 * right])
    np.testing.assert_allclose(pixels[0], [200.0, 150.0], atol=1e-3)  # float32 matrices
    np.testing.assert_allclose(pixels[1], [200.0, 150.0 - 1e-3 * ppm], atol=1e-3)
    np.testing.assert_allclose(pixels[2], [200.0 + 2e-3 * ppm, 150.0], atol=1e-3)


@pytest.mark.parametrize('largest, length', [(0.0123, 0.01), (0.0049, 0.002), (0.00099, 5e-4),
                                             (0.002, 0.002), (7.0, 5.0)])
def test_the_scale_bar_is_the_longest_1_2_or_5_that_fits(largest, length):
    assert nice_length(largest) == pytest.approx(length)


def test_the_scene_picture_is_written_in_the_format_of_its_extension(tmp_path):
    scene = default_scene()
    t = np.linspace(0, 2 * np.pi, 50)
    planned = scene.plane_to_base(1e-3 * np.stack([np.cos(t), np.sin(t)], axis=-1))
    out = scene_picture(tmp_path / 'scene.svg', scene, planned=planned, traced=planned,
                        title='a circle')
    text = out.read_text()
    assert text.startswith('<?xml') and 'close-up of the path' in text
    with pytest.raises(ValueError, match='cannot write a picture as .xyz'):
        scene_picture(tmp_path / 'scene.xyz', scene)
