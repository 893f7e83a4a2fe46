"""The paper's Table 3 on Fandisk: errors of the new points in holes I–V, ours beside Open3D's
screened Poisson reconstruction, then the σ sweep of the paper's Fig. 16 and the timings.

    pip install ".[bench]" && python benchmarks/table3.py

Data: ../shared/data/models/common-3d-test-models/fandisk.obj (SPEC §10). The cloud is the
mesh's vertex set (no normals given to us); the holes remove every vertex within 0.35 of the
five centres of SPEC §10.2. Error of a new point: its distance to the original, uncut mesh.
Poisson (depth 9, normals estimated and oriented by Open3D) is measured on its mesh vertices
inside each hole (within 0.35 of the centre) — the stand-in for the paper's baselines.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from meshes import FANDISK, FANDISK_HOLES, read_mesh, sample_evenly  # noqa: E402

import tvfill_rs as tv  # noqa: E402
from tvfill_rs.evaluate import distance_to_mesh  # noqa: E402

RADIUS = 0.35


def cut_holes(points):
    keep = np.ones(len(points), bool)
    for centre, _ in FANDISK_HOLES.values():
        keep &= np.linalg.norm(points - centre, axis=1) > RADIUS
    return points[keep]


def ours(points, vertices, faces, sigma=None):
    start = time.perf_counter()
    result = tv.fill_holes(points, sigma=sigma)
    elapsed = time.perf_counter() - start
    rows = {}
    for name, (centre, _) in FANDISK_HOLES.items():
        hole = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - centre))
        new = result.points[hole.new_points]
        error = distance_to_mesh(new, vertices, faces) if len(new) else np.array([np.nan])
        rows[name] = (error.max(), error.mean(), len(new))
    return rows, result, elapsed


def poisson(points, vertices, faces, depth=9):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    start = time.perf_counter()
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
    cloud.orient_normals_consistent_tangent_plane(16)
    reconstruct = time.perf_counter()
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth)
    end = time.perf_counter()
    elapsed = (end - start, end - reconstruct)
    made = np.asarray(mesh.vertices)
    rows = {}
    for name, (centre, _) in FANDISK_HOLES.items():
        inside = made[np.linalg.norm(made - centre, axis=1) <= RADIUS]
        error = distance_to_mesh(inside, vertices, faces) if len(inside) else np.array([np.nan])
        rows[name] = (error.max(), error.mean(), len(inside))
    return rows, elapsed


def table(label, points, vertices, faces):
    """Prints ours beside Poisson on the five holes; returns d and our and Poisson's times."""
    d = tv.spacing(points)
    print(f"{label}: {len(points)} points after cutting holes I-V (radius {RADIUS}); spacing d = {d:.4f}\n")
    mine, result, mine_time = ours(points, vertices, faces)
    theirs, their_time = poisson(points, vertices, faces)
    print("| hole | found | ours max | ours mean | ours max (d) | Poisson max | Poisson mean | Poisson max (d) | max ratio |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (centre, _) in FANDISK_HOLES.items():
        hole = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - centre)).hole
        (m1, a1, _), (m2, a2, _) = mine[name], theirs[name]
        kind = ("featured" if hole.featured else "plain") + f", {len(hole.feature_ends)} ends"
        ratio = f"{m2 / m1:.1f}x" if m1 > 1e-3 * m2 else "> 1000x"
        print(f"| {name} | {kind} | {m1:.4f} | {a1:.4f} | {m1 / d:.3f} | {m2:.4f} | {a2:.4f} | {m2 / d:.3f} | {ratio} |")
    print()
    return d, mine_time, their_time


def main() -> None:
    vertices, faces = read_mesh(FANDISK)
    points = cut_holes(vertices)
    d = table("Fandisk vertex cloud (6475 mesh vertices, uneven)", points, vertices, faces)[0]
    even = cut_holes(sample_evenly(vertices, faces, 20000, np.random.default_rng(0)))
    table("Fandisk sampled evenly (about 20k points)", even, vertices, faces)
    # The same holes are 2.2x larger in units of d here (18 d in radius).
    dense = cut_holes(sample_evenly(vertices, faces, 100_000, np.random.default_rng(0)))
    _, first_ours, first_poisson = table("Fandisk sampled evenly (about 100k points)", dense, vertices, faces)
    print("σ sweep on the vertex cloud (paper Fig. 16): max and mean error over the new points of the five holes")
    print("| σ | σ/d | max | mean | max (d) | holes with new points |")
    print("|---|---|---|---|---|---|")
    for sigma in (0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 0.9):
        rows, _, _ = ours(points, vertices, faces, sigma=sigma)
        filled = [r for r in rows.values() if r[2] > 0]  # a hole left unfilled has no error
        worst = max(r[0] for r in filled)
        mean = np.mean([r[1] for r in filled])
        print(f"| {sigma:.2f} | {sigma / d:.1f} | {worst:.4f} | {mean:.4f} | {worst / d:.3f} | {len(filled)} of 5 |")

    print("\nTime on the 100k-point sample (best of 3, the run above included):")
    ours_time = min([first_ours] + [_timed(lambda: tv.fill_holes(dense)) for _ in range(2)])
    total, alone = (min(t) for t in zip(first_poisson, *(poisson(dense, vertices, faces)[1] for _ in range(2))))
    print(f"  {len(dense)} points: ours {ours_time:.2f} s (everything from raw points); Open3D Poisson "
          f"depth 9: {alone:.2f} s for the reconstruction alone (ratio {alone / ours_time:.1f}x), "
          f"{total:.2f} s with the normal estimation and orientation it needs (ratio {total / ours_time:.1f}x)")


def _timed(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
