"""Small geometric helpers shared by detection, filling and the test helpers."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _core

Array = NDArray[np.float64]


def tangent_axes(normals: Array) -> tuple[Array, Array]:
    """Two unit axes completing each unit normal (rows of `normals`, or one (3,) normal) to a
    right-handed orthonormal frame."""
    helper = np.where(np.abs(normals[..., :1]) < 0.6, [1.0, 0, 0], [0, 1.0, 0])
    a = np.cross(normals, helper)
    a /= np.linalg.norm(a, axis=-1, keepdims=True)
    return a, np.cross(normals, a)


def signed_like(vectors: Array, reference: Array) -> Array:
    """Each row of `vectors` flipped, where needed, to point the way of `reference` (one (3,)
    vector, or one per row)."""
    return vectors * np.where(np.sum(vectors * reference, axis=-1) < 0, -1.0, 1.0)[:, None]


def spaced_subset(points: Array, distance: float) -> NDArray[np.int64]:
    """Indices of the points kept by greedy thinning in the given order: a point is kept when
    no kept point is nearer than `distance` (a kd-tree in Rust)."""
    return _core.spaced_subset(np.ascontiguousarray(points, dtype=np.float64), float(distance))


def within(points: Array, place: Array, reach: float) -> NDArray[np.int64]:
    """Indices (increasing) of the points within `reach` of `place`. Those whose x lies that
    near are measured, not every point: filling a 1M-point scan's 17 holes spent 0.63 s
    measuring every point's distance from each of them."""
    slab = np.flatnonzero(np.abs(points[:, 0] - place[0]) <= reach)
    return slab[np.linalg.norm(points[slab] - place, axis=1) <= reach]
