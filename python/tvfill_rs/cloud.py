"""Neighbour search and the 3x3 symmetric eigen-decomposition."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate


def knn(
    points: Any, k: int, queries: Any = None, *, workers: int | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The `k` nearest neighbours of each query point among `points`.

    Parameters
    ----------
    points : (n, 3) array-like of float, model units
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
    cloud = _validate.points(points)
    k = _validate.count(k, "k")
    targets = None if queries is None else _validate.points(queries, "queries", min_count=0)
    return _core.knn(cloud, k, targets, _validate.workers(workers))


def spacing(points: Any, *, workers: int | None = None) -> float:
    """The cloud's spacing `d`: the mean distance from each point to its nearest other point.

    `points` is `(n, 3)` with ``n >= 2``; the result is in model units. Every length
    parameter of tvfill_rs is measured against `d`. Duplicates are no neighbours: points
    nearer each other than 5 % of the cloud's median distance to the 8th nearest neighbour
    count as one sample (merged scans repeat points, exactly or nearly; with every point
    given twice the plain mean would be 0).
    """
    return _core.spacing(_validate.points(points, min_count=2), _validate.workers(workers))
