"""The error family: every problem is a TvfillError (a ValueError) of the kind that names it,
whether the Python layer or the Rust core found it."""

import numpy as np
import pytest

import tvfill_rs as tv
from tests.support import shapes


def test_the_family_is_value_errors():
    for kind in (tv.InvalidInputError, tv.InvalidParameterError, tv.FileFormatError):
        assert issubclass(kind, tv.TvfillError) and issubclass(kind, ValueError)
    assert not issubclass(tv.InvalidInputError, tv.InvalidParameterError)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.empty((0, 3)), "points is empty"),  # Python layer
        (np.zeros((5, 2)), r"shape \(n, 3\)"),
        ([[0.0, 0.0, 0.0], [1.0, np.nan, 0.0]] * 20, "first at row 1"),  # Rust core
    ],
)
def test_bad_points_are_invalid_input(points, message):
    with pytest.raises(tv.InvalidInputError, match=message):
        tv.vote(points)


def test_bad_settings_are_invalid_parameters():
    points, _ = shapes.plane(20.0, 1.0, np.random.default_rng(0))
    with pytest.raises(tv.InvalidParameterError, match="sigma"):
        tv.vote(points, sigma=-1.0)
    with pytest.raises(tv.InvalidParameterError, match="threshold"):
        tv.detect_boundary(points, threshold=2.0)
    big, _ = shapes.plane(450.0, 1.0, np.random.default_rng(1))  # 203k points
    with pytest.raises(tv.InvalidParameterError, match="sigma is too large"):  # Rust core: hours of work
        tv.vote(big, sigma=1e4)
    with pytest.raises(tv.InvalidParameterError, match="workers"):
        tv.knn(points, 3, workers=0)


def test_too_few_points_for_the_question_are_invalid_input():
    points = np.eye(3)
    with pytest.raises(tv.InvalidInputError, match="k must be at most 2"):  # Rust core
        tv.knn(points, 3)


def test_a_malformed_file_is_a_file_format_error(tmp_path):
    bad = tmp_path / "bad.xyz"
    bad.write_text("1 2 3\n4 five 6\n")
    with pytest.raises(tv.FileFormatError, match="bad.xyz"):
        tv.read(bad)
    with pytest.raises(tv.FileFormatError, match="unknown point cloud format"):
        tv.read(tmp_path / "scan.unknown")


def test_a_cloud_given_to_several_stages_is_the_same_as_its_points():
    points, _ = shapes.plane(30.0, 1.0, np.random.default_rng(2))
    points = shapes.cut(points, [0.0, 0.0, 0.0], 6.0)
    cloud = tv.Cloud.of(points)
    assert tv.spacing(cloud) == tv.spacing(points)
    by_cloud, by_points = tv.fill_holes(cloud), tv.fill_holes(points)
    np.testing.assert_array_equal(by_cloud.points, by_points.points)
    with pytest.raises(tv.InvalidInputError, match="at least 17"):
        tv.fill_holes(tv.Cloud.of(points[:10]))
