"""The smooth sheet a hole's rim predicts, and the check that keeps every fill one sheet
(docs/method.md §8).

`RimSheet` fits the surface around a hole as a height field over the hole's plane: an algebraic
sphere fitted to the points and normals around the rim (a plane where the rim is flat; exact on
spheres), then a thin-plate spline through what the sphere leaves, so that the sheet bends as
little as the rim allows (the fairing of mesh hole fillers, solved for the whole hole at once).
It fills holes whose front is not one sheet or stops short, and it is what a fill is checked
against: `curtain` tells why a fill is not one sheet continuing its rim's surface (too many
points, folds, points outside the rim's band), `layered` why a featured one is two sheets.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._geometry import Frame, algebraic_sphere, inside_polygon, polygon_area, spaced_subset
from .cloud import knn
from .errors import InvalidInputError
from .front import FRONT_SPACING

Array = NDArray[np.float64]

#: A rim whose surface turns more than this from the hole's plane (degrees) on more than
#: STEEP_SHARE of its band is no height field over the hole: a silhouette, the far side of an
#: occlusion shadow, a thin part's edge.
STEEP_ANGLE = 70.0
STEEP_SHARE = 0.05

#: A fill holds at most this many times the points a sheet of the hole's area needs.
MAX_DENSITY = 1.3

#: New points whose new neighbours within FOLD_REACH spacings turn more than FOLD_ANGLE
#: degrees fold the fill over.
FOLD_ANGLE = 45.0
FOLD_REACH = 2.0

#: New points facing along the hole's normal within LAYER_FACING degrees, one over another
#: LAYER_GAP spacings or more apart, are two layers (`layered`).
LAYER_FACING = 60.0
LAYER_GAP = 2.0

#: A front that leaves more than 1 - MIN_COVERAGE of its hole's outline uncovered stopped
#: short (a large hole on a curved surface): the rim's sheet is tried in its place.
MIN_COVERAGE = 0.9

#: Confidence halves about every CONFIDENCE_REACH · ln 2 spacings from the nearest input point.
CONFIDENCE_REACH = 10.0


@dataclass(frozen=True)
class RimSheet:
    """The height field `h(u, v)` over a hole's plane that the points around its rim predict."""

    frame: Frame
    sphere: Array  #: (5,) algebraic sphere u0 + u·x + u4 |x|² over x = (u, v, h) / scale
    scale: float  #: model units per unit of the sphere's coordinates
    centres: Array  #: (m, 2) the thin-plate spline's centres
    weights: Array  #: (m,) its kernel weights
    affine: Array  #: (3,) its affine part
    disagreement: float  #: rms height of the rim's points off the sheet, model units

    @staticmethod
    def fit(frame: Frame, points: Array, normals: Array, d: float) -> RimSheet | str:
        """The sheet through `points` (around the rim, `normals` signed like the hole's), or
        why there is none."""
        if len(points) < 30:
            return "too few points around the rim to fit a sheet"
        steep = np.abs(normals @ frame.normal) < np.cos(np.radians(STEEP_ANGLE))
        if steep.mean() > STEEP_SHARE:
            return (
                f"the surface around the rim turns more than {STEEP_ANGLE:.0f}° from the hole's plane "
                f"on {100 * steep.mean():.0f} % of it (a silhouette, a shadow or a thin part)"
            )
        uv, h = frame.project(points), (points - frame.origin) @ frame.normal
        local = np.column_stack([uv, h])
        scale = float(np.linalg.norm(uv, axis=1).max())
        turned = np.column_stack([normals @ frame.u, normals @ frame.v, normals @ frame.normal])
        sphere = algebraic_sphere(local / scale, turned)
        residual = h - _sphere_height(sphere, scale, uv)
        # Heights averaged over 2 d discs (scanner noise averages out), one datum per disc: a
        # well-conditioned spline that follows the rim's shape, not its noise.
        flat = np.column_stack([uv, np.zeros(len(uv))])
        neighbours, distances = knn(flat, min(16, len(uv)))
        near = distances <= 2 * d
        total = residual + np.sum(np.where(near, residual[neighbours], 0.0), axis=1)  # knn leaves itself out
        smoothed = total / (1 + near.sum(axis=1))
        keep = spaced_subset(flat, 2 * d)
        try:
            weights, affine = _thin_plate(uv[keep], smoothed[keep], d)
        except InvalidInputError:  # a singular system: the rim's discs on one line
            return "the points around the rim lie along one line"
        sheet = RimSheet(frame, sphere, scale, uv[keep], weights, affine, 0.0)
        return replace(sheet, disagreement=float(np.sqrt(np.mean((h - sheet.height(uv)) ** 2))))

    def height(self, uv: Array) -> Array:
        return _sphere_height(self.sphere, self.scale, uv) + self._spline(uv)

    def points(self, uv: Array) -> tuple[Array, Array]:
        """Points of the sheet over `uv` and their unit normals (signed like the hole's)."""
        h = self.height(uv)
        step = 1e-4 * self.scale
        du = (self.height(uv + [step, 0.0]) - self.height(uv - [step, 0.0])) / (2 * step)
        dv = (self.height(uv + [0.0, step]) - self.height(uv - [0.0, step])) / (2 * step)
        f = self.frame
        points = f.origin + uv[:, :1] * f.u + uv[:, 1:] * f.v + h[:, None] * f.normal
        normals = f.normal - du[:, None] * f.u - dv[:, None] * f.v
        return points, normals / np.linalg.norm(normals, axis=1, keepdims=True)

    def _spline(self, uv: Array) -> Array:
        out = np.empty(len(uv))
        for start in range(0, len(uv), 4096):  # kernel rows a block at a time
            block = uv[start : start + 4096]
            # Summed by einsum, not BLAS: the same bits on any number of BLAS threads.
            out[start : start + 4096] = np.einsum("mn,n->m", _kernel(block, self.centres), self.weights)
        return out + self.affine[0] + uv @ self.affine[1:]


def sheet_fill(sheet: RimSheet, outline: Array, islands: list[Array], known: Array, step: float, room: float):
    """Points of `sheet` inside the hole's `outline` (in its plane), outside its `islands`, as
    dense on the sheet as the front makes them (FRONT_SPACING `step` apart: a lattice of half
    that in the plane, lifted onto the sheet and thinned there, so steep parts are not
    sparser), with at least `room` steps from every `known` point."""
    fine = FRONT_SPACING * step / 2
    rise = fine * np.sqrt(3) / 2
    low, high = outline.min(axis=0), outline.max(axis=0)
    # Rows through the frame's origin, every other one shifted: a lattice symmetric about the
    # frame's first axis, the same points whichever way the hole's normal (and so the second
    # axis) points.
    rows = []
    for row in range(int(np.floor(low[1] / rise)), int(np.ceil(high[1] / rise)) + 1):
        shift = (row % 2) * fine / 2
        x = shift + fine * np.arange(np.floor((low[0] - shift) / fine), np.ceil((high[0] - shift) / fine) + 1)
        rows.append(np.column_stack([x, np.full(len(x), row * rise)]))
    lattice = np.vstack(rows)
    inside = _in_hole(lattice, outline, islands)
    if not inside.any():
        return np.empty((0, 3)), np.empty((0, 3))
    points, normals = sheet.points(lattice[inside])
    if len(known):
        clear = knn(known, 1, points)[1][:, 0] >= room * FRONT_SPACING * step
        points, normals = points[clear], normals[clear]
    if len(points) == 0:
        return points, normals
    # Thinned nearest the hole's centre first: an order of the points, not of the lattice's rows.
    by_reach = np.lexsort((*points.T[::-1], np.linalg.norm(points - sheet.frame.origin, axis=1)))
    points, normals = points[by_reach], normals[by_reach]
    kept = spaced_subset(points, FRONT_SPACING * step)
    return points[kept], normals[kept]


def curtain(
    points: Array,
    normals: Array,
    outline: Array,
    rim_normals: Array,
    frame: Frame,
    rim_heights: Array,
    step: float,
    d: float,
) -> str | None:
    """Why `points` are not one sheet continuing the rim's surface, or None: more points than
    MAX_DENSITY times a sheet of the hole's area needs, a fold (new neighbours within FOLD_REACH d
    turning more than FOLD_ANGLE), or points outside the band of heights the rim spans plus
    the bulge its normals predict."""
    if len(points) == 0:
        return None
    too_many = crowded(len(points), outline, rim_normals, frame, step)
    if too_many is not None:
        return too_many
    if len(points) > 1:
        neighbours, distances = knn(points, min(8, len(points) - 1))
        near = distances <= FOLD_REACH * d
        turn = np.abs(np.einsum("ij,ikj->ik", normals, normals[neighbours]))
        folded = near & (turn < np.cos(np.radians(FOLD_ANGLE)))
        if folded.any():
            count = int(folded.any(axis=1).sum())
            return f"the fill folds: {count} new points turn more than {FOLD_ANGLE:.0f}° from a neighbour"
    tilt = _tilt(rim_normals, frame)
    radius = float(np.linalg.norm(outline, axis=1).max())
    bulge = 0.5 * radius * float(np.max(np.sqrt(1 - tilt**2) / tilt))
    allowance = 2 * d + bulge
    heights = (points - frame.origin) @ frame.normal
    if heights.min() < rim_heights.min() - allowance or heights.max() > rim_heights.max() + allowance:
        beyond = max(rim_heights.min() - heights.min(), heights.max() - rim_heights.max())
        return f"new points reach {beyond / d:.1f} d beyond the rim's band (allowed {allowance / d:.1f} d)"
    return None


def crowded(
    count: int, outline: Array, rim_normals: Array, frame: Frame, step: float, least_area: float = 0.0
) -> str | None:
    """Why `count` new points are more than one sheet over the hole's `outline` can hold
    (MAX_DENSITY times the points its area needs at `step`), or None. The area is the
    outline's in the hole's plane over the mean cosine of the rim's normals to it (the slope
    makes a sheet larger than its shadow, and so do the faces of an edge or a corner), and
    at least `least_area`."""
    area = max(polygon_area(outline) / float(np.mean(_tilt(rim_normals, frame))), least_area)
    need = area / step**2
    if count > MAX_DENSITY * need + 3:
        return f"{count} new points where a sheet of the hole's area needs about {need:.0f}"
    return None


def layered(points: Array, normals: Array, frame: Frame, step: float, d: float) -> str | None:
    """Why `points` (`normals` of either sign) lie in more than one layer, or None: points
    facing along the hole's normal (within LAYER_FACING) with another such point within half
    a `step` of them in the hole's plane, LAYER_GAP spacings or more above or below it. A
    wall's points (normals across the hole's plane) stack as they should; so do the two sides
    of a thin part, which the points around such a hole show too."""
    facing = np.flatnonzero(np.abs(normals @ frame.normal) >= np.cos(np.radians(LAYER_FACING)))
    if len(facing) < 2:
        return None
    flat = np.column_stack([frame.project(points[facing]), np.zeros(len(facing))])
    neighbours, distances = knn(flat, min(8, len(facing) - 1))
    heights = (points[facing] - frame.origin) @ frame.normal
    apart = np.abs(heights[:, None] - heights[neighbours]) >= LAYER_GAP * d
    over = ((distances <= 0.5 * step) & apart).any(axis=1)
    count = int(np.count_nonzero(over))
    if count > 2:
        return f"two layers: {count} points lie over others, {LAYER_GAP:.0f} d or more apart"
    return None


def _tilt(rim_normals: Array, frame: Frame) -> Array:
    """The cosines of the rim's normals to the hole's plane, at least 0.2."""
    return np.abs(rim_normals @ frame.normal).clip(0.2, 1.0)


def covered_share(points: Array, outline: Array, islands: list[Array], frame: Frame, step: float) -> float:
    """The share of the hole's outline (in its plane, outside its `islands`) within 1.5 `step`
    of a point of `points` (the fill and the points around the hole) seen in that plane."""
    low, high = outline.min(axis=0), outline.max(axis=0)
    u, v = np.meshgrid(np.arange(low[0], high[0], step), np.arange(low[1], high[1], step))
    lattice = np.column_stack([u.ravel(), v.ravel()])
    inside = _in_hole(lattice, outline, islands)
    if not inside.any():
        return 1.0
    if len(points) == 0:
        return 0.0
    flat = np.column_stack([frame.project(points), np.zeros(len(points))])
    targets = np.column_stack([lattice[inside], np.zeros(int(inside.sum()))])
    return float(np.mean(knn(flat, 1, targets)[1][:, 0] <= 1.5 * step))


def _in_hole(lattice: Array, outline: Array, islands: list[Array]) -> NDArray[np.bool_]:
    """Which points of `lattice` (in the hole's plane) lie inside `outline` and outside every island."""
    inside = inside_polygon(outline, lattice)
    for island in islands:
        inside &= ~inside_polygon(island, lattice)
    return inside


def confidence_near(points: Array, known: Array, d: float) -> Array:
    """How far each new point can be trusted for its distance from the input: 1 at a known
    point, falling by e every CONFIDENCE_REACH spacings."""
    if len(points) == 0 or len(known) == 0:
        return np.ones(len(points))
    return np.exp(-knn(known, 1, points)[1][:, 0] / (CONFIDENCE_REACH * d))


def _sphere_height(sphere: Array, scale: float, uv: Array) -> Array:
    """Where an algebraic `sphere` (over coordinates divided by `scale`) crosses the line along
    the hole's normal over `uv`: the root nearer the plane (the touching point where the line
    misses the sphere)."""
    x = uv / scale
    u0, a, b, c, u4 = sphere
    constant = u0 + x @ np.array([a, b]) + u4 * np.sum(x**2, axis=1)
    root = np.sqrt(np.maximum(c * c - 4 * u4 * constant, 0.0))
    denominator = c + np.copysign(root, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        near = np.where(np.abs(denominator) > 1e-12, -2 * constant / denominator, -c / (2 * u4))
    return scale * near


def _kernel(a: Array, b: Array) -> Array:
    r2 = np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r2 > 0, 0.5 * r2 * np.log(r2), 0.0)  # r² log r


def _thin_plate(centres: Array, values: Array, d: float) -> tuple[Array, Array]:
    """Weights and affine part of the thin-plate spline through `values` at `centres`."""
    n = len(centres)
    system = np.zeros((n + 3, n + 3))
    system[:n, :n] = _kernel(centres, centres) + 1e-9 * d**2 * np.eye(n)  # conditioning only
    system[:n, n] = 1.0
    system[:n, n + 1 :] = centres
    system[n, :n] = 1.0
    system[n + 1 :, :n] = centres.T
    # Solved in Rust: the same bits on any number of threads (a LAPACK solve's blocking
    # follows its thread count).
    solution = _core.solve_dense(system, np.concatenate([values, np.zeros(3)]))
    return solution[:n], solution[n:]
