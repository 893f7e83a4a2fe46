"""The implicit surface a hole's whole rim predicts (`tvfill_rs.implicit`): exact where the
rim's surface is a plane or a sphere, smooth under noise, the same on any number of threads;
and the large smooth holes filled on it. Errors in units of d."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import seeds
from tvfill_rs.implicit import RimImplicit


def ring(points: np.ndarray, centre: np.ndarray, radius: float, width: float) -> np.ndarray:
    """The points between `radius` and `radius + width` of `centre`."""
    reach = np.linalg.norm(points - centre, axis=1)
    return (reach > radius) & (reach <= radius + width)


def projected_error(points, normals, axis, centre, radius, d, distance, workers=None):
    """How far off the true surface (`distance` to it) the implicit of the ring round a cap of
    `radius` at `centre` puts the cap's points, each started 0.5 d off along its normal."""
    band = ring(points, centre, radius, 4 * d)
    pool = ring(points, centre, radius, 10 * d)
    implicit = RimImplicit.fit(points[band], normals[band], points[pool], axis, d, workers)
    assert implicit is not None
    cap = np.linalg.norm(points - centre, axis=1) <= radius
    guesses = points[cap] + 0.5 * d * normals[cap]
    return np.abs(distance(implicit.project(guesses))).max() / d


@given(seed=seeds, radius=st.floats(10, 60), cap=st.floats(0.2, 0.5))
def test_a_sphere_rim_predicts_the_sphere(seed, radius, cap):
    """Over a cap of up to half the sphere's radius (the band's normals turn up to 30° from the
    cap's axis), the zero set stays within 0.05 d of the sphere."""
    rng = np.random.default_rng(seed)
    turn = shapes.random_rotation(rng)
    points, normals = shapes.sphere(radius, 1.0)
    points, normals = points @ turn.T, normals @ turn.T
    d = tv.spacing(points)
    pole = radius * turn[:, 2]
    error = projected_error(
        points, normals, turn[:, 2], pole, cap * radius, d, lambda p: np.linalg.norm(p, axis=1) - radius
    )
    assert error <= 0.05


@given(seed=seeds, hole=st.floats(6, 30))
def test_a_plane_rim_predicts_the_plane_exactly(seed, hole):
    rng = np.random.default_rng(seed)
    points, _ = shapes.plane(2 * hole + 30, 1.0, rng)
    normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    d = tv.spacing(points)
    error = projected_error(points, normals, normals[0], np.zeros(3), hole, d, lambda p: p[:, 2])
    assert error <= 1e-9


def test_noise_averages_out_and_threads_do_not_matter():
    """A plane with 0.3 d of noise: its implicit stays within 3x the noise of the plane across
    a hole of 15 d; the same bits on one thread and two."""
    rng = np.random.default_rng(5)
    points, _ = shapes.plane(60.0, 1.0, rng)
    d = tv.spacing(points)
    points[:, 2] += rng.normal(0.0, 0.3 * d, len(points))
    normals = tv.vote(points).normals
    normals *= np.sign(normals[:, 2:])
    axis = np.array([0.0, 0.0, 1.0])
    errors = [
        projected_error(points, normals, axis, np.zeros(3), 15.0, d, lambda p: p[:, 2], workers)
        for workers in (1, 2)
    ]
    assert errors[0] == errors[1]
    assert errors[0] <= 0.9


@settings(max_examples=8, deadline=None)
@given(seed=seeds, hole=st.floats(14, 25))
def test_a_large_hole_in_a_sphere_is_filled_on_it(seed, hole):
    """A hole of 14-25 d in a sphere of 40 d (its middle beyond any quadric fit's reach from
    the rim) is filled on the sphere and covered."""
    rng = np.random.default_rng(seed)
    turn = shapes.random_rotation(rng)
    points, _ = shapes.sphere(40.0, 1.0)
    points = points @ turn.T
    pole = 40.0 * turn[:, 2]
    result = tv.fill_holes(shapes.cut(points, pole, hole))
    d = result.detection.field.spacing
    assert [h.method for h in result.holes] == ["front"]
    assert np.abs(np.linalg.norm(result.new_points, axis=1) - 40.0).max() <= 0.1 * d
    truth = points[np.linalg.norm(points - pole, axis=1) <= hole]
    assert np.mean(tv.knn(result.points, 1, truth)[1][:, 0] <= d) >= 0.97
