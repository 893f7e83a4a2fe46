"""Small geometric helpers shared by detection, filling and the test helpers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _core

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


def tangent_axes(normals: Array, toward: Array, otherwise: Array | None = None) -> tuple[Array, Array]:
    """Two unit axes completing each unit normal (rows of `normals`, or one (3,) normal) to a
    right-handed orthonormal frame, the first along `toward` (one (3,) direction or one per
    row) laid into the normal's plane. The frames are the cloud's own, not its coordinates':
    they turn with it, so a turned cloud gets the same fill, turned. Where `toward` lies
    within 30° of the normal it says little about the plane and `otherwise` is laid in
    instead; a coordinate axis only where both fail (nothing but the normal to go by)."""

    def laid_in(direction: Array) -> tuple[Array, NDArray[np.bool_]]:
        flat = direction - np.sum(direction * normals, axis=-1, keepdims=True) * normals
        length = np.linalg.norm(flat, axis=-1, keepdims=True)
        return flat, length >= 0.5 * np.linalg.norm(direction, axis=-1, keepdims=True) + 1e-300

    a, good = laid_in(np.asarray(toward, dtype=np.float64))
    if otherwise is not None:
        second, second_good = laid_in(np.asarray(otherwise, dtype=np.float64))
        a, good = np.where(good, a, second), good | second_good
    if not np.all(good):
        helper = np.where(np.abs(normals[..., :1]) < 0.6, [1.0, 0, 0], [0, 1.0, 0])
        a = np.where(good, a, np.cross(normals, helper))
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return a, np.cross(normals, a)


def farthest(points: Array, origin: Array) -> int:
    """The index of the point of `points` farthest from `origin`: a choice of the points'
    own geometry (of points equally far, to rounding, the first by coordinates)."""
    reach = np.linalg.norm(points - origin, axis=1)
    candidates = np.flatnonzero(reach >= reach.max() * (1 - 1e-9))
    return int(candidates[np.lexsort(points[candidates].T[::-1])[0]])


def signed_like(vectors: Array, reference: Array) -> Array:
    """Each row of `vectors` flipped, where needed, to point the way of `reference` (one (3,)
    vector, or one per row)."""
    return vectors * np.where(np.sum(vectors * reference, axis=-1) < 0, -1.0, 1.0)[:, None]


def spaced_subset(points: Array, distance: float) -> NDArray[np.int64]:
    """Indices of the points kept by greedy thinning in the given order: a point is kept when
    no kept point is nearer than `distance` (a kd-tree in Rust)."""
    return _core.spaced_subset(np.ascontiguousarray(points, dtype=np.float64), float(distance))


def within(points: Array, place: Array, reach: float, index: _core.Cloud | None = None) -> NDArray[np.int64]:
    """Indices (increasing) of the points within `reach` of `place`: a scan with many holes
    would otherwise measure every point once per hole. With the points' `index` (their tree)
    a ball search finds them; without, only the points whose x lies that near are measured."""
    if index is None:
        near = np.flatnonzero(np.abs(points[:, 0] - place[0]) <= reach)
    else:
        # The tree's squared distances round apart from the norms below: it gathers a ball a
        # little wider, measured here as the slab is, so that both keep the same points.
        near = index.within(place, reach * (1 + 1e-9))
    return near[np.linalg.norm(points[near] - place, axis=1) <= reach]


@dataclass(frozen=True)
class Frame:
    """A plane (origin, unit normal, in-plane axes) fitted to a set of boundary points."""

    origin: Array
    normal: Array
    u: Array
    v: Array

    @staticmethod
    def fit(cloud: Array, normals: Array, members: Indices) -> Frame:
        points = cloud[members]
        origin = points.mean(axis=0)
        centred = points - origin
        _, vectors = np.linalg.eigh(centred.T @ centred)
        # The plane's normal: the mean of the points' normals, signed to agree with the least
        # principal direction of the points (that direction alone is ill defined for a
        # straight chain; the normals alone do not pick the bisector at a bent hole rim).
        least = vectors[:, 0]
        aligned = normals[members] * np.sign(normals[members] @ least + 1e-300)[:, None]
        normal = aligned.sum(axis=0)
        normal = normal / np.linalg.norm(normal) if np.linalg.norm(normal) > 0 else least
        return Frame.facing(origin, normal, points)

    @staticmethod
    def enclosing(cloud: Array, loop: Indices) -> Frame | None:
        """The plane in which a closed loop encloses the most area (the direction of its
        vector area), or None where the loop encloses little in any plane."""
        origin = cloud[loop].mean(axis=0)
        centred = cloud[loop] - origin
        area = 0.5 * np.cross(centred, np.roll(centred, -1, axis=0)).sum(axis=0)
        perimeter = np.linalg.norm(np.roll(centred, -1, axis=0) - centred, axis=1).sum()
        if np.linalg.norm(area) < 0.1 * perimeter**2 / (4 * np.pi):  # a circle's ratio is 1
            return None
        normal = area / np.linalg.norm(area)
        return Frame.facing(origin, normal, cloud[loop])

    @staticmethod
    def facing(origin: Array, normal: Array, points: Array) -> Frame:
        """The frame at `origin` with that unit normal whose first axis points at the one of
        `points` farthest from the origin in its plane (see `tangent_axes`)."""
        offsets = points - origin
        flat = offsets - np.outer(offsets @ normal, normal)
        return Frame(origin, normal, *tangent_axes(normal, flat[farthest(flat, np.zeros(3))]))

    def project(self, points: Array) -> Array:
        """(m, 2) in-plane coordinates."""
        centred = points - self.origin
        return np.column_stack([centred @ self.u, centred @ self.v])


def inside_polygon(polygon: Array, queries: Array) -> NDArray[np.bool_]:
    """Even–odd point-in-polygon test of (m, 2) queries against a closed (l, 2) polygon."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    qx, qy = queries[:, 0:1], queries[:, 1:2]
    crosses = (a[None, :, 1] > qy) != (b[None, :, 1] > qy)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[None, :, 0] + (qy - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    return np.count_nonzero(crosses & (qx < x_at), axis=1) % 2 == 1


def polygon_area(polygon: Array) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def convex_hull(points: Array) -> Indices:
    """Indices of the convex hull vertices of (m, 2) points (Andrew's monotone chain)."""
    order = np.lexsort((points[:, 1], points[:, 0]))

    def half(indices: Indices) -> list[int]:
        chain: list[int] = []
        for i in indices:
            while len(chain) >= 2:
                o, a = points[chain[-2]], points[chain[-1]]
                if (a[0] - o[0]) * (points[i][1] - o[1]) - (a[1] - o[1]) * (points[i][0] - o[0]) > 0:
                    break
                chain.pop()
            chain.append(int(i))
        return chain

    lower, upper = half(order), half(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def line_through(points: Array) -> tuple[Array, Array]:
    """The least-squares line (centre, direction) through `points`."""
    centre = points.mean(axis=0)
    return centre, np.linalg.eigh(np.cov((points - centre).T))[1][:, 2]


def off_line(point: Array, line: tuple[Array, Array]) -> float:
    offset = point - line[0]
    return float(np.linalg.norm(offset - (offset @ line[1]) * line[1]))


def mean_axis(normals: Array) -> Array:
    """The mean direction of unoriented unit vectors (the principal axis of their scatter)."""
    return np.linalg.eigh(normals.T @ normals)[1][:, 2]


def normal_groups(normals: Array, count: int) -> Indices | None:
    """`count` groups of unoriented `normals` (k-means on their directions, from the most
    different ones), or None if one has fewer than 3."""
    outer = np.abs(normals @ normals.T)
    i, j = np.unravel_index(np.argmin(outer), outer.shape)
    seeds = [int(i), int(j)]
    while len(seeds) < count:  # the normal least like every seed
        seeds.append(int(np.argmin(np.max(outer[:, seeds], axis=1))))
    centres = normals[seeds]
    for _ in range(10):
        labels = np.argmax(np.abs(normals @ centres.T), axis=1)
        if np.bincount(labels, minlength=count).min() < 3:
            return None
        centres = np.array([mean_axis(normals[labels == k]) for k in range(count)])
    return labels


def algebraic_sphere(points: Array, normals: Array) -> Array:
    """The algebraic sphere u0 + u·x + u4 |x|² = 0 through `points` whose gradient u + 2 u4 x
    matches their unit `normals`, by least squares (Guennebaud and Gross's APSS fit, with every
    point weighted alike): a plane when u4 vanishes, so flat rims stay flat. Solved by its
    normal equations, summed in a fixed order (the same bits on any number of BLAS threads)."""
    n = len(points)
    design = np.zeros((4 * n, 5))
    design[:n, 0] = 1.0
    design[:n, 1:4] = points
    design[:n, 4] = np.sum(points**2, axis=1)
    for axis in range(3):
        rows = slice((axis + 1) * n, (axis + 2) * n)
        design[rows, 1 + axis] = 1.0
        design[rows, 4] = 2 * points[:, axis]
    target = np.concatenate([np.zeros(n), normals.T.ravel()])
    normal_matrix = np.einsum("ki,kj->ij", design, design)
    solution = np.linalg.lstsq(normal_matrix, np.einsum("ki,k->i", design, target), rcond=None)[0]
    return np.asarray(solution, dtype=np.float64)
