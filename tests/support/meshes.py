"""The real models of ../shared/data/models: reading OBJ/OFF meshes and sampling them evenly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tvfill_rs import evaluate
from tvfill_rs._geometry import spaced_subset

MODELS = Path(__file__).resolve().parents[3] / "shared" / "data" / "models"
FANDISK = MODELS / "common-3d-test-models" / "fandisk.obj"
BLOCK = MODELS / "meshlab" / "block.off"
JOINT = MODELS / "cea-directional-fields-school" / "joint.off"
BUNNY = MODELS / "gpytoolbox" / "bunny.ply"  # a real scan: its mesh has five scanner holes

#: Hole centres on Fandisk (the paper's Table 3): plane, smooth curved, plane-plane edge, plane-curve edge,
#: corner; with whether a sharp edge runs through.
FANDISK_HOLES = {
    "I": ((2.3723, 14.7845, 0.0000), False),
    "II": ((1.1600, 14.1910, -1.1873), False),
    "III": ((1.3494, 15.2005, -2.6803), True),
    "IV": ((2.3460, 16.8179, 0.0000), True),
    "V": ((2.6989, 15.2005, -2.6803), True),
}


#: Table 3's holes remove every point within this distance of their centres.
FANDISK_HOLE_RADIUS = 0.35


def cut_fandisk_holes(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """`points` (of Fandisk) without those within FANDISK_HOLE_RADIUS of Table 3's hole centres."""
    keep = np.ones(len(points), bool)
    for centre, _ in FANDISK_HOLES.values():
        keep &= np.linalg.norm(points - np.asarray(centre), axis=1) > FANDISK_HOLE_RADIUS
    return points[keep]


def read_mesh(path: Path) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices (n, 3) and triangles (m, 3) of an OBJ or OFF file (polygons fanned)."""
    return evaluate.read_mesh(path)


def sample_evenly(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], count: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """About `count` points spread evenly over the surface: uniform samples thinned to a
    minimum distance (Poisson-disc elimination)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    samples = evaluate.sample_mesh(vertices, faces, 6 * count, rng)
    radius = 0.75 * np.sqrt(area / count)  # hexagonal packing at `count` points ≈ 0.93·sqrt(A/n)
    return samples[spaced_subset(samples, radius)]


def sharp_edges(vertices: NDArray[np.float64], faces: NDArray[np.int64], angle_deg: float = 45.0):
    """(m, 2, 3) segments of the mesh edges whose two faces' normals differ by more than `angle_deg`."""
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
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


def boundary_loops(faces: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """The vertices of each boundary loop of a mesh (edges used by one triangle, joined)."""
    edges = np.sort(np.vstack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    rim = unique[counts == 1]
    parent = np.arange(int(faces.max()) + 1)

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in rim:
        parent[root(a)] = root(b)
    roots = np.array([root(a) for a in rim[:, 0]])
    return [np.unique(rim[roots == r]) for r in np.unique(roots)]
