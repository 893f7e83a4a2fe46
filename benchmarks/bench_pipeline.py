"""fill_holes on a plane with 20 holes, stage by stage and side by side (not a test).

    python -m benchmarks.bench_pipeline [--points 1000000] [--random] [--stages-only]

The cloud: a plane of about ``--points`` points (a jittered grid or, with --random, white noise
of one point per unit area with holes of 8-20 units), 20 holes cut, the points in random order
at a georeferenced offset. Printed:

* each stage on its own (the field, features, boundary criteria, detection, the whole fill);
* side by side, each run in a child process of its own (its peak memory is its own, and no
  two runs share the cores): ``fill_holes`` on 2 workers and on 1, at the size and at 4x it;
  Open3D's normals (16 neighbours, oriented towards a viewpoint above the plane) plus its
  screened Poisson reconstruction at depth 10 on the same cloud; peak resident memory per
  input point (the process's high-water mark, and what the call added to the memory it
  started with, which holds the points);
* the field's votes per second: the votes ``vote(points, stick_field=True)`` casts (pairs
  within reach, counted by scipy, once per pass), the operations they take by the kernel's
  formulas (``rust/tvfill-core/src/kernel.rs``, a fused multiply-add counted as two), and
  the rate that gives beside the machine's measured peak (numpy's DGEMM on all cores).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

import tvfill_rs as tv
from tests.support import shapes

#: Floating-point operations per vote, counted from the kernel (`VoterLanes::votes`): the
#: first pass casts ball votes (distance, decay, the ball's two terms); the second casts the
#: refined tokens' stick and plate votes and, for the stick field, the unit sticks beside them.
FLOPS_FIRST_PASS = 71
FLOPS_SECOND_PASS = 199


def plane_with_holes(points: int, random: bool) -> np.ndarray:
    """The benchmark's cloud (the same for the same arguments)."""
    rng = np.random.default_rng(0)
    size = np.sqrt(points)
    cloud = shapes.random_plane(size, rng) if random else shapes.plane(size, 1.0, rng)[0]
    centres = rng.uniform(-0.4 * size, 0.4 * size, (20, 2))
    radii = rng.uniform(8, 20, 20) if random else rng.uniform(3, 12, 20)
    for c, r in zip(centres, radii):
        cloud = shapes.cut(cloud, [c[0], c[1], 0.0], r)
    return cloud[rng.permutation(len(cloud))] + [500000.0, 4000000.0, 100.0]


def timed(label, work):
    start = time.perf_counter()
    result = work()
    print(f"  {label:<28} {time.perf_counter() - start:7.2f} s", flush=True)
    return result


def stages(points: np.ndarray, kind: str) -> None:
    print(f"{len(points)} points {kind}, 20 holes cut (some may overlap), random order, georeferenced offset")
    timed("tensor field (vote)", lambda: tv.vote(points))
    field = timed("field + stick field", lambda: tv.vote(points, stick_field=True))
    timed("features (from stick field)", lambda: tv.detect_features(points, field))
    timed("boundary criteria", lambda: tv.detect_boundary(points))
    found = timed("find_holes, field given", lambda: tv.detect_holes(points, field))
    total = timed("find_holes, everything", lambda: tv.find_holes(points))
    print(
        f"found {len(total)} holes ({sum(h.kind == 'closed' for h in found.holes)} closed), "
        f"{len(found.borders)} border(s)"
    )
    result = timed("fill_holes, everything", lambda: tv.fill_holes(points))
    print(
        f"added {int(result.is_filled.sum())} points; max |z - 100| of the new points: "
        f"{np.abs(result.new_points[:, 2] - 100.0).max() / result.field.spacing:.2e} d"
    )


def _memory(key: str) -> int:
    with open("/proc/self/status") as status:
        return next(int(line.split()[1]) * 1024 for line in status if line.startswith(key))


def child(task: str, points: int, random: bool, workers: int) -> dict:
    """One measurement, in this (child) process: seconds, memory, and what it made."""
    cloud = plane_with_holes(points, random)
    if task == "fill":
        tv.fill_holes(cloud[:5000], workers=workers)  # load everything and start the threads
        before = _memory("VmRSS:")
        start = time.perf_counter()
        result = tv.fill_holes(cloud, workers=workers)
        seconds = time.perf_counter() - start
        extra = {"new_points": int(result.is_filled.sum()), "holes": len(result.holes)}
    elif task == "field":
        tv.vote(cloud[:5000], workers=workers)
        before = _memory("VmRSS:")
        start = time.perf_counter()
        field = tv.vote(cloud, stick_field=True, workers=workers)
        seconds = time.perf_counter() - start
        extra = {"sigma": field.sigma}
    else:  # Open3D's normals and screened Poisson
        import open3d as o3d

        before = _memory("VmRSS:")
        start = time.perf_counter()
        o3d_cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud - cloud.mean(axis=0)))
        o3d_cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(16))
        o3d_cloud.orient_normals_towards_camera_location(np.array([0.0, 0.0, 1000.0]))
        mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(o3d_cloud, depth=10)
        seconds = time.perf_counter() - start
        extra = {"triangles": len(mesh.triangles)}
    peak = _memory("VmHWM:")
    return {"points": len(cloud), "seconds": seconds, "peak": peak, "added": peak - before, **extra}


def run_child(task: str, points: int, random: bool, workers: int) -> dict:
    command = [sys.executable, "-m", "benchmarks.bench_pipeline", "--child", task]
    command += ["--points", str(points), "--workers", str(workers)] + (["--random"] if random else [])
    output = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    return json.loads(output.strip().splitlines()[-1])


def dgemm_peak() -> float:
    """GFLOP/s of numpy's matrix product (DGEMM) on all cores, the best of five."""
    a = np.random.default_rng(0).normal(size=(3000, 3000))
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        a @ a
        best = min(best, time.perf_counter() - start)
    return 2 * 3000**3 / best / 1e9


def votes_per_pass(points: np.ndarray, sigma: float) -> int:
    """The votes one pass casts: ordered pairs of distinct points within reach."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points - points.mean(axis=0))
    return int(tree.count_neighbors(tree, tv.VOTE_REACH * sigma)) - len(points)


def side_by_side(points: int, random: bool) -> None:
    print(f"\nSide by side, each in a child process ({points} and {4 * points} points requested)")
    runs = {
        "fill_holes, 2 workers": run_child("fill", points, random, 2),
        "fill_holes, 1 worker": run_child("fill", points, random, 1),
        "fill_holes, 4x points, 2 workers": run_child("fill", 4 * points, random, 2),
        "Open3D normals + Poisson depth 10": run_child("poisson", points, random, 2),
    }
    print("| run | points | seconds | peak memory per point | added by the call per point |")
    print("|---|---|---|---|---|")
    for label, run in runs.items():
        print(
            f"| {label} | {run['points']:,} | {run['seconds']:.2f} | {run['peak'] / run['points']:.0f} B "
            f"| {run['added'] / run['points']:.0f} B |"
        )
    ours, one, large = (runs[k] for k in list(runs)[:3])
    poisson = runs["Open3D normals + Poisson depth 10"]
    per_point = (large["seconds"] / large["points"]) / (ours["seconds"] / ours["points"])
    speedup = poisson["seconds"] / ours["seconds"]
    print(f"fill_holes against Open3D normals + Poisson depth 10: {speedup:.1f}x faster")
    print(f"1 -> 2 workers, end to end: {one['seconds'] / ours['seconds']:.2f}x")
    print(
        f"4x points: {large['seconds'] / ours['seconds']:.2f}x the time ({per_point:.2f}x the time per point)"
    )

    field = run_child("field", points, random, 2)
    cloud = plane_with_holes(points, random)
    votes = votes_per_pass(cloud, field["sigma"])
    flops = votes * (FLOPS_FIRST_PASS + FLOPS_SECOND_PASS)
    rate = flops / field["seconds"] / 1e9
    peak = dgemm_peak()
    print(
        f"\nField (vote, stick_field=True, 2 workers): {field['seconds']:.2f} s, "
        f"{votes / len(cloud):.0f} votes per point per pass, "
        f"{2 * votes / field['seconds'] / 1e6:.0f} M votes/s; "
        f"{flops / 1e9:.0f} GFLOP by the kernel's formulas: {rate:.1f} GFLOP/s against DGEMM's "
        f"{peak:.0f} GFLOP/s ({100 * rate / peak:.0f} %; at that peak the field would take "
        f"{flops / peak / 1e9:.2f} s)"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--random", action="store_true", help="points at random, not on a jittered grid")
    parser.add_argument("--stages-only", action="store_true", help="only the stages, not side by side")
    parser.add_argument("--child", choices=["fill", "field", "poisson"], help=argparse.SUPPRESS)
    parser.add_argument("--workers", type=int, default=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.points, args.random, args.workers)))
        return
    stages(plane_with_holes(args.points, args.random), "at random" if args.random else "on a jittered grid")
    if not args.stages_only:
        side_by_side(args.points, args.random)


if __name__ == "__main__":
    main()
