"""Sharp edges and corners from the stick field: candidates by ``λ2/λ1`` and ``λ3/λ1``, thinned
across the edge, and edge points chained into ordered feature sets.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _graph
from ._geometry import line_through, mean_axis, normal_groups, within
from ._graph import along_path, near_pairs
from .cloud import Cloud, knn
from .errors import InvalidInputError
from .voting import TensorField, eigh3, vote

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: Edge candidates: ``λ2/λ1`` at least this (``tan²(20°)``: faces meeting at 40° or sharper).
EDGE_RATIO = float(np.tan(np.radians(20.0)) ** 2)


#: Corner candidates: ``λ3/λ1`` at least this.
CORNER_RATIO = 0.2


#: A crease: the normals beside an edge fall into two groups at least CREASE_ANGLE degrees
#: apart and CREASE_CONTRAST times their own spread (see `is_crease`).
CREASE_ANGLE = 25.0
CREASE_CONTRAST = 15.0


@dataclass(frozen=True, eq=False)
class Features:
    """Sharp edges and corners found in the tensor field."""

    edge: NDArray[np.bool_]  #: (n,) points on a sharp edge (thinned to one row)
    corner: NDArray[np.bool_]  #: (n,) corner points (one per corner)
    tangents: Array  #: (n, 3) unit edge tangents e3 (meaningful on edge points)
    sets: list[Indices]  #: edge points chained into curves, each ordered from one end to the other
    edge_ratio: Array  #: (n,) λ2/λ1 of the field
    corner_ratio: Array  #: (n,) λ3/λ1 of the field

    @property
    def mask(self) -> NDArray[np.bool_]:
        """(n,) edge or corner points."""
        return self.edge | self.corner

    @cached_property
    def on_long_sets(self) -> NDArray[np.bool_]:
        """(n,) points of the sets of LONG_SET points or more (computed once)."""
        long = np.zeros(len(self.edge), dtype=bool)
        for members in self.sets:
            if len(members) >= LONG_SET:
                long[members] = True
        return long


def detect_features(
    points: Any,
    field: TensorField | None = None,
    *,
    edge_ratio: float = EDGE_RATIO,
    corner_ratio: float = CORNER_RATIO,
    workers: int | None = None,
) -> Features:
    """Sharp edges and corners of a cloud (docs/method.md §4).

    Where faces meet at angle φ, the voted tensor has ``λ2/λ1 ≈ tan²(φ/2)``; at a corner of
    three faces ``λ3/λ1`` is large. Candidates form a band a few points wide, thinned by
    non-maximum suppression across the edge; corner candidates are clustered and the most
    corner-like point of each cluster kept. Edge points are chained into ordered sets.

    Parameters
    ----------
    points : (n, 3) array-like, model units
    field : the cloud's tensor field (:func:`vote`); computed when not given
    edge_ratio : edge candidates have ``λ2/λ1 >= edge_ratio`` (default ``tan²(20°)``, 40° edges)
    corner_ratio : corner candidates have ``λ3/λ1 >= corner_ratio``
    """
    cloud = Cloud.of(points, min_count=2, workers=workers)
    field = checked_field(cloud, field, workers)
    points = cloud.points
    d = field.spacing
    rho2, rho3, tangents = _stick_shape(field, points, workers)
    corner_candidates = np.flatnonzero(rho3 >= corner_ratio)
    edge_candidates = np.flatnonzero((rho2 >= edge_ratio) & (rho3 < corner_ratio))

    edge = np.zeros(len(points), dtype=bool)
    edge[_suppress_across(points, edge_candidates, rho2, tangents, radius=field.sigma / 2, spacing=d)] = True
    corner = np.zeros(len(points), dtype=bool)
    corner[_cluster_peaks(points, corner_candidates, rho3, radius=2 * d)] = True
    # Chained apart from the corners, so that each set is one curve between corners.
    edge_points = np.flatnonzero(edge)
    to_corner = np.full(len(edge_points), np.inf)
    if corner.any() and len(edge_points):
        to_corner = knn(points[corner], 1, points[edge_points])[1][:, 0]
    cut = to_corner <= 2.5 * d
    sets = _chain(points, edge_points[~cut], link=2 * d)
    sets += _short_edges(points, edge_points[cut], to_corner[cut], sets, tangents, d)
    # Edge points that belong to no set (isolated) are noise, not edges.
    kept = np.zeros(len(points), dtype=bool)
    for s in sets:
        kept[s] = True
    near_corner = np.zeros(len(points), dtype=bool)
    near_corner[edge_points[cut]] = True
    return Features(edge & (kept | near_corner), corner, tangents, sets, rho2, rho3)


#: The stick field is decomposed this many points at a time: its eigenvectors, 72 bytes a
#: point, are never all held (a multiple of 4, as the eigensolver groups its rows).
DECOMPOSED_AT_ONCE = 1 << 16


def _stick_shape(field: TensorField, points: Array, workers: int | None) -> tuple[Array, Array, Array]:
    """``λ2/λ1``, ``λ3/λ1`` and the tangent ``e3`` of the stick field at every point.

    The stick field: every point a unit stick along its normal. The refined field has
    λ2/λ1 ≈ 0.10 on flat faces (the refined tokens keep a plate part), too close to the
    edge threshold; the stick field has ≈ 0.00 on faces and tan²(φ/2) on edges. Sticks
    along the first-pass normals (voted in the field's own second pass) find Fandisk's and
    block's edges as well as a third pass along the refined normals would."""
    sticks = field.stick_field
    if sticks is None and not field.is_stick_field:
        field = vote(points, sigma=field.sigma, normals=field.normals, workers=workers)
    n = len(points)
    rho2, rho3, tangents = np.empty(n), np.empty(n), np.empty((n, 3))
    for start in range(0, n, DECOMPOSED_AT_ONCE):
        part = slice(start, start + DECOMPOSED_AT_ONCE)
        if sticks is None:  # the field is its own stick field: decomposed already
            values, vectors = field.eigenvalues[part], field.eigenvectors[part]
        else:
            values, vectors = eigh3(sticks[part], workers=workers)
        values = np.maximum(values, 0.0)
        top = np.where(values[:, 0] > 0, values[:, 0], 1.0)
        rho2[part], rho3[part], tangents[part] = values[:, 1] / top, values[:, 2] / top, vectors[:, :, 2]
    return rho2, rho3, tangents


def _short_edges(
    cloud: Array, cut: Indices, to_corner: Array, sets: list[Indices], tangents: Array, d: float
) -> list[Indices]:
    """Edges that lie entirely within the 2.5 d cleared around corners (`cut`: the edge points
    cleared, `to_corner`: their distances to the nearest corner), as sets of two or more points.

    An edge between two corners, or between a corner and a hole, can be that short: on
    Fandisk's vertex cloud an edge from a corner inside hole V to one beside it kept two
    points, 1.6 and 2.5 d from the corner, and the hole lost one of its four edges. Cleared
    points that continue a set (within 2 d of it) or crowd a corner (within 1.5 d) are not
    such an edge; the rest are linked within 2 d where both tangents and the step between them
    agree within 20° (one straight run), and each run of two or more is a set, in order, unless
    it lies on the line of a set beside it (within 1.5 d of the run's line, 8 d of the run): a
    set cut short by a "corner" where it meets a hole's rim (on a slab's edge, two points left
    4 d beyond the set's end gave the hole a fifth end)."""
    if len(cut) < 2:
        return []
    others = cloud[np.concatenate(sets)] if sets else np.empty((0, 3))
    keep = to_corner > 1.5 * d
    if len(others) and np.any(keep):
        keep[keep] = knn(others, 1, cloud[cut[keep]])[1][:, 0] > 2 * d
    cut = cut[keep]
    if len(cut) < 2:
        return []
    i, j = near_pairs(cloud, cut, 2 * d, k=8)
    step = cloud[cut[j]] - cloud[cut[i]]
    step /= np.linalg.norm(step, axis=1, keepdims=True)
    t_i, t_j = tangents[cut[i]], tangents[cut[j]]
    along = np.cos(np.radians(20.0))
    straight = (np.abs(np.sum(t_i * t_j, axis=1)) >= along) & (np.abs(np.sum(step * t_i, axis=1)) >= along)
    runs = []
    for group in _graph.groups(_graph.components(len(cut), i[straight], j[straight]), min_size=2):
        members = cut[group]
        members = members[
            np.argsort((cloud[members] - cloud[members[0]]) @ tangents[members[0]], kind="stable")
        ]
        direction = cloud[members[-1]] - cloud[members[0]]
        direction /= np.linalg.norm(direction)
        offsets = others - cloud[members].mean(axis=0)
        off_line = np.linalg.norm(offsets - np.outer(offsets @ direction, direction), axis=1)
        if np.any((off_line <= 1.5 * d) & (np.linalg.norm(offsets, axis=1) <= 8 * d)):
            continue
        runs.append(members)
    return runs


def checked_field(cloud: Cloud, field: TensorField | None, workers: int | None) -> TensorField:
    """`field`, checked to be the cloud's; without one, the cloud's field with its stick field."""
    if field is None:
        return vote(cloud, workers=workers, stick_field=True)
    if len(field) != len(cloud):
        raise InvalidInputError(f"field has {len(field)} tensors but the cloud has {len(cloud)} points")
    return field


def _suppress_across(
    cloud: Array, candidates: Indices, strength: Array, tangents: Array, radius: float, spacing: float
) -> Indices:
    """Candidates that are the strongest among the candidates beside them across the edge."""
    i, j = near_pairs(cloud, candidates, radius, k=24)
    p, q = candidates[i], candidates[j]
    along = np.abs(np.einsum("ij,ij->i", cloud[q] - cloud[p], tangents[p]))
    beaten = (along <= spacing / 2) & ((strength[q] > strength[p]) | ((strength[q] == strength[p]) & (q < p)))
    keep = np.ones(len(candidates), dtype=bool)
    keep[i[beaten]] = False
    return candidates[keep]


def _cluster_peaks(cloud: Array, candidates: Indices, strength: Array, radius: float) -> Indices:
    """The strongest candidate of every cluster of candidates (linked within `radius`)."""
    if len(candidates) == 0:
        return candidates
    i, j = near_pairs(cloud, candidates, radius)
    labels = _graph.components(len(candidates), i, j)
    return np.array([candidates[g][np.argmax(strength[candidates[g]])] for g in _graph.groups(labels)])


def _chain(cloud: Array, members: Indices, link: float, min_size: int = 3) -> list[Indices]:
    """`members` split into chains linked within `link`, each ordered along its longest path.

    Points of a chain off its longest path (short side branches, a second point of a thick
    spot) are placed beside their nearest path point.
    """
    i, j = near_pairs(cloud, members, link, k=8)
    labels = _graph.components(len(members), i, j)
    neighbours: list[list[int]] = [[] for _ in members]
    for a, b in zip(i.tolist(), j.tolist()):
        neighbours[a].append(b)
        neighbours[b].append(a)
    chains = []
    for group in _graph.groups(labels, min_size=min_size):
        local = {g: n for n, g in enumerate(group.tolist())}
        # Linked points share a component, so every neighbour of a member is in `local`.
        adjacency = [[local[b] for b in neighbours[g]] for g in group.tolist()]
        positions = cloud[members[group]]
        path = np.array(_graph.farthest_path(positions, adjacency))
        chains.append(members[group[along_path(positions, path)]])
    return chains


def features_without(features: Features, stray: NDArray[np.bool_]) -> Features:
    """`features` without the stray points (a lone point over a face can look like a corner)."""
    if not stray.any():
        return features
    sets = [s[~stray[s]] for s in features.sets]
    return replace(
        features,
        edge=features.edge & ~stray,
        corner=features.corner & ~stray,
        sets=[s for s in sets if len(s) >= 2],
    )


def beside_features(cloud: Array, which: Indices, features: Features, d: float) -> NDArray[np.bool_]:
    """Which of the points `which` lie within 2.5 d of an edge or corner point (about the
    reach of their 16 neighbours, see `_relieved_beside_features`)."""
    marked = np.flatnonzero(features.mask)
    if len(marked) == 0 or len(which) == 0:
        return np.zeros(len(which), dtype=bool)
    return knn(cloud[marked], 1, cloud[which])[1][:, 0] <= 2.5 * d


def is_crease(
    cloud: Array, normals: Array, members: Indices, d: float, features: Features | None = None
) -> bool:
    """Whether the edge points `members` lie on a crease, where two faces meet: the points
    2.5-5 d from them (past the band where normals blend across the edge) and beside them (not
    past the set's ends, where a corner's third face would be) fall into two groups of normals
    whose mean directions differ by CREASE_ANGLE or more and by CREASE_CONTRAST times the
    groups' rms spread about their means, as they are or carried along the edge to its middle
    (`_carried_along`: a face's normals turn with a curved edge). On a curved surface (a
    sphere, a bunny's ear) the normals turn smoothly, and two groups of smoothly turning
    normals lie a few times their spread apart (up to 12 on the bunny's and armadillo's edge
    sets); on a crease the faces' normals barely spread (20-900 times on Fandisk's). On a thin
    part the other edge lies within 5 d and blends its faces' normals into the ring too: the
    ring is also tried without its points within 2.5 d of the edges of `features` that run
    beside this one (`_edges_along`), where at least 8 remain."""
    if len(members) < 3:
        return False
    centre, direction = line_through(cloud[members])
    along = (cloud[members] - centre) @ direction
    nearby = within(cloud, centre, float(np.abs(along).max()) + 5 * d)
    gap = knn(cloud[members], 1, cloud[nearby])[1][:, 0]
    beside = np.abs((cloud[nearby] - centre) @ direction) <= np.abs(along).max()
    ring = nearby[(gap >= 2.5 * d) & (gap <= 5 * d) & beside]
    rings = [ring]
    others = _edges_along(features, direction, nearby) if features is not None else nearby[:0]
    if len(others) and len(ring):
        rings.append(ring[knn(cloud[others], 1, cloud[ring])[1][:, 0] >= 2.5 * d])
    return any(_faces_beside(cloud, normals, ring, members) for ring in rings if len(ring) >= 8)


#: An edge set of at least this many points is an edge of the part, not a few points of noise.
LONG_SET = 6


def _edges_along(features: Features, direction: Array, nearby: Indices) -> Indices:
    """The points among `nearby` of the long edge sets (LONG_SET points or more) whose tangents
    run within 30° of `direction`: a thin part's other edge. Noise and curvature read as edges
    make short sets at random angles; leaving out the ring's points near those would leave the
    points whose normals happen to agree, and a face read as a crease."""
    candidates = nearby[features.on_long_sets[nearby]]
    return candidates[np.abs(features.tangents[candidates] @ direction) >= np.cos(np.radians(30.0))]


def _faces_beside(cloud: Array, normals: Array, ring: Indices, members: Indices) -> bool:
    """Whether the normals at `ring` (beside the edge points `members`) are two faces', as they
    are (a straight edge: carrying would only add the noise of the edge's direction) or carried
    along the edge to its middle (a face's normals turn with a curved edge)."""
    unit = normals[ring] / np.linalg.norm(normals[ring], axis=1, keepdims=True)
    return any(_two_faces(normals) for normals in (unit, _carried_along(unit, cloud[ring], cloud[members])))


def _two_faces(unit: Array) -> bool:
    """Whether unit normals fall into two groups CREASE_ANGLE apart and CREASE_CONTRAST times
    their own rms spread."""
    labels = normal_groups(unit, 2)
    if labels is None:
        return False
    means = np.array([mean_axis(unit[labels == k]) for k in range(2)])
    apart = float(np.degrees(np.arccos(min(1.0, abs(float(means[0] @ means[1]))))))
    spread = np.degrees(np.arccos(np.clip(np.abs(np.sum(unit * means[labels], axis=1)), 0, 1)))
    rms = float(np.sqrt(np.mean(spread**2)))
    return apart >= CREASE_ANGLE and apart >= CREASE_CONTRAST * max(rms, 0.5)


def _carried_along(normals: Array, places: Array, edge: Array) -> Array:
    """`normals` (at `places` beside the edge points `edge`) turned by the least rotation that
    takes the edge's direction at the nearest edge point to its direction at the edge point
    nearest its centroid: along a curved edge (a cylinder's cap, radius 8 d) a face's normals
    turn with the edge, and would spread each group as much as a curved surface does."""
    if len(edge) < 3:
        return normals
    neighbours = knn(edge, min(4, len(edge) - 1))[0]
    tangents = np.array([line_through(edge[np.append(row, i)])[1] for i, row in enumerate(neighbours)])
    reference = tangents[int(np.argmin(np.linalg.norm(edge - edge.mean(axis=0), axis=1)))]
    tangent = tangents[knn(edge, 1, places)[0][:, 0]]
    tangent *= np.where(tangent @ reference < 0, -1.0, 1.0)[:, None]  # unoriented: the nearer way
    axis = np.cross(tangent, reference)
    cosine = tangent @ reference
    # Rodrigues' formula for the rotation taking `tangent` to `reference` (cosine >= 0 here).
    turned = (
        normals * cosine[:, None]
        + np.cross(axis, normals)
        + axis * (np.sum(axis * normals, axis=1) / (1 + cosine))[:, None]
    )
    return turned / np.linalg.norm(turned, axis=1, keepdims=True)
