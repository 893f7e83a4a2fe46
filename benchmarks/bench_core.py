"""Side-by-side benchmark of the tensor-voting core against scipy, numpy and Open3D.

    pip install ".[bench]" && python -m benchmarks.bench_core            # 1M points, ~5 minutes
    python -m benchmarks.bench_core --n 200000 --skip-open3d             # quicker

Every timing is the best of --repeat runs, in one process, on the same data. Ratios are
"baseline time / our time" (above 1: we are faster). Nothing here is a test: it prints.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

import tvfill_rs as tv
from tests.support import shapes


def best_of(repeat: int, work):
    best, result = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = work()
        best = min(best, time.perf_counter() - start)
    return best, result


def fibonacci_sphere(n: int, rng: np.random.Generator, noise: float) -> tuple[np.ndarray, np.ndarray]:
    """n points on the unit sphere in random order, moved along the normal by up to noise*d."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z * z)
    normals = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])[rng.permutation(n)]
    d = np.sqrt(4 * np.pi / n * 2 / np.sqrt(3))  # spacing of a hexagonal packing
    points = normals * (1 + rng.uniform(-noise * d, noise * d, (n, 1)))
    return points, normals


def jittered_plane(n: int, rng: np.random.Generator) -> np.ndarray:
    side = int(np.sqrt(n))
    u, v = np.meshgrid(np.arange(side), np.arange(side), indexing="ij")
    grid = np.column_stack([u.ravel(), v.ravel()]).astype(float) + rng.uniform(-0.1, 0.1, (side * side, 2))
    return np.column_stack([grid, np.zeros(len(grid))])[rng.permutation(side * side)]


def row(label: str, ours: float, baseline: float, name: str) -> None:
    print(f"  {label:<34} ours {ours:8.3f} s   {name} {baseline:8.3f} s   ratio {baseline / ours:6.2f}x")


# --- plain vectorised numpy implementation of the same votes (docs/method.md §2, reach VOTE_REACH σ) ---


def numpy_votes(points, tokens, sigma, chunk=4_000_000):
    """Sum over voters j within 3 sigma (and not at the receiver) of their votes at each point.

    tokens: dict with per-point arrays normal (n,3), stick (n,), tangent (n,3), plate (n,), ball (n,)
    """
    n = len(points)
    pairs = cKDTree(points).sparse_distance_matrix(
        cKDTree(points), tv.VOTE_REACH * sigma, output_type="coo_matrix"
    )
    apart = pairs.data > 0  # a voter at the receiver (itself) casts nothing
    receivers, voters = pairs.row[apart], pairs.col[apart]
    out = np.zeros((n, 3, 3))
    for start in range(0, len(receivers), chunk):
        i, j = receivers[start : start + chunk], voters[start : start + chunk]
        v = points[i] - points[j]
        l2 = np.einsum("ij,ij->i", v, v)
        r = v / np.sqrt(l2)[:, None]
        c = np.exp(-l2 / sigma**2)
        rr = r[:, :, None] * r[:, None, :]
        eye = np.eye(3)[None]
        vote = (0.8 * c * tokens["ball"][j])[:, None, None] * (eye - 0.5 * rr)
        nrm = tokens["normal"][j]
        nr = np.einsum("ij,ij->i", nrm, r)
        m = nrm - 2 * nr[:, None] * r
        vote += (c * tokens["stick"][j] * (1 - nr**2))[:, None, None] * (m[:, :, None] * m[:, None, :])
        t = tokens["tangent"][j]
        tr = np.einsum("ij,ij->i", t, r)
        p = r - tr[:, None] * t
        p2 = np.einsum("ij,ij->i", p, p)
        alpha = 1 - 0.75 * p2
        pt = eye - t[:, :, None] * t[:, None, :]
        rp = r[:, :, None] * p[:, None, :]
        plate = (
            (1 - p2 / 4)[:, None, None] * pt
            - 0.5 * p[:, :, None] * p[:, None, :]
            - 2 * alpha[:, None, None] * (rp + np.swapaxes(rp, 1, 2))
            + (4 * alpha * p2)[:, None, None] * rr
        )
        vote += (c * tokens["plate"][j])[:, None, None] * plate
        for a in range(3):
            for b in range(3):
                out[:, a, b] += np.bincount(i, weights=vote[:, a, b], minlength=n)
    return out


def numpy_field(points, sigma):
    n = len(points)
    balls = {
        "normal": np.zeros((n, 3)),
        "stick": np.zeros(n),
        "tangent": np.zeros((n, 3)),
        "plate": np.zeros(n),
        "ball": np.ones(n),
    }
    first = numpy_votes(points, balls, sigma)
    lam, vec = np.linalg.eigh(first)  # ascending
    lam = np.maximum(lam[:, ::-1], 0)
    vec = vec[:, :, ::-1]
    l1 = np.where(lam[:, 0] > 0, lam[:, 0], 1.0)
    refined = {
        "normal": vec[:, :, 0],
        "stick": (lam[:, 0] - lam[:, 1]) / l1,
        "tangent": vec[:, :, 2],
        "plate": (lam[:, 1] - lam[:, 2]) / l1,
        "ball": np.zeros(n),
    }
    return numpy_votes(points, refined, sigma)


# --- memory: peak resident memory of one vote in a fresh process --------------------------


def peak_memory_per_point(n: int) -> float:
    # VmHWM, not ru_maxrss: a child started from a large parent inherits the parent's ru_maxrss.
    code = f"""
import numpy as np, tvfill_rs as tv
rng = np.random.default_rng(0)
v = rng.normal(size=({n}, 3)); points = v / np.linalg.norm(v, axis=1)[:, None]
tv.vote(points[:1000])  # load everything and start the threads first
def status(key):
    with open('/proc/self/status') as f:
        return next(int(line.split()[1]) * 1024 for line in f if line.startswith(key))
before = status('VmRSS:')
field = tv.vote(points)
print((status('VmHWM:') - before) / {n})
"""
    return float(
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    )


def edge_normals(rng: np.random.Generator) -> None:
    """Why the refined normals are the default though the ball pass's are less noisy: mean
    angle error beside a sharp edge (two half-planes, spacing 1, noise 0.01 d), by distance."""
    bands = [(0.5, 1.5), (1.5, 3), (3, 5), (5, 8), (8, 15)]
    print("\nnormals beside a sharp edge (0.01 d noise): mean angle error (deg) by distance to the edge (d)")
    print("  " + " " * 24 + "".join(f"{f'{a}-{b}':>9}" for a, b in bands))
    for angle in (90.0, 120.0, 150.0):
        points, normals, on_edge = shapes.wedge(60.0, 1.0, rng, angle_deg=angle)
        points = points + rng.normal(0.0, 0.01, points.shape)
        distance = np.linalg.norm(points[:, 1:], axis=1)  # the edge is the x axis
        middle = ~on_edge & (np.abs(points[:, 0]) < 20) & (distance < 20)  # away from the ends
        for name, field in [
            ("refined", tv.vote(points)),
            ("ball pass", tv.vote(points, first_pass_only=True)),
        ]:
            error = shapes.angle_deg(field.normals[middle], normals[middle])
            means = [error[(distance[middle] >= a) & (distance[middle] < b)].mean() for a, b in bands]
            print(f"  {angle:3.0f} deg, {name:<13}" + "".join(f"{m:9.3f}" for m in means))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--n", type=int, default=1_000_000, help="points per cloud (default 1M)")
    parser.add_argument("--numpy-n", type=int, default=50_000, help="points for the numpy vote reference")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--skip-open3d", action="store_true")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"tvfill_rs {tv.__version__}, numpy {np.__version__}, {os.cpu_count()} cores, n = {args.n:,}")
    sphere, sphere_normals = fibonacci_sphere(args.n, rng, noise=0.01)
    plane = jittered_plane(args.n, rng)

    print("\nknn, k = 16, all points, tree build included (scipy: cKDTree + query k=17, workers=-1)")
    for name, cloud in [("sphere", sphere), ("plane", plane)]:
        ours, _ = best_of(args.repeat, lambda: tv.knn(cloud, 16))
        theirs, _ = best_of(args.repeat, lambda: cKDTree(cloud).query(cloud, 17, workers=-1))
        row(name, ours, theirs, "scipy")

    print("\neigh3 on (n, 3, 3) symmetric tensors (numpy.linalg.eigh)")
    field = tv.vote(sphere)
    random = rng.normal(size=(args.n, 3, 3))
    random = random + np.swapaxes(random, 1, 2)
    for name, tensors in [("voted tensors of the sphere", field.tensors), ("random symmetric", random)]:
        ours, _ = best_of(args.repeat, lambda: tv.eigh3(tensors))
        theirs, _ = best_of(args.repeat, lambda: np.linalg.eigh(tensors))
        row(name, ours, theirs, "numpy")
    del random

    print(f"\nvote (two sparse passes, sigma = {tv.DEFAULT_SIGMA_PER_SPACING} d), 1 vs 2 threads")
    for name, cloud in [("sphere", sphere), ("plane", plane)]:
        one, _ = best_of(args.repeat, lambda: tv.vote(cloud, workers=1))
        two, _ = best_of(args.repeat, lambda: tv.vote(cloud, workers=2))
        print(f"  {name:<34} 1 thread {one:7.3f} s   2 threads {two:7.3f} s   speed-up {one / two:5.2f}x")

    print(f"\nvote against the vectorised numpy reference above, {args.numpy_n:,} points")
    for name, cloud in [
        ("sphere", fibonacci_sphere(args.numpy_n, rng, 0.01)[0]),
        ("plane", jittered_plane(args.numpy_n, rng)),
    ]:
        sigma = tv.DEFAULT_SIGMA_PER_SPACING * tv.spacing(cloud)
        ours, result = best_of(args.repeat, lambda: tv.vote(cloud, sigma=sigma))
        theirs, reference = best_of(1, lambda: numpy_field(cloud, sigma))
        agreement = np.abs(result.tensors - reference).max() / np.abs(reference).max()
        row(name, ours, theirs, "numpy")
        print(f"  {'':<34} max difference {agreement:.1e} relative")

    if not args.skip_open3d:
        try:
            import open3d as o3d
        except ImportError:
            print("\nnormals against Open3D: skipped (pip install open3d; it needs libusb-1.0-0)")
        else:
            # Matched scale: sigma = the mean distance to the 16th neighbour, Open3D's support.
            sigma = tv.knn(sphere, 16)[1][:, -1].mean()
            clean = sphere_normals  # the sphere without noise: the points are their own normals
            for label, cloud_points in [("noisy sphere (0.01 d)", sphere), ("clean sphere", clean)]:
                print(f"\nnormals on the {label} against Open3D estimate_normals (KNN 16)")
                cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud_points))

                def open3d_normals(cloud=cloud):
                    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
                    return np.asarray(cloud.normals)

                theirs, normals = best_of(args.repeat, open3d_normals)
                ours, field = best_of(args.repeat, lambda: tv.vote(cloud_points, sigma=sigma))
                # The ball pass alone (`first_pass_only`): its normals are PCA-like, without the
                # refinement's stick votes, which double the effect of noise (see the README).
                ball, first = best_of(
                    args.repeat, lambda: tv.vote(cloud_points, sigma=sigma, first_pass_only=True)
                )
                for name, estimate in [
                    ("Open3D", normals),
                    ("refined", field.normals),
                    ("ball pass", first.normals),
                ]:
                    cos = np.clip(np.abs(np.sum(estimate * sphere_normals, axis=1)), 0, 1)
                    angle = np.degrees(np.arccos(cos))
                    print(f"  {name:<10} angle error mean {angle.mean():.3f} deg, max {angle.max():.3f} deg")
                row(f"time, refined (sigma = {sigma / field.spacing:.2f} d)", ours, theirs, "open3d")
                row("time, ball pass only", ball, theirs, "open3d")

    edge_normals(rng)

    print("\nmemory: peak resident memory of vote on the sphere, beyond the input")
    print(f"  {peak_memory_per_point(args.n):.0f} bytes per point")


if __name__ == "__main__":
    main()
