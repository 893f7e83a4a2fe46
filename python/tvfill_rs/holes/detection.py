"""Hole detection, the whole stage: boundary points and features, loops, and their classification
into holes and borders (:func:`detect_holes`, :func:`find_holes`).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _graph, _validate
from .._geometry import Frame
from ..boundary import DEFAULT_WEIGHTS, Boundary, boundary_of, checked_for_k
from ..cloud import Cloud
from ..features import (
    CORNER_RATIO,
    EDGE_RATIO,
    Features,
    beside_features,
    checked_field,
    detect_features,
    features_without,
)
from ..voting import DEFAULT_SIGMA_PER_SPACING, TensorField, unit_sticks_near, vote
from .classify import Hole, SortedByX, enclosing_hole, hole_frame, hole_of_loop, notches_of, outline_area
from .loops import closed_with_weak_points, joined_chains, linked_pairs, order_loop
from .sampling import clearly_irregular_subset, even_subset, subset_cloud

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Detection:
    """Everything :func:`detect_holes` found: the holes, the scan's borders and the stages."""

    holes: list[Hole]
    borders: list[Indices]  #: ordered boundary loops of the scan's outer (and inner) borders
    boundary: Boundary
    features: Features
    field: TensorField
    loops: list[Indices] = dataclass_field(repr=False)  #: every ordered boundary loop or chain
    #: On an irregularly sampled cloud or one with duplicated points, the indices of the even
    #: subset the holes were found on (see `detect_holes`; off it the boundary and feature masks
    #: are false, their measurements NaN); None when it was the whole cloud.
    sample: Indices | None = dataclass_field(default=None, repr=False)
    #: The detection on that subset itself (its indices into ``points[sample]``), or None.
    on_sample: Detection | None = dataclass_field(default=None, repr=False)

    def hole_ids(self) -> Indices:
        """(n,) index of the hole each boundary point belongs to, -1 elsewhere."""
        ids = np.full(len(self.boundary.mask), -1, dtype=np.int64)
        for h, hole in enumerate(self.holes):
            ids[hole.boundary] = h
            for island in hole.islands:
                ids[island] = h
        return ids


def find_holes(points: Any, field: TensorField | None = None, **params: Any) -> list[Hole]:
    """The holes of a cloud; see :func:`detect_holes` for the parameters. Without a field,
    only what detection reads is voted: the first pass and the unit sticks
    (:func:`detection_field`), and those only within NEAR_RIMS spacings of the points that
    could be on a rim. The same holes as :func:`detect_holes`, in less time."""
    if field is not None:
        return detect_holes(points, field, **params).holes
    # detect_holes' parameters and defaults, in one place.
    options = inspect.signature(detect_holes).bind(points, None, **params)
    options.apply_defaults()
    arguments = options.arguments
    arguments["points"], arguments["k"] = checked_for_k(points, arguments["k"], arguments["workers"])
    detection, sample = _detection(arguments.pop("points"), **arguments, near_rims=True)
    return detection.holes if sample is None else _holes_on_whole(detection.holes, sample)


def detection_field(points: Any, *, k: int = 16, workers: int | None = None) -> tuple[Cloud, TensorField]:
    """The cloud (checked as :func:`detect_holes` checks it) and the field that detection
    reads, voted alone (``vote(..., stick_field=True, first_pass_only=True)``)."""
    cloud, _ = checked_for_k(points, k, workers)
    return cloud, vote(cloud, workers=workers, stick_field=True, first_pass_only=True)


def detect_holes(
    points: Any,
    field: TensorField | None = None,
    *,
    k: int = 16,
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    threshold: float = 0.5,
    link: float = 3.5,
    min_points: int = 8,
    workers: int | None = None,
) -> Detection:
    """Find, order and classify the holes of a cloud (normals not needed).

    Parameters
    ----------
    points : (n, 3) array-like, model units
    field : the cloud's tensor field (:func:`vote`), for the sharp features; computed if absent
    k, weights, threshold : boundary criteria, see :func:`detect_boundary`
    link : boundary points within ``link * d`` of each other belong to the same loop
    min_points : loops with fewer boundary points are noise

    A loop whose empty side is inside it is a hole; a loop whose empty side is outside it is
    a border: of an island if it lies inside a hole, of the scan otherwise. A notch cut into a
    border (a pocket of the border's outline, deeper than a third of its mouth and small next to
    the whole scan) is an unclosed hole; the rest of the border stays a border, never filled.

    An irregularly sampled cloud (points at random rather than evenly spread: d under 0.66
    square roots of the area per point) is searched on an even subset of it, thinned to 1.6
    square roots of the area per point (``Detection.sample``); holes are then reported by
    indices into the whole cloud, and holes of radius under about 4.5 square roots of the
    area per point (9 d of a uniformly random sampling) are not told from the sampling's own
    gaps. A cloud in which 5 % of the points or more have a duplicate is searched without them.
    """
    cloud, k = checked_for_k(points, k, workers)
    detection, sample = _detection(
        cloud,
        field,
        near_rims=False,
        k=k,
        weights=weights,
        threshold=threshold,
        link=link,
        min_points=min_points,
        workers=workers,
    )
    if sample is None:
        return detection
    return _expanded(detection, sample, checked_field(cloud, field, workers))


#: Without a field, `find_holes` votes the features only within this many spacings of the
#: points that could be on a rim (boundary score at least the weak points' threshold, see
#: `closed_with_weak_points`). It reads them within 7.5 d of a rim (`_feature_ends`: 3.5 d, or
#: 4 d of a corner within 3.5 d). Measured against the whole field on 17 clouds (Fandisk's
#: Table 3 holes on three samplings, 8 clouds of Fandisk and block with random holes across
#: edges, both models uncut on two samplings each, the demo, a random plane): every hole, rim
#: and feature end the same at 8, 12 and 20; at 4, different on 4 of the 17.
NEAR_RIMS = 12.0


def _detection(
    cloud: Cloud,
    field: TensorField | None,
    *,
    near_rims: bool,
    k: int,
    weights: tuple[float, float, float],
    threshold: float,
    link: float,
    min_points: int,
    workers: int | None,
) -> tuple[Detection, Indices | None]:
    """`detect_holes` (its parameters) on the cloud or, if it is irregular (`even_subset`),
    on its even subset; with it that subset's indices (else None). `near_rims`: without a
    field, vote only near the candidate rims (`find_holes`)."""
    link = _validate.positive(link, "link")
    min_points = _validate.count(min_points, "min_points", minimum=2)
    if field is not None:
        checked_field(cloud, field, workers)  # checked before the work
    boundary = None
    sample = clearly_irregular_subset(cloud)
    if sample is None:
        boundary = boundary_of(cloud, k, weights, threshold, workers)
        sample = even_subset(cloud, boundary)
    if sample is not None and len(sample) > k:
        cloud = subset_cloud(cloud, sample, workers)
        boundary = boundary_of(cloud, k, weights, threshold, workers)
        field = None  # the whole cloud's field is not the subset's
    else:
        sample = None
    if boundary is None:
        boundary = boundary_of(cloud, k, weights, threshold, workers)
    if field is None and near_rims:
        field = field_near_rims(cloud, boundary, threshold, workers)
    field = checked_field(cloud, field, workers)
    return _detect(cloud, field, boundary, threshold, link, min_points, workers), sample


def field_near_rims(cloud: Cloud, boundary: Boundary, threshold: float, workers: int | None) -> TensorField:
    """The detection field's unit sticks voted only within NEAR_RIMS spacings of the points
    that could be on a rim, at the default scale; zero elsewhere."""
    could_be = np.flatnonzero((boundary.score >= threshold - 2 * FEATURE_RELIEF) & ~boundary.stray)
    d = boundary.spacing
    return unit_sticks_near(cloud, could_be, NEAR_RIMS * d, DEFAULT_SIGMA_PER_SPACING * d, workers)


def _expanded(inner: Detection, sample: Indices, field: TensorField) -> Detection:
    """A detection made on the subset `sample` of a cloud, for the whole cloud: indices mapped
    back, masks false and measurements NaN off the subset."""
    owner = np.full(len(field), -1, dtype=np.int64)
    owner[sample] = np.arange(len(sample))
    return spread_detection(inner, sample, owner, field, even=sample, on_even=inner)


def spread_detection(
    inner: Detection,
    sample: Indices,
    owner: Indices,
    field: TensorField,
    *,
    even: Indices | None,
    on_even: Detection | None,
) -> Detection:
    """A detection made on the subset `sample` of a cloud, for the whole cloud: indices mapped
    back, and each point given the values of its `owner` (its index in the subset), masks
    false and measurements NaN where that is -1. `even`, `on_even`: the whole cloud's
    ``Detection.sample`` and ``Detection.on_sample``."""
    off = owner < 0

    def spread(values: NDArray[Any], blank: Any) -> NDArray[Any]:
        out = values[np.where(off, 0, owner)]
        out[off] = blank
        return out

    b, f = inner.boundary, inner.features
    boundary = Boundary(
        spread(b.angle, np.nan),
        spread(b.half_disc, np.nan),
        spread(b.shape, np.nan),
        spread(b.score, np.nan),
        spread(b.mask, False),
        spread(b.normals, np.nan),
        spread(b.gap_directions, np.nan),
        spread(sample[b.gap_neighbours], -1),
        spread(b.mean_radius, np.nan),
        b.spacing,
        spread(b.stray, False),
        b.area_per_point,
        b.duplicate_share,
    )
    features = Features(
        spread(f.edge, False),
        spread(f.corner, False),
        spread(f.tangents, np.nan),
        [sample[s] for s in f.sets],
        spread(f.edge_ratio, np.nan),
        spread(f.corner_ratio, np.nan),
    )
    return Detection(
        _holes_on_whole(inner.holes, sample),
        [sample[loop] for loop in inner.borders],
        boundary,
        features,
        field,
        [sample[loop] for loop in inner.loops],
        even,
        on_even,
    )


def _holes_on_whole(holes: list[Hole], sample: Indices) -> list[Hole]:
    """Holes found on the subset `sample` of a cloud, with indices into the whole cloud."""
    return [
        replace(
            h,
            boundary=sample[h.boundary],
            islands=[sample[i] for i in h.islands],
            feature_ends=sample[h.feature_ends],
        )
        for h in holes
    ]


def _detect(
    prepared: Cloud,
    field: TensorField,
    boundary: Boundary,
    threshold: float,
    link: float,
    min_points: int,
    workers: int | None,
) -> Detection:
    """`detect_holes` on a cloud sampled evenly, its boundary criteria given."""
    cloud = prepared.points
    features = features_without(detect_features(prepared, field, workers=workers), boundary.stray)
    boundary = _relieved_beside_features(cloud, boundary, features, threshold)
    d = boundary.spacing
    members = np.flatnonzero(boundary.mask)
    i, j = linked_pairs(cloud, members, boundary.gap_directions, link * d)
    loops, fragments = [], []
    for group in _graph.groups(_graph.components(len(members), i, j), min_size=max(3, min_points // 2)):
        if len(group) >= min_points:
            # One component can hold two curves (see `order_loop`): each walked in turn.
            rest = members[group]
            while len(rest) >= min_points:
                loop, closed = order_loop(cloud, rest, boundary, link * d)
                loops.append((loop, closed))
                rest = rest[~np.isin(rest, loop)]
        else:
            fragments.append(members[group])
    # Fragments of a rim beside sharp features may be a small hole's: round a cube corner cut
    # to 3.0 d, 6-7 of its 12 rim points scored as boundary (3 of 30 such holes were lost).
    beside = [beside_features(cloud, fragment, features, d).any() for fragment in fragments]
    loops += [(fragment, False) for fragment, near in zip(fragments, beside) if near]
    # Other fragments may bridge the gaps of a rim sampled sparsely (see `joined_chains`).
    bridges = [
        order_loop(cloud, fragment, boundary, link * d)[0]
        for fragment, near in zip(fragments, beside)
        if not near
    ]
    loops = closed_with_weak_points(cloud, loops, boundary, link * d, threshold - 2 * FEATURE_RELIEF)
    # How much more sparsely than along a typical rim the surface is sampled at each point
    # (a face seen at a grazing angle, a scan's rows): ends of chains that far apart may meet.
    typical = np.median(boundary.mean_radius[members]) if len(members) else 1.0
    coarseness = np.maximum(boundary.mean_radius / typical, 1.0)
    loops = joined_chains(cloud, loops, link * d, coarseness, bridges)
    loops = [(loop, closed) for loop, closed in loops if len(loop) >= min_points]
    mask = boundary.mask.copy()
    for loop, _ in loops:
        mask[loop] = True  # the weak points that closed a loop are boundary points too
    boundary = replace(boundary, mask=mask)

    holes_loops, border_loops = [], []
    for loop, closed in loops:
        frame = Frame.fit(cloud, boundary.normals, loop)
        seen = hole_frame(cloud, boundary.gap_directions, loop, frame, d) if closed else None
        if seen is not None:
            holes_loops.append((loop, seen))
        else:
            border_loops.append((loop, closed, frame))

    islands: list[list[Indices]] = [[] for _ in holes_loops]
    borders = []
    for loop, closed, frame in border_loops:
        host = enclosing_hole(cloud, loop, holes_loops) if closed else None
        if host is None:
            borders.append((loop, frame))
        else:
            islands[host].append(loop)

    holes = []
    sample = SortedByX.of(prepared.spread())  # enough to tell which side is outside
    for (loop, frame), inner in zip(holes_loops, islands):
        holes.append(
            hole_of_loop(
                cloud,
                loop,
                "island" if inner else "closed",
                inner,
                frame,
                features,
                boundary.normals,
                d,
                sample,
            )
        )
    scan_area = outline_area(cloud, border_loops)
    for loop, frame in borders:
        for notch in notches_of(cloud, loop, frame, d, scan_area):
            holes.append(
                hole_of_loop(
                    cloud,
                    notch,
                    "unclosed",
                    [],
                    Frame.fit(cloud, boundary.normals, notch),
                    features,
                    boundary.normals,
                    d,
                    sample,
                )
            )
    all_loops = [loop for loop, _ in loops]
    return Detection(holes, [loop for loop, _ in borders], boundary, features, field, all_loops)


#: How much lower the boundary threshold is beside sharp edges and corners (see
#: ``_relieved_beside_features``).
FEATURE_RELIEF = 0.1


def _relieved_beside_features(
    cloud: Array, boundary: Boundary, features: Features, threshold: float
) -> Boundary:
    """The boundary with the threshold lowered by FEATURE_RELIEF on the band of a sharp edge or
    corner (the stick field's candidates, before thinning) and within 2.5 d of its points.

    Beside an edge a rim point's neighbourhood folds over onto the other face, which covers part
    of its empty sector in projection, so every criterion scores lower: on a hole of radius
    3.3 d across a 90° edge the four rim points next to the edge score 0.45-0.49, and without
    the relief the loop breaks at both crossings. A point's 16 neighbours reach about 2.3 d,
    hence the 2.5 d: round a cube corner cut to 3.4 d the rim points between the edges (2.2 d
    from them, outside the band) score 0.43-0.49.
    """
    band = (features.edge_ratio >= EDGE_RATIO) | (features.corner_ratio >= CORNER_RATIO)
    candidates = np.flatnonzero(~boundary.mask & ~band & (boundary.score >= threshold - FEATURE_RELIEF))
    band[candidates] = beside_features(cloud, candidates, features, boundary.spacing)
    relieved = boundary.mask | (band & (boundary.score >= threshold - FEATURE_RELIEF) & ~boundary.stray)
    return replace(boundary, mask=relieved)
