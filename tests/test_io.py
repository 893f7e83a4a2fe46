"""Reading and writing point clouds: exact round trips, every attribute kept, clear errors."""

import numpy as np
import pytest

import tvfill_rs as tv
from tvfill_rs import io


@pytest.fixture
def cloud():
    rng = np.random.default_rng(0)
    n = 50
    points = rng.normal(size=(n, 3)) * 1e3 + [500000.0, 4000000.0, 120.0]  # georeferenced
    normals = rng.normal(size=(n, 3))
    return tv.PointCloud(
        points,
        {
            "normals": normals,
            "intensity": rng.random(n).astype(np.float32),
            "red": rng.integers(0, 256, n).astype(np.uint8),
            "label": rng.integers(-5, 5, n).astype(np.int32),
        },
    )


def assert_same(read: tv.PointCloud, written: tv.PointCloud, exact_dtypes: bool) -> None:
    assert read.points.dtype == np.float64
    assert np.array_equal(read.points, written.points)  # bit-exact
    assert set(read.attributes) == set(written.attributes)
    for name, values in written.attributes.items():
        assert np.array_equal(read.attributes[name], values), name
        if exact_dtypes:
            assert read.attributes[name].dtype == values.dtype, name


@pytest.mark.parametrize("suffix, text", [(".ply", False), (".ply", True)])
def test_ply_round_trip(tmp_path, cloud, suffix, text):
    path = tmp_path / f"cloud{suffix}"
    tv.write(path, cloud, text=text)
    assert_same(tv.read(path), cloud, exact_dtypes=True)


@pytest.mark.parametrize("suffix", [".xyz", ".txt", ".csv"])
def test_text_round_trip(tmp_path, cloud, suffix):
    path = tmp_path / f"cloud{suffix}"
    tv.write(path, cloud)
    assert_same(tv.read(path), cloud, exact_dtypes=False)


def test_write_points_with_keyword_attributes(tmp_path):
    points = np.arange(12.0).reshape(4, 3)
    tv.write(tmp_path / "a.ply", points, normals=np.ones((4, 3)), weight=np.arange(4.0))
    read = tv.read(tmp_path / "a.ply")
    assert np.array_equal(read.points, points)
    assert np.array_equal(read.normals, np.ones((4, 3)))
    assert np.array_equal(read.attributes["weight"], np.arange(4.0))


def test_plain_xyz_without_header(tmp_path):
    path = tmp_path / "plain.xyz"
    path.write_text("0 0 0 0 0 1\n1 0 0 0 0 1\n\n0,1,0,0,0,1\n")
    cloud = tv.read(path)
    assert cloud.points.tolist() == [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    assert cloud.normals.tolist() == [[0, 0, 1]] * 3
    path.write_text("0 0 0 7\n1 0 0 8\n")
    assert tv.read(path).attributes["column_3"].tolist() == [7, 8]


def test_write_is_atomic_and_leaves_no_partial_file(tmp_path):
    path = tmp_path / "out.ply"
    tv.write(path, np.zeros((3, 3)))
    before = path.read_bytes()
    with pytest.raises(ValueError):
        tv.write(path, np.zeros((3, 3)), bad=np.zeros(2))  # wrong number of rows
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["out.ply"]


@pytest.mark.parametrize(
    "name, content, error, message",
    [
        (
            "bad.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n\x00\x00",
            ValueError,
            "not a readable PLY",
        ),
        (
            "huge.ply",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\n"
            b"property double x\nproperty double y\nproperty double z\nend_header\n",
            ValueError,
            "PLY",
        ),
        (
            "noxyz.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float a\nend_header\n1\n",
            ValueError,
            "no x, y, z",
        ),
        ("words.xyz", b"1 2 3\n4 five 6\n", ValueError, "not all numbers"),
        ("ragged.xyz", b"1 2 3\n4 5\n", ValueError, "same number"),
        ("nan.xyz", b"1 2 3\nnan 5 6\n", ValueError, "NaN"),
        ("binary.xyz", b"\xff\xfe\x00\x01", ValueError, "not UTF-8"),
        ("cloud.obj", b"v 0 0 0\n", ValueError, "unknown point cloud format"),
    ],
)
def test_malformed_files_raise_clear_errors(tmp_path, name, content, error, message):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(error, match=message):
        tv.read(path)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError):
        tv.read(tmp_path / "missing.ply")
    (tmp_path / "folder.ply").mkdir()
    with pytest.raises(ValueError, match="directory"):
        tv.read(tmp_path / "folder.ply")


def test_written_files_get_the_usual_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        path = tmp_path / "cloud.ply"
        tv.write(path, np.zeros((3, 3)))
        assert path.stat().st_mode & 0o777 == 0o644  # not the temporary file's private 0600
    finally:
        os.umask(umask)


@pytest.mark.parametrize("text", [False, True])
def test_pcd_round_trip(tmp_path, cloud, text):
    path = tmp_path / "cloud.pcd"
    tv.write(path, cloud, text=text)
    assert_same(tv.read(path), cloud, exact_dtypes=True)
    assert b"normal_x" in path.read_bytes()[:300]  # PCL's names for normals


def test_pcd_malformed(tmp_path, cloud):
    path = tmp_path / "cloud.pcd"
    tv.write(path, cloud)
    raw = path.read_bytes()
    (tmp_path / "cut.pcd").write_bytes(raw[: len(raw) - 100])
    with pytest.raises(ValueError, match="truncated"):
        tv.read(tmp_path / "cut.pcd")
    huge = raw.replace(b"POINTS 50", b"POINTS 1000000000000").replace(b"WIDTH 50", b"WIDTH 1000000000000")
    (tmp_path / "huge.pcd").write_bytes(huge)
    with pytest.raises(ValueError, match="truncated"):
        tv.read(tmp_path / "huge.pcd")
    # Binary data read as compressed: its first bytes make no sense as the compressed sizes.
    (tmp_path / "compressed.pcd").write_bytes(raw.replace(b"DATA binary", b"DATA binary_compressed"))
    with pytest.raises(ValueError, match="compressed bytes claimed"):
        tv.read(tmp_path / "compressed.pcd")
    (tmp_path / "zstd.pcd").write_bytes(raw.replace(b"DATA binary", b"DATA binary_zstd"))
    with pytest.raises(ValueError, match="not supported"):
        tv.read(tmp_path / "zstd.pcd")
    (tmp_path / "noheader.pcd").write_bytes(b"hello\n")
    with pytest.raises(ValueError, match="PCD"):
        tv.read(tmp_path / "noheader.pcd")


def test_trimesh_conversion(cloud):
    trimesh = pytest.importorskip("trimesh")
    back = tv.from_trimesh(tv.to_trimesh(cloud))
    assert_same(back, cloud, exact_dtypes=True)
    mesh = trimesh.creation.box()
    vertices = tv.from_trimesh(mesh)
    assert np.array_equal(vertices.points, mesh.vertices) and vertices.normals.shape == (8, 3)


def test_open3d_conversion(cloud):
    pytest.importorskip("open3d", exc_type=ImportError)  # a wheel without its libusb is absent too
    back = tv.from_open3d(tv.to_open3d(cloud))
    assert np.array_equal(back.points, cloud.points) and np.array_equal(back.normals, cloud.normals)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_las_round_trip(tmp_path, cloud, suffix):
    pytest.importorskip("laspy")
    first = tmp_path / f"first{suffix}"
    tv.write(first, cloud)
    scanned = tv.read(first)  # as a scanner's file would be: scaled integer coordinates
    assert np.abs(scanned.points - cloud.points).max() <= 0.5e-4 + 1e-9  # rounded to the 0.1 mm scale
    np.testing.assert_array_equal(scanned.normals, cloud.normals)
    np.testing.assert_array_equal(scanned.attributes["label"], cloud.attributes["label"])
    second = tmp_path / f"second{suffix}"
    tv.write(second, scanned)
    again = tv.read(second)
    assert_same(again, scanned, exact_dtypes=True)  # a LAS file's own points come back bit for bit
    assert again.metadata == scanned.metadata


def test_las_malformed(tmp_path):
    pytest.importorskip("laspy")
    (tmp_path / "bad.las").write_bytes(b"LASF" + b"\0" * 50)
    with pytest.raises(ValueError, match="LAS"):
        tv.read(tmp_path / "bad.las")


@pytest.mark.parametrize("suffix", [".las", ".laz", ".ply"])
def test_chunks_read_and_streamed_give_the_whole_file(tmp_path, cloud, suffix):
    """`read_chunks` gives the cloud `read` gives, in order; `streamed` writes, chunk by
    chunk, the file `write` writes (a LAS file's extra dimensions with their true ranges)."""
    pytest.importorskip("laspy")
    whole = tmp_path / f"whole{suffix}"
    tv.write(whole, cloud)
    read = tv.read(whole)
    chunks = list(io.read_chunks(whole, 7))
    assert [len(c) for c in chunks] == [7] * 7 + [1]
    assert_same(io._joined(chunks), read, exact_dtypes=True)
    streamed = tmp_path / f"streamed{suffix}"
    with io.streamed(streamed, chunks[0], len(read), read.points.min(axis=0)) as write:
        for chunk in chunks:
            write(chunk)
    tv.write(tmp_path / f"again{suffix}", read)
    assert streamed.read_bytes() == (tmp_path / f"again{suffix}").read_bytes()
    if suffix != ".ply":
        import laspy

        with laspy.open(streamed) as reader:
            extra = reader.header.vlrs.get("ExtraBytesVlr")[0].extra_bytes_structs
        ranges = {s.name.decode(): (s.min[0], s.max[0]) for s in extra}
        assert ranges["label"] == (read.attributes["label"].min(), read.attributes["label"].max())
        assert ranges["nx"] == (read.normals[:, 0].min(), read.normals[:, 0].max())


def test_streamed_writes_all_it_announced_or_nothing(tmp_path, cloud):
    with pytest.raises(ValueError, match="40 points written of the 50 announced"):
        with io.streamed(tmp_path / "short.ply", cloud, 50, cloud.points.min(axis=0)) as write:
            write(tv.PointCloud(cloud.points[:40], {k: v[:40] for k, v in cloud.attributes.items()}))
    with pytest.raises(ValueError, match="more than the 50 points announced"):
        with io.streamed(tmp_path / "long.ply", cloud, 50, cloud.points.min(axis=0)) as write:
            write(cloud)
            write(cloud)
    assert list(tmp_path.iterdir()) == []
