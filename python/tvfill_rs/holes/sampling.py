"""Which points holes are searched on: the whole cloud when it is evenly sampled, else an even
subset of it (a random sampling's own gaps are as wide as small holes; duplicates break the
neighbourhoods the criteria are made for).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._geometry import spaced_subset
from ..boundary import Boundary
from ..cloud import Cloud

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: A cloud is sampled irregularly when its spacing d is below this fraction of the square root
#: of its area per point (`TensorField.area_per_point`). Measured: evenly sampled test shapes
#: and models (vertices, or sampled evenly) 0.77-1.01, a grid jittered by 0.3 of its step
#: 0.73; uniformly random samples of a plane and of Fandisk, block and bunny 0.51-0.52; two
#: grid scans merged at 7° 0.60; a scan doubled 0.3 and 0.8 grid steps apart 0.43 and 0.34.
IRREGULAR = 0.66


#: On an irregular cloud the holes are found on an even subset of it, thinned to this many
#: square roots of the area per point (see `even_subset`).
THINNING = 1.6

#: A cloud whose nearest-neighbour distances vary less than this (their coefficient of
#: variation) is regular however anisotropic: a scan whose rows lie farther apart than its
#: columns (single views 0.16-0.25, two merged views 0.28-0.34; uniformly random samples
#: 0.52-0.54, two grids merged at 7° 0.39). Its only gaps are its rows, so it is thinned to
#: REGULAR_THINNING square roots of the area per point: one point per row gap.
REGULAR = 0.37
REGULAR_THINNING = 1.1


#: A cloud with at least this share of duplicated points (`TensorField.duplicate_share`; 1.8 %
#: of uniformly random points have a neighbour that near, no point of the test shapes or
#: models) is searched without its duplicates. With every point of a holed plane given twice,
#: a point's 16 neighbours are 8 places: the rim scores, made for 16, can break a hole into
#: two open chains, taken for borders with notches.
DUPLICATED = 0.05


#: A cloud whose spacing estimated from 1024 of its points is under this many square roots of
#: its area per point is irregular (IRREGULAR) beyond doubt: the estimate was within 1.6 % of
#: the spacing on 8 clouds (random and even, 2,000 to 1M points; 0.50-1.01 of that root). Its
#: even subset is taken first, so the boundary criteria do not run on the whole cloud only to
#: tell it is irregular (1.5 s on 1M random points).
CLEARLY_IRREGULAR = 0.6


def clearly_irregular_subset(cloud: Cloud) -> Indices | None:
    """`even_subset` of a cloud that is irregular beyond doubt (CLEARLY_IRREGULAR), else None."""
    unit = np.sqrt(cloud.area_per_point)
    if cloud.spacing_estimate >= CLEARLY_IRREGULAR * unit:
        return None
    return _thinned(cloud, thinning(cloud) * unit)


def even_subset(points: Cloud | Array, boundary: Boundary) -> Indices | None:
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
    from the sampling's own gaps. A regular but anisotropic cloud (REGULAR) is thinned less."""
    cloud = Cloud.of(points)  # a Cloud keeps its tree for `thinning`
    distance = subset_distance(cloud, boundary.spacing, boundary.area_per_point, boundary.duplicate_share)
    return None if distance is None else _thinned(cloud, distance)


def subset_distance(
    cloud: Cloud, spacing: float, area_per_point: float, duplicate_share: float
) -> float | None:
    """How far apart the points of a cloud's even subset are (`even_subset`), or None for a
    cloud searched whole."""
    unit = np.sqrt(area_per_point)
    if spacing < IRREGULAR * unit or cloud.spacing_estimate < CLEARLY_IRREGULAR * unit:
        return thinning(cloud) * unit
    if duplicate_share >= DUPLICATED:
        # Half the spacing: no two duplicates kept, every other point of an even sampling.
        return 0.5 * spacing
    return None


def _thinned(cloud: Cloud, distance: float) -> Indices:
    """Indices (increasing) of points at least `distance` apart, each kept unless a point
    before it (in input order) was kept nearer. A tile's are those its whole cloud's subset
    holds: greedy thinning is not local (along a scan's rows whether a point is kept hangs on
    every point before it in the row), and in an order random in space the subset is less
    even (scans with scan lines then show spurious gaps)."""
    if cloud.whole is not None and cloud.whole.subset is not None:
        return cloud.whole.subset[0]
    return even_subset_at(cloud, distance)


def even_subset_at(cloud: Cloud, distance: float) -> Indices:
    """Indices (increasing) of a cloud's points thinned greedily to `distance`, in input order."""
    return np.sort(spaced_subset(cloud.points, distance))


def subset_cloud(cloud: Cloud, sample: Indices, workers: int | None = None) -> Cloud:
    """The Cloud of ``cloud.points[sample]``, an even subset; for a tile, a tile of its whole
    cloud's subset (searched with that subset's spacing, as the whole cloud's subset is)."""
    if cloud.whole is not None and cloud.whole.subset is not None:
        return Cloud.tile(cloud.points[sample], cloud.whole.subset[1], workers)
    return Cloud.of(cloud.points[sample], workers=workers)


def thinning(cloud: Cloud) -> float:
    """THINNING, or REGULAR_THINNING for a regular cloud (REGULAR; from its sample points,
    a tile's from its whole cloud's)."""
    return REGULAR_THINNING if cloud.nearest_variation < REGULAR else THINNING
