"""Holes in what scanners produce, ours beside Open3D's screened Poisson (depth 9), per hole.

    pip install ".[bench]" && python -m benchmarks.realscans [--part organic|scans] [--rounds N]
        [--scene NAME]...

* ``organic``: holes of radius 8, 14 and 25 d cut at random into even 30k-point samples of the
  bunny (gpytoolbox) and the armadillo (libigl), where what the ball removes is one sheet (its
  points one piece at 2 d, their normals within 75° of their mean: not through an ear or a limb).
* ``scans``: simulated range scans (`tests/support/scanner.py`) of a sphere on a floor and of
  Fandisk, block and the bunny: one or two views, scan lines 1 or 2 columns apart, depth noise
  0, 0.1 or 0.3 d; holes of 4-14 d cut where the scan is whole around them (their rims at least
  4 d from the scan's own borders).

Error: distance to the reference surface (the mesh or the analytic shape) in d, the cloud's mean
nearest-neighbour distance; ours over the hole's new points, Poisson over its mesh sampled 4
points per d² inside the cut ball. Covered: the share of the reference surface inside the cut
(sampled as finely) within 1 d (scans: within the scan's own 99 % coverage radius) of the output.
Each row says which is better on max error; the summary counts holes where ours is no worse.
"""

from __future__ import annotations

import argparse

import numpy as np

import tvfill_rs as tv
from tests.support import meshes, scanner
from tvfill_rs import _graph, evaluate

ORGANIC = {"bunny": meshes.BUNNY, "armadillo": meshes.MODELS / "libigl-tutorial-data" / "armadillo.obj"}


class Reference:
    """The true surface: distances to it, and a fine sample of it near a point."""

    def __init__(self, distance, fine):
        self.distance, self.fine = distance, fine

    def within(self, centre, radius):
        return self.fine[np.linalg.norm(self.fine - centre, axis=1) <= radius]


def mesh_distance(vertices, faces):
    """Distance to a mesh by Open3D's ray-casting scene (float32 about the mesh's centre: error
    about 1e-7 of its size, far below d)."""
    import open3d as o3d

    origin = vertices.mean(axis=0)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor((vertices - origin).astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32))
    )

    def distance(points):
        query = o3d.core.Tensor((points - origin).astype(np.float32))
        return scene.compute_distance(query).numpy().astype(np.float64)

    return distance


def mesh_reference(vertices, faces, d):
    """The mesh as reference: its distance and a sample of 20 points per d²."""
    area = (
        0.5
        * np.linalg.norm(
            np.cross(
                vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
            ),
            axis=1,
        ).sum()
    )
    fine = evaluate.sample_mesh(vertices, faces, int(20 * area / d**2), np.random.default_rng(3))
    return Reference(mesh_distance(vertices, faces), fine)


def poisson_surface(points, d, density=4.0):
    """Open3D's screened Poisson surface (depth 9, normals estimated and oriented by Open3D),
    sampled `density` points per d²."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
    cloud.orient_normals_consistent_tangent_plane(16)
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=9)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    area = mesh.get_surface_area()
    return evaluate.sample_mesh(vertices, faces, int(density * area / d**2), np.random.default_rng(4))


def one_sheet(points, d):
    """Whether `points` (what a ball removes) are one piece of surface seen from one side."""
    if len(points) < 8:
        return False
    pairs = _graph.near_pairs(points, np.arange(len(points)), 2 * d, k=9)
    if len(np.unique(_graph.components(len(points), *pairs))) > 1:
        return False
    normals = tv.vote(points).normals
    mean = np.linalg.svd(points - points.mean(axis=0))[2][2]
    return bool(np.all(np.abs(normals @ mean) >= np.cos(np.radians(75))))


def measure(label, cut, holes, reference, d, coverage_radius, rows):
    """Fill `cut` ours and Poisson's way; a row per (centre, radius) hole."""
    result = tv.fill_holes(cut)
    theirs = poisson_surface(cut, d)
    for centre, radius in holes:
        truth = reference.within(centre, radius)
        found = [h for h in result.holes if np.linalg.norm(h.hole.centroid - centre) <= radius]
        new = result.points[np.concatenate([h.new_points for h in found])] if found else np.empty((0, 3))
        method = "+".join(sorted({h.method for h in found})) or "not found"
        ours_error = reference.distance(new).max() / d if len(new) else np.nan
        ours_covered = np.mean(tv.knn(np.vstack([cut, new]), 1, truth)[1][:, 0] <= coverage_radius)
        patch = theirs[np.linalg.norm(theirs - centre, axis=1) <= radius]
        their_error = reference.distance(patch).max() / d if len(patch) else np.nan
        their_covered = np.mean(tv.knn(np.vstack([cut, patch]), 1, truth)[1][:, 0] <= coverage_radius)
        no_worse = len(new) > 0 and ours_error <= their_error and ours_covered >= their_covered - 0.02
        rows.append((ours_error, ours_covered, their_error, their_covered, no_worse))
        featured = any(h.hole.featured for h in found)
        cells = [label, f"{radius / d:.0f}", method + (" (featured)" if featured else ""), str(len(new))]
        cells += [f"{ours_error:.2f}", f"{100 * ours_covered:.0f} %", f"{their_error:.2f}"]
        cells += [f"{100 * their_covered:.0f} %", "yes" if no_worse else "no"]
        print("| " + " | ".join(cells) + " |", flush=True)
        for h in found:
            if h.reason:
                print(f"|  | | {h.reason} | | | | | | |")


def organic(rounds, rows):
    for name, path in ORGANIC.items():
        if not path.exists():
            print(f"{name}: {path} not found, skipped")
            continue
        vertices, faces = evaluate.read_mesh(path)
        points = meshes.sample_evenly(vertices, faces, 30_000, np.random.default_rng(1))
        d = tv.spacing(points)
        reference = mesh_reference(vertices, faces, d)
        rng = np.random.default_rng(0)
        for round_ in range(rounds):
            for radius in (8.0, 14.0, 25.0):
                for _ in range(1000):
                    centre = points[rng.integers(len(points))]
                    if one_sheet(points[np.linalg.norm(points - centre, axis=1) <= radius * d], d):
                        break
                else:
                    continue
                cut = points[np.linalg.norm(points - centre, axis=1) > radius * d]
                measure(f"{name} {round_}", cut, [(centre, radius * d)], reference, d, d, rows)


SPHERE = scanner.Sphere(np.array([0.0, 0.0, 0.0]), 20.0)
FLOOR = scanner.Plane(np.array([0.0, 0, -20.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), (45.0, 45.0))


def sphere_on_floor():
    scene = scanner.Union((SPHERE, FLOOR))

    def distance(p):
        return np.minimum(np.abs(np.linalg.norm(p, axis=1) - 20.0), np.abs(p[:, 2] + 20.0))

    target = np.array([0.0, 0.0, -8.0])
    views = [(np.array([0.0, -110.0, 60.0]), target), (np.array([90.0, 70.0, 60.0]), target)]
    return scene, distance, views, (100.0, 90.0), 1.0


def mesh_scene(path):
    vertices, faces = evaluate.read_mesh(path)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    extent = float(np.ptp(vertices, axis=0).max())
    views = [
        (centre + extent * np.array([0.3, -2.0, 1.0]), centre),
        (centre + extent * np.array([-1.8, 0.8, 0.9]), centre),
    ]
    return (
        scanner.Mesh(vertices, faces),
        mesh_distance(vertices, faces),
        views,
        (1.3 * extent, 1.3 * extent),
        extent / 250,
    )


def scans(rounds, rows, only=None):
    scenes = {"sphere on floor": sphere_on_floor}
    for name, path in (("fandisk", meshes.FANDISK), ("block", meshes.BLOCK), ("bunny", meshes.BUNNY)):
        if path.exists():
            scenes[name] = lambda path=path: mesh_scene(path)
    for name, make in scenes.items():
        if only and name not in only:
            continue
        surface, distance, views, size, spacing = make()
        for view_count in (1, 2):
            for row_ratio in (1.0, 2.0):
                for noise in (0.0, 0.1, 0.3):
                    for round_ in range(rounds):
                        options = dict(size=size, row_ratio=row_ratio)
                        clean = scanner.merged_scan(surface, views[:view_count], spacing, **options).points
                        d = tv.spacing(clean)  # noise and misregistration in units of the clean scan's d
                        rng = np.random.default_rng(round_)
                        scan = scanner.merged_scan(
                            surface,
                            views[:view_count],
                            spacing,
                            misregistration=0.2 * d,
                            noise=noise * d,
                            rng=rng,
                            **options,
                        )
                        points = scan.points
                        fine = scanner.merged_scan(surface, views[:view_count], spacing / 4, **options).points
                        coverage_radius = max(d, float(np.quantile(tv.knn(clean, 1, fine)[1][:, 0], 0.99)))
                        holes = _holes_away_from_borders(points, d, rng)
                        cut = points
                        for centre, radius in holes:
                            cut = cut[np.linalg.norm(cut - centre, axis=1) > radius]
                        label = f"{name} {view_count}v r{row_ratio:.0f} n{noise} {round_}"
                        measure(label, cut, holes, Reference(distance, fine), d, coverage_radius, rows)


def _holes_away_from_borders(points, d, rng, radii=(4.0, 8.0, 14.0)):
    """(centre, radius) for each radius, its rim 4 d from the scan's borders and 6 d from the
    other holes."""
    border = points[tv.detect_holes(points).boundary.mask]
    to_border = tv.knn(border, 1, points)[1][:, 0] if len(border) else np.full(len(points), np.inf)
    chosen: list[tuple[np.ndarray, float]] = []
    for radius in radii:
        pool = np.flatnonzero(to_border >= (radius + 4) * d)
        for _ in range(200):
            if len(pool) == 0:
                break
            centre = points[rng.choice(pool)]
            if all(np.linalg.norm(centre - c) > radius * d + r + 6 * d for c, r in chosen):
                chosen.append((centre, radius * d))
                break
    return chosen


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--part", choices=["organic", "scans", "all"], default="all")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--scene", action="append", help="only these scenes of the scans part (repeatable)")
    args = parser.parse_args()
    rows: list[tuple[float, float, float, float, bool]] = []
    print(
        "| cloud | radius (d) | ours | new points | ours max (d) | ours covered | Poisson max (d) | "
        "Poisson covered | ours no worse |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    if args.part in ("organic", "all"):
        organic(args.rounds, rows)
    if args.part in ("scans", "all"):
        scans(args.rounds, rows, args.scene)
    if rows:
        table = np.array([r[:4] for r in rows], dtype=float)
        no_worse = np.array([r[4] for r in rows])
        ours, theirs = table[:, :2], table[:, 2:]
        print(
            f"\n{len(rows)} holes: ours no worse than Poisson on {no_worse.sum()} "
            f"({100 * no_worse.mean():.0f} %)"
        )
        for name, (error, covered) in (("ours", ours.T), ("Poisson", theirs.T)):
            print(
                f"{name}: median max error {np.nanmedian(error):.2f} d, worst {np.nanmax(error):.2f} d, "
                f"median coverage {100 * np.median(covered):.0f} %, least {100 * np.min(covered):.0f} %"
            )


if __name__ == "__main__":
    main()
