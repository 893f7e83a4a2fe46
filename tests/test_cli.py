"""The tvfill command line, driven as a user would: through subprocess."""

import json
import subprocess
import sys

import numpy as np
import pytest
import shapes

import tvfill_rs as tv


def tvfill(*args):
    return subprocess.run([sys.executable, "-m", "tvfill_rs.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture
def holed_plane(tmp_path):
    plane, _ = shapes.plane(40.0, 1.0, np.random.default_rng(0))
    points = shapes.cut(shapes.cut(plane, [5, 5, 0], 4), [-8, -3, 0], 6)
    path = tmp_path / "scan.ply"
    tv.write(path, points, intensity=np.arange(len(points), dtype=np.float32))
    return path, points


def test_detect_writes_cloud_and_report(holed_plane, tmp_path):
    scan, points = holed_plane
    out, report = tmp_path / "out.ply", tmp_path / "holes.json"
    result = tvfill("detect", scan, "-o", out, "--json", report)
    assert result.returncode == 0, result.stderr
    assert "2 hole(s), 1 border(s)" in result.stdout
    cloud = tv.read(out)
    np.testing.assert_array_equal(cloud.points, points)  # every input point, bit for bit
    np.testing.assert_array_equal(cloud.attributes["intensity"], np.arange(len(points), dtype=np.float32))
    assert set(np.unique(cloud.attributes["hole_id"])) == {-1, 0, 1}
    assert cloud.attributes["boundary"].sum() > 50
    holes = json.loads(report.read_text())["holes"]
    assert sorted(round(h["radius"]) for h in holes) == [5, 7]


@pytest.mark.parametrize("case", ["missing", "same", "directory", "empty", "nan", "text"])
def test_detect_bad_input(holed_plane, tmp_path, case):
    scan, _ = holed_plane
    out = tmp_path / "out.ply"
    if case == "missing":
        source, expected = tmp_path / "nope.ply", "no such file"
    elif case == "same":
        source, out, expected = scan, scan, "refusing to overwrite"
    elif case == "directory":
        source, expected = tmp_path, "directory"
        source = tmp_path / "folder.ply"
        source.mkdir()
    elif case == "empty":
        source, expected = tmp_path / "empty.xyz", "empty"
        source.write_text("")
    elif case == "nan":
        source, expected = tmp_path / "nan.xyz", "NaN"
        source.write_text("0 0 0\n1 nan 0\n" * 20)
    else:
        source, expected = tmp_path / "words.xyz", "number"
        source.write_text("1 2 3\n1 x 3\n")
    before = scan.read_bytes()
    result = tvfill("detect", source, "-o", out)
    assert result.returncode == 2
    assert expected in result.stderr.lower() or expected in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert scan.read_bytes() == before
    if case != "same":
        assert not out.exists()
