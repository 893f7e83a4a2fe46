"""The whole pipeline in one call (:func:`fill_holes`): the field, detection, then every hole
filled, side by side on a pool of threads, results taken in the holes' order.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _validate
from .cloud import Cloud, knn
from .errors import InvalidInputError
from .fill import HoleFill, fill_hole, outline_covered, spacing_around
from .front import FRONT_SPACING, ROOM
from .holes.classify import Hole
from .holes.detection import Detection, detect_holes, spread_detection
from .progress import Progress
from .sheet import MIN_COVERAGE
from .tiles import checked_tile_points, fill_tile, merged, tile_jobs
from .voting import TensorField, vote

Array = NDArray[np.float64]
Indices = NDArray[np.int64]
#: How tiles are filled: ``tile_map(fill_tile, jobs)`` gives each job's result, in any order.
TileMap = Callable[[Callable[[Any], Any], list[Any]], Any]


@dataclass(frozen=True, eq=False)
class FilledHole:
    """A hole and the points that filled it."""

    hole: Hole
    new_points: Indices  #: indices (into FillResult.points) of the points added for this hole
    feature_points: Indices  #: the subset of new_points on rebuilt edges and corners
    method: str = "none"  #: how it was filled: "front", "sheet" or "none" (see HoleFill)
    reason: str = ""  #: why the front was not kept, or why the hole is left unfilled


@dataclass(frozen=True, eq=False)
class FillResult:
    """The input points, unchanged and in order, followed by the new ones."""

    points: Array  #: (n + m, 3)
    normals: Array  #: (n + m, 3) unit normals, oriented per hole (input points: voted normals)
    is_filled: NDArray[np.bool_]  #: (n + m,) True for new points
    confidence: Array  #: (n + m,) 1 for input points; normalised surface saliency of new ones
    holes: list[FilledHole]
    detection: Detection
    field: TensorField  #: the refined field (without its stick field, which detection alone reads)

    @property
    def new_points(self) -> Array:
        return self.points[self.is_filled]


def fill_holes(
    points: Any,
    normals: Any = None,
    *,
    sigma: float | None = None,
    fill_unclosed: bool = False,
    max_hole_radius: float | None = None,
    progress: bool | Progress = False,
    workers: int | None = None,
    tile_points: int | None = None,
    tile_map: TileMap | None = None,
) -> FillResult:
    """Find every hole of a cloud and fill it (the whole pipeline in one call).

    Parameters
    ----------
    points : (n, 3) array-like, model units, or a :class:`Cloud`
    normals : (n, 3) array-like, optional known normals (any sign); voted otherwise
    sigma : voting scale in model units (default 2.8 d)
    fill_unclosed : also fill notches cut into the scan's border (left alone by default)
    max_hole_radius : leave holes larger than this (model units) unfilled
    progress : report each stage on stderr (the field, detection, then each hole filled)
    tile_points : fill a cloud of more points in tiles of about this many, each with a halo
        (the same holes and points as untiled; notches of the scan's border are not found,
        and a hole reaching farther out of its tile than twice `max_hole_radius`, or 40 d,
        is reported and left unfilled with the reason; :mod:`tvfill_rs.tiles`)
    tile_map : how the tiles are filled: a function like the built-in ``map`` (the default,
        one after another here), e.g. one that runs them on a Dask cluster
        (:func:`tvfill_rs.distributed.fill_tiles`)

    Points given more than once are filled without their copies, and each copy takes the
    values of the point it repeats: the same fill as without them.
    """
    report = Progress.of(progress)
    cloud = Cloud.of(points, min_count=17, workers=workers)
    given = None if normals is None else _validate.normals(normals, len(cloud))
    chosen = None if sigma is None else _validate.positive(sigma, "sigma")
    limit = None if max_hole_radius is None else _validate.positive(max_hole_radius, "max_hole_radius")
    if tile_points is not None:
        tile_points = checked_tile_points(tile_points, fill_unclosed)
    distinct, owner = _distinct(cloud, workers)
    if len(distinct) < len(cloud):
        # Points given twice (merged or re-exported scans repeat some exactly) would vote
        # twice and lower the spacing: the cloud is filled without the copies, and each copy
        # takes the values of the point it repeats.
        if len(distinct) < 17:
            raise InvalidInputError(f"points has {len(distinct)} distinct points, at least 17 are needed")
        inner = _fill_distinct(
            Cloud.of(cloud.points[distinct], workers=workers),
            None if given is None else given[distinct],
            chosen,
            fill_unclosed,
            limit,
            report,
            workers,
            tile_points,
            tile_map,
        )
        return _with_copies(inner, cloud.points, distinct, owner)
    return _fill_distinct(cloud, given, chosen, fill_unclosed, limit, report, workers, tile_points, tile_map)


def _fill_distinct(
    cloud: Cloud,
    given: Array | None,
    chosen: float | None,
    fill_unclosed: bool,
    limit: float | None,
    report: Progress,
    workers: int | None,
    tile_points: int | None,
    tile_map: TileMap | None,
) -> FillResult:
    """`fill_holes` of a checked cloud without copies of its points, in tiles if asked."""
    if tile_points is None or len(cloud) <= tile_points:
        return _fill_cloud(cloud, given, chosen, fill_unclosed, limit, report, workers)
    jobs = tile_jobs(cloud, tile_points, given, chosen, limit, workers)
    with report.stage(f"filling {len(cloud)} points in {len(jobs)} tiles"):
        return merged(cloud, jobs, (tile_map or map)(fill_tile, jobs))


def fill_cloud(
    cloud: Cloud,
    given: Array | None,
    sigma: float | None,
    max_hole_radius: float | None,
    workers: int | None,
    owns: Callable[[Hole], bool],
    refuse: Callable[[Hole], str | None],
) -> FillResult:
    """The fill of a tile (`tiles.fill_tile`): of the holes found in it, those it `owns`, each
    left unfilled where `refuse` gives a reason."""
    return _fill_cloud(cloud, given, sigma, False, max_hole_radius, Progress(False), workers, owns, refuse)


def _fill_cloud(
    cloud: Cloud,
    given: Array | None,
    chosen: float | None,
    fill_unclosed: bool,
    limit: float | None,
    report: Progress,
    workers: int | None,
    owns: Callable[[Hole], bool] | None = None,
    refuse: Callable[[Hole], str | None] | None = None,
) -> FillResult:
    """The field, detection and fill of a checked cloud without copies: of all its holes, or
    (a tile) of those it `owns`, leaving unfilled those `refuse` gives a reason for."""
    with report.stage(f"tensor field of {len(cloud)} points"):
        field = vote(cloud, sigma=chosen, normals=given, workers=workers, stick_field=True)
    with report.stage("finding holes"):
        detection = detect_holes(cloud, field, workers=workers)
    # Detection alone reads the stick field (72 bytes a point): the result keeps the field without it.
    field = replace(field, stick_field=None)
    detection = replace(detection, field=field)
    points = cloud.points
    all_points, all_normals, all_confidence = [points], [field.normals], [np.ones(len(points))]
    filled, count = [], len(points)
    holes = detection.holes if owns is None else [hole for hole in detection.holes if owns(hole)]
    numbers = {id(hole): number for number, hole in enumerate(detection.holes)}

    def fill_one(number: int) -> HoleFill:
        hole = holes[number]
        if hole.kind == "unclosed" and not fill_unclosed:
            return HoleFill.unfilled("an unclosed hole (fill_unclosed is off)")
        if limit is not None and hole.radius > limit:
            return HoleFill.unfilled("larger than max_hole_radius")
        reason = None if refuse is None else refuse(hole)
        if reason is not None:
            return HoleFill.unfilled(reason)
        return _filled_from(cloud, numbers[id(hole)], detection, workers)

    # Holes are filled side by side, one per core: most of a hole's work is many small steps
    # (each a few Rust calls on a few thousand points, too small to share among threads), so a
    # hole uses one core. The likely longest go first (the most area and edge ends), so that no
    # core is left with a long one at the end. Each hole is filled from the input points alone
    # and the results are taken in the holes' order: the same points on any number of threads.
    longest_first = sorted(
        range(len(holes)), key=lambda n: -(holes[n].radius ** 2) * (1 + len(holes[n].feature_ends))
    )
    pool = _hole_pool(workers, len(holes))
    futures = {number: pool.submit(fill_one, number) for number in longest_first}
    steps = report.steps("filling holes", len(holes), "hole")
    try:
        for number, hole in enumerate(holes):
            found = futures[number].result()
            indices = np.arange(count, count + len(found))
            filled.append(FilledHole(hole, indices, indices[found.on_feature], found.method, found.reason))
            all_points.append(found.points)
            all_normals.append(found.normals)
            all_confidence.append(found.confidence)
            count += len(found)
            label = f"{hole.kind}, left unfilled" if found.method == "none" else hole.kind
            steps.done(f"{label}, {len(found)} points")
    finally:  # an error or an interrupt: the holes not started yet are not filled in vain
        steps.close()
        for future in futures.values():
            future.cancel()
    merged = np.vstack(all_points)
    is_filled = np.zeros(len(merged), dtype=bool)
    is_filled[len(points) :] = True
    return FillResult(
        merged, np.vstack(all_normals), is_filled, np.concatenate(all_confidence), filled, detection, field
    )


def _distinct(cloud: Cloud, workers: int | None) -> tuple[Indices, Indices]:
    """The indices (increasing) of the first of each set of equal points, and each point's
    index among those."""
    first_equal = cloud.index.first_equal(_validate.workers(workers))
    is_first = first_equal == np.arange(len(cloud))
    return np.flatnonzero(is_first), (np.cumsum(is_first) - 1)[first_equal]


def _with_copies(inner: FillResult, points: Array, distinct: Indices, owner: Indices) -> FillResult:
    """`inner`, the fill of `points[distinct]`, for all of `points`: each point given the
    values of its `owner` (its index in `distinct`), indices mapped back."""
    n, m = len(points), len(distinct)
    f = inner.field
    field = replace(f, eigenvalues=f.eigenvalues[owner], eigenvectors=f.eigenvectors[owner])
    found = inner.detection
    detection = spread_detection(
        found,
        distinct,
        owner,
        field,
        even=None if found.sample is None else distinct[found.sample],
        on_even=found.on_sample,
    )
    shift = n - m
    holes = [
        replace(h, hole=hole, new_points=h.new_points + shift, feature_points=h.feature_points + shift)
        for h, hole in zip(inner.holes, detection.holes)
    ]
    added = len(inner.points) - m
    return FillResult(
        np.vstack([points, inner.points[m:]]),
        np.vstack([inner.normals[:m][owner], inner.normals[m:]]),
        np.concatenate([np.zeros(n, dtype=bool), np.ones(added, dtype=bool)]),
        np.concatenate([inner.confidence[:m][owner], inner.confidence[m:]]),
        holes,
        detection,
        field,
    )


@dataclass(frozen=True)
class _Later:
    """A task run in the calling thread when its result is asked for (so one hole at a time,
    each shown by the progress bar as it is done)."""

    task: Callable[[int], Any]
    number: int

    def result(self) -> Any:
        return self.task(self.number)

    def cancel(self) -> bool:
        return True


class _InThisThread:
    """The executor of one thread: the caller's own."""

    @staticmethod
    def submit(task: Callable[[int], Any], number: int) -> _Later:
        return _Later(task, number)


_POOLS: dict[int, ThreadPoolExecutor] = {}


_POOLS_LOCK = threading.Lock()


def _hole_pool(workers: int | None, holes: int) -> ThreadPoolExecutor | _InThisThread:
    """Where `fill_holes` fills its holes: one thread per core asked for (all by default), or
    the calling thread for one. The pools are made once and kept: the first 64 threads that
    call the Rust core get a small pool of their own there, which outlives them, so that small
    work is not handed to another thread (`parallel::on_this_thread`). Fresh threads per call
    would use those up."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    threads = min(workers, holes)
    if threads <= 1:
        return _InThisThread()
    with _POOLS_LOCK:
        if threads not in _POOLS:
            _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="tvfill-holes")
        return _POOLS[threads]


def _filled_from(prepared: Cloud, number: int, detection: Detection, workers: int | None) -> HoleFill:
    """`fill_hole` of the detection's hole `number`."""
    hole = detection.holes[number]
    if detection.on_sample is None:
        return fill_hole(prepared, hole, detection, workers=workers)
    cloud = prepared.points
    # An irregular cloud: filled from its even subset, as densely as the cloud is sampled.
    inner = detection.on_sample
    # The cloud's density counted within 3 of the subset's spacings: within 3 of its own
    # d, a random sampling's points have about 7 others, and counting the point itself
    # made the new points 1.4-1.6x as dense as the cloud; 1.00-1.13x so (4 random planes).
    step, nearby = spacing_around(cloud, hole, 3 * inner.boundary.spacing, prepared.index)
    found = fill_hole(cloud[detection.sample], inner.holes[number], inner, workers=workers, spacing=step)
    # The subset's rim lies up to a few of its spacings outside the hole, where the
    # cloud has points the subset left out: new points need room from those too (the
    # room new points keep from known ones, see `advance`); else the fill of a random
    # plane's hole can be 1.6x as dense as the cloud.
    room = np.ones(len(found), dtype=bool)
    if len(found):
        room = knn(nearby, 1, found.points)[1][:, 0] >= ROOM * FRONT_SPACING * step
    found = found.where(room)
    # Where a scan's rows lie far apart, the subset's normals can fail where the whole
    # cloud's hold (a face of Fandisk seen at a grazing angle, rows 5 d apart: 12 new points
    # from the subset, 236 within 0.14 d of the surface from the whole cloud). A fill that
    # covers too little of its hole is made from the whole cloud too, and the one that
    # covers more is kept.
    share = outline_covered(cloud, hole, found, nearby, step)
    if share < MIN_COVERAGE:
        whole = fill_hole(prepared, hole, detection, workers=workers)
        if outline_covered(cloud, hole, whole, nearby, step) > share:
            return whole
    return found
