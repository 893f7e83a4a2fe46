"""Holes in what scanners produce, ours beside screened Poisson (Open3D's and MeshLab's, depth
9), per hole, and summed up by scene, noise and hole radius.

    pip install ".[bench]" && python -m benchmarks.realscans [--part organic|scans] [--rounds N]
        [--scene NAME]...

* ``organic``: holes of radius 8, 14 and 25 d cut at random into even 30k-point samples of the
  bunny (gpytoolbox) and the armadillo (libigl), where what the ball removes is one sheet (its
  points one piece at 2 d, their normals within 75° of their mean: not through an ear or a limb).
* ``cad``: Fandisk, block and the joint (even 30k-point samples): holes of 12 d centred on a
  sharp edge or a corner (where three sharp edges meet), and holes of 6 d on flat and curved
  faces, edges and corners under noise of 0.1 and 0.3 d rms (Gaussian, on each axis).
  "Right": coverage at least 95 % and max error at most 0.5 d (1 d under 0.3 d of noise).
* ``scans``: simulated range scans (`tests/support/scanner.py`) of a sphere on a floor and of
  Fandisk, block and the bunny: one or two views, scan lines 1 or 2 columns apart, depth noise
  0, 0.1 or 0.3 d; holes of 4-14 d cut where the scan is whole around them (their rims at least
  4 d from the scan's own borders).

Poisson: each library estimates and orients the normals itself (16 neighbours), then
reconstructs at depth 9 (MeshLab through `pymeshlab`; skipped if it is not installed). Error:
distance to the reference surface (the mesh or the analytic shape) in d, the cloud's mean
nearest-neighbour distance; ours over the hole's new points, Poisson over its mesh sampled 4
points per d² inside the cut ball. Covered: the share of the reference surface inside the cut
(sampled as finely) within 1 d (scans: within the scan's own 99 % coverage radius) of the
output. "No worse": our max error at most the better Poisson's (the one with the smaller max
error on that hole) and our coverage at most 2 points below its; "within 0.25 d": at most
0.25 d and 2 points worse. A hole not found counts as neither.
"""

from __future__ import annotations

import argparse

import numpy as np

import tvfill_rs as tv
from tests.support import meshes, scanner
from tvfill_rs import _graph, evaluate

ORGANIC = {"bunny": meshes.BUNNY, "armadillo": meshes.MODELS / "libigl-tutorial-data" / "armadillo.obj"}
CAD = {"fandisk": meshes.FANDISK, "block": meshes.BLOCK, "joint": meshes.JOINT}

#: The cad part's holes: (noise in d, radius in d, the places they are centred on).
CAD_HOLES = [
    (0.0, 12.0, ("edge", "corner")),
    (0.1, 6.0, ("flat", "curved", "edge", "corner")),
    (0.3, 6.0, ("flat", "curved", "edge", "corner")),
]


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
    return Reference(mesh_distance(vertices, faces), _sampled(vertices, faces, d, 20.0, seed=3))


def poisson_surfaces(points, d, density=4.0):
    """Screened Poisson surfaces of `points` (depth 9, each library's own normals, oriented
    by it), sampled `density` points per d², by library."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
    cloud.orient_normals_consistent_tangent_plane(16)
    mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=9)
    surfaces = {"Open3D": _sampled(np.asarray(mesh.vertices), np.asarray(mesh.triangles), d, density)}
    try:
        import pymeshlab
    except ImportError:
        return surfaces
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=points))
    meshes.compute_normal_for_point_clouds(k=16)
    meshes.generate_surface_reconstruction_screened_poisson(depth=9, preclean=True)
    mesh = meshes.current_mesh()
    surfaces["MeshLab"] = _sampled(mesh.vertex_matrix(), mesh.face_matrix(), d, density)
    return surfaces


def _sampled(vertices, faces, d, density, seed=4):
    """`density` points per d² of the mesh, at random."""
    corners = vertices[faces]
    area = (
        0.5
        * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
    )
    return evaluate.sample_mesh(vertices, faces, int(density * area / d**2), np.random.default_rng(seed))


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


def measure(label, groups, cut, holes, reference, d, coverage_radius, rows, places=None):
    """Fill `cut` ours and Poisson's ways; a printed row per (centre, radius) hole, and a
    record of it in `rows` with the `groups` it is summed up in (and its place, if `places`
    names one for each hole)."""
    result = tv.fill_holes(cut)
    theirs = poisson_surfaces(cut, d)
    for number, (centre, radius) in enumerate(holes):
        place = {} if places is None else {"place": places[number]}
        truth = reference.within(centre, radius)

        def scored(new):
            error = reference.distance(new).max() / d if len(new) else np.nan
            covered = np.mean(tv.knn(np.vstack([cut, new]), 1, truth)[1][:, 0] <= coverage_radius)
            return float(error), float(covered)

        found = [h for h in result.holes if np.linalg.norm(h.hole.centroid - centre) <= radius]
        new = result.points[np.concatenate([h.new_points for h in found])] if found else np.empty((0, 3))
        ours = scored(new)
        poisson = {
            name: scored(s[np.linalg.norm(s - centre, axis=1) <= radius]) for name, s in theirs.items()
        }
        best = min(poisson.values(), key=lambda score: np.inf if np.isnan(score[0]) else score[0])
        filled = len(new) > 0
        record = dict(groups, **place, radius=f"{radius / d:.0f}", ours=ours, poisson=best, filled=filled)
        record["no_worse"] = filled and ours[0] <= best[0] and ours[1] >= best[1] - 0.02
        record["near"] = filled and ours[0] <= best[0] + 0.25 and ours[1] >= best[1] - 0.02
        rows.append(record)
        method = "+".join(sorted({h.method for h in found})) or "not found"
        featured = any(h.hole.featured for h in found)
        name = " ".join([label, *place.values()])
        cells = [name, record["radius"], method + (" (featured)" if featured else ""), str(len(new))]
        for error, covered in (ours, *poisson.values()):
            cells += [f"{error:.2f}", f"{100 * covered:.0f} %"]
        cells.append("yes" if record["no_worse"] else "within 0.25 d" if record["near"] else "no")
        print("| " + " | ".join(cells) + " |", flush=True)
        for h in found:
            if h.reason:
                print(f"|  | | {h.reason} |" + " |" * (len(cells) - 3))


def sampled_models(models):
    """(name, vertices, faces, an even 30k-point sample, its d, the mesh as reference) of each
    model found (`models`: name → path)."""
    for name, path in models.items():
        if not path.exists():
            print(f"{name}: {path} not found, skipped")
            continue
        vertices, faces = evaluate.read_mesh(path)
        points = meshes.sample_evenly(vertices, faces, 30_000, np.random.default_rng(1))
        d = tv.spacing(points)
        yield name, vertices, faces, points, d, mesh_reference(vertices, faces, d)


def organic(rounds, rows):
    for name, _, _, points, d, reference in sampled_models(ORGANIC):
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
                groups = dict(scene=name)
                measure(f"{name} {round_}", groups, cut, [(centre, radius * d)], reference, d, d, rows)


def cad(rounds, rows):
    for name, vertices, faces, clean, d, reference in sampled_models(CAD):
        places = hole_places(vertices, faces, clean, d)
        for noise, radius, kinds in CAD_HOLES:
            for round_ in range(rounds):
                rng = np.random.default_rng(round_)
                points = clean + rng.normal(0.0, noise * d, clean.shape)
                holes, named = [], []
                for kind in kinds:
                    pool = places[kind](radius)
                    for _ in range(200 if len(pool) else 0):
                        centre = clean[rng.choice(pool)]
                        if all(np.linalg.norm(centre - c) > radius * d + r + 6 * d for c, r in holes):
                            holes.append((centre, radius * d))
                            named.append(kind)
                            break
                cut = points
                for centre, r in holes:
                    cut = cut[np.linalg.norm(cut - centre, axis=1) > r]
                groups = dict(scene=name, noise=f"{noise}")
                first = len(rows)
                measure(f"{name} n{noise} {round_}", groups, cut, holes, reference, d, d, rows, named)
                limit = 1.0 if noise >= 0.3 else 0.5
                for record in rows[first:]:
                    error, covered = record["ours"]
                    record["right"] = bool(record["filled"] and error <= limit and covered >= 0.95)


def hole_places(vertices, faces, points, d):
    """For each place a hole can be centred on, the indices of the `points` there, by hole
    radius (in d): on a sharp edge (within 1 d of it, its rim clear of corners), at a corner
    (within 1 d of a mesh vertex where three sharp edges meet), on a face (the ball clear of
    sharp edges by 2 d), flat (the mesh's normals in it within 3° of the first's) or curved."""
    segments = meshes.sharp_edges(vertices, faces)
    ends, counts = np.unique(np.round(segments.reshape(-1, 3), 9), axis=0, return_counts=True)
    corners = ends[counts >= 3]
    to_edge = meshes.distance_to_segments(points, segments) / d
    to_corner = tv.knn(corners, 1, points)[1][:, 0] / d if len(corners) else np.full(len(points), np.inf)
    centroids = vertices[faces].mean(axis=1)
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)

    def flat(index, radius):
        inside = normals[np.linalg.norm(centroids - points[index], axis=1) <= radius * d]
        return bool(np.all(inside @ inside[0] >= np.cos(np.radians(3.0))))

    def faces_of(radius, want_flat):
        clear = np.flatnonzero(to_edge > radius + 2)
        return np.array([i for i in clear[:: max(1, len(clear) // 2000)] if flat(i, radius) == want_flat])

    return {
        "edge": lambda radius: np.flatnonzero((to_edge <= 1) & (to_corner > radius + 2)),
        "corner": lambda radius: np.flatnonzero(to_corner <= 1),
        "flat": lambda radius: faces_of(radius, True),
        "curved": lambda radius: faces_of(radius, False),
    }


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
                        groups = dict(scene=name, ratio=f"{row_ratio:.0f}", noise=f"{noise}")
                        reference = Reference(distance, fine)
                        measure(label, groups, cut, holes, reference, d, coverage_radius, rows)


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
    parser.add_argument("--part", choices=["organic", "cad", "scans", "all"], default="all")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--scene", action="append", help="only these scenes of the scans part (repeatable)")
    args = parser.parse_args()
    rows: list[dict] = []
    heads = ["cloud", "radius (d)", "ours", "new points", "ours max (d)", "ours covered"]
    for library in ("Open3D", "MeshLab") if _has_pymeshlab() else ("Open3D",):
        heads += [f"{library} max (d)", f"{library} covered"]
    heads.append("ours no worse")
    print("| " + " | ".join(heads) + " |")
    print("|" + "---|" * len(heads))
    if args.part in ("organic", "all"):
        organic(args.rounds, rows)
    if args.part in ("cad", "all"):
        cad(args.rounds, rows)
    if args.part in ("scans", "all"):
        scans(args.rounds, rows, args.scene)
    # Each part's rows, and the keys they are summed up by (then all together).
    parts = {
        "organic": (lambda r: "noise" not in r, [["scene", "radius"]]),
        "cad": (lambda r: "place" in r, [["scene", "noise"], ["noise", "radius", "place"]]),
        "scans": (lambda r: "ratio" in r, [["scene", "ratio"], ["noise"], ["radius"]]),
    }
    for part, (keep, groupings) in parts.items():
        chosen = [r for r in rows if keep(r)]
        if chosen:
            print(f"\n{part}: ours beside the better Poisson on each hole")
            for keys in [*groupings, []]:
                summary(chosen, keys)


def _has_pymeshlab() -> bool:
    try:
        import pymeshlab  # noqa: F401
    except ImportError:
        return False
    return True


def summary(rows: list[dict], keys: list[str]) -> None:
    """A table of `rows` summed up by the values of `keys` (all in one row if none)."""
    flags = ["filled", "no_worse", "near"] + (["right"] if all("right" in r for r in rows) else [])
    heads = ["holes", "filled", "ours no worse", "within 0.25 d"] + (["right"] if "right" in flags else [])
    heads += ["ours median max", "Poisson median max"]
    heads += ["ours worst", "Poisson worst", "ours least coverage", "Poisson least coverage"]
    print("\n| " + " | ".join(keys + heads) + " |")
    print("|" + "---|" * (len(keys) + len(heads)))
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault(tuple(row[key] for key in keys), []).append(row)
    for values, members in groups.items():
        ours = np.array([r["ours"] for r in members])
        theirs = np.array([r["poisson"] for r in members])
        cells = list(values) + [str(len(members))]
        cells += [str(sum(r[flag] for r in members)) for flag in flags]
        cells += [_d(np.nanmedian(ours[:, 0])), _d(np.nanmedian(theirs[:, 0]))]
        cells += [_d(np.nanmax(ours[:, 0])), _d(np.nanmax(theirs[:, 0]))]
        cells += [f"{100 * ours[:, 1].min():.0f} %", f"{100 * theirs[:, 1].min():.0f} %"]
        print("| " + " | ".join(cells) + " |")


def _d(value: float) -> str:
    return "-" if np.isnan(value) else f"{value:.2f} d"


if __name__ == "__main__":
    main()
