"""Fill the holes of a cloud with new points on the surface (SPEC §6–8, the paper's §5–6).

For every hole:

1. **Feature curves** (featured holes): the sharp edges that run into the hole are matched in
   pairs by their end tangents (or, three of them, meet at a recovered corner), and the
   missing part of each is rebuilt as a cubic Hermite curve between the ends, sampled at the
   spacing ``d`` (:func:`reconstruct_features`).
2. **Sub-holes**: the rebuilt curves split the hole, in its plane, into one region per face;
   each region is filled from the points of its own face only, so faces are never blended
   across an edge.
3. **Plane-guided filling** (:func:`fill_hole`): a square lattice of spacing ``d`` covers the
   region. Its points are placed ring by ring from the rim inwards: each is first put on the
   tangent plane of the nearest known point, then moved to the peak of surface saliency along
   that point's normal, found from seven imaginary points ``d`` apart (dense votes, quadratic
   fit). Each ring votes for the next. Growing inwards is what lets large holes (radius up to
   20 d and beyond) fill to the centre: the paper's single pass only reaches ``3σ`` from the rim.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from .core import eigh3, knn
from ._geometry import signed_like, spaced_subset, tangent_axes
from .detect import Detection, Hole, _Frame, _inside, detect_holes
from .voting import TensorField, vote, vote_at

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: Imaginary points along the search direction (the paper's Eq. 13): offsets -3d .. 3d.
SEARCH_OFFSETS = np.arange(-3, 4, dtype=np.float64)
#: The quadric's curvature terms must explain this much more than a plane (the F statistic of
#: the three extra terms; its 0.1 % critical value for 3 and 58 degrees of freedom is about 6).
QUADRIC_F = 10.0


@dataclass(frozen=True, eq=False)
class FilledHole:
    """A hole and the points that filled it."""

    hole: Hole
    new_points: Indices  #: indices (into FillResult.points) of the points added for this hole
    feature_points: Indices  #: the subset of new_points on rebuilt edges and corners


@dataclass(frozen=True, eq=False)
class FillResult:
    """The input points, unchanged and in order, followed by the new ones."""

    points: Array  #: (n + m, 3)
    normals: Array  #: (n + m, 3) unit normals, oriented per hole (input points: voted normals)
    is_filled: NDArray[np.bool_]  #: (n + m,) True for new points
    confidence: Array  #: (n + m,) 1 for input points; normalised surface saliency of new ones
    holes: list[FilledHole]
    detection: Detection
    field: TensorField

    @property
    def new_points(self) -> Array:
        return self.points[self.is_filled]


def fill_holes(
    points: Any,
    normals: Any = None,
    *,
    sigma: float | None = None,
    fill_unclosed: bool = False,
    max_hole_radius: float | None = None,
    progress: bool = False,
    workers: int | None = None,
) -> FillResult:
    """Find every hole of a cloud and fill it (the whole pipeline in one call).

    Parameters
    ----------
    points : (n, 3) array-like, model units
    normals : (n, 3) array-like, optional known normals (any sign); voted otherwise
    sigma : voting scale in model units (default 2.8 d)
    fill_unclosed : also fill notches cut into the scan's border (left alone by default)
    max_hole_radius : leave holes larger than this (model units) unfilled
    progress : show a progress bar on stderr, one step per hole
    """
    cloud = _validate.points(points, min_count=17)
    given = None if normals is None else _validate.normals(normals, len(cloud))
    chosen = None if sigma is None else _validate.positive(sigma, "sigma")
    limit = None if max_hole_radius is None else _validate.positive(max_hole_radius, "max_hole_radius")
    field = vote(cloud, sigma=chosen, normals=given, workers=workers, stick_field=True)
    detection = detect_holes(cloud, field, workers=workers)
    known_normals = field.normals.copy()
    all_points, all_normals, all_confidence = [cloud], [known_normals], [np.ones(len(cloud))]
    filled, count = [], len(cloud)
    for number, hole in enumerate(detection.holes):
        if (hole.kind == "unclosed" and not fill_unclosed) or (limit is not None and hole.radius > limit):
            filled.append(FilledHole(hole, np.empty(0, np.int64), np.empty(0, np.int64)))
            if progress:
                _show_progress(number + 1, len(detection.holes), f"{hole.kind}, left unfilled", 0)
            continue
        added, added_normals, confidence, on_features = fill_hole(cloud, hole, detection, workers=workers)
        indices = np.arange(count, count + len(added))
        filled.append(FilledHole(hole, indices, indices[on_features]))
        all_points.append(added)
        all_normals.append(added_normals)
        all_confidence.append(confidence)
        count += len(added)
        if progress:
            _show_progress(number + 1, len(detection.holes), hole.kind, len(added))
    merged = np.vstack(all_points)
    is_filled = np.zeros(len(merged), dtype=bool)
    is_filled[len(cloud):] = True
    return FillResult(
        merged, np.vstack(all_normals), is_filled, np.concatenate(all_confidence), filled, detection, field
    )


def _show_progress(done: int, total: int, kind: str, added: int) -> None:
    """A progress bar on stderr (redrawn in place on a terminal, one line per hole otherwise)."""
    width = 30
    filled = width * done // max(total, 1)
    text = f"filling holes [{'#' * filled}{'.' * (width - filled)}] {done}/{total} ({kind}, {added} points)"
    if sys.stderr.isatty():
        print("\r" + text.ljust(80), end="\n" if done == total else "", file=sys.stderr, flush=True)
    else:
        print(text, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- feature curves


@dataclass(frozen=True)
class FeatureCurve:
    """The sharp edges rebuilt inside a hole: new points, and the polylines that split it."""

    pieces: list[Array]  #: new points of each rebuilt edge
    heads: list[Array]  #: the existing edge leading into each piece
    tails: list[Array]  #: what follows each piece: the existing edge beyond it, or the corner
    corner: Array | None  #: (3,) the recovered corner, if the edges meet at one

    @property
    def polylines(self) -> list[Array]:
        """Each edge's polyline through the hole, its existing parts included."""
        return [np.vstack([h, p, t]) for h, p, t in zip(self.heads, self.pieces, self.tails)]

    def with_pieces(self, pieces: list[Array], corner: Array | None) -> FeatureCurve:
        tails = self.tails if corner is None else [corner[None] for _ in pieces]
        return FeatureCurve(pieces, self.heads, tails, corner)

    def reordered(self, order: Any) -> FeatureCurve:
        pick = [int(i) for i in order]
        return FeatureCurve([self.pieces[i] for i in pick], [self.heads[i] for i in pick],
                            [self.tails[i] for i in pick], self.corner)

    @property
    def new_points(self) -> Array:
        """(m, 3) every new point on the edges, and the corner."""
        corner = [] if self.corner is None else [self.corner[None]]
        return np.vstack(self.pieces + corner)

    def bounding(self, side: int) -> Array:
        """The new points on the edges that bound face `side` (see :func:`_sides`): at a corner
        the two legs either side of the sector and the corner; otherwise every edge."""
        if self.corner is None:
            return self.new_points
        legs = [self.pieces[(side - 1) % len(self.pieces)], self.pieces[side % len(self.pieces)]]
        return np.vstack([*legs, self.corner[None]])


@dataclass(frozen=True)
class _FeatureEnd:
    """Where a sharp edge enters a hole: a point on the edge's line and the way into the hole."""

    position: Array
    tangent: Array
    approach: Array  #: the set's points leading to the end, ordered towards it


def _feature_end(
    cloud: Array, members: Indices, end: int, hole: Hole, detection: Detection
) -> _FeatureEnd:
    """Where an edge enters the hole: the line where the two faces beside it meet.

    The thinned edge points themselves drift off the true edge near a rim (the field there is
    one-sided), so the line is rebuilt from the faces: the non-feature, non-boundary points
    within 3σ of the end are split in two by their normals (2-means on unoriented normals),
    a plane is fitted to each, and the planes are intersected. Where that is ill posed (faces
    nearly parallel, one face missing) the line is fitted to the edge points instead.
    """
    field, d = detection.field, detection.boundary.spacing
    approx = cloud[end]
    clean = members[~detection.boundary.mask[members]]
    clean = clean if len(clean) >= 3 else members
    closest = clean[np.argsort(np.linalg.norm(cloud[clean] - approx, axis=1), kind="stable")[:8]]
    centre = cloud[closest].mean(axis=0)
    fitted = (centre, np.linalg.eigh(np.cov((cloud[closest] - centre).T))[1][:, 2])
    near = np.flatnonzero(np.linalg.norm(cloud - approx, axis=1) <= 2 * field.sigma)
    # Only the faces behind the end, seen from the hole: across the hole there may be a third
    # face (a corner hole).
    behind = (cloud[near] - approx) @ (approx - hole.centroid) >= 0
    near = near[behind & ~detection.features.mask[near] & ~detection.boundary.mask[near]]
    line = _face_intersection(cloud[near], field.normals[near], approx) if len(near) >= 6 else None
    # Trust the faces' line only where it agrees with the edge points (on curved faces a plane
    # fit is poor): within 20° of their direction and 1.5 d of the end.
    if line is None or abs(line[1] @ fitted[1]) < np.cos(np.radians(20.0)) or _off_line(approx, line) > 1.5 * d:
        line = fitted
    origin, tangent = line
    if tangent @ (hole.centroid - approx) < 0:
        tangent = -tangent
    # The end: the set point near the end (within 3σ) farthest into the hole, dropped onto
    # the line; the line is only good near the end (the edge may curve further away).
    local = members[np.linalg.norm(cloud[members] - approx, axis=1) <= 3 * field.sigma]
    local = local[~detection.boundary.mask[local]] if np.count_nonzero(~detection.boundary.mask[local]) >= 3 else local
    along = (cloud[local] - origin) @ tangent
    position = origin + along.max() * tangent
    # The edge as found, towards the end (raw points: on a curved edge the line is only a
    # tangent), finished by the end itself.
    approach = _without_kinks(np.vstack([cloud[local][np.argsort(along)][:-1], position[None]]), d)
    return _FeatureEnd(position, tangent, approach)


def _without_kinks(chain: Array, d: float) -> Array:
    """`chain` without points that stand off the line through their two neighbours by more than
    d/2 (the thinned edge keeps the odd point of the next row; a straight or gently curved
    edge has none). The ends stay."""
    chain = chain.copy()
    while len(chain) >= 3:
        a, b, c = chain[:-2], chain[1:-1], chain[2:]
        direction = c - a
        length = np.linalg.norm(direction, axis=1, keepdims=True)
        direction = direction / np.where(length > 0, length, 1.0)
        offset = b - a
        off = np.linalg.norm(offset - np.sum(offset * direction, axis=1, keepdims=True) * direction, axis=1)
        worst = int(np.argmax(off))
        if off[worst] <= 0.5 * d:
            break
        chain = np.delete(chain, worst + 1, axis=0)
    return chain


def _off_line(point: Array, line: tuple[Array, Array]) -> float:
    offset = point - line[0]
    return float(np.linalg.norm(offset - (offset @ line[1]) * line[1]))


def _face_intersection(points: Array, normals: Array, near: Array) -> tuple[Array, Array] | None:
    """The line where the two faces of `points` meet (faces told apart by their normals)."""
    outer = np.abs(normals @ normals.T)
    i, j = np.unravel_index(np.argmin(outer), outer.shape)
    centres = normals[[i, j]]
    for _ in range(10):
        labels = np.argmax(np.abs(normals @ centres.T), axis=1)
        if np.bincount(labels, minlength=2).min() < 3:
            return None
        updated = []
        for side in (0, 1):
            group = normals[labels == side]
            updated.append(np.linalg.eigh(group.T @ group)[1][:, 2])
        centres = np.array(updated)
    planes = []
    for side in (0, 1):
        group = points[labels == side]
        centre = group.mean(axis=0)
        planes.append((centre, np.linalg.eigh(np.cov((group - centre).T))[1][:, 0]))
    (c1, n1), (c2, n2) = planes
    direction = np.cross(n1, n2)
    if np.linalg.norm(direction) < np.sin(np.radians(15.0)):  # faces nearly parallel: no edge
        return None
    direction /= np.linalg.norm(direction)
    # The point of the line nearest `near`: on both planes, and level with `near` along the line.
    system = np.array([n1, n2, direction])
    origin = np.linalg.solve(system, [n1 @ c1, n2 @ c2, direction @ near])
    return origin, direction


def _edge_between(a: _FeatureEnd, b: _FeatureEnd, spacing: float) -> Array:
    """Points on the missing stretch of edge between two matched ends, `spacing` apart.

    A cubic (in chord length) fitted by least squares to the edge points leading to both ends
    follows a curved edge; where both ends lie on one line (within 10° and 1 d) the chord
    between them; with fewer than 4 points on a side, the Hermite curve of the end tangents. (The end tangents of a curved edge are 20° or more off; measured on the demo's
    cap-fillet edge the Hermite curve bulged 1 d off the edge.)"""
    offset = b.position - a.position
    lateral = np.linalg.norm(offset - (offset @ a.tangent) * a.tangent)
    straight = -a.tangent @ b.tangent >= np.cos(np.radians(10.0)) and lateral <= spacing
    if straight:
        # The chord: the ends lie on the faces' intersection, their tangents only to a degree
        # or two under noise, and a Hermite curve through tangents 2° off bulges L·θ/4 (0.08 d
        # across 16 d, measured with 0.01 d noise).
        chord = offset / np.linalg.norm(offset)
        return _hermite(a.position, chord, b.position, chord, spacing)  # equal unit tangents: a line
    if len(a.approach) < 4 or len(b.approach) < 4:
        return _hermite(a.position, a.tangent, b.position, -b.tangent, spacing)
    path = np.vstack([a.approach[-8:], b.approach[-8:][::-1]])
    t = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    t_a, t_b = t[min(len(a.approach), 8) - 1], t[min(len(a.approach), 8)]
    scale = t[-1] or 1.0
    design = np.vander(t / scale, 4)
    coefficients = np.linalg.lstsq(design, path, rcond=None)[0]
    count = max(int(round((t_b - t_a) / spacing)), 1)
    samples = t_a + (t_b - t_a) * np.arange(1, count) / count
    return np.vander(samples / scale, 4) @ coefficients


def _hermite(a: Array, ta: Array, b: Array, tb: Array, spacing: float) -> Array:
    """Points of the cubic Hermite curve from a (tangent ta) to b (arriving along tb), about
    `spacing` apart, ends excluded."""
    length = float(np.linalg.norm(b - a))
    count = max(int(round(length / spacing)), 1)
    u = (np.arange(1, count) / count)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * a + h10 * length * ta + h01 * b + h11 * length * tb


def reconstruct_features(cloud: Array, hole: Hole, detection: Detection) -> FeatureCurve | None:
    """Rebuild the sharp edges (and corner) missing inside a featured hole (SPEC §6).

    Ends are paired when each one's tangent points at the other within 30° and the lateral
    offsets are small (tangent projection); three or more unpaired ends whose tangent lines
    nearly meet recover a corner (least-squares meeting point), joined to each end.
    """
    if len(hole.feature_ends) < 2:
        return None
    d = detection.boundary.spacing
    ends = [
        _feature_end(cloud, next(s for s in detection.features.sets if end in s), int(end), hole, detection)
        for end in hole.feature_ends
    ]
    # Two ends only: they can only be each other's; allow 60° and any lateral offset, so that
    # a curved edge matches (its end tangents are 20-50° off the chord).
    limit = np.cos(np.radians(60.0 if len(ends) == 2 else 30.0))
    pairs = []
    for i, a in enumerate(ends):
        for j in range(i + 1, len(ends)):
            b = ends[j]
            offset = b.position - a.position
            length = float(np.linalg.norm(offset))
            u = offset / length
            if a.tangent @ u < limit or -b.tangent @ u < limit:
                continue
            lateral = max(np.linalg.norm(offset - (offset @ a.tangent) * a.tangent),
                          np.linalg.norm(offset - (offset @ b.tangent) * b.tangent))
            if lateral > max(2 * d, 0.25 * length) and len(ends) > 2:
                continue
            score = 2 * lateral / length + (1 - a.tangent @ u) + (1 + b.tangent @ u)
            pairs.append((score, i, j))
    matched: set[int] = set()
    pieces, heads, tails = [], [], []
    for _, i, j in sorted(pairs):
        if i in matched or j in matched:
            continue
        matched.update((i, j))
        a, b = ends[i], ends[j]
        middle = _edge_between(a, b, d)
        pieces.append(np.vstack([a.position, middle, b.position]))
        heads.append(a.approach[:-1])
        tails.append(b.approach[::-1][1:])
    corner = None
    rest = [ends[i] for i in range(len(ends)) if i not in matched]
    if len(rest) >= 3:
        corner = _corner(rest, hole, d)
        if corner is not None:
            if pieces:  # a corner together with a paired edge: not handled, fill as one face
                return None
            for e in rest:
                leg = _hermite(e.position, e.tangent, corner, e.tangent, d)
                pieces.append(np.vstack([e.position, leg]))
                heads.append(e.approach[:-1])
                tails.append(corner[None])
    if not pieces:
        return None
    return FeatureCurve(pieces, heads, tails, corner)


def _corner(ends: list[_FeatureEnd], hole: Hole, d: float) -> Array | None:
    """The point nearest all the ends' tangent lines, if they nearly meet inside the hole."""
    system, right = np.zeros((3, 3)), np.zeros(3)
    for e in ends:
        across = np.eye(3) - np.outer(e.tangent, e.tangent)
        system += across
        right += across @ e.position
    corner = np.linalg.solve(system, right)
    for e in ends:
        offset = corner - e.position
        if np.linalg.norm(offset - (offset @ e.tangent) * e.tangent) > max(2 * d, 0.2 * hole.radius):
            return None
    if np.linalg.norm(corner - hole.centroid) > 1.5 * hole.radius:
        return None
    return corner


# --------------------------------------------------------------------------- filling


def fill_hole(
    cloud: Array, hole: Hole, detection: Detection, *, surface: str = "quadric", workers: int | None = None
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """New points for one hole: `(points, normals, confidence, on_feature)`.

    Featured holes get their edges rebuilt first and are filled face by face (sub-holes).
    `surface` picks how a new point finds the surface along its normal: ``"quadric"`` (a
    weighted quadric fit to the known points near it; default) or ``"voting"`` (the peak of
    normalised surface saliency of dense votes, the paper's plane-guided search).
    """
    if surface not in ("quadric", "voting"):
        raise ValueError(f"surface must be 'quadric' or 'voting', got {surface!r}")
    field = detection.field
    d, sigma = field.spacing, field.sigma
    frame = _Frame(hole.centroid, hole.normal, *tangent_axes(hole.normal))
    # The surface around the hole: points within 3σ of its rim (not of its centroid, which on
    # a deep hole would also take in the far side of the object).
    rims = np.concatenate([hole.boundary, *hole.islands])
    reach = np.linalg.norm(cloud[rims] - hole.centroid, axis=1).max() + 3 * sigma
    # A superset of the points around the hole and of their neighbours within 3 d, so that no
    # search below needs the whole cloud.
    nearby = np.flatnonzero(np.linalg.norm(cloud - hole.centroid, axis=1) <= reach + 3 * d)
    around = nearby[knn(cloud[rims], 1, cloud[nearby])[1][:, 0] <= 3 * sigma]
    strength = _surface_share(field.eigenvalues[around])
    curve = reconstruct_features(cloud, hole, detection) if hole.featured else None
    if curve is not None and curve.corner is not None:
        curve = curve.reordered(np.argsort(_leg_angles(frame, curve)))
    region = _Region(frame, frame.project(cloud[hole.boundary]), [frame.project(cloud[i]) for i in hole.islands],
                     hole.centroid, hole.radius, curve)
    step = _sample_spacing(cloud[nearby], cloud[around], d)

    if curve is None:
        sides, side_count, curve_points = np.zeros(len(around), dtype=np.int64), 1, np.empty((0, 3))
    else:
        sides, side_count = _sides(frame, curve, cloud[around])
        curve_points = np.empty((0, 3))  # set once the curve is refined below
    is_feature = detection.features.mask[around]
    on_rim = np.isin(around, rims)

    def faces_of(sides: Indices) -> list[tuple[NDArray[np.bool_], Array, Array, Array]]:
        """Each face's points (mask into `around`, positions, oriented normals, strengths)."""
        faces = []
        for side in range(side_count):
            own = (sides == side) & ~is_feature
            faces.append((own, cloud[around[own]], signed_like(field.normals[around[own]], hole.normal),
                          strength[own]))
        return faces

    faces = faces_of(sides)
    if curve is not None:
        # Refine the edges on the faces as split by the first guess, then split again.
        curve = _refine_curve(curve, faces, step, workers)
        curve_points = curve.new_points[knn(cloud, 1, curve.new_points)[1][:, 0] >= 0.7 * step]
        faces = faces_of(_sides(frame, curve, cloud[around])[0])

    results = []
    for side, (own, seeds, seed_normals, seed_strength) in enumerate(faces):
        if len(seeds) < 3:
            continue
        front = cloud[around[own & on_rim]]
        front_normals = signed_like(field.normals[around[own & on_rim]], hole.normal)
        if curve is not None:
            edge = curve.bounding(side)
            edge_normals = seed_normals[knn(seeds, 1, edge)[0][:, 0]]  # the face's normal beside it
            seeds, seed_normals = np.vstack([seeds, edge]), np.vstack([seed_normals, edge_normals])
            seed_strength = np.concatenate([seed_strength, np.ones(len(edge))])
            front, front_normals = np.vstack([front, edge]), np.vstack([front_normals, edge_normals])
        known = _KnownSurface(np.vstack([cloud[around], curve_points]), seeds, seed_normals, seed_strength)
        results.append(_advance(front, front_normals, known, region, side, step, sigma, surface, workers))
    if curve is not None:
        feature_normals = np.tile(hole.normal, (len(curve_points), 1))
        results.append((curve_points, feature_normals, np.ones(len(curve_points)), np.ones(len(curve_points), bool)))
    if not results:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool)
    points, normals, confidence, on_feature = (np.concatenate(parts) for parts in zip(*results))
    return points, normals, confidence, on_feature


def _refine_curve(curve: FeatureCurve, faces: list, step: float, workers: int | None = None) -> FeatureCurve:
    """Rebuilt edge points moved onto the edge: projected in turn onto the surfaces (quadric
    fits) of the faces that meet there, which converges to where the faces intersect. The
    Hermite curve between the ends only follows the edge as well as the end tangents allow;
    measured on the demo's curved edge (a cap meeting a fillet of radius 10 d) its points
    sat up to 0.6 d off before this step."""
    def faces_near(points: Array) -> list[int]:
        near = []
        for side, (_, seeds, _, _) in enumerate(faces):
            if len(seeds) >= 6 and knn(seeds, 1, points)[1][:, 0].min() <= 3 * step:
                near.append(side)
        return near

    def project(points: Array, sides: list[int]) -> Array:
        # Planes where the curvature is not significant: under noise a quadric fitted at the
        # rim bends across the hole (measured: a straight edge through a hole of 8 d with
        # 0.01 d noise came out 0.107 d off with quadrics, 0.026 d with the choice; Fandisk
        # hole III, noise-free, stays at 0.001 d, where planes alone gave 0.034 d).
        for _ in range(8):
            for side in sides:
                _, seeds, normals, strength = faces[side]
                direction = normals[knn(seeds, 1, points)[0][:, 0]]
                points = _quadric_height(points, direction, seeds, strength, step, select=True, workers=workers)
        return points

    pieces = []
    for piece in curve.pieces:
        sides = faces_near(piece)
        pieces.append(project(piece, sides) if len(sides) == 2 else piece)
    corner = curve.corner
    if corner is not None:
        sides = faces_near(corner[None])
        if len(sides) >= 3:
            corner = project(corner[None], sides)[0]
    return curve.with_pieces(pieces, corner)


@dataclass(frozen=True)
class _Region:
    """Where new points of a hole may go: inside the hole's outline (in its plane), outside its
    islands, near its centroid, and on the right face of a featured hole."""

    frame: _Frame
    outline: Array
    islands: list[Array]
    centroid: Array
    radius: float
    curve: FeatureCurve | None

    def holds(self, points: Array, side: int, step: float) -> NDArray[np.bool_]:
        flat = self.frame.project(points)
        inside = _inside(self.outline, flat)
        for island in self.islands:
            inside &= ~_inside(island, flat)
        inside &= np.linalg.norm(points - self.centroid, axis=1) <= self.radius + step
        if self.curve is not None:
            inside &= _sides(self.frame, self.curve, points)[0] == side
        return inside


@dataclass
class _KnownSurface:
    """The points a face of a hole is filled from: every point near the hole (for spacing
    checks) and, as voters, the face's own points with their normals and stick strengths."""

    everything: Array
    voters: Array
    normals: Array
    strength: Array

    def add(self, points: Array, normals: Array, strength: Array) -> None:
        self.everything = np.vstack([self.everything, points])
        self.voters = np.vstack([self.voters, points])
        self.normals = np.vstack([self.normals, normals])
        self.strength = np.concatenate([self.strength, strength])


#: Directions stepped from every front point, in its tangent plane (a hexagonal pattern).
_STEPS = np.radians(np.arange(0, 360, 60))


def _advance(
    front: Array, front_normals: Array, known: _KnownSurface, region: _Region, side: int, step: float,
    sigma: float, surface: str, workers: int | None,
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """Grow new points into the hole from its rim, front by front (an advancing front).

    Every front point proposes six points one hexagon spacing away in its tangent plane; each
    proposal is moved onto the surface along that normal, kept if it lies in the region and
    no known point is nearer than 0.75 spacings, and thinned against the other proposals. The
    kept points vote for the next front. The front follows the surface, so deep holes on
    curved surfaces fill as well as flat ones.
    """
    # Measured: proposals one `step` apart, thinned at 0.75 of it, give 0.8-0.9 of the density
    # around the hole and leave gaps at rims; 0.92 of it gives about the same density.
    spacing = 0.92 * step
    placed, placed_normals, placed_confidence = [], [], []
    for _ in range(int(4 * region.radius / spacing) + 8):  # bounded; stops when the front dies
        if len(front) == 0:
            break
        a, b = tangent_axes(front_normals)
        offsets = np.cos(_STEPS)[None, :, None] * a[:, None, :] + np.sin(_STEPS)[None, :, None] * b[:, None, :]
        guess = (front[:, None, :] + spacing * offsets).reshape(-1, 3)
        search = np.repeat(front_normals, len(_STEPS), axis=0)
        keep = region.holds(guess, side, spacing) & (knn(known.everything, 1, guess)[1][:, 0] >= 0.75 * spacing)
        guess, search = guess[keep], search[keep]
        if len(guess) == 0:
            break
        if surface == "voting":
            points = _saliency_peak(guess, search, known.voters, known.normals, known.strength, sigma,
                                    spacing, workers)
        else:
            points = _quadric_height(guess, search, known.voters, known.strength, spacing, workers=workers)
        fresh = region.holds(points, side, spacing) & (knn(known.everything, 1, points)[1][:, 0] >= 0.75 * spacing)
        points, search = points[fresh], search[fresh]
        kept = spaced_subset(points, 0.75 * spacing)
        points, search = points[kept], search[kept]
        if len(points) == 0:
            break
        normals, confidence = _voted_normals(points, search, known.voters, known.normals, known.strength,
                                             sigma, workers)
        known.add(points, normals, confidence)
        placed.append(points)
        placed_normals.append(normals)
        placed_confidence.append(confidence)
        front, front_normals = points, normals
    if not placed:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool)
    points = np.vstack(placed)
    return points, np.vstack(placed_normals), np.concatenate(placed_confidence), np.zeros(len(points), bool)


def _surface_share(eigenvalues: Array) -> Array:
    """``(λ1 − λ2)/λ1`` of each row of descending eigenvalues (0 where there is no vote): how
    surely a point lies on a smooth surface (SPEC §8's stick strength)."""
    values = np.maximum(eigenvalues, 0.0)
    return (values[:, 0] - values[:, 1]) / np.where(values[:, 0] > 0, values[:, 0], 1.0)


def _stick_tokens(normals: Array, strength: Array) -> Array:
    """(n, 3, 3) stick tokens ``s n nᵀ``."""
    return normals[:, :, None] * normals[:, None, :] * strength[:, None, None]


def _sides(frame: _Frame, curve: FeatureCurve, points: Array) -> tuple[Indices, int]:
    """Which face each point belongs to: the region of the hole's plane, cut by the rebuilt
    edges, that holds its projection (SPEC §7). Returns labels and their count."""
    flat = frame.project(points)
    if curve.corner is not None:
        # Sectors around the corner, between the directions of the edges leaving it.
        # Legs are ordered by angle (reconstruct_features sorts them), so sector m lies
        # between legs m - 1 and m.
        centre = frame.project(curve.corner[None])[0]
        bounds = np.array(_leg_angles(frame, curve))
        angles = np.arctan2(flat[:, 1] - centre[1], flat[:, 0] - centre[0])
        labels = np.searchsorted(bounds, angles) % len(bounds)
        return labels.astype(np.int64), len(bounds)
    labels = np.zeros(len(points), dtype=np.int64)
    for bit, line in enumerate(curve.polylines):
        path = frame.project(line)
        nearest = knn(_lifted(path), 1, _lifted(flat))[0][:, 0]
        segment_start = np.clip(nearest, 0, len(path) - 2)
        tangent = path[segment_start + 1] - path[segment_start]
        offset = flat - path[nearest]
        cross = tangent[:, 0] * offset[:, 1] - tangent[:, 1] * offset[:, 0]
        labels |= (cross > 0).astype(np.int64) << bit
    return labels, 2 ** len(curve.polylines)


def _leg_angles(frame: _Frame, curve: FeatureCurve) -> list[float]:
    """Angle, in the hole's plane about the corner, of each leg's far end."""
    assert curve.corner is not None
    centre = frame.project(curve.corner[None])[0]
    far = [frame.project(line[:1])[0] - centre for line in curve.polylines]
    return [float(np.arctan2(v[1], v[0])) for v in far]


def _lifted(flat: Array) -> Array:
    """(m, 2) plane coordinates as (m, 3) points with z = 0, for the 3-D neighbour search."""
    return np.column_stack([flat, np.zeros(len(flat))])


def _sample_spacing(nearby: Array, around: Array, d: float) -> float:
    """The spacing of new points that matches the density around the hole: the square root of
    the area per point, counted within 3 d (median over the points `around` the hole; `nearby`
    holds every point within 3 d of them)."""
    k = min(64, len(nearby))
    distances = knn(nearby, k, around)[1]
    count = np.count_nonzero(distances <= 3 * d, axis=1) + 1  # the point itself
    return float(np.sqrt(np.median(np.pi * (3 * d) ** 2 / count)))


def _saliency_peak(
    guess: Array, search: Array, voters: Array, normals: Array, strength: Array, sigma: float, d: float,
    workers: int | None,
) -> Array:
    """Each guess moved along its search direction to the peak of normalised surface saliency
    (SPEC §8 steps 3–4): dense votes at seven imaginary points d apart and the parabola through
    the best three, then the same 4x finer around that peak."""
    tokens = _stick_tokens(normals, strength)
    peak = np.zeros(len(guess))
    for spacing in (d, d / 4):
        # Seven imaginary points (Eq. 13) around the current estimate, then again 4x finer.
        offsets = SEARCH_OFFSETS * spacing
        centre = guess + peak[:, None] * search
        probes = (centre[:, None, :] + offsets[None, :, None] * search[:, None, :]).reshape(-1, 3)
        saliency = _normalised_saliency(vote_at(probes, voters, tokens, sigma=sigma, workers=workers), workers)
        saliency = saliency.reshape(len(guess), len(offsets))
        peak = peak + _parabola_peak(saliency, spacing)
    return guess + peak[:, None] * search


def _quadric_height(
    guess: Array, search: Array, voters: Array, strength: Array, d: float, select: bool = False,
    workers: int | None = None,
) -> Array:
    """Each guess moved along its search direction onto the quadric height field fitted, by
    weighted least squares, to its 64 nearest known points (weights: Gaussian of scale 3 d
    times the points' stick strength), in Rust (``tvfill_core::surface``). Falls back to a
    plane where the quadric is ill posed. Measured on a hole of radius 19 d in a cylinder of
    radius 15 d: 32 points at scale 2 d gave a max error of 0.60 d, 64 at 3 d 0.10 d.

    With `select`, the plane is kept wherever the quadric's three curvature terms do not
    explain significantly more (F > QUADRIC_F): fitted at a rim under noise, a quadric bends
    across the hole that the plane does not (see `_refine_curve`)."""
    if len(guess) == 0:
        return guess
    heights = _core.quadric_heights(
        np.ascontiguousarray(voters), np.ascontiguousarray(strength, dtype=np.float64),
        np.ascontiguousarray(guess), np.ascontiguousarray(search), float(d),
        QUADRIC_F if select else None, _validate.workers(workers),
    )
    return guess + heights[:, None] * search


def _voted_normals(
    points: Array, search: Array, voters: Array, normals: Array, strength: Array, sigma: float,
    workers: int | None,
) -> tuple[Array, Array]:
    """Normals (e1 of the dense vote, signed like `search`) and confidence ((λ1 − λ2)/λ1)."""
    tokens = _stick_tokens(normals, strength)
    values, vectors = eigh3(vote_at(points, voters, tokens, sigma=sigma, workers=workers), workers=workers)
    return signed_like(vectors[:, :, 0], search), _surface_share(values)


def _normalised_saliency(tensors: Array, workers: int | None) -> Array:
    """``(λ1 − λ2)/λ1`` of every tensor (0 where there is no vote).

    Not the paper's ``λ1 − λ2``: the raw saliency also grows with the vote strength, which is
    larger nearer the voters, so on curved surfaces its peak is pulled towards the rim's side.
    Measured at the centre of a hole of radius 5 d in a sphere of radius 20 d (exact normals):
    raw peak 0.27 d inside the sphere, normalised 0.03 d.
    """
    return _surface_share(eigh3(tensors, workers=workers)[0])


def _parabola_peak(saliency: Array, spacing: float) -> Array:
    """Offset of the peak of each row of samples (spacing apart, centred on 0): the parabola
    through the best sample and its two neighbours (SPEC §8's "local3", measured better than
    the 7-point fit)."""
    count = saliency.shape[1]
    best = np.clip(np.argmax(saliency, axis=1), 1, count - 2)
    rows = np.arange(len(saliency))
    left, mid, right = saliency[rows, best - 1], saliency[rows, best], saliency[rows, best + 1]
    curvature = left - 2 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    return (best - count // 2 + np.clip(shift, -1, 1)) * spacing
