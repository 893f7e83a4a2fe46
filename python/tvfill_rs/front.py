"""Growing new points into a hole from its rim, front by front (an advancing front): hexagonal
proposals around every front point, moved onto the surface, kept where they have room, and
the voids where fronts meet filled last.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._geometry import Frame, inside_polygon, spaced_subset, tangent_axes
from .implicit import RimImplicit
from .surface import quadric_height, saliency_peak, voted_normals

if TYPE_CHECKING:  # sub-holes use the front's spacing: imported for the annotation only
    from .subholes import SubHoles

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: New points are grown this many `step`s apart (the hexagon spacing of `advance`) and keep
#: `ROOM` of that spacing from every known point (see `advance`).
FRONT_SPACING = 0.92


ROOM = 0.8


@dataclass(frozen=True)
class Region:
    """Where new points of a hole may go: inside the hole's outline (in its plane), outside its
    islands, near its centroid, and on the right face of a featured hole."""

    frame: Frame
    outline: Array
    islands: list[Array]
    centroid: Array
    radius: float
    sub_holes: SubHoles | None

    def holds(self, points: Array, side: int, step: float) -> NDArray[np.bool_]:
        flat = self.frame.project(points)
        if self.sub_holes is None:
            inside = inside_polygon(self.outline, flat)
        else:
            inside = self.sub_holes.holds(points, side)
        for island in self.islands:
            inside &= ~inside_polygon(island, flat)
        inside &= np.linalg.norm(points - self.centroid, axis=1) <= self.radius + step
        return inside


@dataclass
class KnownSurface:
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

    def nearest(self, points: Array, k: int) -> tuple[Indices, Array]:
        """The `k` known points nearest each of `points` (indices into `everything`, distances)."""
        if self._everything_tree is None:
            self._everything_tree = tree_of(self.everything)
        return self._everything_tree.knn(np.ascontiguousarray(points), k)

    def room(self, points: Array) -> Array:
        """Each point's distance to the nearest known point."""
        return self.nearest(points, 1)[1][:, 0]

    def voting(self) -> _core.Cloud:
        """The voters with their kd-tree."""
        if self._voters_tree is None:
            self._voters_tree = tree_of(self.voters)
        return self._voters_tree


def tree_of(points: Array) -> _core.Cloud:
    """`points` with their kd-tree, for several searches, fits or votes among the same points."""
    return _core.Cloud(np.ascontiguousarray(points, dtype=np.float64))


#: Directions stepped from every front point, in its tangent plane (a hexagonal pattern).
_STEPS = np.radians(np.arange(0, 360, 60))


def advance(
    front: Array,
    front_normals: Array,
    known: KnownSurface,
    region: Region,
    side: int,
    step: float,
    sigma: float,
    surface: str | RimImplicit,
    workers: int | None,
) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    """Grow new points into the hole from its rim, front by front (an advancing front).

    Every front point proposes six points one hexagon spacing away in its tangent plane; each
    proposal is moved onto the surface along that normal, kept if it lies in the region and
    no known point is nearer than 0.8 spacings, and thinned against the other proposals. The
    kept points vote for the next front. The front follows the surface, so deep holes on
    curved surfaces fill as well as flat ones. Where fronts meet they can leave a void wider
    than a spacing (a plane hole of radius 16 d can keep its middle 1 d from every point);
    once the front dies, such voids get a point each (`_void_guesses`).
    """
    # Proposals 0.92 `step` apart give the cloud's density without gaps at the rims (one step
    # apart, thinned at 0.75 of it, gives 0.8-0.9 of it). 0.8 spacings from every known point
    # (0.75 among themselves) keep small holes in spheres at 1.14 new points per removed one
    # on average (0.75 reached 1.5).
    spacing = FRONT_SPACING * step
    rim, rim_normals = front, front_normals
    placed: list[tuple[Array, Array, Array]] = []  # (points, normals, confidence) of each step
    for _ in range(int(4 * region.radius / spacing) + 8):  # bounded; stops when the front dies
        grown = _grow(
            *_hexagon_guesses(front, front_normals, region.frame, spacing),
            known,
            region,
            side,
            spacing,
            ROOM * spacing,
            sigma,
            surface,
            workers,
        )
        if grown is None:
            break
        placed.append(grown)
        front, front_normals = grown[0], grown[1]
    for _ in range(3):  # rarely does a second pass add anything
        points = np.vstack([rim, *(p for p, _, _ in placed)])
        normals = np.vstack([rim_normals, *(n for _, n, _ in placed)])
        grown = _grow(
            *_void_guesses(points, normals, known, region.frame, spacing),
            known,
            region,
            side,
            spacing,
            spacing,
            sigma,
            surface,
            workers,
        )
        if grown is None:
            break
        placed.append(grown)
    if not placed:
        return np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool)
    points, normals, confidence = (np.concatenate(parts) for parts in zip(*placed))
    return points, normals, confidence, np.zeros(len(points), bool)


def _hexagon_guesses(front: Array, normals: Array, frame: Frame, spacing: float) -> tuple[Array, Array]:
    """Six guesses around each front point, `spacing` away in its tangent plane (the first
    along the hole's first axis), with the point's normal as their search direction."""
    a, b = tangent_axes(normals, frame.u, frame.v)
    directions = np.cos(_STEPS)[None, :, None] * a[:, None, :] + np.sin(_STEPS)[None, :, None] * b[:, None, :]
    return (front[:, None, :] + spacing * directions).reshape(-1, 3), np.repeat(normals, len(_STEPS), axis=0)


def _void_guesses(
    points: Array, normals: Array, surface: KnownSurface, frame: Frame, spacing: float
) -> tuple[Array, Array]:
    """Guesses in the voids among `points`: a point whose eight nearest known points leave a
    gap wider than 90° around it (60° in a hexagonal pattern) proposes one spacing into the
    gap's middle, and the proposal is pushed away from its three nearest known points, in its
    tangent plane, toward the void's middle (a few relaxation steps; pushed by the points
    within 1.5 spacings: with 1, at a cube corner cut to 3.1 d, a face's one void guess stayed
    0.92 spacings from its nearest points, one spacing needed, and the face got no point)."""
    known = surface.everything
    index = surface.nearest(points, min(9, len(known)))[0][:, 1:]  # the point itself first
    a, b = tangent_axes(normals, frame.u, frame.v)
    offsets = known[index] - points[:, None, :]
    angles = np.sort(
        np.arctan2(np.einsum("nkc,nc->nk", offsets, b), np.einsum("nkc,nc->nk", offsets, a)), axis=1
    )
    gaps = np.diff(np.concatenate([angles, angles[:, :1] + 2 * np.pi], axis=1), axis=1)
    widest = np.argmax(gaps, axis=1)
    rows = np.flatnonzero(gaps[np.arange(len(gaps)), widest] > np.radians(90.0))
    middle = angles[rows, widest[rows]] + 0.5 * gaps[rows, widest[rows]]
    guess = points[rows] + spacing * (np.cos(middle)[:, None] * a[rows] + np.sin(middle)[:, None] * b[rows])
    search = normals[rows]
    if len(guess) == 0:
        return guess, search
    for _ in range(6):
        nearest, distance = surface.nearest(guess, 3)
        away = (guess[:, None, :] - known[nearest]) / np.maximum(distance, 1e-12)[..., None]
        push = np.sum(away * np.maximum(1.5 * spacing - distance, 0.0)[..., None], axis=1)
        push -= np.sum(push * search, axis=1, keepdims=True) * search
        guess = guess + 0.5 * push
    return guess, search


def _grow(
    guess: Array,
    search: Array,
    known: KnownSurface,
    region: Region,
    side: int,
    spacing: float,
    room: float,
    sigma: float,
    surface: str | RimImplicit,
    workers: int | None,
) -> tuple[Array, Array, Array] | None:
    """The guesses that become new points `(points, normals, confidence)`: moved along
    `search` onto the surface, in the region, with no known point nearer than `room`, spaced
    0.75 `spacing` apart (the roomiest first), and added to `known`; None when none is left."""
    keep = region.holds(guess, side, spacing) & (known.room(guess) >= room)
    guess, search = guess[keep], search[keep]
    if len(guess) == 0:
        return None
    if isinstance(surface, RimImplicit):
        points = surface.project(guess, workers)
    elif surface == "voting":
        points = saliency_peak(
            guess, search, known.voting(), known.normals, known.strength, sigma, spacing, workers
        )
    else:
        points = quadric_height(guess, search, known.voting(), known.strength, spacing, workers=workers)
    # A guess is one spacing from a known point, on its tangent plane: the surface lies
    # within curvature x spacing² / 2 of it (0.25 d even for a radius of 2 d). A guess the
    # fit moves farther had no surface around it to fit (beside a rebuilt edge far from its
    # face's rim, where the fit sees only the edge's line, guesses of a 100k Fandisk move 31 d).
    fresh = (np.linalg.norm(points - guess, axis=1) <= 0.5 * spacing) & region.holds(points, side, spacing)
    clear = known.room(points)
    fresh &= clear >= room
    # The roomiest first (a void gets its middle). Many guesses lie exactly one spacing from
    # the point that proposed them, their room equal but for rounding: they are taken nearest
    # the hole's centre first, an order of the points themselves rather than of the rounding
    # or of the order they were proposed in (which follows the normals' signs).
    room_rank = np.round(clear[fresh] / (1e-6 * spacing))  # 1e8 d from the origin, rounding is 1e-8 d
    from_centre = np.linalg.norm(points[fresh] - region.centroid, axis=1)
    order = np.flatnonzero(fresh)[np.lexsort((from_centre, -room_rank))]
    points, search = points[order], search[order]
    kept = spaced_subset(points, 0.75 * spacing)
    points, search = points[kept], search[kept]
    if len(points) == 0:
        return None
    normals, confidence = voted_normals(
        points, search, known.voting(), known.normals, known.strength, sigma, workers
    )
    known.add(points, normals, confidence)
    return points, normals, confidence
