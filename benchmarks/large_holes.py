"""What the one-sheet checks and the smooth fill cost, and how long a 40 d hole takes (not a test).

    python -m benchmarks.large_holes [--points 1000000]

* The checks' share: ``fill_holes`` on one worker, under ``cProfile``, on the 1M-point plane
  with 20 holes of ``bench_pipeline``: the time in the checks that keep a fill one sheet
  (`sheet.curtain`, `sheet.crowded`, `sheet.layered`, `sheet.covered_share`) and in the
  smooth fill of the whole rim (`implicit.fit`, `implicit.project`), against the whole call.
  cProfile slows the Python side more than the Rust: the shares are upper bounds.
* A 40 d hole: cut (radius 40) into a plane, two spheres and a cylinder sampled 1 apart (d about
  1), noise-free and with 0.1 d of noise along the normal: the field and detection, then
  ``fill_hole`` of the hole on 2 workers; its new points against what a sheet of the hole's
  area needs (1.3x is the curtain bound) and their largest distance from the true surface.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from collections.abc import Callable

import numpy as np

import tvfill_rs as tv
from benchmarks.bench_pipeline import plane_with_holes
from tests.support import shapes

CHECKS = {("sheet.py", name) for name in ("curtain", "crowded", "layered", "covered_share")}
SMOOTH = {("implicit.py", name) for name in ("fit", "project")}


def check_shares(points: int) -> None:
    cloud = plane_with_holes(points, False)
    tv.fill_holes(cloud[:5000], workers=1)  # load everything first
    profile = cProfile.Profile()
    start = time.perf_counter()
    profile.enable()
    tv.fill_holes(cloud, workers=1)
    profile.disable()
    total = time.perf_counter() - start
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]

    def seconds(functions: set[tuple[str, str]]) -> float:
        return sum(
            row[3] for (path, _, name), row in stats.items() if (path.rsplit("/", 1)[-1], name) in functions
        )

    checks, smooth = seconds(CHECKS), seconds(SMOOTH)
    print(f"fill_holes, 1 worker, under cProfile, {len(cloud):,} points: {total:.2f} s")
    print(f"  one-sheet checks {checks:.3f} s ({100 * checks / total:.1f} %)")
    print(f"  smooth fill of the whole rim {smooth:.3f} s ({100 * smooth / total:.1f} %)")


def surfaces(rng: np.random.Generator) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, Callable]]:
    """(name, points, unit normals, the hole's centre, distance to the true surface) of each
    uncut surface."""
    plane, plane_normals = shapes.plane(130.0, 1.0, rng)
    found = [("plane", plane, plane_normals, np.zeros(3), lambda q: np.abs(q[:, 2]))]
    for radius in (60.0, 100.0):
        sphere, normals = shapes.sphere(radius, 1.0)
        top = sphere[np.argmax(sphere[:, 2])]
        found.append(
            (
                f"sphere R {radius:.0f}",
                sphere,
                normals,
                top,
                lambda q, r=radius: np.abs(np.linalg.norm(q, axis=1) - r),
            )
        )
    cylinder, normals = shapes.cylinder(40.0, 160.0, 1.0, rng)
    side = np.array([40.0, 0.0, 0.0])
    found.append(
        ("cylinder R 40", cylinder, normals, side, lambda q: np.abs(np.linalg.norm(q[:, :2], axis=1) - 40.0))
    )
    return found


def large_holes() -> None:
    rng = np.random.default_rng(0)
    columns = [
        "surface",
        "noise",
        "points",
        "field + detection",
        "fill_hole",
        "new points",
        "a sheet's count",
    ]
    print("\n| " + " | ".join(columns + ["max error"]) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for name, points, normals, centre, distance in surfaces(rng):
        for noise in (0.0, 0.1):
            noisy = points + noise * rng.standard_normal((len(points), 1)) * normals
            cloud = tv.Cloud.of(shapes.cut(noisy, centre, 40.0))
            start = time.perf_counter()
            detection = tv.detect_holes(cloud, tv.vote(cloud, stick_field=True))
            found = time.perf_counter() - start
            d = detection.field.spacing
            hole = max(detection.holes, key=lambda h: h.radius)
            start = time.perf_counter()
            fill = tv.fill_hole(cloud, hole, detection)
            filling = time.perf_counter() - start
            # A sheet of the cut's area, π 40² (exact on a sphere, a little less than a
            # cylinder's), at the cloud's area per point.
            sheet = np.pi * 40.0**2 / detection.field.area_per_point
            error = distance(fill.points).max() / d if len(fill) else float("nan")
            print(
                f"| {name} | {noise} d | {len(cloud):,} | {found:.2f} s | {filling:.2f} s | "
                f"{len(fill):,} | {sheet:,.0f} | {error:.3f} d |"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1_000_000)
    args = parser.parse_args()
    check_shares(args.points)
    large_holes()


if __name__ == "__main__":
    main()
