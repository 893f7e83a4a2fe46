"""Distances from points to a triangle mesh: how far filled points lie from a reference surface."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _validate
from .errors import FileFormatError, InvalidInputError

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
        raise InvalidInputError(f"faces must have shape (t, 3) with t >= 1, got {triangles.shape}")
    if (
        not np.issubdtype(triangles.dtype, np.integer)
        or triangles.min() < 0
        or triangles.max() >= len(corners)
    ):
        raise InvalidInputError("faces must hold vertex indices in range")
    origin = corners.mean(axis=0)  # work near the origin: full precision for large coordinates
    a, b, c = (corners[triangles[:, i]] - origin for i in range(3))
    block = max(1, chunk // len(triangles))
    best = np.empty(len(queries))
    for start in range(0, len(queries), block):
        p = (queries[start : start + block] - origin)[:, None, :]
        best[start : start + block] = np.sqrt(_closest_on_triangles(p, a[None], b[None], c[None]).min(axis=1))
    return best


def read_mesh(path: str | os.PathLike[str]) -> tuple[Array, NDArray[np.int64]]:
    """Vertices (n, 3) and triangles (t, 3) of an OBJ, OFF or PLY mesh (polygons are fanned)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if path.is_dir():
        raise FileFormatError(f"{path} is a directory, not a mesh file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".ply":
            from plyfile import PlyData

            data = PlyData.read(str(path))
            vertex = data["vertex"]
            vertices = np.column_stack([np.asarray(vertex[a], dtype=np.float64) for a in "xyz"])
            face = data["face"]
            name = face.properties[0].name
            polygons: list[list[int]] = [list(p) for p in face[name]]
        elif suffix in (".obj", ".off"):
            rows, polygons = _read_text_mesh(path, suffix)
            vertices = np.asarray(rows, dtype=np.float64)
        else:
            raise FileFormatError(f"unknown mesh format {suffix!r} (use .ply, .obj or .off)")
    except (KeyError, IndexError, ValueError) as error:
        raise FileFormatError(f"{path}: not a readable mesh ({error})") from None
    triangles = [[p[0], p[i], p[i + 1]] for p in polygons for i in range(1, len(p) - 1)]
    if not triangles:
        raise FileFormatError(f"{path}: the mesh has no faces")
    return np.asarray(vertices, dtype=np.float64), np.asarray(triangles, dtype=np.int64)


def _read_text_mesh(path: Path, suffix: str) -> tuple[list[list[float]], list[list[int]]]:
    lines = path.read_text().splitlines()
    if suffix == ".off":
        rows = [line.split() for line in lines if line.strip() and not line.lstrip().startswith("#")]
        start = 1 if rows[0][0].upper() == "OFF" else 0
        nv, nf = int(rows[start][0]), int(rows[start][1])
        vertices = [[float(x) for x in r[:3]] for r in rows[start + 1 : start + 1 + nv]]
        polygons = [
            [int(x) for x in r[1 : 1 + int(r[0])]] for r in rows[start + 1 + nv : start + 1 + nv + nf]
        ]
        return vertices, polygons
    vertices, polygons = [], []
    for line in lines:
        parts = line.split()
        if parts and parts[0] == "v":
            vertices.append([float(x) for x in parts[1:4]])
        elif parts and parts[0] == "f":
            polygons.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    return vertices, polygons


def sample_mesh(
    vertices: Array, faces: NDArray[np.int64], count: int, rng: np.random.Generator | int = 0
) -> Array:
    """`count` points uniformly distributed (by area) over the mesh's surface; `rng` is a
    generator or a seed."""
    rng = np.random.default_rng(rng)
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    chosen = rng.choice(len(faces), size=count, p=areas / areas.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return a[chosen] + u[:, None] * (b - a)[chosen] + v[:, None] * (c - a)[chosen]
