"""The one place where user input is checked and coerced before it reaches Rust.

Rust receives exactly one layout: C-contiguous float64 arrays of the documented shape.
Every message names the argument and the problem.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def float_array(value: Any, name: str) -> NDArray[np.float64]:
    """`value` as a C-contiguous float64 array (one conversion, no copy when already so)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an array of numbers: {error}") from None
    return np.ascontiguousarray(array)


def _check_finite(array: NDArray[np.float64], name: str) -> None:
    finite = np.isfinite(array)
    if not finite.all():
        bad = np.argwhere(~finite)[0]
        row = int(bad[0]) if array.ndim > 1 else int(bad)
        raise ValueError(f"{name} contain NaN or infinite values (first at row {row})")


def points(value: Any, name: str = "points", *, min_count: int = 1) -> NDArray[np.float64]:
    """An `(n, 3)` float64 array of finite coordinates with at least `min_count` rows."""
    array = float_array(value, name)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got shape {array.shape}")
    if array.shape[0] == 0 and min_count > 0:
        raise ValueError(f"{name} is empty")
    if array.shape[0] < min_count:
        raise ValueError(f"{name} has {array.shape[0]} points, at least {min_count} are needed")
    _check_finite(array, name)
    return array


def normals(value: Any, count: int, name: str = "normals") -> NDArray[np.float64]:
    """An `(count, 3)` float64 array of finite, non-zero vectors."""
    array = float_array(value, name)
    if array.shape != (count, 3):
        raise ValueError(f"{name} must have shape ({count}, 3) to match the points, got {array.shape}")
    _check_finite(array, name)
    zero = ~np.any(array != 0.0, axis=1)
    if zero.any():
        raise ValueError(f"{name} has a zero vector at row {int(np.argmax(zero))}")
    return array


def tensors(value: Any, name: str = "tensors", count: int | None = None) -> NDArray[np.float64]:
    """An `(n, 3, 3)` float64 array of finite values (only the upper triangles are read)."""
    array = float_array(value, name)
    if array.ndim != 3 or array.shape[1:] != (3, 3):
        raise ValueError(f"{name} must have shape (n, 3, 3), got shape {array.shape}")
    if count is not None and array.shape[0] != count:
        raise ValueError(f"{name} has {array.shape[0]} tensors but {count} are needed")
    _check_finite(array, name)
    return array


def positive(value: Any, name: str) -> float:
    """A positive finite float."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not (np.isfinite(number) and number > 0.0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def count(value: Any, name: str, *, minimum: int = 1) -> int:
    """An integer of at least `minimum` (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be at least {minimum}, got {value}")
    return int(value)


def workers(value: Any) -> int | None:
    """`None` (all cores) or a thread count of at least 1."""
    return None if value is None else count(value, "workers")
