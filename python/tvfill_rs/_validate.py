"""The one place where user input is coerced and its shape checked before it reaches Rust.

Rust receives exactly one layout: C-contiguous float64 arrays of the documented shape.
The values (finite coordinates, non-zero normals, enough points for k) are checked by the
Rust core, in parallel, which reports the first offending row. Every message names the
argument and the problem: arrays raise `InvalidInputError`, settings `InvalidParameterError`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InvalidInputError, InvalidParameterError


def float_array(value: Any, name: str) -> NDArray[np.float64]:
    """`value` as a C-contiguous float64 array (one conversion, no copy when already so)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"{name} must be an array of numbers: {error}") from None
    return np.ascontiguousarray(array)


def points(value: Any, name: str = "points", *, min_count: int = 1) -> NDArray[np.float64]:
    """An `(n, 3)` float64 array with at least `min_count` rows."""
    array = float_array(value, name)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidInputError(f"{name} must have shape (n, 3), got shape {array.shape}")
    if array.shape[0] == 0 and min_count > 0:
        raise InvalidInputError(f"{name} is empty")
    if array.shape[0] < min_count:
        raise InvalidInputError(f"{name} has {array.shape[0]} points, at least {min_count} are needed")
    return array


def normals(value: Any, count: int, name: str = "normals") -> NDArray[np.float64]:
    """An `(count, 3)` float64 array."""
    array = float_array(value, name)
    if array.shape != (count, 3):
        raise InvalidInputError(f"{name} must have shape ({count}, 3) to match the points, got {array.shape}")
    return array


def tensors(value: Any, name: str = "tensors", count: int | None = None) -> NDArray[np.float64]:
    """An `(n, 3, 3)` float64 array (only the upper triangles are read)."""
    array = float_array(value, name)
    if array.ndim != 3 or array.shape[1:] != (3, 3):
        raise InvalidInputError(f"{name} must have shape (n, 3, 3), got shape {array.shape}")
    if count is not None and array.shape[0] != count:
        raise InvalidInputError(f"{name} has {array.shape[0]} tensors but {count} are needed")
    return array


def positive(value: Any, name: str) -> float:
    """A positive finite float."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(number) and number > 0.0):
        raise InvalidParameterError(f"{name} must be a positive finite number, got {value!r}")
    return number


def count(value: Any, name: str, *, minimum: int = 1) -> int:
    """An integer of at least `minimum` (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidParameterError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise InvalidParameterError(f"{name} must be at least {minimum}, got {value}")
    return int(value)


def workers(value: Any) -> int | None:
    """`None` (all cores) or a thread count of at least 1."""
    return None if value is None else count(value, "workers")
