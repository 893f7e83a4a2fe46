"""Boundary points linked and walked into ordered loops (closed) or chains (open)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .._graph import along_path, near_pairs
from ..boundary import Boundary
from ..cloud import knn

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


def linked_pairs(
    cloud: Array, members: Indices, gap_directions: Array, link: float
) -> tuple[Indices, Indices]:
    """Pairs of boundary points (positions in `members`) within `link` of each other that can
    be neighbours on one loop: not facing away from each other, their gap directions more than
    120° apart. Across a strip of surface narrower than the link (a hole 2.5-6 d from the
    scan's border) the hole's rim and the border face away from each other; linked, they made
    one component that walked into a tangle of notches: 12 of 30 such holes were not found
    (0 of 30 with this). Neighbours along one rim turn by far less."""
    i, j = near_pairs(cloud, members, link)
    g = gap_directions[members]
    together = np.sum(g[i] * g[j], axis=1) >= -0.5
    return i[together], j[together]


def closed_with_weak_points(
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
                retry, closed_now = order_loop(cloud, np.concatenate([loop, near]), boundary, link)
                if closed_now and empty_sides_face_centre(cloud, boundary.gap_directions, retry):
                    loop, closed = retry, True
        result.append((loop, closed))
    return result


def empty_sides_face_centre(cloud: Array, gap_directions: Array, loop: Indices) -> bool:
    """Whether the empty sides of a loop's points face its centre on average, as a hole's do."""
    towards = cloud[loop].mean(axis=0) - cloud[loop]
    towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
    return bool(np.mean(np.sum(gap_directions[loop] * towards, axis=1)) > 0)


#: At most this many open chains are joined into one loop by `joined_chains`.
MAX_JOINED_CHAINS = 4


def joined_chains(
    cloud: Array,
    loops: list[tuple[Indices, bool]],
    link: float,
    coarseness: Array,
    bridges: list[Indices],
) -> list[tuple[Indices, bool]]:
    """Open chains joined end to end into one loop of up to MAX_JOINED_CHAINS chains, kept
    where it winds at least three quarters round (as a single walk's dead ends are); ordered
    `bridges` (pieces of boundary too short to be a loop's alone) may join them or each
    other, and are dropped where they join none. Two ends meet within 2 `link` times the
    larger of their `coarseness` (per point, at least 1: how much more sparsely the surface
    is sampled there than along a typical rim). Where a scan thins out, a rim can hold a step
    longer than the link: the Stanford bunny's rims have steps of up to 3.8 d, and 3 of its 5
    holes came out as two open halves each; in a scan of Fandisk with 0.1 d noise a 14 d hole
    came out as three chains 3.6-4.1 d apart, an 8 d hole on a face seen at a grazing angle
    (its rows 3 d apart) as two chains 9.1 d apart, and a 4 d hole there as two pieces of 5
    and 6 points: each taken for a border or noise and left unfilled."""
    closed_loops = [(loop, True) for loop, closed in loops if closed]
    chains = [loop for loop, closed in loops if not closed]
    while (joined := _closing_ring(cloud, chains + bridges, link, coarseness)) is not None:
        used, loop = joined
        closed_loops.append((loop, True))
        bridges = [bridge for i, bridge in enumerate(bridges) if len(chains) + i not in used]
        chains = [chain for i, chain in enumerate(chains) if i not in used]
    return closed_loops + [(chain, False) for chain in chains]


def _closing_ring(
    cloud: Array, chains: list[Indices], link: float, coarseness: Array
) -> tuple[list[int], Indices] | None:
    """The first ring of chains (their positions in `chains`, and their loop) that
    `joined_chains` joins, if any: from each chain in turn, the nearest free end that meets
    the ring's last end is added, until the ring's last end meets its first and the ring
    winds round."""
    if len(chains) < 2:
        return None
    end_points = np.array([chain[[0, -1]] for chain in chains])  # (chains, 2) point indices
    ends, reach = cloud[end_points], 2 * link * coarseness[end_points]
    for first in range(len(chains)):
        used, pieces = [first], [chains[first]]
        head, tail = end_points[first]
        while len(used) < MAX_JOINED_CHAINS:
            gaps = np.linalg.norm(ends - cloud[tail], axis=2) / np.maximum(reach, 2 * link * coarseness[tail])
            gaps[used] = np.inf
            chain, end = divmod(int(np.argmin(gaps)), 2)
            if gaps[chain, end] > 1:
                break
            used.append(chain)
            pieces.append(chains[chain] if end == 0 else chains[chain][::-1])
            tail = end_points[chain, 1 - end]
            if np.linalg.norm(cloud[tail] - cloud[head]) <= 2 * link * max(
                coarseness[tail], coarseness[head]
            ):
                loop = np.concatenate(pieces)
                if _winds_round(cloud[loop]):
                    return used, loop
    return None


def order_loop(cloud: Array, members: Indices, boundary: Boundary, link: float) -> tuple[Indices, bool]:
    """`members` ordered along their curve, and whether the curve closes (docs/method.md §5).

    The walk steps to the nearest unvisited member ahead, where "ahead" is the boundary's
    tangent at the current point (the normal crossed with the gap direction), signed to
    continue the previous step: no oriented normals are needed. Members the walk stepped over
    (the boundary band is often two points thick) are placed beside their nearest walked point;
    those farther than STEPPED_OVER spacings from every walked point are left out.
    """
    # Walked in an order of the loop's own, not of the indices (the walk starts at the first
    # and breaks ties by it): farthest from the members' centroid first, distances equal to
    # 1e-9 link (roundings of a moved cloud) taken in the order of their coordinates. The walk
    # is greedy and its start matters: so the loop is the same for any order, motion or scale
    # of the input points.
    members = members[np.lexsort(cloud[members].T[::-1])]
    reach = np.linalg.norm(cloud[members] - cloud[members].mean(axis=0), axis=1)
    members = members[np.argsort(-np.round(reach / (1e-9 * link)), kind="stable")]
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
        # First toward the nearer of the nearest members either way: a choice of the loop's
        # own (the tangent's sign is the unoriented normal's, which follows the coordinates).
        along = (positions[neighbours[start]] - positions[start]) @ initial
        if distances[start][along < 0].min(initial=np.inf) < distances[start][along > 0].min(initial=np.inf):
            initial = -initial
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
    order = along_path(positions, path)
    # Members far from every walked point are no band the walk stepped over but another curve
    # the links joined to this one (a hole's rim across a strip of surface narrower than the
    # link from the scan's border, rows 2 d apart): left out, for the caller to walk apart.
    off_path = knn(positions[path], 1, positions[order])[1][:, 0]
    order = order[off_path <= STEPPED_OVER * boundary.spacing]
    if closed:
        order = order[_off_spikes(positions[order], link)]
    return members[order], closed


#: Members of a boundary component within this many spacings of the walked points are the
#: band the walk stepped over (see `order_loop`).
STEPPED_OVER = 2.0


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
        spike = np.minimum(out, back) >= np.maximum(0.5 * link, 2 * across)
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
