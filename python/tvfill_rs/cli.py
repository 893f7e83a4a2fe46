"""The ``tvfill`` command line.

Every command reads a point cloud, never overwrites its input, writes its outputs atomically
and, on bad input, exits with status 2 and a one-line message (no traceback).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import io
from .attributes import filled_cloud
from .cloud import knn, spacing
from .holes import Detection, detect_holes, detection_field
from .pipeline import fill_holes
from .progress import Progress
from .scans import (
    FillOptions,
    ScanFill,
    checked_output,
    fill_file,
    fill_table,
    hole_table,
    output_is_current,
    outputs_in,
)


class UsageError(Exception):
    """A problem with the command's arguments or input, reported in one line."""


#: What a bad input file raises (reported in one line, never a traceback).
_INPUT_ERRORS = (ValueError, FileNotFoundError, IsADirectoryError, PermissionError, MemoryError)


def _message(error: Exception) -> str:
    return "not enough memory for this input" if isinstance(error, MemoryError) else str(error)


def _targets(inputs: Sequence[Path], output: str, tag: str) -> list[Path]:
    """The output of each input: `output` itself for a single input, else (or when `output` is
    a folder) `output/<stem>_<tag><suffix>`, the folder created if missing. Refused before
    any work: an output that is an input, and two inputs with the same output."""
    folder = Path(output)
    if len(inputs) == 1 and not folder.is_dir() and not output.endswith(("/", os.sep)):
        return [checked_output(folder, inputs)]
    if (folder.exists() and not folder.is_dir()) or (
        not folder.exists() and folder.suffix.lower() in io.CLOUD_SUFFIXES
    ):
        raise UsageError(f"{folder} is a file name; with several inputs, give a folder for the outputs")
    targets = outputs_in(folder, list(inputs), tag)
    folder.mkdir(parents=True, exist_ok=True)
    return targets


def _each(
    command: str, inputs: Sequence[Path], work: Callable[[int], dict[str, Any]], report: Path | None
) -> None:
    """`work(i)` for every input, then the JSON report of them all (if asked). With several
    inputs, one that fails is reported (one line, and in the JSON) and the others go on; the
    command then ends with status 2."""
    if len(inputs) == 1:
        reports = [work(0)]
    else:
        reports = []
        for i, source in enumerate(inputs):
            try:
                reports.append(work(i))
            except _INPUT_ERRORS as error:
                message = _message(error)
                message = message if str(source) in message else f"{source}: {message}"
                print(f"tvfill {command}: error: {message}", file=sys.stderr)
                reports.append({"input": str(source), "error": message})
    _summarise(reports, report)


def _summarise(reports: list[dict[str, Any]], report: Path | None) -> None:
    """The batch's last line (with several scans) and its JSON report; status 2 if a scan failed."""
    failed = sum("error" in r for r in reports)
    if len(reports) > 1:
        print(
            f"{len(reports) - failed} of {len(reports)} scans done" + (f", {failed} failed" if failed else "")
        )
    if report:
        _write_json(report, reports[0] if len(reports) == 1 else {"scans": reports})
    if failed:
        raise _BatchFailed


class _BatchFailed(Exception):
    """Some inputs of a batch failed (each already reported)."""


def _write_json(path: Path, report: dict[str, Any]) -> None:
    with io.atomic_file(path, "w") as handle:
        handle.write(json.dumps(report, indent=2) + "\n")


def _print_table(rows: list[dict[str, Any]], found: Detection) -> None:
    print(
        f"{len(rows)} hole(s), {len(found.borders)} border(s) "
        f"of the scan; spacing d = {found.boundary.spacing:.6g}"
    )
    if found.sample is not None:
        print(
            "(sampled irregularly or with duplicated points: "
            f"searched on an even subset of {len(found.sample)} "
            "of its points, whose spacing d is)"
        )
    if not rows:
        return
    print(
        f"{'id':>3}  {'kind':<9} {'featured':<9} {'ends':>4} "
        f"{'islands':>7} {'rim pts':>7} {'radius':>10} {'(d)':>6}"
    )
    for r in rows:
        print(
            f"{r['id']:>3}  {r['kind']:<9} {'yes' if r['featured'] else 'no':<9} {r['feature_ends']:>4} "
            f"{r['islands']:>7} {r['boundary_points']:>7} {r['radius']:>10.4g} {r['radius_d']:>6.1f}"
        )


def _detect(args: argparse.Namespace) -> None:
    sources = [Path(scan) for scan in args.scan]
    outputs = _targets(sources, args.output, "holes")
    report_path = checked_output(args.json, [*sources, *outputs]) if args.json else None

    progress = Progress()

    def detect_one(i: int) -> dict[str, Any]:
        with progress.stage(f"reading {sources[i]}"):
            cloud = io.read(sources[i], scan=args.scan_number)
        with progress.stage("finding holes"):
            found = detect_holes(*detection_field(cloud.points))  # only what detection reads is voted
        feature = np.zeros(len(cloud), dtype=np.uint8)
        feature[found.features.edge] = 1
        feature[found.features.corner] = 2
        attributes: dict[str, NDArray[Any]] = {
            "boundary": found.boundary.mask.astype(np.uint8),
            "feature": feature,
            "hole_id": found.hole_ids().astype(np.int32),
            "stray": found.boundary.stray.astype(np.uint8),
        }
        with progress.stage(f"writing {outputs[i]}"):
            io.write(outputs[i], cloud, text=False, **attributes)
        rows = hole_table(found)
        if len(sources) > 1:
            print(f"{sources[i]} -> {outputs[i]}: ", end="")
        _print_table(rows, found)
        return {
            "input": str(sources[i]),
            "output": str(outputs[i]),
            "points": len(cloud),
            "spacing": found.boundary.spacing,
            "even_subset": None if found.sample is None else len(found.sample),
            "holes": rows,
            "borders": [len(b) for b in found.borders],
        }

    _each("detect", sources, detect_one, report_path)


def _fill(args: argparse.Namespace) -> None:
    sources = [Path(scan) for scan in args.input]
    on_cluster = args.scheduler is not None or args.workers is not None
    if on_cluster and len(sources) == 1 and Path(args.output).suffix.lower() in io.CLOUD_SUFFIXES:
        raise UsageError("with --scheduler or --workers, -o is a folder for the outputs")
    outputs = (
        outputs_in(args.output, sources, "filled") if on_cluster else _targets(sources, args.output, "filled")
    )
    for option, value in (("--png", args.png), ("--html", args.html)):
        if value and (len(sources) > 1 or on_cluster):
            raise UsageError(f"{option} shows one scan's holes; give it with a single input, run here")
        if value:
            checked_output(value, [*sources, *outputs])
    report = checked_output(args.report, [*sources, *outputs]) if args.report else None
    options = FillOptions(
        args.sigma, args.fill_unclosed, args.max_hole_radius, args.scan_number, args.tile_points
    )
    if on_cluster:
        _fill_on_cluster(args, sources, options, report)
        return

    progress = Progress(not args.quiet)

    def fill_one(i: int) -> dict[str, Any]:
        if args.resume and output_is_current(sources[i], outputs[i]):
            if not args.quiet:
                print(f"{outputs[i]} is complete: skipped")
            return {"input": str(sources[i]), "output": str(outputs[i]), "skipped": "its output is complete"}
        if not (args.html or args.png):
            streamed = _fill_out_of_core(sources[i], outputs[i], options, progress, args.quiet)
            if streamed is not None:
                return streamed
        done = fill_file(sources[i], outputs[i], options, progress=progress)
        rows = fill_table(done.result)
        if args.html:
            from .report import write_report

            with progress.stage(f"writing the report {args.html}"):
                write_report(args.html, done.filled, rows=rows, title=f"tvfill: {sources[i].name}")
        if not args.quiet:
            _print_fill(done, rows)
        if args.png:
            from .render import render_holes

            with progress.stage(f"drawing {args.png}"):
                render_holes(done.result, args.png)
        return done.report()

    _each("fill", sources, fill_one, report)


def _fill_out_of_core(
    source: Path, target: Path, options: FillOptions, progress: Progress, quiet: bool
) -> dict[str, Any] | None:
    """`tvfill fill --tile-points` out of core where it applies (:mod:`tvfill_rs.outofcore`):
    its report entry, or None (with a note where the cloud needs a fill in memory)."""
    from .outofcore import fill_if_streams

    done, refused = fill_if_streams(source, target, options, progress=progress)
    if refused and not quiet:
        print(f"{refused}: filling it in memory", file=sys.stderr)
    if done is None:
        return None
    if not quiet:
        _print_reasons(done.holes)
        print(
            f"{len(done.holes)} hole(s) in {done.tiles} tiles; spacing d = {done.spacing:.6g}\n"
            f"wrote {target}: {done.points} input points + {done.new_points} new"
        )
    return done.report()


def _print_fill(done: ScanFill, rows: list[dict[str, Any]]) -> None:
    _print_table(rows, done.result.detection)
    _print_reasons(rows)
    print(f"wrote {done.target}: {len(done.cloud)} input points + {int(done.result.is_filled.sum())} new")


def _print_reasons(rows: list[dict[str, Any]]) -> None:
    """Why each hole filled otherwise than by the front, or not at all, was."""
    for row in rows:
        if row["reason"]:
            print(
                f"hole {row['id']}: {'left unfilled' if row['method'] == 'none' else row['method']}: "
                f"{row['reason']}"
            )


def _fill_on_cluster(
    args: argparse.Namespace, sources: list[Path], options: FillOptions, report: Path | None
) -> None:
    """`tvfill fill` with --scheduler or --workers: every scan a task on a Dask cluster."""
    from .distributed import connected_client, fill_files

    with connected_client(args.scheduler) as client:
        reports = fill_files(
            sources,
            args.output,
            client=client,
            workers=args.workers,
            resume=args.resume,
            options=options,
            progress=Progress(not args.quiet),
        )
    for entry in reports:
        if "error" in entry:
            print(f"tvfill fill: error: {entry['error']}", file=sys.stderr)
        elif "skipped" in entry and not args.quiet:
            print(f"{entry['output']} is complete: skipped")
        elif not args.quiet:
            print(f"wrote {entry['output']}: {entry['points']} input points + {entry['new_points']} new")
    _summarise(reports, report)


def _view(args: argparse.Namespace) -> None:
    import tempfile
    import webbrowser

    from .report import write_report

    scan = Path(args.scan)
    page = (
        checked_output(args.html, [scan] + ([Path(args.filled)] if args.filled else []))
        if args.html
        else None
    )
    progress = Progress()
    with progress.stage(f"reading {scan}"):
        cloud = io.read(scan, scan=args.scan_number)
    title = f"tvfill: {scan.name}"
    if args.filled:
        with progress.stage(f"reading {args.filled}"):
            filled = io.read(args.filled)
        if "is_filled" not in filled.attributes:
            raise UsageError(f"{args.filled} has no is_filled property; give a cloud written by tvfill fill")
        inputs = int(np.count_nonzero(filled.attributes["is_filled"] == 0))
        if inputs != len(cloud):
            raise UsageError(
                f"{args.filled} was not filled from {scan}: {inputs} input points, not {len(cloud)}"
            )
        cloud, title = filled, f"tvfill: {scan.name} and {Path(args.filled).name}"
    elif "is_filled" not in cloud.attributes:
        with progress.stage("finding holes"):
            found = detect_holes(*detection_field(cloud.points))
        cloud.attributes["hole_id"] = found.hole_ids().astype(np.int32)
    if page is None:
        handle, name = tempfile.mkstemp(prefix=f"tvfill-{scan.stem}-", suffix=".html")
        os.close(handle)
        page = Path(name)
    with progress.stage(f"writing {page}"):
        write_report(page, cloud, title=title)
    print(f"wrote {page}")
    if not args.no_open:
        webbrowser.open(page.resolve().as_uri())


def _demo(args: argparse.Namespace) -> None:
    import time

    from . import demo
    from .render import render_holes
    from .report import write_report

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    part = demo.sample_part()
    cut, removed = demo.cut(part)
    print(
        f"demo part: {len(part)} points; cut the paper's five holes ({len(part) - len(cut)} points removed)"
    )
    result = fill_holes(cut)
    d = result.field.spacing
    print(
        f"spacing d = {d:.4f}; found {len(result.holes)} holes; "
        f"filled in {time.perf_counter() - start:.1f} s\n"
    )
    print(
        f"{'hole':<5} {'what':<30} {'found':<22} {'new':>4} "
        f"{'max err':>9} {'mean err':>9} {'max (d)':>8} {'coverage':>9}"
    )
    shown, names = [], []  # the picture's panels, in the demo's order
    for (name, what, centre, _), lost in zip(demo.HOLES, removed):
        filled = min(result.holes, key=lambda h: float(np.linalg.norm(h.hole.centroid - np.array(centre))))
        new = result.points[filled.new_points]
        error = demo.surface_distance(new) if len(new) else np.array([np.nan])
        coverage = float(np.mean(knn(result.points, 1, lost)[1][:, 0] <= d))
        found = f"{filled.hole.kind}, " + (
            f"{len(filled.hole.feature_ends)} edges in" if filled.hole.featured else "no edge"
        )
        print(
            f"{name:<5} {what:<30} {found:<22} {len(new):>4} {error.max():>9.4f} {error.mean():>9.4f} "
            f"{error.max() / d:>8.3f} {coverage:>9.1%}"
        )
        if len(new):
            shown.append(filled)
            names.append(f"{name} ({what})")
    cloud_path, picture, page = out / "demo_filled.ply", out / "demo.png", out / "demo_report.html"
    output = filled_cloud(io.PointCloud(cut), result)
    io.write(cloud_path, output)
    render_holes(result, picture, holes=shown, names=names)
    rows = fill_table(result)
    for row, hole in zip(rows, result.holes):
        if hole in shown:
            row["name"] = names[shown.index(hole)]
    write_report(page, output, rows=rows, title="tvfill demo: the paper's five holes")
    print("\nerrors: distance of the new points to the exact surface, in model units and in d; coverage:")
    print("share of the removed points within 1 d of an output point.")
    print(f"wrote {cloud_path}, {picture} and {page} ({time.perf_counter() - start:.1f} s in all)")


def _eval(args: argparse.Namespace) -> None:
    from .evaluate import distance_to_mesh, read_mesh, sample_mesh

    cloud = io.read(args.filled)
    if "is_filled" not in cloud.attributes:
        raise UsageError(f"{args.filled} has no is_filled property; give a cloud written by tvfill fill")
    vertices, faces = read_mesh(args.reference)
    filled = cloud.attributes["is_filled"].astype(bool)
    original, new = cloud.points[~filled], cloud.points[filled]
    d = spacing(original)
    error = distance_to_mesh(new, vertices, faces) if len(new) else np.zeros(0)
    # The holes: where the reference surface has no input point within 1.5 d, near the points
    # that filled a hole (within their spread of its centre). Coverage: the share of that
    # surface within 1 d of a new point. (Without hole ids, all new points count as one hole.)
    surface = sample_mesh(vertices, faces, 200_000)
    missing = surface[knn(original, 1, surface)[1][:, 0] > 1.5 * d]
    ids = cloud.attributes.get("hole_id", np.zeros(len(cloud), np.int64))[filled]
    in_holes = np.zeros(len(missing), dtype=bool)
    for h in np.unique(ids):
        members = new[ids == h]
        centre = members.mean(axis=0)
        reach = np.linalg.norm(members - centre, axis=1).max() + d
        in_holes |= np.linalg.norm(missing - centre, axis=1) <= reach
    missing = missing[in_holes]
    coverage = (
        float(np.mean(knn(new, 1, missing)[1][:, 0] <= d)) if len(missing) and len(new) else float("nan")
    )
    report: dict[str, Any] = {
        "filled": str(args.filled),
        "reference": str(args.reference),
        "new_points": int(len(new)),
        "spacing": d,
        "max_error": float(error.max()) if len(error) else 0.0,
        "mean_error": float(error.mean()) if len(error) else 0.0,
        "coverage": coverage,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{len(new)} new points; spacing d = {d:.6g}")
        print(f"max error  {report['max_error']:.6g} ({report['max_error'] / d:.3f} d)")
        print(f"mean error {report['mean_error']:.6g} ({report['mean_error'] / d:.3f} d)")
        print(f"coverage of the holes: {coverage:.1%}")


_SCAN_HELP = (
    "of an E57 file with several scans, only scan number SCAN (from 0); all, with scan_id, by default"
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tvfill", description="Find and fill holes in 3-D scans.")
    commands = parser.add_subparsers(dest="command", required=True)
    detect = commands.add_parser("detect", help="find and classify the holes of a scan")
    detect.add_argument(
        "scan", nargs="+", help="input point cloud(s) (.ply, .pcd, .las, .laz, .e57, .xyz, .txt, .csv)"
    )
    detect.add_argument(
        "-o",
        "--output",
        required=True,
        help="output cloud with per-point boundary, feature, hole_id and stray; with several "
        "inputs, a folder (each output named <stem>_holes<suffix>)",
    )
    detect.add_argument("--json", help="also write a JSON report of the holes")
    detect.add_argument("--scan", dest="scan_number", type=int, help=_SCAN_HELP)
    detect.set_defaults(run=_detect)

    fill = commands.add_parser("fill", help="find the holes of a scan and fill them")
    fill.add_argument(
        "input", nargs="+", help="input point cloud(s) (.ply, .pcd, .las, .laz, .e57, .xyz, .txt, .csv)"
    )
    fill.add_argument(
        "-o",
        "--output",
        required=True,
        help="output cloud: input points, then the new ones; with several inputs, a folder "
        "(each output named <stem>_filled<suffix>)",
    )
    fill.add_argument("--sigma", type=float, help="voting scale in model units (default 2.8 d)")
    fill.add_argument(
        "--fill-unclosed", action="store_true", help="also fill notches cut into the scan's border"
    )
    fill.add_argument(
        "--max-hole-radius",
        type=float,
        help="leave holes larger than this (model units) unfilled, e.g. openings that belong to the part",
    )
    fill.add_argument("--report", help="write a JSON report of the holes (of every scan)")
    fill.add_argument("--png", help="write a picture of every hole, each seen along its normal")
    fill.add_argument(
        "--html", help="write a report to look at: the hole table and each hole in 3-D, before and after"
    )
    fill.add_argument("--scan", dest="scan_number", type=int, help=_SCAN_HELP)
    fill.add_argument(
        "--tile-points",
        type=int,
        help="fill a larger scan in tiles of about this many points, each with a halo (the same result)",
    )
    fill.add_argument("--quiet", action="store_true", help="print nothing but errors")
    fill.add_argument(
        "--resume", action="store_true", help="skip the scans whose output exists and is newer than the scan"
    )
    fill.add_argument(
        "--scheduler",
        help="fill on this Dask cluster (e.g. tcp://10.0.0.5:8786), each scan a task; -o a folder",
    )
    fill.add_argument(
        "--workers", type=int, help="fill on a local Dask cluster of this many processes; -o a folder"
    )
    fill.set_defaults(run=_fill)

    view = commands.add_parser("view", help="look at a scan's holes, or at their fill, in the browser")
    view.add_argument("scan", help="a point cloud (its holes are found, unless tvfill fill wrote it)")
    view.add_argument("filled", nargs="?", help="the cloud tvfill fill wrote from it")
    view.add_argument("--html", help="where to write the page (default: a temporary file)")
    view.add_argument("--no-open", action="store_true", help="write the page, do not open a browser")
    view.add_argument("--scan", dest="scan_number", type=int, help=_SCAN_HELP)
    view.set_defaults(run=_view)

    demo = commands.add_parser("demo", help="fill the five kinds of hole in a built-in CAD-like part")
    demo.add_argument("--out", default="tvfill-demo", help="folder for the filled cloud and the picture")
    demo.set_defaults(run=_demo)

    evaluate = commands.add_parser("eval", help="errors of filled points against a reference mesh")
    evaluate.add_argument("filled", help="a cloud written by tvfill fill (with is_filled)")
    evaluate.add_argument("--reference", required=True, help="reference mesh (.ply, .obj, .off)")
    evaluate.add_argument("--json", action="store_true", help="print the numbers as JSON")
    evaluate.set_defaults(run=_eval)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        args.run(args)
    except _BatchFailed:
        return 2
    except (UsageError, *_INPUT_ERRORS) as error:
        print(f"tvfill {args.command}: error: {_message(error)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
