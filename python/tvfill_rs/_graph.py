"""Small graph helpers on neighbour lists: connected components and shortest paths.

Graphs here are given as `(m, k)` neighbour-index arrays with a mask of the edges that count
(a radius graph built from k nearest neighbours); they are symmetrised where it matters.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

from .cloud import knn

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


def components(count: int, sources: NDArray[np.int64], targets: NDArray[np.int64]) -> NDArray[np.int64]:
    """Component label of every node (the smallest node index of its component).

    Min-label propagation with pointer jumping: each round is a few numpy operations and the
    number of rounds grows with the logarithm of the components' length, not their length.
    """
    labels = np.arange(count, dtype=np.int64)
    if len(sources) == 0:
        return labels
    while True:
        low = np.minimum(labels[sources], labels[targets])
        updated = labels.copy()
        np.minimum.at(updated, sources, low)
        np.minimum.at(updated, targets, low)
        updated = updated[updated]  # pointer jumping
        while True:
            jumped = updated[updated]
            if np.array_equal(jumped, updated):
                break
            updated = jumped
        if np.array_equal(updated, labels):
            return labels
        labels = updated


def groups(labels: NDArray[np.int64], min_size: int = 1) -> list[NDArray[np.int64]]:
    """Node indices of every component of at least `min_size` nodes, ordered by their smallest node."""
    order = np.argsort(labels, kind="stable")
    sorted_labels = labels[order]
    starts = np.flatnonzero(np.r_[True, sorted_labels[1:] != sorted_labels[:-1]])
    parts = np.split(order, starts[1:])
    return [np.sort(part) for part in parts if len(part) >= min_size]


def farthest_path(points: NDArray[np.float64], neighbours: list[list[int]]) -> list[int]:
    """The path between the two ends of the graph's diameter (double sweep of Dijkstra).

    `neighbours[i]` lists the nodes adjacent to node `i`; the graph is assumed connected.
    Edge lengths are Euclidean. Ties go to the smaller node index, so the path is reproducible.
    """

    coordinates = points.tolist()  # plain floats: this loop runs once per edge

    def sweep(start: int) -> tuple[list[float], list[int]]:
        distance = [math.inf] * len(coordinates)
        previous = [-1] * len(coordinates)
        distance[start] = 0.0
        queue = [(0.0, start)]
        while queue:
            d, node = heapq.heappop(queue)
            if d > distance[node]:
                continue
            here = coordinates[node]
            for other in neighbours[node]:
                candidate = d + math.dist(coordinates[other], here)
                if candidate < distance[other]:
                    distance[other] = candidate
                    previous[other] = node
                    heapq.heappush(queue, (candidate, other))
        return distance, previous

    def far_end(distance: list[float]) -> int:
        finite = np.array([x if math.isfinite(x) else -1.0 for x in distance])
        return int(np.argmax(finite))

    first = far_end(sweep(0)[0])
    distance, previous = sweep(first)
    node = far_end(distance)
    path = [node]
    while previous[node] >= 0:
        node = previous[node]
        path.append(node)
    return path


def near_pairs(cloud: Array, members: Indices, radius: float, k: int = 16) -> tuple[Indices, Indices]:
    """Pairs (i, j) of positions in `members` with j among i's k nearest members within `radius`."""
    if len(members) < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    k = min(k, len(members) - 1)
    neighbours, distances = knn(cloud[members], k)
    rows, cols = np.nonzero(distances <= radius)
    return rows.astype(np.int64), neighbours[rows, cols]


def along_path(positions: Array, path: Indices) -> Indices:
    """All positions ordered by (nearest path node, distance to it), the path's own first."""
    nearest, distance = knn(positions[path], 1, positions)
    # Rank along the path first, then distance from the path (a fraction below 1 rank).
    key = nearest[:, 0] + 0.5 * distance[:, 0] / (distance.max() + 1e-300)
    key[path] = np.arange(len(path))
    return np.argsort(key, kind="stable")
