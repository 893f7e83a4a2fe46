"""Scans on a Dask cluster (``dask.distributed``, the ``dask`` extra): many scans, each one
task, read, filled and written by whichever worker the scheduler gives it (`fill_files`); or
one large cloud, each of its tiles a task (`fill_tiles`).

Tasks are pure (a scan's output depends only on its file and the options) and write their
output atomically, so a worker lost mid-batch costs only the tasks it held, which the
scheduler runs again elsewhere; an output that exists is complete. A scan that fails (a
malformed file, a NaN) is reported with its one-line message and the others go on.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from . import _validate
from .errors import InvalidParameterError, TvfillError
from .outofcore import fill_if_streams
from .pipeline import FillResult, fill_holes
from .progress import Progress
from .scans import FillOptions, fill_file, output_is_current, outputs_in

#: What a task reports as its scan's failure rather than raising: bad input, never a bug.
_SCAN_ERRORS = (ValueError, OSError, MemoryError)


def fill_files(
    inputs: Sequence[str | os.PathLike[str]],
    output_dir: str | os.PathLike[str],
    *,
    client: Any = None,
    workers: int | None = None,
    resume: bool = False,
    threads_per_scan: int | None = None,
    options: FillOptions = FillOptions(),
    progress: bool | Progress = False,
) -> list[dict[str, Any]]:
    """Fills every scan of `inputs` on a Dask cluster, each written to `output_dir` as
    ``<stem>_filled<suffix>``; returns one report per scan, in the order of `inputs`.

    client : a ``distributed.Client`` of a running cluster; None starts a ``LocalCluster``
        of `workers` processes (default 2) on this machine for the batch.
    resume : skip the scans whose output exists and is newer than the scan (outputs are
        written atomically, so one that exists is complete).
    threads_per_scan : the threads each task fills with (results do not depend on it);
        default: with a local cluster, this machine's cores shared among its workers; with
        `client`, every core of the worker's machine.

    With ``options.tile_points``, a scan of more points has its tiles filled as tasks too.
    A report holds ``input``, ``output`` and, for a scan filled, ``points``, ``new_points``
    and ``holes``; for one skipped, ``skipped``; for one that failed, ``error`` (one line).
    The outputs are byte for byte those of ``tvfill fill`` run on one machine.
    """
    sources = [Path(source) for source in inputs]
    folder = Path(output_dir)
    if folder.exists() and not folder.is_dir():
        raise InvalidParameterError(f"{folder} is a file; give a folder for the outputs")
    if workers is not None:
        _validate.count(workers, "workers")
    targets = outputs_in(folder, sources, "filled")
    folder.mkdir(parents=True, exist_ok=True)
    reports: list[dict[str, Any] | None] = [None] * len(sources)
    todo = []
    for i, (source, target) in enumerate(zip(sources, targets)):
        if resume and output_is_current(source, target):
            reports[i] = {"input": str(source), "output": str(target), "skipped": "its output is complete"}
        else:
            todo.append(i)
    progress = Progress.of(progress)
    if todo:
        as_completed = _dask().as_completed
        with _connected(client, workers) as (cluster, shared_threads):
            threads = threads_per_scan if threads_per_scan is not None else shared_threads
            futures = {
                cluster.submit(_fill_task, str(sources[i]), str(targets[i]), options, threads, pure=False): i
                for i in todo
            }
            steps = progress.steps("filling scans", len(todo), "scan")
            for future in as_completed(futures):
                i = futures[future]
                error = future.exception()
                # A task raises only on a bug or on a cluster that gives up on it (a task whose
                # workers keep dying); either is that scan's failure, not the batch's.
                reports[i] = future.result() if error is None else _failure(sources[i], error)
                steps.done(sources[i].name)
            steps.close()
    for target in targets:  # what a worker killed while writing left (outputs are renamed whole)
        for unfinished in folder.glob(f".{target.name}.*.part"):
            unfinished.unlink(missing_ok=True)
    return [report for report in reports if report is not None]


def fill_tiles(
    points: Any,
    normals: Any = None,
    *,
    client: Any = None,
    workers: int | None = None,
    tile_points: int = 1_000_000,
    sigma: float | None = None,
    max_hole_radius: float | None = None,
    threads_per_tile: int | None = None,
) -> FillResult:
    """`fill_holes` of one large cloud in tiles of about `tile_points` points, each tile a
    task on a Dask cluster (`client`, or a LocalCluster of `workers` processes): the same
    result as in one process. The tiles' points go to the workers with their tasks."""
    if workers is not None:
        _validate.count(workers, "workers")
    with _connected(client, workers) as (cluster, shared_threads):
        threads = threads_per_tile if threads_per_tile is not None else shared_threads
        return fill_holes(
            points,
            normals,
            sigma=sigma,
            max_hole_radius=max_hole_radius,
            tile_points=tile_points,
            tile_map=_mapped_on(cluster, threads),
        )


def _fill_task(source: str, target: str, options: FillOptions, threads: int | None) -> dict[str, Any]:
    """One scan, on a worker: its report, or its failure as a report. A scan of more than
    ``options.tile_points`` points has its tiles filled as tasks of their own, on any worker
    (this task waits for them without holding its worker's thread), out of core where it
    streams (`outofcore.fill_if_streams`, as ``tvfill fill`` does)."""
    try:
        if options.tile_points is None:
            return fill_file(source, target, options, workers=threads).report()
        with _dask().worker_client() as client:
            tiles = _mapped_on(client, threads)
            streamed, _ = fill_if_streams(source, target, options, workers=threads, tile_map=tiles)
            if streamed is not None:
                return streamed.report()
            return fill_file(source, target, options, workers=threads, tile_map=tiles).report()
    except _SCAN_ERRORS as error:
        return _failure(Path(source), error)


def _mapped_on(
    client: Any, threads: int | None
) -> Callable[[Callable[[Any], Any], list[Any]], Iterator[Any]]:
    """A `tile_map` that fills each tile as a task of `client`'s cluster, with `threads`,
    giving the results as they come (so that the client holds one at a time)."""

    def tile_map(fill: Callable[[Any], Any], jobs: list[Any]) -> Iterator[Any]:
        jobs = [dataclasses.replace(job, workers=threads) for job in jobs]
        for future in _dask().as_completed(client.map(fill, jobs, pure=False)):
            yield future.result()
            future.release()

    return tile_map


def _failure(source: Path, error: BaseException) -> dict[str, Any]:
    message = "not enough memory for this input" if isinstance(error, MemoryError) else str(error)
    message = message.splitlines()[0] if message else type(error).__name__
    if not isinstance(error, (TvfillError, OSError, MemoryError)):
        message = f"{type(error).__name__}: {message}"
    return {"input": str(source), "error": message if str(source) in message else f"{source}: {message}"}


@contextmanager
def connected_client(address: str | None) -> Iterator[Any]:
    """A client of the Dask scheduler at `address` for the block, or None without one."""
    if address is None:
        yield None
        return
    Client = _dask().Client
    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as error:
        raise InvalidParameterError(f"no Dask scheduler answers at {address}: {error}") from error
    with client:
        yield client


def _dask() -> Any:
    try:
        import distributed
    except ImportError as error:
        raise InvalidParameterError(
            'a batch on a cluster needs Dask: pip install "tvfill-rs[dask]"'
        ) from error
    return distributed


@contextmanager
def _connected(client: Any, workers: int | None) -> Iterator[tuple[Any, int | None]]:
    """`client` itself, or a client of a LocalCluster of `workers` processes (one task at a
    time each) for the block; with the threads a task of that cluster may use."""
    if client is not None:
        yield client, None
        return
    distributed = _dask()
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    count = workers or 2
    with (
        LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as local,
    ):
        yield local, max(1, (os.cpu_count() or 1) // count)
