"""find_holes and fill_holes on a 1M-point scan with 20 holes, stage by stage (not a test).

    python -m benchmarks.bench_pipeline [--points 1000000] [--random]

With --random the points lie at random (white noise, one per unit area; holes of radius 8-20
units), which detection searches on an even subset (see `detect_holes`).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tvfill_rs as tv
from tests.support import shapes


def timed(label, work):
    start = time.perf_counter()
    result = work()
    print(f"  {label:<28} {time.perf_counter() - start:7.2f} s")
    return result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--random", action="store_true", help="points at random, not on a jittered grid")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    size = np.sqrt(args.points)
    points = shapes.random_plane(size, rng) if args.random else shapes.plane(size, 1.0, rng)[0]
    centres = rng.uniform(-0.4 * size, 0.4 * size, (20, 2))
    radii = rng.uniform(8, 20, 20) if args.random else rng.uniform(3, 12, 20)
    for c, r in zip(centres, radii):
        points = shapes.cut(points, [c[0], c[1], 0.0], r)
    points = points[rng.permutation(len(points))] + [500000.0, 4000000.0, 100.0]
    kind = "at random" if args.random else "on a jittered grid"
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


if __name__ == "__main__":
    main()
