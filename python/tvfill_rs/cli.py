"""The ``tvfill`` command line.

Every command reads a point cloud, never overwrites its input, writes its outputs atomically
and, on bad input, exits with status 2 and a one-line message (no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import io
from .detect import Detection, detect_holes


class UsageError(Exception):
    """A problem with the command's arguments or input, reported in one line."""


def _output_path(value: str, inputs: Sequence[Path]) -> Path:
    path = Path(value)
    for source in inputs:
        if path.exists() and source.exists() and path.resolve() == source.resolve():
            raise UsageError(f"refusing to overwrite the input {source}; choose another output path")
    if path.is_dir():
        raise UsageError(f"{path} is a directory; give an output file name")
    return path


def _write_json(path: Path, report: dict[str, Any]) -> None:
    text = json.dumps(report, indent=2) + "\n"
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    temporary.replace(path)


def hole_table(found: Detection, points: np.ndarray) -> list[dict[str, Any]]:
    """One row per hole (and per border), for printing and for the JSON report."""
    d = found.boundary.spacing
    rows = []
    for h, hole in enumerate(found.holes):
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


def _print_table(rows: list[dict[str, Any]], borders: int, d: float) -> None:
    print(f"{len(rows)} hole(s), {borders} border(s) of the scan; spacing d = {d:.6g}")
    if not rows:
        return
    print(f"{'id':>3}  {'kind':<9} {'featured':<9} {'ends':>4} {'islands':>7} {'rim pts':>7} {'radius':>10} {'(d)':>6}")
    for r in rows:
        print(
            f"{r['id']:>3}  {r['kind']:<9} {'yes' if r['featured'] else 'no':<9} {r['feature_ends']:>4} "
            f"{r['islands']:>7} {r['boundary_points']:>7} {r['radius']:>10.4g} {r['radius_d']:>6.1f}"
        )


def _detect(args: argparse.Namespace) -> None:
    source = Path(args.scan)
    output = _output_path(args.output, [source])
    report_path = _output_path(args.json, [source, output]) if args.json else None
    cloud = io.read(source)
    found = detect_holes(cloud.points)
    feature = np.zeros(len(cloud), dtype=np.uint8)
    feature[found.features.edge] = 1
    feature[found.features.corner] = 2
    attributes = {
        "boundary": found.boundary.mask.astype(np.uint8),
        "feature": feature,
        "hole_id": found.hole_ids().astype(np.int32),
    }
    io.write(output, cloud, **attributes)
    rows = hole_table(found, cloud.points)
    _print_table(rows, len(found.borders), found.boundary.spacing)
    if report_path:
        _write_json(
            report_path,
            {"input": str(source), "points": len(cloud), "spacing": found.boundary.spacing,
             "holes": rows, "borders": [len(b) for b in found.borders]},
        )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tvfill", description="Find and fill holes in 3-D scans.")
    commands = parser.add_subparsers(dest="command", required=True)
    detect = commands.add_parser("detect", help="find and classify the holes of a scan")
    detect.add_argument("scan", help="input point cloud (.ply, .xyz, .txt, .csv)")
    detect.add_argument("-o", "--output", required=True,
                        help="output cloud with per-point boundary, feature and hole_id")
    detect.add_argument("--json", help="also write a JSON report of the holes")
    detect.set_defaults(run=_detect)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        args.run(args)
    except (UsageError, ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as error:
        print(f"tvfill {args.command}: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"tvfill {args.command}: error: not enough memory for this input", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
