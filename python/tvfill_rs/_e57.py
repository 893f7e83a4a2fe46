"""E57, the exchange format of terrestrial scanners, through pye57's bindings of libE57Format
(the optional extra "e57").

Coordinates are written as 64-bit floats in the file's frame (no pose), so they read back
bit for bit; colour as 8-bit integers, intensity as a float. Every other attribute (normals,
is_filled, confidence, hole_id, ...) is a field of its own under the ``tvfill:`` extension,
which other E57 readers skip. A file of several scans is read as one cloud with a
``scan_id`` attribute (or one scan, chosen by its index); a cloud with ``scan_id`` is written
as one scan per id.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .attributes import eight_bit
from .errors import FileFormatError, first_line

_EXTENSION, _EXTENSION_URI = "tvfill", "https://github.com/tvfill-rs/tvfill-rs/e57"
_COLOURS = {"red": "colorRed", "green": "colorGreen", "blue": "colorBlue"}
_CARTESIAN = ("cartesianX", "cartesianY", "cartesianZ")
_SPHERICAL = ("sphericalRange", "sphericalAzimuth", "sphericalElevation")


def _libe57() -> Any:
    try:
        from pye57 import libe57
    except ImportError:
        raise FileFormatError('E57 files need pye57: pip install "tvfill-rs[e57]"') from None
    return libe57


def read_e57(path: Path, scan: int | None = None) -> tuple[dict[str, NDArray[Any]], list[str]]:
    """The columns (x, y, z, then attributes) of every scan in the file, or of scan `scan`,
    and the names of the scans read."""
    libe57 = _libe57()
    try:
        image = libe57.ImageFile(str(path), "r")
    except Exception as error:  # libE57Format reports every problem as an E57Exception
        raise FileFormatError(f"{path}: not a readable E57 file ({first_line(error)})") from None
    try:
        data3d = image.root()["data3D"]
        count = data3d.childCount()
        if scan is not None and not 0 <= scan < count:
            raise FileFormatError(f"{path}: no scan {scan} (the file holds {count}, numbered from 0)")
        chosen = range(count) if scan is None else [scan]
        nodes = [data3d[i] for i in chosen]
        parts = [_read_scan(libe57, image, node, path) for node in nodes]
        names = [n["name"].value() if n.isDefined("name") else "" for n in nodes]
    except libe57.E57Exception as error:
        raise FileFormatError(f"{path}: not a readable E57 file ({first_line(error)})") from None
    finally:
        image.close()
    if not parts:
        raise FileFormatError(f"{path}: the E57 file holds no scan")
    columns = {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}
    if scan is None and count > 1:
        columns["scan_id"] = np.concatenate(
            [np.full(len(part["x"]), i, dtype=np.int32) for i, part in enumerate(parts)]
        )
    return columns, names


def _read_scan(libe57: Any, image: Any, node: Any, path: Path) -> dict[str, NDArray[Any]]:
    points = node["points"]
    prototype = libe57.StructureNode(points.prototype())
    fields = [prototype.get(i).elementName() for i in range(prototype.childCount())]
    coordinates = _CARTESIAN if all(f in fields for f in _CARTESIAN) else _SPHERICAL
    if not all(f in fields for f in coordinates):
        raise FileFormatError(f"{path}: a scan has neither cartesian nor spherical coordinates")
    invalid = "cartesianInvalidState" if coordinates == _CARTESIAN else "sphericalInvalidState"
    wanted = [*coordinates, "intensity", *_COLOURS.values(), invalid]
    wanted += [f for f in fields if f.startswith(f"{_EXTENSION}:")]
    count = points.childCount()
    arrays: dict[str, NDArray[Any]] = {}
    buffers = libe57.VectorSourceDestBuffer()
    for name in (f for f in wanted if f in fields):
        array = np.empty(count, dtype=_dtype(libe57, prototype.get(name)))
        buffers.append(libe57.SourceDestBuffer(image, name, array, count, True, True))
        arrays[name] = array
    reader = points.reader(buffers)
    reader.read()
    reader.close()
    valid = arrays.pop(invalid) == 0 if invalid in arrays else np.ones(count, dtype=bool)
    xyz = np.column_stack([arrays.pop(f)[valid] for f in coordinates]).astype(np.float64)
    if coordinates == _SPHERICAL:
        distance, azimuth, elevation = xyz.T
        xyz = np.column_stack(
            [
                distance * np.cos(elevation) * np.cos(azimuth),
                distance * np.cos(elevation) * np.sin(azimuth),
                distance * np.sin(elevation),
            ]
        )
    xyz = _posed(libe57, node, xyz)
    columns: dict[str, NDArray[Any]] = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}
    for ours, theirs in _COLOURS.items():
        if theirs in arrays:
            columns[ours] = arrays.pop(theirs)[valid]
    if "intensity" in arrays:
        columns["intensity"] = arrays.pop("intensity")[valid]
    for name, array in arrays.items():
        columns[name.removeprefix(f"{_EXTENSION}:")] = _integers(libe57, prototype.get(name), array[valid])
    return columns


def _dtype(libe57: Any, node: Any) -> np.dtype[Any]:
    """The numpy type a field is read into: float32 or float64 as stored, 8-bit integers as
    uint8, other integers as float64 (exact below 2**53; pye57's 64-bit integer buffers are
    not reliable), narrowed by `_integers` after reading."""
    if node.type() == libe57.NodeType.E57_FLOAT:
        single = libe57.FloatNode(node).precision() == libe57.FloatPrecision.E57_SINGLE
        return np.dtype(np.float32 if single else np.float64)
    if node.type() == libe57.NodeType.E57_INTEGER:
        integer = libe57.IntegerNode(node)
        if 0 <= integer.minimum() and integer.maximum() <= 255:
            return np.dtype(np.uint8)
    return np.dtype(np.float64)


def _integers(libe57: Any, node: Any, values: NDArray[Any]) -> NDArray[Any]:
    """An integer field's values as int32 (or int64 where its limits need it)."""
    if node.type() != libe57.NodeType.E57_INTEGER or values.dtype == np.uint8:
        return values
    integer, limits = libe57.IntegerNode(node), np.iinfo(np.int32)
    wide = integer.minimum() < limits.min or integer.maximum() > limits.max
    return values.astype(np.int64 if wide else np.int32)


def _posed(libe57: Any, node: Any, xyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """The scan's points in the file's frame (its pose applied, if it has one that moves)."""
    if not node.isDefined("pose"):
        return xyz
    pose = node["pose"]
    w, x, y, z = (pose["rotation"][axis].value() for axis in "wxyz")
    shift = np.array([pose["translation"][axis].value() for axis in "xyz"])
    if (w, x, y, z) == (1.0, 0.0, 0.0, 0.0) and not shift.any():
        return xyz
    norm = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    rotation = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return xyz @ rotation.T + shift


def write_e57(path: Path, columns: list[tuple[str, NDArray[Any]]], names: list[str] | None = None) -> None:
    """Writes named columns (x, y, z first) to `path` (the caller makes it atomic), one scan per
    value of a ``scan_id`` column (or one scan); `names` names the scans."""
    import uuid

    libe57 = _libe57()
    table = dict(columns)
    scan_ids = table.pop("scan_id", None)
    groups = [np.arange(len(table["x"]))] if scan_ids is None else _groups(np.asarray(scan_ids))
    image = libe57.ImageFile(str(path), "w")
    try:
        image.extensionsAdd("", libe57.E57_V1_0_URI)
        image.extensionsAdd(_EXTENSION, _EXTENSION_URI)
        root = image.root()
        root.set("formatName", libe57.StringNode(image, "ASTM E57 3D Imaging Data File"))
        root.set("guid", libe57.StringNode(image, f"{{{uuid.uuid4()}}}"))
        root.set("versionMajor", libe57.IntegerNode(image, libe57.E57_FORMAT_MAJOR))
        root.set("versionMinor", libe57.IntegerNode(image, libe57.E57_FORMAT_MINOR))
        root.set("coordinateMetadata", libe57.StringNode(image, ""))
        root.set("data3D", libe57.VectorNode(image, True))
        root.set("images2D", libe57.VectorNode(image, True))
        for number, rows in enumerate(groups):
            name = names[number] if names and number < len(names) else f"scan {number}"
            _write_scan(libe57, image, root["data3D"], name, {k: v[rows] for k, v in table.items()})
    finally:
        image.close()


def _groups(ids: NDArray[Any]) -> list[NDArray[np.int64]]:
    return [np.flatnonzero(ids == value) for value in np.unique(ids)]


def _write_scan(libe57: Any, image: Any, data3d: Any, name: str, table: dict[str, NDArray[Any]]) -> None:
    import uuid

    scan = libe57.StructureNode(image)
    scan.set("guid", libe57.StringNode(image, f"{{{uuid.uuid4()}}}"))
    scan.set("name", libe57.StringNode(image, name))
    prototype = libe57.StructureNode(image)
    fields: dict[str, NDArray[Any]] = {}
    for axis, field in zip("xyz", _CARTESIAN):
        values = np.ascontiguousarray(table.pop(axis), dtype=np.float64)
        low, high = (float(values.min()), float(values.max())) if len(values) else (0.0, 0.0)
        prototype.set(field, libe57.FloatNode(image, low, libe57.FloatPrecision.E57_DOUBLE, low, high))
        fields[field] = values
    if all(colour in table for colour in _COLOURS):
        for ours, theirs in _COLOURS.items():
            prototype.set(theirs, libe57.IntegerNode(image, 0, 0, 255))
            fields[theirs] = eight_bit(table.pop(ours))
    for name_, values in table.items():
        field = "intensity" if name_ == "intensity" else f"{_EXTENSION}:{name_}"
        if values.dtype.kind == "f":
            single = values.dtype.itemsize == 4
            precision = libe57.FloatPrecision.E57_SINGLE if single else libe57.FloatPrecision.E57_DOUBLE
            array = np.ascontiguousarray(values, dtype=np.float32 if single else np.float64)
            low, high = (float(array.min()), float(array.max())) if len(array) else (0.0, 0.0)
            prototype.set(field, libe57.FloatNode(image, low, precision, low, high))
        else:
            low, high = (int(values.min()), int(values.max())) if len(values) else (0, 0)
            array = np.ascontiguousarray(values, dtype=np.uint8 if 0 <= low and high <= 255 else np.float64)
            prototype.set(field, libe57.IntegerNode(image, low, low, high))
        fields[field] = array
    points = libe57.CompressedVectorNode(image, prototype, libe57.VectorNode(image, True))
    scan.set("points", points)
    data3d.append(scan)
    buffers = libe57.VectorSourceDestBuffer()
    count = len(fields[_CARTESIAN[0]])
    for field, array in fields.items():
        buffers.append(libe57.SourceDestBuffer(image, field, array, count, True, True))
    writer = points.writer(buffers)
    writer.write(count)
    writer.close()
