"""The seed's shapes: closed loops with the analytic perimeter and area, the seed's
reference files point for point, shape files, and densifying."""

import math
from pathlib import Path

import numpy as np
import pytest

from eyerobot_planner.shapes import (
    BUILT_IN,
    ShapeError,
    area,
    built_in,
    circle,
    collapse,
    heart,
    load_shape,
    midpoints,
    perimeter,
    read_shape_file,
    resample,
    square,
    write_seed_file,
)

REFERENCE = Path(__file__).resolve().parents[2].parent / 'shared' / 'seed' / 'reference_shapes'


def _heart_perimeter() -> float:
    # x = sin t, t in [0, pi/2]: upper y = sin t + cos t, lower y = sin t - cos t, so
    # ds = sqrt(cos^2 t + (cos t -+ sin t)^2) dt; the heart is twice the right half.
    t, w = np.polynomial.legendre.leggauss(200)
    t = (t + 1) * math.pi / 4
    w = w * math.pi / 4
    c, s = np.cos(t), np.sin(t)
    return 2 * float(w @ (np.sqrt(c * c + (c - s) ** 2) + np.sqrt(c * c + (c + s) ** 2)))


# name: (perimeter, area) in shape units, worked out by hand (heart: the integral above;
# its area is that of the unit circle, since upper - lower = 2 sqrt(1 - x^2)).
ANALYTIC = {'square': (8.0, 4.0), 'circle': (2 * math.pi, math.pi),
            'heart': (_heart_perimeter(), math.pi)}


@pytest.mark.parametrize('name', ['square', 'circle', 'heart'])
def test_built_in_shapes_are_closed_loops_from_the_top(name):
    shape = built_in(name)
    assert shape.closed
    np.testing.assert_allclose(shape.points[0], [0, 1, 0], atol=1e-15)
    assert np.all(shape.points[:, 2] == 0)


@pytest.mark.parametrize('name', ['square', 'circle', 'heart'])
def test_perimeter_and_area_agree_with_the_analytic_values(name):
    fine = {'square': square(0.001), 'circle': circle(1e-5), 'heart': heart(1e-5)}[name]
    expected_perimeter, expected_area = ANALYTIC[name]
    assert perimeter(fine) == pytest.approx(expected_perimeter, rel=1e-5)
    assert area(fine) == pytest.approx(expected_area, rel=1e-5)


def test_heart_perimeter_integral_by_hand_bounds():
    # Each half is longer than the straight lines (0,1)-(1,1)-(0,-1): 1 + sqrt(5).
    assert _heart_perimeter() > 2 * (1 + math.sqrt(5))
    # The seed-sampled polygon is inscribed: a little shorter than the curve.
    seed_polygon = perimeter(built_in('heart').points)
    assert seed_polygon < _heart_perimeter() < seed_polygon * 1.001


@pytest.mark.skipif(not REFERENCE.is_dir(), reason='the seed reference shapes are not here')
@pytest.mark.parametrize('name', ['square', 'circle', 'heart'])
def test_generated_shapes_match_the_seed_reference_files(name):
    reference = read_shape_file(REFERENCE / f'{name}.txt')
    ours = built_in(name).points
    assert reference.points.shape == ours.shape
    np.testing.assert_allclose(ours, reference.points, rtol=0, atol=1e-9)


@pytest.mark.parametrize('step', [0.3, 0.05, 0.013])
def test_resampling_spacing_is_at_most_the_step_and_keeps_the_vertices(step):
    points = built_in('heart').points
    dense = resample(points, step)
    spacing = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    assert spacing.max() <= step + 1e-15
    assert perimeter(dense) == pytest.approx(perimeter(points), rel=1e-12)
    # every original vertex is still a sample
    assert all(np.min(np.abs(dense - p).max(axis=1)) < 1e-15 for p in points)


def test_midpoints_by_hand():
    np.testing.assert_allclose(midpoints(np.array([[0, 0, 0], [2, 0, 0], [2, 4, 0.0]])),
                               [[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 2, 0], [2, 4, 0]])


def test_collapse_drops_repeats_only():
    points = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 1e-12], [0, 0, 0.0]])
    np.testing.assert_array_equal(collapse(points), [[0, 0, 0], [1, 0, 0], [0, 0, 0]])


def test_shape_files_round_trip_in_the_seed_format(tmp_path):
    path = write_seed_file(built_in('circle').points, tmp_path / 'circle.txt')
    lines = path.read_text().splitlines()
    assert len(lines) == 2 * len(built_in('circle').points)
    assert lines[0].split()[0] == '0' and lines[1].split()[1:] == lines[0].split()[1:]
    np.testing.assert_allclose(read_shape_file(path).points, built_in('circle').points,
                               atol=1e-11)


@pytest.mark.parametrize('text', ['0 0 1\n1 0 0\n0 -1 0\n', '0,0,1\n1,0,0\n0,-1,0\n',
                                  'x,y,z\n0,0,1\n1,0,0\n0,-1,0\n', '# comment\n0 0\n1 0\n0 -1\n'])
def test_plain_and_csv_shape_files(tmp_path, text):
    path = tmp_path / 'custom.csv'
    path.write_text(text)
    shape = read_shape_file(path)
    assert shape.name == 'custom'
    assert shape.points.shape == (3, 3)


@pytest.mark.parametrize('text, message', [
    ('', 'no points'), ('0 0 abc\n', 'not numbers'), ('0 0 0\n1 1\n', 'same number'),
    ('0 0 nan\n1 1 1\n', 'NaN'), ('5 0 0 0\n6 1 1 0\n', 'index must count'),
    ('1 2 3 4 5\n', 'same number'), ('\x00\xff\xfe', 'cannot read|not numbers'),
])
def test_corrupt_shape_files_are_refused_with_the_reason(tmp_path, text, message):
    path = tmp_path / 'bad.txt'
    path.write_bytes(text.encode('latin-1'))
    with pytest.raises(ShapeError, match=message):
        read_shape_file(path)


def test_unknown_shape_and_missing_file():
    with pytest.raises(ShapeError, match="unknown shape 'star'"):
        load_shape('star')
    with pytest.raises(ShapeError, match='cannot read'):
        load_shape('/nonexistent/shape.txt')
    assert set(BUILT_IN) == {'square', 'circle', 'heart', 'point'}
    assert load_shape('point').points.shape == (1, 3)
