"""A cloud filled in tiles against the same cloud filled whole: the same holes, the same new
points (within 1e-6 d), the same normals, holes placed anywhere, on tile borders too."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import seeds
from tests.test_properties import set_distance
from tvfill_rs.tiles import halo_width, tiles_of

SIZE = 150.0  # the plane's side: 22,500 points, one per unit area
LARGEST = 12.0  # max_hole_radius: a halo of 43-59 units, so that tiles of 4-9k points cut the plane


def holed_plane(sampling, seed, tile_points, centres, radius):
    """A plane sampled evenly (d = 1) or at random (d about 0.5) with holes at `centres`
    (fractions of its half side) and one on the first cut between tiles."""
    rng = np.random.default_rng(seed)
    points = shapes.plane(SIZE, 1.0, rng)[0] if sampling == "even" else shapes.random_plane(SIZE, rng)
    first = tiles_of(points, tile_points, 0.0)[0]
    on_border = np.where(np.isfinite(first.high[:2]), first.high[:2], 0.0)
    for centre in [*(np.array(c) * 0.8 * SIZE / 2 for c in centres), on_border]:
        points = shapes.cut(points, np.r_[centre, 0.0], radius)
    return points


@settings(max_examples=6)
@given(
    sampling=st.sampled_from(["even", "random"]),
    seed=seeds,
    tile_points=st.integers(4000, 9000),
    centres=st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=1, max_size=5),
    radius=st.floats(3.5, 6.0),
)
def test_tiles_give_the_untiled_fill(sampling, seed, tile_points, centres, radius):
    points = holed_plane(sampling, seed, tile_points, centres, radius)
    d = tv.spacing(points)
    whole = tv.fill_holes(points, max_hole_radius=LARGEST)
    assume(len(whole.new_points) > 0)  # holes run together into one too large are left unfilled
    tiled = tv.fill_holes(points, max_hole_radius=LARGEST, tile_points=tile_points)
    assert len(tiles_of(points, tile_points, 0.0)) >= 4  # really cut
    closed = [h for h in whole.holes if h.hole.kind != "unclosed"]
    assert sorted(tuple(np.sort(h.hole.boundary)) for h in closed) == sorted(
        tuple(np.sort(h.hole.boundary)) for h in tiled.holes
    )
    assert sorted(len(h.new_points) for h in closed) == sorted(len(h.new_points) for h in tiled.holes)
    assert len(tiled.new_points) == len(whole.new_points)
    assert set_distance(whole.new_points, tiled.new_points) <= 1e-6 * d
    np.testing.assert_array_equal(tiled.points[: len(points)], points)
    alignment = np.abs(np.sum(whole.normals[: len(points)] * tiled.normals[: len(points)], axis=1))
    assert np.all(alignment >= 1 - 1e-9)


def test_tiles_are_boxes_of_at_most_the_points_asked_with_their_halo():
    points = shapes.random_plane(100.0, np.random.default_rng(0))
    tiles = tiles_of(points, 2500, 3.0)
    assert np.array_equal(np.sort(np.concatenate([t.core for t in tiles])), np.arange(len(points)))
    assert all(len(t.core) <= 2500 for t in tiles)
    for tile in tiles:
        own = points[tile.core]
        assert np.all(own >= tile.low) and np.all(own < tile.high)
        inside = np.all((points >= tile.low - 3.0) & (points <= tile.high + 3.0), axis=1)
        assert np.array_equal(tile.region, np.flatnonzero(inside))
    # The boxes follow the points, not their order.
    order = np.random.default_rng(1).permutation(len(points))
    again = tiles_of(points[order], 2500, 3.0)
    assert [np.sort(order[t.core]).tolist() for t in again] == [t.core.tolist() for t in tiles]


def test_halo_makes_room_for_what_a_fill_reads():
    # σ = 2.8 d, rims reaching 16 d out of the tile: 16 + 3σ + 2 x 2.5σ + 13 d.
    assert halo_width(2.8, 1.0, 16.0) == pytest.approx(16 + 8.4 + 14 + 13)


def test_tiles_refuse_what_needs_the_whole_border():
    points = holed_plane("even", 0, 5000, [(0.1, 0.1)], 4.0)
    with pytest.raises(tv.InvalidParameterError, match="fill_unclosed"):
        tv.fill_holes(points, tile_points=5000, fill_unclosed=True)
    with pytest.raises(tv.InvalidParameterError, match="tile_points"):
        tv.fill_holes(points, tile_points=10)


def test_a_hole_too_large_for_the_halo_is_reported_not_cut():
    """A hole of radius 50 in a plane of 240 x 240, tiles of 60 x 60 and a halo made for holes
    of 5: no tile holds its rim whole. It is reported with its reason, as untiled (where it is
    larger than max_hole_radius), and left unfilled; the small hole is filled as untiled."""
    points, _ = shapes.plane(240.0, 1.0, np.random.default_rng(4))
    points = shapes.cut(shapes.cut(points, [5.0, -3.0, 0.0], 50.0), [-90.0, 85.0, 0.0], 4.0)
    whole = tv.fill_holes(points, max_hole_radius=5.0)
    tiled = tv.fill_holes(points, max_hole_radius=5.0, tile_points=4000)
    rims = [tuple(np.sort(h.hole.boundary)) for h in whole.holes if h.hole.kind != "unclosed"]
    assert sorted(rims) == sorted(tuple(np.sort(h.hole.boundary)) for h in tiled.holes)
    large = [h for h in tiled.holes if h.hole.radius > 20]
    assert len(large) == 1 and large[0].method == "none" and len(large[0].new_points) == 0
    assert "no tile holds the whole hole" in large[0].reason, large[0].reason
    assert len(tiled.new_points) == len(whole.new_points) > 0
    assert set_distance(whole.new_points, tiled.new_points) <= 1e-6
