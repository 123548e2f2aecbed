"""The seed's shapes (section V) as pure functions, shape files, and densifying.

Shapes are polylines in shape units, centred on the origin, z = 0, traversed quadrant by
quadrant as the seed does (their equations: docs/physics.md, "The shapes").
`read_shape_file` reads the seed's "index x y z" files, plain "x y z" or "x y" lines and
CSV, and refuses a file it cannot use with one line naming the file and the line at
fault; the format: docs/guides/planner.md.
"""

import csv
import io
import math
import re
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# The seed's x step per shape [shape units].
SEED_STEPS = {'square': 0.1, 'circle': 0.02, 'heart': 0.02}
BUILT_IN = ('square', 'circle', 'heart', 'point')
# Consecutive points closer than this are one point [shape units].
DUPLICATE_TOLERANCE = 1e-9
MAX_FILE_POINTS = 1_000_000
# A shape file larger than this is refused unread [bytes] (a million seed lines of
# "index x y z" at 12 significant digits take about 50 MB).
MAX_FILE_BYTES = 128 * 1024 * 1024
EXCERPT_CHARS = 60   # of a bad line, in an error message
SHOWN_PATH_CHARS = 200  # of a file name that cannot be read, in an error message
# Lines end with LF, CR LF, CR CR LF (the seed's files) or CR alone.
LINE_BREAK = re.compile(r'\r*\n|\r')


class ShapeError(ValueError):
    """An unknown shape name or a shape file that cannot be used, with the reason."""


@dataclass(frozen=True)
class Shape:
    """A named polyline (N, 3) in shape units; `closed` if it ends where it starts."""

    name: str
    points: np.ndarray

    @property
    def closed(self) -> bool:
        return len(self.points) > 2 and bool(
            np.abs(self.points[0] - self.points[-1]).max() <= DUPLICATE_TOLERANCE)


def _quadrant_x(step: float) -> np.ndarray:
    count = round(1.0 / step)
    if count < 1 or abs(count * step - 1.0) > 1e-9:
        raise ShapeError(f'the x step must divide 1 into whole steps, got {step}')
    return np.linspace(0.0, 1.0, count + 1)


def _by_quadrants(x: np.ndarray, upper, lower) -> np.ndarray:
    """Top right (x up, upper), bottom right (x down, lower), bottom left (-x up,
    lower), top left (-x down, upper): one closed loop."""
    back = x[::-1]
    xs = np.concatenate([x, back, -x, -back])
    ys = np.concatenate([upper(x), lower(back), lower(-x), upper(-back)])
    return collapse(np.stack([xs, ys, np.zeros_like(xs)], axis=1))


def circle(step: float = SEED_STEPS['circle'], radius: float = 1.0) -> np.ndarray:
    x = radius * _quadrant_x(step)
    half = lambda v: np.sqrt(np.maximum(radius * radius - v * v, 0.0))  # noqa: E731
    return _by_quadrants(x, half, lambda v: -half(v))


def heart(step: float = SEED_STEPS['heart']) -> np.ndarray:
    x = _quadrant_x(step)
    root = lambda v: np.sqrt(np.maximum(1.0 - v * v, 0.0))  # noqa: E731
    return _by_quadrants(x, lambda v: np.abs(v) + root(v), lambda v: np.abs(v) - root(v))


def square(step: float = SEED_STEPS['square']) -> np.ndarray:
    s = _quadrant_x(step)  # 0 .. 1
    one, back = np.ones_like(s), s[::-1]
    # Quadrant by quadrant, each along the top or bottom edge, then the side edge.
    xs = np.concatenate([s, one, one, back, -s, -one, -one, -back])
    ys = np.concatenate([one, back, -s, -one, -one, -back, s, one])
    return collapse(np.stack([xs, ys, np.zeros_like(xs)], axis=1))


def built_in(name: str) -> Shape:
    """The built-in shape `name` at the seed's sampling."""
    makers = {'square': square, 'circle': circle, 'heart': heart,
              'point': lambda: np.zeros((1, 3))}
    if name not in makers:
        raise ShapeError(f'unknown shape {_excerpt(name)}; built-in shapes: '
                         f'{", ".join(BUILT_IN)}, or give the path of a shape file')
    return Shape(name, makers[name]())


def collapse(points: np.ndarray, tolerance: float = DUPLICATE_TOLERANCE) -> np.ndarray:
    """Drop each point that repeats the one before it (within `tolerance`)."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return points.copy()
    step = np.abs(np.diff(points, axis=0)).max(axis=1)
    return points[np.concatenate([[True], step > tolerance])]


def midpoints(points: np.ndarray) -> np.ndarray:
    """The seed's densifying: one point inserted halfway between every two."""
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return points.copy()
    out = np.empty((2 * len(points) - 1, points.shape[1]))
    out[0::2] = points
    out[1::2] = (points[:-1] + points[1:]) / 2
    return out


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Every segment cut into equal parts no longer than `step`; the vertices stay."""
    if not (math.isfinite(step) and step > 0):
        raise ShapeError(f'the resampling step must be > 0, got {step}')
    points = np.asarray(points, dtype=float)
    if len(points) < 2:
        return points.copy()
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    parts = np.maximum(1, np.ceil(lengths / step - 1e-12)).astype(int)
    segments = np.diff(points, axis=0)
    pieces = [points[i] + np.linspace(0, 1, n, endpoint=False)[:, None] * segments[i]
              for i, n in enumerate(parts)]
    return np.concatenate([*pieces, points[-1:]])


def perimeter(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def area(points: np.ndarray) -> float:
    """Area enclosed by a closed polyline's x, y (shoelace formula) [units^2]."""
    x, y = points[:, 0], points[:, 1]
    return float(abs(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1])) / 2)


def _excerpt(line: str) -> str:
    """A line as an error message shows it: quoted, escaped, cut short."""
    shown = repr(line[:EXCERPT_CHARS])
    return shown if len(line) <= EXCERPT_CHARS else f'{shown}... ({len(line)} characters)'


def _is_number(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


def _is_label(field: str) -> bool:
    """A column name of a header line: printable words, not a number ('x', 'Y [mm]')."""
    field = field.strip()
    return field.isprintable() and any(c.isalpha() for c in field) and not _is_number(field)


def _read_text(path: Path) -> str:
    """The file's text (UTF-8, a leading byte-order mark dropped), or ShapeError."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ShapeError(f'{path}: cannot read the shape file: it is a directory')
        if not stat.S_ISREG(info.st_mode):  # a FIFO or a device: reading might never end
            raise ShapeError(f'{path}: cannot read the shape file: not a regular file')
        if info.st_size > MAX_FILE_BYTES:
            raise ShapeError(f'{path}: {info.st_size} bytes, more than the {MAX_FILE_BYTES} '
                             'a shape file may have')
        data = path.read_bytes()
    except OSError as error:  # the name can be anything here (too long to be a file's)
        shown = str(path) if len(str(path)) <= SHOWN_PATH_CHARS else \
            f'{str(path)[:SHOWN_PATH_CHARS]}... ({len(str(path))} characters)'
        raise ShapeError(f'{shown}: cannot read the shape file: '
                         f'{error.strerror or error}') from None
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as error:
        before = data[:error.start].decode('utf-8-sig')  # what decodes, up to the bad byte
        line = len(LINE_BREAK.findall(before)) + 1
        raise ShapeError(f'{path}:{line}: not UTF-8 text (byte 0x{data[error.start]:02x})'
                         ) from None


def _values(path: Path, number: int, fields: list[str], line: str) -> list[float]:
    try:
        return [float(field) for field in fields]
    except ValueError:
        raise ShapeError(f'{path}:{number}: not numbers: {_excerpt(line)}') from None


def read_shape_file(path: str | Path) -> Shape:
    """A shape from a UTF-8 text file of one point per line: "x y z", "x y" (z = 0) or
    the seed's "index x y z", by spaces or tabs, or CSV; an optional header line of
    column names, '#' comments and blank lines (counted, not read); repeated points
    collapsed. A file that cannot be used raises ShapeError, one line naming the file
    and, where one is to blame, the line: "<file>:<line>: <what is wrong>" (the format in
    full: docs/guides/planner.md).
    """
    path = Path(path)
    text = _read_text(path)
    lines = [(n, line.strip()) for n, line in enumerate(LINE_BREAK.split(text), 1)
             if line.strip() and not line.strip().startswith('#')]
    if len(lines) > MAX_FILE_POINTS + 1:  # the points and a header line
        raise ShapeError(f'{path}: more than {MAX_FILE_POINTS} points')
    is_csv = any(',' in line for _, line in lines)
    split = (lambda line: next(csv.reader(io.StringIO(line)))) if is_csv else str.split
    lines_by_number = dict(lines)
    rows = [(number, split(line)) for number, line in lines]
    header = bool(rows) and all(_is_label(field) for field in rows[0][1])
    if header:
        rows = rows[1:]
    if not rows:
        raise ShapeError(f'{path}: no points in the shape file'
                         + (' (only a header line)' if header else ''))
    values = [(number, _values(path, number, fields, lines_by_number[number]))
              for number, fields in rows]
    first, width = values[0][0], len(values[0][1])
    for number, row in values:
        count = f'{len(row)} value{"" if len(row) == 1 else "s"}'
        if width not in (2, 3, 4):
            raise ShapeError(f'{path}:{number}: {count}; a line needs 2 (x y), 3 (x y z) or '
                             '4 (index x y z)')
        if len(row) != width:
            raise ShapeError(f'{path}:{number}: {count}, but line {first} has {width}; every '
                             'line needs the same number of values')
        if not all(math.isfinite(v) for v in row):
            raise ShapeError(f'{path}:{number}: NaN or inf: {_excerpt(lines_by_number[number])}')
    data = np.array([row for _, row in values])
    if width == 4:
        for expected, (number, row) in enumerate(values):
            if row[0] != expected:
                raise ShapeError(f'{path}:{number}: in "index x y z" lines the index must '
                                 f'count 0, 1, 2, ...: {row[0]:g} where {expected} belongs')
        data = data[:, 1:]
    elif width == 2:
        data = np.column_stack([data, np.zeros(len(data))])
    return Shape(path.stem, collapse(data))


def write_seed_file(points: np.ndarray, path: str | Path) -> Path:
    """Write points in the seed's format: "index x y z", every point twice."""
    path = Path(path)
    lines = []
    for i, point in enumerate(np.repeat(np.asarray(points, dtype=float), 2, axis=0)):
        lines.append(f'{i} ' + ' '.join(f'{v:.12g}' for v in point))
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def load_shape(name_or_file: str) -> Shape:
    """A built-in shape by name, or a shape file by path."""
    if name_or_file in BUILT_IN:
        return built_in(name_or_file)
    try:
        is_file = bool(Path(name_or_file).suffix) or Path(name_or_file).exists()
    except OSError as error:  # e.g. a name longer than a file name may be
        raise ShapeError(f'unknown shape {_excerpt(name_or_file)}, and no file of that name '
                         f'({error.strerror or error})') from None
    if is_file:
        return read_shape_file(name_or_file)
    return built_in(name_or_file)  # raises: unknown name
