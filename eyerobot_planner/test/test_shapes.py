"""The seed's shapes: closed loops with the analytic perimeter and area, the seed's
reference files point for point, shape files, and densifying."""

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from eyerobot_planner import shapes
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


# The three points (0, 1, 0), (1, 0, 0), (0, -1, 0) as the files a user may bring.
TRIANGLE = [[0, 1, 0], [1, 0, 0], [0, -1, 0]]
BOM = '\ufeff'


@pytest.mark.parametrize('text', [
    '0 1 0\n1 0 0\n0 -1 0\n',                          # plain x y z
    '0,1,0\n1,0,0\n0,-1,0\n',                          # CSV
    '0, 1, 0\n1, 0, 0\n0, -1, 0\n',                    # CSV with spaces
    '0\t1\t0\n1\t0\t0\n0\t-1\t0\n',                    # tabs
    '# comment\n0 1\n1 0\n0 -1\n',                     # x y, a comment
    '0 0 1 0\n1 0 1 0\n2 1 0 0\n3 1 0 0\n4 0 -1 0\n5 0 -1 0\n',  # the seed's, doubled
    '0 1 0\r\r\n1 0 0\r\r\n0 -1 0\r\r\n',                # the seed's line ends
    '0 1 0\r1 0 0\r0 -1 0\r',                          # old Mac line ends
    # one header line of labels, skipped
    'x,y,z\n0,1,0\n1,0,0\n0,-1,0\n',
    'x y z\n0 1 0\n1 0 0\n0 -1 0\n',
    'x\ty\tz\n0\t1\t0\n1\t0\t0\n0\t-1\t0\n',
    'X [mm], Y [mm], Z [mm]\n0,1,0\n1,0,0\n0,-1,0\n',
    '# made by hand\n\nindex x y z\n0 0 1 0\n1 1 0 0\n2 0 -1 0\n',
    # a UTF-8 byte-order mark (Windows editors write one), stripped
    BOM + '0 1 0\n1 0 0\n0 -1 0\n',
    BOM + 'x,y,z\n0,1,0\n1,0,0\n0,-1,0\n',
    BOM + 'index x y z\n0 0 1 0\n1 1 0 0\n2 0 -1 0\n',
])
def test_plain_csv_headed_and_bom_shape_files(tmp_path, text):
    path = tmp_path / 'custom.csv'
    path.write_bytes(text.encode('utf-8'))
    shape = read_shape_file(path)
    assert shape.name == 'custom'
    np.testing.assert_array_equal(shape.points, TRIANGLE)
    assert load_shape(str(path)).points.tolist() == TRIANGLE


@pytest.mark.skipif(not REFERENCE.is_dir(), reason='the seed reference shapes are not here')
@pytest.mark.parametrize('name', ['square', 'circle', 'heart'])
def test_the_seed_files_load_with_a_bom_and_a_header_too(tmp_path, name):
    seed = (REFERENCE / f'{name}.txt').read_bytes()
    path = tmp_path / f'{name}.txt'
    path.write_bytes(BOM.encode() + b'index x y z\r\r\n' + seed)
    np.testing.assert_array_equal(read_shape_file(path).points,
                                  read_shape_file(REFERENCE / f'{name}.txt').points)


# (file contents, the line the error names or None for the file as a whole, the reason)
BAD_FILES = [
    (b'', None, 'no points'),
    (b'# only a comment\n\n', None, 'no points'),
    (b'x y z\n', None, 'no points'),                           # a header and nothing else
    (b'0 0 abc\n1 0 0\n', 1, 'not numbers'),                  # partly numbers: no header
    (b'0,abc,1\n1,0,0\n0,-1,0\n', 1, 'not numbers'),         # the same in CSV
    (b'0 0 1\nx y z\n1 0 0\n', 2, 'not numbers'),             # a header only comes first
    (b'x y z\nx y z\n0 0 1\n', 2, 'not numbers'),             # one header line, not two
    (b'0 0 1\n1 0 0\n\n# gap\n0 1 zero\n', 5, 'not numbers'),  # counted as grep -n does
    (b'0 1 0\r\r\n1 0 0\r\r\n0 one 0\r\r\n', 3, 'not numbers'),  # the seed's line ends
    (b'0 1 0\n1 0 0\n' + BOM.encode() + b'0 -1 0\n', 3, 'not numbers'),  # a BOM only first
    (b'0,0,1,\n1,0,0,\n', 1, 'not numbers'),                 # a trailing comma
    (b'0 0 nan\n1 1 1\n', 1, 'NaN or inf'),
    (b'0 0 1\n1 inf 1\n', 2, 'NaN or inf'),
    (b'0 0 0\n1 1\n', 2, '2 values'),
    (b'1 2 3 4 5\n6 7 8 9 10\n', 1, '5 values'),
    (b'7\n', 1, '1 value'),
    (b'5 0 0 0\n6 1 1 0\n', 1, 'index must count'),
    (b'0 0 0 0\n1 0 0 0\n3 1 1 0\n', 3, 'index must count'),
    (b'\x00\xff\xfe', 1, 'not UTF-8'),                         # binary junk
    (b'\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR', 1, 'not UTF-8'),   # a picture
    (b'0 0 1\n1 0 0\n\xff\xfe\n', 3, 'not UTF-8'),
    (b'\x00\x01\x02\n0 0 1\n', 1, 'not numbers'),              # control bytes: no header
    ('\ufeff\ufeff0 0 1\n'.encode(), 1, 'not numbers'),          # a BOM is stripped once
    ('0 0 1\n{}\n'.format('z' * 100_000).encode(), 2, 'not numbers'),  # shown cut short
]


@pytest.mark.parametrize('data, line, message', BAD_FILES)
def test_bad_shape_files_are_refused_in_one_line_naming_the_file_and_line(
        tmp_path, data, line, message):
    path = tmp_path / 'bad.txt'
    path.write_bytes(data)
    with pytest.raises(ShapeError, match=message) as refused:
        read_shape_file(path)
    text = str(refused.value)
    where = f'{path}:{line}: ' if line is not None else f'{path}: '
    assert text.startswith(where), text
    assert '\n' not in text and '\r' not in text and len(text) < 200 + len(str(path)), text


def test_files_that_cannot_be_read_are_refused_in_one_line(tmp_path):
    cases = {tmp_path / 'missing.txt': 'cannot read the shape file: No such file or directory',
             tmp_path: 'cannot read the shape file: it is a directory'}
    fifo = tmp_path / 'fifo'
    os.mkfifo(fifo)  # reading it would wait for a writer for ever
    cases[fifo] = 'cannot read the shape file: not a regular file'
    for path, message in cases.items():
        for reader in (read_shape_file, load_shape):
            with pytest.raises(ShapeError) as refused:
                reader(str(path))
            assert str(refused.value) == f'{path}: {message}'


@pytest.mark.skipif(os.geteuid() == 0, reason='root reads files without read permission')
def test_a_file_without_read_permission_is_refused_in_one_line(tmp_path):
    path = tmp_path / 'secret.txt'
    path.write_text('0 0 1\n')
    path.chmod(0)
    with pytest.raises(ShapeError) as refused:
        read_shape_file(path)
    assert str(refused.value) == f'{path}: cannot read the shape file: Permission denied'


def test_a_file_too_large_to_be_a_shape_is_refused_before_it_is_read(tmp_path, monkeypatch):
    monkeypatch.setattr(shapes, 'MAX_FILE_BYTES', 10)
    path = tmp_path / 'big.txt'
    path.write_text('0 0 1\n1 0 0\n')  # 12 bytes
    with pytest.raises(ShapeError, match=rf'^{re.escape(str(path))}: 12 bytes, more than '
                       r'the 10 a shape file may have$'):
        read_shape_file(path)


def test_unknown_shape_and_missing_file():
    with pytest.raises(ShapeError, match="unknown shape 'star'"):
        load_shape('star')
    with pytest.raises(ShapeError, match='cannot read'):
        load_shape('/nonexistent/shape.txt')
    # A name too long to be a file's (the planner died of the OSError): one short line.
    with pytest.raises(ShapeError, match=r"^unknown shape 'xxx.*\.\.\. \(300 characters\), "
                       r'and no file of that name \(File name too long\)$') as refused:
        load_shape('x' * 300)
    assert len(str(refused.value)) < 200
    with pytest.raises(ShapeError, match=r'^x{200}\.\.\. \(5004 characters\): cannot read the '
                       r'shape file: File name too long$'):
        load_shape('x' * 5000 + '.txt')
    assert set(BUILT_IN) == {'square', 'circle', 'heart', 'point'}
    assert load_shape('point').points.shape == (1, 3)
