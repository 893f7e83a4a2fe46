"""Scale-out, side by side in one run (not a test):

    python -m benchmarks.bench_scale [--points 4000000] [--tile-points 1000000] [--scans 20]
        [--modes whole,tiles,cluster,outofcore]

- one large generated scan (a height field of planes and curved patches, jittered grid, one
  hole per 8,000 points) filled whole, in tiles in one process, in tiles on a 2-worker local
  Dask cluster, and out of core from its PLY file: wall time, peak resident memory of each
  process, and whether the results agree (new points, largest distance between the two sets,
  in d);
- a batch of `--scans` generated scans (PLY files) filled one after another in one process
  and on a 2-worker local cluster (one task per scan): wall time and speed-up, outputs
  compared byte for byte.

Each single-process run is a child process, so that its peak memory is its own.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import tvfill_rs as tv
from tests.support import shapes


def child(mode: str, path: str, tile_points: int) -> dict:
    """Runs one fill in a child process: its time, peak memory and result."""
    code = f"""
import json, sys, time
import numpy as np
import tvfill_rs as tv
start = time.perf_counter()
if {mode!r} == "outofcore":  # from the scan's PLY file to a PLY file
    options = tv.FillOptions(tile_points={tile_points})
    tv.fill_file_streamed({path!r} + ".ply", {path!r} + ".out.ply", options)
else:
    points = np.load({path!r})
if {mode!r} == "whole":
    result = tv.fill_holes(points)
elif {mode!r} == "tiles":
    result = tv.fill_holes(points, tile_points={tile_points})
elif {mode!r} == "cluster":
    result = tv.distributed.fill_tiles(points, workers=2, tile_points={tile_points})
seconds = time.perf_counter() - start
# The peak of this process's own memory (VmHWM): ru_maxrss would start from the parent's peak,
# which a child started by vfork inherits.
status = open("/proc/self/status").read().split("VmHWM:")[1]
peak = int(status.split()[0]) / 2**20
if {mode!r} == "outofcore":
    filled = tv.read({path!r} + ".out.ply")
    added = filled.attributes["is_filled"] == 1
    new, holes = filled.points[added], int(filled.attributes["hole_id"].max()) + 1
else:
    new, holes = result.new_points, len(result.holes)
np.save({path!r} + ".{mode}.npy", new)
print(json.dumps({{"seconds": seconds, "peak_gb": peak, "new": len(new), "holes": holes}}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


MODES = ("whole", "tiles", "cluster", "outofcore")


def large(points: int, tile_points: int, modes: list[str]) -> None:
    cloud = shapes.height_field_scan(points, 0)
    d = tv.spacing(cloud)
    print(f"one scan of {len(cloud):,} points, tiles of {tile_points:,}")
    print(
        f"| run | wall time | peak memory (process) | new points | holes | max distance to {modes[0]} (d) |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        path = str(Path(folder) / "scan.npy")
        np.save(path, cloud)
        tv.write(path + ".ply", cloud)
        runs = {mode: child(mode, path, tile_points) for mode in modes}
        whole = np.load(path + f".{modes[0]}.npy")
        for mode, run in runs.items():
            new = np.load(path + f".{mode}.npy")
            apart = 0.0
            if len(new) and len(whole):
                apart = max(tv.knn(whole, 1, new)[1].max(), tv.knn(new, 1, whole)[1].max()) / d
            print(
                f"| {mode} | {run['seconds']:.1f} s | {run['peak_gb']:.2f} GB | {run['new']:,} | "
                f"{run['holes']} | {apart:.2g} |"
            )
    print("(cluster: the client process's peak; each worker holds one tile and its halo;")
    print(" outofcore: from a PLY file to a PLY file, tvfill_rs.outofcore)")


def batch(count: int) -> None:
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        scans = []
        for number in range(count):
            path = root / f"scan{number:02d}.ply"
            tv.write(path, shapes.height_field_scan(200_000, number + 1))
            scans.append(path)
        (root / "one").mkdir()
        start = time.perf_counter()
        for path in scans:
            tv.fill_file(path, root / "one" / f"{path.stem}_filled.ply")
        one = time.perf_counter() - start
        start = time.perf_counter()
        tv.distributed.fill_files(scans, root / "cluster", workers=2)
        cluster = time.perf_counter() - start
        same = all(
            (root / "one" / f"{p.stem}_filled.ply").read_bytes()
            == (root / "cluster" / f"{p.stem}_filled.ply").read_bytes()
            for p in scans
        )
    print(f"\na batch of {count} scans of about 200,000 points")
    print("| run | wall time | speed-up |")
    print("|---|---|---|")
    print(f"| one process, one scan after another (2 threads each) | {one:.1f} s | 1.00x |")
    print(f"| local cluster, 2 workers (1 thread each) | {cluster:.1f} s | {one / cluster:.2f}x |")
    print(f"outputs byte for byte the same: {same}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=4_000_000)
    parser.add_argument("--tile-points", type=int, default=1_000_000)
    parser.add_argument("--scans", type=int, default=20)
    parser.add_argument("--modes", default=",".join(MODES), help="of the large scan, the first the reference")
    args = parser.parse_args()
    large(args.points, args.tile_points, args.modes.split(","))
    if args.scans:
        batch(args.scans)


if __name__ == "__main__":
    main()
