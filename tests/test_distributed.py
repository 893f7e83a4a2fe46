"""Batches of scans on a real Dask cluster: a scheduler and worker processes on 127.0.0.1
started with Dask's own commands, or a LocalCluster. Outputs must be byte for byte those of
the one-process command line, survive a killed worker, resume, and fail per scan."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tvfill_rs as tv
from tests.support import shapes

distributed = pytest.importorskip("distributed")


def tvfill(*args, **popen):
    command = [sys.executable, "-m", "tvfill_rs.cli", *map(str, args)]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **popen)


def finished(process, timeout=300):
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """Six holed scans (spheres and planes, about 6-12k points each, two holes each), each
    filled in about a second, and their outputs from the one-process command line."""
    folder = tmp_path_factory.mktemp("scans")
    paths = []
    for i in range(6):
        rng = np.random.default_rng(i)
        points = shapes.random_sphere(22.0, rng) if i % 2 else shapes.plane(90.0, 1.0, rng)[0]
        for centre in points[rng.choice(len(points), 2, replace=False)]:
            points = shapes.cut(points, centre, 4.5)
        path = folder / f"scan{i}.ply"
        tv.write(path, points, intensity=np.arange(len(points), dtype=np.float32))
        paths.append(path)
    code, _, err = finished(tvfill("fill", *paths, "-o", folder / "local", "--quiet"))
    assert code == 0, err
    return paths, folder / "local"


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers (no nanny: a killed worker stays dead),
    started as a user would; yields the scheduler's address and the worker processes."""
    scheduler_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [
        subprocess.Popen(
            [*dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard"]
            + ["--scheduler-file", str(scheduler_file)],
            **quiet,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [
            subprocess.Popen(
                [*dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"]
                + ["--host", "127.0.0.1", "--memory-limit", "4GB"],
                **quiet,
            )
            for _ in range(2)
        ]
        processes += workers
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for process in processes:
            process.kill()
            process.wait()


def busy(dask_worker):
    """How many tasks a worker is running (a task goes on when its client has gone)."""
    return len(dask_worker.state.executing)


def outputs(folder):
    return sorted(path.name for path in folder.glob("*_filled.ply"))


def assert_same_outputs(folder, local, count):
    assert outputs(folder) == outputs(local) and len(outputs(local)) == count
    for name in outputs(local):
        assert (folder / name).read_bytes() == (local / name).read_bytes(), name


def test_a_batch_on_a_scheduler_survives_a_killed_worker(scans, cluster, tmp_path):
    paths, local = scans
    address, workers = cluster
    out = tmp_path / "out"
    batch = tvfill("fill", *paths, "-o", out, "--scheduler", address, "--report", tmp_path / "report.json")
    deadline = time.monotonic() + 120
    while not outputs(out) and time.monotonic() < deadline and batch.poll() is None:
        time.sleep(0.05)
    assert len(outputs(out)) < len(paths), "the batch ended before a worker could be killed"
    workers[0].send_signal(signal.SIGKILL)  # mid-batch: it holds a scan of its own
    code, _, err = finished(batch)
    assert code == 0, err
    assert_same_outputs(out, local, len(paths))
    report = json.loads((tmp_path / "report.json").read_text())
    assert [scan["input"] for scan in report["scans"]] == [str(path) for path in paths]
    assert not list(out.glob(".*.part"))  # the killed worker's unfinished file is cleared


def test_resume_after_an_interrupted_batch_does_only_what_is_missing(scans, cluster, tmp_path):
    paths, local = scans
    address, _ = cluster
    out = tmp_path / "out"
    batch = tvfill("fill", *paths, "-o", out, "--scheduler", address)
    deadline = time.monotonic() + 120
    while len(outputs(out)) < 2 and time.monotonic() < deadline and batch.poll() is None:
        time.sleep(0.05)
    batch.send_signal(signal.SIGKILL)  # the client goes: the scheduler drops its waiting tasks
    batch.communicate()
    with distributed.Client(address, timeout=60) as client:  # the running ones end (and write)
        while any(client.run(busy).values()) and time.monotonic() < deadline:
            time.sleep(0.05)
    done = {name: (out / name).stat().st_mtime_ns for name in outputs(out)}
    assert 2 <= len(done) < len(paths)
    code, printed, err = finished(tvfill("fill", *paths, "-o", out, "--scheduler", address, "--resume"))
    assert code == 0, err
    assert printed.count("is complete: skipped") == len(done)
    assert {name: (out / name).stat().st_mtime_ns for name in done} == done  # not written again
    assert_same_outputs(out, local, len(paths))


def test_bad_scans_fail_alone_and_the_cluster_goes_on(scans, cluster, tmp_path):
    paths, local = scans
    address, _ = cluster
    truncated, with_nan = tmp_path / "truncated.ply", tmp_path / "nan.ply"
    truncated.write_bytes(paths[0].read_bytes()[:2000])
    points = tv.read(paths[1]).points
    points[5] = np.nan
    tv.write(with_nan, points)
    out = tmp_path / "out"
    code, _, err = finished(
        tvfill("fill", truncated, paths[0], with_nan, paths[1], "-o", out, "--scheduler", address)
    )
    assert code == 2
    problems = [line for line in err.splitlines() if not line.startswith("tvfill: ")]  # not progress
    assert len(problems) == 2 and all(line.startswith("tvfill fill: error: ") for line in problems), err
    assert "truncated.ply" in problems[0] and "nan.ply" in problems[1] and "NaN" in problems[1]
    assert outputs(out) == ["scan0_filled.ply", "scan1_filled.ply"]
    for name in outputs(out):
        assert (out / name).read_bytes() == (local / name).read_bytes()
    with distributed.Client(address, timeout=60) as client:  # the cluster still works
        assert len(client.scheduler_info()["workers"]) == 2
        assert client.submit(sum, [1, 2]).result() == 3


def test_fill_files_on_a_local_cluster(scans, tmp_path):
    paths, local = scans
    reports = tv.distributed.fill_files(paths[:3], tmp_path / "out", workers=2)
    assert [r["input"] for r in reports] == [str(p) for p in paths[:3]]
    assert all(r["new_points"] > 0 for r in reports)
    for report in reports:
        output = Path(report["output"])
        assert output.read_bytes() == (local / output.name).read_bytes()


def test_tiles_on_a_local_cluster_give_the_untiled_fill():
    rng = np.random.default_rng(7)
    points = shapes.plane(150.0, 1.0, rng)[0]
    for centre in ([0.0, 0.0, 0.0], [40.0, -30.0, 0.0], [-50.0, 45.0, 0.0]):
        points = shapes.cut(points, centre, 5.0)
    whole = tv.fill_holes(points, max_hole_radius=8.0)
    tiled = tv.distributed.fill_tiles(points, workers=2, tile_points=6000, max_hole_radius=8.0)
    assert sorted(len(h.new_points) for h in whole.holes if h.hole.kind != "unclosed") == sorted(
        len(h.new_points) for h in tiled.holes
    )
    assert len(tiled.new_points) == len(whole.new_points) > 0
    distance = max(
        tv.knn(whole.new_points, 1, tiled.new_points)[1].max(),
        tv.knn(tiled.new_points, 1, whole.new_points)[1].max(),
    )
    assert distance <= 1e-6


def test_a_large_scan_of_a_batch_is_filled_in_tiles_on_the_cluster(scans, tmp_path):
    """The plane out of core, its tiles tasks; the random sphere in memory (its holes are
    searched on an even subset), its tiles tasks too: the command line's outputs."""
    paths, local = scans
    options = tv.FillOptions(tile_points=4000, max_hole_radius=8.0)
    reports = tv.distributed.fill_files(paths[:2], tmp_path / "out", workers=2, options=options)
    tiled_here = [*paths[:2], "-o", tmp_path / "here", "--tile-points", 4000, "--max-hole-radius", 8]
    code, _, err = finished(tvfill("fill", *tiled_here))
    assert code == 0, err
    assert "sampled irregularly" in err and err.count("filling it in memory") == 1  # the sphere
    for path in paths[:2]:
        name = f"{path.stem}_filled.ply"
        assert (tmp_path / "out" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()
    for path, report in zip(paths[:2], reports):
        alone = tv.fill_holes(tv.read(path).points, max_hole_radius=8.0)
        tiled = tv.read(report["output"])
        new = tiled.points[tiled.attributes["is_filled"] == 1]
        assert len(new) == len(alone.new_points) > 0
        assert (
            max(tv.knn(alone.new_points, 1, new)[1].max(), tv.knn(new, 1, alone.new_points)[1].max()) <= 1e-6
        )
