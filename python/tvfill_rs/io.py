"""Reading and writing point clouds: PLY (ascii and binary) and XYZ/TXT/CSV text.

Every per-point property survives a round trip: coordinates as float64, normals as
``nx ny nz``, every other vertex property under its own name and (in PLY) its own dtype.
Writes are atomic: a temporary file in the target folder is renamed over the target only
once it is complete, so a failed write never leaves a half-written file behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from . import _validate

_TEXT_SUFFIXES = {".xyz", ".txt", ".csv"}
_NORMAL_NAMES = ("nx", "ny", "nz")


@dataclass
class PointCloud:
    """Points and their per-point attributes.

    ``points`` is ``(n, 3)`` float64 in model units. ``attributes`` maps a name to an array
    with ``n`` rows: ``normals`` is ``(n, 3)``, every other attribute ``(n,)``.
    """

    points: NDArray[np.float64]
    attributes: dict[str, NDArray[Any]] = field(default_factory=dict)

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
        raise ValueError(f"{source}: no {', '.join(missing)} coordinate column")
    points = np.column_stack([np.asarray(columns.pop(axis), dtype=np.float64) for axis in "xyz"])
    attributes: dict[str, NDArray[Any]] = {}
    if all(n in columns for n in _NORMAL_NAMES):
        attributes["normals"] = np.column_stack([np.asarray(columns.pop(n), np.float64) for n in _NORMAL_NAMES])
    attributes.update(columns)
    return PointCloud(points, attributes)


def _cloud(points: Any, attributes: dict[str, Any]) -> PointCloud:
    if isinstance(points, PointCloud):
        merged = {**points.attributes, **attributes}
        points = points.points
    else:
        merged = attributes
    array = _validate.points(points, min_count=0)
    checked: dict[str, NDArray[Any]] = {}
    for name, values in merged.items():
        values = np.asarray(values)
        if values.ndim not in (1, 2) or len(values) != len(array):
            raise ValueError(f"attribute {name!r} must have {len(array)} rows, got shape {values.shape}")
        if name == "normals" and values.shape[1:] != (3,):
            raise ValueError(f"attribute 'normals' must have shape ({len(array)}, 3), got {values.shape}")
        checked[name] = values
    return PointCloud(array, checked)


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return "ply"
    if suffix in _TEXT_SUFFIXES:
        return "csv" if suffix == ".csv" else "text"
    raise ValueError(f"{path}: unknown point cloud format {suffix!r} (use .ply, .xyz, .txt or .csv)")


def read(path: str | os.PathLike[str]) -> PointCloud:
    """Reads a point cloud from PLY (ascii or binary) or XYZ/TXT/CSV text.

    Text files hold one point per line (``x y z [nx ny nz] [more...]``, separated by spaces,
    tabs or commas); a first line of names (optionally after ``#``) names the columns,
    otherwise 6 columns are read as points and normals and extra ones as ``column_3, ...``.
    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a malformed one.
    """
    path = Path(path)
    kind = _format(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory, not a point cloud file")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    cloud = _read_ply(path) if kind == "ply" else _read_text(path)
    finite = np.isfinite(cloud.points).all(axis=1)
    if not finite.all():
        row = int(np.argmin(finite))
        raise ValueError(f"{path}: coordinates contain NaN or infinite values (first at point {row})")
    return cloud


def _read_ply(path: Path) -> PointCloud:
    from plyfile import PlyData

    try:
        data = PlyData.read(str(path))
        vertex = data["vertex"]
        columns = {prop.name: np.asarray(vertex[prop.name]) for prop in vertex.properties}
    except Exception as error:  # plyfile raises many types for a malformed file
        raise ValueError(f"{path}: not a readable PLY point cloud ({error})") from None
    return _from_columns(columns, str(path))


def _split(line: str) -> list[str]:
    return line.replace(",", " ").split()


def _read_text(path: Path) -> PointCloud:
    with open(path, encoding="utf-8", errors="strict") as handle:
        try:
            lines = [line for line in handle if line.strip()]
        except UnicodeDecodeError:
            raise ValueError(f"{path}: not a text point cloud (not UTF-8 text)") from None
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
            raise ValueError(f"{path}: every line needs the same number (at least 3) of columns; "
                             f"data line {number + 1} has {len(row)}")
    try:
        table = np.array([[float(t) for t in row] for row in rows], dtype=np.float64).reshape(len(rows), width)
    except ValueError as error:
        raise ValueError(f"{path}: a line is not all numbers ({error})") from None
    if names is None:
        names = list(("x", "y", "z", *_NORMAL_NAMES)) if table.shape[1] == 6 else ["x", "y", "z"]
        names += [f"column_{i}" for i in range(len(names), table.shape[1])]
    if len(names) != table.shape[1]:
        raise ValueError(f"{path}: the header names {len(names)} columns but lines have {table.shape[1]}")
    return _from_columns({name: table[:, i] for i, name in enumerate(names)}, str(path))


@contextmanager
def atomic_file(path: Path, mode: str) -> Iterator[IO[Any]]:
    """A file object whose content replaces `path` only once it is complete (the one place
    where tvfill_rs writes files). The new file gets the usual permissions (0666 less the
    umask), not the temporary file's private 0600."""
    folder = path.parent if str(path.parent) else Path(".")
    handle = tempfile.NamedTemporaryFile(mode, dir=folder, prefix=f".{path.name}.", suffix=".part", delete=False)
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(handle.name, 0o666 & ~umask)
        os.replace(handle.name, path)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise


def write(path: str | os.PathLike[str], points: Any, *, text: bool = False, **attributes: Any) -> None:
    """Writes a point cloud atomically; the format follows the file's suffix.

    Parameters
    ----------
    path : .ply (binary, or ascii with ``text=True``), .xyz/.txt (space separated, with a
        ``# x y z ...`` header line) or .csv (with a header line)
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
    else:
        _write_text(path, columns, ", " if kind == "csv" else " ", kind == "csv")


def _write_ply(path: Path, columns: list[tuple[str, NDArray[Any]]], ascii_text: bool) -> None:
    from plyfile import PlyData, PlyElement

    dtype = [(name, values.dtype.str if values.dtype != np.bool_ else "u1") for name, values in columns]
    table = np.empty(len(columns[0][1]), dtype=dtype)
    for name, values in columns:
        table[name] = values
    element = PlyElement.describe(table, "vertex")
    with atomic_file(path, "wb") as handle:
        PlyData([element], text=ascii_text).write(handle)


def _write_text(path: Path, columns: list[tuple[str, NDArray[Any]]], sep: str, csv: bool) -> None:
    names = [name for name, _ in columns]
    # %.17g prints every float64 exactly; integers (exact in float64 below 2**53) print as such.
    formats = ["%d" if values.dtype.kind in "iub" else "%.17g" for _, values in columns]
    table = np.column_stack([values.astype(np.float64) for _, values in columns])
    with atomic_file(path, "w") as handle:
        handle.write(("" if csv else "# ") + sep.join(names) + "\n")
        np.savetxt(handle, table, fmt=formats, delimiter=sep)
