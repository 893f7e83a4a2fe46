"""What a loop is: a hole (its empty side inside it), the border of an island inside a hole, or a
border of the scan, with the notches cut into it; and the record of each hole (its plane,
orientation, radius and the feature ends where sharp edges enter it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._geometry import Frame, convex_hull, farthest, inside_polygon, polygon_area
from ..cloud import knn
from ..features import Features, is_crease
from .loops import empty_sides_face_centre

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

HoleKind = Literal["closed", "island", "unclosed"]


@dataclass(frozen=True, eq=False)
class Hole:
    """One hole of a cloud.

    ``kind`` is ``"closed"`` (a loop of boundary points around missing surface), ``"island"``
    (a closed hole with floating patches inside it, whose borders are in ``islands``) or
    ``"unclosed"`` (a notch cut into a border of the scan: ``boundary`` is an open chain whose
    two ends sit on that border).
    """

    boundary: Indices  #: ordered indices of the boundary points around the hole
    kind: HoleKind
    islands: list[Indices]  #: ordered boundary loops of the islands inside the hole
    featured: bool  #: a sharp edge or corner runs into the hole
    feature_ends: Indices  #: indices of the feature points where edges enter the hole
    centroid: Array  #: (3,) mean of the boundary points
    normal: Array  #: (3,) unit, oriented away from the local centre of the surface
    radius: float  #: largest distance of a boundary point from the centroid, in the hole's plane


def hole_frame(cloud: Array, gap_directions: Array, loop: Indices, frame: Frame, d: float) -> Frame | None:
    """The plane in which a closed loop is seen to be a hole (its empty side inside it), or
    None for a border (its empty side outside).

    Seen in the plane where the loop encloses the most area (its vector area), else in the
    plane of its normals: a hole bitten out of a thin plate's edge folds onto itself in the
    second (parallel to the plate's sides) and a hole across two corners of a slab, its rim
    mostly on one side, in the first. And in 3-D: the empty sides must face the loop's
    centre on average, so that a projection that folds a border cannot make it a hole.
    """
    if not empty_sides_face_centre(cloud, gap_directions, loop):
        return None
    for seen in (Frame.enclosing(cloud, loop), frame):
        if seen is not None and _empty_inside(cloud, gap_directions, loop, seen, d):
            return seen
    return None


def _empty_inside(cloud: Array, gap_directions: Array, loop: Indices, frame: Frame, d: float) -> bool:
    """Whether the empty side of a closed loop is inside it (a hole) rather than outside (a border).

    A step of 1.5 d from each boundary point towards its empty sector, in the loop's plane,
    lands inside the loop's outline for a hole and outside it for a border. Where the empty
    sector points out of the plane (the rim of an open tube) the steps are too short to say,
    and the loop counts as a border: never filled unless asked.
    """
    polygon = frame.project(cloud[loop])
    steps = frame.project(frame.origin + gap_directions[loop])
    length = np.linalg.norm(steps, axis=1)
    usable = length > 0.5
    if np.count_nonzero(usable) < 0.5 * len(loop):
        return False
    probes = polygon[usable] + 1.5 * d * steps[usable] / length[usable, None]
    probes = probes[:: max(1, len(probes) // 256)]  # a majority vote: 256 evenly spaced probes suffice
    return bool(np.mean(inside_polygon(polygon, probes)) > 0.5)


def enclosing_hole(cloud: Array, loop: Indices, holes: list[tuple[Indices, Frame]]) -> int | None:
    """The hole whose outline (in its plane) holds at least 90 % of `loop`, if any."""
    for h, (rim, frame) in enumerate(holes):
        offsets = np.abs((cloud[loop] - frame.origin) @ frame.normal)
        radius = np.max(np.linalg.norm(frame.project(cloud[rim]), axis=1))
        if np.max(offsets) > radius:
            continue
        projected = frame.project(cloud[loop])
        # Inside the outline means within its radius: most loops are far from most holes.
        if np.mean(np.linalg.norm(projected, axis=1) <= radius * (1 + 1e-9)) < 0.9:
            continue
        if np.mean(inside_polygon(frame.project(cloud[rim]), projected)) >= 0.9:
            return h
    return None


def outline_area(cloud: Array, border_loops: list[tuple[Indices, bool, Frame]]) -> float:
    """Area of the largest border outline: what a notch is compared with."""
    return max((polygon_area(frame.project(cloud[loop])) for loop, _, frame in border_loops), default=0.0)


def notches_of(cloud: Array, loop: Indices, frame: Frame, d: float, scan_area: float) -> list[Indices]:
    """Stretches of a border that dip into the scan: pockets of its outline's convex hull
    deeper than 2.5 d and than a third of their mouth, with an area under 5 % of the scan's."""
    outline = frame.project(cloud[loop])
    corners = np.sort(convex_hull(outline))
    notches = []
    for a, b in zip(corners, np.roll(corners, -1)):
        stretch = np.arange(a, b + 1) if b > a else np.r_[np.arange(a, len(loop)), np.arange(0, b + 1)]
        if len(stretch) < 5:
            continue
        chord = outline[stretch[-1]] - outline[stretch[0]]
        if not np.any(chord):
            continue
        across = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        below = np.abs((outline[stretch] - outline[stretch[0]]) @ across)
        # The hull's chord often runs on along the straight border beside the notch: the
        # notch starts and ends where the outline leaves the chord (by a spacing).
        dips = np.flatnonzero(below > d)
        if len(dips) == 0:
            continue
        stretch = stretch[max(dips[0] - 1, 0) : dips[-1] + 2]
        width = float(np.linalg.norm(outline[stretch[-1]] - outline[stretch[0]]))
        depth = float(np.max(below))
        area = polygon_area(outline[stretch])
        if depth >= 2.5 * d and depth >= width / 3 and area <= 0.05 * scan_area:
            notches.append(loop[stretch])
    return notches


def hole_of_loop(
    cloud: Array,
    loop: Indices,
    kind: HoleKind,
    islands: list[Indices],
    frame: Frame,
    features: Features,
    normals: Array,
    d: float,
    sample: SortedByX,
) -> Hole:
    """The hole a rim loop bounds. It is featured where a crease runs into it (`is_crease`:
    an edge set of a curved surface's own, its curvature or noise read as edges, is none) or a
    crease's corner lies on its rim. `normals`: the cloud's, to tell creases by."""
    rim = cloud[loop]
    centroid = rim.mean(axis=0)
    radius = float(np.max(np.linalg.norm(frame.project(rim) - frame.project(centroid[None])[0], axis=1)))
    corners = np.flatnonzero(features.corner)
    corner_to_rim = knn(rim, 1, cloud[corners])[1][:, 0] if len(corners) else np.empty(0)
    ends = _feature_ends(cloud, loop, centroid, features, normals, d, corners[corner_to_rim <= 3.5 * d])
    near_corner = any(
        _creased_corner(cloud, normals, corner, features, d) for corner in corners[corner_to_rim <= 2 * d]
    )
    normal = _oriented(sample, frame.normal, centroid, radius)
    if kind != "unclosed":
        loop = canonical_loop(cloud, loop, normal)
        islands = [canonical_loop(cloud, island, normal) for island in islands]
    return Hole(
        boundary=loop,
        kind=kind,
        islands=islands,
        featured=len(ends) > 0 or near_corner,
        feature_ends=ends,
        centroid=centroid,
        normal=normal,
        radius=radius,
    )


def canonical_loop(cloud: Array, loop: Indices, normal: Array) -> Indices:
    """A closed loop in an order of its own geometry, not of the points' indices: counter-
    clockwise about `normal`, from the point farthest from its centroid (of points equally
    far, to rounding, the first by coordinates). So the fill, which starts from the rim in
    this order, is the same for any order of the input points."""
    rim = cloud[loop] - cloud[loop].mean(axis=0)
    turning = np.einsum("ij,j->i", np.cross(rim, np.roll(rim, -1, axis=0)), normal).sum()
    if turning < 0:
        loop, rim = loop[::-1], rim[::-1]
    return np.roll(loop, -farthest(cloud[loop], cloud[loop].mean(axis=0)))


def _creased_corner(cloud: Array, normals: Array, corner: int, features: Features, d: float) -> bool:
    """Whether an edge set leaving `corner` (its points within 8 d of it) is a crease's."""
    for members in features.sets:
        local = members[np.linalg.norm(cloud[members] - cloud[corner], axis=1) <= 8 * d]
        if len(local) >= 3 and is_crease(cloud, normals, local, d, features):
            return True
    return False


def _feature_ends(
    cloud: Array,
    loop: Indices,
    centroid: Array,
    features: Features,
    normals: Array,
    d: float,
    at_rim: Indices,
) -> Indices:
    """Where the feature sets reach the hole's boundary: for every stretch of a set that comes
    within 3.5 d of it, the stretch's point nearest the hole's centroid. Edge points right at
    a rim are often lost to the thinning (on Fandisk's holes IV and V the nearest set points
    sit 2.2 d and 3.2 d away), and where an edge meets a rim its points look like a corner's
    and are cut off from the set (on a box slab, a set stopped 5 d short of the rim behind
    such a "corner"): a set reaches the rim also where it comes within 4 d of a corner within
    3.5 d of the rim (`at_rim`; sets are cut 2.5 d from corners). One set can reach a hole twice
    (an edge that leaves it and comes back round a thin part): each stretch is an end. None
    count unless one of them is a crease's (the set's points within 8 d of it, `is_crease`):
    then the weaker ends beside it are the same edges' and corners'."""
    rim = cloud[loop]
    ends, creased = [], False
    for members in features.sets:
        near = knn(rim, 1, cloud[members])[1][:, 0] <= 3.5 * d
        if len(at_rim):
            near |= knn(cloud[at_rim], 1, cloud[members])[1][:, 0] <= 4 * d
        mine: list[int] = []
        for stretch in _stretches(near, gap=4):
            touching = members[stretch]
            end = int(touching[np.argmin(np.linalg.norm(cloud[touching] - centroid, axis=1))])
            # Stretches broken by a point or two of jitter reach the rim at one place: one end.
            if all(np.linalg.norm(cloud[end] - cloud[other]) > 3 * d for other in mine):
                mine.append(end)
                local = members[np.linalg.norm(cloud[members] - cloud[end], axis=1) <= 8 * d]
                creased = creased or is_crease(cloud, normals, local, d, features)
        ends.extend(mine)
    if not creased:  # edge sets of a curved surface's own: no edge runs into the hole
        return np.empty(0, dtype=np.int64)
    return np.array(sorted(one_per_edge(cloud, ends, centroid, features.tangents, d)), dtype=np.int64)


def one_per_edge(cloud: Array, ends: list[int], centroid: Array, tangents: Array, d: float) -> list[int]:
    """`ends` without those of a second set along the same edge at the same crossing of the
    rim: an edge broken into two side-by-side sets reaches the rim twice. Such ends lie on one
    line (tangents within 30°, within 2 d of each other's line, at most 6 d apart along it)
    and on the same side of the hole's centroid along it; an edge's two crossings lie on
    opposite sides. The end nearer the centroid is kept: two ends of one edge would leave an
    odd end that matches nothing, and the hole would be filled as one face."""
    kept: list[int] = []
    for end in sorted(ends, key=lambda e: float(np.linalg.norm(cloud[e] - centroid))):
        if not any(
            _same_crossing(cloud[end], cloud[k], tangents[end], tangents[k], centroid, d) for k in kept
        ):
            kept.append(end)
    return kept


def _same_crossing(a: Array, b: Array, ta: Array, tb: Array, centroid: Array, d: float) -> bool:
    """Whether edge ends `a` and `b` (tangents `ta`, `tb`) are one crossing (see `one_per_edge`)."""
    if abs(ta @ tb) < np.cos(np.radians(30.0)):
        return False
    offset = a - b
    along = offset @ tb
    lateral = np.linalg.norm(offset - along * tb)
    same_side = ((a - centroid) @ tb) * ((b - centroid) @ tb) > 0
    return bool(lateral <= 2 * d and abs(along) <= 6 * d and same_side)


def _stretches(mask: NDArray[np.bool_], gap: int) -> list[Indices]:
    """Positions of the runs of True in `mask`; runs at most `gap` positions apart are one."""
    positions = np.flatnonzero(mask)
    if len(positions) == 0:
        return []
    breaks = np.flatnonzero(np.diff(positions) > gap) + 1
    return np.split(positions, breaks)


@dataclass(frozen=True)
class SortedByX:
    """The cloud, or an even subsample of it, with its points in order along x: the points near
    a place are a slice of that order (a scan with 300 holes spent 0.9 s of its detection
    measuring every sample point's distance from every hole)."""

    points: Array
    by_x: Indices  #: the points' indices in increasing x
    xs: Array  #: their x, in that order
    centre: Array

    @staticmethod
    def of(points: Array) -> SortedByX:
        by_x = np.argsort(points[:, 0], kind="stable")
        return SortedByX(points, by_x, points[by_x, 0], points.mean(axis=0))

    def centre_near(self, place: Array, reach: float) -> Array:
        """The mean of the points within `reach` of `place` (`place` itself if none), summed in
        their own order."""
        margin = reach * (1 + 1e-9)  # the slice holds every point the distance test keeps
        lo, hi = np.searchsorted(self.xs, [place[0] - margin, place[0] + margin], side="left")
        candidates = np.sort(self.by_x[lo:hi])
        near = candidates[np.linalg.norm(self.points[candidates] - place, axis=1) <= reach]
        return self.points[near].mean(axis=0) if len(near) else place


def _oriented(sample: SortedByX, normal: Array, centroid: Array, radius: float) -> Array:
    """`normal` signed to point away from the centre of the surface around the hole (outwards
    on a closed object); on a flat neighbourhood, away from the cloud's centre; else +largest
    axis."""
    for centre in (sample.centre_near(centroid, 3 * radius), sample.centre):
        side = float(normal @ (centroid - centre))
        if abs(side) > 1e-6 * max(radius, 1e-300):
            return normal if side > 0 else -normal
    return normal if normal[np.argmax(np.abs(normal))] > 0 else -normal
