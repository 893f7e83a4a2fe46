"""The HTML report, loaded in a real browser (headless Chromium) from disk with the network
off: the views are drawn, the table lists every hole, a 1M-point scan's page is small and fast;
and the PNG's panels."""

import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest
from matplotlib import image

import tvfill_rs as tv
from tests.support import shapes
from tvfill_rs.report import write_report

NO_NETWORK = [
    "--host-resolver-rules=MAP * ~NOTFOUND",
    "--proxy-server=127.0.0.1:9",
    "--proxy-bypass-list=<-loopback>",
]


@pytest.fixture(scope="module")
def chromium():
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        if os.environ.get("TVFILL_REQUIRE_BROWSER"):  # set by .ci/run, which installs it
            pytest.fail("chromium is not installed")
        pytest.skip("chromium is not installed (Debian package chromium)")
    return found


def open_page(chromium, page, tmp_path, *, screenshot=None):
    """The page's DOM after its scripts ran (and a screenshot, if asked), offline."""
    common = [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,2000"]
    common += NO_NETWORK + [f"--user-data-dir={tmp_path / 'profile'}"]
    if screenshot is not None:
        subprocess.run(
            [*common, f"--screenshot={screenshot}", page.resolve().as_uri()],
            capture_output=True,
            timeout=120,
            check=True,
        )
    done = subprocess.run(
        [*common, "--dump-dom", page.resolve().as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    return done.stdout


def tvfill(*args):
    return subprocess.run(
        [sys.executable, "-m", "tvfill_rs.cli", *map(str, args)], capture_output=True, text=True, timeout=300
    )


@pytest.fixture
def scan_with_holes(tmp_path):
    rng = np.random.default_rng(5)
    points, _ = shapes.plane(50.0, 1.0, rng)
    for centre, radius in (((-12, -10), 4.0), ((10, 8), 6.5), ((-8, 14), 3.5)):
        points = shapes.cut(points, np.array([*centre, 0.0]), radius)
    points[:, 2] = 0.02 * points[:, 0] ** 2  # a curved sheet
    path = tmp_path / "scan.ply"
    tv.write(
        path,
        points,
        red=np.full(len(points), 200, np.uint8),
        green=np.zeros(len(points), np.uint8),
        blue=np.zeros(len(points), np.uint8),
    )
    return path


def drawn_counts(dom):
    return {name: int(count) for name, count in re.findall(r'id="(\w+)"[^>]*data-drawn="(\d+)"', dom)}


def test_fill_report_draws_every_view_and_lists_every_hole(chromium, scan_with_holes, tmp_path):
    out, report, page, shot = (tmp_path / n for n in ("out.ply", "report.json", "report.html", "shot.png"))
    result = tvfill("fill", scan_with_holes, "-o", out, "--report", report, "--html", page, "--quiet")
    assert result.returncode == 0, result.stderr
    holes = json.loads(report.read_text())["holes"]
    assert len(holes) == 3
    text = page.read_text()
    assert not re.search(r"(src|href)=\"https?:", text)  # nothing to fetch
    dom = open_page(chromium, page, tmp_path, screenshot=shot)
    rows = re.findall(r'<tr data-hole="(\d+)"', dom)
    assert sorted(map(int, rows)) == sorted(h["id"] for h in holes)
    drawn = drawn_counts(dom)
    assert drawn["overview"] > 2000 and drawn["before"] > 300 and drawn["after"] > drawn["before"]
    # The screenshot: the scan's own red on the canvases, and new points in the confidence
    # colours (yellow to green, which no input point has).
    pixels = (image.imread(shot)[..., :3] * 255).astype(int)
    red = (pixels[..., 0] > 120) & (pixels[..., 1] < 40) & (pixels[..., 2] < 40)
    greenish = (pixels[..., 1] > 120) & (pixels[..., 1] > pixels[..., 0] + 30) & (pixels[..., 2] < 140)
    assert red.sum() > 20_000 and greenish.sum() > 500, (red.sum(), greenish.sum())


def test_view_command_writes_the_page(chromium, scan_with_holes, tmp_path):
    out = tmp_path / "out.ply"
    assert tvfill("fill", scan_with_holes, "-o", out, "--quiet").returncode == 0
    after, before = tmp_path / "after.html", tmp_path / "before.html"
    assert tvfill("view", scan_with_holes, out, "--html", after, "--no-open").returncode == 0
    found = tvfill("view", scan_with_holes, "--html", before, "--no-open")  # the holes, found
    assert found.returncode == 0, found.stderr
    for page, new_points in ((after, True), (before, False)):
        dom = open_page(chromium, page, tmp_path)
        assert len(re.findall(r'<tr data-hole="', dom)) == 3
        drawn = drawn_counts(dom)
        assert drawn["before"] > 300 and (drawn["after"] > drawn["before"]) == new_points
    mismatch = tvfill("view", out, scan_with_holes, "--html", tmp_path / "x.html", "--no-open")
    assert mismatch.returncode == 2 and "is_filled" in mismatch.stderr


def test_page_of_a_million_points_is_small_and_fast(chromium, tmp_path):
    rng = np.random.default_rng(8)
    grid = np.arange(1000.0)
    u, v = np.meshgrid(grid, grid)
    points = np.column_stack([u.ravel(), v.ravel(), 30 * np.sin(u.ravel() / 200)])
    for centre in rng.uniform(100, 900, (12, 2)):
        points = points[np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]) > rng.uniform(4, 12)]
    result = tv.fill_holes(points)
    page = tmp_path / "big.html"
    write_report(page, tv.filled_cloud(points, result))
    assert len(points) > 990_000 and page.stat().st_size < 15e6
    dom = open_page(chromium, page, tmp_path)
    ready = int(re.search(r'data-ready-ms="(\d+)"', dom).group(1))
    assert ready < 5000
    assert len(re.findall(r'<tr data-hole="', dom)) == len(result.holes) >= 12
    assert drawn_counts(dom)["overview"] > 100_000


def test_png_has_one_panel_per_hole(scan_with_holes, tmp_path):
    picture = tmp_path / "holes.png"
    result = tvfill("fill", scan_with_holes, "-o", tmp_path / "out.ply", "--png", picture, "--quiet")
    assert result.returncode == 0, result.stderr
    height, width = image.imread(picture).shape[:2]
    assert width == pytest.approx(3 * 3.4 * 110, abs=2) and height == pytest.approx((3.4 + 0.4) * 110, abs=2)


PROBE = """<script>
setTimeout(() => {
  const canvas = document.getElementById("after");
  const pixels = () => canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data.slice();
  const changed = (a, b) => a.reduce((count, value, i) => count + (value !== b[i]), 0);
  const start = pixels(), box = canvas.getBoundingClientRect();
  canvas.dispatchEvent(new MouseEvent("mousedown", {clientX: box.left + 100, clientY: box.top + 100}));
  window.dispatchEvent(new MouseEvent("mousemove", {clientX: box.left + 160, clientY: box.top + 130}));
  window.dispatchEvent(new MouseEvent("mouseup", {}));
  setTimeout(() => {
    const turned = pixels();
    document.body.dataset.turned = changed(start, turned);
    canvas.dispatchEvent(new WheelEvent("wheel", {deltaY: -300, cancelable: true}));
    setTimeout(() => {
      document.body.dataset.zoomed = changed(turned, pixels());
      document.querySelectorAll("#holes tbody tr")[2].click();
      document.body.dataset.title = document.getElementById("hole-title").textContent;
    }, 200);
  }, 200);
}, 200);
</script>"""


def test_views_turn_zoom_and_follow_the_table(chromium, scan_with_holes, tmp_path):
    """Mouse events on the page: a drag turns the view, the wheel zooms, a row shows its hole."""
    page = tmp_path / "report.html"
    result = tvfill("fill", scan_with_holes, "-o", tmp_path / "out.ply", "--html", page, "--quiet")
    assert result.returncode == 0, result.stderr
    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    common = [chromium, "--headless=new", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000"]
    dom = subprocess.run(
        [*common, *NO_NETWORK, f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", probe.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert int(re.search(r'data-turned="(\d+)"', dom).group(1)) > 1000
    assert int(re.search(r'data-zoomed="(\d+)"', dom).group(1)) > 1000
    assert re.search(r'data-title="hole 2\b', dom)
