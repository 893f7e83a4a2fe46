"""Fill the holes of a cloud with new points on the surface (SPEC §6–8, the paper's §5–6).

For every hole:

1. **Feature curves** (featured holes): the sharp edges that run into the hole are matched in
   pairs by their end tangents (or meet at one or two recovered corners), and the
   missing part of each is rebuilt as a cubic Hermite curve between the ends, sampled at the
   spacing ``d`` (:func:`reconstruct_features`).
2. **Sub-holes**: the rebuilt curves cut the hole's rim into stretches, one or more per face;
   with the edges between them they outline one region per face, drawn in that face's own
   plane; each region is filled from the points of its own face only, so faces are never blended
   across an edge.
3. **Plane-guided filling** (:func:`fill_hole`): a square lattice of spacing ``d`` covers the
   region. Its points are placed ring by ring from the rim inwards: each is first put on the
   tangent plane of the nearest known point, then moved to the peak of surface saliency along
   that point's normal, found from seven imaginary points ``d`` apart (dense votes, quadratic
   fit). Each ring votes for the next. Growing inwards is what lets large holes (radius up to
   20 d and beyond) fill to the centre: the paper's single pass only reaches ``3σ`` from the rim.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _graph, _validate
from ._geometry import signed_like, spaced_subset, tangent_axes, within
from .core import eigh3, knn
from .detect import Detection, Hole, _Frame, _inside, _near_pairs, detect_holes
from .voting import TensorField, vote

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: Imaginary points along the search direction (the paper's Eq. 13): offsets -3d .. 3d.
SEARCH_OFFSETS = np.arange(-3, 4, dtype=np.float64)
#: The quadric's curvature terms must explain this much more than a plane (the F statistic of
#: the three extra terms, on the effective number of weighted neighbours; about its 10 % critical
#: value). Measured, with the effective count: 2 keeps Fandisk's hole V at 1.09 d (vertex cloud)
#: and 0.10 d (20k), 4 and 10 give 1.23 and 2.19 d on the vertex cloud; a noisy straight edge
#: through an 8 d hole, 0.04 d off the line at 2, 0.03 d at 4 and more.
QUADRIC_F = 2.0
#: New points are grown this many `step`s apart (the hexagon spacing of `_advance`) and keep
#: `ROOM` of that spacing from every known point (measured there).
FRONT_SPACING = 0.92
ROOM = 0.8


@dataclass(frozen=True, eq=False)
class FilledHole:
    """A hole and the points that filled it."""

    hole: Hole
    new_points: Indices  #: indices (into FillResult.points) of the points added for this hole
    feature_points: Indices  #: the subset of new_points on rebuilt edges and corners


@dataclass(frozen=True, eq=False)
class FillResult:
    """The input points, unchanged and in order, followed by the new ones."""

    points: Array  #: (n + m, 3)
    normals: Array  #: (n + m, 3) unit normals, oriented per hole (input points: voted normals)
    is_filled: NDArray[np.bool_]  #: (n + m,) True for new points
    confidence: Array  #: (n + m,) 1 for input points; normalised surface saliency of new ones
    holes: list[FilledHole]
    detection: Detection
    field: TensorField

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
    progress: bool = False,
    workers: int | None = None,
) -> FillResult:
    """Find every hole of a cloud and fill it (the whole pipeline in one call).

    Parameters
    ----------
    points : (n, 3) array-like, model units
    normals : (n, 3) array-like, optional known normals (any sign); voted otherwise
    sigma : voting scale in model units (default 2.8 d)
    fill_unclosed : also fill notches cut into the scan's border (left alone by default)
    max_hole_radius : leave holes larger than this (model units) unfilled
    progress : show a progress bar on stderr, one step per hole
    """
    cloud = _validate.points(points, min_count=17)
    given = None if normals is None else _validate.normals(normals, len(cloud))
    chosen = None if sigma is None else _validate.positive(sigma, "sigma")
    limit = None if max_hole_radius is None else _validate.positive(max_hole_radius, "max_hole_radius")
    field = vote(cloud, sigma=chosen, normals=given, workers=workers, stick_field=True)
    detection = detect_holes(cloud, field, workers=workers)
    known_normals = field.normals.copy()
    all_points, all_normals, all_confidence = [cloud], [known_normals], [np.ones(len(cloud))]
    filled, count = [], len(cloud)
    holes = detection.holes

    def fill_one(number: int) -> tuple[Array, Array, Array, NDArray[np.bool_]] | None:
        hole = holes[number]
        if (hole.kind == "unclosed" and not fill_unclosed) or (limit is not None and hole.radius > limit):
            return None
        return _filled_from(cloud, number, detection, workers)

    # Holes are filled side by side, one per core: most of a hole's work is many small steps
    # (each a few Rust calls on a few thousand points, too small to share among threads), so a
    # hole uses one core. The likely longest go first (the most area and edge ends), so that no
    # core is left with a long one at the end. Each hole is filled from the input cloud alone
    # and the results are taken in the holes' order: the same points on any number of threads.
    # Measured on the 100k Fandisk's five holes, two cores: one at a time 0.35 s; side by side
    # in the holes' order 0.276 s, longest first 0.267 s (medians of 20 alternating runs).
    longest_first = sorted(range(len(holes)), key=lambda n: -holes[n].radius**2 * (1 + len(holes[n].feature_ends)))
    pool = _hole_pool(workers, len(holes))
    futures = {number: pool.submit(fill_one, number) for number in longest_first}
    try:
        for number, hole in enumerate(holes):
            found = futures[number].result()
            if found is None:
                filled.append(FilledHole(hole, np.empty(0, np.int64), np.empty(0, np.int64)))
                if progress:
                    _show_progress(number + 1, len(holes), f"{hole.kind}, left unfilled", 0)
                continue
            added, added_normals, confidence, on_features = found
            indices = np.arange(count, count + len(added))
            filled.append(FilledHole(hole, indices, indices[on_features]))
            all_points.append(added)
            all_normals.append(added_normals)
            all_confidence.append(confidence)
            count += len(added)
            if progress:
                _show_progress(number + 1, len(holes), hole.kind, len(added))
    finally:  # an error or an interrupt: the holes not started yet are not filled in vain
        for future in futures.values():
            future.cancel()
    merged = np.vstack(all_points)
    is_filled = np.zeros(len(merged), dtype=bool)
    is_filled[len(cloud):] = True
    return FillResult(
        merged, np.vstack(all_normals), is_filled, np.concatenate(all_confidence), filled, detection, field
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
    used those up (and grew a process by 6.5 MB in 300 calls before the core capped them)."""
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    threads = min(workers, holes)
    if threads <= 1:
        return _InThisThread()
    with _POOLS_LOCK:
        if threads not in _POOLS:
            _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="tvfill-holes")
        return _POOLS[threads]


def _filled_from(
    cloud: Array, number: int, detection: Detection, workers: int | None
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """`fill_hole` of the detection's hole `number`: new points, normals, confidence and which
    of them lie on rebuilt features."""
    hole = detection.holes[number]
    if detection.on_sample is None:
        return fill_hole(cloud, hole, detection, workers=workers)
    # An irregular cloud: filled from its even subset, as densely as the cloud is sampled.
    inner = detection.on_sample
    # The cloud's density counted within 3 of the subset's spacings: within 3 of its own
    # d, a random sampling's points have about 7 others, and counting the point itself
    # made the new points 1.4-1.6x as dense as the cloud; 1.00-1.13x so (4 random planes).
    step, nearby = _spacing_around(cloud, hole, 3 * inner.boundary.spacing)
    found = fill_hole(cloud[detection.sample], inner.holes[number], inner, workers=workers, spacing=step)
    # The subset's rim lies up to a few of its spacings outside the hole, where the
    # cloud has points the subset left out: new points need room from those too (the
    # room new points keep from known ones, see `_advance`). Measured on random planes
    # with holes of radius 6-15: without this, up to 1.58x as dense as the cloud and
    # 2.5 from the hole.
    room = np.ones(len(found[0]), dtype=bool)
    if len(found[0]):
        room = knn(nearby, 1, found[0])[1][:, 0] >= ROOM * FRONT_SPACING * step
    added, added_normals, confidence, on_features = (part[room] for part in found)
    return added, added_normals, confidence, on_features


def _show_progress(done: int, total: int, kind: str, added: int) -> None:
    """A progress bar on stderr (redrawn in place on a terminal, one line per hole otherwise)."""
    width = 30
    filled = width * done // max(total, 1)
    text = f"filling holes [{'#' * filled}{'.' * (width - filled)}] {done}/{total} ({kind}, {added} points)"
    if sys.stderr.isatty():
        print("\r" + text.ljust(80), end="\n" if done == total else "", file=sys.stderr, flush=True)
    else:
        print(text, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- feature curves


@dataclass(frozen=True)
class FeatureCurve:
    """The sharp edges rebuilt inside a hole: new points, and the polylines that split it."""

    pieces: list[Array]  #: new points of each rebuilt edge, from its head towards its tail
    heads: list[Array]  #: the existing edge leading into each piece (empty where it leaves a corner)
    tails: list[Array]  #: the existing edge beyond each piece (empty where it ends at a corner)
    corners: list[Array]  #: the recovered corners, each (3,)
    #: the corner (index into `corners`) at each piece's head and tail, None where there is none
    joints: list[tuple[int | None, int | None]]

    @property
    def polylines(self) -> list[Array]:
        """Each edge's polyline through the hole, its existing parts and corners included."""
        return [np.vstack([head if start is None else self.corners[start][None], piece,
                           tail if stop is None else self.corners[stop][None]])
                for piece, head, tail, (start, stop) in zip(self.pieces, self.heads, self.tails, self.joints)]

    def legs(self, corner: int) -> list[int]:
        """The pieces that leave corner `corner`."""
        return [i for i, joint in enumerate(self.joints) if corner in joint]

    def moved(self, pieces: list[Array], corners: list[Array]) -> FeatureCurve:
        return FeatureCurve(pieces, self.heads, self.tails, corners, self.joints)

    @property
    def new_points(self) -> Array:
        """(m, 3) every new point on the edges, and the corners."""
        return np.vstack(self.pieces + [c[None] for c in self.corners])


@dataclass(frozen=True)
class _FeatureEnd:
    """Where a sharp edge enters a hole: a point on the edge's line and the way into the hole."""

    position: Array
    tangent: Array
    approach: Array  #: the set's points leading to the end, ordered towards it


def _feature_end(
    cloud: Array, members: Indices, end: int, hole: Hole, detection: Detection
) -> _FeatureEnd:
    """Where an edge enters the hole: the line where the two faces beside it meet.

    The thinned edge points themselves drift off the true edge near a rim (the field there is
    one-sided), so the line is rebuilt from the faces: the non-feature, non-boundary points
    within 3σ of the end are split in two by their normals (2-means on unoriented normals),
    a plane is fitted to each, and the planes are intersected. Where that is ill posed (faces
    nearly parallel, one face missing or no plane) or disagrees with the edge points, the line
    is the edge points' own (see `_straight_run`).
    """
    field, d = detection.field, detection.boundary.spacing
    approx = cloud[end]
    clean = members[~detection.boundary.mask[members]]
    clean = clean if len(clean) >= 3 else members
    closest = clean[np.argsort(np.linalg.norm(cloud[clean] - approx, axis=1), kind="stable")[:8]]
    fitted = _line_through(cloud[closest])
    near = within(cloud, approx, 2 * field.sigma)
    # Only the faces behind the end, seen from the hole: across the hole there may be a third
    # face (a corner hole).
    behind = (cloud[near] - approx) @ (approx - hole.centroid) >= 0
    near = near[behind & ~detection.features.mask[near] & ~detection.boundary.mask[near]]
    line = _face_intersection(cloud[near], field.normals[near], approx, d) if len(near) >= 6 else None
    # Trust the faces' line only where it agrees with the edge points (on curved faces a plane
    # fit is poor): half or more of the nearest set points within 1.5 d of it, and those
    # within 20° of its direction, if they run 3 d or more to tell it (between a corner and a
    # rim, 3-4 points 1 d apart ran 50° off the edge). Not the end itself: where a set drifts
    # off its edge to the rim, the end is a drifted point (on a slab, 2.3 d off the faces'
    # line, which was right; the set's own line turned 36° and a corner was not rebuilt).
    on_line = closest[[_off_line(cloud[i], line) <= 1.5 * d for i in closest]] if line is not None else closest[:0]
    agreeing = _line_through(cloud[on_line]) if len(on_line) >= 2 else fitted
    span = np.ptp((cloud[on_line] - agreeing[0]) @ agreeing[1]) if len(on_line) >= 2 else 0.0
    if line is None or 2 * len(on_line) < len(closest) or (
            span >= 3 * d and abs(line[1] @ agreeing[1]) < np.cos(np.radians(20.0))):
        # The straight run where it stays within 30° of the set's line: on Fandisk's vertex
        # cloud (hole V) the run was right and the set's line 22° off, where the set stepped
        # aside; on a slab, where the set drifted off the edge towards the rim, the run through
        # its nearest points turned 43° and the set's line was within 5°.
        run = _straight_run(cloud[closest], d)
        line = run if abs(run[1] @ fitted[1]) >= np.cos(np.radians(30.0)) else fitted
    origin, tangent = line
    if tangent @ (hole.centroid - approx) < 0:
        tangent = -tangent
    # The end: the set point near the end (within 3σ) farthest into the hole, dropped onto
    # the line; the line is only good near the end (the edge may curve further away).
    local = members[np.linalg.norm(cloud[members] - approx, axis=1) <= 3 * field.sigma]
    local = local[~detection.boundary.mask[local]] if np.count_nonzero(~detection.boundary.mask[local]) >= 3 else local
    along = (cloud[local] - origin) @ tangent
    position = origin + along.max() * tangent
    # The edge as found, towards the end (raw points: on a curved edge the line is only a
    # tangent), finished by the end itself.
    approach = _without_kinks(np.vstack([cloud[local][np.argsort(along)][:-1], position[None]]), 0.5 * d)
    return _FeatureEnd(position, tangent, approach)


def _straight_run(points: Array, d: float) -> tuple[Array, Array]:
    """The line (centre, direction) fitted to `points` (the edge points nearest the end,
    nearest first). A thin edge (one point wide: each point within d/4 of the line through the
    points before and after it, for most of them) is followed only as far as it runs straight:
    from the first two, while each next point lies within 0.75 d of the line so far, once lone
    points more than 0.75 d off it are dropped. On Fandisk's vertex cloud the set of an edge
    into hole V follows the edge for two points beyond the rim, then a row beside it 1.1 d off:
    a line through all eight was tilted 22°, and the corner it met moved 2 d. A ragged band
    (an edge found on a random sampling's even subset zig-zags by a spacing) is fitted as a
    whole."""
    if len(points) < 4 or np.median(_middle_offsets(points)) > 0.25 * d:
        return _line_through(points)
    # A lone point off the edge (1.1 d beside the demo's curved edge, second nearest its end)
    # would tilt the first two's line 37°: such points go first.
    points = _without_kinks(points, 0.75 * d)
    line = _line_through(points[:2])
    for count in range(3, len(points) + 1):
        if _off_line(points[count - 1], line) > 0.75 * d:
            break
        line = _line_through(points[:count])
    return line


def _line_through(points: Array) -> tuple[Array, Array]:
    """The least-squares line (centre, direction) through `points`."""
    centre = points.mean(axis=0)
    return centre, np.linalg.eigh(np.cov((points - centre).T))[1][:, 2]


def _middle_offsets(chain: Array) -> Array:
    """How far each inner point of `chain` lies off the line through its two neighbours."""
    a, b, c = chain[:-2], chain[1:-1], chain[2:]
    direction = c - a
    length = np.linalg.norm(direction, axis=1, keepdims=True)
    direction = direction / np.where(length > 0, length, 1.0)
    offset = b - a
    return np.linalg.norm(offset - np.sum(offset * direction, axis=1, keepdims=True) * direction, axis=1)


def _without_kinks(chain: Array, limit: float) -> Array:
    """`chain` without points that stand off the line through their two neighbours by more than
    `limit` (the thinned edge keeps the odd point of the next row; a straight or gently curved
    edge has none), the worst first. The ends stay."""
    chain = chain.copy()
    while len(chain) >= 3:
        off = _middle_offsets(chain)
        worst = int(np.argmax(off))
        if off[worst] <= limit:
            break
        chain = np.delete(chain, worst + 1, axis=0)
    return chain


def _off_line(point: Array, line: tuple[Array, Array]) -> float:
    offset = point - line[0]
    return float(np.linalg.norm(offset - (offset @ line[1]) * line[1]))


def _face_intersection(
    points: Array, normals: Array, near: Array, spacing: float
) -> tuple[Array, Array] | None:
    """The line where the two faces of `points` nearest `near` meet (faces told apart by their
    normals), if both are planes (rms off their plane within a quarter `spacing`). On
    Fandisk's vertex cloud a face beside an edge into hole V is curved (0.69 d rms): its line
    was 10° off the edge, the edge points' own line 3°. Where two groups of normals are not
    two planes, three are tried (a corner's third face 4 d behind an end: 2-means put it with
    one of the others)."""
    for count in (2, 3):
        labels = _normal_groups(normals, count)
        if labels is None:
            return None
        planes = []
        for side in range(count):
            group = points[labels == side]
            centre = group.mean(axis=0)
            variances, axes = np.linalg.eigh(np.cov((group - centre).T))
            reach = np.linalg.norm(group - near, axis=1).min()
            planes.append((reach, variances[0] <= (0.25 * spacing) ** 2, centre, axes[:, 0]))
        planes = sorted(planes, key=lambda plane: plane[0])[:2]
        if all(flat for _, flat, _, _ in planes):
            break
    else:
        return None  # not planes: their line would be guesswork
    (_, _, c1, n1), (_, _, c2, n2) = planes
    direction = np.cross(n1, n2)
    if np.linalg.norm(direction) < np.sin(np.radians(15.0)):  # faces nearly parallel: no edge
        return None
    direction /= np.linalg.norm(direction)
    # The point of the line nearest `near`: on both planes, and level with `near` along the line.
    system = np.array([n1, n2, direction])
    origin = np.linalg.solve(system, [n1 @ c1, n2 @ c2, direction @ near])
    return origin, direction


def _normal_groups(normals: Array, count: int) -> Indices | None:
    """`count` groups of unoriented `normals` (k-means on their directions, from the most
    different ones), or None if one has fewer than 3."""
    outer = np.abs(normals @ normals.T)
    i, j = np.unravel_index(np.argmin(outer), outer.shape)
    seeds = [i, j]
    while len(seeds) < count:  # the normal least like every seed
        seeds.append(int(np.argmin(np.max(outer[:, seeds], axis=1))))
    centres = normals[seeds]
    for _ in range(10):
        labels = np.argmax(np.abs(normals @ centres.T), axis=1)
        if np.bincount(labels, minlength=count).min() < 3:
            return None
        centres = np.array([_mean_axis(normals[labels == k]) for k in range(count)])
    return labels


def _mean_axis(normals: Array) -> Array:
    """The mean direction of unoriented unit vectors (the principal axis of their scatter)."""
    return np.linalg.eigh(normals.T @ normals)[1][:, 2]


def _edge_between(a: _FeatureEnd, b: _FeatureEnd, spacing: float) -> Array:
    """Points on the missing stretch of edge between two matched ends, `spacing` apart.

    A cubic (in chord length) fitted by least squares to the edge points leading to both ends
    follows a curved edge; where both ends lie on one line (within 10° and 1 d) the chord
    between them; with fewer than 4 points on a side, the Hermite curve of the end tangents. (The end tangents of a curved edge are 20° or more off; measured on the demo's
    cap-fillet edge the Hermite curve bulged 1 d off the edge.)"""
    offset = b.position - a.position
    lateral = np.linalg.norm(offset - (offset @ a.tangent) * a.tangent)
    straight = -a.tangent @ b.tangent >= np.cos(np.radians(10.0)) and lateral <= spacing
    if straight:
        # The chord: the ends lie on the faces' intersection, their tangents only to a degree
        # or two under noise, and a Hermite curve through tangents 2° off bulges L·θ/4 (0.08 d
        # across 16 d, measured with 0.01 d noise).
        chord = offset / np.linalg.norm(offset)
        return _hermite(a.position, chord, b.position, chord, spacing)  # equal unit tangents: a line
    if len(a.approach) < 4 or len(b.approach) < 4:
        return _hermite(a.position, a.tangent, b.position, -b.tangent, spacing)
    path = np.vstack([a.approach[-8:], b.approach[-8:][::-1]])
    t = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    t_a, t_b = t[min(len(a.approach), 8) - 1], t[min(len(a.approach), 8)]
    scale = t[-1] or 1.0
    design = np.vander(t / scale, 4)
    coefficients = np.linalg.lstsq(design, path, rcond=None)[0]
    count = max(int(round((t_b - t_a) / spacing)), 1)
    samples = t_a + (t_b - t_a) * np.arange(1, count) / count
    return np.vander(samples / scale, 4) @ coefficients


def _hermite(a: Array, ta: Array, b: Array, tb: Array, spacing: float) -> Array:
    """Points of the cubic Hermite curve from a (tangent ta) to b (arriving along tb), about
    `spacing` apart, ends excluded."""
    length = float(np.linalg.norm(b - a))
    count = max(int(round(length / spacing)), 1)
    u = (np.arange(1, count) / count)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    return h00 * a + h10 * length * ta + h01 * b + h11 * length * tb


def reconstruct_features(cloud: Array, hole: Hole, detection: Detection) -> FeatureCurve | None:
    """Rebuild the sharp edges (and corners) missing inside a featured hole (SPEC §6).

    Ends are paired when each one's tangent points at the other within 30° and the lateral
    offsets are small (tangent projection); three or more unpaired ends whose tangent lines
    nearly meet recover a corner (least-squares meeting point), joined to each end; four whose
    lines meet in two pairs recover two corners, joined to their ends and to each other.
    """
    if len(hole.feature_ends) < 2:
        return None
    d = detection.boundary.spacing
    ends = [
        _feature_end(cloud, next(s for s in detection.features.sets if end in s), int(end), hole, detection)
        for end in hole.feature_ends
    ]
    # Two ends only: they can only be each other's; allow 75° each (120° together: the edge
    # turns by their sum) and any lateral offset, so that a curved edge matches (its end
    # tangents are 20-50° off the chord; on Fandisk an edge turning 96° through a hole of 7 d
    # had them 36° and 60° off, and with 60° each the hole was filled as two faces, 2.2 d off).
    limit = np.cos(np.radians(75.0 if len(ends) == 2 else 30.0))
    pairs = []
    for i, a in enumerate(ends):
        for j in range(i + 1, len(ends)):
            b = ends[j]
            offset = b.position - a.position
            length = float(np.linalg.norm(offset))
            u = offset / length
            if a.tangent @ u < limit or -b.tangent @ u < limit:
                continue
            if len(ends) == 2 and np.degrees(np.arccos(np.clip(a.tangent @ u, -1, 1))
                                             + np.arccos(np.clip(-b.tangent @ u, -1, 1))) > 120.0:
                continue
            lateral = max(np.linalg.norm(offset - (offset @ a.tangent) * a.tangent),
                          np.linalg.norm(offset - (offset @ b.tangent) * b.tangent))
            if lateral > max(2 * d, 0.25 * length) and len(ends) > 2:
                continue
            score = 2 * lateral / length + (1 - a.tangent @ u) + (1 + b.tangent @ u)
            pairs.append((score, i, j))
    matched: set[int] = set()
    pieces, heads, tails = [], [], []
    for _, i, j in sorted(pairs):
        if i in matched or j in matched:
            continue
        matched.update((i, j))
        a, b = ends[i], ends[j]
        middle = _edge_between(a, b, d)
        pieces.append(np.vstack([a.position, middle, b.position]))
        heads.append(a.approach[:-1])
        tails.append(b.approach[::-1][1:])
    rest = [ends[i] for i in range(len(ends)) if i not in matched]
    corners, groups = _corners(rest, hole, d) if len(rest) >= 3 else ([], [])
    if corners and pieces:  # corners together with a paired edge: not handled, fill as one face
        return None
    joints: list[tuple[int | None, int | None]] = [(None, None)] * len(pieces)
    for number, (corner, group) in enumerate(zip(corners, groups)):
        for e in group:
            leg = _hermite(e.position, e.tangent, corner, e.tangent, d)
            pieces.append(np.vstack([e.position, leg]))
            heads.append(e.approach[:-1])
            tails.append(np.empty((0, 3)))
            joints.append((None, number))
    if len(corners) == 2:  # the edge between them
        start, stop = corners
        chord = (stop - start) / np.linalg.norm(stop - start)
        pieces.append(_hermite(start, chord, stop, chord, d))
        heads.append(np.empty((0, 3)))
        tails.append(np.empty((0, 3)))
        joints.append((0, 1))
    if not pieces:
        return None
    return FeatureCurve(pieces, heads, tails, corners, joints)


def _corners(ends: list[_FeatureEnd], hole: Hole, d: float) -> tuple[list[Array], list[list[_FeatureEnd]]]:
    """Corners where the unpaired ends meet, and the ends that meet at each: all at one corner,
    or (four ends) two at each of two corners joined by an edge. Fandisk's hole V holds two
    corners 0.31 apart (6.7 d in the 20k sample) and four edges leave it; as one corner its
    tangent lines miss each other by 3.4 d, as two pairs by 0.09 d. On the sparse vertex cloud
    (3.5 d apart) one corner misses by 1.97 d, which is still a fit, and two pairs by 0.39 d:
    two corners are taken where they meet in less than half the one corner's miss."""
    corner = _corner(ends, hole, d)
    if len(ends) != 4:
        return ([corner], [ends]) if corner is not None else ([], [])
    best: tuple[float, list[Array], list[list[_FeatureEnd]]] | None = None
    for partner in (1, 2, 3):
        first = [ends[0], ends[partner]]
        second = [e for i, e in enumerate(ends) if i not in (0, partner)]
        one, other = _corner(first, hole, d), _corner(second, hole, d)
        if one is None or other is None or np.linalg.norm(one - other) < 2 * d:
            continue
        pair = [one, other]
        miss = max(_miss(c, e) for c, group in zip(pair, (first, second)) for e in group)
        if best is None or miss < best[0]:
            best = (miss, pair, [first, second])
    if corner is not None and (best is None or best[0] >= 0.5 * max(_miss(corner, e) for e in ends)):
        return [corner], [ends]
    return ([], []) if best is None else (best[1], best[2])


def _miss(point: Array, end: _FeatureEnd) -> float:
    """How far `point` lies from the tangent line of `end`."""
    return _off_line(point, (end.position, end.tangent))


def _corner(ends: list[_FeatureEnd], hole: Hole, d: float) -> Array | None:
    """The point nearest all the ends' tangent lines, if they nearly meet inside the hole,
    ahead of every end."""
    system, right = np.zeros((3, 3)), np.zeros(3)
    for e in ends:
        across = np.eye(3) - np.outer(e.tangent, e.tangent)
        system += across
        right += across @ e.position
    if np.linalg.cond(system) > 100.0:  # nearly parallel lines (two lines 11° apart): no corner
        return None
    corner = np.asarray(np.linalg.solve(system, right), dtype=np.float64)
    for e in ends:
        if _miss(corner, e) > max(2 * d, 0.2 * hole.radius) or (corner - e.position) @ e.tangent < -d:
            return None
    if np.linalg.norm(corner - hole.centroid) > 1.5 * hole.radius:
        return None
    return corner


# --------------------------------------------------------------------------- filling


def fill_hole(
    cloud: Array,
    hole: Hole,
    detection: Detection,
    *,
    surface: str = "quadric",
    workers: int | None = None,
    spacing: float | None = None,
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """New points for one hole: `(points, normals, confidence, on_feature)`.

    Featured holes get their edges rebuilt first and are filled face by face (sub-holes).
    `surface` picks how a new point finds the surface along its normal: ``"quadric"`` (a
    weighted quadric fit to the known points near it; default) or ``"voting"`` (the peak of
    normalised surface saliency of dense votes, the paper's plane-guided search). `spacing`
    (model units): of the new points; by default that of the points around the hole.
    """
    if surface not in ("quadric", "voting"):
        raise ValueError(f"surface must be 'quadric' or 'voting', got {surface!r}")
    field = detection.field
    d, sigma = field.spacing, field.sigma
    frame = _Frame(hole.centroid, hole.normal, *tangent_axes(hole.normal))
    # The surface around the hole: points within 3σ of its rim (not of its centroid, which on
    # a deep hole would also take in the far side of the object).
    # `nearby`: a superset of those points and of their neighbours within 3 d, so that no
    # search below needs the whole cloud.
    rims, nearby, around = _around_rims(cloud, hole, 3 * sigma, 3 * d)
    around = around[~detection.boundary.stray[around]]  # outliers are no surface to fill from
    around = around[_linked_to_rims(cloud, around, rims, d)]
    strength = _surface_share(field.eigenvalues[around])
    step = _sample_spacing(cloud[nearby], cloud[around], 3 * d) if spacing is None else spacing
    curve = reconstruct_features(cloud, hole, detection) if hole.featured else None
    # Where the edges leave the rim: from the whole pieces, before their stretches outside
    # the hole are dropped (at a cube corner cut to 3.5 d a leg kept two points, the nearest
    # rim point to the first was on the next face, and a face lost three quarters of its points).
    sub_holes = None if curve is None else _SubHoles.of(cloud, hole, curve, d)
    if curve is not None:
        curve = _in_hole(curve, cloud[nearby], step)
    is_feature = detection.features.mask[around]
    on_rim = np.isin(around, rims)

    def faces_of(sides: Indices, count: int) -> list[tuple[NDArray[np.bool_], Array, Array, Array]]:
        """Each face's points (mask into `around`, positions, oriented normals, strengths)."""
        faces = []
        for side in range(count):
            own = (sides == side) & ~is_feature
            faces.append((own, cloud[around[own]], signed_like(field.normals[around[own]], hole.normal),
                          strength[own]))
        return faces

    curve_points = np.empty((0, 3))
    if curve is None or sub_holes is None:  # no edges rebuilt, or none that cut the rim consistently
        curve = sub_holes = None
        # A featured hole whose edges could not be rebuilt: each face is filled across the
        # whole hole and trimmed where it passes another (see `_trimmed`).
        sides = np.zeros(len(around), dtype=np.int64)
        bystanders: list[tuple[Array, Array]] = []
        if hole.featured:
            # Points within 2 d of a sharp feature link no faces: across Fandisk's edges the
            # voted normals turn a little from point to point, and most such holes came out
            # as one face.
            edges = cloud[detection.features.mask]
            apart = knn(edges, 1, cloud[around])[1][:, 0] > 2 * d if len(edges) else np.ones(len(around), bool)
            clean = np.flatnonzero(~is_feature)
            labels, others = _faces_apart(cloud, field.normals, around[clean], apart[clean], on_rim[clean], d)
            if len(labels) and labels.max() >= 0:  # one face or more; else one face of every point
                sides = np.full(len(around), -1, dtype=np.int64)
                sides[clean] = labels
                # Surfaces that are no face (no rim to grow from) still trim the faces.
                bystanders = [(cloud[around[clean[o]]], field.normals[around[clean[o]]]) for o in others]
        faces = faces_of(sides, max(int(sides.max()) + 1, 1))
    else:
        sides = sub_holes.labels(cloud, around)
        clean = ~is_feature
        sides[clean] = _by_face(cloud, field.normals, around[clean], sides[clean], on_rim[clean], d)
        faces = faces_of(sides, sub_holes.count)
        curve = _refine_curve(curve, sub_holes, faces, step, workers)
        curve_points = curve.new_points[knn(cloud[nearby], 1, curve.new_points)[1][:, 0] >= 0.7 * step]
        sub_holes = sub_holes.drawn(cloud, curve, [normals for _, _, normals, _ in faces])
    region = _Region(frame, frame.project(cloud[hole.boundary]), [frame.project(cloud[i]) for i in hole.islands],
                     hole.centroid, hole.radius, sub_holes)

    heights = (cloud[rims] - hole.centroid) @ hole.normal  # the rim's, along the hole's normal
    results = []
    for side, (own, seeds, seed_normals, seed_strength) in enumerate(faces):
        if len(seeds) < 3:
            continue
        front = cloud[around[own & on_rim]]
        front_normals = signed_like(field.normals[around[own & on_rim]], hole.normal)
        if sub_holes is not None:
            edge = sub_holes.bounding(side)
            edge_normals = seed_normals[knn(seeds, 1, edge)[0][:, 0]]  # the face's normal beside it
            seeds, seed_normals = np.vstack([seeds, edge]), np.vstack([seed_normals, edge_normals])
            seed_strength = np.concatenate([seed_strength, np.ones(len(edge))])
            # The edge votes but does not grow the face: fitted from beside a line of points,
            # a guess's surface may tilt about that line (measured on a 100k Fandisk, hole III:
            # a plane face filled up to 1.9 d off, 5 d from its edge; grown from its rim only,
            # 0.06 d).
        known = _KnownSurface(np.vstack([cloud[around], curve_points]), seeds, seed_normals, seed_strength)
        grown = _advance(front, front_normals, known, region, side, step, sigma, surface, workers)
        if curve is None and len(faces) > 1 and len(grown[0]):
            # A face filled across the whole hole can run out of it: only new points level
            # with the rim (a fillet's quadric, carried 7 d, rose 7 d off) and within 1.3
            # hole radii of the face's own rim (a face with no neighbour to trim it ran on
            # into the air; 1.0 cost a small hole's coverage) are kept.
            height = (grown[0] - hole.centroid) @ hole.normal
            keep = (height >= heights.min() - step) & (height <= heights.max() + step)
            keep &= knn(front, 1, grown[0])[1][:, 0] <= 1.3 * hole.radius if len(front) else False
            grown = tuple(values[keep] for values in grown)
        results.append(grown)
    if curve is None and (len(results) > 1 or bystanders):
        results = _trimmed(results, [(seeds, normals) for _, seeds, normals, _ in faces if len(seeds) >= 3], step,
                           bystanders)
    if curve is not None:
        feature_normals = np.tile(hole.normal, (len(curve_points), 1))
        results.append((curve_points, feature_normals, np.ones(len(curve_points)), np.ones(len(curve_points), bool)))
    if not results:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool)
    points, normals, confidence, on_feature = (np.concatenate(parts) for parts in zip(*results))
    return points, normals, confidence, on_feature


def _refine_curve(curve: FeatureCurve, sub_holes: _SubHoles, faces: list, step: float,
                  workers: int | None = None) -> FeatureCurve:
    """Rebuilt edge points moved onto the edge: projected in turn onto the surfaces (quadric
    fits) of the two faces either side, which converges to where the faces intersect. The
    Hermite curve between the ends only follows the edge as well as the end tangents allow;
    measured on the demo's curved edge (a cap meeting a fillet of radius 10 d) its points
    sat up to 0.6 d off before this step. Corners go first, onto their three faces, and the
    edges leaving them follow them before they are projected."""
    seeds_of = {side: _searched(seeds) for side, (_, seeds, _, _) in enumerate(faces) if len(seeds) >= 6}

    def usable(sides: list[int]) -> list[int]:
        return [side for side in sides if side in seeds_of]

    def project(points: Array, sides: list[int]) -> Array:
        # Planes where the curvature is not significant: under noise a quadric fitted at the
        # rim bends across the hole (measured: a straight edge through a hole of 8 d with
        # 0.01 d noise came out 0.107 d off with quadrics, 0.026 d with the choice (see
        # QUADRIC_F for the worst of 150 such edges: 0.043 d, was 0.086 d); Fandisk
        # hole III, noise-free, stays at 0.001 d, where planes alone gave 0.034 d).
        start = points
        for _ in range(8):
            for side in sides:
                _, _, normals, strength = faces[side]
                direction = normals[seeds_of[side].knn(np.ascontiguousarray(points), 1)[0][:, 0]]
                points = _quadric_height(points, direction, seeds_of[side], strength, step, select=True,
                                         workers=workers)
        # A projection that went far did not converge (faces told apart wrongly): the points
        # stay where they were rebuilt. Measured on Fandisk (vertex cloud and 20k sample,
        # sigma 0.15-0.9): points and corners moved up to 1.2 spacings, except on two
        # holes at sigma 0.5 and 0.7, 5.6 and 16.9 spacings (out of the hole).
        return start if np.linalg.norm(points - start, axis=1).max() > 2 * step else points

    corners = []
    for number, corner in enumerate(curve.corners):
        sides = usable(sub_holes.meeting(number))
        corners.append(project(corner[None], sides)[0] if len(sides) >= 3 else corner)
    moved = curve.moved(_following(curve, corners), corners)
    pieces = []
    for i, piece in enumerate(moved.pieces):
        sides = usable(sub_holes.beside(i))
        pieces.append(project(piece, sides) if len(sides) == 2 and len(piece) else piece)
    return moved.moved(pieces, corners)


def _in_hole(curve: FeatureCurve, cloud: Array, step: float) -> FeatureCurve:
    """The pieces without their points among the cloud's (within 0.7 step of a point): a set's
    end can lie well before the rim, and the stretch from it to the rim is there already.
    Refined with the rest, such points moved off the edge where the faces' points beside it
    are few (measured: 2.2 d off, on a plate whose edge set stopped 5 d before the rim)."""
    pieces = []
    for piece in curve.pieces:
        inside = knn(cloud, 1, piece)[1][:, 0] >= 0.7 * step if len(piece) else np.zeros(0, bool)
        pieces.append(piece[inside] if np.any(inside) else piece)
    return curve.moved(pieces, curve.corners)


def _following(curve: FeatureCurve, corners: list[Array]) -> list[Array]:
    """The pieces moved with their corners: each point by the moves of the corners at its
    piece's ends, weighted by where it lies along the piece."""
    pieces = []
    for piece, (head, tail) in zip(curve.pieces, curve.joints):
        if len(piece) == 0:
            pieces.append(piece)
            continue
        start = curve.corners[head] if head is not None else piece[0]
        stop = curve.corners[tail] if tail is not None else piece[-1]
        path = np.vstack([start, piece, stop])
        along = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
        share = (along / (along[-1] or 1.0))[1:-1, None]
        shift_start = corners[head] - start if head is not None else np.zeros(3)
        shift_stop = corners[tail] - stop if tail is not None else np.zeros(3)
        pieces.append(piece + (1 - share) * shift_start + share * shift_stop)
    return pieces


@dataclass(frozen=True)
class _Region:
    """Where new points of a hole may go: inside the hole's outline (in its plane), outside its
    islands, near its centroid, and on the right face of a featured hole."""

    frame: _Frame
    outline: Array
    islands: list[Array]
    centroid: Array
    radius: float
    sub_holes: _SubHoles | None

    def holds(self, points: Array, side: int, step: float) -> NDArray[np.bool_]:
        flat = self.frame.project(points)
        if self.sub_holes is None:
            inside = _inside(self.outline, flat)
        else:
            inside = self.sub_holes.holds(points, side)
        for island in self.islands:
            inside &= ~_inside(island, flat)
        inside &= np.linalg.norm(points - self.centroid, axis=1) <= self.radius + step
        return inside


@dataclass
class _KnownSurface:
    """The points a face of a hole is filled from: every point near the hole (for spacing
    checks) and, as voters, the face's own points with their normals and stick strengths."""

    everything: Array
    voters: Array
    normals: Array
    strength: Array
    # The kd-trees of `everything` and of `voters`, built when first needed after each `add`:
    # a step searches, fits and votes among the same points twice each.
    _everything_tree: _core.Cloud | None = dataclass_field(default=None, init=False, repr=False)
    _voters_tree: _core.Cloud | None = dataclass_field(default=None, init=False, repr=False)

    def add(self, points: Array, normals: Array, strength: Array) -> None:
        self.everything = np.vstack([self.everything, points])
        self.voters = np.vstack([self.voters, points])
        self.normals = np.vstack([self.normals, normals])
        self.strength = np.concatenate([self.strength, strength])
        self._everything_tree = self._voters_tree = None

    def room(self, points: Array) -> Array:
        """Each point's distance to the nearest known point."""
        if self._everything_tree is None:
            self._everything_tree = _searched(self.everything)
        return self._everything_tree.knn(np.ascontiguousarray(points), 1)[1][:, 0]

    def voting(self) -> _core.Cloud:
        """The voters with their kd-tree."""
        if self._voters_tree is None:
            self._voters_tree = _searched(self.voters)
        return self._voters_tree


def _searched(points: Array) -> _core.Cloud:
    """`points` with their kd-tree, for several searches, fits or votes among the same points."""
    return _core.Cloud(np.ascontiguousarray(points, dtype=np.float64))


#: Directions stepped from every front point, in its tangent plane (a hexagonal pattern).
_STEPS = np.radians(np.arange(0, 360, 60))


def _advance(
    front: Array, front_normals: Array, known: _KnownSurface, region: _Region, side: int, step: float,
    sigma: float, surface: str, workers: int | None,
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """Grow new points into the hole from its rim, front by front (an advancing front).

    Every front point proposes six points one hexagon spacing away in its tangent plane; each
    proposal is moved onto the surface along that normal, kept if it lies in the region and
    no known point is nearer than 0.8 spacings, and thinned against the other proposals. The
    kept points vote for the next front. The front follows the surface, so deep holes on
    curved surfaces fill as well as flat ones. Where fronts meet they can leave a void wider
    than a spacing (measured: a plane hole of radius 16 d whose middle was 1.004 d from every
    point); once the front dies, such voids get a point each (`_void_guesses`).
    """
    # Measured: proposals one `step` apart, thinned at 0.75 of it, give 0.8-0.9 of the density
    # around the hole and leave gaps at rims; 0.92 of it gives about the same density. Kept
    # 0.8 spacings from every known point (0.75 among themselves): on 40 holes of radius 3-4 d
    # in spheres, new/removed points 1.19 on average and up to 1.51-1.57 (hypothesis) at 0.75,
    # 1.14 on average at 0.8.
    spacing = FRONT_SPACING * step
    rim, rim_normals = front, front_normals
    placed: list[tuple[Array, Array, Array]] = []  # (points, normals, confidence) of each step
    for _ in range(int(4 * region.radius / spacing) + 8):  # bounded; stops when the front dies
        grown = _grow(*_hexagon_guesses(front, front_normals, spacing), known, region, side, spacing,
                      ROOM * spacing, sigma, surface, workers)
        if grown is None:
            break
        placed.append(grown)
        front, front_normals = grown[0], grown[1]
    for _ in range(3):  # rarely does a second pass add anything
        points = np.vstack([rim, *(p for p, _, _ in placed)])
        normals = np.vstack([rim_normals, *(n for _, n, _ in placed)])
        grown = _grow(*_void_guesses(points, normals, known.everything, spacing), known, region, side, spacing,
                      spacing, sigma, surface, workers)
        if grown is None:
            break
        placed.append(grown)
    if not placed:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool)
    points, normals, confidence = (np.concatenate(parts) for parts in zip(*placed))
    return points, normals, confidence, np.zeros(len(points), bool)


def _hexagon_guesses(front: Array, normals: Array, spacing: float) -> tuple[Array, Array]:
    """Six guesses around each front point, `spacing` away in its tangent plane, with the
    point's normal as their search direction."""
    a, b = tangent_axes(normals)
    directions = np.cos(_STEPS)[None, :, None] * a[:, None, :] + np.sin(_STEPS)[None, :, None] * b[:, None, :]
    return (front[:, None, :] + spacing * directions).reshape(-1, 3), np.repeat(normals, len(_STEPS), axis=0)


def _void_guesses(points: Array, normals: Array, known: Array, spacing: float) -> tuple[Array, Array]:
    """Guesses in the voids among `points`: a point whose eight nearest known points leave a
    gap wider than 90° around it (60° in a hexagonal pattern) proposes one spacing into the
    gap's middle, and the proposal is pushed away from its three nearest known points, in its
    tangent plane, toward the void's middle (a few relaxation steps; pushed by the points
    within 1.5 spacings: with 1, at a cube corner cut to 3.1 d, a face's one void guess stayed
    0.92 spacings from its nearest points, one spacing needed, and the face got no point)."""
    index = knn(known, min(9, len(known)), points)[0][:, 1:]  # the point itself first
    a, b = tangent_axes(normals)
    offsets = known[index] - points[:, None, :]
    angles = np.sort(np.arctan2(np.einsum("nkc,nc->nk", offsets, b), np.einsum("nkc,nc->nk", offsets, a)), axis=1)
    gaps = np.diff(np.concatenate([angles, angles[:, :1] + 2 * np.pi], axis=1), axis=1)
    widest = np.argmax(gaps, axis=1)
    rows = np.flatnonzero(gaps[np.arange(len(gaps)), widest] > np.radians(90.0))
    middle = angles[rows, widest[rows]] + 0.5 * gaps[rows, widest[rows]]
    guess = points[rows] + spacing * (np.cos(middle)[:, None] * a[rows] + np.sin(middle)[:, None] * b[rows])
    search = normals[rows]
    if len(guess) == 0:
        return guess, search
    for _ in range(6):
        nearest, distance = knn(known, 3, guess)
        away = (guess[:, None, :] - known[nearest]) / np.maximum(distance, 1e-12)[..., None]
        push = np.sum(away * np.maximum(1.5 * spacing - distance, 0.0)[..., None], axis=1)
        push -= np.sum(push * search, axis=1, keepdims=True) * search
        guess = guess + 0.5 * push
    return guess, search


def _grow(
    guess: Array, search: Array, known: _KnownSurface, region: _Region, side: int, spacing: float, room: float,
    sigma: float, surface: str, workers: int | None,
) -> tuple[Array, Array, Array] | None:
    """The guesses that become new points `(points, normals, confidence)`: moved along
    `search` onto the surface, in the region, with no known point nearer than `room`, spaced
    0.75 `spacing` apart (the roomiest first), and added to `known`; None when none is left."""
    keep = region.holds(guess, side, spacing) & (known.room(guess) >= room)
    guess, search = guess[keep], search[keep]
    if len(guess) == 0:
        return None
    if surface == "voting":
        points = _saliency_peak(guess, search, known.voting(), known.normals, known.strength, sigma, spacing, workers)
    else:
        points = _quadric_height(guess, search, known.voting(), known.strength, spacing, workers=workers)
    # A guess is one spacing from a known point, on its tangent plane: the surface lies
    # within curvature x spacing² / 2 of it (0.25 d even for a radius of 2 d). A guess the
    # fit moves farther had no surface around it to fit: measured on a 100k Fandisk,
    # guesses beside a rebuilt edge 18 d from the face's rim, with only the edge's line
    # near, were moved 31 d off (holes III-V: 7-17 d max error; now 0.9-1.9 d).
    fresh = (np.linalg.norm(points - guess, axis=1) <= 0.5 * spacing) & region.holds(points, side, spacing)
    clear = known.room(points)
    fresh &= clear >= room
    order = np.flatnonzero(fresh)[np.argsort(-clear[fresh], kind="stable")]  # a void gets its middle
    points, search = points[order], search[order]
    kept = spaced_subset(points, 0.75 * spacing)
    points, search = points[kept], search[kept]
    if len(points) == 0:
        return None
    normals, confidence = _voted_normals(points, search, known.voting(), known.normals, known.strength, sigma, workers)
    known.add(points, normals, confidence)
    return points, normals, confidence


def _surface_share(eigenvalues: Array) -> Array:
    """``(λ1 − λ2)/λ1`` of each row of descending eigenvalues (0 where there is no vote): how
    surely a point lies on a smooth surface (SPEC §8's stick strength)."""
    values = np.maximum(eigenvalues, 0.0)
    return (values[:, 0] - values[:, 1]) / np.where(values[:, 0] > 0, values[:, 0], 1.0)


def _stick_tokens(normals: Array, strength: Array) -> Array:
    """(n, 3, 3) stick tokens ``s n nᵀ``."""
    return normals[:, :, None] * normals[:, None, :] * strength[:, None, None]


#: A step along a rebuilt edge: the piece, and whether it is walked from its tail to its head.
_Step = tuple[int, bool]


@dataclass(frozen=True)
class _Face:
    """One sub-hole of a featured hole: the stretches of rim that belong to one face and the
    rebuilt edges that close them into an outline (SPEC §7)."""

    arcs: list[Indices]  #: positions in the rim loop of each stretch, in order
    paths: list[list[_Step]]  #: after each stretch, the edges walked to the next one
    frame: _Frame | None = None  #: the face's own plane, once its points are known
    outline: Array | None = None  #: (m, 2) the closed outline in that plane

    @property
    def pieces(self) -> set[int]:
        return {piece for path in self.paths for piece, _ in path}


@dataclass(frozen=True)
class _SubHoles:
    """How the rebuilt edges cut a featured hole into sub-holes, one per face, each drawn in
    its face's own plane (local projection).

    Where the edges leave the hole they cut its rim into stretches; walking the rim and, at
    each exit, along the edges to the next stretch of the same face traces every face's
    outline. Nothing is projected onto the hole's plane: faces steep to it (a hole across a
    thin plate's edge, or across two corners as Fandisk's hole V) fold over each other there.
    """

    curve: FeatureCurve
    loop: Indices  #: the hole's rim, ordered (cloud indices)
    faces: list[_Face]
    rim_faces: Indices  #: the face of each rim point

    @classmethod
    def of(cls, cloud: Array, hole: Hole, curve: FeatureCurve, d: float) -> _SubHoles | None:
        """The sub-holes, or None where the edges do not leave the rim in a consistent way."""
        loop = hole.boundary
        exits = [(i, end) for i, joint in enumerate(curve.joints) for end in (0, 1) if joint[end] is None]
        leaving = [curve.pieces[i] if end == 0 else curve.pieces[i][::-1] for i, end in exits]  # from the exit
        at = [_crossing(cloud[loop], piece, d) for piece in leaving]
        if len(exits) < 2 or len(set(at)) < len(at):
            return None
        order = np.argsort(at)
        exits, leaving, at = [exits[i] for i in order], [leaving[i] for i in order], [at[i] for i in order]
        graph = _EdgeGraph(curve)
        component = [graph.component(("exit", *e)) for e in exits]
        count = len(exits)
        face_of_arc = np.full(count, -1)
        faces: list[_Face] = []
        for first in range(count):
            if face_of_arc[first] >= 0:
                continue
            arcs, paths, m = [], [], first
            for _ in range(count):
                face_of_arc[m] = len(faces)
                t = (m + 1) % count
                arcs.append(_cyclic_range(at[m], at[t], len(loop)))
                # Along the edges from exit t to the exit of the same edges met first going
                # back along the rim: the next stretch of this face starts there.
                back = next((j % count for j in range(t - 1, t - count, -1) if component[j % count] == component[t]),
                            None)
                if back is None:
                    return None
                paths.append(graph.path(("exit", *exits[t]), ("exit", *exits[back])))
                m = back
                if m == first or face_of_arc[m] >= 0:
                    break
            if m != first:
                return None
            faces.append(_Face(arcs, paths))
        rim_faces = np.empty(len(loop), dtype=np.int64)
        for face_number, face in enumerate(faces):
            for arc in face.arcs:
                rim_faces[arc] = face_number
        # An exit ends one stretch and starts the next; it belongs to the face on its side of
        # the edge (with the last face drawn, a cube corner cut to 3.14 d gave a face's rim
        # point 1.9 d off the edge to the next face, and that face's fit pulled the rebuilt
        # edge 2.6-3.1 d off its line).
        for m, piece in enumerate(leaving):
            after = _sides_with_next(cloud[loop], at[m], piece)
            rim_faces[at[m]] = face_of_arc[m] if after else face_of_arc[m - 1]
        return cls(curve, loop, faces, rim_faces)

    @property
    def count(self) -> int:
        return len(self.faces)

    def labels(self, cloud: Array, members: Indices) -> Indices:
        """The face of each point near the hole: that of its nearest rim point."""
        return self.rim_faces[knn(cloud[self.loop], 1, cloud[members])[0][:, 0]]

    def drawn(self, cloud: Array, curve: FeatureCurve, normals: list[Array]) -> _SubHoles:
        """With `curve` (refined) and each face's outline drawn in the plane of its points'
        normals."""
        faces = []
        for face, face_normals in zip(self.faces, normals):
            parts = []
            for arc, path in zip(face.arcs, face.paths):
                parts.append(cloud[self.loop[arc]])
                parts.extend(_walked(curve, path))
            outline = np.vstack(parts)
            # The normals' principal direction (their signs, set against the hole's normal,
            # are arbitrary on a face perpendicular to it); with no points, the outline's.
            if len(face_normals) >= 3:
                normal = _mean_axis(face_normals)
            else:
                normal = np.linalg.eigh(np.cov((outline - outline.mean(axis=0)).T))[1][:, 0]
            frame = _Frame(outline.mean(axis=0), normal, *tangent_axes(normal))
            faces.append(_Face(face.arcs, face.paths, frame, frame.project(outline)))
        return _SubHoles(curve, self.loop, faces, self.rim_faces)

    def holds(self, points: Array, side: int) -> NDArray[np.bool_]:
        """Which points lie inside face `side`'s outline, in its plane."""
        face = self.faces[side]
        assert face.frame is not None and face.outline is not None, "outlines are drawn first"
        return _inside(face.outline, face.frame.project(points))

    def beside(self, piece: int) -> list[int]:
        """The faces either side of a piece."""
        return [number for number, face in enumerate(self.faces) if piece in face.pieces]

    def meeting(self, corner: int) -> list[int]:
        """The faces that meet at a corner."""
        legs = set(self.curve.legs(corner))
        return [number for number, face in enumerate(self.faces) if len(face.pieces & legs) >= 2]

    def bounding(self, side: int) -> Array:
        """The new points on the edges (and corners) that bound face `side`."""
        return np.vstack(_walked(self.curve, [step for path in self.faces[side].paths for step in path])
                         or [np.empty((0, 3))])


def _crossing(rim: Array, piece: Array, d: float) -> int:
    """The rim point where an edge leaves the hole. Of the rim's segments (consecutive points)
    with both ends up to 4 d ahead of (and 1 d behind) the piece's first point, the one passing
    nearest the line of its first step; of its two ends, the nearer that line (its face is
    then told by `_sides_with_next`). The end lies up to 3.5 d before the rim, and on a small
    hole its nearest rim point can be the next face's (a cube corner cut to 3.5 d, 11 rim
    points: a face was given a third of another's). The rim point nearest the line misleads
    where none lies near it: at a cube corner cut to 3.66 d the points either side of an edge
    were 2.15 and 2.24 d from it, one beyond them 2.10 d, and a face lost two of its points to
    the next, which then spread 2 d off its plane. (With one end in reach, a segment of a
    narrow hole's far side, which the line meets again 4.5 d on, was taken: Fandisk's hole V
    on its vertex cloud came out 1.6 d off.)"""
    from_line = _from_line(rim, piece)
    if from_line is not None:
        along, across = from_line
        ahead = (along >= -d) & (along <= 4 * d)
        following = np.roll(np.arange(len(rim)), -1)
        segments = np.flatnonzero(ahead & ahead[following])
        if len(segments):
            p, q = across[segments], across[following[segments]]
            span = q - p
            u = np.clip(-np.sum(p * span, axis=1) / np.maximum(np.sum(span * span, axis=1), 1e-300), 0.0, 1.0)
            nearest = segments[np.argmin(np.linalg.norm(p + u[:, None] * span, axis=1))]
            ends = [nearest, following[nearest]]
            return int(min(ends, key=lambda i: np.linalg.norm(across[i])))
        if ahead.any():
            candidates = np.flatnonzero(ahead)
            return int(candidates[np.argmin(np.linalg.norm(across[candidates], axis=1))])
    return int(np.argmin(np.linalg.norm(rim - piece[0], axis=1)))


def _from_line(points: Array, piece: Array) -> tuple[Array, Array] | None:
    """Where `points` lie against the line of the piece's first step (through its first
    point): how far along it, and their offsets across it; None if the piece makes no step."""
    step = piece[1] - piece[0] if len(piece) >= 2 else np.zeros(3)
    length = np.linalg.norm(step)
    if length == 0:
        return None
    tangent = step / length
    offsets = points - piece[0]
    along = offsets @ tangent
    return along, offsets - along[:, None] * tangent


def _sides_with_next(rim: Array, position: int, piece: Array) -> bool:
    """Whether the rim point at `position`, where the edge `piece` (starting at its exit)
    leaves, lies on the side of the edge of the next rim point rather than the previous one:
    their directions from the edge's line, across it, compared."""
    if len(rim) < 3:
        return True
    from_line = _from_line(rim[[position - 1, position, (position + 1) % len(rim)]], piece)
    if from_line is None:
        return True
    across = from_line[1]
    lengths = np.linalg.norm(across, axis=1)
    if np.any(lengths == 0):
        return True  # on the line: either side will do
    directions = across / lengths[:, None]
    return bool(directions[1] @ directions[2] >= directions[1] @ directions[0])


def _cyclic_range(start: int, stop: int, length: int) -> Indices:
    """Positions start, start + 1, ..., stop of a closed loop of `length`."""
    return np.arange(start, stop + (length if stop < start else 0) + 1) % length


class _EdgeGraph:
    """The rebuilt edges as a graph: nodes are the exits and corners, each piece an edge."""

    def __init__(self, curve: FeatureCurve) -> None:
        self.curve = curve
        self.links: dict[tuple, list[tuple[tuple, _Step]]] = {}
        for i in range(len(curve.pieces)):
            head, tail = self.node(i, 0), self.node(i, 1)
            self.links.setdefault(head, []).append((tail, (i, False)))
            self.links.setdefault(tail, []).append((head, (i, True)))

    def node(self, piece: int, end: int) -> tuple:
        corner = self.curve.joints[piece][end]
        return ("exit", piece, end) if corner is None else ("corner", corner)

    def _reach(self, start: tuple) -> dict[tuple, tuple[tuple, _Step] | None]:
        came: dict[tuple, tuple[tuple, _Step] | None] = {start: None}
        queue = [start]
        for node in queue:
            for other, step in self.links.get(node, []):
                if other not in came:
                    came[other] = (node, step)
                    queue.append(other)
        return came

    def component(self, node: tuple) -> frozenset:
        return frozenset(self._reach(node))

    def path(self, start: tuple, stop: tuple) -> list[_Step]:
        came = self._reach(start)
        steps = []
        while stop != start:
            previous = came[stop]
            assert previous is not None
            stop, step = previous
            steps.append(step)
        return steps[::-1]


def _walked(curve: FeatureCurve, path: list[_Step]) -> list[Array]:
    """The points along a walk over the rebuilt edges: each piece in the walked direction,
    the corners between them."""
    parts = []
    for number, (piece, backwards) in enumerate(path):
        points = curve.pieces[piece][::-1] if backwards else curve.pieces[piece]
        parts.append(points)
        arrive = curve.joints[piece][0 if backwards else 1]
        if arrive is not None and number + 1 < len(path):
            parts.append(curve.corners[arrive][None])
    return parts


def _by_face(cloud: Array, normals: Array, members: Indices, labels: Indices, on_rim: NDArray[np.bool_],
             d: float) -> Indices:
    """`labels` made one per face: each set of points linked by neighbours within 2 d whose
    normals agree within 20° (one face: a sharp edge between them breaks the links) takes the
    label most of its rim points have, where at least half of them, and more than any other
    label, have it (with 60 %, at a cube corner cut to 3.5 d, a face whose 4 rim points had
    labels 2:1:1 kept three labels). A set with no point on the rim borders no part of the
    hole and belongs to no face (label -1): given the labels of their nearest rim points, as
    they were, a block's rounded vertical edge 3-5 d below a hole's rim voted for the top
    face, its fill 0.7 d off, and Fandisk's hole IV (vertex cloud) was 0.21 d off, now 0.05 d;
    on 40 random holes in the block 30 are right, 28 before, none worse. A point whose
    normal agrees with none of its neighbours' (beside an edge, its normal a blend of both
    faces') belongs to no face (label -1): on a box slab one such point, 1 d off its face and
    labelled with the next one, moved that face's fit at a corner 5 d.

    A point's first label is that of its nearest rim point, which away from the rim, beside
    an edge, often lies on the next face: at a cube corner cut to 3.5 d, 43 of the 90 points
    of one face took the other two faces' labels. (Labels drawn in the hole's plane, as first
    built, were worse where faces steep to it fold over each other: on Fandisk's hole V, 20k
    points, 21 of the 49 points given to the narrow face between its two corners belonged to
    the next face, and that face's fitted surface pulled the rebuilt edge 5 d off.)"""
    if len(members) < 2:
        return labels
    component = _face_sets(cloud, normals, members, d)
    relabelled = labels.copy()
    groups, sizes = np.unique(component, return_counts=True)
    relabelled[np.isin(component, groups[sizes == 1])] = -1
    for group in groups[sizes > 1]:
        mine = component == group
        if not np.any(mine & on_rim):
            relabelled[mine] = -1
            continue
        voters = mine & on_rim
        votes = np.bincount(labels[voters])
        if votes.max() >= 0.5 * np.count_nonzero(voters) and np.count_nonzero(votes == votes.max()) == 1:
            relabelled[mine] = np.argmax(votes)
    # A face's other sets must face within 30° of its largest one: beside an edge that was
    # not rebuilt, a third face's points took the label of the face across it (random holes:
    # a Fandisk hole 1.80 -> 0.10 d off, a block hole 2.23 -> 0.71 d; fewer points there).
    for label in np.unique(relabelled[relabelled >= 0]):
        face = relabelled == label
        sets, counts = np.unique(component[face], return_counts=True)
        if len(sets) < 2:
            continue
        main = _mean_axis(normals[members[face & (component == sets[np.argmax(counts)])]])
        for group in sets:
            part = face & (component == group)
            if abs(_mean_axis(normals[members[part]]) @ main) < np.cos(np.radians(30.0)):
                relabelled[part] = -1
    return relabelled


def _face_sets(cloud: Array, normals: Array, members: Indices, d: float) -> Indices:
    """The component of each of `members` when neighbours within 2 d whose normals agree
    within 20° are linked: one per face, a sharp edge between them breaking the links."""
    sources, targets = _near_pairs(cloud, members, 2 * d, k=12)
    agree = np.abs(np.sum(normals[members][sources] * normals[members][targets], axis=1))
    linked = agree >= np.cos(np.radians(20.0))
    return _graph.components(len(members), sources[linked], targets[linked])


def _faces_apart(cloud: Array, normals: Array, members: Indices, apart: NDArray[np.bool_],
                 on_rim: NDArray[np.bool_], d: float) -> tuple[Indices, list[Indices]]:
    """The faces among `members`, for a featured hole whose edges were not rebuilt: labels 0,
    1, ... (-1: none), the largest first, and the other surfaces there (positions into
    `members`). The `_face_sets` of the members `apart` from the features, each other member
    joining the set of its nearest such point where their normals agree within 20°: a narrow
    face between two edges has every rim point within 2 d of one. Faces: the sets with at
    least 3 points on the rim (`on_rim`) and 10 in all; other sets of 10 are surfaces."""
    labels = np.full(len(members), -1, dtype=np.int64)
    if np.count_nonzero(apart) < 2:
        return labels, []
    component = np.full(len(members), -1, dtype=np.int64)
    component[apart] = _face_sets(cloud, normals, members[apart], d)
    near = np.flatnonzero(~apart)
    if len(near):
        nearest = np.flatnonzero(apart)[knn(cloud[members[apart]], 1, cloud[members[near]])[0][:, 0]]
        agree = np.abs(np.sum(normals[members[near]] * normals[members[nearest]], axis=1)) >= np.cos(np.radians(20.0))
        component[near[agree]] = component[nearest[agree]]
    groups, sizes = np.unique(component[component >= 0], return_counts=True)
    sets = [g for g, size in zip(groups, sizes) if size >= 10]
    faces = [g for g in sets if np.count_nonzero(on_rim[component == g]) >= 3]
    for label, group in enumerate(sorted(faces, key=lambda g: -np.count_nonzero(component == g))):
        labels[component == group] = label
    return labels, [np.flatnonzero(component == g) for g in sets if g not in faces]


def _trimmed(results: list[tuple[Array, Array, Array, NDArray[np.bool_]]], faces: list[tuple[Array, Array]],
             step: float, bystanders: Sequence[tuple[Array, Array]] = ()
             ) -> list[tuple[Array, Array, Array, NDArray[np.bool_]]]:
    """The new points of faces filled each across a whole hole, cut back to where they belong:
    a face's new point is dropped where it lies on the other side of another face's surface
    (that face's points, old and new, nearest it: their plane) than the face's own points
    near there, by more than 0.3 `step`. That is where the face runs on past the edge they
    share, convex or concave: past a convex edge a face's extension lies outside the other
    face, past a concave one inside it, and in both cases across it from the face itself.
    Points with less room (`ROOM` front spacings) from a point an earlier face kept are
    dropped (the faces overlap along the edge). `bystanders` (points, normals): surfaces that
    grow no fill (no rim of their own in the hole) but trim the faces as theirs do: the one
    face found beside a narrow face between two edges ran on across it, 5.3 d off."""
    surfaces = [(np.vstack([seeds, points]), np.vstack([normals, new_normals]))
                for (seeds, normals), (points, new_normals, _, _) in zip(faces, results)] + list(bystanders)
    kept_points: list[Array] = []
    trimmed = []
    for a, ((own, _), part) in enumerate(zip(faces, results)):
        points = part[0]
        keep = np.ones(len(points), dtype=bool)
        for b, (surface, surface_normals) in enumerate(surfaces):
            if b == a or not len(points):
                continue
            nearest = knn(surface, 1, points)[0][:, 0]
            q, n = surface[nearest], surface_normals[nearest]
            beyond = np.sum(n * (points - q), axis=1)
            mine = own[knn(own, min(8, len(own)), q)[0]]  # the face's own points nearest there
            side = np.einsum("ij,ikj->i", n, mine - q[:, None, :])
            keep &= ~((np.sign(beyond) != np.sign(side)) & (np.abs(beyond) > 0.3 * step))
        earlier = np.vstack([np.empty((0, 3)), *kept_points])
        if len(earlier) and np.any(keep):  # earlier faces may have kept nothing
            keep[keep] = knn(earlier, 1, points[keep])[1][:, 0] >= ROOM * FRONT_SPACING * step
        kept_points.append(points[keep])
        trimmed.append(tuple(values[keep] for values in part))
    return trimmed


def _linked_to_rims(cloud: Array, around: Indices, rims: Indices, d: float) -> NDArray[np.bool_]:
    """Which of the points `around` a hole are linked to its rims by a path of neighbours
    (12 nearest, within 3 d): the surface the hole is in, not another sheet of the object
    that lies within reach across the air (a part's far side, an overhang). Measured: a hole
    of radius 6 d in a plane 4-5 d under another got no point, 6 d under it 3.4 d off; one
    of 40 random holes in Fandisk (a sheet 6-8 d over it) 0.91 d off, now 0.03 d."""
    on_rim = np.isin(around, rims)
    if not np.any(on_rim):  # every rim point stray: nothing to tell the sheets by
        return np.ones(len(around), dtype=bool)
    i, j = _near_pairs(cloud, around, 3 * d, k=12)
    component = _graph.components(len(around), i, j)
    return np.isin(component, component[on_rim])


def _around_rims(cloud: Array, hole: Hole, radius: float, margin: float) -> tuple[Indices, Indices, Indices]:
    """The indices of a hole's rim points (its islands' too), of every point within `radius`
    plus `margin` of its centroid's farthest rim point (`nearby`), and of those of them within
    `radius` of a rim point (`around`)."""
    rims = np.concatenate([hole.boundary, *hole.islands])
    reach = np.linalg.norm(cloud[rims] - hole.centroid, axis=1).max() + radius + margin
    nearby = within(cloud, hole.centroid, reach)
    around = nearby[knn(cloud[rims], 1, cloud[nearby])[1][:, 0] <= radius]
    return rims, nearby, around


def _spacing_around(cloud: Array, hole: Hole, radius: float) -> tuple[float, Array]:
    """`_sample_spacing` of the points within `radius` of a hole's rims, and the points that
    holds (every point in the hole's reach, `radius` beyond its rims)."""
    _, nearby, around = _around_rims(cloud, hole, radius, radius)
    return _sample_spacing(cloud[nearby], cloud[around], radius), cloud[nearby]


def _sample_spacing(nearby: Array, around: Array, radius: float) -> float:
    """The spacing of new points that matches the density around the hole: the square root of
    the area per point, counted within `radius` (median over the points `around` the hole;
    `nearby` holds every point within `radius` of them; up to 128 are counted)."""
    k = min(128, len(nearby))
    # Counted among the 64 nearest first (an even sampling has about 33 within 3 d), among all
    # 128 only where the 64th is still within `radius`: the same counts, in half the time.
    first = min(64, k)
    distances = knn(nearby, first, around)[1]
    count = np.count_nonzero(distances <= radius, axis=1)
    more = distances[:, -1] <= radius
    if first < k and np.any(more):
        count[more] = np.count_nonzero(knn(nearby, k, around[more])[1] <= radius, axis=1)
    return float(np.sqrt(np.median(np.pi * radius**2 / (count + 1))))  # + the point itself


def _saliency_peak(
    guess: Array, search: Array, voters: _core.Cloud, normals: Array, strength: Array, sigma: float, d: float,
    workers: int | None,
) -> Array:
    """Each guess moved along its search direction to the peak of normalised surface saliency
    (SPEC §8 steps 3–4): dense votes at seven imaginary points d apart and the parabola through
    the best three, then the same 4x finer around that peak."""
    tokens = _stick_tokens(normals, strength)
    peak = np.zeros(len(guess))
    for spacing in (d, d / 4):
        # Seven imaginary points (Eq. 13) around the current estimate, then again 4x finer.
        offsets = SEARCH_OFFSETS * spacing
        centre = guess + peak[:, None] * search
        probes = (centre[:, None, :] + offsets[None, :, None] * search[:, None, :]).reshape(-1, 3)
        saliency = _normalised_saliency(voters.vote_at(probes, tokens, float(sigma), _validate.workers(workers)),
                                        workers)
        saliency = saliency.reshape(len(guess), len(offsets))
        peak = peak + _parabola_peak(saliency, spacing)
    return guess + peak[:, None] * search


def _quadric_height(
    guess: Array, search: Array, voters: _core.Cloud, strength: Array, d: float, select: bool = False,
    workers: int | None = None,
) -> Array:
    """Each guess moved along its search direction onto the quadric height field fitted, by
    weighted least squares, to its 64 nearest known points (weights: Gaussian of scale 3 d
    times the points' stick strength), in Rust (``tvfill_core::surface``). Falls back to a
    plane where the quadric is ill posed. Measured on a hole of radius 19 d in a cylinder of
    radius 15 d: 32 points at scale 2 d gave a max error of 0.60 d, 64 at 3 d 0.10 d.

    With `select`, the plane is kept wherever the quadric's three curvature terms do not
    explain significantly more (F > QUADRIC_F): fitted at a rim under noise, a quadric bends
    across the hole that the plane does not (see `_refine_curve`)."""
    if len(guess) == 0:
        return guess
    heights = voters.quadric_heights(
        np.ascontiguousarray(strength, dtype=np.float64), np.ascontiguousarray(guess),
        np.ascontiguousarray(search), float(d), QUADRIC_F if select else None, _validate.workers(workers),
    )
    return guess + heights[:, None] * search


def _voted_normals(
    points: Array, search: Array, voters: _core.Cloud, normals: Array, strength: Array, sigma: float,
    workers: int | None,
) -> tuple[Array, Array]:
    """Normals (e1 of the dense vote, signed like `search`) and confidence ((λ1 − λ2)/λ1)."""
    tokens = _stick_tokens(normals, strength)
    votes = voters.vote_at(np.ascontiguousarray(points), tokens, float(sigma), _validate.workers(workers))
    values, vectors = eigh3(votes, workers=workers)
    return signed_like(vectors[:, :, 0], search), _surface_share(values)


def _normalised_saliency(tensors: Array, workers: int | None) -> Array:
    """``(λ1 − λ2)/λ1`` of every tensor (0 where there is no vote).

    Not the paper's ``λ1 − λ2``: the raw saliency also grows with the vote strength, which is
    larger nearer the voters, so on curved surfaces its peak is pulled towards the rim's side.
    Measured at the centre of a hole of radius 5 d in a sphere of radius 20 d (exact normals):
    raw peak 0.27 d inside the sphere, normalised 0.03 d.
    """
    return _surface_share(eigh3(tensors, workers=workers)[0])


def _parabola_peak(saliency: Array, spacing: float) -> Array:
    """Offset of the peak of each row of samples (spacing apart, centred on 0): the parabola
    through the best sample and its two neighbours (SPEC §8's "local3", measured better than
    the 7-point fit)."""
    count = saliency.shape[1]
    best = np.clip(np.argmax(saliency, axis=1), 1, count - 2)
    rows = np.arange(len(saliency))
    left, mid, right = saliency[rows, best - 1], saliency[rows, best], saliency[rows, best + 1]
    curvature = left - 2 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    return (best - count // 2 + np.clip(shift, -1, 1)) * spacing
