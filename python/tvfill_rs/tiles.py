"""A large cloud filled tile by tile (``fill_holes(..., tile_points=N)``): the cloud is split
into boxes of about N points, each filled from itself and a halo around it (a `TileJob`, run
here or as a task of a Dask cluster), and the tiles' results are put together as the whole
cloud's.

Every tile is searched as a tile of the whole cloud (`Cloud.tile`, `WholeCloud`: the whole
cloud's spacing, sampling statistics and even subset), so that a point's field, boundary
criteria and features depend only on the points within their reach, which the halo holds.
Each hole belongs to the tile holding the first of its rim points (by input index) and is
filled there. The result is the untiled fill's: the same holes and new points
(docs/method.md §1, Tiles).
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from ._geometry import Frame
from ._graph import components, groups
from .boundary import Boundary
from .cloud import Cloud, WholeCloud
from .errors import InvalidParameterError
from .holes import Detection, Hole, detect_holes
from .holes.classify import SortedByX, hole_frame, hole_of_loop
from .holes.loops import linked_pairs, order_loop
from .holes.sampling import even_subset_at, subset_distance
from .voting import DEFAULT_SIGMA_PER_SPACING, VOTE_REACH

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: The largest hole radius a tile's halo makes room for by default, in spacings (a hole whose
#: rim reaches farther out of its tile is left unfilled, with the reason; `max_hole_radius`
#: sets it instead).
TILE_HOLE_RADIUS = 40.0

#: Why a fill in tiles cannot fill the notches of a scan's border.
UNCLOSED_WITH_TILES = "fill_unclosed needs the scan's whole border: it cannot be used with tiles"


def checked_tile_points(tile_points: Any, fill_unclosed: bool) -> int:
    """`tile_points` checked (at least 1000), where a fill in tiles can do what is asked."""
    if fill_unclosed:
        raise InvalidParameterError(UNCLOSED_WITH_TILES)
    return _validate.count(tile_points, "tile_points", minimum=1000)


def rim_reach(max_hole_radius: float | None, d: float) -> float:
    """How far a hole's rim may reach out of its tile and its fill be the untiled one: twice
    the largest radius filled (`max_hole_radius`, else TILE_HOLE_RADIUS d)."""
    return 2 * (max_hole_radius if max_hole_radius is not None else TILE_HOLE_RADIUS * d)


def tile_halo(sigma: float | None, max_hole_radius: float | None, d: float) -> float:
    """The halo of a cloud's tiles (`halo_width`) at the fill's voting scale (`sigma`, else
    the default for spacing `d`)."""
    scale = sigma if sigma is not None else DEFAULT_SIGMA_PER_SPACING * d
    return halo_width(scale, d, rim_reach(max_hole_radius, d))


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


#: The boxes are cut from this many of the cloud's points: those of smallest coordinate hash
#: (`hashed_sample`), the same for any order of the points and picked from a stream of them.
BOX_POINTS = 50_000


def hashed_sample(points: Array, count: int = BOX_POINTS) -> Indices:
    """The indices of the `count` points of smallest coordinate hash (all, for fewer points)."""
    if len(points) <= count:
        return np.arange(len(points))
    return np.sort(np.argpartition(_core.coordinate_hashes(points), count)[:count])


def boxes_of(sample: Array, count: int, tile_points: int) -> list[tuple[Array, Array]]:
    """Boxes (low, high) of about `tile_points` of a cloud's `count` points each, from points
    `sample`d from it (`hashed_sample`; all of them: at most `tile_points` each): each box
    halved at the median of its longest side, in coordinates alone. They cover all space; a
    point belongs to the box with ``low <= p < high``."""
    most = max(1, tile_points * len(sample) // count)
    boxes: list[tuple[Array, Array]] = []
    pending = [(np.full(3, -np.inf), np.full(3, np.inf), sample)]
    while pending:
        low, high, inside = pending.pop()  # never empty: a cut leaves points on both sides
        axis = int(np.argmax(np.ptp(inside, axis=0)))
        cut = float(np.partition(inside[:, axis], len(inside) // 2)[len(inside) // 2])
        below = inside[:, axis] < cut
        if len(inside) <= most or not below.any():  # all equal along the axis: no cut
            boxes.append((low, high))
            continue
        upper, lower = low.copy(), high.copy()
        lower[axis], upper[axis] = cut, cut
        pending += [(upper, high, inside[~below]), (low, lower, inside[below])]
    boxes.sort(key=lambda box: tuple(box[0]))
    return boxes


def in_box(points: Array, low: Array, high: Array) -> NDArray[np.bool_]:
    """Which of `points` belong to the box: ``low <= p < high``."""
    return np.all((points >= low) & (points < high), axis=1)


def near_box(points: Array, low: Array, high: Array, margin: float) -> NDArray[np.bool_]:
    """Which of `points` are in the closed box grown by `margin` on every side."""
    return np.all((points >= low - margin) & (points <= high + margin), axis=1)


def tiles_of(points: Array, tile_points: int, halo: float) -> list[Tile]:
    """The cloud cut into boxes of about `tile_points` points (`boxes_of`), each with the
    points within `halo` of it."""
    return [
        Tile(
            low,
            high,
            np.flatnonzero(in_box(points, low, high)),
            np.flatnonzero(near_box(points, low, high, halo)),
        )
        for low, high in boxes_of(points[hashed_sample(points)], len(points), tile_points)
    ]


@dataclasses.dataclass(frozen=True, eq=False)
class TileJob:
    """Everything the fill of one tile needs (picklable: a task of a Dask cluster)."""

    tile: Tile
    points: Array  #: the region's points
    whole: WholeCloud  #: what the tile knows of the whole cloud
    normals: Array | None  #: the region's given normals
    sigma: float | None
    max_hole_radius: float | None
    reach: float  #: how far a rim may reach out of the box and its fill be the untiled one
    workers: int | None


def tile_jobs(
    cloud: Cloud,
    tile_points: int,
    normals: Array | None,
    sigma: float | None,
    max_hole_radius: float | None,
    workers: int | None,
) -> list[TileJob]:
    """The cloud's tiles, each as a job for `fill_tile`."""
    d = cloud.spacing(workers)
    reach = rim_reach(max_hole_radius, d)
    tiles = tiles_of(cloud.points, tile_points, tile_halo(sigma, max_hole_radius, d))
    whole, subset = whole_of(cloud)
    jobs = []
    for tile in tiles:
        own = whole
        if subset is not None:
            own = dataclasses.replace(
                whole, subset=(np.flatnonzero(np.isin(tile.region, subset[0])), subset[1])
            )
        given = None if normals is None else normals[tile.region]
        jobs.append(
            TileJob(tile, cloud.points[tile.region], own, given, sigma, max_hole_radius, reach, workers)
        )
    return jobs


def whole_of(cloud: Cloud) -> tuple[WholeCloud, tuple[Indices, WholeCloud] | None]:
    """What every tile of `cloud` knows of it, and the cloud's even subset (indices, record)
    where holes are searched on one: thinned once, for all the tiles."""
    base = WholeCloud(cloud.statistics(), cloud.spread())
    distance = subset_distance(cloud, cloud.spacing(), cloud.area_per_point, cloud.duplicate_share)
    if distance is None:
        return base, None
    sample = even_subset_at(cloud, distance)
    subset = Cloud.of(cloud.points[sample])
    return base, (sample, WholeCloud(subset.statistics(), subset.spread()))


def filled_region(job: TileJob) -> tuple[Any, NDArray[np.bool_]]:
    """The FillResult of a tile's region, in which only the holes the tile owns are filled
    (the first of their rim points in its box; each left unfilled with the reason where its
    rim reaches farther out of the box than the halo makes exact), and which of the region's
    points are the tile's own."""
    from .pipeline import fill_cloud

    tile, region = job.tile, job.tile.region
    part = Cloud.tile(job.points, job.whole, job.workers)
    in_core = np.isin(region, tile.core)

    def owns(hole: Hole) -> bool:
        first = hole.boundary[np.argmin(region[hole.boundary])]
        return hole.kind != "unclosed" and bool(in_core[first])

    def refuse(hole: Hole) -> str | None:
        rim = job.points[np.concatenate([hole.boundary, *hole.islands])]
        beyond = np.maximum(np.maximum(tile.low - rim, rim - tile.high), 0.0).max()
        if beyond > job.reach:
            return f"its rim reaches {beyond:.4g} out of its tile, beyond the halo's {job.reach:.4g}"
        return None

    return fill_cloud(part, job.normals, job.sigma, job.max_hole_radius, job.workers, owns, refuse), in_core


def fill_tile(job: TileJob) -> Any:
    """The TileFill of one tile (`filled_region`): its own points' values and its holes."""
    region = job.tile.region
    result, in_core = filled_region(job)
    # Only the tile's own points' values go back (its halo's are other tiles'), indices in the
    # whole cloud: half the memory of the region's, and what a cluster sends.
    first_new = len(region)
    return TileFill(
        region[in_core],
        result.normals[:first_new][in_core],
        kept_rows(result.field, in_core, region),
        kept_rows(result.detection, in_core, region),
        given_holes(result, region),
        result.points[first_new:],
        result.normals[first_new:],
        result.confidence[first_new:],
    )


def given_holes(result: Any, region: Indices) -> list[Any]:
    """The FilledHoles of a tile's region fill, in the whole cloud's indices, their new points
    counted from the first new point."""
    first_new = len(region)
    return [
        dataclasses.replace(
            filled,
            hole=mapped_hole(filled.hole, region),
            new_points=filled.new_points - first_new,
            feature_points=filled.feature_points - first_new,
        )
        for filled in result.holes
    ]


@dataclasses.dataclass(frozen=True, eq=False)
class TileFill:
    """What the fill of a tile gives back: its own points' values and its holes, indexed in
    the whole cloud; the new points of its holes (their ``new_points`` index these)."""

    core: Indices
    normals: Array  #: of the core's points
    field: Any  #: TensorField of the core's points
    detection: Any  #: Detection of the core's points (its hole list empty: see `holes`)
    holes: list[Any]  #: FilledHole, hole indices in the whole cloud
    points: Array  #: the new points
    new_normals: Array
    confidence: Array


def merged(cloud: Cloud, jobs: list[TileJob], fills: Iterable[TileFill]) -> Any:
    """The whole cloud's FillResult from its tiles' (`fill_tile`, in any order), each put in
    place as it comes and then let go: the whole cloud's records and one tile's at a time."""
    from .pipeline import FilledHole, FillResult

    n = len(cloud)
    normals = np.zeros((n, 3))
    field = detection = None
    owned = []
    for fill in fills:
        if field is None:
            rows = len(fill.core)
            field, detection = (
                allocated_record(fill.field, n, rows),
                allocated_record(fill.detection, n, rows),
            )
        normals[fill.core] = fill.normals
        place_rows(field, fill.field, fill.core)
        place_rows(detection, fill.detection, fill.core)
        owned += [(filled, fill.points, fill.new_normals, fill.confidence) for filled in fill.holes]
    if field is None or detection is None:
        raise ValueError("a cloud cut into no tiles")  # tiles_of always gives one at least
    _in_order(detection)  # tiles come in any order: their edge sets and loops by first point
    # The holes in the order of their first rim points (by index): the same for any tiling.
    owned.sort(key=lambda each: int(each[0].hole.boundary.min()))
    points, new_normals, confidence, holes, count = [cloud.points], [normals], [np.ones(n)], [], n
    for filled, new, their_normals, trust in owned:
        added = np.arange(count, count + len(filled.new_points))
        on_feature = np.isin(filled.new_points, filled.feature_points)
        holes.append(FilledHole(filled.hole, added, added[on_feature], filled.method, filled.reason))
        points.append(new[filled.new_points])
        new_normals.append(their_normals[filled.new_points])
        confidence.append(trust[filled.new_points])
        count += len(added)
    merged_points = np.vstack(points)
    is_filled = np.zeros(len(merged_points), dtype=bool)
    is_filled[n:] = True
    nothing = np.empty(0, dtype=np.int64)
    for hole in unseen_holes(cloud, detection, [h.hole for h in holes]):
        holes.append(FilledHole(hole, nothing, nothing, "none", unseen_reason(jobs[0].reach)))
    holes.sort(key=lambda filled: int(filled.hole.boundary.min()))
    detection = dataclasses.replace(detection, holes=[h.hole for h in holes], field=field)
    return FillResult(
        merged_points, np.vstack(new_normals), is_filled, np.concatenate(confidence), holes, detection, field
    )


def unseen_holes(cloud: Cloud, detection: Detection, seen: list[Hole]) -> list[Hole]:
    """The holes too large for any tile to see whole (their rims cross a halo's edge, where
    they run into its cut): the closed loops of the whole cloud's boundary points on no rim a
    tile found (`unseen_loops`), each made a hole as detection makes one."""
    boundary, d = detection.boundary, detection.boundary.spacing
    points = cloud.points
    taken = np.zeros(len(points), dtype=bool)
    for hole in seen:
        taken[np.concatenate([hole.boundary, *hole.islands])] = True
    sample = SortedByX.of(cloud.spread())
    return [
        hole_of_loop(points, loop, "closed", [], seen_in, detection.features, boundary.normals, d, sample)
        for loop, seen_in in unseen_loops(points, boundary, np.flatnonzero(boundary.mask & ~taken))
    ]


def unseen_loops(points: Array, boundary: Boundary, members: Indices) -> list[tuple[Indices, Frame]]:
    """The boundary points `members` linked and walked into loops as detection does, and each
    closed loop whose empty side is inside it (`hole_frame`), with the plane it is seen in.
    Only those points' boundary values are read: `points` and `boundary` may be those points
    alone."""
    d = boundary.spacing
    defaults = inspect.signature(detect_holes).parameters  # detection's link and smallest loop
    link = defaults["link"].default * d
    i, j = linked_pairs(points, members, boundary.gap_directions, link)
    found = []
    for group in groups(components(len(members), i, j), min_size=defaults["min_points"].default):
        loop, closed = order_loop(points, members[group], boundary, link)
        frame = Frame.fit(points, boundary.normals, loop)
        seen_in = hole_frame(points, boundary.gap_directions, loop, frame, d) if closed else None
        if seen_in is not None:
            found.append((loop, seen_in))
    return found


def unseen_reason(reach: float) -> str:
    """Why a hole no tile sees whole is left unfilled."""
    return f"no tile holds the whole hole: its rim reaches beyond the tiles' halo ({reach:.4g} out)"


def mapped_hole(hole: Hole, region: Indices) -> Hole:
    return dataclasses.replace(
        hole,
        boundary=region[hole.boundary],
        islands=[region[island] for island in hole.islands],
        feature_ends=region[hole.feature_ends],
    )


#: Fields of a Detection that a tile does not give back (the whole cloud's are set apart; its
#: field is the tile's own TensorField, given back and placed once).
_NOT_GIVEN: dict[str, Any] = {"holes": [], "borders": [], "field": None, "sample": None, "on_sample": None}

#: The index lists of a record (edge sets, loops): mapped and joined, not placed row by row.
_INDEX_LISTS = ("sets", "loops")


def _is_record(value: Any) -> bool:
    return dataclasses.is_dataclass(value) and not isinstance(value, type)


def kept_rows(record: Any, keep: NDArray[np.bool_], region: Indices) -> Any:
    """A record (TensorField, Boundary, Features, Detection) of a tile's region cut to the
    points `keep`s: its per-point arrays to those rows, its index lists (edge sets, loops) to
    those starting at a kept point, in the whole cloud's indices."""
    changes: dict[str, Any] = {}
    for field in dataclasses.fields(record):
        value = getattr(record, field.name)
        if field.name in _NOT_GIVEN:
            changes[field.name] = _NOT_GIVEN[field.name]
        elif _is_record(value):
            changes[field.name] = kept_rows(value, keep, region)
        elif isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == len(region):
            changes[field.name] = value[keep]
        elif isinstance(value, list) and field.name in _INDEX_LISTS:
            changes[field.name] = [region[chain] for chain in value if len(chain) and keep[chain[0]]]
    return dataclasses.replace(record, **changes)


def allocated_record(record: Any, n: int, rows: int) -> Any:
    """A whole-cloud record shaped like a tile's (`kept_rows`, of `rows` points): zeros for its
    per-point arrays, empty index lists; everything else as the tile's (the tiles share the
    cloud's spacing and statistics)."""
    changes: dict[str, Any] = {}
    for field in dataclasses.fields(record):
        value = getattr(record, field.name)
        if _is_record(value):
            changes[field.name] = allocated_record(value, n, rows)
        elif isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == rows:
            changes[field.name] = np.zeros((n, *value.shape[1:]), dtype=value.dtype)
        elif isinstance(value, list) and field.name in _INDEX_LISTS:
            changes[field.name] = []
    return dataclasses.replace(record, **changes)


def place_rows(whole: Any, record: Any, core: Indices) -> None:
    """Puts a tile's rows (`kept_rows`) in the whole cloud's record (`allocated_record`), in place."""
    for field in dataclasses.fields(record):
        value, target = getattr(record, field.name), getattr(whole, field.name)
        if _is_record(value):
            place_rows(target, value, core)
        elif isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == len(core):
            target[core] = value
        elif isinstance(value, list) and field.name in _INDEX_LISTS:
            target.extend(value)


def _in_order(record: Any) -> None:
    """Sorts a whole-cloud record's index lists (edge sets, loops) by their first point, in place."""
    for field in dataclasses.fields(record):
        value = getattr(record, field.name)
        if _is_record(value):
            _in_order(value)
        elif isinstance(value, list) and field.name in _INDEX_LISTS:
            value.sort(key=lambda chain: int(chain[0]))
