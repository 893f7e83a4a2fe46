"""Hole filling on analytic shapes: errors in units of d against the true surface, coverage,
density, sharp edges and corners, and what must never happen (moved input, points elsewhere)."""

import threading

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import motion, offsets, seeds
from tvfill_rs import _core, pipeline
from tvfill_rs._geometry import tangent_axes
from tvfill_rs.curves import face_intersection, straight_run
from tvfill_rs.subholes import by_face, faces_apart, trimmed_faces
from tvfill_rs.surface import quadric_height


def filled(points, removed, seed=0, offset=0.0, **options):
    """Fill `points` moved by `motion(seed, offset)`; return the result, the new points moved
    back to the shape's own frame, and the spacing."""
    rotation, translation = motion(seed, offset)
    result = tv.fill_holes(points @ rotation.T + translation, **options)
    np.testing.assert_array_equal(result.points[: len(points)], points @ rotation.T + translation)
    new = (result.new_points - translation) @ rotation
    return result, new, result.field.spacing


def covered(points_kept, new, removed, d):
    outputs = np.vstack([points_kept, new])
    return np.mean(tv.knn(outputs, 1, removed)[1][:, 0] <= d)


def check_quality(kept, new, removed, d, truth):
    """Coverage of the hole's true surface (`truth`: the surface sampled 4x finer, inside the
    cut), density against the points removed, and no new point away from the hole."""
    assert covered(kept, new, truth, d) >= 0.97
    assert 0.7 <= len(new) / len(removed) <= 1.5
    assert tv.knn(truth, 1, new)[1][:, 0].max() <= 2 * d


def check_random_quality(result, kept, new, truth, centre, radius):
    """`check_quality` for a random sampling with one point per unit area (lengths in units).
    Its own gaps that open onto the hole (a few units wide) are filled with it (measured: new
    points up to 5 from the cut), so the density is measured inside the cut, 1.5 from its edge
    (against the sampling's density: a count of random points that few is too noisy to compare
    with), and new points must lie in gaps of the sampling (0.5 from every input point) within
    the hole as found."""
    assert covered(kept, new, truth, 1.0) >= 0.97
    within = radius - 1.5  # the area within this distance of a point of a sphere or plane: π within²
    assert 0.7 <= len(inside(new, centre, within)) / (np.pi * within**2) <= 1.5
    assert tv.knn(kept, 1, new)[1][:, 0].min() >= 0.5
    hole = next(h.hole for h in result.holes if h.hole.kind != "unclosed")
    assert np.linalg.norm(result.new_points - hole.centroid, axis=1).max() <= hole.radius + 1.0


def inside(points, centre, radius):
    return points[np.linalg.norm(points - np.asarray(centre), axis=1) <= radius]


def noisy(points, normals, seed, noise):
    rng = np.random.default_rng(seed + 1)
    return points + normals * rng.uniform(-noise, noise, (len(points), 1))


@given(seed=seeds, radius=st.floats(3, 8), gap=st.floats(5, 8), offset=offsets)
def test_a_hole_under_another_sheet_is_filled_from_its_own(seed, radius, gap, offset):
    """A second sheet within the fill's reach across the air (a thin part's far side, an
    overhang): the fill takes its surface from the points linked to the rim, not from both.
    Filled from both, a hole of radius 6 d under a sheet 4-6 d away gets no point or goes
    3.4 d off. (At 4 d, a corner of the upper sheet, whose 16 neighbours reach the lower one,
    can be taken for a 4-point notch: seed 0.)"""
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(48.0, 1.0, rng)
    kept, removed = shapes.cut(plane, [0, 0, 0], radius), plane[np.linalg.norm(plane, axis=1) <= radius]
    upper = shapes.plane(32.0, 1.0, rng)[0] + [0, 0, gap]  # its border well inside the other's
    result, new, d = filled(np.vstack([kept, upper]), removed, seed, offset)
    assert len(result.holes) == 1
    assert np.abs(new[:, 2]).max() <= 1e-6 * d
    truth = inside(shapes.plane(40.0, 0.25, rng)[0], [0, 0, 0], radius)
    check_quality(kept, new, removed, d, truth)


@given(seed=seeds, radius=st.floats(3, 8), cx=st.floats(-5, 5), cy=st.floats(-5, 5), offset=offsets)
def test_plane_is_exact(seed, radius, cx, cy, offset):
    plane, _ = shapes.plane(40.0, 1.0, np.random.default_rng(seed))
    centre = [cx, cy, 0.0]
    kept, removed = shapes.cut(plane, centre, radius), plane[np.linalg.norm(plane - centre, axis=1) <= radius]
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1
    assert np.abs(new[:, 2]).max() <= 1e-6 * d
    truth = inside(shapes.plane(40.0, 0.25, np.random.default_rng(seed))[0], centre, radius)
    check_quality(kept, new, removed, d, truth)


@given(seed=seeds, radius=st.floats(6, 15), cx=st.floats(-5, 5), cy=st.floats(-5, 5), offset=offsets)
def test_randomly_sampled_plane_is_filled_as_densely_as_it_is_sampled(seed, radius, cx, cy, offset):
    # One point per unit area at random (d about 0.5): lengths here are in units of the square
    # root of the area per point, which an even sampling's d is about 0.9 of.
    rng = np.random.default_rng(seed)
    plane = shapes.random_plane(60.0, rng)
    centre = [cx, cy, 0.0]
    kept, removed = shapes.cut(plane, centre, radius), inside(plane, centre, radius)
    result, new, _ = filled(kept, removed, seed, offset)
    # About one random plane in 140 has a gap in its ragged border read as a notch (hypothesis
    # found seeds 67108863 and 1651; README, Limits): an unclosed hole, left unfilled.
    assert [h.hole.kind for h in result.holes if h.hole.kind != "unclosed"] == ["closed"]
    assert all(len(h.new_points) == 0 for h in result.holes if h.hole.kind == "unclosed")
    assert result.detection.sample is not None
    assert np.abs(new[:, 2]).max() <= 1e-6
    truth = np.column_stack([rng.uniform(-radius, radius, (4000, 2)), np.zeros(4000)]) + centre
    check_random_quality(result, kept, new, inside(truth, centre, radius), centre, radius)


@given(seed=seeds, radius=st.floats(6, 12), big=st.floats(30, 40))
def test_randomly_sampled_sphere(seed, radius, big):
    rng = np.random.default_rng(seed)
    sphere = shapes.random_sphere(big, rng)
    pole = [0.0, 0.0, big]
    kept, removed = shapes.cut(sphere, pole, radius), inside(sphere, pole, radius)
    result, new, _ = filled(kept, removed)
    error = np.abs(np.linalg.norm(new, axis=1) - big)
    assert len(result.holes) == 1 and error.max() <= 0.15 and error.mean() <= 0.05
    truth = shapes.random_sphere(big, rng)
    check_random_quality(result, kept, new, inside(truth, pole, radius), pole, radius)


@pytest.mark.parametrize("seed", [0, 1])
def test_randomly_sampled_cube_edge_hole(seed):
    # The edge is found on the even subset (no point lies on it): measured 0.000 d off the faces
    # on 3 such holes of radius 3.9-4.5 subset spacings.
    rng = np.random.default_rng(seed)
    size, centre = 60.0, np.array([30.0, 0.0, 0.0])
    cube = shapes.random_cube_surface(size, rng)
    result = tv.fill_holes(shapes.cut(cube, centre, rng.uniform(6, 9)))
    d = result.detection.boundary.spacing
    assert [(h.hole.kind, len(h.hole.feature_ends)) for h in result.holes] == [("closed", 2)]
    new = result.new_points
    off_faces = np.minimum(np.abs(new[:, 1]), np.abs(new[:, 2]))  # the faces y = 0 and z = 0
    assert len(new) and off_faces.max() <= 0.2 * d and np.all(new[:, 1:] >= -0.2 * d)


@given(
    seed=seeds, radius=st.floats(3, 8), twice=st.sampled_from([1.0, 0.5]), jitter=st.sampled_from([0.0, 1e-3])
)
@example(seed=86, radius=5.0625, twice=1.0, jitter=0.0)  # the rim read as two open chains
def test_duplicated_points_change_nothing_but_the_density(seed, radius, twice, jitter):
    """Merged scans repeat points (all or some, exactly or nearly): still one hole, filled on
    the plane, at the density around it (exact copies count once)."""
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(40.0, 1.0, rng)
    kept, removed = shapes.cut(plane, [0.0, 0.0, 0.0], radius), inside(plane, [0.0, 0.0, 0.0], radius)
    again = kept[rng.random(len(kept)) < twice]
    doubled = np.vstack([kept, again + rng.normal(0, jitter, again.shape)])
    result, new, d = filled(doubled, removed, seed)
    assert len(result.holes) == 1
    assert np.abs(new[:, 2]).max() <= max(1e-6, 4 * jitter) * d
    assert d == pytest.approx(tv.spacing(kept), rel=0.01)
    truth = inside(shapes.plane(40.0, 0.25, np.random.default_rng(seed))[0], [0.0, 0.0, 0.0], radius)
    assert covered(doubled, new, truth, d) >= 0.97
    density = len(np.unique(doubled, axis=0)) / len(kept)
    assert 0.7 <= len(new) / (len(removed) * density) <= 1.5  # the density around it


@given(seed=seeds, radius=st.floats(3, 8), offset=offsets)
def test_stray_points_do_not_bend_the_fill(seed, radius, offset):
    """0.5 % of the points stray 0.5-5 units off the plane (none over the hole): one that joins
    a hole's rim, unless set aside, makes the fill grow 6-7 d off the plane."""
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(50.0, 1.0, rng)
    centre = [rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0]
    kept, removed = shapes.cut(plane, centre, radius), plane[np.linalg.norm(plane - centre, axis=1) <= radius]
    stray = np.column_stack(
        [
            rng.uniform(-24, 24, (len(kept) // 200, 2)),
            rng.uniform(0.5, 5, len(kept) // 200) * rng.choice([-1, 1], len(kept) // 200),
        ]
    )
    stray = stray[np.linalg.norm(stray[:, :2] - centre[:2], axis=1) > radius]  # none over the hole itself
    result, new, d = filled(np.vstack([kept, stray]), removed, seed, offset)
    assert len(result.holes) == 1
    assert np.abs(new[:, 2]).max() <= 1e-6 * d
    truth = inside(shapes.plane(50.0, 0.25, np.random.default_rng(seed))[0], centre, radius)
    check_quality(kept, new, removed, d, truth)


@given(seed=seeds, radius=st.floats(3, 8), big=st.floats(20, 30), noise=st.floats(0, 0.01), offset=offsets)
def test_sphere(seed, radius, big, noise, offset):
    sphere, normals = shapes.sphere(big, 1.0)
    sphere = noisy(sphere, normals, seed, noise * 0.93)
    centre = sphere[np.random.default_rng(seed).integers(len(sphere))]
    kept, removed = (
        shapes.cut(sphere, centre, radius),
        sphere[np.linalg.norm(sphere - centre, axis=1) <= radius],
    )
    _, new, d = filled(kept, removed, seed, offset)
    error = np.abs(np.linalg.norm(new, axis=1) - big) / d
    assert error.max() <= 0.15 and error.mean() <= 0.05
    check_quality(kept, new, removed, d, inside(shapes.sphere(big, 0.25)[0], centre, radius))


@given(seed=seeds, radius=st.floats(3, 8), big=st.floats(15, 25), noise=st.floats(0, 0.01), offset=offsets)
def test_cylinder(seed, radius, big, noise, offset):
    cylinder, normals = shapes.cylinder(big, 50.0, 1.0, np.random.default_rng(seed))
    cylinder = noisy(cylinder, normals, seed, noise * 0.93)
    centre = np.array([big, 0.0, 0.0])
    kept, removed = (
        shapes.cut(cylinder, centre, radius),
        cylinder[np.linalg.norm(cylinder - centre, axis=1) <= radius],
    )
    _, new, d = filled(kept, removed, seed, offset)
    error = np.abs(np.linalg.norm(new[:, :2], axis=1) - big) / d
    assert error.max() <= 0.15 and error.mean() <= 0.05
    fine = shapes.cylinder(big, 50.0, 0.25, np.random.default_rng(seed))[0]
    check_quality(kept, new, removed, d, inside(fine, centre, radius))


@settings(max_examples=10)
@given(seed=seeds, radius=st.floats(8, 20), shape=st.sampled_from(["plane", "sphere", "cylinder"]))
def test_large_holes_fill_to_the_centre(seed, radius, shape):
    rng = np.random.default_rng(seed)
    if shape == "plane":
        sample = lambda h: shapes.plane(70.0, h, rng)[0]  # noqa: E731
        centre, surface = np.zeros(3), lambda q: np.abs(q[:, 2])
    elif shape == "sphere":
        sample = lambda h: shapes.sphere(25.0, h)[0]  # noqa: E731
        centre, surface = np.array([0, 0, 25.0]), lambda q: np.abs(np.linalg.norm(q, axis=1) - 25)
    else:
        sample = lambda h: shapes.cylinder(15.0, 80.0, h, rng)[0]  # noqa: E731
        centre, surface = np.array([15.0, 0, 0]), lambda q: np.abs(np.linalg.norm(q[:, :2], axis=1) - 15)
    points = sample(1.0)
    kept, removed = (
        shapes.cut(points, centre, radius),
        points[np.linalg.norm(points - centre, axis=1) <= radius],
    )
    _, new, d = filled(kept, removed, seed)
    assert surface(new).max() <= 0.5 * d
    middle = removed[np.argmin(np.linalg.norm(removed - centre, axis=1))]
    assert tv.knn(new, 1, middle[None])[1][0, 0] <= d  # covered to the centre
    check_quality(kept, new, removed, d, inside(sample(0.25), centre, radius))


def on_faces_error(points, faces):
    """Distance to the nearest of the half-planes (origin on the edge, normal, in-plane direction)."""
    best = np.full(len(points), np.inf)
    for normal, inward in faces:
        height = np.abs(points @ normal)
        beyond = np.minimum(points @ inward, 0.0)  # past the edge line: distance to the line
        best = np.minimum(best, np.hypot(height, beyond))
    return best


# From 2.75 (3 d; the lattice's d is 0.915). Rim points up to 2.5 d from an edge get the
# threshold relief (their neighbourhoods fold onto the other face): with the relief on the
# edge's band only, 8 of 100 holes of radius 3.0 are missed; with it, 0 of 30 at 2.75-3.2 and
# 0 of 40 at 2.75-8.
@given(
    seed=seeds,
    radius=st.floats(2.75, 8),
    angle=st.sampled_from([90.0, 120.0]),
    shift=st.floats(-5, 5),
    offset=offsets,
    noise=st.floats(0, 0.01),
)
def test_hole_across_a_sharp_edge(seed, radius, angle, shift, offset, noise):
    points, _, _ = shapes.wedge(50.0, 1.0, np.random.default_rng(seed), angle_deg=angle)
    theta = np.radians(angle)
    faces = [
        (np.array([0, 0, 1.0]), np.array([0, 1.0, 0])),
        (np.array([0, -np.sin(theta), np.cos(theta)]), np.array([0, np.cos(theta), np.sin(theta)])),
    ]
    points = points + np.random.default_rng(seed + 1).uniform(-noise, noise, points.shape) * 0.93
    centre = np.array([shift, 0.0, 0.0])
    kept, removed = (
        shapes.cut(points, centre, radius),
        points[np.linalg.norm(points - centre, axis=1) <= radius],
    )
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1 and result.holes[0].hole.featured
    edge = new[np.isin(np.flatnonzero(result.is_filled), result.holes[0].feature_points)]
    assert len(edge) >= 2 * radius - 3
    assert np.linalg.norm(edge[:, 1:], axis=1).max() <= 0.1 * d  # on the edge line (the x axis)
    assert on_faces_error(new, faces).max() <= 0.2 * d  # no rounding
    fine = shapes.wedge(50.0, 0.25, np.random.default_rng(seed), angle_deg=angle)[0]
    check_quality(kept, new, removed, d, inside(fine, centre, radius))


def box_face_error(points, sizes):
    """Distance to the nearest face plane of the box [0, sizes] (points near its surface)."""
    return np.min(np.minimum(np.abs(points), np.abs(points - np.asarray(sizes))), axis=1)


# From 2.85 (3.1 d; the lattice's d is 0.915): 0 of 40 seeds fail at 2.85-3.3. At exactly
# 2.75 (3.0 d) 1 of 30 does (its corner 1.6 d off): a corner hole of 3 d has about 12 rim
# points on three faces, every one beside an edge. The relief of the threshold within 2.5 d of
# an edge or corner, walks again from other starts, and loops closed with weak points are what
# keep holes of 3.0-3.6 whole.
@given(seed=seeds, radius=st.floats(2.85, 8), offset=offsets)
@example(seed=11264, radius=2.875, offset=0.0)  # a rim point off the edge where it left: 0.86 d off a face
@example(seed=1305, radius=2.85, offset=0.0)  # a face's void guess stuck short of its void: 95.8 % covered
def test_hole_at_a_cube_corner(seed, radius, offset):
    cube = shapes.cube(30.0, 1.0, np.random.default_rng(seed))
    centre = np.array([30.0, 30, 30])
    kept, removed = shapes.cut(cube, centre, radius), cube[np.linalg.norm(cube - centre, axis=1) <= radius]
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1 and len(result.holes[0].hole.feature_ends) == 3
    assert tv.knn(new, 1, centre[None])[1][0, 0] <= 0.25 * d  # the corner is rebuilt
    assert box_face_error(new, (30.0, 30.0, 30.0)).max() <= 0.3 * d
    check_quality(
        kept, new, removed, d, inside(shapes.cube(30.0, 0.25, np.random.default_rng(seed)), centre, radius)
    )


@given(seed=seeds, radius=st.floats(4, 7), gap=st.floats(1.5, 6), offset=offsets)
@example(seed=3, radius=5.89, gap=5.0, offset=0.0)  # the short edge to the corner misled an end's line
def test_hole_across_an_edge_beside_a_corner(seed, radius, gap, offset):
    """A hole across a cube's edge whose rim passes `gap` from a corner: the third face there
    lies within the voting reach of the rim but borders no part of the hole, and must not
    shape a face's fill: if the third face's points vote for the face their nearest rim point
    is on, holes go 0.04-0.43 d off, and an end taken from the three edge points between the
    corner and the rim 1.03 d."""
    cube = shapes.cube(30.0, 1.0, np.random.default_rng(seed))
    centre = np.array([radius + gap, 0.0, 30.0])  # on the edge y = 0, z = 30, beside the corner at x = 0
    kept, removed = shapes.cut(cube, centre, radius), cube[np.linalg.norm(cube - centre, axis=1) <= radius]
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1 and result.holes[0].hole.featured
    assert box_face_error(new, (30.0, 30.0, 30.0)).max() <= 0.2 * d
    check_quality(
        kept, new, removed, d, inside(shapes.cube(30.0, 0.25, np.random.default_rng(seed)), centre, radius)
    )


# Slabs from 8 d (80 of 80 random cases at 8-10 d pass; at 5-8 d 2 of 20 fail, at 5.0 and
# 5.2 d, where the two edges of the narrow face, under 2σ apart, blur into one set or none).
@given(seed=seeds, width=st.floats(8, 10), shift=st.floats(0, 0.5), extra=st.floats(1.5, 4), offset=offsets)
@example(seed=94511422, width=9.375, shift=0.3125, extra=3.0, offset=0.0)  # an edge set drifting to the rim
@example(seed=412219, width=8.0, shift=0.3125, extra=3.0, offset=0.0)  # its end 2.3 d off the faces' line
@example(seed=235653396, width=8.626, shift=0.288, extra=3.929, offset=0.0)  # four faces: more than a disc
def test_hole_across_two_corners(seed, width, shift, extra, offset):
    """A hole around the short edge of a slab: both its corners and all four edges leaving
    them rebuilt (Fandisk's hole V is such a hole)."""
    sizes = (30.0, width, 30.0)
    box = shapes.box(sizes, 1.0, np.random.default_rng(seed))
    corners = np.array([[30.0, 0, 30], [30.0, width, 30]])
    centre = np.array([30.0, shift * width, 30])
    radius = (1 - shift) * width + extra  # both corners inside, by at least 1.5 d
    kept, removed = shapes.cut(box, centre, radius), box[np.linalg.norm(box - centre, axis=1) <= radius]
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1 and len(result.holes[0].hole.feature_ends) == 4
    assert tv.knn(new, 1, corners)[1][:, 0].max() <= 0.25 * d  # both corners rebuilt
    assert box_face_error(new, sizes).max() <= 0.3 * d
    fine = shapes.box(sizes, 0.25, np.random.default_rng(seed))
    check_quality(kept, new, removed, d, inside(fine, centre, radius))


# Plates from 6 d thick (80 of 80 random cases at 6-10 d pass; at 4-6 d, about 2σ, 18 of 30
# fail: the two edges blur into one set and the hole is filled as one face). The hole reaches
# at least 2 d past the far edge: at 1.5 d, on 6 d plates, 1 of 24 far edges is rebuilt 0.33 d
# off its line (its stretch in the hole is short and its side face has few points).
@given(seed=seeds, width=st.floats(6, 10), shift=st.floats(0, 1), extra=st.floats(2, 4), offset=offsets)
@example(seed=37657, width=6.25, shift=0.5, extra=2.5, offset=0.0)  # each edge's ring holds the other's blend
def test_hole_bitten_out_of_a_plate_edge(seed, width, shift, extra, offset):
    """A hole across the rim of a thin plate, onto both its sides: found (its rim folds onto
    itself in the plane of its normals), both edges rebuilt on their lines, no rounding."""
    sizes = (40.0, width, 60.0)  # long enough that the hole's edges meet no corner of the plate
    plate = shapes.box(sizes, 1.0, np.random.default_rng(seed))
    centre = np.array([40.0, shift * width, 30])
    radius = max(shift, 1 - shift) * width + extra  # across both edges of the rim
    kept, removed = shapes.cut(plate, centre, radius), plate[np.linalg.norm(plate - centre, axis=1) <= radius]
    result, new, d = filled(kept, removed, seed, offset)
    assert len(result.holes) == 1 and len(result.holes[0].hole.feature_ends) == 4
    edge = new[np.isin(np.flatnonzero(result.is_filled), result.holes[0].feature_points)]
    off_edges = np.minimum(
        np.hypot(edge[:, 0] - 40, edge[:, 1]), np.hypot(edge[:, 0] - 40, edge[:, 1] - width)
    )
    assert len(edge) >= 4 and off_edges.max() <= 0.1 * d  # on the two edge lines
    assert box_face_error(new, sizes).max() <= 0.2 * d  # no rounding
    fine = shapes.box(sizes, 0.25, np.random.default_rng(seed))
    check_quality(kept, new, removed, d, inside(fine, centre, radius))


def test_island_hole_is_filled_around_its_island():
    plane, _ = shapes.plane(60.0, 1.0, np.random.default_rng(0))
    ring, island = shapes.cut(plane, [0, 0, 0], 12), plane[np.linalg.norm(plane, axis=1) < 5]
    points = np.vstack([ring, island])
    removed = plane[(np.linalg.norm(plane, axis=1) <= 12) & (np.linalg.norm(plane, axis=1) >= 5)]
    result, new, d = filled(points, removed)
    assert [h.hole.kind for h in result.holes] == ["island"]
    assert np.abs(new[:, 2]).max() <= 1e-9
    fine, _ = shapes.plane(60.0, 0.25, np.random.default_rng(0))
    truth = fine[(np.linalg.norm(fine, axis=1) <= 12) & (np.linalg.norm(fine, axis=1) >= 5)]
    check_quality(points, new, removed, d, truth)


def test_unclosed_holes_only_on_request():
    plane, _ = shapes.plane(60.0, 1.0, np.random.default_rng(0))
    notch = shapes.cut(plane, [30, 5, 0], 6)
    assert tv.fill_holes(notch).is_filled.sum() == 0
    result = tv.fill_holes(notch, fill_unclosed=True)
    new = result.new_points
    assert len(new) > 30 and np.abs(new[:, 2]).max() <= 1e-9
    assert new[:, 0].max() <= 30.5  # not filled outwards, past the border


def test_no_hole_no_new_point_and_input_kept():
    rng = np.random.default_rng(0)
    for points in [shapes.sphere(15.0, 1.0)[0], shapes.cube(20.0, 1.0, rng), shapes.plane(30.0, 1.0, rng)[0]]:
        result = tv.fill_holes(points)
        assert not result.is_filled.any()
        np.testing.assert_array_equal(result.points, points)
        assert np.all(result.confidence == 1)


def test_result_fields_and_limits():
    plane, _ = shapes.plane(50.0, 1.0, np.random.default_rng(2))
    points = shapes.cut(shapes.cut(plane, [-10, 0, 0], 4), [10, 0, 0], 8)
    result = tv.fill_holes(points)
    n = len(points)
    assert result.points.shape == result.normals.shape and len(result.confidence) == len(result.points)
    assert np.allclose(np.linalg.norm(result.normals, axis=1), 1)
    # Confidence: the votes' stick strength (near 1 on a plane) times exp(-δ / 10 d), δ the
    # distance to the nearest input point.
    d = tv.spacing(points)
    fading = np.exp(-tv.knn(points, 1, result.points[n:])[1][:, 0] / (10 * d))
    assert np.all((result.confidence[n:] > 0.85 * fading) & (result.confidence[n:] <= fading + 1e-12))
    assert sorted(len(h.new_points) > 0 for h in result.holes) == [True, True]
    assert np.array_equal(
        np.sort(np.concatenate([h.new_points for h in result.holes])), np.arange(n, len(result.points))
    )
    small_only = tv.fill_holes(points, max_hole_radius=6.0)
    assert sorted(len(h.new_points) > 0 for h in small_only.holes) == [False, True]


def three_holed_plane():
    """A plane with three holes (of radius 6, 4 and 5), for the tests of holes filled side by side."""
    plane, _ = shapes.plane(40.0, 1.0, np.random.default_rng(4))
    return shapes.cut(shapes.cut(shapes.cut(plane, [-9, 1, 0], 6), [8, -6, 0], 4), [6, 10, 0], 5)


def test_same_result_on_one_and_two_threads():
    points = three_holed_plane()  # two threads fill two of its holes side by side
    one, two = tv.fill_holes(points, workers=1), tv.fill_holes(points, workers=2)
    assert len(one.holes) == 3 and all(len(h.new_points) for h in one.holes)
    np.testing.assert_array_equal(one.points, two.points)
    np.testing.assert_array_equal(one.normals, two.normals)


def test_the_stages_by_hand_give_the_pipeline_s_points():
    # One Cloud through vote, detect_holes and fill_hole, hole by hole: fill_holes' new points.
    points = three_holed_plane()
    cloud = tv.Cloud.of(points)
    detection = tv.detect_holes(cloud, tv.vote(cloud, stick_field=True))
    whole = tv.fill_holes(points)
    assert len(detection.holes) == 3
    for hole, filled in zip(detection.holes, whole.holes):
        one = tv.fill_hole(cloud, hole, detection)
        assert len(one) > 0 and not one.on_feature.any()
        np.testing.assert_array_equal(one.points, whole.points[filled.new_points])
        np.testing.assert_array_equal(one.confidence, whole.confidence[filled.new_points])
        assert np.abs(one.points[:, 2]).max() < 1e-9 and np.allclose(np.abs(one.normals[:, 2]), 1)


def test_the_same_threads_fill_the_holes_of_every_call(monkeypatch):
    # Threads that call the Rust core keep a small pool there: fresh threads per call leaked it.
    points = three_holed_plane()
    real, threads = pipeline.fill_hole, []

    def recording(*args, **kwargs):
        threads.append(threading.current_thread())  # kept alive, so never confused with a new one
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "fill_hole", recording)
    tv.fill_holes(points, workers=2)
    first = set(threads)
    threads.clear()
    tv.fill_holes(points, workers=2)
    assert set(threads) <= first and threading.main_thread() not in first
    threads.clear()
    tv.fill_holes(points, workers=1)
    assert set(threads) == {threading.current_thread()}


def test_an_error_filling_one_hole_reaches_the_caller(monkeypatch):
    points = three_holed_plane()
    real = pipeline.fill_hole
    calls = []

    def failing_on_the_second(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("second hole failed")
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "fill_hole", failing_on_the_second)
    with pytest.raises(RuntimeError, match="second hole failed"):
        tv.fill_holes(points, workers=2)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: tv.fill_holes(np.zeros((0, 3))), "empty"),
        (lambda: tv.fill_holes(np.full((50, 3), np.inf)), "infinite"),
        (lambda: tv.fill_holes(np.zeros((50, 3)), sigma=-1), "sigma"),
        (lambda: tv.fill_holes(np.random.default_rng(0).random((50, 3)), normals=np.ones((3, 3))), "normals"),
        (
            lambda: tv.fill_holes(np.random.default_rng(0).random((50, 3)), max_hole_radius=0),
            "max_hole_radius",
        ),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def numpy_quadric_height(guess, search, voters, strength, d):
    """The weighted quadric fit of `fill._quadric_height`, written in numpy (the reference)."""
    neighbours, distances = tv.knn(voters, min(64, len(voters)), guess)
    u, v = tangent_axes(search, np.array([1.0, 0, 0]), np.array([0.0, 1, 0]))  # any frame
    offsets = voters[neighbours] - guess[:, None, :]
    a, b, h = (np.einsum("mkj,mj->mk", offsets, axis) / d for axis in (u, v, search))
    weight = np.exp(-((distances / (3 * d)) ** 2)) * strength[neighbours]
    basis = np.stack([np.ones_like(a), a, b, a * a, a * b, b * b], axis=2)
    matrix = np.einsum("mki,mk,mkj->mij", basis, weight, basis)
    right = np.einsum("mki,mk,mk->mi", basis, weight, h)
    height = np.linalg.solve(matrix, right[..., None])[:, 0, 0]
    return guess + (height * d)[:, None] * search


@given(seed=seeds, curvature=st.floats(-0.05, 0.05), noise=st.floats(0, 0.01), offset=offsets)
def test_quadric_fit_in_rust_equals_numpy(seed, curvature, noise, offset):
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-8, 8, (300, 2))
    surface = np.column_stack(
        [uv, curvature * (uv[:, 0] ** 2 - 0.5 * uv[:, 0] * uv[:, 1]) + rng.normal(0, noise, 300)]
    )
    rotation, translation = motion(seed, offset)
    voters = surface @ rotation.T + translation
    guess = voters[:40] + rotation[:, 2] * rng.uniform(-1, 1, (40, 1))
    search = np.tile(rotation[:, 2], (40, 1))
    strength = rng.uniform(0.2, 1.0, 300)
    ours = quadric_height(guess, search, _core.Cloud(voters), strength, 1.0)
    np.testing.assert_allclose(
        ours - guess, numpy_quadric_height(guess, search, voters, strength, 1.0) - guess, atol=1e-9
    )


def test_an_edge_end_line_follows_the_edge_before_it_steps_aside():
    # A thin edge along x for two points, then a row beside it 1.1 spacings off (Fandisk's
    # vertex cloud at hole V): the line is the edge's, not one tilted through both rows.
    edge = np.array([[0.0, 0, 0], [1.1, 0, 0], [2.2, 1.1, 0], [3.3, 1.1, 0], [4.4, 1.1, 0], [5.5, 1.1, 0]])
    centre, direction = straight_run(edge, 1.0)
    assert abs(direction[0]) > 1 - 1e-12 and abs(centre[1]) < 1e-12
    # A ragged band (zig-zag of a spacing, as an edge on a random sampling's subset is) is
    # fitted as a whole: the first two points alone would give 42°.
    band = np.array([[0.0, 0, 0], [1.1, 1.0, 0], [2.2, 0, 0], [3.3, 1.0, 0], [4.4, 0, 0], [5.5, 1.0, 0]])
    assert abs(straight_run(band, 1.0)[1][0]) > np.cos(np.radians(10.0))


def test_faces_that_are_no_planes_give_no_edge_line():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-4, 4, 200), rng.uniform(0, 4, 200)
    lower = np.arange(200) < 100
    points = np.column_stack([u, v, np.where(lower, 0.0, v)])  # z = 0 and z = y: they meet along x
    normals = np.where(lower[:, None], [0.0, 0, 1], [0.0, -1 / np.sqrt(2), 1 / np.sqrt(2)])
    origin, direction = face_intersection(points, normals, np.zeros(3), 1.0)
    assert abs(direction[0]) > 1 - 1e-9 and np.linalg.norm(origin) < 1e-9
    # One face bent into a cylinder of radius 8 spacings, 0.31 of a spacing rms off its plane.
    points[lower, 2] = 8 - np.sqrt(64 - u[lower] ** 2)
    assert face_intersection(points, normals, np.zeros(3), 1.0) is None


@pytest.mark.parametrize("convex", [True, False])
def test_faces_filled_across_a_hole_are_trimmed_where_they_meet(convex):
    # The fallback for edges that cannot be rebuilt: the plane z = 0 (its points on one side
    # of the edge along y) and the plane x = 0, each "filled" across the whole hole; each keeps
    # its own side of the other, whether the edge is convex or concave.
    side = -1.0 if convex else 1.0
    a, b = np.mgrid[-4:4.1:1.0, -4:4.1:1.0].reshape(2, -1)
    far = np.abs(a) >= 4  # the rows at ±4 stand for the faces' points outside the hole
    top = np.column_stack([a, b, 0 * a])  # z = 0
    wall = np.column_stack([0 * a, b, a])  # x = 0
    top_seeds, wall_seeds = top[far & (a * side > 0)], wall[far & (a * side > 0)]
    faces = [
        (top_seeds, np.tile([0.0, 0, 1], (len(top_seeds), 1))),
        (wall_seeds, np.tile([1.0, 0, 0], (len(wall_seeds), 1))),
    ]
    fills = [(top, np.tile([0.0, 0, 1], (len(top), 1))), (wall, np.tile([1.0, 0, 0], (len(wall), 1)))]
    results = [
        (points, normals, np.ones(len(points)), np.zeros(len(points), bool)) for points, normals in fills
    ]
    (top_kept, *_), (wall_kept, *_) = trimmed_faces(results, faces, 1.0)
    # Each keeps what lies on its own side of the other (to 0.3 of a step), and all of it.
    assert np.all(top_kept[:, 0] * side >= -0.3) and np.all(wall_kept[:, 2] * side >= -0.3)
    assert np.count_nonzero(top_kept[:, 0] * side > 0) == np.count_nonzero(top[:, 0] * side > 0)
    assert np.count_nonzero(wall_kept[:, 2] * side > 0.5) == np.count_nonzero(wall[:, 2] * side > 0.5)
    # Along the edge (x = z = 0) the wall's points give way to the top's.
    assert not np.any(np.all(wall_kept[:, [0, 2]] == 0, axis=1))


def test_a_surface_that_is_no_face_still_trims_and_an_empty_face_is_no_error():
    """A convex edge (top z = 0 for x < 0, wall x = 0 below it) where only the top is filled
    across the hole: the wall's points, a surface that grows no fill (no rim of its own),
    trim the top back to x <= 0; and a face that keeps no point does not make it fail."""
    a, b = np.mgrid[-4:4.1:1.0, -4:4.1:1.0].reshape(2, -1)
    top = np.column_stack([a, b, 0 * a])
    wall = np.column_stack([0 * a, b, a])[a == -4]  # the wall's row below the hole
    top_seeds = top[a == -4]
    wall_surface = (wall, np.tile([1.0, 0, 0], (len(wall), 1)))
    fill = (top, np.tile([0.0, 0, 1], (len(top), 1)), np.ones(len(top)), np.zeros(len(top), bool))
    ((kept, *_),) = trimmed_faces(
        [fill], [(top_seeds, np.tile([0.0, 0, 1], (len(top_seeds), 1)))], 1.0, [wall_surface]
    )
    assert np.all(kept[:, 0] <= 0.3) and np.count_nonzero(kept[:, 0] <= 0) == np.count_nonzero(top[:, 0] <= 0)
    empty = (np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0, bool))
    faces = [wall_surface, (top_seeds, np.tile([0.0, 0, 1], (len(top_seeds), 1)))]
    (nothing, *_), (kept, *_) = trimmed_faces([empty, fill], faces, 1.0)
    assert len(nothing) == 0 and np.all(kept[:, 0] <= 0.3)


def test_a_narrow_face_whose_rim_points_are_all_beside_its_edges_is_a_face():
    """A wall 6 d tall under a top face (edges along z = 0 and z = -6): only its middle row
    lies more than 2 d from an edge, and the rim crosses it only beside the edges. The points
    near the edges join the set of their nearest point beyond 2 d, so the wall has rim
    points and is a face (else the one face found runs on across it, 5.3 d off)."""
    y, z = np.mgrid[0:20.1:1.0, -6:0.1:1.0].reshape(2, -1)
    wall = np.column_stack([0 * y, y, z])
    x, y2 = np.mgrid[-10:-0.9:1.0, 0:20.1:1.0].reshape(2, -1)
    top = np.column_stack([x, y2, 0 * x])
    cloud = np.vstack([wall, top])
    normals = np.vstack([np.tile([1.0, 0, 0], (len(wall), 1)), np.tile([0.0, 0, 1], (len(top), 1))])
    to_edge = np.concatenate([np.minimum(-wall[:, 2], wall[:, 2] + 6), -top[:, 0]])
    on_rim = np.concatenate([(wall[:, 1] == 10) & (wall[:, 2] != -3), (top[:, 1] == 10) & (top[:, 0] <= -3)])
    labels, others = faces_apart(cloud, normals, np.arange(len(cloud)), to_edge > 2, on_rim, 1.0)
    assert labels[len(wall) :].max() == labels[len(wall) :].min() >= 0  # the top: one face
    assert len(set(labels[: len(wall)][wall[:, 2] == -3])) == 1 and labels[0] >= 0  # the wall: another
    assert labels[0] != labels[-1] and others == []


def test_a_face_keeps_only_the_sets_that_face_its_way():
    """Three sets with rim points all labelled face 0: two pieces of the plane z = 0 (5 d
    apart) and a wall at 90° (linked to neither). The pieces stay face 0; the wall, another
    face whose edge was not rebuilt, belongs to none (it faced 90° from the face's largest set)."""

    def grid(xs, ys):
        x, y = np.meshgrid(xs, ys, indexing="ij")
        return x.ravel(), y.ravel()

    x, y = grid(np.arange(-10.0, -1.0), np.arange(0.0, 11.0))
    big = np.column_stack([x, y, 0 * x])
    x, y = grid(np.arange(3.0, 7.0), np.arange(0.0, 11.0))
    piece = np.column_stack([x, y, 0 * x])
    y, z = grid(np.arange(0.0, 11.0), np.arange(-8.0, -3.0))
    wall = np.column_stack([0 * y + 1, y, z])
    cloud = np.vstack([big, piece, wall])
    normals = np.vstack(
        [np.tile([0.0, 0, 1], (len(big) + len(piece), 1)), np.tile([1.0, 0, 0], (len(wall), 1))]
    )
    on_rim = cloud[:, 1] == 5
    labels = by_face(cloud, normals, np.arange(len(cloud)), np.zeros(len(cloud), np.int64), on_rim, 1.0)
    assert np.all(labels[: len(big) + len(piece)] == 0)
    assert np.all(labels[len(big) + len(piece) :] == -1)


def test_the_demo_part_is_filled_on_its_surface():
    # `tvfill demo`: planes, a fillet, a curved edge between a plane and the fillet, a corner.
    # At most 0.15 d (the curved edge), every removed point covered.
    from tvfill_rs import demo

    kept, removed = demo.cut(demo.sample_part())
    result = tv.fill_holes(kept)
    d = result.field.spacing
    assert len(result.holes) == len(demo.HOLES)
    for (name, _, centre, _), gone in zip(demo.HOLES, removed):
        filled = min(result.holes, key=lambda h: np.linalg.norm(h.hole.centroid - np.asarray(centre)))
        new = result.points[filled.new_points]
        assert len(new) and demo.surface_distance(new).max() <= 0.2 * d, name
        assert covered(kept, new, gone, d) >= 0.97, name
