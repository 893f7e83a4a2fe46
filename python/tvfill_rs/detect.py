"""Find the holes of a raw point cloud and tell them apart (SPEC §3–5, the paper's §4).

Three stages, each public:

* :func:`detect_boundary`: per-point boundary criteria (maximum angle, half disc, shape) and
  the boundary mask (the paper's Eqs. 1–5), computed in Rust.
* :func:`detect_features`: sharp edges and corners from the tensor field, thinned to one
  row and chained into ordered feature sets.
* :func:`find_holes`: boundary points grouped into loops; every loop is a hole (its empty
  side is inside), the border of a floating island, or a border of the scan; notches cut
  into a border become unclosed holes.

Lengths are in model units; thresholds that are lengths are given in spacings ``d``.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field as dataclass_field, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from . import _core, _graph, _validate
from ._geometry import spaced_subset, tangent_axes
from .core import eigh3, knn
from .voting import DEFAULT_SIGMA_PER_SPACING, TensorField, _unit_sticks_near, vote

Array = NDArray[np.float64]
Indices = NDArray[np.int64]
HoleKind = Literal["closed", "island", "unclosed"]

#: Default weights of the angle, half-disc and shape criteria in the boundary score.
DEFAULT_WEIGHTS = (0.4, 0.4, 0.2)
#: Edge candidates: ``λ2/λ1`` at least this (``tan²(20°)``: faces meeting at 40° or sharper).
EDGE_RATIO = float(np.tan(np.radians(20.0)) ** 2)
#: Corner candidates: ``λ3/λ1`` at least this.
CORNER_RATIO = 0.2
#: How much lower the boundary threshold is beside sharp edges and corners (see
#: ``_relieved_beside_features``).
FEATURE_RELIEF = 0.1
#: A stray point (an outlier: a flying pixel, dust) stands this far (in d) off the plane of its
#: k neighbours, and this many times their own rms distance from it. Measured (k = 16): sharp
#: corners stand up to 1.9 d off their neighbours' plane but at most 3.4 times its rms (cube,
#: wedges, plates, Fandisk, block, the demo); a lone point 0.5-5 d over a plane stands off a
#: flat neighbourhood (rms 0). One stray point 1.4 d under a hole on a plane joined its rim and
#: the fill grew from it, 6-7 d off the surface (1 in 5 random holes with 0.1 % such points).
STRAY_HEIGHT = 0.5
STRAY_SIGNIFICANCE = 5.0
#: Neighbours left out when a suspect point is measured again (see `_strays`).
STRAY_TRIM = 2
#: A cloud is sampled irregularly when its spacing d is below this fraction of the square root
#: of its area per point (`TensorField.area_per_point`). Measured: evenly sampled test shapes
#: and models (vertices, or sampled evenly) 0.77-1.01, a grid jittered by 0.3 of its step
#: 0.73; uniformly random samples of a plane and of Fandisk, block and bunny 0.51-0.52; two
#: grid scans merged at 7° 0.60; a scan doubled 0.3 and 0.8 grid steps apart 0.43 and 0.34.
IRREGULAR = 0.66
#: On an irregular cloud the holes are found on an even subset of it, thinned to this many
#: square roots of the area per point (see `_even_subset`).
THINNING = 1.6
#: A cloud with at least this share of duplicated points (`TensorField.duplicate_share`; 1.8 %
#: of uniformly random points have a neighbour that near, no point of the test shapes or
#: models) is searched without its duplicates. With every point of a holed plane given twice,
#: a point's 16 neighbours were 8 places: the rim scores, made for 16, broke one hole of
#: radius 5 d into two open chains, taken for borders with notches (hypothesis, seed 86).
DUPLICATED = 0.05


# --------------------------------------------------------------------------- boundary points


@dataclass(frozen=True, eq=False)
class Boundary:
    """Per-point boundary criteria (each in ``[0, 1]``), their weighted score and the mask."""

    angle: Array  #: (n,) maximum-angle criterion f_θ (paper Eq. 3)
    half_disc: Array  #: (n,) half-disc criterion f_g (Eq. 4), 1 on a half disc
    shape: Array  #: (n,) shape criterion f_T (Eq. 2) of the weighted neighbourhood covariance
    score: Array  #: (n,) F = weighted sum of the three (Eq. 5)
    mask: NDArray[np.bool_]  #: (n,) boundary points: F >= threshold
    normals: Array  #: (n, 3) unoriented local PCA normals
    gap_directions: Array  #: (n, 3) unit, into the largest empty sector (zero if none)
    gap_neighbours: Indices  #: (n, 2) the neighbours bounding that sector
    mean_radius: Array  #: (n,) mean projected distance of the k neighbours
    spacing: float  #: the cloud's spacing d
    #: (n,) stray points (outliers): off the plane of their own neighbours by at least STRAY_HEIGHT d
    #: and STRAY_SIGNIFICANCE times the neighbours' rms distance from it; never boundary points
    stray: NDArray[np.bool_]
    #: the surface area per point and the share of points with a duplicate, as the cloud's
    #: :class:`TensorField` has them (see there)
    area_per_point: float
    duplicate_share: float


def detect_boundary(
    points: Any,
    *,
    k: int = 16,
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    threshold: float = 0.5,
    workers: int | None = None,
) -> Boundary:
    """Boundary points of a cloud: where the neighbourhood leaves an empty sector.

    For every point, its `k` nearest neighbours are projected onto the plane of the local PCA
    normal and scored by three criteria in ``[0, 1]``: the largest angular gap (f_θ), the
    offset of their centroid (f_g) and the shape of their weighted covariance (f_T). The score
    ``F = w_θ f_θ + w_g f_g + w_T f_T``; a point is on a boundary when ``F >= threshold``.

    The criteria are used on their own absolute scale rather than min–max normalised over the
    cloud as in the paper: normalising stretches the largest value to 1 even on a cloud with
    no boundary at all, and a closed sphere would then get "boundary" points.

    The tensor field is not used: at a sharp edge its normal is one of the face normals, and
    projecting onto one face makes edge points look like boundary points (SPEC §3.1).
    """
    cloud, k = _cloud_for(points, k)
    return _boundary_of(_core.Cloud(cloud, _validate.workers(workers)), cloud, k, weights, threshold, workers)


def _boundary_of(
    searched: _core.Cloud, cloud: Array, k: int, weights: Any, threshold: Any, workers: int | None
) -> Boundary:
    """`detect_boundary` of `cloud`, whose kd-tree `searched` holds."""
    w = _weights(weights)
    threshold = float(threshold)
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    angle, half_disc, shape, mean_radius, gap_dir, normals, gap_nb, height, roughness, d, area, duplicated = (
        searched.boundary_criteria(k, _validate.workers(workers))
    )
    stray = _strays(cloud, height, roughness, k, d, searched)
    score = w[0] * angle + w[1] * half_disc + w[2] * shape
    # No coherence filter (Bendels keeps a candidate only if both neighbours bounding its gap
    # are candidates): measured, it splits the rims of holes that cross sharp edges (Fandisk's
    # corner hole V: 24 rim points with it, 28 without; a cube-corner hole of radius 4.4 d was
    # lost) and gained no precision on planar holes (0.894 with, 0.895 without).
    mask = _front_row(cloud, (score >= threshold) & ~stray, gap_dir, d)
    return Boundary(angle, half_disc, shape, score, mask, normals, gap_dir, gap_nb, mean_radius, d, stray, area,
                    duplicated)


def _cloud_for(points: Any, k: Any) -> tuple[Array, int]:
    """The cloud and `k`, checked for criteria over k neighbours (at least 3, and k + 1 points)."""
    k = _validate.count(k, "k", minimum=3)
    return _validate.points(points, min_count=k + 1), k


def _strays(
    cloud: Array, height: Array, roughness: Array, k: int, d: float, searched: _core.Cloud
) -> NDArray[np.bool_]:
    """Stray points (see `Boundary.stray`). Strays near each other hide one another: one among
    a point's neighbours roughens them or tilts their plane. So the points off their
    neighbours' plane, the rough points near a stray (within 6 d, the reach of a neighbourhood
    5 d off a surface) and the half-off ones beside a stray (2.5 d) are measured again: among
    the points not yet stray, without the STRAY_TRIM neighbours farthest from the plane, which
    is then fitted again, and without the STRAY_TRIM nearest; until no more are found. A sharp
    corner's neighbourhood stays rough without two of them; a stray's becomes flat. Measured:
    20-100 strays 0.5-5 d off a plane (up to 4 % of the points), 2109 of 2116 found over 40
    clouds (33 of 50 without this step), no point of the plane; no point of the cube, plates,
    wedge, capped cylinder, demo part, Fandisk or block; 58 of 9069 points of a sphere with
    noise of 0.2 d rms (its tails, 2.5 sigma and more). With the half-off points (the tests'
    strays, 40 clouds of 20-100): 2287 of 2298 found, 2286 before, no plane point; a sphere of
    5804 points with that noise 44 strays, 41 before. Also without the nearest: 2298 of 2298,
    and 2560 of 2560 over 200 clouds of 1-25 (2557 before); no other point flagged on any of
    the shapes above."""
    off = height >= STRAY_HEIGHT * d
    stray = off & (height >= STRAY_SIGNIFICANCE * roughness)
    rough = np.flatnonzero(~off & (roughness >= 0.5 * STRAY_HEIGHT * d))
    # Half off and beside a stray (within 2.5 d, about a 16-neighbourhood's reach): one among
    # a point's neighbours tilts their plane (a stray 0.55 d over a plane, 1.8 d from another
    # 1.05 d over it, measured 0.49 d off, rough 0.24 d).
    half_off = np.flatnonzero(~off & (height >= 0.5 * STRAY_HEIGHT * d))
    for _ in range(3):
        suspect = off & ~stray
        if stray.any():
            strays = _core.Cloud(cloud[stray])
            for candidates, reach in ((rough, 6 * d), (half_off, 2.5 * d)):
                if len(candidates):
                    suspect[candidates[strays.knn(cloud[candidates], 1)[1][:, 0] <= reach]] = True
        suspects = np.flatnonzero(suspect)  # never stray: strays are off, the rough are not
        if len(suspects) == 0:
            break
        kept = np.flatnonzero(~stray)
        if len(kept) <= k:
            break
        # Among the points not stray; while there is none, in the cloud's own tree (`searched`).
        among = searched if len(kept) == len(cloud) else _core.Cloud(cloud[kept])
        index = among.knn(cloud[suspects], k + 1)[0][:, 1:]  # the suspect itself first
        offsets = cloud[kept[index]] - cloud[suspects][:, None, :]
        mean, _, normal = _plane_fit(offsets)
        residual = np.abs(np.einsum("nkc,nc->nk", offsets - mean[:, None, :], normal))
        closest = np.argsort(residual, axis=1, kind="stable")[:, : k - STRAY_TRIM]
        # Also without the nearest ones (neighbours come nearest first): two strays side by
        # side, 5 d over a plane, each saw the other and a disc of the plane 2.3 d across, and
        # that other point stood so far off the disc that their least-squares plane was upright.
        found = np.zeros(len(suspects), dtype=bool)
        for kept_offsets in (np.take_along_axis(offsets, closest[:, :, None], axis=1), offsets[:, STRAY_TRIM:]):
            mean, rms, normal = _plane_fit(kept_offsets)
            again = np.abs(np.sum(mean * normal, axis=1))
            found |= (again >= STRAY_HEIGHT * d) & (again >= STRAY_SIGNIFICANCE * rms)
        if not found.any():
            break
        stray[suspects[found]] = True
    return stray


def _plane_fit(offsets: Array) -> tuple[Array, Array, Array]:
    """Least-squares planes of rows of points (m, k, 3): their centroids, rms distances from
    the plane and unit normals."""
    mean = offsets.mean(axis=1)
    centred = offsets - mean[:, None, :]
    values, vectors = eigh3(np.einsum("nki,nkj->nij", centred, centred))
    return mean, np.sqrt(np.maximum(values[:, 2], 0) / offsets.shape[1]), vectors[:, :, 2]


def _front_row(cloud: Array, mask: NDArray[np.bool_], gap_directions: Array, d: float) -> NDArray[np.bool_]:
    """`mask` without the points behind the rim: those with another of its points within 1.6 d
    at least 0.8 d nearer the empty side (along their gap direction), less than one row of a
    sample apart. A row behind the rim still sees much of the hole and often scores as a rim
    point: on planes with round holes of 3-15 d (40 random ones) this took the precision
    against "within 1 d of the cut" from 0.888 to 0.910 and the recall from 0.972 to 0.957
    (0.7 d: 0.951 and 0.922; 0.9 d: 0.890 and 0.971)."""
    members = np.flatnonzero(mask)
    if len(members) < 2:
        return mask
    neighbours, distances = knn(cloud[members], min(8, len(members) - 1))
    ahead = np.einsum("ikj,ij->ik", cloud[members[neighbours]] - cloud[members][:, None, :], gap_directions[members])
    behind = np.any((distances <= 1.6 * d) & (ahead >= 0.8 * d), axis=1)
    kept = mask.copy()
    kept[members[behind]] = False
    return kept


def _weights(weights: Any) -> tuple[float, float, float]:
    try:
        w = tuple(float(x) for x in weights)
    except (TypeError, ValueError):
        raise ValueError(f"weights must be three numbers, got {weights!r}") from None
    if len(w) != 3 or not all(np.isfinite(x) and x >= 0 for x in w) or sum(w) <= 0:
        raise ValueError(f"weights must be three non-negative numbers with a positive sum, got {weights!r}")
    total = sum(w)
    return (w[0] / total, w[1] / total, w[2] / total)


# --------------------------------------------------------------------------- feature points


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


def detect_features(
    points: Any,
    field: TensorField | None = None,
    *,
    edge_ratio: float = EDGE_RATIO,
    corner_ratio: float = CORNER_RATIO,
    workers: int | None = None,
) -> Features:
    """Sharp edges and corners of a cloud (SPEC §4).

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
    cloud = _validate.points(points, min_count=2)
    field = _field(cloud, field, workers)
    d = field.spacing
    # The stick field: every point a unit stick along its normal. Measured on Fandisk (20k
    # points): the refined field has λ2/λ1 ≈ 0.10 on flat faces (the refined tokens keep a
    # plate part), too close to the edge threshold; the stick field has ≈ 0.00 on faces and
    # tan²(φ/2) on edges (edge precision 0.53 → 0.85, recall 0.86 → 0.95). Sticks along the
    # first-pass normals (voted in the field's own second pass) did as well as a third pass
    # along the refined normals: Fandisk edge precision 0.952 vs 0.953, recall 0.994 vs 0.991;
    # block 0.944 vs 0.937, 0.961 vs 0.959.
    if field.stick_field is field.tensors:  # voted with normals: decomposed already
        stick_values, stick_vectors = field.eigenvalues, field.eigenvectors
    elif field.stick_field is not None:
        stick_values, stick_vectors = eigh3(field.stick_field, workers=workers)
    else:
        sticks = vote(cloud, sigma=field.sigma, normals=field.normals, workers=workers)
        stick_values, stick_vectors = sticks.eigenvalues, sticks.eigenvectors
    values = np.maximum(stick_values, 0.0)
    top = np.where(values[:, 0] > 0, values[:, 0], 1.0)
    rho2, rho3 = values[:, 1] / top, values[:, 2] / top
    tangents = stick_vectors[:, :, 2]
    corner_candidates = np.flatnonzero(rho3 >= corner_ratio)
    edge_candidates = np.flatnonzero((rho2 >= edge_ratio) & (rho3 < corner_ratio))

    edge = np.zeros(len(cloud), dtype=bool)
    edge[_suppress_across(cloud, edge_candidates, rho2, tangents, radius=field.sigma / 2, spacing=d)] = True
    corner = np.zeros(len(cloud), dtype=bool)
    corner[_cluster_peaks(cloud, corner_candidates, rho3, radius=2 * d)] = True
    # Chained apart from the corners, so that each set is one curve between corners.
    edge_points = np.flatnonzero(edge)
    to_corner = np.full(len(edge_points), np.inf)
    if corner.any() and len(edge_points):
        to_corner = knn(cloud[corner], 1, cloud[edge_points])[1][:, 0]
    cut = to_corner <= 2.5 * d
    sets = _chain(cloud, edge_points[~cut], link=2 * d)
    sets += _short_edges(cloud, edge_points[cut], to_corner[cut], sets, tangents, d)
    # Edge points that belong to no set (isolated) are noise, not edges.
    kept = np.zeros(len(cloud), dtype=bool)
    for s in sets:
        kept[s] = True
    near_corner = np.zeros(len(cloud), dtype=bool)
    near_corner[edge_points[cut]] = True
    return Features(edge & (kept | near_corner), corner, tangents, sets, rho2, rho3)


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
    i, j = _near_pairs(cloud, cut, 2 * d, k=8)
    step = cloud[cut[j]] - cloud[cut[i]]
    step /= np.linalg.norm(step, axis=1, keepdims=True)
    t_i, t_j = tangents[cut[i]], tangents[cut[j]]
    along = np.cos(np.radians(20.0))
    straight = (np.abs(np.sum(t_i * t_j, axis=1)) >= along) & (np.abs(np.sum(step * t_i, axis=1)) >= along)
    runs = []
    for group in _graph.groups(_graph.components(len(cut), i[straight], j[straight]), min_size=2):
        members = cut[group]
        members = members[np.argsort((cloud[members] - cloud[members[0]]) @ tangents[members[0]], kind="stable")]
        direction = cloud[members[-1]] - cloud[members[0]]
        direction /= np.linalg.norm(direction)
        offsets = others - cloud[members].mean(axis=0)
        off_line = np.linalg.norm(offsets - np.outer(offsets @ direction, direction), axis=1)
        if np.any((off_line <= 1.5 * d) & (np.linalg.norm(offsets, axis=1) <= 8 * d)):
            continue
        runs.append(members)
    return runs


def _field(cloud: Array, field: TensorField | None, workers: int | None) -> TensorField:
    if field is None:
        return vote(cloud, workers=workers, stick_field=True)
    if len(field) != len(cloud):
        raise ValueError(f"field has {len(field)} tensors but the cloud has {len(cloud)} points")
    return field


def _near_pairs(cloud: Array, members: Indices, radius: float, k: int = 16) -> tuple[Indices, Indices]:
    """Pairs (i, j) of positions in `members` with j among i's k nearest members within `radius`."""
    if len(members) < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    k = min(k, len(members) - 1)
    neighbours, distances = knn(cloud[members], k)
    rows, cols = np.nonzero(distances <= radius)
    return rows.astype(np.int64), neighbours[rows, cols]


def _suppress_across(
    cloud: Array, candidates: Indices, strength: Array, tangents: Array, radius: float, spacing: float
) -> Indices:
    """Candidates that are the strongest among the candidates beside them across the edge."""
    i, j = _near_pairs(cloud, candidates, radius, k=24)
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
    i, j = _near_pairs(cloud, candidates, radius)
    labels = _graph.components(len(candidates), i, j)
    return np.array([candidates[g][np.argmax(strength[candidates[g]])] for g in _graph.groups(labels)])


def _chain(cloud: Array, members: Indices, link: float, min_size: int = 3) -> list[Indices]:
    """`members` split into chains linked within `link`, each ordered along its longest path.

    Points of a chain off its longest path (short side branches, a second point of a thick
    spot) are placed beside their nearest path point.
    """
    i, j = _near_pairs(cloud, members, link, k=8)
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
        chains.append(members[group[_along_path(positions, path)]])
    return chains


def _along_path(positions: Array, path: Indices) -> Indices:
    """All positions ordered by (nearest path node, distance to it), the path's own first."""
    nearest, distance = knn(positions[path], 1, positions)
    # Rank along the path first, then distance from the path (a fraction below 1 rank).
    key = nearest[:, 0] + 0.5 * distance[:, 0] / (distance.max() + 1e-300)
    key[path] = np.arange(len(path))
    return np.argsort(key, kind="stable")


# --------------------------------------------------------------------------- holes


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
    detection, sample = _detection(**options.arguments, near_rims=True)
    return detection.holes if sample is None else _holes_on_whole(detection.holes, sample)


def detection_field(points: Any, *, k: int = 16, workers: int | None = None) -> tuple[Array, TensorField]:
    """The cloud (checked as :func:`detect_holes` checks it) and the field that detection
    reads, voted alone (``vote(..., stick_field=True, first_pass_only=True)``)."""
    cloud, _ = _cloud_for(points, k)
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
    detection, sample = _detection(points, field, near_rims=False, k=k, weights=weights, threshold=threshold,
                                   link=link, min_points=min_points, workers=workers)
    if sample is None:
        return detection
    return _expanded(detection, sample, _field(_validate.points(points), field, workers))


#: Without a field, `find_holes` votes the features only within this many spacings of the
#: points that could be on a rim (boundary score at least the weak points' threshold, see
#: `_closed_with_weak_points`). It reads them within 7.5 d of a rim (`_feature_ends`: 3.5 d, or
#: 4 d of a corner within 3.5 d). Measured against the whole field on 17 clouds (Fandisk's
#: Table 3 holes on three samplings, 8 clouds of Fandisk and block with random holes across
#: edges, both models uncut on two samplings each, the demo, a random plane): every hole, rim
#: and feature end the same at 8, 12 and 20; at 4, different on 4 of the 17.
NEAR_RIMS = 12.0


def _detection(
    points: Any,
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
    """`detect_holes` (its parameters) on the cloud or, if it is irregular (`_even_subset`),
    on its even subset; with it that subset's indices (else None). `near_rims`: without a
    field, vote only near the candidate rims (`find_holes`)."""
    cloud, k = _cloud_for(points, k)
    link = _validate.positive(link, "link")
    min_points = _validate.count(min_points, "min_points", minimum=2)
    if field is not None:
        _field(cloud, field, workers)  # checked before the work
    searched = _core.Cloud(cloud, _validate.workers(workers))  # one kd-tree for the criteria and the votes
    boundary = None
    sample = _clearly_irregular_subset(cloud, searched)
    if sample is None:
        boundary = _boundary_of(searched, cloud, k, weights, threshold, workers)
        sample = _even_subset(cloud, boundary)
    if sample is not None and len(sample) > k:
        cloud = cloud[sample]
        searched = _core.Cloud(cloud, _validate.workers(workers))
        boundary = _boundary_of(searched, cloud, k, weights, threshold, workers)
        field = None  # the whole cloud's field is not the subset's
    else:
        sample = None
    if boundary is None:
        boundary = _boundary_of(searched, cloud, k, weights, threshold, workers)
    if field is None and near_rims:
        field = _field_near_rims(searched, boundary, threshold, workers)
    return _detect(cloud, _field(cloud, field, workers), boundary, threshold, link, min_points, workers), sample


def _field_near_rims(searched: _core.Cloud, boundary: Boundary, threshold: float, workers: int | None) -> TensorField:
    """The detection field's unit sticks voted only within NEAR_RIMS spacings of the points
    that could be on a rim, at the default scale; zero elsewhere."""
    could_be = np.flatnonzero((boundary.score >= threshold - 2 * FEATURE_RELIEF) & ~boundary.stray)
    d = boundary.spacing
    return _unit_sticks_near(searched, could_be, NEAR_RIMS * d, DEFAULT_SIGMA_PER_SPACING * d, d,
                             boundary.area_per_point, boundary.duplicate_share, workers)


#: A cloud whose spacing estimated from 1024 of its points is under this many square roots of
#: its area per point is irregular (IRREGULAR) beyond doubt: the estimate was within 1.6 % of
#: the spacing on 8 clouds (random and even, 2,000 to 1M points; 0.50-1.01 of that root). Its
#: even subset is taken before the boundary criteria, which would run on the whole cloud only
#: to tell it is irregular (1.5 s on 1M random points).
CLEARLY_IRREGULAR = 0.6


def _clearly_irregular_subset(cloud: Array, searched: _core.Cloud) -> Indices | None:
    """`_even_subset` of a cloud that is irregular beyond doubt (CLEARLY_IRREGULAR), else None."""
    area, _, estimate = searched.sampling()
    unit = np.sqrt(area)
    return spaced_subset(cloud, THINNING * unit) if estimate < CLEARLY_IRREGULAR * unit else None


def _even_subset(cloud: Array, boundary: Boundary) -> Indices | None:
    """The indices of an even subset of an irregularly sampled cloud (see IRREGULAR), or of a
    cloud with duplicated points without them (see DUPLICATED); None for an even one.

    Where points lie at random (a random subsample of a scan; scans merged from two stations),
    the sampling's own gaps are as wide as small holes: the largest empty disc among a million
    uniformly random points has a radius of about 2 square roots of the area per point, 4 d.
    On 10 random planes of 6,400 points with one hole of radius 13-23 d, the rim scores found
    the hole alone on 1 and 5-40 spurious ones on the others. Thinned to 1.0, 1.2, 1.4 and 1.6
    square roots of the area per point: 8, 10, 10, 10 of 10 found alone; on random samples of
    20,000 points of Fandisk and of block (6 each, no hole), a spurious hole at a sharp corner
    in (1.2) 2 and 3, (1.4) 1 and 1, (1.6) none. At 1.6, holes of radius 4-6 square roots of
    the area per point (8-12 d): 9 of 10 (a hole of 4.2 missed), 12-25: 10 of 10. Thinning
    keeps every point at least 1.6 of them from the others, so narrower holes are not told
    from the sampling's own gaps."""
    unit = np.sqrt(boundary.area_per_point)
    if boundary.spacing < IRREGULAR * unit:
        return spaced_subset(cloud, THINNING * unit)
    if boundary.duplicate_share >= DUPLICATED:
        # Half the spacing: no two duplicates kept, every other point of an even sampling.
        return spaced_subset(cloud, 0.5 * boundary.spacing)
    return None


def _expanded(inner: Detection, sample: Indices, field: TensorField) -> Detection:
    """A detection made on the subset `sample` of a cloud, for the whole cloud: indices mapped
    back, masks false and measurements NaN off the subset."""
    n = len(field)

    def spread(values: NDArray[Any], blank: Any) -> NDArray[Any]:
        out = np.full((n, *values.shape[1:]), blank, dtype=values.dtype)
        out[sample] = values
        return out

    b, f = inner.boundary, inner.features
    boundary = Boundary(
        spread(b.angle, np.nan), spread(b.half_disc, np.nan), spread(b.shape, np.nan), spread(b.score, np.nan),
        spread(b.mask, False), spread(b.normals, np.nan), spread(b.gap_directions, np.nan),
        spread(sample[b.gap_neighbours], -1), spread(b.mean_radius, np.nan), b.spacing, spread(b.stray, False),
        b.area_per_point, b.duplicate_share,
    )
    features = Features(spread(f.edge, False), spread(f.corner, False), spread(f.tangents, np.nan),
                        [sample[s] for s in f.sets], spread(f.edge_ratio, np.nan), spread(f.corner_ratio, np.nan))
    return Detection(_holes_on_whole(inner.holes, sample), [sample[loop] for loop in inner.borders], boundary,
                     features, field, [sample[loop] for loop in inner.loops], sample, inner)


def _holes_on_whole(holes: list[Hole], sample: Indices) -> list[Hole]:
    """Holes found on the subset `sample` of a cloud, with indices into the whole cloud."""
    return [replace(h, boundary=sample[h.boundary], islands=[sample[i] for i in h.islands],
                    feature_ends=sample[h.feature_ends]) for h in holes]


def _detect(
    cloud: Array,
    field: TensorField,
    boundary: Boundary,
    threshold: float,
    link: float,
    min_points: int,
    workers: int | None,
) -> Detection:
    """`detect_holes` on a cloud sampled evenly, its boundary criteria given."""
    features = _without(detect_features(cloud, field, workers=workers), boundary.stray)
    boundary = _relieved_beside_features(cloud, boundary, features, threshold)
    d = boundary.spacing
    members = np.flatnonzero(boundary.mask)
    i, j = _linked_pairs(cloud, members, boundary.gap_directions, link * d)
    loops, fragments = [], []
    for group in _graph.groups(_graph.components(len(members), i, j), min_size=max(3, min_points // 2)):
        if len(group) >= min_points:
            loops.append(_order_loop(cloud, members[group], boundary, link * d))
        else:
            fragments.append(members[group])
    # Fragments of a rim beside sharp features may be a small hole's: round a cube corner cut
    # to 3.0 d, 6-7 of its 12 rim points scored as boundary (3 of 30 such holes were lost).
    loops += [(fragment, False) for fragment in fragments if _beside_features(cloud, fragment, features, d).any()]
    loops = _closed_with_weak_points(cloud, loops, boundary, link * d, threshold - 2 * FEATURE_RELIEF)
    loops = _joined_chains(cloud, loops, link * d)
    loops = [(loop, closed) for loop, closed in loops if len(loop) >= min_points]
    mask = boundary.mask.copy()
    for loop, _ in loops:
        mask[loop] = True  # the weak points that closed a loop are boundary points too
    boundary = replace(boundary, mask=mask)

    holes_loops, border_loops = [], []
    for loop, closed in loops:
        frame = _Frame.fit(cloud, boundary.normals, loop)
        seen = _hole_frame(cloud, boundary.gap_directions, loop, frame, d) if closed else None
        if seen is not None:
            holes_loops.append((loop, seen))
        else:
            border_loops.append((loop, closed, frame))

    islands: list[list[Indices]] = [[] for _ in holes_loops]
    borders = []
    for loop, closed, frame in border_loops:
        host = _enclosing_hole(cloud, loop, holes_loops) if closed else None
        if host is None:
            borders.append((loop, frame))
        else:
            islands[host].append(loop)

    holes = []
    sample = _Sample.of(cloud[:: max(1, len(cloud) // 50_000)])  # enough to tell which side is outside
    for (loop, frame), inner in zip(holes_loops, islands):
        holes.append(_hole(cloud, loop, "island" if inner else "closed", inner, frame, features, d, sample))
    scan_area = _outline_area(cloud, border_loops)
    for loop, frame in borders:
        for notch in _notches(cloud, loop, frame, d, scan_area):
            holes.append(_hole(cloud, notch, "unclosed", [], _Frame.fit(cloud, boundary.normals, notch),
                               features, d, sample))
    all_loops = [loop for loop, _ in loops]
    return Detection(holes, [loop for loop, _ in borders], boundary, features, field, all_loops)


def _linked_pairs(cloud: Array, members: Indices, gap_directions: Array, link: float) -> tuple[Indices, Indices]:
    """Pairs of boundary points (positions in `members`) within `link` of each other that can
    be neighbours on one loop: not facing away from each other, their gap directions more than
    120° apart. Across a strip of surface narrower than the link (a hole 2.5-6 d from the
    scan's border) the hole's rim and the border face away from each other; linked, they made
    one component that walked into a tangle of notches: 12 of 30 such holes were not found
    (0 of 30 with this). Neighbours along one rim turn by far less."""
    i, j = _near_pairs(cloud, members, link)
    g = gap_directions[members]
    together = np.sum(g[i] * g[j], axis=1) >= -0.5
    return i[together], j[together]


def _without(features: Features, stray: NDArray[np.bool_]) -> Features:
    """`features` without the stray points (a lone point over a face can look like a corner)."""
    if not stray.any():
        return features
    sets = [s[~stray[s]] for s in features.sets]
    return replace(features, edge=features.edge & ~stray, corner=features.corner & ~stray,
                   sets=[s for s in sets if len(s) >= 2])


def _beside_features(cloud: Array, which: Indices, features: Features, d: float) -> NDArray[np.bool_]:
    """Which of the points `which` lie within 2.5 d of an edge or corner point (about the
    reach of their 16 neighbours, see `_relieved_beside_features`)."""
    marked = np.flatnonzero(features.mask)
    if len(marked) == 0 or len(which) == 0:
        return np.zeros(len(which), dtype=bool)
    return knn(cloud[marked], 1, cloud[which])[1][:, 0] <= 2.5 * d


def _closed_with_weak_points(
    cloud: Array, loops: list[tuple[Indices, bool]], boundary: Boundary, link: float, weak: float
) -> list[tuple[Indices, bool]]:
    """Loops that do not close, walked again with the weak points beside them (score at least
    `weak`, within `link` of the loop, in no other loop), kept where that closes them: the
    hysteresis of edge detectors. Round a cube corner cut to 3.1 d the rim points of one face
    scored 0.33-0.39 (jitter; the other faces' 0.40-0.53), that face had no boundary point and
    the hole was lost."""
    taken = np.zeros(len(cloud), dtype=bool)
    for loop, _ in loops:
        taken[loop] = True
    candidates = np.flatnonzero(~taken & (boundary.score >= weak) & ~boundary.stray)
    if len(candidates) == 0:
        return loops
    result = []
    for loop, closed in loops:
        if not closed:
            near = candidates[knn(cloud[loop], 1, cloud[candidates])[1][:, 0] <= link]
            if len(near):
                retry, closed_now = _order_loop(cloud, np.concatenate([loop, near]), boundary, link)
                if closed_now:
                    loop, closed = retry, True
        result.append((loop, closed))
    return result


def _joined_chains(cloud: Array, loops: list[tuple[Indices, bool]], link: float) -> list[tuple[Indices, bool]]:
    """Open chains whose two ends each meet an end of another (within 2 `link`) joined into
    one loop, kept where it winds at least three quarters round (as a single walk's dead ends
    are). Where a scan thins out, a rim can hold a step longer than the link: the Stanford
    bunny's rims have steps of up to 3.8 d, and 3 of its 5 holes came out as two open halves
    each, taken for borders and left unfilled."""
    closed_loops = [(loop, True) for loop, closed in loops if closed]
    chains = [loop for loop, closed in loops if not closed]
    while (joined := _closing_pair(cloud, chains, link)) is not None:
        a, b, loop = joined
        closed_loops.append((loop, True))
        chains = [chain for i, chain in enumerate(chains) if i not in (a, b)]
    return closed_loops + [(chain, False) for chain in chains]


def _closing_pair(cloud: Array, chains: list[Indices], link: float) -> tuple[int, int, Indices] | None:
    """The first two chains (and their loop) that `_joined_chains` joins, if any."""
    for a in range(len(chains)):
        for b in range(a + 1, len(chains)):
            first, second = chains[a], chains[b]
            ends_a, ends_b = cloud[first[[0, -1]]], cloud[second[[0, -1]]]
            straight = np.linalg.norm(ends_a - ends_b, axis=1).max()  # start to start, end to end
            crossed = np.linalg.norm(ends_a - ends_b[::-1], axis=1).max()
            if min(straight, crossed) > 2 * link:
                continue
            loop = np.concatenate([first, second[::-1] if straight <= crossed else second])
            if _winds_round(cloud[loop]):
                return a, b, loop
    return None


def _relieved_beside_features(cloud: Array, boundary: Boundary, features: Features, threshold: float) -> Boundary:
    """The boundary with the threshold lowered by FEATURE_RELIEF on the band of a sharp edge or
    corner (the stick field's candidates, before thinning) and within 2.5 d of its points.

    Beside an edge a rim point's neighbourhood folds over onto the other face, which covers part
    of its empty sector in projection, so every criterion scores lower. Measured on a hole of
    radius 3.3 d across a 90° edge: the four rim points next to the edge scored 0.45-0.49, the
    loop broke at both crossings and the hole was lost; with the relief it closes. Its
    16 neighbours reach about 2.3 d: round a cube corner cut to 3.4 d the rim points between
    the edges (2.2 d from them, outside the band) scored 0.43-0.49, and 6 of 13 were left.
    """
    band = (features.edge_ratio >= EDGE_RATIO) | (features.corner_ratio >= CORNER_RATIO)
    candidates = np.flatnonzero(~boundary.mask & ~band & (boundary.score >= threshold - FEATURE_RELIEF))
    band[candidates] = _beside_features(cloud, candidates, features, boundary.spacing)
    relieved = boundary.mask | (band & (boundary.score >= threshold - FEATURE_RELIEF) & ~boundary.stray)
    return replace(boundary, mask=relieved)


@dataclass(frozen=True)
class _Frame:
    """A plane (origin, unit normal, in-plane axes) fitted to a set of boundary points."""

    origin: Array
    normal: Array
    u: Array
    v: Array

    @staticmethod
    def fit(cloud: Array, normals: Array, members: Indices) -> _Frame:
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
        return _Frame(origin, normal, *tangent_axes(normal))

    @staticmethod
    def enclosing(cloud: Array, loop: Indices) -> _Frame | None:
        """The plane in which a closed loop encloses the most area (the direction of its
        vector area), or None where the loop encloses little in any plane."""
        origin = cloud[loop].mean(axis=0)
        centred = cloud[loop] - origin
        area = 0.5 * np.cross(centred, np.roll(centred, -1, axis=0)).sum(axis=0)
        perimeter = np.linalg.norm(np.roll(centred, -1, axis=0) - centred, axis=1).sum()
        if np.linalg.norm(area) < 0.1 * perimeter**2 / (4 * np.pi):  # a circle's ratio is 1
            return None
        normal = area / np.linalg.norm(area)
        return _Frame(origin, normal, *tangent_axes(normal))

    def project(self, points: Array) -> Array:
        """(m, 2) in-plane coordinates."""
        centred = points - self.origin
        return np.column_stack([centred @ self.u, centred @ self.v])


def _order_loop(cloud: Array, members: Indices, boundary: Boundary, link: float) -> tuple[Indices, bool]:
    """`members` ordered along their curve, and whether the curve closes (SPEC §5.2).

    The walk steps to the nearest unvisited member ahead, where "ahead" is the boundary's
    tangent at the current point (the normal crossed with the gap direction), signed to
    continue the previous step: no oriented normals are needed. Members the walk stepped over
    (the boundary band is often two points thick) are placed beside their nearest walked point.
    """
    positions = cloud[members]
    tangent = np.cross(boundary.normals[members], boundary.gap_directions[members])
    k = min(24, len(members) - 1)
    neighbours, distances = knn(positions, k)

    def walk(start: int, heading: Array, visited: NDArray[np.bool_]) -> tuple[list[int], bool]:
        path, current = [start], start
        visited[start] = True
        farthest = 0.0
        while True:
            # The boundary's tangent signed to continue, blended with the last step: a second-row
            # point's gap can point askew, and its tangent alone would stop the walk.
            aligned = tangent[current] if tangent[current] @ heading >= 0 else -tangent[current]
            ahead = aligned + heading
            step = positions[neighbours[current]] - positions[current]
            forward = (distances[current] <= link) & (step @ ahead > 0)
            home = neighbours[current] == start
            if farthest <= link:
                home[:] = False  # not back at the start before the walk has gone somewhere
            allowed = forward & (~visited[neighbours[current]] | home)
            choices = np.flatnonzero(allowed)
            if len(choices) == 0:
                return path, False
            nxt = int(neighbours[current][choices[0]])  # nearest first
            if nxt == start:
                return path, True
            # Smoothed, so that one step across the band (to a second-row point) does not turn
            # the walk round.
            stepped = positions[nxt] - positions[current]
            heading = heading + stepped / (np.linalg.norm(stepped) or 1.0)
            heading /= np.linalg.norm(heading) or 1.0
            visited[nxt] = True
            path.append(nxt)
            current = nxt
            farthest = max(farthest, float(np.linalg.norm(positions[current] - positions[start])))

    def from_start(start: int) -> tuple[Indices, bool]:
        initial = tangent[start] if np.any(tangent[start]) else np.array([1.0, 0, 0])
        visited = np.zeros(len(members), dtype=bool)
        forward, closed = walk(start, initial, visited)
        if not closed:
            backward, closed = walk(start, -initial, visited)
            forward = backward[::-1] + forward[1:]
        path = np.array(forward, dtype=np.int64)
        if not closed:
            # Dead ends close to each other after going at least three quarters of the way
            # around (in the points' own plane): a loop with a short gap in it.
            gap = np.linalg.norm(positions[path[0]] - positions[path[-1]])
            closed = bool(len(path) >= 6 and gap <= 2 * link and _winds_round(positions[path]))
        return path, closed

    # Where a walk fails to close, from up to three other starting points: round a cube corner
    # (a rim on three faces) one walk of 27 points stopped after 21, 8 d short of its start,
    # and the hole was lost; another start closed it.
    path, closed = from_start(0)
    for start in (len(members) // 4, len(members) // 2, 3 * len(members) // 4):
        if closed or start == 0:
            break
        retry, closed = from_start(start)
        path = retry if closed else path
    order = _along_path(positions, path)
    if closed:
        order = order[_off_spikes(positions[order], link)]
    return members[order], closed


def _off_spikes(loop: Array, link: float) -> NDArray[np.bool_]:
    """Which points of the closed `loop` are not spikes: a point both of whose steps are at
    least half a link and twice as long as the step between its neighbours (the loop goes
    out to it and back). On a random plane's even subset a walk took a point of the subset's
    own gap, 7 units behind the cut (5.5 each way, its neighbours 1.75 apart), into the rim."""
    keep = np.ones(len(loop), dtype=bool)
    while np.count_nonzero(keep) > 3:
        points = loop[keep]
        before, after = np.roll(points, 1, axis=0), np.roll(points, -1, axis=0)
        out, back = np.linalg.norm(points - before, axis=1), np.linalg.norm(after - points, axis=1)
        across = np.linalg.norm(after - before, axis=1)
        spike = (np.minimum(out, back) >= np.maximum(0.5 * link, 2 * across))
        if not spike.any():
            break
        keep[np.flatnonzero(keep)[int(np.argmax(np.where(spike, out + back, -1.0)))]] = False
    return keep


def _winds_round(path: Array) -> bool:
    """Whether an ordered path turns at least three quarters round its centroid: a loop with
    a short gap in it."""
    return abs(_winding(path)) >= 1.5 * np.pi


def _winding(path: Array) -> float:
    """Total angle (radians) that an ordered path turns about its centroid, in its best-fit plane."""
    centred = path - path.mean(axis=0)
    axes = np.linalg.eigh(centred.T @ centred)[1]
    flat = centred @ axes[:, 1:]
    angles = np.unwrap(np.arctan2(flat[:, 1], flat[:, 0]))
    return float(angles[-1] - angles[0])


def _inside(polygon: Array, queries: Array) -> NDArray[np.bool_]:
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


def _hole_frame(cloud: Array, gap_directions: Array, loop: Indices, frame: _Frame, d: float) -> _Frame | None:
    """The plane in which a closed loop is seen to be a hole (its empty side inside it), or
    None for a border (its empty side outside).

    Seen in the plane where the loop encloses the most area (its vector area), else in the
    plane of its normals: a hole bitten out of a thin plate's edge folds onto itself in the
    second (parallel to the plate's sides) and a hole across two corners of a slab, its rim
    mostly on one side, in the first. And in 3-D: the empty sides must face the loop's
    centre on average, so that a projection that folds a border cannot make it a hole.
    """
    gaps = gap_directions[loop]
    towards = cloud[loop].mean(axis=0) - cloud[loop]
    towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
    if np.mean(np.sum(gaps * towards, axis=1)) <= 0:
        return None
    for seen in (_Frame.enclosing(cloud, loop), frame):
        if seen is not None and _empty_inside(cloud, gap_directions, loop, seen, d):
            return seen
    return None


def _empty_inside(cloud: Array, gap_directions: Array, loop: Indices, frame: _Frame, d: float) -> bool:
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
    return bool(np.mean(_inside(polygon, probes)) > 0.5)


def _enclosing_hole(cloud: Array, loop: Indices, holes: list[tuple[Indices, _Frame]]) -> int | None:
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
        if np.mean(_inside(frame.project(cloud[rim]), projected)) >= 0.9:
            return h
    return None


def _polygon_area(polygon: Array) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _outline_area(cloud: Array, border_loops: list[tuple[Indices, bool, _Frame]]) -> float:
    """Area of the largest border outline: what a notch is compared with."""
    return max((_polygon_area(frame.project(cloud[loop])) for loop, _, frame in border_loops), default=0.0)


def _convex_hull(points: Array) -> Indices:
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


def _notches(cloud: Array, loop: Indices, frame: _Frame, d: float, scan_area: float) -> list[Indices]:
    """Stretches of a border that dip into the scan: pockets of its outline's convex hull
    deeper than 2.5 d and than a third of their mouth, with an area under 5 % of the scan's."""
    outline = frame.project(cloud[loop])
    corners = np.sort(_convex_hull(outline))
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
        area = _polygon_area(outline[stretch])
        if depth >= 2.5 * d and depth >= width / 3 and area <= 0.05 * scan_area:
            notches.append(loop[stretch])
    return notches


def _hole(
    cloud: Array, loop: Indices, kind: HoleKind, islands: list[Indices], frame: _Frame, features: Features,
    d: float, sample: _Sample,
) -> Hole:
    rim = cloud[loop]
    centroid = rim.mean(axis=0)
    radius = float(np.max(np.linalg.norm(frame.project(rim) - frame.project(centroid[None])[0], axis=1)))
    corners = np.flatnonzero(features.corner)
    corner_to_rim = knn(rim, 1, cloud[corners])[1][:, 0] if len(corners) else np.empty(0)
    ends = _feature_ends(cloud, loop, centroid, features, d, corners[corner_to_rim <= 3.5 * d])
    near_corner = bool(np.any(corner_to_rim <= 2 * d))
    return Hole(
        boundary=loop,
        kind=kind,
        islands=islands,
        featured=len(ends) > 0 or near_corner,
        feature_ends=ends,
        centroid=centroid,
        normal=_oriented(sample, frame.normal, centroid, radius),
        radius=radius,
    )


def _feature_ends(
    cloud: Array, loop: Indices, centroid: Array, features: Features, d: float, at_rim: Indices
) -> Indices:
    """Where the feature sets reach the hole's boundary: for every stretch of a set that comes
    within 3.5 d of it, the stretch's point nearest the hole's centroid. Edge points right at
    a rim are often lost to the thinning (on Fandisk's holes IV and V the nearest set points
    sit 2.2 d and 3.2 d away), and where an edge meets a rim its points look like a corner's
    and are cut off from the set (on a box slab, a set stopped 5 d short of the rim behind
    such a "corner"): a set reaches the rim also where it comes within 4 d of a corner within
    3.5 d of the rim (`at_rim`; sets are cut 2.5 d from corners). One set can reach a hole twice
    (an edge that leaves it and comes back round a thin part): each stretch is an end."""
    rim = cloud[loop]
    ends = []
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
        ends.extend(mine)
    return np.array(sorted(_one_per_edge(cloud, ends, centroid, features.tangents, d)), dtype=np.int64)


def _one_per_edge(cloud: Array, ends: list[int], centroid: Array, tangents: Array, d: float) -> list[int]:
    """`ends` without those of a second set along the same edge at the same crossing of the
    rim: an edge broken into two side-by-side sets reaches the rim twice. Such ends lie on one
    line (tangents within 30°, within 2 d of each other's line, at most 6 d apart along it)
    and on the same side of the hole's centroid along it; an edge's two crossings lie on
    opposite sides. The end nearer the centroid is kept. Measured on Fandisk (100k points,
    hole V, with the unit sticks' curvature decay of the README): one edge gave two ends
    3.8 d apart along it and 0.5-1.7 d across, five ends could not be matched, and the hole
    was filled as one face, 5.5 d off."""
    kept: list[int] = []
    for end in sorted(ends, key=lambda e: float(np.linalg.norm(cloud[e] - centroid))):
        if not any(_same_crossing(cloud[end], cloud[k], tangents[end], tangents[k], centroid, d) for k in kept):
            kept.append(end)
    return kept


def _same_crossing(a: Array, b: Array, ta: Array, tb: Array, centroid: Array, d: float) -> bool:
    """Whether edge ends `a` and `b` (tangents `ta`, `tb`) are one crossing (see `_one_per_edge`)."""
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
class _Sample:
    """The cloud, or an even subsample of it, with its points in order along x: the points near
    a place are a slice of that order (a scan with 300 holes spent 0.9 s of its detection
    measuring every sample point's distance from every hole)."""

    points: Array
    by_x: Indices  #: the points' indices in increasing x
    xs: Array  #: their x, in that order
    centre: Array

    @staticmethod
    def of(points: Array) -> _Sample:
        by_x = np.argsort(points[:, 0], kind="stable")
        return _Sample(points, by_x, points[by_x, 0], points.mean(axis=0))

    def centre_near(self, place: Array, reach: float) -> Array:
        """The mean of the points within `reach` of `place` (`place` itself if none), summed in
        their own order."""
        margin = reach * (1 + 1e-9)  # the slice holds every point the distance test keeps
        lo, hi = np.searchsorted(self.xs, [place[0] - margin, place[0] + margin], side="left")
        candidates = np.sort(self.by_x[lo:hi])
        near = candidates[np.linalg.norm(self.points[candidates] - place, axis=1) <= reach]
        return self.points[near].mean(axis=0) if len(near) else place


def _oriented(sample: _Sample, normal: Array, centroid: Array, radius: float) -> Array:
    """`normal` signed to point away from the centre of the surface around the hole (outwards
    on a closed object); on a flat neighbourhood, away from the cloud's centre; else +largest
    axis."""
    for centre in (sample.centre_near(centroid, 3 * radius), sample.centre):
        side = float(normal @ (centroid - centre))
        if abs(side) > 1e-6 * max(radius, 1e-300):
            return normal if side > 0 else -normal
    return normal if normal[np.argmax(np.abs(normal))] > 0 else -normal
