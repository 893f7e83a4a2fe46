"""Properties of the whole fill over analytic shapes, moved anywhere: a cloud without a hole
gets no new point, and one or two workers give the same bytes."""

import numpy as np
from hypothesis import given, settings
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
    points = closed_shape(kind, 16.0, seed)
    rng = np.random.default_rng(seed + 1)
    for centre in points[rng.choice(len(points), 2, replace=False)]:
        points = shapes.cut(points, centre, radius)
    points = moved(points, seed, offset, 1.0)
    one, two = tv.fill_holes(points, workers=1), tv.fill_holes(points, workers=2)
    assert one.points.tobytes() == two.points.tobytes()
    assert one.normals.tobytes() == two.normals.tobytes()
    assert one.confidence.tobytes() == two.confidence.tobytes()
    assert [len(h.new_points) for h in one.holes] == [len(h.new_points) for h in two.holes]
