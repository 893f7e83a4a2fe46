"""Random holes in real CAD models, most of them across sharp edges: how often the fill is
right (not a test; the harder, less curated sibling of `table3.py`).

    python -m benchmarks.random_holes [--models fandisk block] [--points 20000] [--rounds 6]

Each round cuts five holes (radius 4-8 d, kept apart) into an even sample of the model: three
centred within 1.5 d of a sharp mesh edge (faces more than 45 deg apart), two anywhere. A hole
is right when every new point lies within 0.5 d of the uncut mesh and 97 % of the removed
surface (a sample 4x as dense) lies within 1 d of a point, old or new.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import tvfill_rs as tv
from tests.support import shapes
from tests.support.meshes import BLOCK, FANDISK, distance_to_segments, read_mesh, sample_evenly, sharp_edges
from tvfill_rs.evaluate import distance_to_mesh

MODELS = {"fandisk": FANDISK, "block": BLOCK}


def holes_for(points, to_edge, d, rng):
    """Five (centre, radius) pairs: three on sharp edges, two anywhere, 6 d apart at least."""
    chosen: list[tuple[np.ndarray, float]] = []
    near_edges = np.flatnonzero(to_edge < 1.5 * d)
    for pool in [near_edges] * 3 + [np.arange(len(points))] * 2:
        for _ in range(100):
            centre, radius = points[rng.choice(pool)], rng.uniform(4, 8) * d
            if all(np.linalg.norm(centre - c) > radius + r + 6 * d for c, r in chosen):
                chosen.append((centre, radius))
                break
    return chosen


def run(name: str, count: int, rounds: int) -> list[tuple[float, float, bool]]:
    vertices, faces = read_mesh(MODELS[name])
    points = sample_evenly(vertices, faces, count, np.random.default_rng(1))
    truth = sample_evenly(vertices, faces, 4 * count, np.random.default_rng(2))
    d = tv.spacing(points)
    to_edge = distance_to_segments(points, sharp_edges(vertices, faces))
    rows = []
    print(f"\n{name}: {len(points)} points, d = {d:.4f}")
    print(
        "| round | radius (d) | from an edge (d) | featured, "
        "ends | method | new points | max error (d) | covered | right |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for round_ in range(rounds):
        holes = holes_for(points, to_edge, d, np.random.default_rng(round_))
        cut = points
        for centre, radius in holes:
            cut = shapes.cut(cut, centre, radius)
        result = tv.fill_holes(cut)
        for centre, radius in holes:
            found = [h for h in result.holes if np.linalg.norm(h.hole.centroid - centre) <= radius]
            if not found:
                rows.append((np.inf, 0.0, False))
                print(f"| {round_} | {radius / d:.1f} | | not found | | | | | no |")
                continue
            filled = min(found, key=lambda h: np.linalg.norm(h.hole.centroid - centre))
            new = result.points[filled.new_points]
            removed = truth[np.linalg.norm(truth - centre, axis=1) <= radius]
            covered = (
                np.mean(tv.knn(np.vstack([cut, new]), 1, removed)[1][:, 0] <= d) if len(removed) else 1.0
            )
            error = distance_to_mesh(new, vertices, faces).max() / d if len(new) else 0.0
            right = error <= 0.5 and covered >= 0.97
            rows.append((error, covered, right))
            edge = distance_to_segments(centre[None], sharp_edges(vertices, faces))[0] / d
            hole = filled.hole
            kind = f"{'yes' if hole.featured else 'no'}, {len(hole.feature_ends)}"
            print(
                f"| {round_} | {radius / d:.1f} | {edge:.1f} | {kind} | {filled.method} | {len(new)} | "
                f"{error:.3f} | {100 * covered:.0f} % | {'yes' if right else 'no'} |"
            )
            if filled.reason:
                print(f"|   | | | | {filled.reason} | | | | |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    parser.add_argument("--points", type=int, default=20000)
    parser.add_argument("--rounds", type=int, default=6)
    args = parser.parse_args()
    if not FANDISK.exists():
        sys.exit("../shared/data/models is absent")
    for name in args.models:
        rows = run(name, args.points, args.rounds)
        errors = np.array([e for e, _, _ in rows])
        right = sum(r for _, _, r in rows)
        print(
            f"\n{name}: {right} of {len(rows)} holes right; max error median {np.median(errors):.3f} d, "
            f"worst {errors.max():.3f} d; covered median {100 * np.median([c for _, c, _ in rows]):.0f} %"
        )


if __name__ == "__main__":
    main()
