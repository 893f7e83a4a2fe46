"""One scan from file to file: read it, fill its holes, write the filled cloud atomically, and
the table of its holes. The unit of work of ``tvfill fill`` and of a batch on a cluster
(:mod:`tvfill_rs.distributed`), so that both write the same bytes."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import io
from .attributes import filled_cloud
from .errors import InvalidParameterError
from .holes import Detection, Hole
from .pipeline import FilledHole, FillResult, TileMap, fill_holes
from .progress import Progress


@dataclass(frozen=True)
class FillOptions:
    """What ``fill_holes`` is asked for each scan of a batch (see its parameters)."""

    sigma: float | None = None
    fill_unclosed: bool = False
    max_hole_radius: float | None = None
    scan: int | None = None  #: which scan of a file that holds several (E57); None: all as one
    tile_points: int | None = None  #: fill in tiles of about this many points (see fill_holes)


@dataclass(frozen=True)
class ScanFill:
    """One scan filled and written."""

    source: Path
    target: Path
    cloud: io.PointCloud  #: as read
    result: FillResult
    filled: io.PointCloud  #: as written: the input points and attributes, then the new points

    def report(self) -> dict[str, Any]:
        """The scan's entry in a JSON report."""
        return {
            "input": str(self.source),
            "output": str(self.target),
            "points": len(self.cloud),
            "new_points": int(self.result.is_filled.sum()),
            "holes": fill_table(self.result),
        }


def fill_file(
    source: str | os.PathLike[str],
    target: str | os.PathLike[str],
    options: FillOptions = FillOptions(),
    *,
    workers: int | None = None,
    progress: Progress | None = None,
    tile_map: TileMap | None = None,
) -> ScanFill:
    """Reads `source`, fills its holes and writes `target` atomically (a temporary file
    renamed once complete, so that an output that exists is whole). `tile_map`: how tiles
    are filled, with ``options.tile_points`` (see `fill_holes`)."""
    source, target = Path(source), Path(target)
    progress = progress if progress is not None else Progress(False)
    with progress.stage(f"reading {source}"):
        cloud = io.read(source, scan=options.scan)
    result = fill_holes(
        cloud.points,
        sigma=options.sigma,
        fill_unclosed=options.fill_unclosed,
        max_hole_radius=options.max_hole_radius,
        tile_points=options.tile_points,
        tile_map=tile_map,
        workers=workers,
        progress=progress,
    )
    with progress.stage(f"writing {target}"):
        filled = filled_cloud(cloud, result)
        io.write(target, filled)
    return ScanFill(source, target, cloud, result, filled)


def output_is_current(source: Path, target: Path) -> bool:
    """Whether `target` exists and is newer than `source`: written from it, and complete (the
    outputs are written atomically)."""
    return target.exists() and source.exists() and target.stat().st_mtime >= source.stat().st_mtime


def checked_output(path: str | os.PathLike[str], inputs: Sequence[Path]) -> Path:
    """`path` as an output: refused if it is one of `inputs` or a directory."""
    path = Path(path)
    for source in inputs:
        if path.exists() and source.exists() and path.resolve() == source.resolve():
            raise InvalidParameterError(
                f"refusing to overwrite the input {source}; choose another output path"
            )
    if path.is_dir():
        raise InvalidParameterError(f"{path} is a directory; give an output file name")
    return path


def outputs_in(folder: str | os.PathLike[str], inputs: list[Path], tag: str) -> list[Path]:
    """Where each input's output goes in `folder`: ``<stem>_<tag><suffix>``. Refused: two
    inputs with the same output, and an output that `checked_output` refuses."""
    targets = [Path(folder) / f"{source.stem}_{tag}{source.suffix}" for source in inputs]
    seen: dict[Path, Path] = {}
    for source, target in zip(inputs, targets):
        if target in seen:
            raise InvalidParameterError(
                f"{seen[target]} and {source} would both be written to {target}; rename one"
            )
        seen[target] = source
        checked_output(target, inputs)
    return targets


def hole_table(found: Detection) -> list[dict[str, Any]]:
    """One row per hole, for printing and for the JSON report."""
    return hole_rows(found.holes, found.boundary.spacing)


def hole_rows(holes: Sequence[Hole], d: float) -> list[dict[str, Any]]:
    """The rows of `hole_table` of `holes`, in a cloud of spacing `d`."""
    rows = []
    for h, hole in enumerate(holes):
        rows.append(
            {
                "id": h,
                "kind": hole.kind,
                "featured": hole.featured,
                "feature_ends": len(hole.feature_ends),
                "islands": len(hole.islands),
                "boundary_points": len(hole.boundary),
                "radius": hole.radius,
                "radius_d": hole.radius / d,
                "centroid": hole.centroid.tolist(),
                "normal": hole.normal.tolist(),
            }
        )
    return rows


def fill_table(result: FillResult) -> list[dict[str, Any]]:
    """The hole table of a fill: each hole's row, with its new points and how it was filled."""
    return filled_rows(result.holes, result.detection.boundary.spacing)


def filled_rows(holes: Sequence[FilledHole], d: float) -> list[dict[str, Any]]:
    """The rows of `fill_table` of `holes`, in a cloud of spacing `d`."""
    rows = hole_rows([filled.hole for filled in holes], d)
    for row, hole in zip(rows, holes):
        row["new_points"] = len(hole.new_points)
        row["method"], row["reason"] = hole.method, hole.reason
    return rows
