"""Array helpers shared by the public functions: input checks, one-or-batch maths."""

import math
from types import SimpleNamespace

import numpy as np

from .errors import InvalidInput


def as_float_array(value, tail: tuple[int, ...], name: str) -> np.ndarray:
    """`value` as a float64 array of shape (..., *tail), every entry finite.

    Raises InvalidInput naming `name`, the shape expected and what was wrong.
    """
    if type(value) is np.ndarray and value.shape == tail and value.dtype == np.float64:
        # One input already of its shape, the control loop's case: checked on floats,
        # several times faster than numpy's isfinite on a few values.
        if all(map(math.isfinite, value.ravel().tolist())):
            return value
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidInput(f'{name} must be an array of numbers: {error}') from None
    if array.ndim < len(tail) or array.shape[array.ndim - len(tail):] != tail:
        expected = ', '.join(['...', *map(str, tail)])
        raise InvalidInput(f'{name} must have shape ({expected}), got {array.shape}')
    if not np.isfinite(array).all():
        bad = np.argwhere(~np.isfinite(array))[0]
        raise InvalidInput(f'{name} contains NaN or inf (first at index {tuple(bad.tolist())})')
    return array


def clip_float(value: float, low: float, high: float) -> float:
    """np.clip of one float, to the bit: the bound on a tie (0.0 against -0.0 too)."""
    value = value if value > low else low
    return value if value < high else high


def check_finite(values: list[float], name: str) -> None:
    """Raise InvalidInput as as_float_array does if one of `values` (floats) is NaN or inf."""
    if not all(map(math.isfinite, values)):
        bad = next(i for i, v in enumerate(values) if not math.isfinite(v))
        raise InvalidInput(f'{name} contains NaN or inf (first at index {(bad,)})')


# One input is computed with `math` on floats (fast, for a control loop), a
# batch with numpy on arrays: the same formulas, written once, take either.
MATH = SimpleNamespace(sin=math.sin, cos=math.cos, tan=math.tan, atan=math.atan,
                       atan2=math.atan2, hypot=math.hypot, sqrt=math.sqrt)
NUMPY = SimpleNamespace(sin=np.sin, cos=np.cos, tan=np.tan, atan=np.arctan,
                        atan2=np.arctan2, hypot=np.hypot, sqrt=np.sqrt)


def split_last(array: np.ndarray):
    """The last axis of `array` as floats (one input) or arrays (a batch), and the maths."""
    if array.ndim == 1:
        return array.tolist(), MATH
    return [array[..., i] for i in range(array.shape[-1])], NUMPY


def assemble(rows, batch_shape: tuple[int, ...]) -> np.ndarray:
    """Nested rows of floats, or of arrays broadcastable to `batch_shape`, as one
    array of shape (*batch_shape, rows, columns)."""
    if not batch_shape:
        return np.array(rows, dtype=np.float64)
    stacked = np.array([[np.broadcast_to(v, batch_shape) for v in row] for row in rows],
                       dtype=np.float64)
    return np.moveaxis(stacked, (0, 1), (-2, -1))


def assemble_vector(values, batch_shape: tuple[int, ...]) -> np.ndarray:
    """Floats or arrays broadcastable to `batch_shape` as one array (*batch_shape, n)."""
    if not batch_shape:  # one input: its floats
        return np.array(values, dtype=np.float64)
    return assemble([values], batch_shape)[..., 0, :]
