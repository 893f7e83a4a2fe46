"""A scan filled out of core (read in chunks, filled tile by tile, written as it streams)
against the same scan filled in memory in tiles: the same statistics, the same output file."""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import seeds
from tvfill_rs import io, outofcore
from tvfill_rs.errors import FileFormatError
from tvfill_rs.scans import FillOptions, fill_file

SIZE = 150.0
LARGEST = 12.0  # max_hole_radius, as in test_tiles: tiles of a few thousand points cut the scan


def holed_bump(seed, holes=6, sampling="even"):
    """A bump (z up to 8 over a 150 x 150 patch, d about 1) with holes of radius 3.5-6, its
    points in random order (every chunk of the file then touches every tile), at a
    georeferenced offset."""
    rng = np.random.default_rng(seed)
    points = shapes.plane(SIZE, 1.0, rng)[0] if sampling == "even" else shapes.random_plane(SIZE, rng)
    points[:, 2] = 8 * np.exp(-np.sum(points[:, :2] ** 2, axis=1) / 40**2)
    for _ in range(holes):
        centre = points[rng.integers(len(points))]
        points = shapes.cut(points, centre, rng.uniform(3.5, 6.0))
    return points[rng.permutation(len(points))] + np.array([500_000.0, 4_000_000.0, 50.0])


def scan_file(path, points, seed=0):
    rng = np.random.default_rng(seed)
    io.write(path, points, intensity=rng.integers(0, 65535, len(points)).astype(np.uint16))
    return path


def whole_statistics(path, tile_points):
    """The statistics out of core (the passes of `fill_file_streamed` up to the spacing)."""
    survey = outofcore._survey(path)
    whole = outofcore._sampled(path, survey, None)
    tiles = outofcore._Tiles(path.parent / "spill", path, survey, tile_points)
    tiles.folder.mkdir(exist_ok=True)
    tiles.spill(20.0)
    return outofcore._with_spacing(tiles, whole, None)


@settings(max_examples=6, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    seed=seeds,
    sampling=st.sampled_from(["even", "random"]),
    chunk=st.integers(700, 9000),
    tile_points=st.integers(1000, 12000),
)
def test_statistics_from_chunks_are_the_whole_clouds(
    tmp_path_factory, monkeypatch, seed, sampling, chunk, tile_points
):
    monkeypatch.setattr(outofcore, "CHUNK", chunk)
    points = holed_bump(seed, sampling=sampling)
    path = scan_file(tmp_path_factory.mktemp("scan") / "scan.las", points)
    whole = whole_statistics(path, tile_points)
    in_memory = tv.Cloud.of(io.read(path).points)
    assert whole.statistics == in_memory.statistics()  # exactly, the spacing too
    np.testing.assert_array_equal(whole.spread, in_memory.spread())


@pytest.mark.parametrize("suffix", [".las", ".ply"])
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=seeds, chunk=st.integers(3000, 12000), tile_points=st.integers(3000, 9000))
def test_out_of_core_writes_the_in_memory_fill(
    tmp_path_factory, monkeypatch, suffix, seed, chunk, tile_points
):
    monkeypatch.setattr(outofcore, "CHUNK", chunk)
    folder = tmp_path_factory.mktemp("scan")
    source = scan_file(folder / f"scan{suffix}", holed_bump(seed))
    options = FillOptions(max_hole_radius=LARGEST, tile_points=tile_points)
    streamed = outofcore.fill_file_streamed(source, folder / f"streamed{suffix}", options)
    in_memory = fill_file(source, folder / f"memory{suffix}", options)
    assert streamed.tiles >= 3  # really cut
    assert streamed.new_points == int(in_memory.result.is_filled.sum()) > 0
    assert streamed.spacing == in_memory.result.detection.boundary.spacing
    assert streamed.report() == {**in_memory.report(), "output": str(folder / f"streamed{suffix}")}
    ours, theirs = io.read(folder / f"streamed{suffix}"), io.read(folder / f"memory{suffix}")
    np.testing.assert_array_equal(ours.points, theirs.points)
    assert list(ours.attributes) == list(theirs.attributes)
    for name, values in theirs.attributes.items():
        np.testing.assert_array_equal(ours.attributes[name], values, err_msg=name)
    assert (folder / f"streamed{suffix}").read_bytes() == (folder / f"memory{suffix}").read_bytes()
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [source.name, f"streamed{suffix}", f"memory{suffix}"]
    )


def test_a_bad_chunk_fails_with_its_point_and_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(outofcore, "CHUNK", 4000)
    points = holed_bump(0)
    points[15_000, 1] = np.nan  # in the fourth chunk
    source = scan_file(tmp_path / "scan.ply", points)
    with pytest.raises(FileFormatError, match="NaN or infinite values \\(first at point 15000\\)"):
        outofcore.fill_file_streamed(source, tmp_path / "out.ply", FillOptions(tile_points=5000))
    cut = tmp_path / "cut.ply"
    cut.write_bytes(source.read_bytes()[: source.stat().st_size // 2])
    with pytest.raises(FileFormatError, match="cut.ply"):
        outofcore.fill_file_streamed(cut, tmp_path / "out.ply", FillOptions(tile_points=5000))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.ply", "scan.ply"]


def test_clouds_out_of_core_does_not_take_are_filled_in_memory(tmp_path):
    """A scan that repeats points, and a random one (its holes are searched on an even
    subset): refused out of core with the reason; the command then fills them in memory."""
    points = holed_bump(1)
    repeated = scan_file(tmp_path / "repeated.las", np.vstack([points, points[:500]]))
    random = scan_file(tmp_path / "random.las", holed_bump(1, sampling="random"))
    options = FillOptions(tile_points=5000)
    with pytest.raises(outofcore.NeedsMemory, match="repeats points exactly"):
        outofcore.fill_file_streamed(repeated, tmp_path / "out.las", options)
    with pytest.raises(outofcore.NeedsMemory, match="sampled irregularly"):
        outofcore.fill_file_streamed(random, tmp_path / "out.las", options)
    command = [sys.executable, "-m", "tvfill_rs.cli", "fill", str(repeated), "-o", str(tmp_path / "out.las")]
    done = subprocess.run([*command, "--tile-points", "5000"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (
        "repeats points exactly (a fill out of core needs distinct points): filling it in memory"
        in done.stderr
    )
    fill_file(repeated, tmp_path / "memory.las", options)
    np.testing.assert_array_equal(
        io.read(tmp_path / "out.las").points, io.read(tmp_path / "memory.las").points
    )


def test_a_hole_too_large_for_the_halo_is_reported_out_of_core_too(tmp_path, monkeypatch):
    """test_tiles' hole of radius 50 that no tile holds whole: found from the tiles' boundary
    points, reported unfilled with its reason, in the in-memory fill's output file."""
    monkeypatch.setattr(outofcore, "CHUNK", 20_000)
    points, _ = shapes.plane(240.0, 1.0, np.random.default_rng(4))
    points = shapes.cut(shapes.cut(points, [5.0, -3.0, 0.0], 50.0), [-90.0, 85.0, 0.0], 4.0)
    source = scan_file(tmp_path / "scan.ply", points)
    options = FillOptions(max_hole_radius=5.0, tile_points=4000)
    streamed = outofcore.fill_file_streamed(source, tmp_path / "streamed.ply", options)
    in_memory = fill_file(source, tmp_path / "memory.ply", options)
    large = [row for row in streamed.holes if row["radius"] > 20]
    assert len(large) == 1 and large[0]["new_points"] == 0
    assert "no tile holds the whole hole" in large[0]["reason"]
    assert streamed.report() == {**in_memory.report(), "output": str(tmp_path / "streamed.ply")}
    assert (tmp_path / "streamed.ply").read_bytes() == (tmp_path / "memory.ply").read_bytes()


@pytest.mark.skipif(
    not os.environ.get("TVFILL_LARGE_SCAN"),
    reason="a 12M-point scan, about 12 minutes: set TVFILL_LARGE_SCAN=1",
)
def test_a_12m_point_scan_is_filled_out_of_core_in_bounded_memory(tmp_path):
    """`tvfill fill BIG.las -o OUT.las --tile-points 1000000` on a generated scan of 12M
    points (1,500 holes): peak resident memory under 2.5 GB, the in-memory fill's file."""
    source = scan_file(tmp_path / "big.las", shapes.height_field_scan(12_000_000, 3))
    # The command, then its process's own peak (VmHWM: ru_maxrss of a child would start from
    # this process's peak, which a child started by vfork inherits).
    then_peak = (
        "import sys; from tvfill_rs.cli import main; code = main(sys.argv[1:]); "
        "print(open('/proc/self/status').read().split('VmHWM:')[1].split()[0]); sys.exit(code)"
    )
    arguments = [
        "fill",
        str(source),
        "-o",
        str(tmp_path / "streamed.las"),
        "--tile-points",
        "1000000",
        "--quiet",
    ]
    done = subprocess.run([sys.executable, "-c", then_peak, *arguments], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    peak = int(done.stdout.split()[-1]) * 1024
    assert peak < 2.5 * 2**30, f"peak resident memory {peak / 2**30:.2f} GiB"
    fill_file(source, tmp_path / "memory.las", FillOptions(tile_points=1_000_000))
    assert (tmp_path / "streamed.las").read_bytes() == (tmp_path / "memory.las").read_bytes()
