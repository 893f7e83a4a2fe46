"""The built-in sample: a CAD-like part made procedurally, with the paper's five kinds of hole.

The part is a profile extruded along y: a rectangle of 40 x 25 (x by z) whose top-right corner
is rounded by a fillet of radius 10, extruded over 0 <= y <= 30, closed by two flat caps. So it
has planes, a smooth blend (the fillet meets its faces tangentially), sharp 90° edges (straight
between planes, curved where a cap meets the fillet) and corners of three planes. Sampled at
spacing about 1, with every point exactly on the surface, so errors are known exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

LENGTH, HEIGHT, WIDTH, FILLET = 40.0, 25.0, 30.0, 10.0
_ARC_CENTRE = np.array([LENGTH - FILLET, HEIGHT - FILLET])  # in the (x, z) profile plane

#: The five holes of the paper's Table 3: name, what it crosses, centre, radius.
HOLES = [
    ("I", "plane", (15.0, 15.0, HEIGHT), 4.0),
    (
        "II",
        "smooth fillet",
        (_ARC_CENTRE[0] + FILLET * np.cos(np.pi / 4), 15.0, _ARC_CENTRE[1] + FILLET * np.sin(np.pi / 4)),
        4.0,
    ),
    ("III", "edge between planes", (0.0, 15.0, HEIGHT), 4.0),
    (
        "IV",
        "edge between plane and fillet",
        (_ARC_CENTRE[0] + FILLET * np.cos(np.pi / 3), 0.0, _ARC_CENTRE[1] + FILLET * np.sin(np.pi / 3)),
        4.0,
    ),
    ("V", "corner of three planes", (0.0, 0.0, HEIGHT), 4.0),
]


def _profile_walk(spacing: float) -> Array:
    """Points along the closed profile, about `spacing` apart, as (x, z)."""
    pieces = [
        ((0.0, 0.0), (LENGTH, 0.0)),  # bottom
        ((LENGTH, 0.0), (LENGTH, HEIGHT - FILLET)),  # right
        None,  # fillet arc, from angle 0 to 90°
        ((LENGTH - FILLET, HEIGHT), (0.0, HEIGHT)),  # top
        ((0.0, HEIGHT), (0.0, 0.0)),  # left
    ]
    points = []
    for piece in pieces:
        if piece is None:
            count = int(round(FILLET * np.pi / 2 / spacing))
            angle = np.arange(count) / count * np.pi / 2
            points.append(_ARC_CENTRE + FILLET * np.column_stack([np.cos(angle), np.sin(angle)]))
        else:
            start, end = np.array(piece[0]), np.array(piece[1])
            count = int(round(np.linalg.norm(end - start) / spacing))
            points.append(start + (np.arange(count) / count)[:, None] * (end - start))
    return np.vstack(points)


def _inside_profile(xz: Array) -> NDArray[np.bool_]:
    x, z = xz[:, 0], xz[:, 1]
    inside = (x >= 0) & (x <= LENGTH) & (z >= 0) & (z <= HEIGHT)
    in_corner = (x > _ARC_CENTRE[0]) & (z > _ARC_CENTRE[1])
    return inside & ~(in_corner & (np.linalg.norm(xz - _ARC_CENTRE, axis=1) > FILLET))


def _profile_distance(xz: Array) -> Array:
    """Distance in the (x, z) plane from every point to the profile's outline."""
    segments = [
        ((0, 0), (LENGTH, 0)),
        ((LENGTH, 0), (LENGTH, HEIGHT - FILLET)),
        ((LENGTH - FILLET, HEIGHT), (0, HEIGHT)),
        ((0, HEIGHT), (0, 0)),
    ]
    best = np.full(len(xz), np.inf)
    for start, stop in segments:
        a, b = np.array(start, float), np.array(stop, float)
        t = np.clip((xz - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        best = np.minimum(best, np.linalg.norm(xz - (a + t[:, None] * (b - a)), axis=1))
    offset = xz - _ARC_CENTRE
    angle = np.clip(np.arctan2(offset[:, 1], offset[:, 0]), 0, np.pi / 2)
    on_arc = _ARC_CENTRE + FILLET * np.column_stack([np.cos(angle), np.sin(angle)])
    return np.minimum(best, np.linalg.norm(xz - on_arc, axis=1))


def surface_distance(points: Array) -> Array:
    """Exact distance from every point to the part's surface."""
    xz, y = points[:, [0, 2]], points[:, 1]
    outline = _profile_distance(xz)
    beyond = np.maximum(np.maximum(-y, y - WIDTH), 0.0)
    walls = np.hypot(outline, beyond)
    inside = _inside_profile(xz)
    caps = [np.where(inside, np.abs(y - c), np.hypot(outline, y - c)) for c in (0.0, WIDTH)]
    return np.minimum(walls, np.minimum(*caps))


def sample_part(spacing: float = 1.0, seed: int = 0) -> Array:
    """Points spread evenly over the part's surface, jittered along it by up to 0.1 spacing."""
    rng = np.random.default_rng(seed)
    walk = _profile_walk(spacing)
    rows = int(round(WIDTH / spacing))
    y = np.arange(rows + 1) * (WIDTH / rows)
    wall_y = np.repeat(y[None], len(walk), axis=0)
    inner = (wall_y > 0) & (wall_y < WIDTH)
    wall_y = wall_y + inner * rng.uniform(-0.1, 0.1, wall_y.shape) * spacing
    walls = np.column_stack(
        [np.repeat(walk[:, 0], rows + 1), wall_y.ravel(), np.repeat(walk[:, 1], rows + 1)]
    )
    grid = np.stack(
        np.meshgrid(np.arange(0, LENGTH, spacing), np.arange(0, HEIGHT, spacing), indexing="ij"), -1
    )
    grid = grid.reshape(-1, 2) + rng.uniform(-0.1, 0.1, (grid.size // 2, 2)) * spacing
    grid = grid[_inside_profile(grid) & (_profile_distance(grid) > 0.6 * spacing)]
    caps = [np.column_stack([grid[:, 0], np.full(len(grid), c), grid[:, 1]]) for c in (0.0, WIDTH)]
    return np.vstack([walls, *caps])


def cut(points: Array) -> tuple[Array, list[Array]]:
    """The part with the five holes cut, and the removed points of each hole."""
    keep = np.ones(len(points), dtype=bool)
    removed = []
    for _, _, centre, radius in HOLES:
        inside = np.linalg.norm(points - np.array(centre), axis=1) <= radius
        removed.append(points[inside])
        keep &= ~inside
    return points[keep], removed
