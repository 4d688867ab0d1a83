"""Input checks shared by the core's public functions."""

import math
from typing import Optional, Sequence, Tuple, Union

from alqg_ros.core.errors import InputTypeError, NonFiniteError, ParameterError, ShapeError
import numpy as np


ArrayLike = Union[np.ndarray, Sequence[float], float]


def as_array(value: ArrayLike, name: str, shape: Tuple[int, ...]) -> np.ndarray:
    """
    Convert ``value`` to a finite float64 array of exactly ``shape``.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Its name, used in error messages.
    shape : tuple of int
        The required shape.

    Returns
    -------
    numpy.ndarray
        A float64 array of the required shape (a copy only when a conversion was needed).

    Raises
    ------
    InputTypeError
        If ``value`` cannot be read as numbers.
    ShapeError
        If the shape differs from ``shape``.
    NonFiniteError
        If any element is NaN or infinite.

    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputTypeError(
            f'{name} must be an array of numbers of shape {shape}, got {type(value).__name__}'
        ) from error
    if array.shape != shape:
        raise ShapeError(f'{name} must have shape {shape}, got shape {array.shape}')
    if not _all_finite(array):
        raise NonFiniteError(f'{name} must be finite, got {array.tolist()}')
    return array


def _all_finite(array: np.ndarray) -> bool:
    """
    Return whether every entry of a float64 array is finite.

    For small arrays (the per-step vectors and 4x4 matrices) a Python sum of the entries is
    cheaper than ``isfinite().all()``: it is finite when every entry is, and NaN or infinite
    when one is; only a sum that overflows (entries near 1e308) is not conclusive, and then
    the exact test decides. Python float arithmetic overflows without a warning.
    """
    if array.size <= _SMALL and math.isfinite(sum(array.ravel().tolist())):
        return True
    return bool(np.isfinite(array).all())


#: Arrays up to this many entries take the summed test of :func:`_all_finite`.
_SMALL = 64


def positive_scalar(value: float, name: str) -> float:
    """
    Check that ``value`` is a finite, strictly positive real number.

    Parameters
    ----------
    value : float
        The input.
    name : str
        Its name, used in error messages.

    Returns
    -------
    float
        ``value`` as a Python float.

    Raises
    ------
    InputTypeError
        If ``value`` is not a real number.
    ParameterError
        If ``value`` is not finite or not strictly positive.

    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputTypeError(f'{name} must be a real number, got {type(value).__name__}')
    result = float(value)
    if not np.isfinite(result) or result <= 0.0:
        raise ParameterError(f'{name} must be finite and > 0, got {result!r}')
    return result


def as_matrix(value: ArrayLike, name: str, rows: Optional[int] = None,
              cols: Optional[int] = None) -> np.ndarray:
    """
    Convert ``value`` to a finite float64 matrix, checking its dimensions where given.

    Parameters
    ----------
    value : array_like
        The input.
    name : str
        Its name, used in error messages.
    rows, cols : int, optional
        Required number of rows and columns (any when None).

    Returns
    -------
    numpy.ndarray
        A 2-D float64 array.

    Raises
    ------
    InputTypeError, ShapeError, NonFiniteError
        As :func:`as_array`.

    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputTypeError(
            f'{name} must be a matrix of numbers, got {type(value).__name__}') from error
    expected = (rows if rows is not None else 'any', cols if cols is not None else 'any')
    if (array.ndim != 2 or (rows is not None and array.shape[0] != rows)
            or (cols is not None and array.shape[1] != cols)):
        raise ShapeError(f'{name} must be a matrix of shape {expected}, got shape {array.shape}')
    if not np.isfinite(array).all():
        raise NonFiniteError(f'{name} must be finite, got {array.tolist()}')
    return array
