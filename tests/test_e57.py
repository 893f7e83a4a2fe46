"""E57: exact round trips of coordinates and attributes, several scans, other writers' files,
and a one-line error for a malformed file."""

import subprocess
import sys

import numpy as np
import pytest

import tvfill_rs as tv

pye57 = pytest.importorskip("pye57")  # installed with the test extras


def georeferenced(count, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(count, 3)) * 20 + np.array([500000.123456789, 4000000.987654321, 312.5])


def test_round_trip_is_exact(tmp_path):
    points = georeferenced(2000)
    rng = np.random.default_rng(1)
    colour = rng.integers(0, 256, (2000, 3)).astype(np.uint8)
    attributes = {
        "red": colour[:, 0],
        "green": colour[:, 1],
        "blue": colour[:, 2],
        "intensity": rng.random(2000).astype(np.float32),
        "normals": rng.normal(size=(2000, 3)),
        "is_filled": (colour[:, 0] > 128).astype(np.uint8),
        "confidence": rng.random(2000),
        "hole_id": rng.integers(-1, 40, 2000).astype(np.int32),
        "gps_time": rng.random(2000) * 1e9,
    }
    path = tmp_path / "scan.e57"
    tv.write(path, points, **attributes)
    cloud = tv.read(path)
    assert cloud.points.tobytes() == points.tobytes()  # bit for bit
    assert set(cloud.attributes) == set(attributes)
    for name, values in attributes.items():
        np.testing.assert_array_equal(cloud.attributes[name], values, err_msg=name)
        assert cloud.attributes[name].dtype == values.dtype, name


def test_other_readers_read_our_file(tmp_path):
    points = georeferenced(500)
    colour = np.arange(500, dtype=np.int64) % 256
    path = tmp_path / "scan.e57"
    tv.write(path, points, red=colour.astype(np.uint8), green=colour, blue=colour, intensity=np.ones(500))
    scan = pye57.E57(str(path)).read_scan(0, colors=True, intensity=True, ignore_missing_fields=True)
    theirs = np.column_stack([scan["cartesianX"], scan["cartesianY"], scan["cartesianZ"]])
    assert theirs.tobytes() == points.tobytes()
    np.testing.assert_array_equal(scan["colorGreen"], colour)


def test_several_scans_and_poses(tmp_path):
    """Scans written by pye57 with a pose each are read in the file's frame, as one cloud with
    scan_id, or one scan by its number."""
    path = tmp_path / "views.e57"
    writer = pye57.E57(str(path), mode="w")
    local = np.random.default_rng(2).random((300, 3)) * 10
    turn = np.array([np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)])  # a quarter turn about z, as w x y z
    for shift in ([0.0, 0.0, 0.0], [100.0, 5.0, 1.0]):
        writer.write_scan_raw(
            {"cartesianX": local[:, 0], "cartesianY": local[:, 1], "cartesianZ": local[:, 2]},
            rotation=turn,
            translation=np.array(shift),
        )
    writer.close()
    cloud = tv.read(path)
    assert len(cloud) == 600
    np.testing.assert_array_equal(np.unique(cloud.attributes["scan_id"]), [0, 1])
    angle = np.pi / 4
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    # pye57 writes coordinates in single precision: compare to float32's resolution.
    expected = local.astype(np.float32).astype(np.float64) @ rotation.T + np.array([100.0, 5.0, 1.0])
    second = tv.read(path, scan=1)
    np.testing.assert_allclose(second.points, expected, atol=1e-5)
    assert "scan_id" not in second.attributes
    with pytest.raises(tv.FileFormatError, match="no scan 2"):
        tv.read(path, scan=2)


def test_several_scans_are_written_back_as_several(tmp_path):
    points = georeferenced(900)
    ids = (np.arange(900) % 3).astype(np.int32)
    path = tmp_path / "three.e57"
    tv.write(path, points, scan_id=ids)
    cloud = tv.read(path)
    assert len(pye57.E57(str(path)).data3d) == 3
    order = np.argsort(ids, kind="stable")
    assert cloud.points.tobytes() == points[order].tobytes()
    np.testing.assert_array_equal(cloud.attributes["scan_id"], ids[order])


@pytest.mark.parametrize("damage", ["noise", "truncated", "text", "empty"])
def test_malformed_file_is_one_line_error(tmp_path, damage):
    good = tmp_path / "good.e57"
    tv.write(good, georeferenced(3000), intensity=np.ones(3000))
    bad = tmp_path / "bad.e57"
    if damage == "noise":
        data = bytearray(good.read_bytes())
        rng = np.random.default_rng(0)
        for at in rng.integers(48, len(data), 200):
            data[at] ^= 0xFF
        bad.write_bytes(bytes(data))
    elif damage == "truncated":
        bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    elif damage == "text":
        bad.write_text("x y z\n1 2 3\n")
    else:
        bad.write_bytes(b"")
    with pytest.raises(tv.FileFormatError, match="bad.e57"):
        tv.read(bad)
    result = subprocess.run(
        [sys.executable, "-m", "tvfill_rs.cli", "fill", str(bad), "-o", str(tmp_path / "out.e57")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    errors = [line for line in result.stderr.splitlines() if not line.startswith("tvfill: ")]
    assert len(errors) == 1 and "bad.e57" in errors[0], result.stderr
    assert not (tmp_path / "out.e57").exists()
