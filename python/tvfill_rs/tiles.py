"""A large cloud filled tile by tile (``fill_holes(..., tile_points=N)``): the cloud is split
into boxes of about N points, each filled from itself and a halo around it, and the tiles'
results are put together as the whole cloud's.

Every tile is searched as a part of the whole cloud (`Cloud.part`: the whole cloud's spacing,
sampling statistics and even subset), so that a point's field, boundary criteria and features
depend only on the points within their reach, which the halo holds. Each hole belongs to the
tile holding the first of its rim points (by input index) and is filled there. The result is
the untiled fill's: the same holes and new points (docs/method.md §1, Tiles).
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._geometry import Frame
from ._graph import components, groups
from .cloud import Cloud
from .holes import Detection, Hole, detect_holes
from .holes.classify import SortedByX, hole_frame, hole_of_loop
from .holes.loops import linked_pairs, order_loop
from .voting import VOTE_REACH

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: The largest hole radius a tile's halo makes room for by default, in spacings (a hole whose
#: rim reaches farther out of its tile is left unfilled, with the reason; `max_hole_radius`
#: sets it instead).
TILE_HOLE_RADIUS = 40.0


def halo_width(sigma: float, d: float, rim_reach: float) -> float:
    """How far beyond its box a tile's points reach: as far as a rim of the tile's holes may
    reach out of it (a hole's first rim point lies in the box, so twice the largest radius),
    then what a fill reads beyond its rim (3σ and 3 d), the two passes of votes those points
    receive (a reach of 2.5σ each) and 10 d for the boundary criteria, features and edge ends."""
    return rim_reach + 3 * sigma + 2 * VOTE_REACH * sigma + 13 * d


@dataclasses.dataclass(frozen=True)
class Tile:
    """A box of the cloud: its own points (`core`, indices into the whole cloud, increasing)
    and those of its halo too (`region`, increasing)."""

    low: Array
    high: Array
    core: Indices
    region: Indices

    def holds(self, point: Array) -> bool:
        return bool(np.all(point >= self.low) and np.all(point < self.high))


def tiles_of(points: Array, tile_points: int, halo: float) -> list[Tile]:
    """The cloud cut into boxes of at most `tile_points` points (each box halved at the median
    of its longest side, in coordinates alone: the same boxes for any order of the points),
    each with the points within `halo` of it."""
    boxes: list[tuple[Array, Array, Indices]] = []
    pending = [(np.full(3, -np.inf), np.full(3, np.inf), np.arange(len(points), dtype=np.int64))]
    while pending:
        low, high, members = pending.pop()
        inside = points[members]
        axis = int(np.argmax(np.ptp(inside, axis=0))) if len(members) else 0
        cut = (
            float(np.partition(inside[:, axis], len(members) // 2)[len(members) // 2])
            if len(members)
            else 0.0
        )
        below = inside[:, axis] < cut
        if len(members) <= tile_points or not below.any():  # all equal along the axis: no cut
            boxes.append((low, high, members))
            continue
        upper, lower = low.copy(), high.copy()
        lower[axis], upper[axis] = cut, cut
        pending += [(upper, high, members[~below]), (low, lower, members[below])]
    boxes.sort(key=lambda box: tuple(np.nan_to_num(box[0], neginf=-1e308)))
    tiles = []
    for low, high, core in boxes:
        near = np.all((points >= low - halo) & (points <= high + halo), axis=1)
        tiles.append(Tile(low, high, np.sort(core), np.flatnonzero(near)))
    return tiles


def fill_in_tiles(
    cloud: Cloud,
    tiles: list[Tile],
    reach: float,
    fill_part: Callable[[Cloud, Callable[[Hole], str | None], Callable[[Hole], bool]], Any],
) -> Any:
    """The whole cloud's FillResult from its tiles' fills.

    `fill_part(part, refuse, owns)` fills a tile's part: of the holes found there it keeps
    those `owns` says are the tile's, and leaves unfilled, with `refuse`'s reason, those that
    reach farther than `reach` from the tile's box (beyond what its halo makes exact)."""
    from .pipeline import FilledHole, FillResult

    results = []
    for tile in tiles:
        part = cloud.part(tile.region)
        first_in_core = np.isin(tile.region, tile.core)

        def owns(hole: Hole, tile: Tile = tile, first_in_core: NDArray[np.bool_] = first_in_core) -> bool:
            return hole.kind != "unclosed" and bool(
                first_in_core[hole.boundary[np.argmin(tile.region[hole.boundary])]]
            )

        def refuse(hole: Hole, tile: Tile = tile, part: Cloud = part) -> str | None:
            rim = part.points[np.concatenate([hole.boundary, *hole.islands])]
            beyond = np.maximum(np.maximum(tile.low - rim, rim - tile.high), 0.0).max()
            if beyond > reach:
                return f"its rim reaches {beyond:.4g} out of its tile, beyond the halo's {reach:.4g}"
            return None

        results.append((tile, fill_part(part, refuse, owns)))

    n = len(cloud)
    normals = np.zeros((n, 3))
    for tile, result in results:
        core = np.isin(tile.region, tile.core)
        normals[tile.region[core]] = result.normals[: len(tile.region)][core]
    # The holes in the order of their first rim points (by index): the same for any tiling.
    owned = [(tile, result, filled) for tile, result in results for filled in result.holes]
    owned.sort(key=lambda each: int(each[0].region[each[2].hole.boundary].min()))
    points, new_normals, confidence, holes, count = [cloud.points], [normals], [np.ones(n)], [], n
    for tile, result, filled in owned:
        hole = _mapped_hole(filled.hole, tile.region)
        added = np.arange(count, count + len(filled.new_points))
        on_feature = np.isin(filled.new_points, filled.feature_points)
        holes.append(FilledHole(hole, added, added[on_feature], filled.method, filled.reason))
        points.append(result.points[filled.new_points])
        new_normals.append(result.normals[filled.new_points])
        confidence.append(result.confidence[filled.new_points])
        count += len(added)
    merged = np.vstack(points)
    is_filled = np.zeros(len(merged), dtype=bool)
    is_filled[n:] = True
    field = _assembled([(tile, result.field) for tile, result in results], n)
    detection = _assembled([(tile, result.detection) for tile, result in results], n)
    nothing = np.empty(0, dtype=np.int64)
    for hole in unseen_holes(cloud, detection, [h.hole for h in holes]):
        reason = f"no tile holds the whole hole: its rim reaches beyond the tiles' halo ({reach:.4g} out)"
        holes.append(FilledHole(hole, nothing, nothing, "none", reason))
    holes.sort(key=lambda filled: int(filled.hole.boundary.min()))
    detection = dataclasses.replace(
        detection, holes=[h.hole for h in holes], borders=[], field=field, sample=None, on_sample=None
    )
    return FillResult(
        merged, np.vstack(new_normals), is_filled, np.concatenate(confidence), holes, detection, field
    )


def unseen_holes(cloud: Cloud, detection: Detection, seen: list[Hole]) -> list[Hole]:
    """The holes too large for any tile to see whole (their rims cross a halo's edge, where
    they run into its cut): the whole cloud's boundary points on no rim a tile found, linked
    and walked into loops as detection does, and each closed loop whose empty side is inside
    it (`hole_frame`). Only boundary points are searched, a small share of the cloud."""
    boundary, d = detection.boundary, detection.boundary.spacing
    points = cloud.points
    taken = np.zeros(len(points), dtype=bool)
    for hole in seen:
        taken[np.concatenate([hole.boundary, *hole.islands])] = True
    members = np.flatnonzero(boundary.mask & ~taken)
    defaults = inspect.signature(detect_holes).parameters  # detection's link and smallest loop
    link = defaults["link"].default * d
    i, j = linked_pairs(points, members, boundary.gap_directions, link)
    sample = SortedByX.of(cloud.spread(50_000))
    found = []
    for group in groups(components(len(members), i, j), min_size=defaults["min_points"].default):
        loop, closed = order_loop(points, members[group], boundary, link)
        frame = Frame.fit(points, boundary.normals, loop)
        seen_in = hole_frame(points, boundary.gap_directions, loop, frame, d) if closed else None
        if seen_in is not None:
            found.append(
                hole_of_loop(
                    points, loop, "closed", [], seen_in, detection.features, boundary.normals, d, sample
                )
            )
    return found


def _mapped_hole(hole: Hole, region: Indices) -> Hole:
    return dataclasses.replace(
        hole,
        boundary=region[hole.boundary],
        islands=[region[island] for island in hole.islands],
        feature_ends=region[hole.feature_ends],
    )


def _assembled(parts: list[tuple[Tile, Any]], n: int) -> Any:
    """One whole-cloud record (a TensorField, Boundary, Features or Detection) from the tiles'
    records: each per-point array taken from the tiles' cores, index lists mapped to the whole
    cloud and kept by the tile holding their first point; everything else as the first tile's
    (the tiles share the cloud's spacing and statistics)."""
    first = parts[0][1]
    changes = {}
    for field in dataclasses.fields(first):
        value = getattr(first, field.name)
        if field.name in ("holes", "borders", "field", "sample", "on_sample"):
            continue  # the whole cloud's are set apart
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            changes[field.name] = _assembled([(tile, getattr(r, field.name)) for tile, r in parts], n)
        elif isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == len(parts[0][0].region):
            whole = np.zeros((n, *value.shape[1:]), dtype=value.dtype)
            for tile, record in parts:
                core = np.isin(tile.region, tile.core)
                whole[tile.region[core]] = getattr(record, field.name)[core]
            changes[field.name] = whole
        elif isinstance(value, list) and field.name in ("sets", "loops"):
            changes[field.name] = [
                tile.region[chain]
                for tile, record in parts
                for chain in getattr(record, field.name)
                if len(chain) and np.isin(tile.region[chain[0]], tile.core)
            ]
    return dataclasses.replace(first, **changes)
