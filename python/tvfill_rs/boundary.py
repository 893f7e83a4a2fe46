"""Boundary points: the per-point criteria of the paper's Eqs. 1-5 (computed in Rust), the
boundary mask, and the stray points (outliers) that are never boundary points.

Lengths are in model units; thresholds that are lengths are given in spacings ``d``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from .cloud import Cloud, knn
from .errors import InvalidParameterError
from .voting import eigh3

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: Default weights of the angle, half-disc and shape criteria in the boundary score.
DEFAULT_WEIGHTS = (0.4, 0.4, 0.2)


#: A stray point (an outlier: a flying pixel, dust) stands this far (in d) off the plane of its
#: k neighbours, and this many times their own rms distance from it. Measured (k = 16): sharp
#: corners stand up to 1.9 d off their neighbours' plane but at most 3.4 times its rms (cube,
#: wedges, plates, Fandisk, block, the demo); a lone point 0.5-5 d over a plane stands off a
#: flat neighbourhood (rms 0). A stray point under a hole that joins its rim makes the fill
#: grow from it, 6-7 d off the surface.
STRAY_HEIGHT = 0.5


STRAY_SIGNIFICANCE = 5.0


#: Neighbours left out when a suspect point is measured again (see `_strays`).
STRAY_TRIM = 2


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
    projecting onto one face makes edge points look like boundary points (docs/method.md §3).
    """
    cloud, k = checked_for_k(points, k, workers)
    return boundary_of(cloud, k, weights, threshold, workers)


def boundary_of(cloud: Cloud, k: int, weights: Any, threshold: Any, workers: int | None) -> Boundary:
    """`detect_boundary` of a cloud checked already."""
    w = _weights(weights)
    threshold = float(threshold)
    if not 0.0 < threshold <= 1.0:
        raise InvalidParameterError(f"threshold must be in (0, 1], got {threshold}")
    threads = _validate.workers(workers)
    criteria = cloud.index.boundary_criteria(k, threads)
    d = cloud.spacing(threads)  # kept by the criteria's own search
    points, gap_dir = cloud.points, criteria.gap_direction
    stray = _strays(points, criteria.height, criteria.roughness, k, d, cloud.index)
    score = w[0] * criteria.angle + w[1] * criteria.half_disc + w[2] * criteria.shape
    # No coherence filter (Bendels keeps a candidate only if both neighbours bounding its gap
    # are candidates): it splits the rims of holes that cross sharp edges (Fandisk's corner
    # hole V keeps 24 of its 28 rim points, a cube-corner hole of radius 4.4 d is lost) and
    # gains no precision on planar holes (0.894 with, 0.895 without).
    mask = _front_row(points, (score >= threshold) & ~stray, gap_dir, d)
    return Boundary(
        criteria.angle,
        criteria.half_disc,
        criteria.shape,
        score,
        mask,
        criteria.normal,
        gap_dir,
        criteria.gap_neighbours,
        criteria.mean_radius,
        d,
        stray,
        cloud.area_per_point,
        cloud.duplicate_share,
    )


def checked_for_k(points: Any, k: Any, workers: int | None = None) -> tuple[Cloud, int]:
    """The cloud and `k`, checked for criteria over k neighbours (at least 3, and k + 1 points)."""
    k = _validate.count(k, "k", minimum=3)
    return Cloud.of(points, min_count=k + 1, workers=workers), k


def _strays(
    cloud: Array, height: Array, roughness: Array, k: int, d: float, searched: _core.Cloud
) -> NDArray[np.bool_]:
    """Stray points (see `Boundary.stray`). Strays near each other hide one another: one among
    a point's neighbours roughens them or tilts their plane. So the points off their
    neighbours' plane, the rough points near a stray (within 6 d, the reach of a neighbourhood
    5 d off a surface) and the half-off ones beside a stray (2.5 d) are measured again: among
    the points not yet stray, without the STRAY_TRIM neighbours farthest from the plane, which
    is then fitted again, and without the STRAY_TRIM nearest; until no more are found. A sharp
    corner's neighbourhood stays rough without two of them; a stray's becomes flat. On the
    tests' strays (0.5-5 d off a plane, 40 clouds of 20-100 strays and 200 of 1-25) every
    stray is found and no plane point; no point of the cube, plates, wedge, capped cylinder,
    demo part, Fandisk or block is flagged, and 44 of 5804 points of a sphere with noise of
    0.2 d rms (its tails)."""
    off = height >= STRAY_HEIGHT * d
    stray = off & (height >= STRAY_SIGNIFICANCE * roughness)
    rough = np.flatnonzero(~off & (roughness >= 0.5 * STRAY_HEIGHT * d))
    # Half off and beside a stray (within 2.5 d, about a 16-neighbourhood's reach): one among
    # a point's neighbours tilts their plane (a stray 0.55 d over a plane, 1.8 d from another
    # 1.05 d over it, reads 0.49 d off, rough 0.24 d).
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
        for kept_offsets in (
            np.take_along_axis(offsets, closest[:, :, None], axis=1),
            offsets[:, STRAY_TRIM:],
        ):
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
    point: on planes with round holes of 3-15 d (40 random ones), precision against "within
    1 d of the cut" 0.910 and recall 0.957 with 0.8 d, 0.888 and 0.972 without the step (0.7 d:
    0.951 and 0.922; 0.9 d: 0.890 and 0.971)."""
    members = np.flatnonzero(mask)
    if len(members) < 2:
        return mask
    neighbours, distances = knn(cloud[members], min(8, len(members) - 1))
    ahead = np.einsum(
        "ikj,ij->ik", cloud[members[neighbours]] - cloud[members][:, None, :], gap_directions[members]
    )
    behind = np.any((distances <= 1.6 * d) & (ahead >= 0.8 * d), axis=1)
    kept = mask.copy()
    kept[members[behind]] = False
    return kept


def _weights(weights: Any) -> tuple[float, float, float]:
    try:
        w = tuple(float(x) for x in weights)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"weights must be three numbers, got {weights!r}") from None
    if len(w) != 3 or not all(np.isfinite(x) and x >= 0 for x in w) or sum(w) <= 0:
        raise InvalidParameterError(
            f"weights must be three non-negative numbers with a positive sum, got {weights!r}"
        )
    total = sum(w)
    return (w[0] / total, w[1] / total, w[2] / total)
