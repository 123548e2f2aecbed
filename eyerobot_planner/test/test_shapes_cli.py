"""eyerobot-shapes: list, write and draw, and the exit code 2 of every user error."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image

from eyerobot_planner.shapes import BUILT_IN, built_in, read_shape_file
from eyerobot_planner.shapes_cli import main

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_names_the_four_shapes(capsys):
    code, out, err = run(capsys, 'list')
    assert code == 0 and err == ''
    rows = {line.split()[0]: line.split() for line in out.splitlines()[1:-1]}
    assert set(rows) == set(BUILT_IN) == {'square', 'circle', 'heart', 'point'}
    for name in BUILT_IN:
        assert int(rows[name][1]) == len(built_in(name).points)
    assert rows['square'][3:] == ['8.0000', '4.0000', 'yes']
    assert rows['point'][-1] == 'no'


def test_write_heart_reads_back_as_the_built_in_heart(capsys, tmp_path):
    file = tmp_path / 'heart.txt'
    code, out, err = run(capsys, 'write', 'heart', str(file))
    assert code == 0 and err == ''
    expected = built_in('heart').points
    assert f'{len(expected)} points' in out and str(file) in out
    np.testing.assert_allclose(read_shape_file(file).points, expected, rtol=0, atol=1e-9)
    rows = np.loadtxt(file)
    assert rows.shape == (2 * len(expected), 4)
    np.testing.assert_array_equal(rows[:, 0], np.arange(2 * len(expected)))
    np.testing.assert_allclose(rows[0::2, 1:], expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rows[0::2, 1:], rows[1::2, 1:])


def test_write_with_step_resamples(capsys, tmp_path):
    file = tmp_path / 'square.txt'
    assert run(capsys, 'write', 'square', str(file), '--step', '0.05')[0] == 0
    points = read_shape_file(file).points
    assert len(points) == 2 * len(built_in('square').points) - 1
    assert np.linalg.norm(np.diff(points, axis=0), axis=1).max() <= 0.05 + 1e-12


def test_draw_heart_writes_a_png_that_is_not_blank(capsys, tmp_path):
    file = tmp_path / 'x.png'
    code, out, err = run(capsys, 'draw', 'heart', '-o', str(file))
    assert code == 0 and err == ''
    assert 'heart' in out and str(file) in out
    assert file.read_bytes()[:8] == PNG_SIGNATURE
    pixels = image.imread(file)
    assert pixels.shape[0] > 500 and pixels.shape[1] > 1000
    rgb = pixels[::4, ::4, :3]
    drawn = (rgb < 0.9).any(axis=-1).mean()  # not white: the eye, the path, the text
    assert 0.05 < drawn < 0.9
    blue = (rgb[..., 2] > 0.6) & (rgb[..., 0] < 0.3)  # the path's samples
    assert blue.sum() > 50


def test_draw_refuses_a_placement_outside_the_eye(capsys, tmp_path):
    file = tmp_path / 'x.png'
    code, out, err = run(capsys, 'draw', 'heart', '-o', str(file), '--scale', '0.02')
    assert code == 2 and out == ''
    assert err.startswith('eyerobot-shapes: ')
    assert 'refused, nothing planned' in err and 'outside the eye' in err
    assert not file.exists()


@pytest.mark.parametrize('command', ['write', 'draw'])
def test_unknown_shape_exits_2(capsys, tmp_path, command):
    extra = ['-o', str(tmp_path / 'x.png')] if command == 'draw' else [str(tmp_path / 'x')]
    code, out, err = run(capsys, command, 'hexagon', *extra)
    assert code == 2 and out == ''
    assert err.startswith("eyerobot-shapes: unknown shape 'hexagon'")
    assert 'heart' in err  # names the shapes there are


@pytest.mark.parametrize('command', ['write', 'draw'])
def test_corrupt_shape_file_exits_2(capsys, tmp_path, command):
    corrupt = tmp_path / 'corrupt.txt'
    corrupt.write_text('0 0 1 0\n1 zero one 0\n', encoding='utf-8')
    extra = ['-o', str(tmp_path / 'x.png')] if command == 'draw' else [str(tmp_path / 'x')]
    code, out, err = run(capsys, command, str(corrupt), *extra)
    assert code == 2 and out == ''
    assert err.startswith(f'eyerobot-shapes: {corrupt}:2: not numbers')


def test_missing_shape_file_and_bad_scene_exit_2(capsys, tmp_path):
    png = str(tmp_path / 'x.png')
    code, _, err = run(capsys, 'draw', str(tmp_path / 'missing.txt'), '-o', png)
    assert code == 2 and 'cannot read the shape file' in err
    scene = tmp_path / 'scene.yaml'
    scene.write_text('eye: [1, 2\n', encoding='utf-8')
    code, _, err = run(capsys, 'draw', 'heart', '-o', png, '--scene', str(scene))
    assert code == 2 and err.startswith(f'eyerobot-shapes: {scene}: cannot read the scene')


@pytest.mark.parametrize('options, message', [
    (['--step', '0'], '--step must be > 0'),
    (['--step', '1e-12'], 'more than 200000'),
    (['--scale', '-1'], '--scale must be > 0'),
    (['--loops', '0'], 'loops must be a whole number'),
    (['--centre', 'nan', '0', '0'], 'centre contains NaN'),
])
def test_bad_draw_options_exit_2(capsys, tmp_path, options, message):
    code, _, err = run(capsys, 'draw', 'circle', '-o', str(tmp_path / 'x.png'), *options)
    assert code == 2 and err.startswith('eyerobot-shapes: ') and message in err


def test_unwritable_output_and_usage_errors_exit_2(capsys, tmp_path):
    code, _, err = run(capsys, 'draw', 'point', '-o', str(tmp_path / 'no' / 'x.png'))
    assert code == 2 and err.startswith('eyerobot-shapes: cannot write')
    assert run(capsys, 'write', 'heart', str(tmp_path / 'x'), '--step', '-1')[0] == 2
    assert run(capsys, 'draw', 'heart')[0] == 2  # no -o: argparse's usage error
    assert run(capsys, 'frobnicate')[0] == 2


def test_installed_script_reports_errors_without_a_traceback(tmp_path):
    script = Path(sys.executable).parent / 'eyerobot-shapes'
    if not script.exists():
        pytest.skip(f'{script} is not installed (pip install -e ./eyerobot_planner)')
    result = subprocess.run([str(script), 'write', 'hexagon', str(tmp_path / 'x')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stdout == ''
    assert result.stderr.startswith("eyerobot-shapes: unknown shape 'hexagon'")
    assert 'Traceback' not in result.stderr
