"""A range-scanner model: what a laser or structured-light scanner returns of a surface.

A scanner sweeps a grid of rays from its viewpoint and keeps each ray's first hit. Real scans
differ from even samples in ways that matter to hole filling, and the model has each of them:

* **scan lines**: rows further apart than columns (`row_ratio`, 1-4);
* **depth noise** along the ray (`noise`, model units);
* **grazing dropouts**: a ray meeting the surface beyond `grazing` degrees from its normal
  returns nothing, so steep parts of the surface come out as slits between scan lines;
* **occlusion shadows**: surface hidden behind a silhouette is not seen (first hits only);
* **merged views**: `merged_scan` registers two or three views into one cloud, each view after
  the first moved by a small rigid misregistration (`misregistration`, model units at most).

Surfaces are analytic shapes (`Sphere`, `Box`, `Cylinder`, `Plane`: closed-form intersections in
float64, no dependency) or triangle meshes (`Mesh`: Open3D's `RaycastingScene` finds the
triangle, the hit is then computed on it in float64). Used by the tests and the benchmarks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Hits:
    """Ray parameters of the first hits (inf where a ray misses) and the surface normals there."""

    t: Array
    normals: Array


def _nearest(*hits: Hits) -> Hits:
    t = np.stack([h.t for h in hits])
    which = np.argmin(t, axis=0)
    rows = np.arange(t.shape[1])
    return Hits(t[which, rows], np.stack([h.normals for h in hits])[which, rows])


@dataclass(frozen=True)
class Plane:
    """The rectangle `centre + a u + b v`, |a| <= half[0], |b| <= half[1] (u, v orthonormal)."""

    centre: Array
    u: Array
    v: Array
    half: tuple[float, float]

    def cast(self, origins: Array, directions: Array) -> Hits:
        normal = np.cross(self.u, self.v)
        along = directions @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.centre - origins) @ normal) / along
        local = origins + t[:, None] * directions - self.centre
        inside = (np.abs(local @ self.u) <= self.half[0]) & (np.abs(local @ self.v) <= self.half[1])
        t = np.where(inside & (t > 1e-12) & np.isfinite(t), t, np.inf)
        return Hits(t, np.tile(normal, (len(t), 1)))


@dataclass(frozen=True)
class Sphere:
    centre: Array
    radius: float

    def cast(self, origins: Array, directions: Array) -> Hits:
        offset = origins - self.centre
        b = np.einsum("ij,ij->i", offset, directions)
        c = np.einsum("ij,ij->i", offset, offset) - self.radius**2
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        near, far = -b - root, -b + root
        t = np.where(near > 1e-12, near, np.where(far > 1e-12, far, np.inf))
        t = np.where(disc >= 0, t, np.inf)
        points = origins + np.where(np.isfinite(t), t, 0.0)[:, None] * directions
        return Hits(t, (points - self.centre) / self.radius)


@dataclass(frozen=True)
class Box:
    """The axis-aligned box [low, high]."""

    low: Array
    high: Array

    def cast(self, origins: Array, directions: Array) -> Hits:
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = 1.0 / directions
            a, b = (self.low - origins) * inverse, (self.high - origins) * inverse
        a, b = np.nan_to_num(a, nan=-np.inf), np.nan_to_num(b, nan=np.inf)
        near, far = np.minimum(a, b), np.maximum(a, b)
        entry, leave = near.max(axis=1), far.min(axis=1)
        t = np.where((entry <= leave) & (entry > 1e-12), entry, np.inf)
        axis = np.argmax(near, axis=1)
        normals = np.zeros_like(origins)
        normals[np.arange(len(t)), axis] = -np.sign(directions[np.arange(len(t)), axis])
        return Hits(t, normals)


@dataclass(frozen=True)
class Cylinder:
    """A cylinder of `radius` about the z axis through `centre`, `height` tall, closed by caps."""

    centre: Array
    radius: float
    height: float

    def cast(self, origins: Array, directions: Array) -> Hits:
        o, dvec = origins - self.centre, directions
        a = dvec[:, 0] ** 2 + dvec[:, 1] ** 2
        b = o[:, 0] * dvec[:, 0] + o[:, 1] * dvec[:, 1]
        c = o[:, 0] ** 2 + o[:, 1] ** 2 - self.radius**2
        disc = b * b - a * c
        with np.errstate(divide="ignore", invalid="ignore"):
            side = (-b - np.sqrt(np.maximum(disc, 0))) / a
        z = o[:, 2] + side * dvec[:, 2]
        side = np.where((disc >= 0) & (a > 0) & (side > 1e-12) & (np.abs(z) <= self.height / 2), side, np.inf)
        points = o + np.where(np.isfinite(side), side, 0.0)[:, None] * dvec
        side_normals = np.column_stack([points[:, :2] / self.radius, np.zeros(len(o))])
        hits = [Hits(side, side_normals)]
        for sign in (1.0, -1.0):
            cap = Plane(
                self.centre + [0, 0, sign * self.height / 2],
                np.array([1.0, 0, 0]),
                np.array([0, sign, 0.0]),
                (self.radius, self.radius),
            )
            found = cap.cast(origins, directions)
            at = origins + np.where(np.isfinite(found.t), found.t, 0.0)[:, None] * directions - cap.centre
            inside = np.hypot(at[:, 0], at[:, 1]) <= self.radius
            hits.append(Hits(np.where(inside, found.t, np.inf), found.normals))
        return _nearest(*hits)


@dataclass(frozen=True)
class Union:
    """Several surfaces seen together (each ray's nearest hit among them)."""

    parts: tuple

    def cast(self, origins: Array, directions: Array) -> Hits:
        return _nearest(*(part.cast(origins, directions) for part in self.parts))


class Mesh:
    """A triangle mesh. Open3D's ray caster (float32) finds the triangle each ray hits first;
    the hit is computed again on that triangle in float64."""

    def __init__(self, vertices: Array, faces: NDArray[np.int64]):
        import open3d as o3d

        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.origin = self.vertices.mean(axis=0)  # float32 holds offsets from here, not coordinates
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor((self.vertices - self.origin).astype(np.float32)),
            o3d.core.Tensor(self.faces.astype(np.uint32)),
        )
        corners = self.vertices[self.faces]
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        self.normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)

    def cast(self, origins: Array, directions: Array) -> Hits:
        import open3d as o3d

        rays = np.hstack([origins - self.origin, directions]).astype(np.float32)
        found = self.scene.cast_rays(o3d.core.Tensor(rays))
        triangle = found["primitive_ids"].numpy().astype(np.int64)
        hit = triangle != self.scene.INVALID_ID
        t = np.full(len(origins), np.inf)
        normals = np.zeros_like(origins)
        n = self.normals[triangle[hit]]
        v0 = self.vertices[self.faces[triangle[hit], 0]]
        t[hit] = np.einsum("ij,ij->i", v0 - origins[hit], n) / np.einsum("ij,ij->i", directions[hit], n)
        normals[hit] = n
        return Hits(t, normals)


@dataclass(frozen=True)
class Scan:
    """Points a scanner returned, the true surface normal at each (before noise) and its view."""

    points: Array
    normals: Array
    view: NDArray[np.int64]


def range_scan(
    surface,
    eye: Array,
    target: Array,
    spacing: float,
    *,
    size: tuple[float, float],
    row_ratio: float = 1.0,
    noise: float = 0.0,
    grazing: float = 80.0,
    rng: np.random.Generator | None = None,
) -> Scan:
    """One view: rays from `eye` towards `target`, `spacing` apart at the target's distance
    across the rows and `row_ratio` times that between them, over a window `size` (model
    units at the target's distance) wide and tall. Hits beyond `grazing` degrees are dropped;
    the rest move along their ray by Gaussian `noise` (rms, model units)."""
    rng = np.random.default_rng(0) if rng is None else rng
    eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    forward = target - eye
    distance = np.linalg.norm(forward)
    forward /= distance
    side = np.cross(forward, [0.0, 0.0, 1.0] if abs(forward[2]) < 0.9 else [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, forward)
    # Equal angular steps, as a scanner's mirrors or pixels make them.
    columns = np.arange(-size[0] / 2, size[0] / 2 + 1e-9, spacing) / distance
    rows = np.arange(-size[1] / 2, size[1] / 2 + 1e-9, spacing * row_ratio) / distance
    a, b = np.meshgrid(columns, rows)
    a, b = a.ravel(), b.ravel()
    directions = (
        np.cos(b)[:, None] * (np.cos(a)[:, None] * forward + np.sin(a)[:, None] * side)
        + np.sin(b)[:, None] * up
    )
    origins = np.tile(eye, (len(directions), 1))
    hits = surface.cast(origins, directions)
    cosine = np.abs(np.einsum("ij,ij->i", hits.normals, directions))
    seen = np.isfinite(hits.t) & (cosine >= np.cos(np.radians(grazing)))
    depth = hits.t[seen] + (rng.normal(0.0, noise, seen.sum()) if noise > 0 else 0.0)
    points = origins[seen] + depth[:, None] * directions[seen]
    return Scan(points, hits.normals[seen], np.zeros(len(points), dtype=np.int64))


def merged_scan(
    surface,
    views: list[tuple[Array, Array]],
    spacing: float,
    *,
    misregistration: float = 0.0,
    rng: np.random.Generator | None = None,
    **options,
) -> Scan:
    """Views (eye, target) scanned and merged into one cloud. Each view after the first is
    moved by a small rigid motion (a turn about its points' centroid and a shift) that moves
    none of its points more than `misregistration`."""
    rng = np.random.default_rng(0) if rng is None else rng
    parts = []
    for number, (eye, target) in enumerate(views):
        scan = range_scan(surface, eye, target, spacing, rng=rng, **options)
        points, normals = scan.points, scan.normals
        if number and misregistration > 0 and len(points):
            centre = points.mean(axis=0)
            reach = np.linalg.norm(points - centre, axis=1).max()
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            angle = 0.5 * misregistration / max(reach, 1e-12)  # half the budget to the turn
            turn = _rotation(axis, angle)
            shift = rng.normal(size=3)
            shift *= 0.5 * misregistration / np.linalg.norm(shift)
            points = (points - centre) @ turn.T + centre + shift
            normals = normals @ turn.T
        parts.append(Scan(points, normals, np.full(len(points), number, dtype=np.int64)))
    return Scan(
        np.vstack([p.points for p in parts]),
        np.vstack([p.normals for p in parts]),
        np.concatenate([p.view for p in parts]),
    )


def _rotation(axis: Array, angle: float) -> Array:
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
