"""A picture of the holes (matplotlib, Agg backend, no display needed): one panel per hole
in a grid, each seen along the hole's normal, input points shaded by height along it and
new points coloured by confidence."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .io import atomic_file
from .pipeline import FilledHole, FillResult

_PANEL_INCHES = 3.4


def render_holes(
    result: FillResult,
    path: str | os.PathLike[str],
    *,
    holes: list[FilledHole] | None = None,
    names: list[str] | None = None,
    max_holes: int = 24,
) -> None:
    """A PNG of the holes, written atomically: `holes` in their order (default: every hole,
    those left unfilled too), at most `max_holes`, titled by `names` (default: hole and number)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    filled = list(result.holes if holes is None else holes)[:max_holes]
    columns = _columns(len(filled))
    rows = max(math.ceil(len(filled) / columns), 1)
    figure, grid = plt.subplots(
        rows, columns, figsize=(_PANEL_INCHES * columns, _PANEL_INCHES * rows + 0.4), dpi=110, squeeze=False
    )
    original = result.points[~result.is_filled]
    d = result.field.spacing
    middle = original.mean(axis=0)
    for number, axes in enumerate(grid.flat):
        axes.set_axis_off()
        if number >= len(filled):
            continue
        hole = filled[number]
        centre, reach = hole.hole.centroid, 1.6 * hole.hole.radius + 4 * d
        around = original[np.linalg.norm(original - centre, axis=1) <= reach]
        new = result.points[hole.new_points]
        outward = np.dot(hole.hole.normal, centre - middle) >= 0  # look from outside the part
        u, v, w = _frame(hole.hole.normal if outward else -hole.hole.normal)
        # Dots about as wide as the points are apart (a panel spans 2 reach; sizes in points²).
        dot = (_PANEL_INCHES * 72 / (2 * reach / d)) ** 2
        # Farther points first, so nearer ones are drawn over them.
        for points, colour in ((around, None), (new, result.confidence[hole.new_points])):
            order = np.argsort((points - centre) @ w)
            flat = (points[order] - centre) @ np.column_stack([u, v])
            if colour is None:
                height = (points[order] - centre) @ w
                axes.scatter(
                    *flat.T, s=0.35 * dot, c=height, cmap="Greys_r", vmin=-reach, vmax=reach, linewidths=0
                )
            else:
                axes.scatter(
                    *flat.T, s=0.5 * dot, c=colour[order], cmap="RdYlGn", vmin=0, vmax=1, linewidths=0
                )
        axes.set_aspect("equal")
        axes.set_xlim(-reach, reach)
        axes.set_ylim(-reach, reach)
        title = names[number] if names and number < len(names) else f"hole {result.holes.index(hole)}"
        what = f"{len(new)} new points ({hole.method})" if len(new) else "left unfilled"
        axes.set_title(f"{title}\n{hole.hole.kind}, {what}", fontsize=9)
    figure.suptitle(
        "seen along each hole's normal; new points by confidence: red 0, yellow 0.5, green 1", fontsize=9
    )
    figure.tight_layout()
    try:
        with atomic_file(Path(path), "wb") as handle:
            figure.savefig(handle, format="png")
    finally:
        plt.close(figure)


def _columns(panels: int) -> int:
    """Up to 4 columns, as few empty cells as can be (5 and 6 panels in 3 columns)."""
    if panels <= 4:
        return max(panels, 1)
    return min((4, 3), key=lambda c: -panels % c)


def _frame(normal: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """Two axes across the normal and the normal itself (towards the viewer)."""
    w = normal / np.linalg.norm(normal)
    helper = np.array([0.0, 0.0, 1.0]) if abs(w[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, w)
    u /= np.linalg.norm(u)
    return u, np.cross(w, u), w
