"""Pictures of holes before and after filling (matplotlib, Agg backend, no display needed)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .io import atomic_file
from .pipeline import FillResult


def render_holes(
    result: FillResult, path: str | os.PathLike[str], *, names: list[str] | None = None, max_holes: int = 8
) -> None:
    """A PNG with one column per hole: the points around it before (top) and after (bottom)
    filling, new points in red. Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    filled = [h for h in result.holes if len(h.new_points)][:max_holes]
    columns = max(len(filled), 1)
    figure = plt.figure(figsize=(3.2 * columns, 6.4), dpi=110)
    original = result.points[~result.is_filled]
    for column, hole in enumerate(filled):
        centre, reach = hole.hole.centroid, 1.8 * hole.hole.radius + 3 * result.field.spacing
        around = original[np.linalg.norm(original - centre, axis=1) <= reach]
        new = result.points[hole.new_points]
        view = _view(hole.hole.normal)
        for row, show_new in enumerate((False, True)):
            axes = figure.add_subplot(2, columns, row * columns + column + 1, projection="3d")
            axes.scatter(*around.T, s=2, c="0.45", depthshade=False)
            if show_new:
                axes.scatter(*new.T, s=5, c="#d62728", depthshade=False)
            axes.view_init(*view)
            _equal(axes, np.vstack([around, new]))
            axes.set_axis_off()
            title = names[column] if names and column < len(names) else f"hole {column}"
            axes.set_title(f"{title}: {'after' if show_new else 'before'}", fontsize=9)
    figure.tight_layout()
    try:
        with atomic_file(Path(path), "wb") as handle:
            figure.savefig(handle, format="png")
    finally:
        plt.close(figure)


def _view(normal: NDArray[np.float64]) -> tuple[float, float]:
    """Elevation and azimuth (degrees) looking at the hole along its normal, tilted a little."""
    x, y, z = normal
    elevation = np.degrees(np.arcsin(np.clip(z, -1, 1)))
    azimuth = np.degrees(np.arctan2(y, x))
    return float(np.clip(elevation, -80, 80) * 0.8 + 10), float(azimuth + 20)


def _equal(axes, points: NDArray[np.float64]) -> None:
    centre = (points.max(axis=0) + points.min(axis=0)) / 2
    half = (points.max(axis=0) - points.min(axis=0)).max() / 2
    axes.set_xlim(centre[0] - half, centre[0] + half)
    axes.set_ylim(centre[1] - half, centre[1] + half)
    axes.set_zlim(centre[2] - half, centre[2] + half)
