"""Hashes of the output points of fixed fills: run before and after a change that must not
change behaviour, and compare the lines.

    python -m benchmarks.output_hashes [--quick]

Each line is a cloud, the number of points it comes out with and the SHA-256 of the output
points' float64 bytes (input points first, then the new ones, in order). The clouds: the demo
part, Fandisk's Table 3 clouds (vertex cloud, 20k and 100k even samples with the five holes
cut), two rounds of random holes in Fandisk and block (20k points each) and a 1M-point plane
with 20 holes in random order at a georeferenced offset (left out with --quick). The model
clouds need ``../shared``; without it they are skipped.
"""

from __future__ import annotations

import argparse
import hashlib

import numpy as np

import tvfill_rs as tv
from tests.support import meshes, shapes
from tvfill_rs import demo


def digest(points: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(points, dtype=np.float64).tobytes()).hexdigest()[:16]


def report(label: str, points: np.ndarray) -> None:
    result = tv.fill_holes(points, workers=2)
    print(f"{label:<28} {len(result.points):>9} {digest(result.points)}", flush=True)


def random_holes(points: np.ndarray, seed: int) -> np.ndarray:
    """Five holes of radius 4-8 d at random places 6 d apart (as `random_holes.py`, without its
    preference for sharp edges, which needs the mesh's edges)."""
    rng = np.random.default_rng(seed)
    d = tv.spacing(points)
    chosen: list[tuple[np.ndarray, float]] = []
    while len(chosen) < 5:
        centre, radius = points[rng.integers(len(points))], rng.uniform(4, 8) * d
        if all(np.linalg.norm(centre - c) > radius + r + 6 * d for c, r in chosen):
            chosen.append((centre, radius))
    for centre, radius in chosen:
        points = shapes.cut(points, centre, radius)
    return points


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="leave out the 1M-point plane")
    args = parser.parse_args()
    report("demo", demo.cut(demo.sample_part())[0])
    if meshes.FANDISK.exists():
        vertices, faces = meshes.read_mesh(meshes.FANDISK)
        report("table3 vertices", meshes.cut_fandisk_holes(vertices))
        for count in (20_000, 100_000):
            cloud = meshes.sample_evenly(vertices, faces, count, np.random.default_rng(0))
            report(f"table3 {count}", meshes.cut_fandisk_holes(cloud))
        for model in (meshes.FANDISK, meshes.BLOCK):
            v, f = meshes.read_mesh(model)
            cloud = meshes.sample_evenly(v, f, 20_000, np.random.default_rng(1))
            for seed in (0, 1):
                report(f"random {model.stem} {seed}", random_holes(cloud, seed))
    else:
        print("../shared/data/models is absent: the model clouds are skipped")
    if not args.quick:
        rng = np.random.default_rng(0)
        size = 1000.0
        points = shapes.plane(size, 1.0, rng)[0]
        for c, r in zip(rng.uniform(-0.4 * size, 0.4 * size, (20, 2)), rng.uniform(3, 12, 20)):
            points = shapes.cut(points, [c[0], c[1], 0.0], r)
        report("plane 1M", points[rng.permutation(len(points))] + [500000.0, 4000000.0, 100.0])


if __name__ == "__main__":
    main()
