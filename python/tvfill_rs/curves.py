"""Rebuilding the sharp edges and corners missing inside a featured hole: where each edge enters
the hole (its feature end), ends matched in pairs or meeting at corners, and the missing
stretch of each edge sampled at the spacing (the paper's Sec. 5).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._geometry import line_through, normal_groups, off_line, within
from .cloud import knn
from .holes.classify import Hole
from .holes.detection import Detection

Array = NDArray[np.float64]
Indices = NDArray[np.int64]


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
        return [
            np.vstack(
                [
                    head if start is None else self.corners[start][None],
                    piece,
                    tail if stop is None else self.corners[stop][None],
                ]
            )
            for piece, head, tail, (start, stop) in zip(self.pieces, self.heads, self.tails, self.joints)
        ]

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


def _feature_end(cloud: Array, members: Indices, end: int, hole: Hole, detection: Detection) -> _FeatureEnd:
    """Where an edge enters the hole: the line where the two faces beside it meet.

    The thinned edge points themselves drift off the true edge near a rim (the field there is
    one-sided), so the line is rebuilt from the faces: the non-feature, non-boundary points
    within 3σ of the end are split in two by their normals (2-means on unoriented normals),
    a plane is fitted to each, and the planes are intersected. Where that is ill posed (faces
    nearly parallel, one face missing or no plane) or disagrees with the edge points, the line
    is the edge points' own (see `straight_run`).
    """
    field, d = detection.field, detection.boundary.spacing
    approx = cloud[end]
    clean = members[~detection.boundary.mask[members]]
    clean = clean if len(clean) >= 3 else members
    closest = clean[np.argsort(np.linalg.norm(cloud[clean] - approx, axis=1), kind="stable")[:8]]
    fitted = line_through(cloud[closest])
    near = within(cloud, approx, 2 * field.sigma)
    # Only the faces behind the end, seen from the hole: across the hole there may be a third
    # face (a corner hole).
    behind = (cloud[near] - approx) @ (approx - hole.centroid) >= 0
    near = near[behind & ~detection.features.mask[near] & ~detection.boundary.mask[near]]
    line = face_intersection(cloud[near], field.normals[near], approx, d) if len(near) >= 6 else None
    # Trust the faces' line only where it agrees with the edge points (on curved faces a plane
    # fit is poor): half or more of the nearest set points within 1.5 d of it, and those
    # within 20° of its direction, if they run 3 d or more to tell it (between a corner and a
    # rim, 3-4 points 1 d apart ran 50° off the edge). Not the end itself: where a set drifts
    # off its edge to the rim, the end is a drifted point (on a slab, 2.3 d off the faces'
    # line, which was right; the set's own line turned 36° and a corner was not rebuilt).
    on_line = (
        closest[[off_line(cloud[i], line) <= 1.5 * d for i in closest]] if line is not None else closest[:0]
    )
    agreeing = line_through(cloud[on_line]) if len(on_line) >= 2 else fitted
    span = np.ptp((cloud[on_line] - agreeing[0]) @ agreeing[1]) if len(on_line) >= 2 else 0.0
    if (
        line is None
        or 2 * len(on_line) < len(closest)
        or (span >= 3 * d and abs(line[1] @ agreeing[1]) < np.cos(np.radians(20.0)))
    ):
        # The straight run where it stays within 30° of the set's line: on Fandisk's vertex
        # cloud (hole V) the run was right and the set's line 22° off, where the set stepped
        # aside; on a slab, where the set drifted off the edge towards the rim, the run through
        # its nearest points turned 43° and the set's line was within 5°.
        run = straight_run(cloud[closest], d)
        line = run if abs(run[1] @ fitted[1]) >= np.cos(np.radians(30.0)) else fitted
    origin, tangent = line
    if tangent @ (hole.centroid - approx) < 0:
        tangent = -tangent
    # The end: the set point near the end (within 3σ) farthest into the hole, dropped onto
    # the line; the line is only good near the end (the edge may curve further away).
    local = members[np.linalg.norm(cloud[members] - approx, axis=1) <= 3 * field.sigma]
    local = (
        local[~detection.boundary.mask[local]]
        if np.count_nonzero(~detection.boundary.mask[local]) >= 3
        else local
    )
    along = (cloud[local] - origin) @ tangent
    position = origin + along.max() * tangent
    # The edge as found, towards the end (raw points: on a curved edge the line is only a
    # tangent), finished by the end itself.
    approach = _without_kinks(np.vstack([cloud[local][np.argsort(along)][:-1], position[None]]), 0.5 * d)
    return _FeatureEnd(position, tangent, approach)


def straight_run(points: Array, d: float) -> tuple[Array, Array]:
    """The line (centre, direction) fitted to `points` (the edge points nearest the end,
    nearest first). A thin edge (one point wide: each point within d/4 of the line through the
    points before and after it, for most of them) is followed only as far as it runs straight:
    from the first two, while each next point lies within 0.75 d of the line so far, once lone
    points more than 0.75 d off it are dropped. On Fandisk's vertex cloud the set of an edge
    into hole V follows the edge for two points beyond the rim, then a row beside it 1.1 d off:
    a line through all eight tilts 22°, and the corner it meets moves 2 d. A ragged band
    (an edge found on a random sampling's even subset zig-zags by a spacing) is fitted as a
    whole."""
    if len(points) < 4 or np.median(_middle_offsets(points)) > 0.25 * d:
        return line_through(points)
    # A lone point off the edge (1.1 d beside the demo's curved edge, second nearest its end)
    # would tilt the first two's line 37°: such points go first.
    points = _without_kinks(points, 0.75 * d)
    line = line_through(points[:2])
    for count in range(3, len(points) + 1):
        if off_line(points[count - 1], line) > 0.75 * d:
            break
        line = line_through(points[:count])
    return line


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


def face_intersection(
    points: Array, normals: Array, near: Array, spacing: float
) -> tuple[Array, Array] | None:
    """The line where the two faces of `points` nearest `near` meet (faces told apart by their
    normals), if both are planes (rms off their plane within a quarter `spacing`). On
    Fandisk's vertex cloud a face beside an edge into hole V is curved (0.69 d rms): its line
    would be 10° off the edge, the edge points' own line is 3°. Where two groups of normals are not
    two planes, three are tried (a corner's third face 4 d behind an end: 2-means put it with
    one of the others)."""
    for count in (2, 3):
        labels = normal_groups(normals, count)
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


def _edge_between(a: _FeatureEnd, b: _FeatureEnd, spacing: float) -> Array:
    """Points on the missing stretch of edge between two matched ends, `spacing` apart.

    A cubic (in chord length) fitted by least squares to the edge points leading to both ends
    follows a curved edge; where both ends lie on one line (within 10° and 1 d) the chord
    between them; with fewer than 4 points on a side, the Hermite curve of the end tangents
    (the end tangents of a curved edge are 20° or more off the edge, and the Hermite curve
    through them bulges off it)."""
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
    """Rebuild the sharp edges (and corners) missing inside a featured hole (docs/method.md §6).

    Ends are paired when each one's tangent points at the other within 30° and the lateral
    offsets are small (tangent projection), and the last two as two ends alone would be when
    the others have paired (`_matched_ends`); three or more unpaired ends whose tangent lines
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
    matches = _matched_ends(ends, d, lambda place: len(within(cloud, place, 2 * d)) == 0)
    matched = {i for pair in matches for i in pair}
    pieces, heads, tails = [], [], []
    for i, j in matches:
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


#: The last two ends left when the others have paired make an edge turning at most this
#: much (degrees) from one end's tangent to the other's, or one whose chord crosses the
#: hole's void (`_matched_ends`).
LAST_TWO_TURN = 45.0


def _matched_ends(
    ends: list[_FeatureEnd], d: float, in_void: Callable[[Array], bool]
) -> list[tuple[int, int]]:
    """The pairs of `ends` (their positions) that make one edge each, best first (see
    `_pair_score`), each end in one pair at most. `in_void`: whether a place lies in the
    hole, away from the cloud's points."""
    pairs = [
        (score, i, j)
        for i in range(len(ends))
        for j in range(i + 1, len(ends))
        if (score := _pair_score(ends[i], ends[j], d, only_two=len(ends) == 2)) is not None
    ]
    matches: list[tuple[int, int]] = []
    taken: set[int] = set()
    for _, i, j in sorted(pairs):
        if i not in taken and j not in taken:
            taken.update((i, j))
            matches.append((i, j))
    left = [i for i in range(len(ends)) if i not in taken]
    if len(left) == 2 and matches:
        # The other ends paired: the last two are each other's, as two ends alone would be,
        # where the edge between them turns little (in a block scan an edge ran along a 14 d
        # hole's rim for 12 d, its ends 4.4 d apart across its line; unpaired, two faces were
        # filled as one and 36 % covered) or crosses the hole (a block's curved edge turned
        # 60°, its chord's middle 7 d from any point). Two edges that leave a corner beside
        # the hole turn 90° with their chord on the surface: no edge of the hole's.
        a, b = ends[left[0]], ends[left[1]]
        straight = -(a.tangent @ b.tangent) >= np.cos(np.radians(LAST_TWO_TURN))
        if (straight or in_void(0.5 * (a.position + b.position))) and _pair_score(
            a, b, d, only_two=True
        ) is not None:
            matches.append((left[0], left[1]))
    return matches


def _pair_score(a: _FeatureEnd, b: _FeatureEnd, d: float, only_two: bool) -> float | None:
    """How well ends `a` and `b` make one edge (lower is better), or None if they cannot: each
    tangent points at the other within 30° and the lateral offsets are small (tangent
    projection). Two ends that can only be each other's (`only_two`) may turn 75° each (120°
    together: the edge turns by their sum) with any lateral offset, so that a curved edge
    matches (its end tangents are 20-50° off the chord; on Fandisk an edge turning 96° through
    a hole of 7 d had them 36° and 60° off, and with 60° each the hole was filled as two faces,
    2.2 d off)."""
    offset = b.position - a.position
    length = float(np.linalg.norm(offset))
    if length == 0.0:
        return None
    u = offset / length
    limit = np.cos(np.radians(75.0 if only_two else 30.0))
    if a.tangent @ u < limit or -b.tangent @ u < limit:
        return None
    turn = np.degrees(np.arccos(np.clip(a.tangent @ u, -1, 1)) + np.arccos(np.clip(-b.tangent @ u, -1, 1)))
    if only_two and turn > 120.0:
        return None
    lateral = max(
        np.linalg.norm(offset - (offset @ a.tangent) * a.tangent),
        np.linalg.norm(offset - (offset @ b.tangent) * b.tangent),
    )
    if lateral > max(2 * d, 0.25 * length) and not only_two:
        return None
    return float(2 * lateral / length + (1 - a.tangent @ u) + (1 + b.tangent @ u))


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
    return off_line(point, (end.position, end.tangent))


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


def in_hole(curve: FeatureCurve, cloud: Array, step: float) -> FeatureCurve:
    """The pieces without their points among the cloud's (within 0.7 step of a point): a set's
    end can lie well before the rim, and the stretch from it to the rim is there already.
    Refined with the rest, such points move off the edge where the faces' points beside it
    are few (2.2 d on a plate whose edge set stops 5 d short of the rim)."""
    pieces = []
    for piece in curve.pieces:
        inside = knn(cloud, 1, piece)[1][:, 0] >= 0.7 * step if len(piece) else np.zeros(0, bool)
        pieces.append(piece[inside] if np.any(inside) else piece)
    return curve.moved(pieces, curve.corners)


def following(curve: FeatureCurve, corners: list[Array]) -> list[Array]:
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
