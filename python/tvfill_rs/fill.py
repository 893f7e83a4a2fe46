"""Filling one hole: the surface around it, the rebuilt edges refined onto its faces, each face
grown from its own rim (:func:`fill_hole`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _graph, _validate
from ._geometry import Frame, inside_polygon, signed_like, within
from ._graph import near_pairs
from .cloud import Cloud, knn
from .curves import FeatureCurve, following, in_hole, reconstruct_features
from .errors import InvalidInputError, InvalidParameterError
from .front import ROOM, KnownSurface, Region, advance, tree_of
from .holes.classify import Hole
from .holes.detection import Detection
from .implicit import RimImplicit
from .sheet import (
    MIN_COVERAGE,
    RimSheet,
    confidence_near,
    covered_share,
    crowded,
    curtain,
    layered,
    sheet_fill,
)
from .subholes import SubHoles, by_face, faces_apart, trimmed_faces
from .surface import quadric_height, surface_share

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class HoleFill:
    """The new points of one hole."""

    points: Array  #: (m, 3)
    normals: Array  #: (m, 3), unit
    confidence: Array  #: (m,) how far to trust each point, in (0, 1] (docs/method.md §8)
    on_feature: NDArray[np.bool_]  #: (m,) which points lie on rebuilt edges and corners
    method: str = "front"  #: "front" (grown from the rim), "sheet" (the rim's smooth sheet) or "none"
    reason: str = ""  #: why the first fill tried was not kept, or why the hole is left unfilled ("none")

    def __len__(self) -> int:
        return len(self.points)

    def where(self, keep: NDArray[np.bool_]) -> HoleFill:
        """The points where `keep` is true."""
        return HoleFill(
            self.points[keep],
            self.normals[keep],
            self.confidence[keep],
            self.on_feature[keep],
            self.method,
            self.reason,
        )

    @staticmethod
    def unfilled(reason: str) -> HoleFill:
        return HoleFill(np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool), "none", reason)


def fill_hole(
    points: Any,
    hole: Hole,
    detection: Detection,
    *,
    surface: str = "quadric",
    workers: int | None = None,
    spacing: float | None = None,
) -> HoleFill:
    """New points for one hole of `points` (an array or a :class:`Cloud`, the one `detection`
    was made of).

    Featured holes get their edges rebuilt first and are filled face by face (sub-holes).
    `surface` picks how a new point finds the surface along its normal: ``"quadric"`` (a
    weighted quadric fit to the known points near it, and across a smooth hole whose middle
    lies 5 d or more from its rim the implicit surface its whole rim predicts, `RimImplicit`;
    default) or ``"voting"`` (the peak of normalised surface saliency of dense votes, the
    paper's plane-guided search). `spacing` (model units): of the new points; by default that
    of the points around the hole.
    """
    if surface not in ("quadric", "voting"):
        raise InvalidParameterError(f"surface must be 'quadric' or 'voting', got {surface!r}")
    cloud = points.points if isinstance(points, Cloud) else _validate.points(points)
    if len(cloud) != len(detection.field):
        raise InvalidInputError(
            f"points has {len(cloud)} points but the detection is of {len(detection.field)}"
        )
    index = points.index if isinstance(points, Cloud) else None
    return _fill(cloud, hole, detection, surface, workers, spacing, rebuild_edges=hole.featured, index=index)


def _fill(
    cloud: Array,
    hole: Hole,
    detection: Detection,
    surface: str,
    workers: int | None,
    spacing: float | None,
    rebuild_edges: bool,
    whole_rim: bool = True,
    index: _core.Cloud | None = None,
) -> HoleFill:
    """`fill_hole` on checked input, with its edges rebuilt or not, and where it is smooth
    and large, on its `whole_rim`'s implicit surface or not (`index`: the cloud's tree, if
    there is one, to find the points around the hole by)."""
    field = detection.field
    d, sigma = field.spacing, field.sigma
    frame = _hole_frame(cloud, hole)
    # The surface around the hole: points within 3σ of its rim (not of its centroid, which on
    # a deep hole would also take in the far side of the object).
    # `nearby`: a superset of those points and of their neighbours within 3 d, so that no
    # search below needs the whole cloud.
    rims, nearby, around = _around_rims(cloud, hole, 3 * sigma, 3 * d, index)
    around = around[~detection.boundary.stray[around]]  # outliers are no surface to fill from
    around = around[_linked_to_rims(cloud, around, rims, d)]
    strength = surface_share(field.eigenvalues[around])
    step = _sample_spacing(cloud[nearby], cloud[around], 3 * d) if spacing is None else spacing
    rim = _Rim.of(cloud, field.normals, hole, rims, around, frame, d)
    curve = reconstruct_features(cloud, hole, detection) if rebuild_edges else None
    # Where the edges leave the rim: from the whole pieces, before their stretches outside
    # the hole are dropped (at a cube corner cut to 3.5 d a leg kept two points, the nearest
    # rim point to the first was on the next face, and a face lost three quarters of its points).
    sub_holes = None if curve is None else SubHoles.of(cloud, hole, curve, d)
    if curve is not None:
        curve = in_hole(curve, cloud[nearby], step)
    is_feature = detection.features.mask[around]
    on_rim = np.isin(around, rims)

    def faces_of(sides: Indices, count: int) -> list[tuple[NDArray[np.bool_], Array, Array, Array]]:
        """Each face's points (mask into `around`, positions, oriented normals, strengths)."""
        faces = []
        for side in range(count):
            own = (sides == side) & ~is_feature
            faces.append(
                (own, cloud[around[own]], signed_like(field.normals[around[own]], hole.normal), strength[own])
            )
        return faces

    curve_points = np.empty((0, 3))
    if curve is None or sub_holes is None:  # no edges rebuilt, or none that cut the rim consistently
        curve = sub_holes = None
        # A featured hole whose edges could not be rebuilt: each face is filled across the
        # whole hole and trimmed where it passes another (see `trimmed_faces`).
        sides = np.zeros(len(around), dtype=np.int64)
        bystanders: list[tuple[Array, Array]] = []
        if hole.featured:
            # Points within 2 d of a sharp feature link no faces: across Fandisk's edges the
            # voted normals turn a little from point to point, and most such holes came out
            # as one face.
            edges = cloud[detection.features.mask]
            apart = (
                knn(edges, 1, cloud[around])[1][:, 0] > 2 * d if len(edges) else np.ones(len(around), bool)
            )
            clean = np.flatnonzero(~is_feature)
            labels, others = faces_apart(cloud, field.normals, around[clean], apart[clean], on_rim[clean], d)
            if len(labels) and labels.max() >= 0:  # one face or more; else one face of every point
                sides = np.full(len(around), -1, dtype=np.int64)
                sides[clean] = labels
                # Surfaces that are no face (no rim to grow from) still trim the faces.
                bystanders = [(cloud[around[clean[o]]], field.normals[around[clean[o]]]) for o in others]
        faces = faces_of(sides, max(int(sides.max()) + 1, 1))
    else:
        sides = sub_holes.labels(cloud, around)
        featureless = ~is_feature
        sides[featureless] = by_face(
            cloud, field.normals, around[featureless], sides[featureless], on_rim[featureless], d
        )
        faces = faces_of(sides, sub_holes.count)
        curve = _refine_curve(curve, sub_holes, faces, step, workers)
        curve_points = curve.new_points[knn(cloud[nearby], 1, curve.new_points)[1][:, 0] >= 0.7 * step]
        sub_holes = sub_holes.drawn(cloud, curve, [normals for _, _, normals, _ in faces])
    region = Region(
        frame,
        rim.outline,
        rim.islands,
        hole.centroid,
        hole.radius,
        sub_holes,
    )

    # Where a smooth hole's middle lies beyond a quadric fit's reach from its rim (its 64
    # points lie within about 4.5 d), the front grows on the implicit surface the whole rim
    # predicts. A slit, however long, keeps to the quadrics: every point of it is near the rim
    # (on a noisy scan's 2 d slit, the implicit's near-coincident constraints from its two
    # sides put new points 1.1 d off).
    along: str | RimImplicit = surface
    if whole_rim and surface == "quadric" and not hole.featured and rim.depth(d) >= IMPLICIT_DEPTH * d:
        along = (
            RimImplicit.fit(rim.around, rim.around_normals, cloud[around], hole.normal, d, workers) or surface
        )
    results = []
    for side, (own, seeds, seed_normals, seed_strength) in enumerate(faces):
        if len(seeds) < 3:
            continue
        front = cloud[around[own & on_rim]]
        front_normals = signed_like(field.normals[around[own & on_rim]], hole.normal)
        if sub_holes is not None:
            edge = sub_holes.bounding(side)
            edge_normals = seed_normals[knn(seeds, 1, edge)[0][:, 0]]  # the face's normal beside it
            seeds, seed_normals = np.vstack([seeds, edge]), np.vstack([seed_normals, edge_normals])
            seed_strength = np.concatenate([seed_strength, np.ones(len(edge))])
            # The edge votes but does not grow the face: fitted from beside a line of points,
            # a guess's surface may tilt about that line (on a 100k Fandisk's hole III a plane
            # face grown from its edge too goes 1.9 d off, 5 d from the edge).
        known = KnownSurface(np.vstack([cloud[around], curve_points]), seeds, seed_normals, seed_strength)
        grown = advance(front, front_normals, known, region, side, step, sigma, along, workers)
        if curve is None and len(faces) > 1 and len(grown[0]):
            # A face filled across the whole hole can run out of it: only new points level
            # with the rim (a fillet's quadric, carried 7 d, rose 7 d off) and within 1.3
            # hole radii of the face's own rim (a face with no neighbour to trim it ran on
            # into the air; 1.0 cost a small hole's coverage) are kept.
            height = (grown[0] - hole.centroid) @ hole.normal
            keep = (height >= rim.heights.min() - step) & (height <= rim.heights.max() + step)
            keep &= knn(front, 1, grown[0])[1][:, 0] <= 1.3 * hole.radius if len(front) else False
            grown = tuple(values[keep] for values in grown)
        results.append(grown)
    if curve is None and (len(results) > 1 or bystanders):
        results = trimmed_faces(
            results, [(seeds, normals) for _, seeds, normals, _ in faces if len(seeds) >= 3], step, bystanders
        )
    if curve is not None and not any(len(grown[0]) for grown in results):
        # Edges that cut the hole into faces none of which grows (two holes joined across a
        # sliver of a cube's corner, three faces round it, the edges bounding two): filled
        # face by face across the whole hole instead.
        return _fill(cloud, hole, detection, surface, workers, spacing, rebuild_edges=False, index=index)
    if curve is not None:
        feature_normals = np.tile(hole.normal, (len(curve_points), 1))
        results.append(
            (curve_points, feature_normals, np.ones(len(curve_points)), np.ones(len(curve_points), bool))
        )
    if not results:
        return HoleFill.unfilled("no face of the hole has points to grow from")
    points, normals, confidence, on_feature = (np.concatenate(parts) for parts in zip(*results))
    confidence = confidence * confidence_near(points, cloud[around], d)
    if hole.featured:
        # A featured fill turns at its rebuilt edges and wraps round corners: no height field
        # over the hole's plane to check it against (its faces are held to their edges'
        # planes), and no smooth sheet to take its place. But its faces are one sheet each:
        # faces grown across each other under noise (a block's edge at 0.3 d, 385 points where
        # 217 fit, 5 d off) are no fill. Its faces can fold over each other in the hole's
        # plane (a hole across a thin plate's rim, onto both its sides): their area is at
        # least a disc of the hole's radius, and at least the sub-holes' areas (a hole round a
        # slab's short edge, over four faces, needs half as much again as its disc).
        least = max(np.pi * hole.radius**2, sub_holes.area() if sub_holes is not None else 0.0)
        crowd = crowded(int(np.count_nonzero(~on_feature)), rim.outline, rim.normals, rim.frame, step, least)
        if crowd is not None:
            return HoleFill.unfilled(f"the faces' fill was more than one sheet ({crowd})")
    # Featured faces filled each across the hole and trimmed can lie over each other where
    # no crease parts them (an armadillo's 14 d hole beside a fold of its skin, read as
    # featured: two layers 3 d apart, 6.3 d off): filled as one smooth face instead, where
    # that is one front (beside a block's curved edge a smooth fill folds, and the faces,
    # 13 points over others, were nearer the surface). Not where the surface around the hole
    # lies in layers itself: a hole across a thin plate's rim, onto both its sides.
    layers = None
    if hole.featured and layered(cloud[around], field.normals[around], frame, step, d) is None:
        layers = layered(points[~on_feature], normals[~on_feature], frame, step, d)
    if layers is not None:
        why = f"its faces lay in {layers}"
        plain = _as_smooth(
            cloud, hole, detection, surface, workers, spacing, why, whole_rim=True, index=index
        )
        if plain.method == "front":
            return plain
    problem = None if hole.featured else rim.curtain(points, normals, step, d)
    if problem is not None:
        return _sheet(rim, cloud[nearby], step, d, f"the front was not one sheet ({problem})")
    fronts = HoleFill(points, normals, confidence, on_feature)
    share = rim.covered(points, cloud[nearby], step)
    if share >= MIN_COVERAGE:
        return fronts
    if hole.featured:
        # Faces that do not grow (feature ends found beside a rim that no crease enters: in a
        # noisy scan of Fandisk, a hole 2 d from an edge got 29 new points over a third of
        # it): the hole filled as one smooth face instead, where that covers more.
        why = f"its faces covered {100 * share:.0f} % of the hole"
        plain = _as_smooth(cloud, hole, detection, surface, workers, spacing, why, index=index)
        if plain.method == "none" or rim.covered(plain.points, cloud[nearby], step) <= share:
            return fronts
        return plain
    sheet = _sheet(rim, cloud[nearby], step, d, f"the front covered {100 * share:.0f} % of the hole")
    better = sheet.method == "sheet" and rim.covered(sheet.points, cloud[nearby], step) > share
    return sheet if better else fronts


def _as_smooth(
    cloud: Array,
    hole: Hole,
    detection: Detection,
    surface: str,
    workers: int | None,
    spacing: float | None,
    why: str,
    whole_rim: bool = False,
    index: _core.Cloud | None = None,
) -> HoleFill:
    """A featured hole filled as one smooth face, `why` in its reason. From local quadrics
    unless on its `whole_rim`'s implicit: a crease may yet run into it, and the implicit
    would round it (in a Fandisk scan, a 14 d hole an edge crosses went 2.7 d off)."""
    smooth = replace(hole, featured=False, feature_ends=hole.feature_ends[:0])
    plain = _fill(
        cloud,
        smooth,
        detection,
        surface,
        workers,
        spacing,
        rebuild_edges=False,
        whole_rim=whole_rim,
        index=index,
    )
    return replace(plain, reason="; ".join(filter(None, [f"filled as one smooth face: {why}", plain.reason])))


#: Smooth holes whose middle lies at least this many spacings from their rim are filled on
#: their rim's implicit surface.
IMPLICIT_DEPTH = 5.0

#: The sheet is fitted to the points within this many spacings of the rim.
SHEET_BAND = 4.0


@dataclass(frozen=True)
class _Rim:
    """What a fill is checked against: the hole's frame and outline, its rim's heights and
    normals, and the points around it."""

    frame: Frame
    outline: Array
    islands: list[Array]
    heights: Array  #: the rim points' heights along the hole's normal
    normals: Array
    around: Array
    around_normals: Array

    @staticmethod
    def of(
        cloud: Array, normals: Array, hole: Hole, rims: Indices, around: Indices, frame: Frame, d: float
    ) -> _Rim:
        # The sheet is fitted to the points near the rim: farther out, a curved surface is
        # no longer a height field one sphere and a smooth correction follow.
        around = around[knn(cloud[rims], 1, cloud[around])[1][:, 0] <= SHEET_BAND * d]
        return _Rim(
            frame,
            *_in_plane(cloud, hole, frame),
            (cloud[rims] - hole.centroid) @ hole.normal,
            signed_like(normals[rims], hole.normal),
            cloud[around],
            signed_like(normals[around], hole.normal),
        )

    def depth(self, d: float) -> float:
        """How far inside the hole (in its plane, outside its islands) a point can lie from
        every rim point, to about `d`."""
        low, high = self.outline.min(axis=0), self.outline.max(axis=0)
        u, v = np.arange(low[0], high[0] + d, d), np.arange(low[1], high[1] + d, d)
        grid = np.column_stack([np.repeat(u, len(v)), np.tile(v, len(u))])
        inside = inside_polygon(self.outline, grid)
        for island in self.islands:
            inside &= ~inside_polygon(island, grid)
        if not inside.any():
            return 0.0
        rim = np.column_stack(
            [
                np.vstack([self.outline, *self.islands]),
                np.zeros(len(self.outline) + sum(map(len, self.islands))),
            ]
        )
        flat = np.column_stack([grid[inside], np.zeros(int(inside.sum()))])
        return float(knn(rim, 1, flat)[1].max())

    def curtain(self, points: Array, normals: Array, step: float, d: float) -> str | None:
        return curtain(points, normals, self.outline, self.normals, self.frame, self.heights, step, d)

    def covered(self, points: Array, known: Array, step: float) -> float:
        return covered_share(np.vstack([points, known]), self.outline, self.islands, self.frame, step)


def _sheet(rim: _Rim, known: Array, step: float, d: float, reason: str) -> HoleFill:
    """The hole filled as the smooth sheet its rim predicts, or left unfilled with the reason."""
    sheet = RimSheet.fit(rim.frame, rim.around, rim.around_normals, d)
    if isinstance(sheet, str):
        return HoleFill.unfilled(f"{reason}; no sheet: {sheet}")
    points, normals = sheet_fill(sheet, rim.outline, rim.islands, known, step, ROOM)
    problem = rim.curtain(points, normals, step, d)
    if problem is not None:
        return HoleFill.unfilled(f"{reason}; the sheet is no better: {problem}")
    trust = confidence_near(points, known, d) * np.exp(-sheet.disagreement / d)
    return HoleFill(points, normals, trust, np.zeros(len(points), bool), "sheet", reason)


def _refine_curve(
    curve: FeatureCurve, sub_holes: SubHoles, faces: list, step: float, workers: int | None = None
) -> FeatureCurve:
    """Rebuilt edge points moved onto the edge: projected in turn onto the surfaces (quadric
    fits) of the two faces either side, which converges to where the faces intersect. The
    Hermite curve between the ends only follows the edge as well as the end tangents allow
    (up to 0.6 d off on the demo's curved edge, a cap meeting a fillet of radius 10 d).
    Corners go first, onto their three faces, and the
    edges leaving them follow them before they are projected."""
    seeds_of = {side: tree_of(seeds) for side, (_, seeds, _, _) in enumerate(faces) if len(seeds) >= 6}

    def usable(sides: list[int]) -> list[int]:
        return [side for side in sides if side in seeds_of]

    def project(points: Array, sides: list[int]) -> Array:
        # Planes where the curvature is not significant: under noise a quadric fitted at the
        # rim bends across the hole (a straight edge through a hole of 8 d with 0.01 d noise:
        # 0.107 d off with quadrics alone, 0.026 d with the choice; Fandisk's hole III,
        # noise-free, 0.001 d, where planes alone give 0.034 d).
        start = points
        for _ in range(8):
            for side in sides:
                _, _, normals, strength = faces[side]
                direction = normals[seeds_of[side].knn(np.ascontiguousarray(points), 1)[0][:, 0]]
                points = quadric_height(
                    points, direction, seeds_of[side], strength, step, select=True, workers=workers
                )
        # A projection that went far did not converge (faces told apart wrongly): the points
        # stay where they were rebuilt. On Fandisk (vertex cloud and 20k sample, sigma
        # 0.15-0.9) converged projections move points up to 1.2 spacings, failed ones 5-17.
        return start if np.linalg.norm(points - start, axis=1).max() > 2 * step else points

    corners = []
    for number, corner in enumerate(curve.corners):
        sides = usable(sub_holes.meeting(number))
        corners.append(project(corner[None], sides)[0] if len(sides) >= 3 else corner)
    moved = curve.moved(following(curve, corners), corners)
    pieces = []
    for i, piece in enumerate(moved.pieces):
        sides = usable(sub_holes.beside(i))
        pieces.append(project(piece, sides) if len(sides) == 2 and len(piece) else piece)
    return moved.moved(pieces, corners)


def _linked_to_rims(cloud: Array, around: Indices, rims: Indices, d: float) -> NDArray[np.bool_]:
    """Which of the points `around` a hole are linked to its rims by a path of neighbours
    (12 nearest, within 3 d): the surface the hole is in, not another sheet of the object
    that lies within reach across the air (a part's far side, an overhang): filled from both,
    a hole of radius 6 d in a plane 4-6 d under another gets no point or goes 3.4 d off."""
    on_rim = np.isin(around, rims)
    if not np.any(on_rim):  # every rim point stray: nothing to tell the sheets by
        return np.ones(len(around), dtype=bool)
    i, j = near_pairs(cloud, around, 3 * d, k=12)
    component = _graph.components(len(around), i, j)
    return np.isin(component, component[on_rim])


def _around_rims(
    cloud: Array, hole: Hole, radius: float, margin: float, index: _core.Cloud | None = None
) -> tuple[Indices, Indices, Indices]:
    """The indices of a hole's rim points (its islands' too), of every point within `radius`
    plus `margin` of its centroid's farthest rim point (`nearby`, nearest the centroid first),
    and of those of them within `radius` of a rim point (`around`, in the same order). `index`:
    the cloud's tree, if there is one."""
    rims = np.concatenate([hole.boundary, *hole.islands])
    reach = np.linalg.norm(cloud[rims] - hole.centroid, axis=1).max() + radius + margin
    nearby = within(cloud, hole.centroid, reach, index)
    # In an order of their geometry, not of their indices or coordinates: the fill's greedy
    # steps break ties by this order, and so the fill is the same for any order of the input
    # points and turns with them (points equally far, to rounding, by their coordinates).
    reach_from_centroid = np.linalg.norm(cloud[nearby] - hole.centroid, axis=1)
    nearby = nearby[np.lexsort((*cloud[nearby].T[::-1], reach_from_centroid))]
    around = nearby[knn(cloud[rims], 1, cloud[nearby])[1][:, 0] <= radius]
    return rims, nearby, around


def outline_covered(cloud: Array, hole: Hole, fill: HoleFill, known: Array, step: float) -> float:
    """The share of the hole's outline (seen in its plane) that `fill` and the `known`
    points around it cover (`covered_share`)."""
    frame = _hole_frame(cloud, hole)
    return covered_share(np.vstack([fill.points, known]), *_in_plane(cloud, hole, frame), frame, step)


def _hole_frame(cloud: Array, hole: Hole) -> Frame:
    """The hole's plane and in-plane axes, the cloud's own (see `Frame.facing`)."""
    return Frame.facing(hole.centroid, hole.normal, cloud[hole.boundary])


def _in_plane(cloud: Array, hole: Hole, frame: Frame) -> tuple[Array, list[Array]]:
    """The hole's outline and its islands' seen in its plane."""
    return frame.project(cloud[hole.boundary]), [frame.project(cloud[i]) for i in hole.islands]


def spacing_around(
    cloud: Array, hole: Hole, radius: float, index: _core.Cloud | None = None
) -> tuple[float, Array]:
    """`_sample_spacing` of the points within `radius` of a hole's rims, and the points that
    holds (every point in the hole's reach, `radius` beyond its rims; `index`: their tree)."""
    _, nearby, around = _around_rims(cloud, hole, radius, radius, index)
    return _sample_spacing(cloud[nearby], cloud[around], radius), cloud[nearby]


def _sample_spacing(nearby: Array, around: Array, radius: float) -> float:
    """The spacing of new points that matches the density around the hole: the square root of
    the area per point, counted within `radius` (median over the points `around` the hole;
    `nearby` holds every point within `radius` of them; up to 128 are counted)."""
    k = min(128, len(nearby))
    # Points at the radius to 1e-9 of it are counted in: on a lattice many lie at it exactly,
    # and a rounding of a moved cloud would put them either side.
    reach = radius * (1 + 1e-9)
    # Counted among the 64 nearest first (an even sampling has about 33 within 3 d), among all
    # 128 only where the 64th is still within `radius`: the same counts, in half the time.
    first = min(64, k)
    distances = knn(nearby, first, around)[1]
    count = np.count_nonzero(distances <= reach, axis=1)
    more = distances[:, -1] <= reach
    if first < k and np.any(more):
        count[more] = np.count_nonzero(knn(nearby, k, around[more])[1] <= reach, axis=1)
    return float(np.sqrt(np.median(np.pi * radius**2 / (count + 1))))  # + the point itself
