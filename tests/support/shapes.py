"""Analytic test shapes, sampled evenly at spacing about `h`, with their exact normals.

Every generator returns points (n, 3) and, where the surface is smooth there, unit normals
(n, 3). Sampling is a jittered grid (or a Fibonacci spiral on the sphere), so the mean
nearest-neighbour distance is close to, and a little below, `h`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def jittered_grid(nu: int, nv: int, h: float, rng: np.random.Generator, jitter: float = 0.1) -> Array:
    """(nu*nv, 2) grid coordinates of spacing h, each moved by up to `jitter * h`."""
    u, v = np.meshgrid(np.arange(nu) * h, np.arange(nv) * h, indexing="ij")
    grid = np.column_stack([u.ravel(), v.ravel()])
    return grid + rng.uniform(-jitter * h, jitter * h, grid.shape)


def plane(size: float, h: float, rng: np.random.Generator) -> tuple[Array, Array]:
    """A square patch of the plane z = 0 centred at the origin; normals +z."""
    n = int(round(size / h)) + 1
    uv = jittered_grid(n, n, h, rng) - size / 2
    points = np.column_stack([uv, np.zeros(len(uv))])
    return points, np.tile([0.0, 0.0, 1.0], (len(points), 1))


def sphere(radius: float, h: float) -> tuple[Array, Array]:
    """A Fibonacci-spiral sampling of a sphere centred at the origin; outward normals."""
    n = int(round(4 * np.pi * radius**2 / (h * h * np.sqrt(3) / 2)))  # hexagonal-packing density
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z * z)
    normals = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    return radius * normals, normals


def cylinder(radius: float, length: float, h: float, rng: np.random.Generator) -> tuple[Array, Array]:
    """An open cylinder about the z axis, z in [-length/2, length/2]; outward normals."""
    around = int(round(2 * np.pi * radius / h))
    along = int(round(length / h)) + 1
    grid = jittered_grid(around, along, 1.0, rng)
    angle = grid[:, 0] * 2 * np.pi / around
    z = grid[:, 1] * h - length / 2
    normals = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(len(angle))])
    return np.column_stack([radius * normals[:, :2], z]), normals


def _line(length: float, h: float, rng: np.random.Generator, start: int = 0) -> Array:
    """Positions k*h (k = start .. length/h), each moved along the line by up to 0.1 h."""
    t = np.arange(start, int(round(length / h)) + 1) * h
    return t + rng.uniform(-0.1 * h, 0.1 * h, len(t))


def _face(
    u_axis: Array,
    v_axis: Array,
    u_range: tuple[float, float],
    depth: float,
    h: float,
    rng: np.random.Generator,
) -> Array:
    """Grid points o + u*u_axis + v*v_axis with u in u_range, v in [h, depth] (the row v=0 excluded)."""
    nu = int(round((u_range[1] - u_range[0]) / h)) + 1
    nv = int(round(depth / h))
    uv = jittered_grid(nu, nv, h, rng)
    uv[:, 0] += u_range[0]
    uv[:, 1] += h
    return uv[:, :1] * u_axis + uv[:, 1:] * v_axis


def wedge(
    size: float, h: float, rng: np.random.Generator, angle_deg: float = 90.0
) -> tuple[Array, Array, Array]:
    """Two half-planes meeting along the x axis at a dihedral angle (90°: an L shape).

    Face A spans +y (normal +z); face B spans (0, cos θ, sin θ). Returns points, the normals
    of their faces (edge points: zero vectors) and a mask of the points on the edge line.
    """
    theta = np.radians(angle_deg)
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    b_dir = np.array([0.0, np.cos(theta), np.sin(theta)])
    half = (-size / 2, size / 2)
    face_a = _face(x, y, half, size / 2, h, rng)
    face_b = _face(x, b_dir, half, size / 2, h, rng)
    along = _line(size, h, rng) - size / 2
    edge = np.column_stack([along, np.zeros((len(along), 2))])
    points = np.vstack([edge, face_a, face_b])
    normals = np.vstack(
        [
            np.zeros((len(edge), 3)),
            np.tile([0.0, 0.0, 1.0], (len(face_a), 1)),
            np.tile([0.0, -np.sin(theta), np.cos(theta)], (len(face_b), 1)),
        ]
    )
    on_edge = np.zeros(len(points), bool)
    on_edge[: len(edge)] = True
    return points, normals, on_edge


def cube_corner(size: float, h: float, rng: np.random.Generator) -> Array:
    """The three faces x=0, y=0, z=0 of the octant [0, size]^3, their edges and the corner.

    The corner (the origin) is the first point; then the three edge lines, then the faces.
    """
    axes = np.eye(3)
    parts = [np.zeros((1, 3))]
    for a in range(3):
        parts.append(_line(size, h, rng, start=1)[:, None] * axes[a])
    for a in range(3):
        u, v = axes[(a + 1) % 3], axes[(a + 2) % 3]
        parts.append(_face(u, v, (h, size), size - h, h, rng))
    return np.vstack(parts)


def random_rotation(rng: np.random.Generator) -> Array:
    """A uniformly random 3x3 rotation matrix."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def angle_deg(a: Array, b: Array) -> Array:
    """Angle between unoriented unit vectors, row by row, in degrees (0..90)."""
    cos = np.abs(np.sum(a * b, axis=1)) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def cube(size: float, h: float, rng: np.random.Generator) -> Array:
    """The surface of the cube [0, size]^3 (see :func:`box`)."""
    return box((size, size, size), h, rng)


def box(sizes: tuple[float, float, float], h: float, rng: np.random.Generator) -> Array:
    """The surface of the box [0, sizes[0]] x [0, sizes[1]] x [0, sizes[2]]: lattice points of
    spacing about h on its six faces.

    Each point is jittered by up to 0.1 h along the faces it lies on, so edge and corner points
    stay exactly on their edges and corners.
    """
    counts = [int(round(s / h)) for s in sizes]
    axes = [np.arange(n + 1) for n in counts]
    lattice = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    on_surface = np.any((lattice == 0) | (lattice == counts), axis=1)
    lattice = lattice[on_surface]
    free = (lattice != 0) & (lattice != counts)
    jitter = rng.uniform(-0.1, 0.1, lattice.shape) * free
    return (lattice + jitter) * (np.asarray(sizes) / counts)


def capped_cylinder(radius: float, length: float, h: float, rng: np.random.Generator) -> Array:
    """A closed cylinder about the z axis: the side (z in [-length/2, length/2]) and two flat caps."""
    side, _ = cylinder(radius, length, h, rng)
    n = int(np.ceil(radius / h))
    cap = jittered_grid(2 * n + 1, 2 * n + 1, h, rng) - n * h
    cap = cap[np.linalg.norm(cap, axis=1) < radius - 0.5 * h]
    caps = [np.column_stack([cap, np.full(len(cap), z)]) for z in (-length / 2, length / 2)]
    return np.vstack([side, *caps])


def cut(points: Array, centre: Array, radius: float) -> Array:
    """`points` without those within `radius` of `centre` (a hole, or a notch at a border)."""
    return points[np.linalg.norm(points - np.asarray(centre), axis=1) > radius]


def plane_graded(size: float, h: float, rng: np.random.Generator) -> Array:
    """A square patch of z = 0 whose spacing grows smoothly from h (at x = -size/2) to 2h."""
    # x(s) with dx/ds = h (1 + s/size'): spacing h at one side, 2h at the other.
    columns, x = [], -size / 2
    while x <= size / 2:
        columns.append(x)
        x += h * (1 + (x + size / 2) / size)
    rows = int(round(size / (1.5 * h))) + 1
    grid = np.array([(cx, -size / 2 + j * size / (rows - 1)) for cx in columns for j in range(rows)])
    local = np.interp(grid[:, 0], [-size / 2, size / 2], [h, 2 * h])
    grid = grid + rng.uniform(-0.1, 0.1, grid.shape) * local[:, None]
    return np.column_stack([grid, np.zeros(len(grid))])


def random_plane(size: float, rng: np.random.Generator) -> Array:
    """A square patch of z = 0 centred at the origin with one point per unit area, placed
    uniformly at random (white noise, as a random subsample of a scan is: d about 0.5)."""
    count = int(round(size * size))
    return np.column_stack([rng.uniform(-size / 2, size / 2, (count, 2)), np.zeros(count)])


def random_sphere(radius: float, rng: np.random.Generator) -> Array:
    """A sphere centred at the origin with one point per unit area, placed uniformly at random."""
    directions = rng.normal(size=(int(round(4 * np.pi * radius**2)), 3))
    return radius * directions / np.linalg.norm(directions, axis=1, keepdims=True)


def merged_grids(size: float, angle_deg: float, shift: tuple[float, float]) -> Array:
    """Two unit grids over a square patch of z = 0, the second turned by `angle_deg` and moved by
    `shift`: one surface scanned from two stations and merged."""
    ticks = np.arange(-size, size + 1.0)
    grid = np.stack(np.meshgrid(ticks, ticks), -1).reshape(-1, 2)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    turned = grid @ np.array([[c, -s], [s, c]]).T + shift
    both = np.vstack([grid, turned])
    both = both[np.all(np.abs(both) <= size / 2, axis=1)]
    return np.column_stack([both, np.zeros(len(both))])


def random_cube_surface(size: float, rng: np.random.Generator) -> Array:
    """The surface of the cube [0, size]^3 with one point per unit area, placed uniformly at
    random (none on its edges)."""
    count = int(round(6 * size * size))
    face, uv = rng.integers(0, 6, count), rng.uniform(0, size, (count, 2))
    points = np.empty((count, 3))
    for axis in range(3):
        on = face // 2 == axis
        others = [a for a in range(3) if a != axis]
        points[on, axis] = (face[on] % 2) * size
        points[np.ix_(on, others)] = uv[on]
    return points


def height_field_scan(points: int, seed: int) -> Array:
    """A height field z = f(x, y) of flat stretches and bumps (radius 20-60 d, up to 15 d
    high), sampled on a jittered grid of spacing 1, with one hole (radius 3-10) per 8,000
    points, at a georeferenced offset."""
    rng = np.random.default_rng(seed)
    side = int(np.sqrt(points))
    grid = jittered_grid(side, side, 1.0, rng)
    z = np.zeros(len(grid))
    for _ in range(max(1, points // 40_000)):
        centre, radius = rng.uniform(0, side, 2), rng.uniform(20, 60)
        z += rng.uniform(-15, 15) * np.exp(-np.sum((grid - centre) ** 2, axis=1) / radius**2)
    cloud = np.column_stack([grid, z])
    keep = np.ones(len(cloud), dtype=bool)
    for _ in range(max(1, points // 8_000)):
        centre, radius = rng.integers(len(cloud)), rng.uniform(3, 10)
        # The grid's points within the radius in x and y (point i * side + j at about (i, j)).
        row, column = divmod(int(centre), side)
        reach = int(radius) + 2
        rows = np.arange(max(0, row - reach), min(side, row + reach + 1))
        columns = np.arange(max(0, column - reach), min(side, column + reach + 1))
        near = (rows[:, None] * side + columns[None, :]).ravel()
        keep[near[np.sum((cloud[near] - cloud[centre]) ** 2, axis=1) <= radius**2]] = False
    return cloud[keep] + np.array([500_000.0, 4_000_000.0, 100.0])
