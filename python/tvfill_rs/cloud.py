"""The cloud every stage works on: points checked once, their kd-tree and sampling statistics
built once (in Rust), and the public neighbour search and spacing."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from .errors import InvalidInputError

Array = NDArray[np.float64]
#: (spacing, duplicate_floor2, area_per_point, duplicate_share, spacing_estimate, nearest_variation)
Statistics = tuple[float, float, float, float, float, float]


#: About this many points spread over a cloud tell which side of a hole is outside.
SPREAD = 50_000


@dataclass(frozen=True, eq=False)
class WholeCloud:
    """What a tile knows of the cloud it is part of, so that it is searched as that cloud is:
    the cloud's spacing and sampling statistics, points spread over it and, where holes are
    searched on an even subset, which of the tile's points are in the subset and the subset's
    own record (docs/method.md §1, Tiles)."""

    statistics: Statistics  #: as `_core.Cloud.statistics` gives them
    spread: Array  #: about SPREAD points spread over the whole cloud
    subset: tuple[NDArray[np.int64], WholeCloud] | None = None  #: positions in the tile, the subset


@dataclass(frozen=True, eq=False)
class Cloud:
    """A point cloud prepared for the pipeline: its points (float64, C-contiguous, finite) and
    their index (kd-tree, spacing and sampling statistics, each computed at most once).

    Every public function that takes points also takes a ``Cloud``: pass one to several
    stages and the points are checked and indexed once. ``Cloud.of`` builds one.
    """

    points: Array  #: (n, 3) float64
    index: _core.Cloud  #: the kd-tree and statistics, in Rust
    #: For a tile of a larger cloud: what it knows of that cloud (None for a cloud of its own).
    whole: WholeCloud | None = field(default=None, repr=False)

    @staticmethod
    def of(points: Any, *, min_count: int = 1, workers: int | None = None) -> Cloud:
        """`points` (an (n, 3) array-like, or a Cloud) as a Cloud of at least `min_count`
        points; a Cloud is returned as it is."""
        if isinstance(points, Cloud):
            if len(points) < min_count:
                raise InvalidInputError(f"points has {len(points)} points, at least {min_count} are needed")
            return points
        array = _validate.points(points, min_count=min_count)
        return Cloud(array, _core.Cloud(array, _validate.workers(workers)))

    @staticmethod
    def tile(points: Array, whole: WholeCloud, workers: int | None = None) -> Cloud:
        """A tile of a larger cloud: `points` searched with what `whole` knows of that cloud."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        index = _core.Cloud.with_statistics(points, whole.statistics, _validate.workers(workers))
        return Cloud(points, index, whole)

    def statistics(self, workers: int | None = None) -> Statistics:
        """The spacing and sampling statistics a tile of this cloud is searched with."""
        return self.index.statistics(_validate.workers(workers))

    def spread(self, count: int = SPREAD) -> Array:
        """About `count` points spread over the cloud (every n/count-th); for a tile, over the
        whole cloud."""
        if self.whole is not None:
            return self.whole.spread
        return self.points[:: max(1, len(self.points) // count)]

    def __len__(self) -> int:
        return len(self.points)

    def spacing(self, workers: int | None = None) -> float:
        """The spacing `d` (see :func:`spacing`)."""
        return self.index.spacing(_validate.workers(workers))

    @property
    def area_per_point(self) -> float:
        """The surface area per point, from the median distance to the 8th nearest neighbour of
        up to 1024 sample points (those of smallest hash of their coordinates): on a random
        sampling about the true area per point, on an even one about 0.8 of it, so ``d²``
        against it tells them apart."""
        return self.index.sampling().area_per_point

    @property
    def duplicate_share(self) -> float:
        """The share of those points with a duplicate (a neighbour nearer than 5 % of the
        typical distance to the 8th neighbour)."""
        return self.index.sampling().duplicate_share

    @property
    def spacing_estimate(self) -> float:
        """The spacing estimated from those points alone (cheap; within about 2 % of it)."""
        return self.index.sampling().spacing_estimate

    @property
    def nearest_variation(self) -> float:
        """The coefficient of variation of those points' distances to their nearest neighbours."""
        return self.index.sampling().nearest_variation


def knn(
    points: Any, k: int, queries: Any = None, *, workers: int | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The `k` nearest neighbours of each query point among `points`.

    Parameters
    ----------
    points : (n, 3) array-like of float, model units, or a :class:`Cloud`
    k : int, number of neighbours, at least 1
    queries : (m, 3) array-like of float, optional
        Where to search from. ``None`` searches from every point, and each point's neighbours
        then exclude itself (``k <= n - 1``); an exact duplicate of a point is still its
        neighbour, at distance 0.
    workers : int, optional
        Threads to use (default: one per core). The result does not depend on it.

    Returns
    -------
    indices : (m, k) int64, indices into `points`, nearest first (ties: smaller index first)
    distances : (m, k) float64, Euclidean distances in model units, ascending
    """
    k = _validate.count(k, "k")
    targets = None if queries is None else _validate.points(queries, "queries", min_count=0)
    cloud = Cloud.of(points, workers=workers)
    return cloud.index.knn(targets, k, _validate.workers(workers))


def spacing(points: Any, *, workers: int | None = None) -> float:
    """The cloud's spacing `d`: the mean distance from each point to its nearest other point.

    `points` is `(n, 3)` with ``n >= 2`` (or a :class:`Cloud`); the result is in model units.
    Every length parameter of tvfill_rs is measured against `d`. Duplicates are no neighbours:
    points nearer each other than 5 % of the cloud's median distance to the 8th nearest
    neighbour count as one sample (merged scans repeat points, exactly or nearly).
    """
    return Cloud.of(points, min_count=2, workers=workers).spacing(workers)
