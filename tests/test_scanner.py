"""The range-scanner model the real-scan tests and benchmarks rely on, checked against the
analytic surfaces it casts at."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.support import scanner
from tests.support.strategies import seeds

SPHERE = scanner.Sphere(np.array([0.0, 0.0, 0.0]), 20.0)
FLOOR = scanner.Plane(np.array([0.0, 0.0, -20.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), (60.0, 60.0))
EYE, TARGET = np.array([0.0, -120.0, 60.0]), np.array([0.0, 0.0, -5.0])


def view_angles(scan: scanner.Scan, eye: np.ndarray) -> np.ndarray:
    rays = scan.points - eye
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.abs(np.einsum("ij,ij->i", rays, scan.normals))))


def test_hits_lie_on_the_surface_with_its_normals():
    scan = scanner.range_scan(SPHERE, EYE, TARGET, 1.0, size=(60, 60))
    assert len(scan.points) > 1000
    radial = np.linalg.norm(scan.points, axis=1)
    assert np.abs(radial - 20).max() <= 1e-9
    np.testing.assert_allclose(scan.normals, scan.points / radial[:, None], atol=1e-9)


def test_rows_are_row_ratio_columns_apart_and_steep_hits_are_dropped():
    wall = scanner.Plane(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), (30.0, 30.0))
    scan = scanner.range_scan(wall, [0.0, -200.0, 0.0], [0.0, 0.0, 0.0], 1.0, size=(40, 40), row_ratio=3.0)
    # Rows of equal angle bend away from the centre column on a flat wall; measure along it.
    xs = np.unique(np.round(scan.points[:, 0], 6))
    zs = np.sort(scan.points[np.abs(scan.points[:, 0]) < 0.5, 2])
    assert np.median(np.diff(xs)) == pytest.approx(1.0, rel=0.01)
    assert np.median(np.diff(zs)) == pytest.approx(3.0, rel=0.01)
    scan = scanner.range_scan(SPHERE, EYE, TARGET, 0.5, size=(60, 60), grazing=60.0)
    angles = view_angles(scan, EYE)
    assert angles.max() <= 60.0 + 1e-6 and angles.max() >= 55.0  # the limb is cut off at 60°


@settings(max_examples=10, deadline=None)
@given(seed=seeds, noise=st.floats(0.05, 0.3))
def test_depth_noise_moves_points_along_their_rays_by_the_rms_asked(seed, noise):
    rng = np.random.default_rng(seed)
    wall = scanner.Plane(np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), (20.0, 20.0))
    eye = np.array([0.0, -100.0, 0.0])
    clean = scanner.range_scan(wall, eye, [0.0, 0, 0], 0.5, size=(30, 30))
    noisy = scanner.range_scan(wall, eye, [0.0, 0, 0], 0.5, size=(30, 30), noise=noise, rng=rng)
    assert len(clean.points) == len(noisy.points)
    moved = noisy.points - clean.points
    along = np.einsum(
        "ij,ij->i", moved, (clean.points - eye) / np.linalg.norm(clean.points - eye, axis=1)[:, None]
    )
    assert np.allclose(np.linalg.norm(moved, axis=1), np.abs(along), atol=1e-9)  # along the ray only
    assert np.sqrt(np.mean(along**2)) == pytest.approx(noise, rel=0.1)


def test_first_hits_only_the_sphere_shadows_the_floor():
    scan = scanner.range_scan(scanner.Union((SPHERE, FLOOR)), EYE, TARGET, 1.0, size=(110, 110))
    on_floor = np.abs(scan.points[:, 2] + 20) <= 1e-9
    on_sphere = np.abs(np.linalg.norm(scan.points, axis=1) - 20) <= 1e-9
    assert on_floor.sum() > 1000 and on_sphere.sum() > 1000 and np.all(on_floor | on_sphere)
    # No floor point seen through the sphere: the segment to the eye misses the ball.
    floor = scan.points[on_floor]
    rays = (EYE - floor) / np.linalg.norm(EYE - floor, axis=1, keepdims=True)
    closest = np.clip(np.einsum("ij,ij->i", -floor, rays), 0, None)
    assert np.linalg.norm(floor + closest[:, None] * rays, axis=1).min() >= 20 - 1e-9


def test_box_and_cylinder_hits_lie_on_their_faces():
    box = scanner.Box(np.array([-10.0, -5, -8]), np.array([10.0, 5, 8]))
    scan = scanner.range_scan(box, [40.0, -50.0, 30.0], [0.0, 0, 0], 0.5, size=(50, 50))
    p = scan.points
    face = np.min(np.abs(np.concatenate([p - box.low, p - box.high], axis=1)), axis=1)
    assert len(p) > 1000 and face.max() <= 1e-9 and np.all((p >= box.low - 1e-9) & (p <= box.high + 1e-9))
    seen = np.unique(np.argmax(np.abs(scan.normals), axis=1))
    assert len(seen) == 3  # three faces face the eye
    cylinder = scanner.Cylinder(np.array([0.0, 0, 0]), 10.0, 30.0)
    scan = scanner.range_scan(cylinder, [0.0, -60.0, 40.0], [0.0, 0, 0], 0.5, size=(50, 50))
    side = np.abs(scan.normals[:, 2]) < 0.5
    assert side.sum() > 500 and (~side).sum() > 500  # the side and the top cap
    assert np.abs(np.hypot(*scan.points[side, :2].T) - 10).max() <= 1e-9
    assert np.abs(scan.points[~side, 2] - 15).max() <= 1e-9


def test_merged_views_are_misregistered_by_at_most_the_budget():
    views = [(EYE, TARGET), (np.array([100.0, 60.0, 60.0]), TARGET)]
    exact = scanner.merged_scan(SPHERE, views, 1.0, size=(60, 60))
    moved = scanner.merged_scan(SPHERE, views, 1.0, size=(60, 60), misregistration=0.2)
    assert set(np.unique(exact.view)) == {0, 1}
    first = exact.view == 0
    np.testing.assert_array_equal(exact.points[first], moved.points[first])
    shift = np.linalg.norm(exact.points[~first] - moved.points[~first], axis=1)
    assert 0.05 <= shift.max() <= 0.2 + 1e-9


def test_a_mesh_scans_as_its_analytic_shape():
    pytest.importorskip("open3d")
    low, high = np.array([-10.0, -5, -8]), np.array([10.0, 5, 8])
    corners = np.array(
        [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, e in quads for t in ((a, b, c), (a, c, e))])
    # Georeferenced: the mesh's float32 ray caster must not cost the hits their float64 precision.
    offset = np.array([500000.0, 4000000.0, 100.0])
    eye = np.array([40.0, -50.0, 30.0])
    mesh = scanner.range_scan(scanner.Mesh(corners + offset, faces), eye + offset, offset, 0.5, size=(50, 50))
    exact = scanner.range_scan(scanner.Box(low, high), eye, np.zeros(3), 0.5, size=(50, 50))
    assert len(mesh.points) == pytest.approx(len(exact.points), rel=0.01)
    p = mesh.points - offset
    face = np.min(np.abs(np.concatenate([p - low, p - high], axis=1)), axis=1)
    assert face.max() <= 1e-6
