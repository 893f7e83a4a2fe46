"""Attributes of the new points: colour, intensity and every other per-point value of the scan,
carried into its holes, so a repaired hole looks like the surface around it.

Measured values (floats, and integers such as colour and intensity) are interpolated over the
hole: per hole, an affine function of position fitted to its rim (so a ramp continues exactly),
plus the harmonic interpolation of what the function leaves (smooth inside, equal to the rim's
values at the rim). Integers are then rounded and clipped to their type. Labels that cannot be
averaged (classes, flags, ids, booleans; :func:`is_label`) take the value of the nearest input
point, and so do values with NaN or infinity among them. Normals are the fill's. Neighbours
count only on the same side of the surface (normals within 60 degrees).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .cloud import knn
from .errors import InvalidInputError

if TYPE_CHECKING:
    from .io import PointCloud
    from .pipeline import FillResult

Array = NDArray[np.float64]
Indices = NDArray[np.int64]

#: LAS's per-point labels, by name (the names laspy gives them).
_LABELS = {
    "classification",
    "classification_flags",
    "return_number",
    "number_of_returns",
    "scan_direction_flag",
    "edge_of_flight_line",
    "synthetic",
    "key_point",
    "withheld",
    "overlap",
    "scanner_channel",
    "user_data",
    "point_source_id",
}
_LABEL_ENDINGS = ("id", "flag", "flags", "class", "label", "index", "number", "mask")
#: Written by tvfill itself (filled_cloud sets them), never interpolated.
_OWN = ("normals", "is_filled", "confidence", "hole_id")
_NEIGHBOURS = 8
_SAME_SIDE = 0.5  # cos 60 degrees
_TOLERANCE = 1e-10  # of the conjugate gradients' residual, relative to the right-hand side


def is_label(name: str, values: NDArray[Any]) -> bool:
    """Whether an attribute is a label (copied from the nearest point) rather than a measured
    value (interpolated): booleans, LAS's labels, and integer names ending in id, flag(s),
    class, label, index, number or mask (``scan_id``, ``segment_label``)."""
    if values.dtype == np.bool_ or values.dtype.kind not in "fiu":
        return True
    lowered = name.lower()
    return lowered in _LABELS or (values.dtype.kind in "iu" and lowered.endswith(_LABEL_ENDINGS))


def eight_bit(colour: NDArray[Any]) -> NDArray[np.uint8]:
    """A colour channel as 0-255: 8-bit as it is, 16-bit (LAS) scaled down, floats of 0-1
    (Open3D) scaled up, anything else clipped."""
    values = np.asarray(colour)
    top = values.max() if len(values) else 0
    if values.dtype.kind == "f" and top <= 1.0:
        values = values * 255.0
    elif top > 255:
        values = values / 257.0
    return np.clip(np.rint(values), 0, 255).astype(np.uint8)


def filled_cloud(scan: PointCloud | Any, result: FillResult) -> PointCloud:
    """The scan with the new points of `result` appended, every input point and attribute
    kept: new points get interpolated attributes (see the module), their normals, ``is_filled``
    (1 for new points), ``confidence`` and ``hole_id`` (the filled hole; rim points of the
    input get their hole's id too, other input points -1)."""
    from .io import PointCloud

    if not isinstance(scan, PointCloud):
        scan = PointCloud(np.asarray(scan, dtype=np.float64))
    n = len(scan)
    if n != np.count_nonzero(~result.is_filled):
        raise InvalidInputError(
            f"the scan has {n} points, but the fill's input had {np.count_nonzero(~result.is_filled)}"
        )
    attributes = new_point_attributes(scan.attributes, result)
    attributes.setdefault("normals", result.normals)
    attributes["is_filled"] = result.is_filled.astype(np.uint8)
    attributes["confidence"] = result.confidence
    added = len(result.points) - n
    hole_id = np.concatenate([result.detection.hole_ids(), np.full(added, -1)]).astype(np.int32)
    for h, hole in enumerate(result.holes):
        hole_id[hole.new_points] = h
    attributes["hole_id"] = hole_id
    return PointCloud(result.points, attributes, scan.metadata)


def new_point_attributes(attributes: dict[str, NDArray[Any]], result: FillResult) -> dict[str, NDArray[Any]]:
    """Every attribute of the input points (``(n,)`` or ``(n, k)``), extended to the new
    points of `result` (see the module): each array gets ``len(result.points)`` rows."""
    n = int(np.count_nonzero(~result.is_filled))
    new = np.flatnonzero(result.is_filled)
    for name, values in attributes.items():
        if len(values) != n:
            raise InvalidInputError(
                f"attribute {name!r} has {len(values)} rows, but the fill's input had {n} points"
            )
    measured = {
        name: np.asarray(values)
        for name, values in attributes.items()
        if name not in _OWN and not is_label(name, np.asarray(values)) and np.isfinite(values).all()
    }
    extended: dict[str, NDArray[Any]] = {}
    if "normals" in attributes:
        extended["normals"] = np.concatenate([attributes["normals"], result.normals[n:]])
    if len(new) == 0:
        return {name: np.asarray(values) for name, values in attributes.items()}
    index, distance = _neighbours(result, n)
    nearest = _first_input(index, n)
    if measured:
        columns = np.column_stack([values.reshape(n, -1).astype(np.float64) for values in measured.values()])
        interpolated = _interpolate(result, columns, nearest, index, distance)
        start = 0
        for name, values in measured.items():
            width = int(np.prod(values.shape[1:], dtype=np.int64))
            part = interpolated[:, start : start + width].reshape(len(new), *values.shape[1:])
            start += width
            extended[name] = np.concatenate([values, _as_type(part, values.dtype)])
    for name, values in attributes.items():
        values = np.asarray(values)
        if name not in extended:
            extended[name] = np.concatenate([values, values[nearest]])
    return {name: extended[name] for name in attributes}


def _as_type(values: Array, dtype: np.dtype[Any]) -> NDArray[Any]:
    if dtype.kind in "iu":
        limits = np.iinfo(dtype)
        return np.clip(np.rint(values), limits.min, limits.max).astype(dtype)
    return values.astype(dtype)


def _neighbours(result: FillResult, n: int) -> tuple[Indices, Array]:
    """The nearest points (itself included) of each new point among the input points and the
    new points of its own hole, and their distances; at least one input point among them. A
    hole's are the same whichever other holes are filled (a tile's, out of core)."""
    points = result.points
    new = points[n:]
    from_inputs = knn(points[:n], _NEIGHBOURS, new)
    from_new = (np.full((len(new), _NEIGHBOURS + 1), n), np.full((len(new), _NEIGHBOURS + 1), np.inf))
    for hole in result.holes:
        members = hole.new_points - n
        if len(members):
            found, apart = knn(new[members], min(_NEIGHBOURS + 1, len(members)), new[members])
            from_new[0][members, : found.shape[1]] = members[found] + n
            from_new[1][members, : found.shape[1]] = apart
    index = np.concatenate([from_inputs[0], from_new[0]], axis=1)
    distance = np.concatenate([from_inputs[1], from_new[1]], axis=1)
    order = np.argsort(distance, axis=1, kind="stable")
    index, distance = np.take_along_axis(index, order, 1), np.take_along_axis(distance, order, 1)
    index, distance = index[:, : _NEIGHBOURS + 1], distance[:, : _NEIGHBOURS + 1]
    far = ~(index < n).any(axis=1)  # deep in a hole: its nearest input point replaces the farthest
    index[far, -1], distance[far, -1] = from_inputs[0][far, 0], from_inputs[1][far, 0]
    return index, distance


def _first_input(index: Indices, n: int) -> Indices:
    """Per row, the first index below n (every row has one)."""
    return index[np.arange(len(index)), np.argmax(index < n, axis=1)]


def _interpolate(
    result: FillResult, known: Array, nearest: Indices, index: Indices, distance: Array
) -> Array:
    """`known` (n, c) values of the input points interpolated at the new points (m, c), over
    the new points' `index` and `distance` (see _neighbours)."""
    n = len(known)
    new = np.flatnonzero(result.is_filled)
    m = len(new)
    hole_of = np.full(m, -1, dtype=np.int64)
    for h, hole in enumerate(result.holes):
        hole_of[hole.new_points - n] = h
    sources, targets, weights = _same_side_graph(result, new, hole_of, index, distance)
    # Per hole, the affine function of position that fits its rim (the input points its new
    # points link to) best, weighted by how often they link; what it leaves (the residual) is
    # interpolated harmonically. The interpolation stays within the rim's range of values.
    to_rim = np.flatnonzero(targets < n)
    to_rim = to_rim[np.argsort(hole_of[sources[to_rim]], kind="stable")]
    edge_residual = np.zeros((len(to_rim), known.shape[1]))
    trend = np.zeros((m, known.shape[1]))
    lowest, highest = known[nearest].copy(), known[nearest].copy()
    starts = np.flatnonzero(np.r_[True, np.diff(hole_of[sources[to_rim]]) != 0])
    for group in np.split(np.arange(len(to_rim)), starts[1:]):
        if len(group) == 0:
            continue
        members = np.flatnonzero(hole_of == hole_of[sources[to_rim[group[0]]]])
        rim, counts = np.unique(targets[to_rim[group]], return_counts=True)
        origin = result.points[rim].mean(axis=0)
        design = np.column_stack([np.ones(len(rim)), result.points[rim] - origin])
        root = np.sqrt(counts.astype(np.float64))[:, None]
        coefficients = np.linalg.lstsq(design * root, known[rim] * root, rcond=1e-9)[0]
        trend[members] = _affine(result.points[new[members]] - origin) @ coefficients
        linked = result.points[targets[to_rim[group]]] - origin
        edge_residual[group] = known[targets[to_rim[group]]] - _affine(linked) @ coefficients
        lowest[members] = known[rim].min(axis=0)
        highest[members] = known[rim].max(axis=0)
    # The residual's harmonic interpolation: at each new point, the weighted mean of its
    # neighbours. A tiny pull towards the nearest input point keeps a new point linked to no
    # input point (through others) defined.
    degree = np.bincount(sources, weights, minlength=m)
    pull = 1e-9 * degree
    diagonal = degree + pull
    rhs = pull[:, None] * (known[nearest] - trend)
    for column in range(known.shape[1]):
        rhs[:, column] += np.bincount(
            sources[to_rim], weights[to_rim] * edge_residual[:, column], minlength=m
        )
    inner = targets >= n
    inner_sources, inner_targets, inner_weights = sources[inner], targets[inner] - n, weights[inner]

    def apply(u: Array) -> Array:
        product = diagonal[:, None] * u
        for column in range(u.shape[1]):
            product[:, column] -= np.bincount(
                inner_sources, inner_weights * u[inner_targets, column], minlength=m
            )
        return product

    harmonic = _conjugate_gradients(apply, rhs, diagonal, hole_of)
    return np.clip(trend + harmonic, lowest, highest)


def _affine(offsets: Array) -> Array:
    return np.column_stack([np.ones(len(offsets)), offsets])


def _same_side_graph(
    result: FillResult, new: Indices, hole_of: Indices, index: Indices, distance: Array
) -> tuple[Indices, Indices, Array]:
    """Symmetric weighted edges from each new point (0..m-1) to its nearest points on the same
    side of the surface (indices into result.points: input points, and new points of the same
    hole), weight 1/distance."""
    normals = result.normals
    n = len(result.points) - len(new)
    agree = np.abs(np.einsum("ij,ikj->ik", normals[new], normals[index])) >= _SAME_SIDE
    same_hole = (index < n) | (hole_of[np.maximum(index - n, 0)] == hole_of[:, None])
    keep = (index != new[:, None]) & agree & same_hole
    keep[np.arange(len(new)), np.argmax(index != new[:, None], axis=1)] = True  # at least the nearest
    sources = np.repeat(np.arange(len(new)), keep.sum(axis=1))
    targets = index[keep]
    # Coincident points are kept apart by a floor of the point's own neighbourhood (nothing
    # of other holes: a hole's values are the same whichever holes are filled with it).
    d = np.maximum(distance[keep], np.broadcast_to(1e-12 + 1e-9 * distance[:, -1:], distance.shape)[keep])
    # Edges between two new points go both ways (the system must be symmetric).
    m = len(new)
    between = targets >= n
    back_sources, back_targets = targets[between] - n, sources[between] + n
    sources = np.concatenate([sources, back_sources])
    targets = np.concatenate([targets, back_targets])
    weights = np.concatenate([1 / d, 1 / d[between]])
    # An edge found from both ends is counted once.
    key = sources * (m + n) + targets
    key, first = np.unique(key, return_index=True)
    return sources[first], targets[first], weights[first]


def _conjugate_gradients(apply: Any, rhs: Array, diagonal: Array, group: Indices, limit: int = 5000) -> Array:
    """Solves ``apply(u) = rhs`` (symmetric positive definite, and no row of one `group` linked
    to another's: one group per hole), column by column at once, preconditioned by the
    diagonal. Each group is solved as if alone, with its own step sizes and its own stop, its
    sums taken over its rows in order: a hole's values do not depend on the holes solved with
    it (those of a tile, or of the whole cloud)."""
    count = int(group.max()) + 1 if len(group) else 0

    def sums(values: Array) -> Array:  # (groups, columns): each group's sum of its rows
        return np.stack(
            [np.bincount(group, values[:, c], minlength=count) for c in range(values.shape[1])], 1
        )

    u = rhs / diagonal[:, None]
    residual = rhs - apply(u)
    scale = np.maximum(np.sqrt(sums(rhs * rhs)), 1e-300)
    z = residual / diagonal[:, None]
    direction = z.copy()
    rz = sums(residual * z)
    active = np.ones(count, dtype=bool)
    for _ in range(limit):
        active &= ~np.all(np.sqrt(sums(residual * residual)) <= _TOLERANCE * scale, axis=1)
        if not active.any():
            break
        product = apply(direction)
        step = np.where(active[:, None], rz / np.maximum(sums(direction * product), 1e-300), 0.0)
        u += step[group] * direction
        residual -= step[group] * product
        z = residual / diagonal[:, None]
        rz_next = sums(residual * z)
        direction = z + (rz_next / np.maximum(rz, 1e-300))[group] * direction
        rz = rz_next
    return u
