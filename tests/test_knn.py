"""knn and spacing against brute force."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tvfill_rs as tv


def brute_distances(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    return np.sqrt(((queries[:, None, :] - points[None, :, :]) ** 2).sum(-1))


def check_against_brute_force(points, queries, k, exclude_self):
    indices, distances = tv.knn(points, k, None if exclude_self else queries)
    assert indices.dtype == np.int64 and distances.dtype == np.float64
    assert indices.shape == distances.shape == (len(queries), k)
    full = brute_distances(points, queries)
    if exclude_self:
        np.fill_diagonal(full, np.inf)
    expected = np.sort(full, axis=1)[:, :k]
    np.testing.assert_allclose(distances, expected, rtol=1e-13, atol=1e-15)
    # Up to ties, the index sets agree: every returned index is at its reported distance,
    # no index repeats, and a point is never its own neighbour.
    rows = np.arange(len(queries))[:, None]
    np.testing.assert_allclose(full[rows, indices], distances, rtol=1e-13, atol=1e-15)
    assert all(len(set(row)) == k for row in indices.tolist())
    if exclude_self:
        assert not np.any(indices == rows)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 300),
    k=st.integers(1, 20),
    offset=st.sampled_from([0.0, 1e6]),
)
def test_knn_equals_brute_force_on_random_clouds(seed, n, k, offset):
    rng = np.random.default_rng(seed)
    points = rng.random((n, 3)) + offset
    check_against_brute_force(points, points, min(k, n - 1), exclude_self=True)


@given(seed=st.integers(0, 2**32 - 1), k=st.integers(1, 30))
def test_knn_with_duplicates_and_ties(seed, k):
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(5.0)] * 3), -1).reshape(-1, 3)  # many equal distances
    points = np.vstack([grid, grid[rng.choice(len(grid), 30)]])  # exact duplicates
    check_against_brute_force(points, points, k, exclude_self=True)
    indices, distances = tv.knn(points, 1)
    duplicated = np.arange(len(grid), len(points))
    assert np.all(distances[duplicated, 0] == 0.0)  # a duplicate's nearest neighbour is its twin


@given(seed=st.integers(0, 2**32 - 1), m=st.integers(0, 50), k=st.integers(1, 10))
def test_knn_from_queries(seed, m, k):
    rng = np.random.default_rng(seed)
    points = rng.random((60, 3))
    queries = rng.random((m, 3)) * 2 - 0.5
    check_against_brute_force(points, queries, k, exclude_self=False)


def test_ties_are_broken_by_the_smaller_index():
    points = np.array([[0.0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0]])
    indices, distances = tv.knn(points, 3, queries=[[0.0, 0, 0]])
    assert indices.tolist() == [[0, 1, 2]]
    indices, _ = tv.knn(points, 2)
    assert indices[0].tolist() == [1, 2]


def test_result_does_not_depend_on_threads():
    points = np.random.default_rng(0).random((5000, 3))
    a = tv.knn(points, 8, workers=1)
    b = tv.knn(points, 8, workers=2)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_accepts_any_array_like_and_dtype():
    points = [[0, 0, 0], [1, 0, 0], [0, 2, 0]]  # a list of ints
    indices, distances = tv.knn(points, 1)
    assert indices[:, 0].tolist() == [1, 0, 0]
    f32 = np.asfortranarray(np.array(points, dtype=np.float32))
    assert np.array_equal(tv.knn(f32, 1)[0], indices)


def test_spacing_is_the_mean_nearest_neighbour_distance():
    rng = np.random.default_rng(1)
    points = rng.random((500, 3))
    full = brute_distances(points, points)
    np.fill_diagonal(full, np.inf)
    assert tv.spacing(points) == pytest.approx(full.min(axis=1).mean(), rel=1e-12)


def test_spacing_sets_duplicates_aside():
    """Merged scans repeat points, exactly or nearly: a duplicate is no neighbour for the
    spacing (with every point twice, the plain mean nearest-neighbour distance is 0)."""
    rng = np.random.default_rng(2)
    grid = np.stack(np.meshgrid(np.arange(30.0), np.arange(30.0)), -1).reshape(-1, 2)
    points = np.column_stack([grid + rng.uniform(-0.2, 0.2, grid.shape), np.zeros(len(grid))])
    d = tv.spacing(points)
    twice = np.vstack([points, points])
    assert tv.spacing(twice) == pytest.approx(d, rel=1e-12)
    assert tv.detect_boundary(twice).spacing == pytest.approx(tv.spacing(twice), rel=1e-12)
    # Repeated points weigh twice in the mean, so these change it a little.
    assert tv.spacing(np.vstack([points, points[::3]])) == pytest.approx(d, rel=0.01)
    assert tv.spacing(np.vstack([points, points + rng.normal(0, 1e-3 * d, points.shape)])) == pytest.approx(
        d, rel=0.01
    )


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: tv.knn(np.zeros((0, 3)), 1), "points is empty"),
        (lambda: tv.knn(np.zeros((5, 2)), 1), r"shape \(n, 3\)"),
        (lambda: tv.knn(np.zeros(3), 1), r"shape \(n, 3\)"),
        (lambda: tv.knn(np.random.rand(5, 3), 5), "at most 4"),
        (lambda: tv.knn(np.random.rand(5, 3), 6, queries=np.zeros((1, 3))), "only 5 points"),
        (lambda: tv.knn(np.random.rand(5, 3), 0), "at least 1"),
        (lambda: tv.knn(np.random.rand(5, 3), 2.5), "integer"),
        (lambda: tv.knn([[0, 0, np.nan], [1, 1, 1]], 1), "NaN or infinite.*row 0"),
        (lambda: tv.knn(np.random.rand(5, 3), 1, queries=[[np.inf, 0, 0]]), "queries.*NaN or infinite"),
        (lambda: tv.knn([["a", "b", "c"]], 1), "must be an array of numbers"),
        (lambda: tv.knn(np.random.rand(5, 3), 1, workers=0), "workers"),
        (lambda: tv.spacing(np.zeros((1, 3))), "at least 2"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), distance=st.floats(0.0, 3.0))
def test_spaced_subset_is_greedy_thinning(seed, n, distance):
    from tvfill_rs._geometry import spaced_subset

    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 10, (n, 3))
    points[rng.integers(n, size=n // 4)] = points[rng.integers(n, size=n // 4)]  # duplicates
    kept: list[int] = []
    for i, p in enumerate(points):
        if all(np.sum((p - points[j]) ** 2) >= distance * distance for j in kept):
            kept.append(i)
    np.testing.assert_array_equal(spaced_subset(points, distance), kept)


def test_a_cloud_searched_again_gives_the_answers_of_a_fresh_search():
    # A Cloud keeps its kd-tree for every stage that searches it; the same answers.
    rng = np.random.default_rng(7)
    points, queries = rng.normal(size=(500, 3)), rng.normal(size=(80, 3))
    cloud = tv.Cloud.of(points)
    for k in (1, 16, 64):
        ours, fresh = tv.knn(cloud, k, queries), tv.knn(points, k, queries)
        np.testing.assert_array_equal(ours[0], fresh[0])
        np.testing.assert_array_equal(ours[1], fresh[1])
    assert tv.spacing(cloud) == tv.spacing(points)
    with pytest.raises(tv.InvalidInputError, match="only 500 points"):
        tv.knn(cloud, 501, queries)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 300),
    reach=st.floats(0.0, 0.6),
    offset=st.sampled_from([0.0, 1e6]),
)
def test_ball_search_of_the_tree_keeps_what_measuring_every_point_keeps(seed, n, reach, offset):
    from tvfill_rs._geometry import within

    rng = np.random.default_rng(seed)
    points = rng.random((n, 3)) + offset
    points[rng.integers(n, size=n // 4)] = points[rng.integers(n, size=n // 4)]  # duplicates
    index = tv.Cloud.of(points).index
    for place in [points[0], rng.random(3) + offset, points[-1] + [reach, 0, 0]]:  # one on the ball's edge
        brute = np.flatnonzero(np.linalg.norm(points - place, axis=1) <= reach)
        np.testing.assert_array_equal(within(points, place, reach, index), brute)
        np.testing.assert_array_equal(within(points, place, reach), brute)


def test_ball_search_refuses_a_bad_query():
    index = tv.Cloud.of(np.random.default_rng(0).random((50, 3))).index
    with pytest.raises(tv.InvalidInputError, match="NaN or infinite"):
        index.within(np.array([np.nan, 0.0, 0.0]), 1.0)
    with pytest.raises(tv.InvalidParameterError, match="radius must be a finite number >= 0"):
        index.within(np.zeros(3), -1.0)
