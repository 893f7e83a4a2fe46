"""Reading and writing point clouds: PLY and PCD (ascii and binary), LAS/LAZ, E57 and
XYZ/TXT/CSV text.

Every per-point property survives a round trip: coordinates as float64, normals as
``nx ny nz``, every other vertex property under its own name and (in PLY) its own dtype.
Writes are atomic: a temporary file in the target folder is renamed over the target only
once it is complete, so a failed write never leaves a half-written file behind.
"""

from __future__ import annotations

import os
import struct
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from . import _validate
from ._e57 import read_e57, write_e57
from .errors import FileFormatError, InvalidInputError, first_line

_TEXT_SUFFIXES = {".xyz", ".txt", ".csv"}
#: Every point cloud suffix read and written here.
CLOUD_SUFFIXES = (".ply", ".pcd", ".las", ".laz", ".e57", ".xyz", ".txt", ".csv")
_NORMAL_NAMES = ("nx", "ny", "nz")


@dataclass
class PointCloud:
    """Points and their per-point attributes.

    ``points`` is ``(n, 3)`` float64 in model units. ``attributes`` maps a name to an array
    with ``n`` rows: ``normals`` is ``(n, 3)``, every other attribute ``(n,)``.
    """

    points: NDArray[np.float64]
    attributes: dict[str, NDArray[Any]] = field(default_factory=dict)
    #: What a format needs to write the same file again (LAS: point format, scales, offsets).
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.points)

    @property
    def normals(self) -> NDArray[np.float64] | None:
        """The ``(n, 3)`` normals, if the cloud has them."""
        return self.attributes.get("normals")


def _columns(cloud: PointCloud) -> list[tuple[str, NDArray[Any]]]:
    """The cloud as named one-dimensional columns, in file order."""
    columns: list[tuple[str, NDArray[Any]]] = [(axis, cloud.points[:, i]) for i, axis in enumerate("xyz")]
    for name, values in cloud.attributes.items():
        values = np.asarray(values)
        if name == "normals":
            columns += [(n, values[:, i]) for i, n in enumerate(_NORMAL_NAMES)]
        elif values.ndim == 1:
            columns.append((name, values))
        else:
            columns += [(f"{name}_{i}", values[:, i]) for i in range(values.shape[1])]
    return columns


def _from_columns(columns: dict[str, NDArray[Any]], source: str) -> PointCloud:
    missing = [axis for axis in "xyz" if axis not in columns]
    if missing:
        raise FileFormatError(f"{source}: no {', '.join(missing)} coordinate column")
    points = np.column_stack([np.asarray(columns.pop(axis), dtype=np.float64) for axis in "xyz"])
    attributes: dict[str, NDArray[Any]] = {}
    if all(n in columns for n in _NORMAL_NAMES):
        attributes["normals"] = np.column_stack(
            [np.asarray(columns.pop(n), np.float64) for n in _NORMAL_NAMES]
        )
    attributes.update(columns)
    return PointCloud(points, attributes)


def _cloud(points: Any, attributes: dict[str, Any]) -> PointCloud:
    metadata: dict[str, Any] = {}
    if isinstance(points, PointCloud):
        merged = {**points.attributes, **attributes}
        metadata = points.metadata
        points = points.points
    else:
        merged = attributes
    array = _validate.points(points, min_count=0)
    checked: dict[str, NDArray[Any]] = {}
    for name, values in merged.items():
        values = np.asarray(values)
        if values.ndim not in (1, 2) or len(values) != len(array):
            raise InvalidInputError(
                f"attribute {name!r} must have {len(array)} rows, got shape {values.shape}"
            )
        if name == "normals" and values.shape[1:] != (3,):
            raise InvalidInputError(
                f"attribute 'normals' must have shape ({len(array)}, 3), got {values.shape}"
            )
        checked[name] = values
    return PointCloud(array, checked, metadata)


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return "ply"
    if suffix == ".pcd":
        return "pcd"
    if suffix in (".las", ".laz"):
        return "las"
    if suffix == ".e57":
        return "e57"
    if suffix in _TEXT_SUFFIXES:
        return "csv" if suffix == ".csv" else "text"
    raise FileFormatError(f"{path}: unknown point cloud format {suffix!r} (use {', '.join(CLOUD_SUFFIXES)})")


def read(path: str | os.PathLike[str], *, scan: int | None = None) -> PointCloud:
    """Reads a point cloud from PLY or PCD (ascii or binary), LAS/LAZ, E57 or XYZ/TXT/CSV text.

    An E57 file of several scans is read as one cloud with a ``scan_id`` attribute, or only
    its scan number `scan` (from 0).

    Text files hold one point per line (``x y z [nx ny nz] [more...]``, separated by spaces,
    tabs or commas); a first line of names (optionally after ``#``) names the columns,
    otherwise 6 columns are read as points and normals and extra ones as ``column_3, ...``.
    Raises ``FileNotFoundError`` for a missing file and :class:`FileFormatError` (a
    ``ValueError``) for a malformed one.
    """
    path = Path(path)
    kind = _format(path)
    if path.is_dir():
        raise FileFormatError(f"{path} is a directory, not a point cloud file")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if scan is not None and kind != "e57":
        raise FileFormatError(f"{path}: only E57 files hold several scans to choose from")
    if kind == "e57":
        columns, names = read_e57(path, scan)
        cloud = _from_columns(columns, str(path))
        cloud.metadata["e57"] = {"scans": names}
    else:
        reader = {"ply": _read_ply, "pcd": _read_pcd, "las": _read_las}.get(kind, _read_text)
        cloud = reader(path)
    _check_finite(cloud.points, path, 0)
    return cloud


def _check_finite(points: NDArray[np.float64], path: Path, first: int) -> None:
    """Refuses coordinates that are not finite (`points` from point number `first` on)."""
    finite = np.isfinite(points).all(axis=1)
    if not finite.all():
        row = first + int(np.argmin(finite))
        raise FileFormatError(f"{path}: coordinates contain NaN or infinite values (first at point {row})")


def _read_ply(path: Path) -> PointCloud:
    from plyfile import PlyData

    try:
        data = PlyData.read(str(path))
        vertex = data["vertex"]
        columns = {prop.name: np.asarray(vertex[prop.name]) for prop in vertex.properties}
    except Exception as error:  # plyfile raises many types for a malformed file
        raise FileFormatError(f"{path}: not a readable PLY point cloud ({error})") from None
    return _from_columns(columns, str(path))


def _split(line: str) -> list[str]:
    return line.replace(",", " ").split()


def _read_text(path: Path) -> PointCloud:
    with open(path, encoding="utf-8", errors="strict") as handle:
        try:
            lines = [line for line in handle if line.strip()]
        except UnicodeDecodeError:
            raise FileFormatError(f"{path}: not a text point cloud (not UTF-8 text)") from None
    names: list[str] | None = None
    if lines:
        first = _split(lines[0].lstrip("#"))
        try:
            [float(token) for token in first]
        except ValueError:
            names, lines = first, lines[1:]
    rows = [_split(line) for line in lines if not line.lstrip().startswith("#")]
    width = len(rows[0]) if rows else len(names or "xyz")
    for number, row in enumerate(rows):
        if len(row) != width or width < 3:
            raise FileFormatError(
                f"{path}: every line needs the same number (at least 3) of columns; "
                f"data line {number + 1} has {len(row)}"
            )
    try:
        table = np.array([[float(t) for t in row] for row in rows], dtype=np.float64).reshape(
            len(rows), width
        )
    except ValueError as error:
        raise FileFormatError(f"{path}: a line is not all numbers ({error})") from None
    if names is None:
        names = list(("x", "y", "z", *_NORMAL_NAMES)) if table.shape[1] == 6 else ["x", "y", "z"]
        names += [f"column_{i}" for i in range(len(names), table.shape[1])]
    if len(names) != table.shape[1]:
        raise FileFormatError(
            f"{path}: the header names {len(names)} columns but lines have {table.shape[1]}"
        )
    return _from_columns({name: table[:, i] for i, name in enumerate(names)}, str(path))


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside `path` to write to (for writers that open files themselves);
    it replaces `path` once the block is done, and is removed if the block fails. The new
    file gets the usual permissions (0666 less the umask), not the temporary file's 0600."""
    folder = path.parent if str(path.parent) else Path(".")
    descriptor, name = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".part")
    os.close(descriptor)
    try:
        yield Path(name)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(name, 0o666 & ~umask)
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_file(path: Path, mode: str) -> Iterator[IO[Any]]:
    """A file object whose content replaces `path` only once it is complete (see atomic_path)."""
    with atomic_path(path) as temporary, open(temporary, mode) as handle:
        yield handle
        handle.flush()
        os.fsync(handle.fileno())


def write(path: str | os.PathLike[str], points: Any, *, text: bool = False, **attributes: Any) -> None:
    """Writes a point cloud atomically; the format follows the file's suffix.

    Parameters
    ----------
    path : .ply or .pcd (binary, or ascii with ``text=True``), .las/.laz, .e57, .xyz/.txt
        (space separated, with a ``# x y z ...`` header line) or .csv (with a header line)
    points : (n, 3) array-like, or a PointCloud (whose attributes are written too)
    **attributes : per-point arrays with n rows: ``normals=(n, 3)`` becomes ``nx ny nz``,
        ``(n,)`` arrays keep their name, ``(n, k)`` arrays become ``name_0 .. name_{k-1}``.
        Text formats write every value exactly (17 significant digits).
    """
    path = Path(path)
    kind = _format(path)
    cloud = _cloud(points, attributes)
    columns = _columns(cloud)
    if kind == "ply":
        _write_ply(path, columns, ascii_text=text)
    elif kind == "pcd":
        _write_pcd(path, columns, ascii_text=text)
    elif kind == "las":
        _write_las(path, cloud)
    elif kind == "e57":
        with atomic_path(path) as temporary:
            write_e57(temporary, columns, cloud.metadata.get("e57", {}).get("scans"))
    else:
        _write_text(path, columns, ", " if kind == "csv" else " ", kind == "csv")


def _write_ply(path: Path, columns: list[tuple[str, NDArray[Any]]], ascii_text: bool) -> None:
    from plyfile import PlyData, PlyElement

    element = PlyElement.describe(_ply_table(columns, _ply_dtype(columns)), "vertex")
    with atomic_file(path, "wb") as handle:
        PlyData([element], text=ascii_text).write(handle)


def _ply_dtype(columns: list[tuple[str, NDArray[Any]]]) -> np.dtype[Any]:
    return np.dtype(
        [(name, values.dtype.str if values.dtype != np.bool_ else "u1") for name, values in columns]
    )


def _ply_table(columns: list[tuple[str, NDArray[Any]]], dtype: np.dtype[Any]) -> NDArray[Any]:
    table = np.empty(len(columns[0][1]), dtype=dtype)
    for name, values in columns:
        table[name] = values
    return table


def _ply_header(dtype: np.dtype[Any], count: int) -> bytes:
    """The header `_write_ply` writes (binary) for `count` rows of `dtype`."""
    from plyfile import PlyData, PlyElement

    element = PlyElement.describe(np.empty(0, dtype), "vertex")
    lines = PlyData([element]).header.split("\n")
    lines = [f"element vertex {count}" if line == "element vertex 0" else line for line in lines]
    return ("\n".join(lines) + "\n").encode("ascii")


def _write_text(path: Path, columns: list[tuple[str, NDArray[Any]]], sep: str, csv: bool) -> None:
    names = [name for name, _ in columns]
    # %.17g prints every float64 exactly; integers (exact in float64 below 2**53) print as such.
    formats = ["%d" if values.dtype.kind in "iub" else "%.17g" for _, values in columns]
    table = np.column_stack([values.astype(np.float64) for _, values in columns])
    with atomic_file(path, "w") as handle:
        handle.write(("" if csv else "# ") + sep.join(names) + "\n")
        np.savetxt(handle, table, fmt=formats, delimiter=sep)


# PCD (the Point Cloud Library's format). Normals are stored under PCL's names.
_PCD_NORMALS = ("normal_x", "normal_y", "normal_z")
_PCD_TYPES = {
    ("F", 4): "<f4",
    ("F", 8): "<f8",
    ("I", 1): "i1",
    ("I", 2): "<i2",
    ("I", 4): "<i4",
    ("I", 8): "<i8",
    ("U", 1): "u1",
    ("U", 2): "<u2",
    ("U", 4): "<u4",
    ("U", 8): "<u8",
}


_PCD_MAX_COUNT = 1 << 16  # values of one field per point (PCL's histograms hold a few hundred)


def _read_pcd(path: Path) -> PointCloud:
    raw = path.read_bytes()
    header: dict[str, list[str]] = {}
    offset = 0
    while "DATA" not in header:
        end = raw.find(b"\n", offset)
        if end < 0:
            raise FileFormatError(f"{path}: not a PCD file (no DATA line in the header)")
        line = raw[offset:end].decode("ascii", errors="replace").strip()
        offset = end + 1
        if line and not line.startswith("#"):
            key, *words = line.split()
            header[key.upper()] = words
    try:
        names, sizes, types = header["FIELDS"], [int(v) for v in header["SIZE"]], header["TYPE"]
        counts = [int(v) for v in header.get("COUNT", ["1"] * len(names))]
        count = (
            int(header["POINTS"][0])
            if "POINTS" in header
            else int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
        )
        dtype = np.dtype(
            [
                (n, _PCD_TYPES[(t.upper(), z)], (c,) if c > 1 else ())
                for n, z, t, c in zip(names, sizes, types, counts, strict=True)
            ]
        )
        data = header["DATA"][0].lower()
    except (KeyError, ValueError, IndexError, TypeError) as error:
        raise FileFormatError(f"{path}: malformed PCD header ({error})") from None
    if count < 0 or not all(1 <= c <= _PCD_MAX_COUNT for c in counts):
        raise FileFormatError(
            f"{path}: malformed PCD header (POINTS {count}, COUNT {' '.join(map(str, counts))}: "
            f"points must be at least 0, counts 1 to {_PCD_MAX_COUNT})"
        )
    if data == "binary":
        if len(raw) - offset < count * dtype.itemsize:
            raise FileFormatError(
                f"{path}: truncated PCD file: the header claims {count} points, the data "
                f"holds {(len(raw) - offset) // max(dtype.itemsize, 1)}"
            )
        table = np.frombuffer(raw, dtype=dtype, count=count, offset=offset)
    elif data == "ascii":
        lines = raw[offset:].decode("ascii", errors="replace").split("\n")
        rows = [line.split() for line in lines if line.strip()]
        if len(rows) != count:
            raise FileFormatError(f"{path}: the header claims {count} points, the data has {len(rows)} lines")
        table = np.empty(count, dtype=dtype)
        try:
            flat = np.array(rows, dtype=np.float64).reshape(count, -1)
        except ValueError as error:
            raise FileFormatError(f"{path}: a data line is not all numbers ({error})") from None
        if flat.shape[1] != sum(counts):
            raise FileFormatError(
                f"{path}: the header names {sum(counts)} values per point, data lines hold {flat.shape[1]}"
            )
        column = 0
        for name, c in zip(names, counts, strict=True):
            given = flat[:, column] if c == 1 else flat[:, column : column + c]
            kind = table.dtype[name].base
            if kind.kind in "iu" and not _fits(given, kind):
                raise FileFormatError(f"{path}: a value of field {name!r} is not a {kind} integer")
            with np.errstate(over="ignore"):  # a float too large for float32 becomes inf
                table[name] = given
            column += c
    elif data == "binary_compressed":
        table = _pcd_compressed(raw[offset:], dtype, count, path)
    else:
        raise FileFormatError(
            f"{path}: PCD data '{data}' is not supported (use ascii, binary or binary_compressed)"
        )
    columns: dict[str, NDArray[Any]] = {}
    for name, c in zip(names, counts, strict=True):
        values: NDArray[Any] = np.array(table[name])
        if c == 1:
            columns[name] = values
        else:
            columns.update({f"{name}_{i}": values[:, i] for i in range(c)})
    if all(n in columns for n in _PCD_NORMALS):
        for pcl, ours in zip(_PCD_NORMALS, _NORMAL_NAMES, strict=True):
            columns[ours] = columns.pop(pcl)
    return _from_columns(columns, str(path))


def _fits(values: NDArray[np.float64], kind: np.dtype[Any]) -> bool:
    """Whether every value is an integer within the range of the integer type `kind`."""
    limits = np.iinfo(kind)
    return bool(np.all((values >= limits.min) & (values <= limits.max) & (values == np.round(values))))


def _pcd_compressed(body: bytes, dtype: np.dtype[Any], count: int, path: Path) -> NDArray[Any]:
    """The points of PCL's binary_compressed data: two little-endian uint32 sizes, then the
    LZF-compressed columns (each field's values for all points, one field after the other)."""
    if len(body) < 8:
        raise FileFormatError(f"{path}: truncated PCD file (no compressed sizes after the header)")
    packed_size, size = struct.unpack("<II", body[:8])
    if packed_size > len(body) - 8:
        raise FileFormatError(
            f"{path}: truncated PCD file: {packed_size} compressed bytes claimed, {len(body) - 8} present"
        )
    if size != count * dtype.itemsize:
        raise FileFormatError(
            f"{path}: the header's {count} points need {count * dtype.itemsize} bytes, "
            f"the compressed data holds {size}"
        )
    columns = _lzf_decompress(body[8 : 8 + packed_size], size, path)
    table = np.empty(count, dtype=dtype)
    start = 0
    for name in dtype.names or ():
        field = dtype[name]  # a scalar type, or a subarray for COUNT > 1
        values = np.frombuffer(
            columns, dtype=field.base, count=count * int(np.prod(field.shape)), offset=start
        )
        table[name] = values.reshape(count, *field.shape)
        start += count * field.itemsize
    return table


# LZF can expand a byte of input to at most 88 of output (a 3-byte back reference copies 264).
_LZF_MAX_RATIO = 88


def _lzf_decompress(packed: bytes, size: int, path: Path) -> bytes:
    """LZF (the format of PCL's compressed PCD data) decompressed to exactly `size` bytes."""
    if size > _LZF_MAX_RATIO * len(packed):
        raise FileFormatError(f"{path}: {len(packed)} compressed bytes cannot hold {size} (a lying header)")
    out = bytearray()
    at, end = 0, len(packed)
    while at < end:
        control = packed[at]
        at += 1
        if control < 32:  # a run of control + 1 literal bytes
            run = control + 1
            if at + run > end:
                raise FileFormatError(f"{path}: corrupt compressed PCD data (a literal run past the end)")
            out += packed[at : at + run]
            at += run
        else:  # a copy of earlier output: length in the top 3 bits (7: one more byte), offset
            length = control >> 5
            if length == 7:
                if at >= end:
                    raise FileFormatError(f"{path}: corrupt compressed PCD data (cut in a back reference)")
                length += packed[at]
                at += 1
            length += 2
            if at >= end:
                raise FileFormatError(f"{path}: corrupt compressed PCD data (cut in a back reference)")
            offset = ((control & 31) << 8) + packed[at] + 1
            at += 1
            start = len(out) - offset
            if start < 0:
                raise FileFormatError(f"{path}: corrupt compressed PCD data (a reference before the start)")
            if offset >= length:
                out += out[start : start + length]
            else:  # the copy overlaps what it writes: a repeated pattern
                out += (out[start:] * (length // offset + 1))[:length]
        if len(out) > size:
            raise FileFormatError(f"{path}: corrupt compressed PCD data (more than the {size} bytes claimed)")
    if len(out) != size:
        raise FileFormatError(f"{path}: truncated compressed PCD data ({len(out)} of {size} bytes)")
    return bytes(out)


def _write_pcd(path: Path, columns: list[tuple[str, NDArray[Any]]], ascii_text: bool) -> None:
    renamed = {n: p for n, p in zip(_NORMAL_NAMES, _PCD_NORMALS, strict=True)}
    kinds = []
    for name, values in columns:
        dtype = np.dtype("u1") if values.dtype == np.bool_ else values.dtype
        if dtype.kind not in "fiu" or dtype.itemsize not in (1, 2, 4, 8):
            raise InvalidInputError(f"attribute {name!r} of type {dtype} cannot be stored in a PCD file")
        kinds.append((renamed.get(name, name), dtype))
    n = len(columns[0][1])
    header = (
        "\n".join(
            [
                "# .PCD v0.7 - written by tvfill_rs",
                "VERSION 0.7",
                "FIELDS " + " ".join(name for name, _ in kinds),
                "SIZE " + " ".join(str(d.itemsize) for _, d in kinds),
                "TYPE " + " ".join("F" if d.kind == "f" else d.kind.upper() for _, d in kinds),
                "COUNT " + " ".join("1" for _ in kinds),
                f"WIDTH {n}",
                "HEIGHT 1",
                "VIEWPOINT 0 0 0 1 0 0 0",
                f"POINTS {n}",
                f"DATA {'ascii' if ascii_text else 'binary'}",
            ]
        )
        + "\n"
    )
    table = np.empty(n, dtype=[(name, d.newbyteorder("<")) for name, d in kinds])
    for (name, _), (_, values) in zip(kinds, columns, strict=True):
        table[name] = values
    with atomic_file(path, "wb") as handle:
        handle.write(header.encode("ascii"))
        if ascii_text:
            formats = ["%.17g" if d.kind == "f" else "%d" for _, d in kinds]
            body = np.column_stack([table[name].astype(np.float64) for name, _ in kinds])
            np.savetxt(handle, body, fmt=formats, delimiter=" ")
        else:
            handle.write(table.tobytes())


# Conversions from and to Open3D and trimesh objects (each imported only when used).


def to_open3d(cloud: PointCloud) -> Any:
    """An ``open3d.geometry.PointCloud`` with the points (and normals, if any)."""
    import open3d as o3d

    result = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points))
    if cloud.normals is not None:
        result.normals = o3d.utility.Vector3dVector(cloud.normals)
    return result


def from_open3d(geometry: Any) -> PointCloud:
    """A PointCloud from an ``open3d.geometry.PointCloud`` (points, normals and colors)."""
    attributes: dict[str, NDArray[Any]] = {}
    if geometry.has_normals():
        attributes["normals"] = np.asarray(geometry.normals, dtype=np.float64)
    if geometry.has_colors():
        colors = np.asarray(geometry.colors, dtype=np.float64)
        attributes.update({"red": colors[:, 0], "green": colors[:, 1], "blue": colors[:, 2]})
    return _cloud(np.asarray(geometry.points, dtype=np.float64), attributes)


def to_trimesh(cloud: PointCloud) -> Any:
    """A ``trimesh.PointCloud`` with the points; every attribute goes to its ``metadata``."""
    import trimesh

    return trimesh.PointCloud(
        cloud.points, metadata={name: np.asarray(v) for name, v in cloud.attributes.items()}
    )


def from_trimesh(geometry: Any) -> PointCloud:
    """A PointCloud from a ``trimesh.PointCloud`` (or the vertices of a ``trimesh.Trimesh``,
    with their vertex normals)."""
    points = np.asarray(geometry.vertices, dtype=np.float64)
    attributes: dict[str, NDArray[Any]] = {}
    if hasattr(geometry, "faces") and hasattr(geometry, "vertex_normals"):
        attributes["normals"] = np.asarray(geometry.vertex_normals, dtype=np.float64)
    else:
        for name, values in getattr(geometry, "metadata", {}).items():
            values = np.asarray(values)
            if values.ndim in (1, 2) and len(values) == len(points):
                attributes[name] = values
    return _cloud(points, attributes)


# LAS / LAZ through laspy (the optional extra "las"; LAZ also needs its lazrs backend).
_LAS_COORDINATES = ("X", "Y", "Z")


def _laspy() -> Any:
    try:
        import laspy
    except ImportError:
        raise FileFormatError('LAS/LAZ files need laspy: pip install "tvfill-rs[las]"') from None
    return laspy


def _read_las(path: Path) -> PointCloud:
    """Reads a LAS/LAZ file in chunks (so a header that lies about its point count costs no
    more memory than the file holds), once its header has been checked against the file."""
    return _joined(list(_las_chunks(path, _LAS_CHUNK)))


def _las_chunks(path: Path, size: int) -> Iterator[PointCloud]:
    """The points of a LAS/LAZ file, `size` at a time (one empty chunk for an empty file),
    each with the file's point format, scales and offsets as metadata."""
    laspy = _laspy()
    _check_las_header(path)
    try:
        with laspy.open(str(path)) as reader:
            header = reader.header
            metadata = {
                "las": {
                    "point_format": header.point_format.id,
                    "version": str(header.version),
                    "scales": np.asarray(header.scales).tolist(),
                    "offsets": np.asarray(header.offsets).tolist(),
                }
            }
            names = [n for n in header.point_format.dimension_names if n not in _LAS_COORDINATES]
            empty = True
            for chunk in reader.chunk_iterator(size):
                columns = {axis: np.asarray(getattr(chunk, axis), np.float64) for axis in "xyz"}
                columns.update((name, np.array(chunk[name])) for name in names)
                cloud, empty = _from_columns(columns, str(path)), False
                cloud.metadata = metadata
                yield cloud
            if empty:
                yield PointCloud(np.zeros((0, 3)), {}, metadata)
    except FileFormatError:
        raise
    except Exception as error:  # laspy raises many types for a malformed file
        raise FileFormatError(f"{path}: not a readable LAS/LAZ file ({first_line(error)})") from None


_LAS_CHUNK = 1 << 20  # points per chunk read
_LAS_VLR_HEADER = 54  # bytes of a variable-length record's header


def _check_las_header(path: Path) -> None:
    """The counts and offsets of a LAS header (the public header block's fixed layout) fit in
    the file: its header, the variable-length records, and (uncompressed) the points."""
    size = path.stat().st_size
    with open(path, "rb") as handle:
        head = handle.read(375)
    if len(head) < 227 or head[:4] != b"LASF":
        raise FileFormatError(f"{path}: not a LAS/LAZ file (no LASF header)")
    minor = head[25]
    header_size, offset, vlrs = struct.unpack_from("<HII", head, 94)
    point_format, record_length, count = struct.unpack_from("<BHI", head, 104)
    if minor >= 4 and len(head) >= 255:
        count = max(count, struct.unpack_from("<Q", head, 247)[0])
    problem = ""
    if not header_size <= offset <= size:
        problem = f"points at byte {offset}, after a {header_size}-byte header, in a {size}-byte file"
    elif vlrs * _LAS_VLR_HEADER > offset - header_size:
        problem = f"{vlrs} variable-length records in {offset - header_size} bytes"
    elif point_format & 0xC0 == 0 and count * record_length > size - offset:
        problem = f"{count} points of {record_length} bytes, {size - offset} bytes of points in the file"
    elif point_format & 0xC0:
        problem = _laz_chunk_problem(path, offset, size)
    if problem:
        raise FileFormatError(f"{path}: the LAS header does not fit the file ({problem})")


def _laz_chunk_problem(path: Path, offset: int, size: int) -> str:
    """What is wrong with a LAZ file's chunk table (its place, and its number of chunks, which
    the decompressor allocates for), or "" if nothing."""
    with open(path, "rb") as handle:
        handle.seek(offset)
        start = handle.read(8)
        if len(start) < 8:
            return "no chunk table offset after the header"
        (table,) = struct.unpack("<q", start)
        if table == -1:  # the writer did not finish it: the decompressor does without
            return ""
        if not offset + 8 <= table <= size - 8:
            return f"a chunk table at byte {table} of a {size}-byte file"
        handle.seek(table)
        _, chunks = struct.unpack("<II", handle.read(8))
    if chunks > size - offset:
        return f"{chunks} chunks in {size - offset} bytes"
    return ""


def _write_las(path: Path, cloud: PointCloud) -> None:
    """LAS stores coordinates as integers times a scale plus an offset. A cloud read from LAS
    is written with its own point format, scales and offsets, so its points come back exactly;
    otherwise the scale is 0.1 mm in model units (coordinates are rounded to it)."""
    header = _las_header(cloud, cloud.points.min(axis=0) if len(cloud) else np.zeros(3))
    with atomic_file(path, "w+b") as handle:
        _las_data(header, cloud).write(handle, do_compress=path.suffix.lower() == ".laz")
        _set_extra_ranges(handle, _extra_ranges(header, cloud, {}))


def _las_header(cloud: PointCloud, lowest: NDArray[np.float64]) -> Any:
    """The LAS header of `cloud` (or of a cloud with its columns and metadata, whose lowest
    corner is `lowest`): see `_write_las`."""
    laspy = _laspy()
    known = cloud.metadata.get("las", {})
    header = laspy.LasHeader(point_format=known.get("point_format", 3), version=known.get("version", "1.4"))
    header.offsets = np.asarray(known.get("offsets", np.floor(lowest)), dtype=np.float64)
    header.scales = np.asarray(known.get("scales", [1e-4, 1e-4, 1e-4]), dtype=np.float64)
    standard = set(header.point_format.dimension_names)
    extra = [(name, values) for name, values in _columns(cloud)[3:] if name not in standard]
    header.add_extra_dims(
        [
            laspy.ExtraBytesParams(name=name, type=(np.uint8 if v.dtype == np.bool_ else v.dtype))
            for name, v in extra
        ]
    )
    return header


def _extra_ranges(
    header: Any, cloud: PointCloud, ranges: dict[str, tuple[Any, Any]]
) -> dict[str, tuple[Any, Any]]:
    """`ranges` (each extra dimension's lowest and highest value) grown by the values of `cloud`."""
    extra = set(header.point_format.extra_dimension_names)
    for name, values in _columns(cloud)[3:]:
        if name in extra and len(values):
            low, high = values.min(), values.max()
            if name in ranges:
                low, high = min(low, ranges[name][0]), max(high, ranges[name][1])
            ranges[name] = (low, high)
    return ranges


_EXTRA_BYTES_SIZE = 192  # bytes of one extra-bytes descriptor (LAS 1.4)
_EXTRA_MIN_AT, _EXTRA_MAX_AT = 64, 88  # where in it its minimum and maximum are
_EXTRA_MIN_MAX = 0b110  # the options bits saying the minimum and maximum are given


def _set_extra_ranges(handle: IO[bytes], ranges: dict[str, tuple[Any, Any]]) -> None:
    """Writes each extra dimension's lowest and highest value into the extra-bytes
    descriptors of the LAS file open in `handle` (laspy 2.7 writes there the first point's
    value of each chunk it writes)."""
    for start in _extra_bytes_descriptors(handle):
        handle.seek(start)
        descriptor = handle.read(_EXTRA_BYTES_SIZE)
        kind, options = descriptor[2], descriptor[3]
        name = descriptor[4:36].rstrip(b"\0").decode("ascii", "replace")
        if name in ranges and options & _EXTRA_MIN_MAX == _EXTRA_MIN_MAX and 1 <= kind <= 10:
            form = "<d" if kind >= 9 else ("<Q" if kind % 2 else "<q")  # float, unsigned, signed
            number = float if kind >= 9 else int
            for at, value in zip((_EXTRA_MIN_AT, _EXTRA_MAX_AT), ranges[name]):
                handle.seek(start + at)
                handle.write(struct.pack(form, number(value)))


def _extra_bytes_descriptors(handle: IO[bytes]) -> Iterator[int]:
    """Where each extra-bytes descriptor of a LAS file starts (in its variable-length records)."""
    handle.seek(0)
    header_size, _, records = struct.unpack_from("<HII", handle.read(375), 94)
    position = header_size
    for _ in range(records):
        handle.seek(position)
        head = handle.read(_LAS_VLR_HEADER)
        user, (record, length) = head[2:18].rstrip(b"\0"), struct.unpack_from("<HH", head, 18)
        if user == b"LASF_Spec" and record == 4:
            yield from range(
                position + _LAS_VLR_HEADER, position + _LAS_VLR_HEADER + length, _EXTRA_BYTES_SIZE
            )
        position += _LAS_VLR_HEADER + length


def _las_data(header: Any, cloud: PointCloud) -> Any:
    """The points of `cloud` as a laspy LasData of `header`."""
    las = _laspy().LasData(header)
    las.x, las.y, las.z = (np.ascontiguousarray(cloud.points[:, i]) for i in range(3))
    for name, values in _columns(cloud)[3:]:
        las[name] = values.astype(np.uint8) if values.dtype == np.bool_ else values
    return las


# A cloud too large for memory (tvfill_rs.outofcore): read in chunks, written as it streams.


def streams(path: str | os.PathLike[str]) -> bool:
    """Whether the cloud of `path` can be read in chunks (`read_chunks`) with no more than a
    chunk in memory: LAS/LAZ, and binary PLY of fixed-size vertex properties (memory-mapped)."""
    path = Path(path)
    kind = _format(path)
    if kind != "ply":
        return kind == "las"
    with open(path, "rb") as handle:
        head = handle.read(1 << 16)
    header = head.split(b"end_header", 1)[0]
    return b"format binary_" in header and b"property list" not in header


def read_chunks(path: str | os.PathLike[str], size: int) -> Iterator[PointCloud]:
    """The cloud of a LAS/LAZ or PLY file in chunks of at most `size` points, in file order,
    each checked as `read` checks a whole cloud (at least one chunk, empty for an empty file)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    kind = _format(path)
    if kind not in ("las", "ply"):
        raise FileFormatError(f"{path}: only LAS/LAZ and PLY files are read in chunks")
    first = 0
    for chunk in _las_chunks(path, size) if kind == "las" else _ply_chunks(path, size):
        _check_finite(chunk.points, path, first)
        first += len(chunk)
        yield chunk


def _ply_chunks(path: Path, size: int) -> Iterator[PointCloud]:
    """The vertices of a binary PLY file `size` at a time, read where plyfile's memory map
    finds them (read, not mapped: a map's pages would stay resident as they are read)."""
    from plyfile import PlyData

    try:
        vertex = PlyData.read(str(path), mmap="r")["vertex"]
        names = [prop.name for prop in vertex.properties]
        mapped = vertex.data
        dtype, offset, count = mapped.dtype, int(getattr(mapped, "offset", -1)), len(mapped)
    except Exception as error:  # plyfile raises many types for a malformed file
        raise FileFormatError(f"{path}: not a readable PLY point cloud ({error})") from None
    del vertex, mapped
    if offset < 0:
        raise FileFormatError(f"{path}: not a binary PLY file of fixed-size vertices")
    with open(path, "rb") as handle:
        for start in range(0, max(count, 1), size):
            handle.seek(offset + start * dtype.itemsize)
            part = np.fromfile(handle, dtype=dtype, count=min(size, count - start))
            yield _from_columns({name: np.array(part[name]) for name in names}, str(path))


def _joined(chunks: list[PointCloud]) -> PointCloud:
    """One cloud of `chunks` (of the same columns), in order."""
    attributes = {name: np.concatenate([c.attributes[name] for c in chunks]) for name in chunks[0].attributes}
    return PointCloud(np.concatenate([c.points for c in chunks]), attributes, chunks[0].metadata)


@contextmanager
def streamed(
    path: str | os.PathLike[str], like: PointCloud, count: int, lowest: NDArray[np.float64]
) -> Iterator[Any]:
    """A function that writes a cloud of `count` points to `path` chunk by chunk, in order: the
    file `write` writes of the whole cloud, LAS/LAZ or binary PLY, atomically (`atomic_file`).
    `like`: a cloud with the columns (and metadata) of every chunk; `lowest`: the lowest
    corner of them all (LAS offsets for a cloud not read from LAS)."""
    path = Path(path)
    kind = _format(path)
    if kind not in ("las", "ply"):
        raise FileFormatError(f"{path}: only LAS/LAZ and PLY files are written as they stream")
    written = 0

    def checked(chunk: PointCloud) -> PointCloud:
        nonlocal written
        written += len(chunk)
        if written > count:
            raise ValueError(f"{path}: more than the {count} points announced")
        return chunk

    with atomic_file(path, "w+b") as handle:
        if kind == "ply":
            dtype = _ply_dtype(_columns(like))
            handle.write(_ply_header(dtype, count))
            yield lambda chunk: handle.write(_ply_table(_columns(checked(chunk)), dtype).tobytes())
        else:
            header = _las_header(like, lowest)
            ranges: dict[str, tuple[Any, Any]] = {}
            laspy = _laspy()
            compress = path.suffix.lower() == ".laz"

            def write_las(chunk: PointCloud) -> None:
                _extra_ranges(header, chunk, ranges)
                writer.write_points(_las_data(header, checked(chunk)).points)

            with laspy.open(handle, mode="w", header=header, do_compress=compress, closefd=False) as writer:
                yield write_las
            _set_extra_ranges(handle, ranges)
        if written != count:
            raise ValueError(f"{path}: {written} points written of the {count} announced")
