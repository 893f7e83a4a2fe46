"""Hostile files for every reader: generated and mutated PLY (ascii, binary of both endians),
PCD (ascii, binary, binary_compressed), XYZ/TXT/CSV and LAS/LAZ give a cloud of finite points
or a one-line TvfillError naming the file, quickly, never a crash, a hang or another error."""

import re
import resource
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support.lzf import compress

POINTS = 60


def _cloud():
    rng = np.random.default_rng(0)
    points = rng.uniform(-5, 5, (POINTS, 3))
    return points, {
        "intensity": rng.random(POINTS).astype(np.float32),
        "label": np.arange(POINTS, dtype=np.uint8),
    }


def _pcd_compressed(points, intensity):
    """A binary_compressed PCD (PCL's LZF-compressed columns) written by hand."""
    columns = b"".join(np.ascontiguousarray(c, dtype="<f4").tobytes() for c in (*points.T, intensity))
    packed = compress(columns)
    header = (
        "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
        f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\n"
        "DATA binary_compressed\n"
    )
    return header.encode() + struct.pack("<II", len(packed), len(columns)) + packed


def seed_files(folder: Path) -> dict[str, bytes]:
    """One valid file per reader and variant, by name (the suffix picks the reader)."""
    from plyfile import PlyData, PlyElement

    points, attributes = _cloud()
    made = {}
    for name, kwargs in (("ascii.ply", {"text": True}), ("binary.ply", {})):
        tv.write(folder / name, points, **attributes, **kwargs)
        made[name] = (folder / name).read_bytes()
    table = np.empty(POINTS, dtype=[("x", ">f8"), ("y", ">f8"), ("z", ">f8")])
    table["x"], table["y"], table["z"] = points.T
    PlyData([PlyElement.describe(table, "vertex")], byte_order=">").write(str(folder / "big_endian.ply"))
    made["big_endian.ply"] = (folder / "big_endian.ply").read_bytes()
    for name, kwargs in (("ascii.pcd", {"text": True}), ("binary.pcd", {})):
        tv.write(folder / name, points, **attributes, **kwargs)
        made[name] = (folder / name).read_bytes()
    made["compressed.pcd"] = _pcd_compressed(points, attributes["intensity"])
    for name in ("cloud.xyz", "cloud.txt", "cloud.csv", "cloud.las", "cloud.laz"):
        tv.write(folder / name, points, **attributes)
        made[name] = (folder / name).read_bytes()
    return made


SEEDS = {}


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    if not SEEDS:
        SEEDS.update(seed_files(tmp_path_factory.mktemp("seeds")))
    return SEEDS


def test_every_seed_reads_back(seeds, tmp_path):
    points, _ = _cloud()
    for name, data in seeds.items():
        path = tmp_path / name
        path.write_bytes(data)
        cloud = tv.read(path)
        np.testing.assert_allclose(cloud.points, points, atol=1e-3 if name.startswith("cloud.la") else 1e-6)


# Mutations of a valid file: each takes the bytes and a draw of integers.
def _truncate(data, draw):
    return data[: draw(st.integers(0, max(len(data) - 1, 0)))]


def _flip(data, draw):
    if not data:
        return data
    data = bytearray(data)
    for at in draw(st.lists(st.integers(0, len(data) - 1), min_size=1, max_size=12)):
        data[at] ^= draw(st.integers(1, 255))
    return bytes(data)


_NUMBER = re.compile(rb"(?<![\w.])\d+(?![\w.])")


def _lie_about_a_number(data, draw):
    """A number of the header (a count, a size, a width) replaced by a lie."""
    head = data[:2048]
    numbers = list(_NUMBER.finditer(head))
    if not numbers:
        return data
    chosen = numbers[draw(st.integers(0, len(numbers) - 1))]
    lie = draw(
        st.sampled_from(
            [b"1000000000000", b"-5", b"0", b"4294967295", b"99999999999999999999", b"1e12", b"nan"]
        )
    )
    return data[: chosen.start()] + lie + data[chosen.end() :]


def _header_words(data, draw):
    """A word of the header replaced: an unknown type, a duplicate property, non-UTF-8 bytes."""
    replacements = [
        (b"float", b"quaternion"),
        (b"double", b"float128"),
        (b"property float y", b"property float x"),
        (b"property double y", b"property double x"),
        (b"TYPE F", b"TYPE Q"),
        (b"FIELDS x y", b"FIELDS x x"),
        (b"SIZE 4", b"SIZE 3"),
        (b"vertex", b"vert\xff\xfe"),
        (b"x", b"\xc3\x28"),
        (b"binary_compressed", b"binary_zstd"),
    ]
    old, new = draw(st.sampled_from(replacements))
    return data.replace(old, new, 1)


def _non_finite(data, draw):
    """A data value of a text file replaced by nan or inf."""
    tokens = list(re.finditer(rb"-?\d+\.\d+(e[-+]?\d+)?", data))
    if not tokens:
        return data
    chosen = tokens[draw(st.integers(0, len(tokens) - 1))]
    return (
        data[: chosen.start()]
        + draw(st.sampled_from([b"nan", b"inf", b"-inf", b"1e400"]))
        + data[chosen.end() :]
    )


MUTATIONS = [_truncate, _flip, _lie_about_a_number, _header_words, _non_finite]
SEED_NAMES = [
    "ascii.ply",
    "binary.ply",
    "big_endian.ply",
    "ascii.pcd",
    "binary.pcd",
    "compressed.pcd",
    "cloud.xyz",
    "cloud.txt",
    "cloud.csv",
    "cloud.las",
    "cloud.laz",
]


@pytest.mark.parametrize("name", SEED_NAMES)
@settings(max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_files_read_or_fail_in_one_line(seeds, tmp_path, name, data):
    content = seeds[name]
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        mutation = data.draw(st.sampled_from(MUTATIONS), label="mutation")
        content = mutation(content, data.draw)
    path = tmp_path / f"hostile_{name}"
    path.write_bytes(content)
    memory_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    try:
        cloud = tv.read(path)
    except tv.TvfillError as error:
        message = str(error)
        assert "\n" not in message.strip() and path.name in message, message
    else:
        assert cloud.points.dtype == np.float64 and np.isfinite(cloud.points).all()
        for values in cloud.attributes.values():
            assert len(values) == len(cloud)
    assert time.perf_counter() - start < 5.0
    grown_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - memory_before
    assert grown_kb < 500_000, f"reading {path.name} took {grown_kb // 1024} MB"
