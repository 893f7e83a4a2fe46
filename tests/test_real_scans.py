"""Holes in what a range scanner returns (tests/support/scanner.py): a sphere standing on a
floor, seen from one or two stations, with depth noise and misregistered views. Errors are
distances to the analytic surface, in units of the scan's spacing d."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import scanner, shapes
from tests.support.strategies import seeds
from tvfill_rs._geometry import spaced_subset

SPHERE = scanner.Sphere(np.array([0.0, 0.0, 0.0]), 20.0)
FLOOR = scanner.Plane(np.array([0.0, 0, -20.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), (45.0, 45.0))
SCENE = scanner.Union((SPHERE, FLOOR))
TARGET = np.array([0.0, 0.0, -8.0])
STATIONS = [(np.array([0.0, -110.0, 60.0]), TARGET), (np.array([90.0, 70.0, 60.0]), TARGET)]
WINDOW = (100.0, 90.0)


def off_surface(points: np.ndarray) -> np.ndarray:
    return np.minimum(np.abs(np.linalg.norm(points, axis=1) - 20.0), np.abs(points[:, 2] + 20.0))


def scan(
    seed: int, stations: int, noise: float, row_ratio: float = 1.0, spacing: float = 1.0
) -> tuple[scanner.Scan, float]:
    """A scan of the scene with `noise` (in d, rms along the rays), its columns `spacing` and
    its rows `row_ratio` times that apart, its views misregistered by up to 0.2 d; and d."""
    views, options = STATIONS[:stations], dict(size=WINDOW, row_ratio=row_ratio)
    d = tv.spacing(scanner.merged_scan(SCENE, views, spacing, **options).points)
    rng = np.random.default_rng(seed)
    scanned = scanner.merged_scan(
        SCENE, views, spacing, noise=noise * d, misregistration=0.2 * d, rng=rng, **options
    )
    return scanned, d


def no_curtain(result: tv.FillResult, d: float) -> None:
    """Every hole's fill is one sheet: at most 1.3x the points a disc of the hole's radius
    needs at the spacing, and no two new points within 2 d turning more than 45°."""
    for hole in result.holes:
        assert len(hole.new_points) <= 1.3 * np.pi * (hole.hole.radius / d) ** 2 + 3
    new, normals = result.new_points, result.normals[len(result.points) - len(result.new_points) :]
    if len(new) > 1:
        neighbours, distances = tv.knn(new, min(8, len(new) - 1))
        near = distances <= 2 * d
        turn = np.abs(np.einsum("ij,ikj->ik", normals, normals[neighbours]))
        assert np.all(turn[near] >= np.cos(np.radians(45)))


@settings(max_examples=8, deadline=None)
@given(seed=seeds, stations=st.sampled_from([1, 2]), noise=st.sampled_from([0.0, 0.1, 0.3]))
def test_an_uncut_scan_gets_nothing_off_its_surface(seed, stations, noise):
    """Left as scanned, the scan's borders and shadows (behind the sphere, under it) are left
    alone or filled on the true surface: no new point 1 d off it."""
    scanned, d = scan(seed, stations, noise)
    points = scanned.points
    result = tv.fill_holes(points)
    np.testing.assert_array_equal(result.points[: len(points)], points)
    if len(result.new_points):
        assert off_surface(result.new_points).max() <= 1.0 * d
    no_curtain(result, d)


def local_spacing(scanned: scanner.Scan) -> np.ndarray:
    """Each point's spacing there: the mean distance of its 16 neighbours to their nearest
    neighbours of the same view (where views overlap, a point's nearest neighbour is often
    its twin of the other view, nearer than the view's sampling by up to the
    misregistration)."""
    own = np.empty(len(scanned.points))
    for view in np.unique(scanned.view):
        members = np.flatnonzero(scanned.view == view)
        own[members] = tv.knn(scanned.points[members], 1)[1][:, 0]
    return own[tv.knn(scanned.points, 16)[0]].mean(axis=1)


def whole_around(scanned: scanner.Scan, radius: float, d: float, rng: np.random.Generator):
    """A point whose ball of `radius` local spacings keeps 6 spacings from the scan's borders
    and shadows, and that local spacing; None if there is none. The 6 spacings are the scan's
    `d` or, if more, the spacing holes are searched at (an even subset of a scan with scan
    lines, `Detection.sample`): boundary points nearer than the link, 3.5 of those, join the
    hole to the border."""
    points = scanned.points
    detection = tv.detect_holes(points)
    border = points[detection.boundary.mask]
    to_border = tv.knn(border, 1, points)[1][:, 0] if len(border) else np.full(len(points), np.inf)
    spacing = local_spacing(scanned)
    pool = np.flatnonzero(to_border >= radius * spacing + 6 * max(d, detection.boundary.spacing))
    if len(pool) == 0:
        return None
    chosen = rng.choice(pool)
    return points[chosen], float(spacing[chosen])


@settings(max_examples=12, deadline=None)
@given(
    seed=seeds,
    stations=st.sampled_from([1, 2]),
    noise=st.sampled_from([0.0, 0.1, 0.3]),
    radius=st.floats(4, 14),
)
def test_holes_cut_into_a_scan_are_filled_on_the_surface(seed, stations, noise, radius):
    """A hole of 4-14 d cut where the scan is whole (6 d inside its borders): found, filled
    within 0.5 d + 3x the noise of the true surface, and covered (the true surface within the
    scan's own coverage radius, that of 99 % of it uncut, of the output) to 95 % (90 % at 0.3 d
    of noise). A scan's spacing changes with range and incidence (grazing parts of the floor
    are 2-3x sparser than the sphere's front): here d is the spacing around the hole
    (`local_spacing`)."""
    check_cut_hole(seed, stations, noise, radius, 1.0)


@settings(max_examples=8, deadline=None)
@given(
    seed=seeds,
    stations=st.sampled_from([1, 2]),
    noise=st.sampled_from([0.0, 0.1]),
    row_ratio=st.sampled_from([2.0, 3.0]),
    rows=st.floats(4, 5),
)
def test_holes_in_a_scan_with_scan_lines(seed, stations, noise, row_ratio, rows):
    """Rows 2-3 times farther apart than columns: a hole of 4-5 row gaps across is found on an
    even subset and filled as on an even scan (columns half as far apart as the other tests',
    so that the hole is as small a part of the sphere)."""
    check_cut_hole(seed, stations, noise, rows * row_ratio, row_ratio, spacing=0.5)


def check_cut_hole(
    seed: int, stations: int, noise: float, radius: float, row_ratio: float, spacing: float = 1.0
) -> None:
    scanned, scan_d = scan(seed, stations, noise, row_ratio, spacing)
    points = scanned.points
    place = whole_around(scanned, radius, scan_d, np.random.default_rng(seed))
    assert place is not None
    centre, d = place
    kept = shapes.cut(points, centre, radius * d)
    result = tv.fill_holes(kept)
    found = [h for h in result.holes if np.linalg.norm(h.hole.centroid - centre) <= radius * d]
    assert len(found) == 1 and found[0].method != "none", [h.reason for h in found]
    new = result.points[found[0].new_points]
    assert off_surface(new).max() <= 0.5 * d + 3 * noise * scan_d  # the noise is in the scan's d
    fine = scanner.merged_scan(SCENE, STATIONS[:stations], spacing / 4, size=WINDOW).points
    truth = fine[np.linalg.norm(fine - centre, axis=1) <= radius * d]
    ring = fine[np.abs(np.linalg.norm(fine - centre, axis=1) - (radius + 5) * d) <= 3 * d]
    reach = max(d, float(np.quantile(tv.knn(points, 1, ring)[1][:, 0], 0.99)))
    covered = np.mean(tv.knn(np.vstack([kept, new]), 1, truth)[1][:, 0] <= reach)
    # At 0.3 d of noise a 13 d hole on the sphere (a cap of 34°) is covered to 94 % (seed 4096).
    assert covered >= (0.95 if noise < 0.3 else 0.9)
    no_curtain(result, d)


def torus(major: float, minor: float, rng: np.random.Generator) -> np.ndarray:
    """Points about 1 apart on a torus: uniform by area, thinned to none within 0.9 of another."""
    area = 4 * np.pi**2 * major * minor
    count = int(6 * area)
    around, tube = rng.uniform(0, 2 * np.pi, count), rng.uniform(0, 2 * np.pi, count)
    keep = rng.uniform(0, major + minor, count) <= major + minor * np.cos(tube)  # area element
    around, tube = around[keep], tube[keep]
    ring = major + minor * np.cos(tube)
    points = np.column_stack([ring * np.cos(around), ring * np.sin(around), minor * np.sin(tube)])
    return points[spaced_subset(points, 0.9)]


@settings(max_examples=10, deadline=None)
@given(seed=seeds, radius=st.floats(10, 30), share=st.floats(0.3, 0.6))
def test_curved_surfaces_have_no_featured_holes(seed, radius, share):
    """A sphere of radius 10-30 d and a torus whose tube is that radius, with a hole of 0.3-0.6
    of the radius: curvature is no crease, so the hole is one smooth face."""
    rng = np.random.default_rng(seed)
    for points in (shapes.sphere(radius, 1.0)[0], torus(3 * radius, radius, rng)):
        centre = points[np.argmax(points[:, 0])]
        holes = tv.find_holes(shapes.cut(points, centre, share * radius * tv.spacing(points)))
        assert len(holes) == 1 and not holes[0].featured


def near_the_border(scanned: scanner.Scan, radius: float, d: float, rng: np.random.Generator) -> np.ndarray:
    """A point whose ball of `radius` d keeps 4 d, and no more than 4.5 d, from the scan's
    borders and shadows."""
    points = scanned.points
    border = points[tv.detect_holes(points).boundary.mask]
    to_border = tv.knn(border, 1, points)[1][:, 0] - radius * d
    return points[rng.choice(np.flatnonzero((to_border >= 4 * d) & (to_border <= 4.5 * d)))]


def test_holes_two_rows_from_the_border_of_a_scan_with_scan_lines():
    """Rows 2 d apart and a hole's rim 4 d (two rows) from the scan's border or a shadow: the
    links join the rim to the border across the strip, and the walk along the border passes
    the rim by; walked apart (docs/method.md §5), such holes are found and filled within
    0.5 d + 3x the noise (0.1 d) of the true surface. One view, holes of 8 and 14 d, seeds 0-7:
    16 holes, all found; at 50 random seeds and radii, 49."""
    found_and_filled = 0
    for seed in range(8):
        scanned, d = scan(seed, 1, 0.1, row_ratio=2.0)
        for radius in (8.0, 14.0):
            centre = near_the_border(scanned, radius, d, np.random.default_rng([seed, int(radius)]))
            kept = shapes.cut(scanned.points, centre, radius * d)
            result = tv.fill_holes(kept)
            found = [h for h in result.holes if np.linalg.norm(h.hole.centroid - centre) <= radius * d]
            if len(found) == 1 and found[0].method != "none":
                found_and_filled += 1
                assert off_surface(result.points[found[0].new_points]).max() <= 0.8 * d
            no_curtain(result, d)
    assert found_and_filled >= 15
