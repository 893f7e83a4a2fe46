"""The paper's Table 3 on Fandisk: errors of the new points in holes I–V, ours beside Open3D's
screened Poisson reconstruction, then the σ sweep of the paper's Fig. 16 and the timings.

    pip install ".[bench]" && python -m benchmarks.table3
    python -m benchmarks.table3 --time-only [--repeat 5]   # only the 100k timings, side by side
    python -m benchmarks.table3 --rotations 8              # only ours, each cloud turned 8 ways

Data: ../shared/data/models/common-3d-test-models/fandisk.obj (docs/method.md §9). The cloud is the
mesh's vertex set (no normals given to us); the holes remove every vertex within 0.35 of the
five centres of docs/method.md §9. Error of a new point: its distance to the original, uncut mesh.
Poisson (depth 9, normals estimated and oriented by Open3D) is measured on its mesh vertices
inside each hole (within 0.35 of the centre) — the stand-in for the paper's baselines.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tvfill_rs as tv
from tests.support import shapes
from tests.support.meshes import FANDISK, FANDISK_HOLES, read_mesh, sample_evenly
from tvfill_rs.evaluate import distance_to_mesh

RADIUS = 0.35


def cut_holes(points):
    keep = np.ones(len(points), bool)
    for centre, _ in FANDISK_HOLES.values():
        keep &= np.linalg.norm(points - centre, axis=1) > RADIUS
    return points[keep]


def ours(points, vertices, faces, sigma=None, turn=None):
    """Our max error, mean error and new points per hole, the result, and its points. With
    `turn` (a rotation matrix), the cloud is filled turned by it about its centre, and its
    points (returned) turned back to be measured."""
    if turn is None:
        result = tv.fill_holes(points, sigma=sigma)
        output, hole_centres = result.points, {name: c for name, (c, _) in FANDISK_HOLES.items()}
    else:
        centre = points.mean(axis=0)
        result = tv.fill_holes((points - centre) @ turn.T + centre, sigma=sigma)
        output = (result.points - centre) @ turn + centre
        hole_centres = {name: (c - centre) @ turn.T + centre for name, (c, _) in FANDISK_HOLES.items()}
    rows = {}
    for name, centre_of_hole in hole_centres.items():
        hole = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - centre_of_hole))
        new = output[hole.new_points]
        error = distance_to_mesh(new, vertices, faces) if len(new) else np.array([np.nan])
        rows[name] = (error.max(), error.mean(), len(new))
    return rows, result, output


def worst_coverage(output, d, vertices, faces):
    """The least share, over the five holes, of the removed surface (an even sample of the mesh
    with 20 points per d², inside the cut) that lies within 1 d of a point of `output`."""
    truth = sample_evenly(
        vertices, faces, int(20 * _mesh_area(vertices, faces) / d**2), np.random.default_rng(3)
    )
    shares = []
    for centre, _ in FANDISK_HOLES.values():
        removed = truth[np.linalg.norm(truth - centre, axis=1) <= RADIUS]
        shares.append(np.mean(tv.knn(output, 1, removed)[1][:, 0] <= d))
    return min(shares)


def _mesh_area(vertices, faces):
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()


def poisson(points, vertices, faces, depth=9):
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
    cloud.orient_normals_consistent_tangent_plane(16)
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth)
    made = np.asarray(mesh.vertices)
    rows = {}
    for name, (centre, _) in FANDISK_HOLES.items():
        inside = made[np.linalg.norm(made - centre, axis=1) <= RADIUS]
        error = distance_to_mesh(inside, vertices, faces) if len(inside) else np.array([np.nan])
        rows[name] = (error.max(), error.mean(), len(inside))
    return rows


def table(label, points, vertices, faces):
    """Prints ours beside Poisson on the five holes; returns d."""
    d = tv.spacing(points)
    print(f"{label}: {len(points)} points after cutting holes I-V (radius {RADIUS}); spacing d = {d:.4f}\n")
    mine, result, _ = ours(points, vertices, faces)
    theirs = poisson(points, vertices, faces)
    print(
        "| hole | found | ours max | ours mean | ours max (d) | "
        "Poisson max | Poisson mean | Poisson max (d) | max ratio |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (centre, _) in FANDISK_HOLES.items():
        hole = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - centre)).hole
        (m1, a1, _), (m2, a2, _) = mine[name], theirs[name]
        kind = ("featured" if hole.featured else "plain") + f", {len(hole.feature_ends)} ends"
        ratio = f"{m2 / m1:.1f}x" if m1 > 1e-3 * m2 else "> 1000x"
        print(
            f"| {name} | {kind} | {m1:.4f} | {a1:.4f} | {m1 / d:.3f} "
            f"| {m2:.4f} | {a2:.4f} | {m2 / d:.3f} | {ratio} |"
        )
    print()
    return d


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--time-only", action="store_true", help="only the timings on the 100k sample")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of each (best kept)")
    parser.add_argument(
        "--rotations",
        type=int,
        default=0,
        help="only ours, each cloud turned this many ways (the first: as in the file)",
    )
    args = parser.parse_args()
    vertices, faces = read_mesh(FANDISK)
    if args.time_only:
        time_only(cut_holes(sample_evenly(vertices, faces, 100_000, np.random.default_rng(0))), args.repeat)
        return
    if args.rotations:
        for label, count in (("vertex cloud", None), ("20k sample", 20000), ("100k sample", 100_000)):
            cloud = (
                vertices if count is None else sample_evenly(vertices, faces, count, np.random.default_rng(0))
            )
            turned(label, cut_holes(cloud), vertices, faces, args.rotations)
        return
    points = cut_holes(vertices)
    d = table("Fandisk vertex cloud (6475 mesh vertices, uneven)", points, vertices, faces)
    even = cut_holes(sample_evenly(vertices, faces, 20000, np.random.default_rng(0)))
    table("Fandisk sampled evenly (about 20k points)", even, vertices, faces)
    # The same holes are 2.2x larger in units of d here (18 d in radius).
    dense = cut_holes(sample_evenly(vertices, faces, 100_000, np.random.default_rng(0)))
    table("Fandisk sampled evenly (about 100k points)", dense, vertices, faces)
    print(
        "σ sweep on the vertex cloud (paper Fig. 16): max "
        "and mean error over the new points of the five holes"
    )
    print("| σ | σ/d | max | mean | max (d) | holes with new points | worst coverage |")
    print("|---|---|---|---|---|---|---|")
    for sigma in (0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.7, 0.9):
        rows, result, output = ours(points, vertices, faces, sigma=sigma)
        filled = [r for r in rows.values() if r[2] > 0]  # a hole left unfilled has no error
        worst = max(r[0] for r in filled)
        mean = np.mean([r[1] for r in filled])
        covered = worst_coverage(output, result.field.spacing, vertices, faces)
        print(
            f"| {sigma:.2f} | {sigma / d:.1f} | {worst:.4f} | "
            f"{mean:.4f} | {worst / d:.3f} | {len(filled)} of 5 "
            f"| {100 * covered:.0f} % |"
        )

    print()
    time_only(dense, args.repeat)


def turned(label, points, vertices, faces, rotations) -> None:
    """Ours on `points` turned by random rotations (the first: none): the max error (d) of
    each hole, its median and worst over the rotations, and the least coverage."""
    errors = {name: [] for name in FANDISK_HOLES}
    covered = []
    print(f"{label}: max error (d) per hole, the cloud turned {rotations} ways")
    for seed in range(rotations):
        turn = shapes.random_rotation(np.random.default_rng(seed)) if seed else None
        rows, result, output = ours(points, vertices, faces, turn=turn)
        d = result.field.spacing
        for name in FANDISK_HOLES:
            errors[name].append(rows[name][0] / d)
        covered.append(worst_coverage(output, d, vertices, faces))
        print(
            f"  rotation {seed}: "
            + "  ".join(f"{name} {errors[name][-1]:.3f}" for name in FANDISK_HOLES)
            + f"   worst coverage {100 * covered[-1]:.0f} %"
        )
    print("  median:     " + "  ".join(f"{name} {np.median(e):.3f}" for name, e in errors.items()))
    print(
        "  worst:      "
        + "  ".join(f"{name} {np.max(e):.3f}" for name, e in errors.items())
        + f"   worst coverage {100 * min(covered):.0f} %\n"
    )


def time_only(dense, repeat) -> None:
    """Ours and Poisson's reconstruction on the 100k sample, alternating, best of `repeat`; the
    normals Poisson needs are estimated and oriented once (timed once)."""
    import open3d as o3d

    tv.fill_holes(dense)  # warm up: imports, thread pools
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(dense))
    orient = _timed(
        lambda: (
            cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16)),
            cloud.orient_normals_consistent_tangent_plane(16),
        )
    )
    ours, alone = [], []
    for _ in range(repeat):
        ours.append(_timed(lambda: tv.fill_holes(dense)))
        alone.append(
            _timed(lambda: o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=9))
        )
    print(
        f"{len(dense)} points, best of {repeat}: ours {min(ours):.2f} s (everything from raw points; runs "
        f"{', '.join(f'{t:.2f}' for t in ours)}); Open3D Poisson depth 9: {min(alone):.2f} s for the "
        f"reconstruction alone (runs {', '.join(f'{t:.2f}' for t in alone)}; "
        f"ratio {min(alone) / min(ours):.1f}x), "
        f"{orient:.1f} s more for the normals and their orientation"
    )


def _timed(work) -> float:
    start = time.perf_counter()
    work()
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
