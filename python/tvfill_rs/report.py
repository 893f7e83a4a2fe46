"""The report to look at: one self-contained HTML page (its script and data inlined, nothing
fetched at view time) with the table of holes, the whole scan with its holes marked, and, for
the hole chosen in the table or the overview, its rim's neighbourhood before and after filling,
new points coloured by confidence. The views turn and zoom with the mouse.

Large scans are shown by a subsample (at most ``OVERVIEW_POINTS`` in the overview and
``HOLE_POINTS`` around each hole, fewer when there are many holes), so the page of a
1M-point scan stays a few megabytes.
"""

from __future__ import annotations

import base64
import html
import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .attributes import eight_bit
from .cloud import knn, spacing
from .io import PointCloud, atomic_file

Array = NDArray[np.float64]

OVERVIEW_POINTS = 150_000
HOLE_POINTS = 20_000
_ALL_HOLES_POINTS = 400_000  # shared by the holes' views when there are many
_GREY = 180
_REACH_RADII, _REACH_SPACINGS = 1.6, 5.0  # a hole's view: this many radii plus spacings around it


def write_report(
    path: str | os.PathLike[str],
    cloud: PointCloud,
    *,
    rows: list[dict[str, Any]] | None = None,
    title: str = "tvfill report",
) -> None:
    """Writes the page for a filled cloud (as `filled_cloud` makes it, or as read back from
    a file `tvfill fill` wrote: ``is_filled``, ``confidence`` and ``hole_id``) atomically.
    A cloud without ``is_filled`` is shown as it is, its holes (by ``hole_id``, if any)
    marked. `rows` are the hole table's rows (``id`` first; as the fill report has them);
    without them the table is made from the cloud."""
    points = cloud.points
    n = len(points)
    filled = _attribute(cloud, "is_filled", np.zeros(n)).astype(bool)
    confidence = _attribute(cloud, "confidence", np.ones(n)).astype(np.float64)
    hole_id = _attribute(cloud, "hole_id", np.full(n, -1)).astype(np.int64)
    d = spacing(points[~filled]) if np.count_nonzero(~filled) > 1 else 1.0
    colours = _colours(cloud)
    normals = cloud.normals
    ids = [int(r["id"]) for r in rows] if rows is not None else [int(h) for h in np.unique(hole_id) if h >= 0]
    holes = [_hole_geometry(points, filled, hole_id, h, d) for h in ids]
    centroid = points.mean(axis=0)
    for hole in holes:  # look at each hole from outside the part
        if np.dot(hole["normal"], hole["centre"] - centroid) < 0:
            hole["normal"] = -hole["normal"]
    if rows is None:
        rows = [_row(h, hole, d) for h, hole in zip(ids, holes)]
    budget = int(np.clip(_ALL_HOLES_POINTS // max(len(holes), 1), 500, HOLE_POINTS))
    by_x = np.argsort(points[:, 0], kind="stable")
    views = []
    for hole, row in zip(holes, rows):
        reach = _REACH_RADII * hole["radius"] + _REACH_SPACINGS * d
        around = _within(points, by_x, hole["centre"], reach)
        shown = _packed(points, filled, confidence, colours, normals, around, budget, d)
        views.append(
            {
                "id": int(row["id"]),
                "title": _title(row),
                "centre": hole["centre"].tolist(),
                "radius": float(hole["radius"]),
                "normal": hole["normal"].tolist(),
                "points": shown,
            }
        )
    overview = _packed(points, filled, confidence, colours, normals, np.arange(n), OVERVIEW_POINTS, d)
    overview["normal"] = _least_axis(points[:: max(1, n // 20000)]).tolist()
    data = {"overview": overview, "holes": views}
    summary = (
        f"{np.count_nonzero(~filled)} input points, {np.count_nonzero(filled)} new; "
        f"{len(holes)} hole(s); spacing d = {d:.6g}"
    )
    page = _page(title, summary, rows, data)
    with atomic_file(Path(path), "w") as handle:
        handle.write(page)


def _attribute(cloud: PointCloud, name: str, default: NDArray[Any]) -> NDArray[Any]:
    values = cloud.attributes.get(name)
    return default if values is None else np.asarray(values)


def _colours(cloud: PointCloud) -> NDArray[np.uint8] | None:
    """The scan's own colours as 8-bit RGB, if it has them."""
    if not all(name in cloud.attributes for name in ("red", "green", "blue")):
        return None
    return np.column_stack([eight_bit(cloud.attributes[name]) for name in ("red", "green", "blue")])


def _hole_geometry(
    points: Array, filled: NDArray[np.bool_], hole_id: NDArray[np.int64], h: int, d: float
) -> dict[str, Any]:
    members = np.flatnonzero(hole_id == h)
    rim = members[~filled[members]]
    centre = points[members].mean(axis=0) if len(members) else np.zeros(3)
    radius = float(np.linalg.norm(points[rim] - centre, axis=1).max()) if len(rim) else d
    normal = _least_axis(points[members]) if len(members) >= 3 else np.array([0.0, 0.0, 1.0])
    return {
        "centre": centre,
        "radius": radius,
        "normal": normal,
        "rim": len(rim),
        "new": int(np.count_nonzero(filled[members])),
    }


def _least_axis(points: Array) -> Array:
    """The direction in which `points` spread least (a patch's normal)."""
    if len(points) < 3:
        return np.array([0.0, 0.0, 1.0])
    centred = points - points.mean(axis=0)
    axis = np.linalg.eigh(centred.T @ centred)[1][:, 0]
    return axis if axis[np.argmax(np.abs(axis))] > 0 else -axis


def _row(h: int, hole: dict[str, Any], d: float) -> dict[str, Any]:
    return {
        "id": h,
        "rim points": hole["rim"],
        "new points": hole["new"],
        "radius (d)": round(hole["radius"] / d, 1),
    }


def _title(row: dict[str, Any]) -> str:
    kind = row.get("kind", "")
    title = f"hole {row['id']}" + (f" {row['name']}" if row.get("name") else "")
    return title + (f": {kind}" if kind else "") + (", featured" if row.get("featured") else "")


def _within(points: Array, by_x: NDArray[np.int64], centre: Array, reach: float) -> NDArray[np.int64]:
    """Indices of the points within `reach` of `centre` (through the points sorted by x)."""
    xs = points[by_x, 0]
    low, high = np.searchsorted(xs, [centre[0] - reach, centre[0] + reach])
    candidates = np.sort(by_x[low:high])
    near = np.linalg.norm(points[candidates] - centre, axis=1) <= reach
    return candidates[near]


def _packed(
    points: Array,
    filled: NDArray[np.bool_],
    confidence: Array,
    colours: NDArray[np.uint8] | None,
    normals: Array | None,
    chosen: NDArray[np.int64],
    budget: int,
    d: float,
) -> dict[str, Any]:
    """Up to `budget` of the `chosen` points (input points first, then new ones, each evenly
    thinned), packed for the page: positions as uint16 in their box, colours and normals as
    bytes, the new points' confidence as a byte, and the spacing of the points shown (`d`
    times the square root of the thinning)."""
    old, new = chosen[~filled[chosen]], chosen[filled[chosen]]
    new = _thinned(new, budget // 2 if len(old) > budget // 2 else budget - len(old))
    old = _thinned(old, budget - len(new))
    order = np.concatenate([old, new]).astype(np.int64)
    shown = points[order]
    low = shown.min(axis=0) if len(shown) else np.zeros(3)
    high = shown.max(axis=0) if len(shown) else np.ones(3)
    extent = np.where(high > low, high - low, 1.0)
    quantised = np.rint((shown - low) / extent * 65535).astype("<u2")
    rgb = np.full((len(order), 3), _GREY, dtype=np.uint8) if colours is None else colours[order].copy()
    facing = normals[order] if normals is not None else _normals(shown)
    length = np.maximum(np.linalg.norm(facing, axis=1, keepdims=True), 1e-300)
    packed_normals = np.rint(facing / length * 127).astype(np.int8)
    trust = np.rint(np.clip(confidence[new], 0, 1) * 255).astype(np.uint8)
    return {
        "before": len(old),
        "spacing": d * float(np.sqrt(max(len(chosen), 1) / max(len(order), 1))),
        "low": low.tolist(),
        "high": (low + extent).tolist(),
        "positions": _base64(quantised),
        "colours": _base64(rgb),
        "normals": _base64(packed_normals),
        "confidence": _base64(trust),
    }


def _thinned(indices: NDArray[np.int64], budget: int) -> NDArray[np.int64]:
    budget = max(budget, 0)
    if len(indices) <= budget:
        return indices
    return indices[np.linspace(0, len(indices) - 1, budget).astype(np.int64)]


def _normals(points: Array) -> Array:
    """Normals for shading a cloud that has none: the least axis of each point's 10 nearest."""
    if len(points) < 11:
        return np.tile([0.0, 0.0, 1.0], (len(points), 1))
    neighbours = knn(points, 10)[0]
    patches = points[neighbours] - points[neighbours].mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", patches, patches)
    return np.linalg.eigh(covariance)[1][:, :, 0]


def _base64(array: NDArray[Any]) -> str:
    return base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")


_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 16px 24px; color: #222; background: #fff; }
h1 { font-size: 20px; margin: 0 0 4px; } h2 { font-size: 16px; margin: 18px 0 6px; }
canvas { border: 1px solid #ccc; background: #fafafa; cursor: grab; display: block; }
.views { display: flex; gap: 12px; flex-wrap: wrap; } .views figure { margin: 0; }
figcaption { color: #555; font-size: 13px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { padding: 3px 8px; border-bottom: 1px solid #e4e4e4; text-align: left; }
tbody tr { cursor: pointer; } tbody tr:hover { background: #f0f4fb; } tr.chosen { background: #dde7f7; }
.legend { display: inline-block; width: 160px; height: 10px; vertical-align: middle;
  background: linear-gradient(to right, rgb(215,48,39), rgb(254,224,139), rgb(26,152,80)); }
.help { color: #666; font-size: 12px; }
"""


def _page(title: str, summary: str, rows: list[dict[str, Any]], data: dict[str, Any]) -> str:
    columns = [name for name in rows[0] if name not in ("centroid", "normal")] if rows else ["id"]
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in columns)
    body = "".join(
        f'<tr data-hole="{int(r["id"])}">'
        + "".join(f"<td>{html.escape(_cell(r.get(c)))}</td>" for c in columns)
        + "</tr>"
        for r in rows
    )
    script = resources.files("tvfill_rs").joinpath("report_viewer.js").read_text(encoding="utf-8")
    payload = json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'">
<title>{html.escape(title)}</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(summary)}</p>
<h2>Holes</h2>
<table id="holes"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>
<h2 id="hole-title">No hole</h2>
<div class="views">
<figure><canvas id="before" width="560" height="460"></canvas>
<figcaption>before: the input points</figcaption></figure>
<figure><canvas id="after" width="560" height="460"></canvas><figcaption>after: new points by confidence
<span class="legend"></span> 0 to 1</figcaption></figure>
</div>
<p class="help">Drag to turn, wheel to zoom, shift-drag (or right-drag) to move, double-click to look along
the hole's normal again. Click a row, or a hole's ring in the overview, to show that hole.</p>
<h2>The whole scan</h2>
<canvas id="overview" width="1132" height="640"></canvas>
<script id="report-data" type="application/json">{payload}</script>
<script>{script}</script>
</body>
</html>
"""


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)
