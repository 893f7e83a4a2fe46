"""Soak: many different fills in one process, resident memory after each (it must not grow
beyond noise), and the peak memory of one large fill (not a test).

    python -m benchmarks.soak [--scans 50] [--big 10000000]

Each scan is a generated shape (plane, sphere, capped cylinder or cube, 2k-20k points, turned
and moved at random) with 1-4 holes, filled and its attributes carried over (`filled_cloud`).
The large fill runs in a child process, so that its peak is its own.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time

import numpy as np

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import motion


def resident_mb() -> float:
    with open("/proc/self/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def scan(number: int) -> np.ndarray:
    rng = np.random.default_rng(number)
    kind = number % 4
    size = rng.uniform(40, 70)
    if kind == 0:
        points = shapes.plane(2 * size, 1.0, rng)[0]
    elif kind == 1:
        points = shapes.sphere(size / 2, 1.0)[0]
    elif kind == 2:
        points = shapes.capped_cylinder(size / 4, size, 1.0, rng)
    else:
        points = shapes.cube(size / 2, 1.0, rng)
    for centre in points[rng.choice(len(points), rng.integers(1, 5), replace=False)]:
        points = shapes.cut(points, centre, rng.uniform(3, 9))
    rotation, translation = motion(number, 1e5)
    return points @ rotation.T + translation


def soak(count: int) -> None:
    print(f"{count} scans in one process: resident memory after each fill")
    start_mb = None
    readings = []
    for number in range(count):
        points = scan(number)
        began = time.perf_counter()
        result = tv.fill_holes(points)
        colour = np.full(len(points), 128, dtype=np.uint8)
        tv.filled_cloud(tv.PointCloud(points, {"red": colour}), result)
        del result
        now = resident_mb()
        start_mb = now if start_mb is None else start_mb
        readings.append(now)
        print(
            f"  scan {number:>3}: {len(points):>6} points, {time.perf_counter() - began:5.2f} s, "
            f"resident {now:7.1f} MB"
        )
    later = np.array(readings[count // 2 :])
    print(
        f"resident memory: after the first scan {readings[0]:.1f} MB, over the second half "
        f"{later.min():.1f}-{later.max():.1f} MB, after the last {readings[-1]:.1f} MB "
        f"({readings[-1] - readings[count // 2]:+.1f} MB over the second half)"
    )


def big(points: int) -> None:
    code = (
        "import resource, time, numpy as np, tvfill_rs as tv\n"
        "from tests.support import shapes\n"
        f"rng = np.random.default_rng(0); size = {np.sqrt(points)}\n"
        "cloud = shapes.plane(size, 1.0, rng)[0]\n"
        "for c in rng.uniform(-0.4 * size, 0.4 * size, (20, 2)):\n"
        "    cloud = shapes.cut(cloud, [c[0], c[1], 0.0], rng.uniform(3, 12))\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "start = time.perf_counter(); result = tv.fill_holes(cloud); took = time.perf_counter() - start\n"
        "peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print(len(cloud), int(result.is_filled.sum()), took, before, peak)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    n, added, took, before, peak = done.stdout.split()
    per_point = int(peak) * 1024 / int(n)
    print(
        f"one fill of {int(n)} points (a plane, 20 holes): {float(took):.1f} s, {added} new points, "
        f"peak resident {int(peak) / 2**20:.2f} GB ({per_point:.0f} bytes per input point; "
        f"{int(before) / 2**20:.2f} GB before the fill: the cloud and the interpreter)"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--scans", type=int, default=50)
    parser.add_argument("--big", type=int, default=10_000_000, help="points of the large fill (0: none)")
    args = parser.parse_args()
    soak(args.scans)
    if args.big:
        big(args.big)


if __name__ == "__main__":
    main()
