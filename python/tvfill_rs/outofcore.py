"""A cloud too large for memory filled from its file to a file (``tvfill fill BIG.las -o
OUT.las --tile-points N``): read in chunks, filled tile by tile, written as it streams.

Only a chunk of the file, or one tile and its halo, is in memory at a time:

1. a pass over the file counts the points and keeps those of smallest coordinate hash: the
   sample points (as `Cloud` picks them) and the points the tiles' boxes are cut from (as
   `tiles.tiles_of` picks them);
2. a second pass finds the sample points' nearest neighbours chunk by chunk (their sampling
   statistics) and keeps the points spread over the cloud (`Cloud.spread`);
3. a third pass spills each chunk's points into the tiles whose box or halo they are in
   (files in a temporary folder beside the output);
4. each tile then gives its own points' distances to their nearest neighbours (the
   spacing, an exact sum over tiles) and, once the spacing is known, is filled as a tile of
   the whole cloud (`tiles.filled_region`): its holes, their new points and attributes; the
   holes no tile sees whole are found from the tiles' boundary points;
5. the output is written as the input is read once more, each point with its normal, rim
   hole id and the rest, then the new points, hole by hole.

The output is the file of the whole cloud filled in tiles in memory (docs/method.md §1, Out
of core). Not taken (`NeedsMemory` says why; they are filled in memory): clouds that repeat
points exactly, and clouds sampled so irregularly that holes are searched on an even subset
of them (greedy thinning is not local).
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate, io
from .attributes import new_point_attributes
from .boundary import Boundary
from .cloud import SPREAD, Cloud, Statistics, WholeCloud
from .errors import InvalidInputError, InvalidParameterError
from .holes import Hole, detect_holes
from .holes.classify import SortedByX, hole_of_loop
from .holes.sampling import subset_distance
from .pipeline import FilledHole, TileMap
from .progress import Progress
from .scans import FillOptions, checked_output, filled_rows
from .tiles import (
    BOX_POINTS,
    Tile,
    TileJob,
    allocated_record,
    boxes_of,
    checked_tile_points,
    filled_region,
    given_holes,
    in_box,
    kept_rows,
    mapped_hole,
    near_box,
    place_rows,
    rim_reach,
    tile_halo,
    unseen_loops,
    unseen_reason,
)
from .voting import vote

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: Points read from the file at a time.
CHUNK = 1 << 20

#: The tiles are spilled with a halo for a spacing this much larger than the spacing
#: estimated from the sample points (within 2 % of it on the clouds measured; `Sampling`), so
#: that it is wide enough once the spacing is known.
HALO_MARGIN = 1.25


class NeedsMemory(InvalidInputError):
    """A cloud that a fill out of core does not take (see the module): fill it in memory."""


def streams(source: str | os.PathLike[str], target: str | os.PathLike[str]) -> bool:
    """Whether a fill of `source` to `target` can run out of core: LAS/LAZ or binary PLY in
    and out (`io.streams`)."""
    return io.streams(source) and Path(target).suffix.lower() in (".las", ".laz", ".ply")


def fill_if_streams(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    options: FillOptions,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    tile_map: TileMap | None = None,
) -> tuple[StreamedFill | None, str]:
    """`fill_file_streamed` where a fill out of core applies (``options.tile_points`` given,
    LAS/LAZ or binary PLY in and out) and takes the cloud: its result and "". Else None (the
    scan is to be filled in memory) and why out of core does not take it ("" where it does
    not apply)."""
    if options.tile_points is None or not streams(source, target):
        return None, ""
    try:
        return fill_file_streamed(
            source, target, options, workers=workers, progress=progress, tile_map=tile_map
        ), ""
    except NeedsMemory as reason:
        return None, str(reason)


@dataclasses.dataclass(frozen=True)
class StreamedFill:
    """A scan filled out of core: what `ScanFill` tells of one filled in memory."""

    source: Path
    target: Path
    points: int  #: input points
    new_points: int
    spacing: float
    tiles: int
    holes: list[dict[str, Any]]  #: the rows of `scans.fill_table`

    def report(self) -> dict[str, Any]:
        """The scan's entry in a JSON report (as `ScanFill.report`)."""
        return {
            "input": str(self.source),
            "output": str(self.target),
            "points": self.points,
            "new_points": self.new_points,
            "holes": self.holes,
        }


def fill_file_streamed(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    options: FillOptions,
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    tile_map: TileMap | None = None,
) -> StreamedFill:
    """`scans.fill_file` of a cloud too large for memory, in tiles of about
    ``options.tile_points`` points (see the module): the same output file. `tile_map`: how
    the tiles are filled (`fill_tile` of each `TileTask`), like ``map`` (the default), e.g.
    as tasks of a Dask cluster whose workers see the output's folder."""
    source = Path(source)
    target, workers = checked_output(target, [source]), _validate.workers(workers)
    report = progress if progress is not None else Progress(False)
    if options.tile_points is None:
        raise InvalidParameterError("a fill out of core needs tile_points")
    tile_points = checked_tile_points(options.tile_points, options.fill_unclosed)
    if options.scan is not None:
        raise InvalidParameterError(f"{source}: only E57 files hold several scans to choose from")
    sigma = None if options.sigma is None else _validate.positive(options.sigma, "sigma")
    largest = options.max_hole_radius
    limit = None if largest is None else _validate.positive(largest, "max_hole_radius")
    with report.stage(f"sampling {source}"):
        survey = _survey(source)
        whole = _sampled(source, survey, workers)
    folder = target.parent if str(target.parent) else Path(".")
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{target.name}.tiles.") as spill:
        tiles = _Tiles(Path(spill), source, survey, tile_points)
        with report.stage(f"spilling {survey.count} points into {len(tiles.boxes)} tiles"):
            tiles.spill(tile_halo(sigma, limit, HALO_MARGIN * whole.statistics[4]))
        with report.stage("the spacing"):
            whole = _with_spacing(tiles, whole, workers)
        d = whole.statistics[0]
        halo = tile_halo(sigma, limit, d)
        if halo > tiles.halo:  # the estimate was far off: spilled again, wide enough
            with report.stage("spilling again with a wider halo"):
                tiles.spill(halo)
        _check_searched_whole(whole, source)
        settings = _Settings(whole, sigma, limit, halo, rim_reach(limit, d))
        tasks = [TileTask(tiles, number, settings, workers) for number in range(len(tiles.boxes))]
        steps = report.steps("filling tiles", len(tasks), "tile")
        try:
            for found in (tile_map or map)(fill_tile, tasks):
                steps.done(f"{found} hole(s)")
        finally:
            steps.close()
        with report.stage("holes no tile holds whole"):
            owned = _holes(tiles, settings, workers)
        with report.stage(f"writing {target}"):
            holes, new = _write(tiles, owned, target)
    return StreamedFill(source, target, survey.count, new, d, len(tiles.boxes), filled_rows(holes, d))


@dataclasses.dataclass(frozen=True)
class _Settings:
    """How every tile is filled."""

    whole: WholeCloud
    sigma: float | None
    limit: float | None  #: max_hole_radius
    halo: float
    reach: float  #: how far a hole's rim may reach out of its tile


@dataclasses.dataclass(frozen=True)
class TileTask:
    """The fill of one tile out of core (`fill_tile`): picklable, a task of a Dask cluster
    whose workers see the tiles' folder."""

    tiles: _Tiles
    number: int
    settings: _Settings
    workers: int | None


@dataclasses.dataclass
class _Survey:
    """What the first pass over the file finds."""

    count: int
    template: io.PointCloud  #: no points; the file's attributes (their dtypes) and metadata
    lowest: Array  #: the lowest corner of the points
    sample: Indices  #: the sample points' indices, in the order `Cloud` takes them
    sample_points: Array
    box_points: Array  #: the points the tiles' boxes are cut from (`tiles.hashed_sample`)


def _survey(source: Path) -> _Survey:
    """The count of points, the sample points (those of smallest (coordinate hash, index)) and
    the points the boxes are cut from (the BOX_POINTS of smallest hash)."""
    keep = max(BOX_POINTS, int(_core.SAMPLE_POINTS))
    hashes = np.empty(0, dtype=np.uint64)
    indices = np.empty(0, dtype=np.int64)
    points = np.empty((0, 3))
    count, template, lowest = 0, None, np.full(3, np.inf)
    for start, chunk in _chunks(source):
        lowest = np.minimum(lowest, chunk.points.min(axis=0, initial=np.inf))
        if template is None:
            attributes = {name: values[:0] for name, values in chunk.attributes.items()}
            template = io.PointCloud(chunk.points[:0], attributes, chunk.metadata)
        hashes = np.concatenate([hashes, _core.coordinate_hashes(np.ascontiguousarray(chunk.points))])
        count = start + len(chunk)
        indices = np.concatenate([indices, np.arange(start, count)])
        points = np.concatenate([points, chunk.points])
        if len(hashes) > keep:  # equal hashes are equal points: either is the same sample
            smallest = np.argpartition(hashes, keep)[:keep]
            hashes, indices, points = hashes[smallest], indices[smallest], points[smallest]
    if count < 17 or template is None:
        raise InvalidInputError(f"{source}: points has {count} points, at least 17 are needed")
    order = np.lexsort((indices, hashes))
    sample = order[: int(_core.SAMPLE_POINTS)]
    return _Survey(count, template, lowest, indices[sample], np.ascontiguousarray(points[sample]), points)


def _chunks(source: Path) -> Iterator[tuple[int, io.PointCloud]]:
    """The file's chunks, each with the index of its first point."""
    start = 0
    for chunk in io.read_chunks(source, CHUNK):
        yield start, chunk
        start += len(chunk)


def _sampled(source: Path, survey: _Survey, workers: int | None) -> WholeCloud:
    """The whole cloud's sampling statistics (its spacing still 0: see `_with_spacing`) and
    points spread over it, from a pass over the file: each chunk's nearest neighbours of the
    sample points, the nearest of them all kept (the point itself left out)."""
    width = min(int(_core.SAMPLE_NEIGHBOURS), survey.count - 1)
    nearest = np.full((len(survey.sample), width), np.inf)
    step = max(1, survey.count // SPREAD)
    spread = []
    for start, chunk in _chunks(source):
        spread.append(chunk.points[(-start) % step :: step])
        index = _core.Cloud(np.ascontiguousarray(chunk.points), workers)
        found, distances = index.knn(survey.sample_points, min(width + 1, len(chunk)), workers)
        distances[found + start == survey.sample[:, None]] = np.inf  # the point itself
        nearest = np.sort(np.concatenate([nearest, distances], axis=1), axis=1)[:, :width]
    sampling = _core.sampling_of_neighbours(np.ascontiguousarray(nearest))
    return WholeCloud((0.0, *sampling), np.concatenate(spread))


class _Tiles:
    """The tiles of a cloud spilled to files: each tile's points, their indices in the cloud
    and their attributes, in file order, within `halo` of its box."""

    def __init__(self, folder: Path, source: Path, survey: _Survey, tile_points: int):
        self.folder, self.source = folder, source
        self.count, self.template, self.lowest = survey.count, survey.template, survey.lowest
        self.boxes = boxes_of(survey.box_points, survey.count, tile_points)
        self.names = list(survey.template.attributes)
        self.halo = 0.0

    def spill(self, halo: float) -> None:
        """Writes every tile's points (those within `halo` of its box), replacing any before.
        A chunk's points are sent down the boxes' cuts (`_cuts`), each to the side whose boxes
        it may be near, and tested against the boxes it reaches: work in proportion to the
        points and the depth of the cuts, not to the points times the tiles."""
        for path in self.folder.glob("region-*"):
            path.unlink()
        self.halo = halo
        cuts = _cuts(self.boxes, list(range(len(self.boxes))))
        for start, chunk in _chunks(self.source):
            pending = [(cuts, np.arange(len(chunk)))]
            while pending:
                node, rows = pending.pop()
                if isinstance(node, int):
                    self._append(node, chunk, start, rows)
                    continue
                axis, value, below, above = node
                along = chunk.points[rows, axis]
                pending += [(below, rows[along <= value + halo]), (above, rows[along >= value - halo])]

    def _append(self, number: int, chunk: io.PointCloud, start: int, rows: Indices) -> None:
        """Appends the chunk's points `rows` that are near tile `number`'s box to its files."""
        low, high = self.boxes[number]
        rows = rows[near_box(chunk.points[rows], low, high, self.halo)]
        if len(rows) == 0:
            return
        columns = [chunk.points[rows], rows + start]
        columns += [chunk.attributes[name][rows] for name in self.names]
        for column, values in enumerate(columns):
            with open(self._path(number, column), "ab") as handle:
                handle.write(np.ascontiguousarray(values).tobytes())

    def region(self, number: int, attributes: bool = True) -> tuple[Array, Indices, dict[str, NDArray[Any]]]:
        """A tile's spilled points, their indices in the cloud and (if asked) their attributes."""
        points = np.fromfile(self._path(number, 0), dtype=np.float64).reshape(-1, 3)
        indices = np.fromfile(self._path(number, 1), dtype=np.int64)
        values_of = {}
        for column, name in enumerate(self.names if attributes else [], start=2):
            like = self.template.attributes[name]
            values = np.fromfile(self._path(number, column), dtype=like.dtype)
            values_of[name] = values.reshape(-1, *like.shape[1:])
        return points, indices, values_of

    def _path(self, number: int, column: int) -> Path:
        return self.folder / f"region-{number}.{column}"

    def saved(self, number: int, name: str) -> Path:
        """Where a tile's result `name` is kept."""
        return self.folder / f"tile-{number}.{name}"


#: A tile's number, or a cut (axis, value, the boxes below it, those above it).
_Cuts = int | tuple[int, float, Any, Any]


def _cuts(boxes: list[tuple[Array, Array]], members: list[int]) -> _Cuts:
    """The cuts that split the boxes `members` (which tile all space, each a box of
    `tiles.boxes_of`): at each, a plane that every box lies on one side of."""
    if len(members) == 1:
        return members[0]
    lows = np.array([boxes[m][0] for m in members])
    highs = np.array([boxes[m][1] for m in members])
    for axis in range(3):
        for value in np.unique(lows[:, axis][np.isfinite(lows[:, axis])]):
            below = highs[:, axis] <= value
            if below.any() and np.all(below | (lows[:, axis] >= value)):  # boxes on both sides
                return (
                    axis,
                    float(value),
                    _cuts(boxes, [m for m, b in zip(members, below) if b]),
                    _cuts(boxes, [m for m, b in zip(members, below) if not b]),
                )
    raise ValueError("boxes that no plane splits")  # boxes_of cuts by planes: never


def _with_spacing(tiles: _Tiles, whole: WholeCloud, workers: int | None) -> WholeCloud:
    """`whole` with the cloud's spacing: the exact sum over the tiles of their own points'
    distances to their nearest non-duplicate (found in the tile's halo, or for a point with
    none that near, by a pass over the file). Refuses a cloud that repeats points exactly."""
    statistics, area = whole.statistics, whole.statistics[2]
    total, far_points = 0, []
    for number, (low, high) in enumerate(tiles.boxes):
        points, indices, _ = tiles.region(number, attributes=False)
        if len(points) == 0:
            continue
        core = in_box(points, low, high)
        index = _core.Cloud.with_statistics(points, statistics, workers)
        if np.any(index.first_equal(workers)[core] != np.flatnonzero(core)):
            raise NeedsMemory(
                f"{tiles.source}: the cloud repeats points exactly (a fill out of core needs distinct points)"
            )
        distances = index.distinct_distances(workers)[core]
        far = (distances == 0) | (distances > tiles.halo)  # its nearest may lie beyond the halo
        far_points.append(points[core][far])
        total += _spacing_sum(distances[~far], area)
    far = np.concatenate(far_points) if far_points else np.empty((0, 3))
    if len(far):
        total += _spacing_sum(_nearest_distinct(tiles.source, far, statistics[1], workers), area)
    spacing = _core.spacing_from_sum(total >> 64, total & ((1 << 64) - 1), tiles.count, area)
    return dataclasses.replace(whole, statistics=(spacing, *statistics[1:]))


def _spacing_sum(distances: Array, area: float) -> int:
    """The spacing's exact sum of `distances` (`_core.spacing_sum`) as one integer."""
    high, low = _core.spacing_sum(np.ascontiguousarray(distances), area)
    return (high << 64) | low


def _nearest_distinct(source: Path, queries: Array, floor2: float, workers: int | None) -> Array:
    """Each query point's distance to its nearest point of the file farther than the
    duplicate floor (0 if none of the nearest 17 of any chunk is): what `distinct_distances`
    gives, for the few points whose nearest neighbour lies beyond their tile's halo."""
    queries = np.ascontiguousarray(queries)
    best = np.full(len(queries), np.inf)
    for _, chunk in _chunks(source):
        index = _core.Cloud(np.ascontiguousarray(chunk.points), workers)
        _, distances = index.knn(queries, min(17, len(chunk)), workers)
        beyond = np.where(distances * distances > floor2, distances, np.inf)
        best = np.minimum(best, beyond.min(axis=1))
    return np.where(np.isfinite(best), best, 0.0)


def _check_searched_whole(whole: WholeCloud, source: Path) -> None:
    """Refuses a cloud whose holes are searched on an even subset (`subset_distance`)."""
    statistics: Statistics = whole.statistics
    probe = Cloud.tile(whole.spread[:17], whole)
    if subset_distance(probe, statistics[0], statistics[2], statistics[3]) is not None:
        raise NeedsMemory(
            f"{source}: the cloud is sampled irregularly or with duplicated points (its holes are "
            "searched on an even subset, which a fill out of core cannot take)"
        )


def fill_tile(task: TileTask) -> int:
    """Fills one tile and keeps what it gives: its own points' normals and boundary points
    (their values, for `_holes`), its holes (indices in the cloud) and their new points with
    their normals, confidence and attributes. Returns the number of its holes."""
    tiles, number, settings = task.tiles, task.number, task.settings
    low, high = tiles.boxes[number]
    points, indices, attributes = tiles.region(number)
    inside = near_box(points, low, high, settings.halo)
    points, indices = points[inside], indices[inside]
    attributes = {name: values[inside] for name, values in attributes.items()}
    core = in_box(points, low, high)
    holes: list[FilledHole] = []
    normals, new = np.empty((0, 3)), {"points": np.empty((0, 3))}
    boundary = None
    if core.any():
        tile = Tile(low, high, indices[core], indices)
        job = TileJob(
            tile,
            points,
            settings.whole,
            None,
            settings.sigma,
            settings.limit,
            settings.reach,
            task.workers,
        )
        result, in_core = filled_region(job)
        first_new = len(points)
        normals = result.normals[:first_new][in_core]
        on_boundary = in_core & result.detection.boundary.mask
        boundary = (
            indices[on_boundary],
            points[on_boundary],
            kept_rows(result.detection.boundary, on_boundary, indices),
        )
        holes = given_holes(result, indices)
        new = {
            "points": result.points[first_new:],
            "normals": result.normals[first_new:],
            "confidence": result.confidence[first_new:],
        }
        if attributes and result.is_filled.any():
            extended = new_point_attributes(attributes, result)
            new.update((f"attribute-{name}", extended[name][first_new:]) for name in tiles.names)
    np.save(tiles.saved(number, "core.npy"), indices[core])
    np.save(tiles.saved(number, "core-normals.npy"), normals)
    for name, values in new.items():
        np.save(tiles.saved(number, f"{name}.npy"), values)
    with open(tiles.saved(number, "holes.pickle"), "wb") as handle:
        pickle.dump((holes, boundary), handle)
    return len(holes)


#: A hole and the tile whose files hold its new points (-1: none).
_Owned = tuple[FilledHole, int]


def _holes(tiles: _Tiles, settings: _Settings, workers: int | None) -> list[_Owned]:
    """Every tile's holes and those too large for any tile to see whole (`tiles.unseen_holes`),
    in the order of their first rim points."""
    owned: list[_Owned] = []
    boundaries = []
    for number in range(len(tiles.boxes)):
        with open(tiles.saved(number, "holes.pickle"), "rb") as handle:
            holes, boundary = pickle.load(handle)
        owned += [(filled, number) for filled in holes]
        if boundary is not None and len(boundary[0]):
            boundaries.append(boundary)
    if boundaries:
        nothing = np.empty(0, dtype=np.int64)
        reason = unseen_reason(settings.reach)
        for hole in _unseen(tiles, boundaries, [filled.hole for filled, _ in owned], settings, workers):
            owned.append((FilledHole(hole, nothing, nothing, "none", reason), -1))
    owned.sort(key=lambda each: int(each[0].hole.boundary.min()))
    return owned


def _unseen(
    tiles: _Tiles,
    boundaries: list[tuple[Indices, Array, Boundary]],
    seen: list[Hole],
    settings: _Settings,
    workers: int | None,
) -> list[Hole]:
    """`tiles.unseen_holes` out of core: the loops of the cloud's boundary points on no rim a
    tile found (`unseen_loops`, from the tiles' boundary points alone), each made a hole in
    a tile of its own: the points within the halo of the loop's box."""
    indices = np.concatenate([part[0] for part in boundaries])
    order = np.argsort(indices)
    indices, points = indices[order], np.concatenate([part[1] for part in boundaries])[order]
    first = boundaries[0][2]
    boundary = allocated_record(first, len(indices), len(boundaries[0][0]))
    for part_indices, _, record in boundaries:
        place_rows(boundary, record, np.searchsorted(indices, part_indices))
    taken = np.zeros(len(indices), dtype=bool)
    for hole in seen:
        rim = np.concatenate([hole.boundary, *hole.islands])
        at = np.searchsorted(indices, rim).clip(max=len(indices) - 1)
        taken[at[indices[at] == rim]] = True
    found = []
    for loop, seen_in in unseen_loops(points, boundary, np.flatnonzero(~taken)):
        low, high = points[loop].min(axis=0), points[loop].max(axis=0)
        region_points, region = _points_near(tiles, low, high, settings.halo)
        cloud = Cloud.tile(region_points, settings.whole, workers)
        field = vote(cloud, sigma=settings.sigma, workers=workers, stick_field=True)
        detection = detect_holes(cloud, field, workers=workers)
        d = detection.boundary.spacing
        sample = SortedByX.of(settings.whole.spread)
        rim = np.searchsorted(region, indices[loop])
        hole = hole_of_loop(
            region_points,
            rim,
            "closed",
            [],
            seen_in,
            detection.features,
            detection.boundary.normals,
            d,
            sample,
        )
        found.append(mapped_hole(hole, region))
    return found


def _points_near(tiles: _Tiles, low: Array, high: Array, margin: float) -> tuple[Array, Indices]:
    """The cloud's points within `margin` of the box (low, high) and their indices, in order:
    the own points among them of each tile whose box comes that near, from its spilled files."""
    points, indices = [np.empty((0, 3))], [np.empty(0, dtype=np.int64)]
    for number, (tile_low, tile_high) in enumerate(tiles.boxes):
        if np.any(tile_low > high + margin) or np.any(tile_high < low - margin):
            continue
        spilled, spilled_indices, _ = tiles.region(number, attributes=False)
        chosen = in_box(spilled, tile_low, tile_high) & near_box(spilled, low, high, margin)
        points.append(spilled[chosen])
        indices.append(spilled_indices[chosen])
    order = np.argsort(np.concatenate(indices))
    return np.concatenate(points)[order], np.concatenate(indices)[order]


def _write(tiles: _Tiles, owned: list[_Owned], target: Path) -> tuple[list[FilledHole], int]:
    """Writes the filled cloud as `attributes.filled_cloud` makes it: the input points in
    order with their attributes, normals, ``is_filled``, ``confidence`` and ``hole_id``, then
    the new points hole by hole (`owned`, in the order of their first rim points). Returns
    the holes (new point indices in the output) and the number of new points. What is read
    back from the tiles' files is read a chunk, a hole or a tile's new points at a time."""
    n, template = tiles.count, tiles.template
    holes, count = [], n
    for filled, _ in owned:
        added = np.arange(count, count + len(filled.new_points))
        on_feature = np.isin(filled.new_points, filled.feature_points)
        holes.append(FilledHole(filled.hole, added, added[on_feature], filled.method, filled.reason))
        count += len(added)
    lowest = tiles.lowest  # of the input points and every tile's new points
    for number in range(len(tiles.boxes)):
        lowest = np.minimum(lowest, np.load(tiles.saved(number, "points.npy")).min(axis=0, initial=np.inf))
    rims, rim_holes = _rims(owned)
    starts = np.arange(0, n, CHUNK)
    # Where each chunk's points start among each tile's own points (its core, increasing).
    cores = [
        np.searchsorted(np.load(tiles.saved(t, "core.npy")), [*starts, n]) for t in range(len(tiles.boxes))
    ]
    like = _output_cloud(template, np.empty((0, 3)), np.empty(0), np.empty(0, dtype=np.int32), 0)
    with io.streamed(target, like, count, lowest) as write:
        for c, (start, chunk) in enumerate(_chunks(tiles.source)):
            end = start + len(chunk)
            if start != starts[min(c, len(starts) - 1)]:
                raise ValueError(f"{tiles.source}: read in chunks of other than {CHUNK} points")
            normals = np.zeros((len(chunk), 3))
            for number, bounds in enumerate(cores):  # each tile's own points in the chunk
                first, last = bounds[c], bounds[c + 1]
                if first < last:
                    rows = _npy_rows(tiles.saved(number, "core.npy"), first, last)
                    normals[rows - start] = _npy_rows(tiles.saved(number, "core-normals.npy"), first, last)
            hole_id = np.full(len(chunk), -1, dtype=np.int32)
            first, last = np.searchsorted(rims, [start, end])
            hole_id[rims[first:last] - start] = rim_holes[first:last]
            write(_output_cloud(chunk, normals, np.ones(len(chunk)), hole_id, 0))
        for h, (filled, number) in enumerate(owned):
            chosen = filled.new_points
            if len(chosen) == 0:
                continue
            attributes = {name: _new_rows(tiles, number, f"attribute-{name}", chosen) for name in tiles.names}
            new = io.PointCloud(_new_rows(tiles, number, "points", chosen), attributes, template.metadata)
            trust = _new_rows(tiles, number, "confidence", chosen)
            their_normals = _new_rows(tiles, number, "normals", chosen)
            write(_output_cloud(new, their_normals, trust, np.full(len(chosen), h, dtype=np.int32), 1))
    return holes, count - n


def _rims(owned: list[_Owned]) -> tuple[Indices, NDArray[np.int32]]:
    """The input points on the holes' rims, increasing, and the hole each is on (the later of
    two, as `Detection.hole_ids` has it)."""
    parts = [np.concatenate([f.hole.boundary, *f.hole.islands]) for f, _ in owned] or [np.empty(0, np.int64)]
    rims = np.concatenate(parts)
    ids = np.repeat(np.arange(len(parts), dtype=np.int32), [len(part) for part in parts])
    order = np.argsort(rims, kind="stable")
    rims, ids = rims[order], ids[order]
    last = np.r_[rims[1:] != rims[:-1], True]  # of equal points, the later hole's
    return rims[last], ids[last]


def _new_rows(tiles: _Tiles, number: int, name: str, chosen: Indices) -> NDArray[Any]:
    """The rows `chosen` of a tile's kept array of new points `name` (read from the first of
    them to the last)."""
    first, last = int(chosen.min()), int(chosen.max()) + 1
    return _npy_rows(tiles.saved(number, f"{name}.npy"), first, last)[chosen - first]


def _npy_rows(path: Path, first: int, last: int) -> NDArray[Any]:
    """Rows `first` to `last` (excluded) of the array in the .npy file `path`, read (a memory
    map's pages would stay resident)."""
    with open(path, "rb") as handle:
        version = np.lib.format.read_magic(handle)
        read_header = (
            np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        )
        shape, _, dtype = read_header(handle)
        width = int(np.prod(shape[1:], dtype=np.int64))
        handle.seek(handle.tell() + first * width * dtype.itemsize)
        return np.fromfile(handle, dtype=dtype, count=(last - first) * width).reshape(-1, *shape[1:])


def _output_cloud(
    cloud: io.PointCloud, normals: Array, confidence: Array, hole_id: NDArray[np.int32], is_filled: int
) -> io.PointCloud:
    """A chunk of the output: `cloud`'s points and attributes (its own normals if it has
    them), then normals, ``is_filled``, ``confidence`` and ``hole_id``."""
    attributes = dict(cloud.attributes)
    attributes.setdefault("normals", np.asarray(normals))
    attributes["is_filled"] = np.full(len(cloud), is_filled, dtype=np.uint8)
    attributes["confidence"] = np.asarray(confidence, dtype=np.float64)
    attributes["hole_id"] = np.asarray(hole_id, dtype=np.int32)
    return io.PointCloud(cloud.points, attributes, cloud.metadata)
