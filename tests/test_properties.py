"""Properties of the whole fill over analytic shapes, moved anywhere: a cloud without a hole
gets no new point, one or two workers give the same bytes, a permutation of the input gives
the same holes and the same new points, a rigid motion and a scale move the new points with
the cloud, and copies of input points change nothing."""

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import motion, offsets, seeds

KINDS = ["plane", "sphere", "cylinder", "cube"]


def closed_shape(kind, size, seed):
    """A shape of about `size` spacings with no hole (a plane patch has only its border)."""
    rng = np.random.default_rng(seed)
    if kind == "plane":
        return shapes.plane(2 * size, 1.0, rng)[0]
    if kind == "sphere":
        return shapes.sphere(size, 1.0)[0]
    if kind == "cylinder":
        return shapes.capped_cylinder(size / 2, 2 * size, 1.0, rng)
    return shapes.cube(size, 1.0, rng)


def moved(points, seed, offset, scale):
    rotation, translation = motion(seed, offset)
    return scale * points @ rotation.T + translation


def holed(kind, seed, radius, holes=2):
    points = closed_shape(kind, 16.0, seed)
    rng = np.random.default_rng(seed + 1)
    for centre in points[rng.choice(len(points), holes, replace=False)]:
        points = shapes.cut(points, centre, radius)
    return points


def set_distance(a, b):
    """The largest distance from a point of either set to the other set."""
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else np.inf
    return max(tv.knn(a, 1, b)[1].max(), tv.knn(b, 1, a)[1].max())


@settings(max_examples=12)
@given(
    kind=st.sampled_from(KINDS),
    size=st.floats(12, 20),
    seed=seeds,
    offset=offsets,
    scale=st.floats(1e-3, 1e3),
)
def test_no_hole_no_new_point(kind, size, seed, offset, scale):
    points = moved(closed_shape(kind, size, seed), seed, offset, scale)
    result = tv.fill_holes(points)
    assert not result.is_filled.any(), [h.hole.kind for h in result.holes]
    np.testing.assert_array_equal(result.points, points)


@settings(max_examples=8)
@given(kind=st.sampled_from(KINDS), seed=seeds, offset=offsets, radius=st.floats(3.5, 7))
def test_one_and_two_workers_give_the_same_bytes(kind, seed, offset, radius):
    points = moved(holed(kind, seed, radius), seed, offset, 1.0)
    one, two = tv.fill_holes(points, workers=1), tv.fill_holes(points, workers=2)
    assert one.points.tobytes() == two.points.tobytes()
    assert one.normals.tobytes() == two.normals.tobytes()
    assert one.confidence.tobytes() == two.confidence.tobytes()
    assert [len(h.new_points) for h in one.holes] == [len(h.new_points) for h in two.holes]


@settings(max_examples=10)
@given(kind=st.sampled_from(KINDS), seed=seeds, offset=offsets, radius=st.floats(3.5, 7))
def test_a_permutation_of_the_input_gives_the_same_holes_and_new_points(kind, seed, offset, radius):
    points = moved(holed(kind, seed, radius), seed, offset, 1.0)
    order = np.random.default_rng(seed).permutation(len(points))
    first, second = tv.fill_holes(points), tv.fill_holes(points[order])
    rims = sorted(tuple(np.sort(h.hole.boundary)) for h in first.holes)
    assert rims == sorted(tuple(np.sort(order[h.hole.boundary])) for h in second.holes)
    assert len(first.new_points) == len(second.new_points)
    assert set_distance(first.new_points, second.new_points) <= 1e-9 * first.field.spacing


@settings(max_examples=10)
@given(
    kind=st.sampled_from(KINDS),
    seed=seeds,
    offset=offsets,
    radius=st.floats(3.5, 7),
    scale=st.floats(1e-2, 1e2),
)
# Two holes joined across a sliver at a cube's corner, whose edges' crossings of the rim
# turned on a rounding.
@example(kind="cube", seed=15, offset=1e5, radius=5.55, scale=3.0)
def test_a_rigid_motion_and_a_scale_move_the_new_points_with_the_cloud(kind, seed, offset, radius, scale):
    points = holed(kind, seed, radius)
    rotation, translation = motion(seed + 1000, offset)
    first, second = tv.fill_holes(points), tv.fill_holes(scale * points @ rotation.T + translation)
    assert sorted(tuple(np.sort(h.hole.boundary)) for h in first.holes) == sorted(
        tuple(np.sort(h.hole.boundary)) for h in second.holes
    )
    assert sorted(len(h.new_points) for h in first.holes) == sorted(len(h.new_points) for h in second.holes)
    moved_back = ((second.new_points - translation) / scale) @ rotation
    assert set_distance(first.new_points, moved_back) <= 1e-6 * first.field.spacing


@settings(max_examples=8)
@given(
    kind=st.sampled_from(KINDS),
    seed=seeds,
    offset=offsets,
    radius=st.floats(3.5, 7),
    copies=st.integers(1, 400),
)
def test_duplicated_input_points_change_nothing(kind, seed, offset, radius, copies):
    points = moved(holed(kind, seed, radius), seed, offset, 1.0)
    rng = np.random.default_rng(seed)
    doubled = np.vstack([points, points[rng.choice(len(points), copies)]])
    doubled = doubled[rng.permutation(len(doubled))]
    first, second = tv.fill_holes(points), tv.fill_holes(doubled)
    np.testing.assert_array_equal(second.points[: len(doubled)], doubled)  # every input point kept
    assert sorted(len(h.new_points) for h in first.holes) == sorted(len(h.new_points) for h in second.holes)
    assert set_distance(first.new_points, second.new_points) <= 1e-9 * first.field.spacing
    # A copy carries its original's values.
    copy_of = tv.knn(points, 1, doubled)[0][:, 0]
    np.testing.assert_array_equal(second.normals[: len(doubled)], first.normals[copy_of])
    np.testing.assert_array_equal(second.detection.boundary.mask, first.detection.boundary.mask[copy_of])
