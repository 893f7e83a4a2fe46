"""The report of a million-point scan: the cost of carrying attributes to the new points, of
writing the page, its size, and how soon headless Chromium has drawn it (not a test).

    python -m benchmarks.bench_report [--points 1000000]

The scan: a coloured sheet z = 20 sin(x / 150) on a grid of spacing 1 with 20 holes of radius
4-15. Chromium (the Debian package) loads the page from disk with the network off; the page
records when its views are drawn.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import tvfill_rs as tv
from tvfill_rs.report import write_report


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=1_000_000)
    args = parser.parse_args()
    rng = np.random.default_rng(3)
    side = np.arange(0, np.sqrt(args.points))
    u, v = np.meshgrid(side, side)
    points = np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size)])
    keep = np.ones(len(points), dtype=bool)
    for centre in rng.uniform(0.1 * side[-1], 0.9 * side[-1], (20, 2)):
        keep &= np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]) > rng.uniform(4, 15)
    points = points[keep]
    points[:, 2] = 20 * np.sin(points[:, 0] / 150)
    grey = (255 * points[:, 0] / side[-1]).astype(np.uint8)
    scan = tv.PointCloud(points, {"red": grey, "green": grey, "blue": grey})
    result = tv.fill_holes(points)
    start = time.perf_counter()
    filled = tv.filled_cloud(scan, result)
    carried = time.perf_counter() - start
    folder = Path(tempfile.mkdtemp())
    page = folder / "report.html"
    start = time.perf_counter()
    write_report(page, filled)
    written = time.perf_counter() - start
    print(f"{len(points)} points, {int(result.is_filled.sum())} new in {len(result.holes)} holes")
    print(f"  filled_cloud (attributes of the new points) {carried:6.2f} s")
    size = page.stat().st_size / 1e6
    print(f"  write_report                                {written:6.2f} s, page {size:.1f} MB")
    browser = shutil.which("chromium")
    if browser is None:
        print("  (chromium is not installed: the page is not loaded)")
        return
    offline = ["--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9"]
    dom = subprocess.run(
        [browser, "--headless=new", "--no-sandbox", "--disable-gpu", *offline, f"--user-data-dir={folder}/p"]
        + ["--dump-dom", page.as_uri()],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    ready = re.search(r'data-ready-ms="(\d+)"', dom)
    seconds = int(ready.group(1)) / 1000 if ready else float("nan")
    print(f"  drawn by headless Chromium {seconds:.2f} s after navigation")


if __name__ == "__main__":
    main()
