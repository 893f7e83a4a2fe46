"""Hole detection on analytic shapes: boundary points, loops, kinds, featured holes, no false holes."""

import numpy as np
import pytest
from hypothesis import assume, example, given
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import motion, offsets, seeds
from tvfill_rs.holes import classify, detection, loops, sampling


def place(points, seed, offset, noise):
    """Noise of amplitude `noise` (model units) on every coordinate, then `motion(seed, offset)`."""
    rotation, translation = motion(seed, offset)
    noisy = points + np.random.default_rng(seed + 1).uniform(-noise, noise, points.shape)
    return noisy @ rotation.T + translation


def summary(holes):
    return sorted((h.kind, h.featured, len(h.feature_ends), len(h.islands)) for h in holes)


@given(
    seed=seeds,
    radius=st.floats(3, 15),
    cx=st.floats(-6, 6),
    cy=st.floats(-6, 6),
    noise=st.floats(0, 0.01),
    offset=offsets,
)
def test_one_round_hole_in_a_plane(seed, radius, cx, cy, noise, offset):
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(50.0, 1.0, rng)
    centre = np.array([cx, cy, 0.0])
    points = shapes.cut(plane, centre, radius)
    to_cut = np.abs(np.linalg.norm(points - centre, axis=1) - radius)
    near_hole = np.linalg.norm(points - centre, axis=1) < radius + 5
    points = place(points, seed, offset, noise)

    found = tv.detect_holes(points)
    assert summary(found.holes) == [("closed", False, 0, 0)]
    assert len(found.borders) == 1  # the patch's outer border, not a hole
    hole = found.holes[0]
    d = found.boundary.spacing
    rim = to_cut <= d
    mask = found.boundary.mask & near_hole
    # Over 40 random holes: recall mean 0.957 (min 0.79), precision mean 0.910 (min 0.76)
    # against "within 1 d of the cut", the 0.95 / 0.9 we aim for on average: points about 1 d
    # from the cut are ambiguous, and a hole of radius 3 d has only about 19 rim points. These
    # bounds are the worst cases hypothesis has found, not the goal (also recall 0.739,
    # precision 1.0: seed 1801, radius 3.0, centre (3.625, 3.5625), no noise).
    assert np.count_nonzero(mask & rim) / np.count_nonzero(rim) >= 0.7
    assert np.count_nonzero(mask & rim) / np.count_nonzero(mask) >= 0.6
    assert set(hole.boundary) <= set(np.flatnonzero(found.boundary.mask))
    assert -0.5 * d <= hole.radius - radius <= 2.5 * d  # the farthest boundary point: up to ~2 rows out
    rotation, translation = motion(seed, offset)
    assert np.linalg.norm(hole.centroid - (rotation @ centre + translation)) <= 1.5 * d
    assert abs(hole.normal @ rotation[:, 2]) > 0.999


@given(seed=seeds, radius=st.floats(8, 15), gap=st.floats(2.5, 6), cy=st.floats(-3, 3))
def test_hole_near_the_border_is_one_closed_hole(seed, radius, gap, cy):
    # A strip `gap` d wide between the hole and the scan's border, narrower than the link.
    plane, _ = shapes.plane(50.0, 1.0, np.random.default_rng(seed))
    points = shapes.cut(plane, [25.0 - gap - radius, cy, 0.0], radius)
    found = tv.detect_holes(points)
    assert summary(found.holes) == [("closed", False, 0, 0)] and len(found.borders) == 1


def test_boundary_is_ordered_around_the_hole():
    rng = np.random.default_rng(3)
    plane, _ = shapes.plane(40.0, 1.0, rng)
    hole = tv.find_holes(shapes.cut(plane, [0, 0, 0], 8.0))[0]
    points = shapes.cut(plane, [0, 0, 0], 8.0)[hole.boundary]
    angle = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    steps = np.diff(angle)
    assert abs(angle[-1] - angle[0]) > 1.8 * np.pi  # goes around once
    assert np.mean(np.sign(steps) == np.sign(np.sum(steps))) > 0.8  # mostly one way


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_two_holes(seed):
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(60.0, 1.0, rng)
    points = shapes.cut(shapes.cut(plane, [-12, 0, 0], 6), [12, 5, 0], 4)
    holes = tv.find_holes(points)
    assert summary(holes) == [("closed", False, 0, 0)] * 2
    radii = sorted(h.radius for h in holes)
    assert radii[0] == pytest.approx(4, abs=1.5) and radii[1] == pytest.approx(6, abs=1.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_island_hole(seed):
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(60.0, 1.0, rng)
    ring = shapes.cut(plane, [0, 0, 0], 12)
    island = plane[np.linalg.norm(plane, axis=1) < 5]
    points = np.vstack([ring, island])
    found = tv.detect_holes(points)
    assert summary(found.holes) == [("island", False, 0, 1)]
    assert len(found.borders) == 1
    hole = found.holes[0]
    assert np.all(np.linalg.norm(points[hole.islands[0]], axis=1) < 5.5)
    assert np.all(np.linalg.norm(points[hole.boundary], axis=1) > 11)


@pytest.mark.parametrize("radius", [4.0, 6.0, 9.0])
def test_notch_in_the_border_is_one_unclosed_hole(radius):
    rng = np.random.default_rng(int(radius))
    plane, _ = shapes.plane(60.0, 1.0, rng)
    points = shapes.cut(plane, [30, 5, 0], radius)
    found = tv.detect_holes(points)
    assert summary(found.holes) == [("unclosed", False, 0, 0)]
    assert len(found.borders) == 1
    notch = points[found.holes[0].boundary]
    assert np.all(np.abs(np.linalg.norm(notch - [30, 5, 0], axis=1) - radius) < 2.0)


def test_closed_shapes_have_no_holes():
    rng = np.random.default_rng(0)
    sphere, _ = shapes.sphere(20.0, 1.0)
    for name, points in [
        ("sphere", sphere),
        ("cube", shapes.cube(30.0, 1.0, rng)),
        ("capped cylinder", shapes.capped_cylinder(10.0, 30.0, 1.0, rng)),
    ]:
        found = tv.detect_holes(points)
        assert found.holes == [], name
        assert found.borders == [], name
        assert not found.boundary.mask.any(), f"{name}: sharp edges taken for boundaries"
        assert not found.boundary.stray.any(), f"{name}: corners taken for stray points"


def strays(rng, count, size):
    """`count` points scattered 0.5-5 units over and under the plane z = 0 (|x|, |y| < size)."""
    xy = rng.uniform(-size, size, (count, 2))
    return np.column_stack([xy, rng.uniform(0.5, 5, count) * rng.choice([-1, 1], count)])


@given(seed=seeds, count=st.integers(1, 25), offset=offsets)
@example(seed=32682490, count=22, offset=0.0)  # a stray 0.55 d up beside another: its plane tilted
@example(seed=145512, count=20, offset=0.0)  # two strays 0.4 d apart, 5 d up: their planes upright
def test_stray_points_are_found_and_make_no_hole(seed, count, offset):
    """Outliers off a plane (up to 1 % of the points) are flagged stray, no surface point is,
    and they neither make holes nor join a hole's rim. (Not over the hole: a point floating
    there has no surface under it to stray from.)"""
    rng = np.random.default_rng(seed)
    plane, _ = shapes.plane(50.0, 1.0, rng)
    plane = shapes.cut(plane, [0, 0, 0], 6)
    scattered = strays(rng, count, 24.0)
    points = np.vstack([plane, scattered[np.linalg.norm(scattered[:, :2], axis=1) > 6]])
    found = tv.detect_holes(place(points, seed, offset, 0.0))
    assert found.boundary.stray[len(plane) :].all() and not found.boundary.stray[: len(plane)].any()
    assert summary(found.holes) == [("closed", False, 0, 0)]
    assert (found.holes[0].boundary < len(plane)).all()


def test_find_holes_votes_less_and_finds_the_same():
    """find_holes votes only the first pass and the unit sticks: the same holes, rims and
    feature ends as detect_holes, which votes the whole field."""
    rng = np.random.default_rng(3)
    cube = shapes.cube(30.0, 1.0, rng)
    for centre, radius in [([30, 30, 30], 4.0), ([15, 0, 30], 5.0), ([15, 15, 0], 6.0)]:
        cube = shapes.cut(cube, centre, radius)
    quick, full = tv.find_holes(cube), tv.detect_holes(cube).holes
    assert summary(tv.detect_holes(*tv.detection_field(cube)).holes) == summary(full)
    assert (
        summary(quick)
        == summary(full)
        == [("closed", False, 0, 0), ("closed", True, 2, 0), ("closed", True, 3, 0)]
    )
    for a, b in zip(quick, full):
        np.testing.assert_array_equal(a.boundary, b.boundary)
        np.testing.assert_array_equal(a.feature_ends, b.feature_ends)


def test_find_holes_votes_only_near_the_rims():
    """Without a field, find_holes votes the unit sticks only near the points that could be on a
    rim: there the whole field's to the last bit, and the same holes as detect_holes."""
    rng = np.random.default_rng(4)
    points = shapes.wedge(160.0, 1.0, rng)[0]
    points = shapes.cut(shapes.cut(points, [0, 0, 0], 5.0), [30, 40, 0], 4.0)
    quick, full = tv.find_holes(points), tv.detect_holes(points).holes
    assert summary(quick) == summary(full) == [("closed", False, 0, 0), ("closed", True, 2, 0)]
    for a, b, one in zip(quick, full, tv.find_holes(points, workers=1)):
        np.testing.assert_array_equal(a.boundary, b.boundary)
        np.testing.assert_array_equal(a.feature_ends, b.feature_ends)
        np.testing.assert_array_equal(a.boundary, one.boundary)  # on one thread as on two
        np.testing.assert_array_equal(a.normal, one.normal)
    boundary = tv.detect_boundary(points)
    near = detection.field_near_rims(tv.Cloud.of(points), boundary, 0.5, None)
    values, vectors = tv.eigh3(tv.vote(points, stick_field=True, first_pass_only=True).stick_field)
    voted = np.flatnonzero(near.eigenvalues[:, 0] != 0)  # every voted point has its own vote
    np.testing.assert_array_equal(near.eigenvalues[voted], values[voted])
    np.testing.assert_array_equal(near.eigenvectors[voted], vectors[voted])
    # The holes' surroundings and the scan's border (12 d wide): not the whole cloud.
    assert 0.2 < len(voted) / len(points) < 0.6


def test_cube_features():
    rng = np.random.default_rng(1)
    cube = shapes.cube(30.0, 1.0, rng)
    features = tv.detect_features(cube)
    assert np.count_nonzero(features.corner) == 8
    corners = cube[features.corner]
    assert np.all(np.minimum(np.abs(corners), np.abs(corners - 30.0)) < 1.5)
    assert len(features.sets) == 12  # one per cube edge, split at the corners
    on_edges = np.sum(np.minimum(np.abs(cube), np.abs(cube - 30.0)) < 1e-9, axis=1) >= 2
    found_edge = features.edge
    assert np.count_nonzero(found_edge & on_edges) / np.count_nonzero(found_edge) > 0.8
    assert np.count_nonzero(found_edge & on_edges) / np.count_nonzero(on_edges) > 0.8
    for chain in features.sets:  # each set is ordered along its edge
        t = cube[chain] - cube[chain[0]]
        along = np.linalg.norm(t, axis=1)
        assert np.mean(np.diff(along) > -1.0) > 0.9


@given(
    seed=seeds,
    offset=offsets,
    noise=st.floats(0, 0.01),
    where=st.sampled_from(["edge", "corner", "face"]),
    radius=st.floats(3, 7),
)
def test_featured_holes_on_a_cube(seed, offset, noise, where, radius):
    assume(where != "corner" or radius >= 2.85)  # smaller corner holes: see test_fill
    rng = np.random.default_rng(seed)
    cube = shapes.cube(30.0, 1.0, rng)
    centre = {"edge": [15, 0, 30], "corner": [30, 30, 30], "face": [15, 15, 30]}[where]
    points = place(shapes.cut(cube, centre, radius), seed, offset, noise)
    holes = tv.find_holes(points)
    expected = {"edge": (True, 2), "corner": (True, 3), "face": (False, 0)}[where]
    assert summary(holes) == [("closed", *expected, 0)]


@given(seed=seeds, noise=st.floats(0, 0.05))
def test_noise_makes_no_holes(seed, noise):
    rng = np.random.default_rng(seed)
    sphere, _ = shapes.sphere(15.0, 1.0)
    d = tv.spacing(sphere)
    assert tv.find_holes(place(sphere, seed, 0.0, noise * d)) == []
    plane, _ = shapes.plane(40.0, 1.0, rng)
    found = tv.detect_holes(place(plane, seed, 0.0, noise * d))
    assert found.holes == [] and len(found.borders) == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noise_of_a_sixth_of_the_spacing_keeps_the_hole_and_adds_none(seed):
    # Beyond the 0.05 d asked for: 0.15 d rms along the normals (hole and border stay right up
    # to 0.5 d, the hole's featured flag up to 0.15 d: see the README's limits).
    rng = np.random.default_rng(seed)
    plane, normals = shapes.plane(60.0, 1.0, rng)
    keep = np.linalg.norm(plane - [3.0, -2.0, 0.0], axis=1) > 6.0
    noisy = plane[keep] + normals[keep] * rng.normal(0, 0.15, (np.count_nonzero(keep), 1))
    found = tv.detect_holes(noisy)
    assert summary(found.holes) == [("closed", False, 0, 0)] and len(found.borders) == 1
    assert not found.features.mask.any()
    sphere, normals = shapes.sphere(20.0, 1.0)
    assert tv.find_holes(sphere + normals * rng.normal(0, 0.15, (len(sphere), 1))) == []


@pytest.mark.parametrize("seed", [0, 1])
def test_density_varying_twofold_makes_no_holes(seed):
    rng = np.random.default_rng(seed)
    plane = shapes.plane_graded(60.0, 1.0, rng)
    found = tv.detect_holes(plane)
    assert found.holes == [] and len(found.borders) == 1
    holed = shapes.cut(plane, [0, 0, 0], 7)
    assert summary(tv.find_holes(holed)) == [("closed", False, 0, 0)]


@given(seed=seeds, radius=st.floats(6, 20), cx=st.floats(-8, 8), cy=st.floats(-8, 8), offset=offsets)
@example(seed=3007, radius=11.75, cx=8.0, cy=0.0, offset=0.0)  # a rim point 3.63 from the cut
@example(seed=23638242, radius=14.0, cx=0.0, cy=0.0, offset=0.0)  # a spike 7.16 out, now dropped
def test_randomly_sampled_plane_has_its_hole_and_nothing_else(seed, radius, cx, cy, offset):
    # Points at random (one per unit area: d about 0.5): the sampling's own gaps are as wide
    # as small holes, so detection runs on an even subset and reports input indices.
    rng = np.random.default_rng(seed)
    centre = np.array([cx, cy, 0.0])
    points = shapes.cut(shapes.random_plane(80.0, rng), centre, radius)
    found = tv.detect_holes(place(points, seed, offset, 0.0))
    # Known, rare: a gap of the sampling at the ragged outer border read as a notch (an extra
    # unclosed hole; the plane of seed 67108863, with any hole; none in 140 other random
    # draws). The closed holes must be exactly the cut one.
    closed = [h for h in found.holes if h.kind != "unclosed"]
    assert summary(closed) == [("closed", False, 0, 0)] and len(found.borders) == 1
    assert len(found.holes) <= 2
    assert found.sample is not None and len(found.boundary.mask) == len(points)
    assert np.all(np.isin(np.flatnonzero(found.boundary.mask), found.sample))
    rim = closed[0].boundary
    off_cut = np.abs(np.linalg.norm(points[rim] - centre, axis=1) - radius)
    # Up to 3.63 (seed 3007): the subset keeps points 1.6 apart, and a rim point of it can sit
    # two of its rows behind the cut.
    assert off_cut.max() <= 4.0
    assert np.all(found.hole_ids()[rim] == 0)


@pytest.mark.parametrize(
    "angle, shift", [(0.0, (0.15, 0.1)), (3.0, (0.0, 0.0)), (7.0, (0.5, 0.5)), (20.0, (0.15, 0.1))]
)
def test_two_merged_scans_have_their_hole_and_nothing_else(angle, shift):
    points = shapes.cut(shapes.merged_grids(80.0, angle, shift), [3.0, -2.0, 0.0], 7.0)
    found = tv.detect_holes(points)
    assert summary(found.holes) == [("closed", False, 0, 0)] and len(found.borders) == 1


@pytest.mark.parametrize("shift", [0.15, 0.3])
def test_a_scan_doubled_slightly_apart_has_its_hole(shift):
    plane, _ = shapes.plane(60.0, 1.0, np.random.default_rng(1))
    plane = shapes.cut(plane, [3.0, -2.0, 0.0], 7.0)
    found = tv.detect_holes(np.vstack([plane, plane + [shift, 0.5 * shift, 0.0]]))
    assert summary(found.holes) == [("closed", False, 0, 0)] and len(found.borders) == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_randomly_sampled_sphere_has_no_hole(seed):
    found = tv.detect_holes(shapes.random_sphere(20.0, np.random.default_rng(seed)))
    assert found.sample is not None and found.holes == [] and found.borders == []


def test_even_clouds_are_searched_whole():
    plane, _ = shapes.plane(40.0, 1.0, np.random.default_rng(0))
    assert tv.detect_holes(plane).sample is None
    assert sampling.clearly_irregular_subset(tv.Cloud.of(plane)) is None


@pytest.mark.parametrize("seed", [0, 1])
def test_a_clearly_irregular_cloud_gets_the_subset_the_criteria_would_choose(seed):
    """Told irregular from 1024 of its points, before the boundary criteria run on it all."""
    rng = np.random.default_rng(seed)
    for cloud in (shapes.random_plane(80.0, rng), shapes.random_sphere(20.0, rng)):
        cloud = np.ascontiguousarray(cloud)
        quick = sampling.clearly_irregular_subset(tv.Cloud.of(cloud))
        assert quick is not None
        np.testing.assert_array_equal(quick, sampling.even_subset(cloud, tv.detect_boundary(cloud)))


def test_an_edge_broken_into_two_sets_enters_a_hole_once():
    # Ends of an edge along x entering a hole centred at the origin (d = 1): two side-by-side
    # fragments at the same crossing are one end; the crossing on the hole's far side, and a
    # parallel edge 6 d away, are ends of their own.
    along_x = np.array([1.0, 0.0, 0.0])
    cloud = np.array([[-5.0, 0.0, 0.0], [-8.5, 1.0, 0.0], [5.0, 0.3, 0.0], [-5.0, 6.0, 0.0]])
    tangents = np.tile(along_x, (4, 1))
    tangents[1] = [np.cos(0.3), np.sin(0.3), 0.0]  # fragments are a little off the line
    kept = classify.one_per_edge(cloud, [1, 0, 2, 3], np.zeros(3), tangents, 1.0)
    assert sorted(kept) == [0, 2, 3]  # of the two fragments, the one nearer the centre


def test_hole_ids():
    rng = np.random.default_rng(5)
    plane, _ = shapes.plane(50.0, 1.0, rng)
    points = shapes.cut(shapes.cut(plane, [-10, 0, 0], 5), [10, 0, 0], 5)
    found = tv.detect_holes(points)
    ids = found.hole_ids()
    assert set(np.unique(ids)) == {-1, 0, 1}
    for h, hole in enumerate(found.holes):
        assert np.all(ids[hole.boundary] == h)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: tv.find_holes(np.zeros((0, 3))), "empty"),
        (lambda: tv.find_holes(np.zeros((10, 3))), "at least 17"),
        (lambda: tv.find_holes(np.full((100, 3), np.nan)), "NaN"),
        (lambda: tv.find_holes(np.zeros((100, 2))), "shape"),
        (lambda: tv.detect_boundary(np.random.default_rng(0).random((100, 3)), k=2), "k must be at least 3"),
        (lambda: tv.detect_boundary(np.random.default_rng(0).random((100, 3)), threshold=0), "threshold"),
        (lambda: tv.detect_boundary(np.random.default_rng(0).random((100, 3)), weights=(1, 1)), "weights"),
        (lambda: tv.find_holes(np.random.default_rng(0).random((100, 3)), link=-1), "link"),
    ],
)
def test_bad_input(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def _arcs(radius: float, spans: list[tuple[float, float]], step: float = 1.0):
    """A circle's arcs (start and end angles, degrees) as ordered chains of points `step`
    apart, and the cloud holding them all."""
    pieces = []
    for start, end in spans:
        count = max(int(np.radians(end - start) * radius / step), 1) + 1
        angles = np.radians(np.linspace(start, end, count))
        pieces.append(radius * np.column_stack([np.cos(angles), np.sin(angles), np.zeros(count)]))
    cloud = np.vstack(pieces)
    bounds = np.cumsum([0] + [len(piece) for piece in pieces])
    return cloud, [np.arange(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


@given(turn=st.floats(0, 360), reverse=st.booleans())
def test_chains_of_a_broken_rim_are_joined_into_one_loop(turn, reverse):
    """Three arcs of a rim of radius 12, gaps of 5 between them (beyond the link of 3.5, within
    two), walked either way: one closed loop of all their points; without one of them the rest
    does not wind round and stays open."""
    spans = [(turn + a, turn + b) for a, b in ((0, 96), (120, 216), (240, 336))]
    cloud, chains = _arcs(12.0, spans)
    if reverse:
        chains = [chain[::-1] for chain in chains]
    coarse = np.ones(len(cloud))
    joined = loops.joined_chains(cloud, [(chain, False) for chain in chains], 3.5, coarse, [])
    assert len(joined) == 1 and joined[0][1] and sorted(joined[0][0]) == list(range(len(cloud)))
    two = loops.joined_chains(cloud, [(chain, False) for chain in chains[:2]], 3.5, coarse, [])
    assert [closed for _, closed in two] == [False, False]


def test_a_coarse_rim_joins_farther_and_short_pieces_bridge_it():
    """Gaps of 8.4 (beyond two links of 3.5) join where the rim is sampled 1.3 times as
    coarsely as a typical rim; pieces too short to be loops join a ring, or make one alone,
    and are dropped where they join none."""
    cloud, chains = _arcs(12.0, [(0, 140), (180, 320)])
    loop_input = [(chain, False) for chain in chains]
    assert all(
        not closed for _, closed in loops.joined_chains(cloud, loop_input, 3.5, np.ones(len(cloud)), [])
    )
    closed = loops.joined_chains(cloud, loop_input, 3.5, np.full(len(cloud), 1.3), [])
    assert len(closed) == 1 and closed[0][1]
    # The same rim, its gaps each bridged by a short piece (and a stray piece far off).
    cloud, pieces = _arcs(12.0, [(0, 140), (150, 170), (180, 320), (330, 350)])
    stray = np.array([[40.0, 0, 0], [41, 0, 0], [42, 0, 0]])
    cloud = np.vstack([cloud, stray])
    bridges = [pieces[1], pieces[3], np.arange(len(cloud) - 3, len(cloud))]
    loop_input = [(pieces[0], False), (pieces[2], False)]
    joined = loops.joined_chains(cloud, loop_input, 3.5, np.ones(len(cloud)), bridges)
    assert len(joined) == 1 and joined[0][1] and len(joined[0][0]) == len(cloud) - 3
    # Short pieces alone close a small rim.
    cloud, pieces = _arcs(4.0, [(0, 150), (180, 330)])
    joined = loops.joined_chains(cloud, [], 3.5, np.ones(len(cloud)), pieces)
    assert len(joined) == 1 and joined[0][1]
