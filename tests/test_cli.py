"""The tvfill command line, driven as a user would: through subprocess."""

import json
import subprocess
import sys

import numpy as np
import pytest

import tvfill_rs as tv
from tests.support import shapes


def tvfill(*args):
    return subprocess.run(
        [sys.executable, "-m", "tvfill_rs.cli", *map(str, args)], capture_output=True, text=True, timeout=300
    )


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


def test_detect_on_an_irregular_scan_says_so(tmp_path):
    points = shapes.cut(shapes.random_plane(60.0, np.random.default_rng(2)), [3.0, -2.0, 0.0], 9.0)
    scan, out, report = tmp_path / "scan.ply", tmp_path / "out.ply", tmp_path / "holes.json"
    tv.write(scan, points)
    result = tvfill("detect", scan, "-o", out, "--json", report)
    assert result.returncode == 0, result.stderr
    assert "1 hole(s), 1 border(s)" in result.stdout and "sampled irregularly" in result.stdout
    found = json.loads(report.read_text())
    assert 0 < found["even_subset"] < len(points) and found["spacing"] > 1.5 * tv.spacing(points)
    cloud = tv.read(out)
    np.testing.assert_array_equal(cloud.points, points)
    assert np.count_nonzero(cloud.attributes["hole_id"] == 0) == found["holes"][0]["boundary_points"]


@pytest.mark.parametrize("command", ["detect", "fill"])
@pytest.mark.parametrize(
    "case", ["missing", "same", "directory", "empty", "nan", "text", "truncated", "huge"]
)
def test_bad_input(holed_plane, tmp_path, case, command):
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
    elif case == "text":
        source, expected = tmp_path / "words.xyz", "number"
        source.write_text("1 2 3\n1 x 3\n")
    elif case == "truncated":
        source, expected = tmp_path / "cut.ply", "end-of-file"
        source.write_bytes(scan.read_bytes()[: scan.stat().st_size // 2])
    else:  # a header that claims 10^12 vertices
        source, expected = tmp_path / "huge.ply", "PLY"
        head, body = scan.read_bytes().split(b"end_header\n", 1)
        head = head.replace(f"element vertex {len(tv.read(scan))}".encode(), b"element vertex 1000000000000")
        source.write_bytes(head + b"end_header\n" + body)
    before = scan.read_bytes()
    result = tvfill(command, source, "-o", out)
    assert result.returncode == 2
    assert expected in result.stderr.lower() or expected in result.stderr
    assert "Traceback" not in result.stderr
    problems = [line for line in result.stderr.splitlines() if not line.startswith("tvfill: ")]
    assert len(problems) == 1  # one line of error; the others are progress ("tvfill: reading ...")
    assert scan.read_bytes() == before
    if case != "same":
        assert not out.exists()


def test_fill_keeps_every_point_and_attribute(holed_plane, tmp_path):
    scan, points = holed_plane
    out, report, picture = tmp_path / "filled.ply", tmp_path / "report.json", tmp_path / "holes.png"
    result = tvfill("fill", scan, "-o", out, "--report", report, "--png", picture)
    assert result.returncode == 0, result.stderr
    cloud = tv.read(out)
    n = len(points)
    np.testing.assert_array_equal(cloud.points[:n], points)
    filled = cloud.attributes["is_filled"].astype(bool)
    assert not filled[:n].any() and filled[n:].all() and filled.sum() > 50
    np.testing.assert_array_equal(cloud.attributes["intensity"][:n], np.arange(n, dtype=np.float32))
    assert np.abs(cloud.points[n:, 2]).max() < 1e-9  # on the plane
    assert json.loads(report.read_text())["new_points"] == filled.sum()
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fill_leaves_holes_larger_than_asked_alone(holed_plane, tmp_path):
    scan, _ = holed_plane  # holes of radius 4 and 6
    out, report = tmp_path / "filled.ply", tmp_path / "report.json"
    result = tvfill("fill", scan, "-o", out, "--report", report, "--max-hole-radius", 5, "--quiet")
    assert result.returncode == 0, result.stderr
    holes = sorted(json.loads(report.read_text())["holes"], key=lambda h: h["radius"])
    assert len(holes) == 2 and holes[0]["radius"] <= 5 < holes[1]["radius"]  # measured to the rim
    assert holes[0]["new_points"] > 0 and holes[1]["new_points"] == 0
    assert (holes[0]["method"], holes[0]["reason"]) == ("front", "")
    assert holes[1]["method"] == "none" and "max_hole_radius" in holes[1]["reason"]
    bad = tvfill("fill", scan, "-o", tmp_path / "other.ply", "--max-hole-radius", -1)
    assert bad.returncode != 0 and "max_hole_radius" in bad.stderr


def test_xyz_round_trip_through_fill(tmp_path):
    plane, _ = shapes.plane(30.0, 1.0, np.random.default_rng(1))
    points = shapes.cut(plane, [0, 0, 0], 5) + [500000.0, 4000000.0, 10.0]  # georeferenced
    source = tmp_path / "scan.xyz"
    tv.write(source, points)
    out = tmp_path / "out.csv"
    assert tvfill("fill", source, "-o", out, "--quiet").returncode == 0
    cloud = tv.read(out)
    np.testing.assert_array_equal(cloud.points[: len(points)], points)
    assert np.abs(cloud.points[len(points) :, 2] - 10.0).max() < 1e-6


def test_demo(tmp_path):
    import time

    start = time.perf_counter()
    result = tvfill("demo", "--out", tmp_path / "demo")
    assert result.returncode == 0, result.stderr
    assert time.perf_counter() - start < 60
    for name in ("I", "II", "III", "IV", "V"):
        assert any(line.startswith(name + " ") for line in result.stdout.splitlines())
    assert (tmp_path / "demo" / "demo.png").stat().st_size > 10_000
    assert "I (plane)" in (tmp_path / "demo" / "demo_report.html").read_text()
    cloud = tv.read(tmp_path / "demo" / "demo_filled.ply")
    assert cloud.attributes["is_filled"].sum() > 150


def _point_triangle_distance(p, a, b, c):
    """Independent exact distance: the plane if the foot is inside, else the nearest edge."""
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal)
    foot = p - ((p - a) @ normal) * normal
    # Barycentric coordinates of the foot by areas.
    area = np.cross(b - a, c - a) @ normal
    u = np.cross(c - b, foot - b) @ normal / area
    v = np.cross(a - c, foot - c) @ normal / area
    if u >= 0 and v >= 0 and u + v <= 1:
        return abs((p - a) @ normal)

    def segment(x, y):
        t = np.clip((p - x) @ (y - x) / ((y - x) @ (y - x)), 0, 1)
        return np.linalg.norm(p - (x + t * (y - x)))

    return min(segment(a, b), segment(b, c), segment(c, a))


def test_eval_matches_brute_force(tmp_path):
    from tvfill_rs.evaluate import distance_to_mesh

    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(30, 3)) * 5
    faces = np.array([rng.choice(30, 3, replace=False) for _ in range(40)])
    queries = rng.normal(size=(200, 3)) * 6
    expected = np.array([min(_point_triangle_distance(q, *vertices[f]) for f in faces) for q in queries])
    np.testing.assert_allclose(distance_to_mesh(queries, vertices, faces), expected, rtol=0, atol=1e-9)
    # The command line reports the same numbers.
    mesh = tmp_path / "mesh.off"
    mesh.write_text(
        "OFF\n30 40 0\n"
        + "\n".join(" ".join(f"{x:.17g}" for x in v) for v in vertices)
        + "\n"
        + "\n".join("3 " + " ".join(map(str, f)) for f in faces)
        + "\n"
    )
    cloud = tmp_path / "cloud.ply"
    tv.write(
        cloud, np.vstack([vertices, queries]), is_filled=np.r_[np.zeros(30), np.ones(200)].astype(np.uint8)
    )
    result = tvfill("eval", cloud, "--reference", mesh, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["max_error"] == pytest.approx(expected.max(), abs=1e-9)
    assert report["mean_error"] == pytest.approx(expected.mean(), abs=1e-9)


def test_fill_a_laz_scan_keeps_its_points_exactly(holed_plane, tmp_path):
    pytest.importorskip("laspy")
    scan, points = holed_plane
    laz = tmp_path / "scan.laz"
    tv.write(laz, tv.read(scan))
    original = tv.read(laz)
    out = tmp_path / "filled.laz"
    result = tvfill("fill", laz, "-o", out, "--quiet")
    assert result.returncode == 0, result.stderr
    filled = tv.read(out)
    n = len(original)
    np.testing.assert_array_equal(filled.points[:n], original.points)
    np.testing.assert_array_equal(filled.attributes["intensity"][:n], original.attributes["intensity"])
    assert filled.attributes["is_filled"][n:].all() and len(filled) > n + 50


def test_fill_a_batch_goes_on_past_a_bad_scan(holed_plane, tmp_path):
    """Several scans into a folder: each output named after its input, a bad scan reported in
    one line and in the JSON report while the others are filled, status 2 at the end."""
    scan, points = holed_plane
    other = tmp_path / "other.xyz"
    plane, _ = shapes.plane(30.0, 1.0, np.random.default_rng(2))
    tv.write(other, shapes.cut(plane, [2, 2, 0], 5))
    bad = tmp_path / "bad.xyz"
    bad.write_text("1 2 3\n1 x 3\n")
    folder, report = tmp_path / "filled", tmp_path / "report.json"
    before = [p.read_bytes() for p in (scan, other, bad)]
    result = tvfill("fill", scan, bad, other, "-o", folder, "--quiet", "--report", report)
    assert result.returncode == 2
    assert (
        result.stderr.count("error") == 1 and "bad.xyz" in result.stderr and "Traceback" not in result.stderr
    )
    assert "2 of 3 scans done, 1 failed" in result.stdout
    assert sorted(p.name for p in folder.iterdir()) == ["other_filled.xyz", "scan_filled.ply"]
    np.testing.assert_array_equal(tv.read(folder / "scan_filled.ply").points[: len(points)], points)
    scans = json.loads(report.read_text())["scans"]
    assert [("error" in s, s["input"]) for s in scans] == [
        (False, str(scan)),
        (True, str(bad)),
        (False, str(other)),
    ]
    assert scans[0]["new_points"] > 20 and scans[2]["new_points"] > 20
    assert [p.read_bytes() for p in (scan, other, bad)] == before


def test_batch_refuses_clashing_outputs_before_any_work(holed_plane, tmp_path):
    scan, _ = holed_plane
    twin = tmp_path / "copy" / scan.name
    twin.parent.mkdir()
    twin.write_bytes(scan.read_bytes())
    clash = tvfill("detect", scan, twin, "-o", tmp_path / "out")
    assert clash.returncode == 2 and "would both be written" in clash.stderr
    assert not (tmp_path / "out").exists()
    other = tmp_path / "other.ply"
    other.write_bytes(scan.read_bytes())
    onto_a_file = tvfill("fill", scan, other, "-o", tmp_path / "x.ply")  # several inputs, one file
    assert onto_a_file.returncode == 2 and "folder" in onto_a_file.stderr
    assert not (tmp_path / "x.ply").exists()


def test_progress_starts_within_a_second_on_a_large_scan(tmp_path):
    """On a 4M-point scan the first progress line (reading) comes within a second of the start;
    the run is stopped there."""
    import time

    grid = np.arange(2000.0)
    u, v = np.meshgrid(grid, grid)
    scan = tmp_path / "large.ply"
    tv.write(scan, np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size)]))
    start = time.perf_counter()
    with subprocess.Popen(
        [sys.executable, "-m", "tvfill_rs.cli", "fill", str(scan), "-o", str(tmp_path / "out.ply")],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    ) as process:
        try:
            first = process.stderr.readline()
            elapsed = time.perf_counter() - start
        finally:
            process.kill()
    assert first.startswith("tvfill: reading") and str(scan) in first
    assert elapsed < 1.0, elapsed


def test_progress_on_a_terminal_and_in_a_pipe():
    import io as text_io

    from tvfill_rs.progress import Progress

    class Terminal(text_io.StringIO):
        def isatty(self):
            return True

    for stream in (Terminal(), text_io.StringIO()):
        progress = Progress(stream=stream)
        with progress.stage("reading scan.ply"):
            pass
        steps = progress.steps("filling holes", 2, "hole")
        steps.done("closed, 40 points")
        steps.done("island, 12 points")
        steps.close()
        text = stream.getvalue()
        assert "reading scan.ply" in text and "filling holes" in text
        if isinstance(stream, Terminal):
            assert "2/2" in text and "\r" in text  # tqdm's bar, redrawn in place
        else:
            assert "\r" not in text and text.count("\n") == 4  # plain lines: start, end, two holes
            assert "filling holes: 2/2 holes (island, 12 points)" in text
    quiet = text_io.StringIO()
    with Progress(False, stream=quiet).stage("reading"):
        pass
    assert quiet.getvalue() == ""
