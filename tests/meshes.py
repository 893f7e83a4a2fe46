"""The real models of ../shared/data/models: reading OBJ/OFF meshes and sampling them evenly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

MODELS = Path(__file__).resolve().parents[2] / "shared" / "data" / "models"
FANDISK = MODELS / "common-3d-test-models" / "fandisk.obj"
BLOCK = MODELS / "meshlab" / "block.off"

#: Hole centres on Fandisk (SPEC §10.2): plane, smooth curved, plane-plane edge, plane-curve edge, corner.
FANDISK_HOLES = {
    "I": ((2.3723, 14.7845, 0.0000), False),
    "II": ((1.1600, 14.1910, -1.1873), False),
    "III": ((1.3494, 15.2005, -2.6803), True),
    "IV": ((2.3460, 16.8179, 0.0000), True),
    "V": ((2.6989, 15.2005, -2.6803), True),
}


def read_mesh(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (n, 3) and triangles (m, 3) of an OBJ or OFF file (polygons fanned)."""
    lines = path.read_text().splitlines()
    vertices, faces = [], []
    if path.suffix == ".off":
        rows = [line.split() for line in lines if line.strip() and not line.startswith("#")]
        start = 1 if rows[0][0].upper() == "OFF" else 0
        nv, nf = int(rows[start][0]), int(rows[start][1])
        vertices = [[float(x) for x in r[:3]] for r in rows[start + 1 : start + 1 + nv]]
        polygons = [[int(x) for x in r[1 : 1 + int(r[0])]] for r in rows[start + 1 + nv : start + 1 + nv + nf]]
    else:
        polygons = []
        for line in lines:
            parts = line.split()
            if parts and parts[0] == "v":
                vertices.append([float(x) for x in parts[1:4]])
            elif parts and parts[0] == "f":
                polygons.append([int(p.split("/")[0]) - 1 for p in parts[1:]])
    for poly in polygons:
        faces.extend([poly[0], poly[i], poly[i + 1]] for i in range(1, len(poly) - 1))
    return np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)


def sample_evenly(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], count: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """About `count` points spread evenly over the surface: uniform samples thinned to a
    minimum distance (Poisson-disc elimination on a hash grid)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    candidates = 6 * count
    chosen = rng.choice(len(faces), size=candidates, p=areas / areas.sum())
    u, v = rng.random(candidates), rng.random(candidates)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    samples = a[chosen] + u[:, None] * (b - a)[chosen] + v[:, None] * (c - a)[chosen]
    radius = 0.75 * np.sqrt(areas.sum() / count)  # hexagonal packing at `count` points ≈ 0.93·sqrt(A/n)
    cells: dict[tuple[int, int, int], list[int]] = {}
    kept: list[int] = []
    keys = np.floor(samples / radius).astype(np.int64)
    for i, key in enumerate(map(tuple, keys)):
        x, y, z = key
        close = False
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    for j in cells.get((x + dx, y + dy, z + dz), ()):
                        if np.sum((samples[i] - samples[j]) ** 2) < radius * radius:
                            close = True
                            break
                    if close:
                        break
                if close:
                    break
            if close:
                break
        if not close:
            cells.setdefault(key, []).append(i)
            kept.append(i)
    return samples[kept]


def sharp_edges(vertices: NDArray[np.float64], faces: NDArray[np.int64], angle_deg: float = 45.0):
    """(m, 2, 3) segments of the mesh edges whose two faces' normals differ by more than `angle_deg`."""
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    pair = np.flatnonzero(np.all(edges[1:] == edges[:-1], axis=1))
    cos = np.sum(normals[owner[pair]] * normals[owner[pair + 1]], axis=1)
    sharp = pair[cos < np.cos(np.radians(angle_deg))]
    return vertices[edges[sharp]]


def distance_to_segments(points: NDArray[np.float64], segments: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from every point to the nearest of the (m, 2, 3) segments."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    best = np.full(len(points), np.inf)
    for start in range(0, len(points), 512):
        p = points[start : start + 512, None, :]
        t = np.clip(np.sum((p - a) * ab, axis=2) / np.sum(ab * ab, axis=1), 0, 1)
        best[start : start + 512] = np.linalg.norm(p - (a + t[..., None] * ab), axis=2).min(axis=1)
    return best
