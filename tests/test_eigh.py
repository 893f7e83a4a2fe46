"""eigh3 against its defining properties and numpy."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import tvfill_rs as tv


def check_decomposition(a: np.ndarray) -> None:
    values, vectors = tv.eigh3(a)
    assert values.shape == (len(a), 3) and vectors.shape == (len(a), 3, 3)
    scale = np.abs(a).max(axis=(1, 2))[:, None, None]
    rebuilt = vectors @ (values[:, :, None] * np.swapaxes(vectors, 1, 2))
    assert np.all(np.abs(rebuilt - a) <= 1e-12 * scale)
    gram = np.swapaxes(vectors, 1, 2) @ vectors
    assert np.abs(gram - np.eye(3)).max() < 1e-13
    assert np.all(values[:, 0] >= values[:, 1]) and np.all(values[:, 1] >= values[:, 2])
    # The same eigenvalues as numpy (which returns them ascending).
    reference = np.linalg.eigvalsh(a)[:, ::-1]
    assert np.all(np.abs(values - reference) <= 1e-12 * scale[:, :, 0])


def symmetric(rng, n, scale=1.0):
    a = rng.normal(size=(n, 3, 3)) * scale
    return a + np.swapaxes(a, 1, 2)


@given(seed=st.integers(0, 2**32 - 1), exponent=st.integers(-100, 100))
def test_random_symmetric_matrices(seed, exponent):
    check_decomposition(symmetric(np.random.default_rng(seed), 500, 10.0**exponent))


def rotated(rng, eigenvalues):
    q, _ = np.linalg.qr(rng.normal(size=(len(eigenvalues), 3, 3)))
    return q @ (np.asarray(eigenvalues)[:, :, None] * np.swapaxes(q, 1, 2))


@pytest.mark.parametrize(
    "spectrum",
    [
        [1, 1, 1],
        [1, 0, 0],
        [1, 1, 0],
        [0, 0, 0],
        [2, 1, 1],
        [1, 1, 1 - 1e-10],
        [1, 1 - 1e-13, 0],
        [1, 1e-8, 1e-8 + 1e-15],
        [3, -3, 0],
        [1e-200, 5e-201, 0],
    ],
)
def test_repeated_zero_and_nearly_equal_eigenvalues(spectrum):
    rng = np.random.default_rng(7)
    a = rotated(rng, np.tile(spectrum, (300, 1)).astype(float))
    check_decomposition(a)
    values, _ = tv.eigh3(a)
    expected = np.sort(spectrum)[::-1]
    assert np.abs(values - expected).max() <= 1e-13 * max(abs(np.array(spectrum)).max(), 1e-300)


def test_exact_special_matrices():
    a = np.array([np.eye(3), np.zeros((3, 3)), np.diag([1.0, 3.0, 2.0])])
    values, vectors = tv.eigh3(a)
    assert values.tolist() == [[1, 1, 1], [0, 0, 0], [3, 2, 1]]
    assert np.array_equal(vectors[2], np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0.0]]))


def test_eigenvector_columns_belong_to_eigenvalues():
    a = symmetric(np.random.default_rng(3), 100)
    values, vectors = tv.eigh3(a)
    for i in range(3):
        residual = a @ vectors[:, :, i, None] - values[:, i, None, None] * vectors[:, :, i, None]
        assert np.abs(residual).max() < 1e-12 * np.abs(a).max()


def test_threads_do_not_change_the_result():
    a = symmetric(np.random.default_rng(4), 20000)
    one, two = tv.eigh3(a, workers=1), tv.eigh3(a, workers=2)
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])


@pytest.mark.parametrize(
    "tensors, message",
    [
        (np.zeros((4, 3)), r"shape \(n, 3, 3\)"),
        (np.zeros((4, 2, 2)), r"shape \(n, 3, 3\)"),
        (np.array([np.eye(3), np.full((3, 3), np.nan)]), "NaN or infinite.*row 1"),
    ],
)
def test_bad_input_raises_value_error(tensors, message):
    with pytest.raises(ValueError, match=message):
        tv.eigh3(tensors)


def test_empty_input_gives_empty_output():
    values, vectors = tv.eigh3(np.zeros((0, 3, 3)))
    assert values.shape == (0, 3) and vectors.shape == (0, 3, 3)
