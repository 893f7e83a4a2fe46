"""Tensor voting on analytic shapes: normals, saliencies, edges and corners, invariants."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import offsets, seeds

spacings = st.floats(0.05, 20.0)  # density: any scale works, parameters are relative to d
noise_levels = st.floats(0.0, 0.01)  # in units of d


def place(points, normals, seed, offset, noise, h):
    """Noise along the normal (uniform, amplitude `noise` d), then a rotation and a translation."""
    rng = np.random.default_rng(seed)
    if noise:
        points = points + normals * rng.uniform(-noise * h, noise * h, (len(points), 1))
    rotation = shapes.random_rotation(rng)
    translation = rng.uniform(-1, 1, 3) * offset
    return points @ rotation.T + translation, normals @ rotation.T, rotation


@given(seed=seeds, h=spacings, noise=noise_levels, offset=offsets)
def test_plane_normals_and_surface_saliency(seed, h, noise, offset):
    points, normals = shapes.plane(40 * h, h, np.random.default_rng(seed))
    inside = np.abs(points[:, :2]).max(axis=1)
    points, normals, _ = place(points, normals, seed, offset, noise, h)
    field = tv.vote(points)
    error = shapes.angle_deg(field.normals, normals)
    far_from_border = inside <= 20 * h - field.sigma
    assert error[far_from_border].max() < 0.5
    assert error.max() < 1.0  # the patch's own border has half the support
    assert np.all(field.surface_saliency > np.maximum(field.curve_saliency, field.junction_saliency))


@given(seed=seeds, h=spacings, radius=st.floats(8, 30), noise=noise_levels, offset=offsets)
def test_sphere_normals_are_radial(seed, h, radius, noise, offset):
    points, normals = shapes.sphere(radius * h, h)
    points, normals, _ = place(points, normals, seed, offset, noise, h)
    field = tv.vote(points)
    assert shapes.angle_deg(field.normals, normals).max() < 2.0


@given(seed=seeds, h=spacings, radius=st.floats(8, 30), noise=noise_levels, offset=offsets)
def test_cylinder_normals_are_radial(seed, h, radius, noise, offset):
    points, normals = shapes.cylinder(radius * h, 40 * h, h, np.random.default_rng(seed))
    height = points[:, 2].copy()
    points, normals, _ = place(points, normals, seed, offset, noise, h)
    field = tv.vote(points)
    error = shapes.angle_deg(field.normals, normals)
    assert error[np.abs(height) <= 20 * h - field.sigma].max() < 2.0
    assert error.max() < 3.0  # at the open ends


@given(seed=seeds, h=spacings, noise=noise_levels, offset=offsets)
def test_orthogonal_planes_edge(seed, h, noise, offset):
    rng = np.random.default_rng(seed)
    points, normals, on_edge = shapes.wedge(40 * h, h, rng)
    along = points[:, 0].copy()
    face_normals = np.where(on_edge[:, None], 0.0, normals)
    points, _, rotation = place(points, face_normals, seed, offset, noise, h)
    field = tv.vote(points)
    lam = field.eigenvalues
    # Points on the edge line, away from its two open ends.
    edge = on_edge & (np.abs(along) <= 20 * h - 3 * field.sigma)
    assert np.all(lam[edge, 1] / lam[edge, 0] > 0.9)
    edge_direction = np.tile(rotation[:, 0], (edge.sum(), 1))
    assert shapes.angle_deg(field.tangents[edge], edge_direction).max() < 3.0


@given(seed=seeds, h=spacings, offset=offsets)
def test_cube_corner_and_faces(seed, h, offset):
    size = 30 * h
    points = shapes.cube_corner(size, h, np.random.default_rng(seed))
    original = points.copy()
    rng = np.random.default_rng(seed)
    rotation = shapes.random_rotation(rng)
    points = points @ rotation.T + rng.uniform(-1, 1, 3) * offset
    field = tv.vote(points)
    ratio = field.eigenvalues[:, 2] / field.eigenvalues[:, 0]
    assert ratio[0] > 0.2  # the corner
    # Face points far from the three edges (two coordinates > 3 sigma) and from the patch's
    # own outer border.
    coordinates = np.sort(original, axis=1)
    far = (coordinates[:, 1] > 3 * field.sigma) & (coordinates[:, 2] < size - 3 * field.sigma)
    assert far.sum() > 50
    assert np.all(ratio[far] < 0.2)


def test_permuting_the_input_permutes_the_output():
    rng = np.random.default_rng(5)
    points, _ = shapes.sphere(15.0, 1.0)
    order = rng.permutation(len(points))
    a, b = tv.vote(points), tv.vote(points[order])
    assert np.array_equal(a.tensors[order], b.tensors)
    assert np.array_equal(a.eigenvalues[order], b.eigenvalues)
    assert np.array_equal(a.eigenvectors[order], b.eigenvectors)


def test_one_and_two_threads_give_the_same_field():
    points, _, _ = shapes.wedge(60.0, 1.0, np.random.default_rng(6))
    a, b = tv.vote(points, workers=1), tv.vote(points, workers=2)
    assert np.array_equal(a.tensors, b.tensors) and np.array_equal(a.eigenvectors, b.eigenvectors)


def test_field_properties():
    points, _ = shapes.plane(20.0, 1.0, np.random.default_rng(8))
    field = tv.vote(points, sigma=2.5)
    assert field.sigma == 2.5
    assert field.spacing == pytest.approx(tv.spacing(points))
    assert len(field) == len(points)
    lam = np.maximum(field.eigenvalues, 0)
    np.testing.assert_array_equal(field.surface_saliency, lam[:, 0] - lam[:, 1])
    np.testing.assert_array_equal(field.curve_saliency, lam[:, 1] - lam[:, 2])
    np.testing.assert_array_equal(field.junction_saliency, lam[:, 2])
    np.testing.assert_array_equal(field.normals, field.eigenvectors[:, :, 0])
    np.testing.assert_array_equal(field.tangents, field.eigenvectors[:, :, 2])
    tensors = field.tensors  # rebuilt from the decomposition: symmetric, its eigenvalues those given
    np.testing.assert_array_equal(tensors, np.swapaxes(tensors, 1, 2))
    eigenvalues = np.linalg.eigvalsh(tensors)[:, ::-1]  # descending
    np.testing.assert_allclose(eigenvalues, field.eigenvalues, atol=1e-12 * lam.max())


def test_default_sigma_follows_the_spacing():
    points, _ = shapes.plane(0.4, 0.01, np.random.default_rng(9))
    field = tv.vote(points)
    assert field.sigma == pytest.approx(tv.DEFAULT_SIGMA_PER_SPACING * tv.spacing(points))


@given(seed=st.integers(0, 2**32 - 2), scale=st.floats(0.01, 100))
def test_area_per_point_and_duplicates_tell_samplings_apart(seed, scale):
    rng = np.random.default_rng(seed)
    random = tv.vote(shapes.random_plane(60.0, rng) * scale)
    assert 0.85 <= random.area_per_point / scale**2 <= 1.1  # one point per unit area
    assert random.spacing / np.sqrt(random.area_per_point) < 0.6
    even = tv.vote(shapes.plane(60.0, 1.0, rng)[0] * scale)
    assert 0.7 <= even.area_per_point / scale**2 <= 1.0
    assert even.spacing / np.sqrt(even.area_per_point) > 0.85
    assert even.duplicate_share == 0.0 and random.duplicate_share < 0.05
    plane = shapes.plane(60.0, 1.0, rng)[0] * scale
    doubled = tv.vote(np.vstack([plane, plane[::2]]))  # every other point twice: 2 in 3 duplicated
    assert 0.5 <= doubled.duplicate_share <= 0.85  # an estimate from 1024 points (measured up to 0.73)


def test_known_normals_vote_once_as_sticks():
    rng = np.random.default_rng(10)
    points, normals = shapes.sphere(10.0, 1.0)
    flipped = normals * rng.choice([-1.0, 1.0], (len(normals), 1)) * 3.0  # any sign, any length
    field = tv.vote(points, normals=flipped, sigma=3.0)
    assert shapes.angle_deg(field.normals, normals).max() < 0.5
    unit = flipped / np.linalg.norm(flipped, axis=1, keepdims=True)
    dense = tv.vote_at(points, points, unit[:, :, None] * unit[:, None, :], sigma=3.0)
    np.testing.assert_allclose(dense, field.tensors, rtol=1e-12, atol=1e-12 * np.abs(dense).max())


def test_stick_field_separates_faces_from_the_edge():
    rng = np.random.default_rng(11)
    points, _, on_edge = shapes.wedge(30.0, 1.0, rng)
    plain = tv.vote(points)
    field = tv.vote(points, stick_field=True)
    assert plain.stick_field is None
    np.testing.assert_array_equal(field.tensors, plain.tensors)  # asking for it changes nothing else
    values, _ = tv.eigh3(field.stick_field)
    ratio = values[:, 1] / values[:, 0]
    faces = np.abs(points[:, 1:]).max(axis=1) > 3 * field.sigma  # far from the edge and its ends
    inner = on_edge & (np.abs(points[:, 0]) <= 15.0 - 3 * field.sigma)
    # λ2/λ1 of the stick field: ≈ 0 on faces, up to tan²(45°) = 1 on the 90° edge; the refined
    # field keeps plate parts on the faces.
    assert ratio[faces].max() < 1e-3 < (plain.eigenvalues[faces, 1] / plain.eigenvalues[faces, 0]).max()
    assert ratio[inner].min() > 0.5  # measured 0.67; features need >= tan²(20°) = 0.13
    # With normals given the tokens are unit sticks, and the stick field is the field.
    oriented = tv.vote(points, normals=field.normals, stick_field=True)
    assert oriented.is_stick_field and oriented.stick_field is None and not field.is_stick_field


def test_dense_votes_at_receiver_only_points():
    points, normals = shapes.plane(20.0, 1.0, np.random.default_rng(11))
    sticks = normals[:, :, None] * normals[:, None, :]
    heights = [0.0, 0.3, 0.6, 1.0]
    queries = np.array([[0.3, 0.2, z] for z in heights] + [[0.0, 0.0, 50.0]])
    votes = tv.vote_at(queries, points, sticks, sigma=2.0)
    values, vectors = tv.eigh3(votes)
    saliency = values[:, 0] - values[:, 1]
    assert np.all(np.diff(saliency[:4]) < 0)  # surface saliency peaks on the surface
    assert np.abs(vectors[:3, 2, 0]).min() > 0.998  # normal +z near the surface
    assert np.all(votes[4] == 0)  # out of reach
    assert tv.vote_at(np.zeros((0, 3)), points, sticks, sigma=2.0).shape == (0, 3, 3)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: tv.vote(np.zeros((0, 3))), "points is empty"),
        (lambda: tv.vote(np.zeros((1, 3))), "at least 2"),
        (lambda: tv.vote(np.zeros((10, 4))), r"shape \(n, 3\)"),
        (lambda: tv.vote([[0, 0, 0], [1, 0, np.nan]]), "NaN or infinite.*row 1"),
        (lambda: tv.vote(np.random.rand(10, 3), sigma=0), "sigma must be a positive"),
        (lambda: tv.vote(np.random.rand(10, 3), sigma=-1.0), "sigma must be a positive"),
        (lambda: tv.vote(np.random.rand(10, 3), sigma=np.inf), "sigma must be a positive"),
        (lambda: tv.vote(np.random.rand(10, 3), sigma="wide"), "sigma must be a number"),
        (
            lambda: tv.vote(np.random.rand(10, 3), normals=np.ones((9, 3))),
            r"normals must have shape \(10, 3\)",
        ),
        (
            lambda: tv.vote(np.random.rand(3, 3), normals=[[1, 0, 0], [0, 0, 0], [0, 1, 0]]),
            "zero vector at row 1",
        ),
        (lambda: tv.vote(np.random.rand(2, 3), normals=[[1, 0, 0], [np.nan, 0, 0]]), "normals.*NaN"),
        (lambda: tv.vote(np.ones((10, 3))), "all points coincide"),
        (lambda: tv.vote(np.random.rand(200_000, 3), sigma=10.0), "sigma is too large"),
        (
            lambda: tv.vote_at(np.zeros((1, 3)), np.zeros((2, 3)), np.zeros((3, 3, 3)), sigma=1.0),
            "2 are needed",
        ),
        (
            lambda: tv.vote_at(np.zeros((1, 3)), np.zeros((1, 3)), np.full((1, 3, 3), np.nan), sigma=1.0),
            "NaN",
        ),
        (lambda: tv.vote_at(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3, 3)), sigma=0.0), "sigma"),
    ],
)
def test_bad_input_raises_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_votes_from_a_cloud_searched_again_are_those_of_a_fresh_vote():
    rng = np.random.default_rng(8)
    points, queries = rng.normal(size=(300, 3)), rng.normal(size=(40, 3))
    unit = rng.normal(size=(300, 3))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    sticks = unit[:, :, None] * unit[:, None, :]
    np.testing.assert_array_equal(
        tv.vote_at(queries, tv.Cloud.of(points), sticks, sigma=1.5),
        tv.vote_at(queries, points, sticks, sigma=1.5),
    )
