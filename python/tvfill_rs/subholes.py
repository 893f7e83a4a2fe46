"""A featured hole cut into one sub-hole per face: the rebuilt edges split its rim into stretches,
and each face's outline is drawn in that face's own plane; the points around the hole are
labelled by face, so that faces are never blended across an edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _graph
from ._geometry import Frame, inside_polygon, mean_axis, polygon_area
from ._graph import near_pairs
from .cloud import knn
from .curves import FeatureCurve
from .front import FRONT_SPACING, ROOM
from .holes.classify import Hole

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: A step along a rebuilt edge: the piece, and whether it is walked from its tail to its head.
_Step = tuple[int, bool]


@dataclass(frozen=True)
class _Face:
    """One sub-hole of a featured hole: the stretches of rim that belong to one face and the
    rebuilt edges that close them into an outline (docs/method.md §7)."""

    arcs: list[Indices]  #: positions in the rim loop of each stretch, in order
    paths: list[list[_Step]]  #: after each stretch, the edges walked to the next one
    frame: Frame | None = None  #: the face's own plane, once its points are known
    outline: Array | None = None  #: (m, 2) the closed outline in that plane

    @property
    def pieces(self) -> set[int]:
        return {piece for path in self.paths for piece, _ in path}


@dataclass(frozen=True)
class SubHoles:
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
    def of(cls, cloud: Array, hole: Hole, curve: FeatureCurve, d: float) -> SubHoles | None:
        """The sub-holes, or None where the edges do not leave the rim in a consistent way."""
        loop = hole.boundary
        exits = [(i, end) for i, joint in enumerate(curve.joints) for end in (0, 1) if joint[end] is None]
        leaving = [
            curve.pieces[i] if end == 0 else curve.pieces[i][::-1] for i, end in exits
        ]  # from the exit
        at = [_crossing(cloud[loop], piece, d) for piece in leaving]
        # An edge that leaves the rim at or beside the point where it entered only grazes
        # the hole and bounds no face: at a cube corner cut to 5.6 d a stub of three points
        # crossed at neighbouring rim points, which of the two by a rounding, and cut out a
        # face with no point to grow from.
        crossings: dict[int, list[int]] = {}
        for (edge, _), position in zip(exits, at):
            crossings.setdefault(edge, []).append(position)
        grazing = {
            edge
            for edge, both in crossings.items()
            if len(both) == 2 and _apart(both[0], both[1], len(loop)) <= 1
        }
        kept = [m for m, (edge, _) in enumerate(exits) if edge not in grazing]
        exits, leaving, at = [exits[m] for m in kept], [leaving[m] for m in kept], [at[m] for m in kept]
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
                back = next(
                    (j % count for j in range(t - 1, t - count, -1) if component[j % count] == component[t]),
                    None,
                )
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

    def drawn(self, cloud: Array, curve: FeatureCurve, normals: list[Array]) -> SubHoles:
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
                normal = mean_axis(face_normals)
            else:
                normal = np.linalg.eigh(np.cov((outline - outline.mean(axis=0)).T))[1][:, 0]
            frame = Frame.facing(outline.mean(axis=0), normal, outline)
            faces.append(_Face(face.arcs, face.paths, frame, frame.project(outline)))
        return SubHoles(curve, self.loop, faces, self.rim_faces)

    def area(self) -> float:
        """The faces' areas: their outlines' in their own planes, summed (a hole around a
        corner or a slab's short edge is larger than any disc its rim spans)."""
        return float(sum(polygon_area(face.outline) for face in self.faces if face.outline is not None))

    def holds(self, points: Array, side: int) -> NDArray[np.bool_]:
        """Which points lie inside face `side`'s outline, in its plane."""
        face = self.faces[side]
        assert face.frame is not None and face.outline is not None, "outlines are drawn first"
        return inside_polygon(face.outline, face.frame.project(points))

    def beside(self, piece: int) -> list[int]:
        """The faces either side of a piece."""
        return [number for number, face in enumerate(self.faces) if piece in face.pieces]

    def meeting(self, corner: int) -> list[int]:
        """The faces that meet at a corner."""
        legs = set(self.curve.legs(corner))
        return [number for number, face in enumerate(self.faces) if len(face.pieces & legs) >= 2]

    def bounding(self, side: int) -> Array:
        """The new points on the edges (and corners) that bound face `side`."""
        return np.vstack(
            _walked(self.curve, [step for path in self.faces[side].paths for step in path])
            or [np.empty((0, 3))]
        )


def _apart(a: int, b: int, count: int) -> int:
    """How many steps apart two positions of a closed loop of `count` points are."""
    return min(abs(a - b), count - abs(a - b))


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


def by_face(
    cloud: Array, normals: Array, members: Indices, labels: Indices, on_rim: NDArray[np.bool_], d: float
) -> Indices:
    """`labels` made one per face: each set of points linked by neighbours within 2 d whose
    normals agree within 20° (one face: a sharp edge between them breaks the links) takes the
    label most of its rim points have, where at least half of them, and more than any other
    label, have it (with 60 %, at a cube corner cut to 3.5 d, a face whose 4 rim points had
    labels 2:1:1 kept three labels). A set with no point on the rim borders no part of the
    hole and belongs to no face (label -1): given the labels of their nearest rim points, a
    block's rounded vertical edge 3-5 d below a hole's rim would vote for the top face and
    bend its fill 0.7 d. A point whose
    normal agrees with none of its neighbours' (beside an edge, its normal a blend of both
    faces') belongs to no face (label -1): on a box slab one such point, 1 d off its face and
    labelled with the next one, moved that face's fit at a corner 5 d.

    A point's first label is that of its nearest rim point, which away from the rim, beside
    an edge, often lies on the next face: at a cube corner cut to 3.5 d, 43 of the 90 points
    of one face take the other two faces' labels. Labels are not drawn in the hole's plane:
    faces steep to it fold over each other there."""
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
    # A face's other sets must face within 30° of its largest one: beside an edge that is not
    # rebuilt, a third face's points can take the label of the face across it.
    for label in np.unique(relabelled[relabelled >= 0]):
        face = relabelled == label
        sets, counts = np.unique(component[face], return_counts=True)
        if len(sets) < 2:
            continue
        main = mean_axis(normals[members[face & (component == sets[np.argmax(counts)])]])
        for group in sets:
            part = face & (component == group)
            if abs(mean_axis(normals[members[part]]) @ main) < np.cos(np.radians(30.0)):
                relabelled[part] = -1
    return relabelled


def _face_sets(cloud: Array, normals: Array, members: Indices, d: float) -> Indices:
    """The component of each of `members` when neighbours within 2 d whose normals agree
    within 20° are linked: one per face, a sharp edge between them breaking the links."""
    sources, targets = near_pairs(cloud, members, 2 * d, k=12)
    agree = np.abs(np.sum(normals[members][sources] * normals[members][targets], axis=1))
    linked = agree >= np.cos(np.radians(20.0))
    return _graph.components(len(members), sources[linked], targets[linked])


def faces_apart(
    cloud: Array,
    normals: Array,
    members: Indices,
    apart: NDArray[np.bool_],
    on_rim: NDArray[np.bool_],
    d: float,
) -> tuple[Indices, list[Indices]]:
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
        agree = np.abs(np.sum(normals[members[near]] * normals[members[nearest]], axis=1)) >= np.cos(
            np.radians(20.0)
        )
        component[near[agree]] = component[nearest[agree]]
    groups, sizes = np.unique(component[component >= 0], return_counts=True)
    sets = [g for g, size in zip(groups, sizes) if size >= 10]
    faces = [g for g in sets if np.count_nonzero(on_rim[component == g]) >= 3]
    for label, group in enumerate(sorted(faces, key=lambda g: -np.count_nonzero(component == g))):
        labels[component == group] = label
    return labels, [np.flatnonzero(component == g) for g in sets if g not in faces]


def trimmed_faces(
    results: list[tuple[Array, Array, Array, NDArray[np.bool_]]],
    faces: list[tuple[Array, Array]],
    step: float,
    bystanders: Sequence[tuple[Array, Array]] = (),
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
    surfaces = [
        (np.vstack([seeds, points]), np.vstack([normals, new_normals]))
        for (seeds, normals), (points, new_normals, _, _) in zip(faces, results)
    ] + list(bystanders)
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
        new_points, new_normals, confidence, on_feature = part
        trimmed.append((new_points[keep], new_normals[keep], confidence[keep], on_feature[keep]))
    return trimmed
