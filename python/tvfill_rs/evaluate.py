"""Distances from points to a triangle mesh: how far filled points lie from a reference surface."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _validate

Array = NDArray[np.float64]


def _closest_on_triangles(p: Array, a: Array, b: Array, c: Array) -> Array:
    """Squared distance from every point (m, 1, 3) to every triangle (1, t, 3): (m, t).

    The closest point is found by the Voronoi-region tests of Ericson, *Real-Time Collision
    Detection* §5.1.5, all regions evaluated at once and the right one selected.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.sum(ab * ap, axis=-1), np.sum(ac * ap, axis=-1)
    bp = p - b
    d3, d4 = np.sum(ab * bp, axis=-1), np.sum(ac * bp, axis=-1)
    cp = p - c
    d5, d6 = np.sum(ab * cp, axis=-1), np.sum(ac * cp, axis=-1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = va + vb + vc
        v = vb / denominator
        w = vc / denominator
        inner = a + v[..., None] * ab + w[..., None] * ac
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    closest = inner
    on_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
    closest = np.where(on_bc[..., None], b + t_bc[..., None] * (c - b), closest)
    on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    closest = np.where(on_ac[..., None], a + t_ac[..., None] * ac, closest)
    on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    closest = np.where(on_ab[..., None], a + t_ab[..., None] * ab, closest)
    at_c = (d6 >= 0) & (d5 <= d6)
    closest = np.where(at_c[..., None], c, closest)
    at_b = (d3 >= 0) & (d4 <= d3)
    closest = np.where(at_b[..., None], b, closest)
    at_a = (d1 <= 0) & (d2 <= 0)
    closest = np.where(at_a[..., None], a, closest)
    return np.sum((p - closest) ** 2, axis=-1)


def distance_to_mesh(points: Any, vertices: Any, faces: Any, *, chunk: int = 2_000_000) -> Array:
    """Unsigned distance from every point to the nearest triangle of a mesh, in model units.

    Exact (brute force over all triangles, in chunks of about `chunk` point–triangle pairs),
    so meant for evaluation, not for meshes of millions of triangles.
    """
    queries = _validate.points(points, "points", min_count=0)
    corners = _validate.points(vertices, "vertices")
    triangles = np.asarray(faces)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or triangles.size == 0:
        raise ValueError(f"faces must have shape (t, 3) with t >= 1, got {triangles.shape}")
    if not np.issubdtype(triangles.dtype, np.integer) or triangles.min() < 0 or triangles.max() >= len(corners):
        raise ValueError("faces must hold vertex indices in range")
    origin = corners.mean(axis=0)  # work near the origin: full precision for large coordinates
    a, b, c = (corners[triangles[:, i]] - origin for i in range(3))
    block = max(1, chunk // len(triangles))
    best = np.empty(len(queries))
    for start in range(0, len(queries), block):
        p = (queries[start : start + block] - origin)[:, None, :]
        best[start : start + block] = np.sqrt(_closest_on_triangles(p, a[None], b[None], c[None]).min(axis=1))
    return best
