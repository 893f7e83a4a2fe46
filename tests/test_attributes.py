"""Attributes of the new points: colour and intensity interpolated over the hole, labels from
the nearest point, through the Python API and through the command line (LAS, E57, PLY)."""

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes, strategies

SIZE = 60.0  # the plane's side, in spacings


def holed_plane(seed, centres_and_radii):
    """A jittered grid plane of side SIZE (spacing about 1) turned and moved at random, with
    round holes cut; returns the points and their in-plane coordinates (u, v) in [0, SIZE]."""
    rng = np.random.default_rng(seed)
    flat = shapes.jittered_grid(int(SIZE) + 1, int(SIZE) + 1, 1.0, rng)
    keep = np.ones(len(flat), dtype=bool)
    for (u, v), radius in centres_and_radii:
        keep &= np.hypot(flat[:, 0] - u, flat[:, 1] - v) > radius
    flat = np.column_stack([flat[keep], np.zeros(np.count_nonzero(keep))])
    rotation, shift = strategies.motion(seed, 1e5)
    return flat @ rotation.T + shift, flat[:, :2], (rotation, shift)


def in_plane(points, motion):
    rotation, shift = motion
    return ((points - shift) @ rotation)[:, :2]


def ramp(uv, direction):
    """A linear ramp from 0 to 1 across the plane along `direction` (a unit 2-vector)."""
    reach = SIZE * (abs(direction[0]) + abs(direction[1]))
    low = min(0.0, SIZE * direction[0]) + min(0.0, SIZE * direction[1])
    return (uv @ direction - low) / reach


@settings(max_examples=8)
@given(seed=strategies.seeds, angle=st.floats(0, 2 * np.pi), radius=st.floats(4, 12))
def test_colour_ramp_continues_into_a_hole(seed, angle, radius):
    points, uv, motion = holed_plane(seed, [((30, 30), radius), ((12, 45), 3.5)])
    direction = np.array([np.cos(angle), np.sin(angle)])
    level = ramp(uv, direction)
    scan = tv.PointCloud(
        points,
        {
            "red": np.rint(255 * level).astype(np.uint8),
            "intensity": (1000 + 3000 * level).astype(np.float32),
            "classification": np.where(uv[:, 0] < SIZE / 2, 2, 6).astype(np.uint8),
            "is_ground": uv[:, 1] < SIZE / 2,
        },
    )
    result = tv.fill_holes(points)
    filled = tv.filled_cloud(scan, result)
    new = result.is_filled
    assert new.sum() > 40
    np.testing.assert_array_equal(filled.points[~new], points)
    for name, values in scan.attributes.items():  # the input's own values, untouched
        np.testing.assert_array_equal(filled.attributes[name][~new], values)
        assert filled.attributes[name].dtype == values.dtype
    truth = ramp(in_plane(filled.points[new], motion), direction)
    colour_error = np.abs(filled.attributes["red"][new] / 255 - truth)
    assert colour_error.max() <= 0.02, colour_error.max()
    intensity_error = np.abs((filled.attributes["intensity"][new] - 1000) / 3000 - truth)
    assert intensity_error.max() <= 0.02, intensity_error.max()
    # Labels are copied from the nearest input point: only values the scan has.
    assert set(np.unique(filled.attributes["classification"][new])) <= {2, 6}
    assert filled.attributes["is_ground"].dtype == bool


def test_interpolated_values_stay_within_the_rim():
    """A colour that is not linear (a sine across the hole) is filled smoothly, within the
    range the rim holds, and integer colours stay integers in range."""
    points, uv, _ = holed_plane(1, [((30, 30), 10.0)])
    wave = np.rint(127.5 + 127.5 * np.sin(uv[:, 0] / 4)).astype(np.uint8)
    result = tv.fill_holes(points)
    values = tv.new_point_attributes({"red": wave}, result)["red"]
    new = result.is_filled
    rim = np.unique(tv.knn(points, 8, result.points[new])[0])
    assert values.dtype == np.uint8 and len(values) == len(result.points)
    assert wave[rim].min() <= values[new].min() and values[new].max() <= wave[rim].max()
    # Smooth: neighbouring new points differ about as much as neighbouring input points.
    pairs = tv.knn(result.points[new], 1)[0][:, 0]
    step_new = np.abs(values[new].astype(float) - values[new][pairs]).mean()
    step_input = np.abs(wave.astype(float) - wave[tv.knn(points, 1)[0][:, 0]]).mean()
    assert step_new <= 2 * step_input + 1


def test_no_hole_means_no_new_attributes():
    points, _, _ = holed_plane(2, [])
    scan = tv.PointCloud(points, {"red": np.zeros(len(points), np.uint8)})
    result = tv.fill_holes(points)
    filled = tv.filled_cloud(scan, result)
    assert len(filled) == len(points) and filled.attributes["red"].shape == (len(points),)


def tvfill(*args):
    return subprocess.run(
        [sys.executable, "-m", "tvfill_rs.cli", *map(str, args)], capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize("suffix", [".las", ".e57"])
def test_fill_command_carries_colour_and_intensity(tmp_path, suffix):
    """A coloured scan through `tvfill fill`: LAS with 16-bit colour and integer intensity, E57
    with 8-bit colour and float intensity; the new points' values within 2 % of the ramp."""
    points, uv, motion = holed_plane(3, [((30, 30), 8.0), ((45, 15), 5.0)])
    level = ramp(uv, np.array([0.6, 0.8]))
    if suffix == ".las":
        colour = np.rint(65535 * level).astype(np.uint16)
        attributes = {"red": colour, "green": colour, "blue": colour, "intensity": np.rint(60000 * level)}
        attributes["intensity"] = attributes["intensity"].astype(np.uint16)
        top_colour, top_intensity = 65535, 60000
    else:
        colour = np.rint(255 * level).astype(np.uint8)
        attributes = {"red": colour, "green": colour, "blue": colour, "intensity": level.astype(np.float32)}
        top_colour, top_intensity = 255, 1
    scan, out = tmp_path / f"scan{suffix}", tmp_path / f"filled{suffix}"
    tv.write(scan, points, **attributes)
    result = tvfill("fill", scan, "-o", out, "--quiet")
    assert result.returncode == 0, result.stderr
    filled = tv.read(out)
    new = filled.attributes["is_filled"].astype(bool)
    assert new.sum() > 100
    truth = ramp(in_plane(filled.points[new], motion), np.array([0.6, 0.8]))
    for name, top in (("red", top_colour), ("blue", top_colour), ("intensity", top_intensity)):
        error = np.abs(filled.attributes[name][new] / top - truth)
        assert error.max() <= 0.02, (name, error.max())


def test_missing_values_and_mismatched_scans():
    points, _, _ = holed_plane(4, [((30, 30), 6.0)])
    result = tv.fill_holes(points)
    intensity = np.arange(len(points), dtype=np.float64)
    intensity[7] = np.nan  # a value the scanner did not measure
    filled = tv.filled_cloud(tv.PointCloud(points, {"intensity": intensity}), result)
    new = filled.attributes["intensity"][result.is_filled]
    assert set(new) <= set(intensity[np.isfinite(intensity)])  # copied from the nearest point
    with pytest.raises(tv.InvalidInputError, match="the fill's input had"):
        tv.filled_cloud(points[:-1], result)
    with pytest.raises(tv.InvalidInputError, match="rows"):
        tv.new_point_attributes({"red": np.zeros(3)}, result)
