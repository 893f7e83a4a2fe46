"""The rim's smooth sheet and the curtain check (docs/method.md §8), on analytic surfaces."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import tvfill_rs as tv
from tests.support import shapes
from tests.support.strategies import motion, offsets, seeds
from tvfill_rs import _core, sheet
from tvfill_rs._geometry import Frame
from tvfill_rs.errors import InvalidInputError
from tvfill_rs.sheet import RimSheet, curtain, sheet_fill

FLAT = Frame(np.zeros(3), np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0]))
RIM = 8.0  # the hole's radius, in spacings (d = 1)


def disc_outline(radius: float) -> np.ndarray:
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


def flat_fill(step: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    grid = shapes.jittered_grid(40, 40, step, np.random.default_rng(0), 0.0)
    points = np.column_stack([grid - grid.mean(axis=0), np.zeros(len(grid))])
    points = points[np.hypot(points[:, 0], points[:, 1]) < RIM]
    return points, np.tile([0.0, 0, 1], (len(points), 1))


def check(points, normals):
    outline = disc_outline(RIM)
    rim = np.column_stack([outline, np.zeros(len(outline))])
    return curtain(points, normals, outline, np.tile([0.0, 0, 1], (len(rim), 1)), FLAT, rim[:, 2], 1.0, 1.0)


def test_one_flat_sheet_is_no_curtain():
    assert check(*flat_fill()) is None


def test_fills_of_a_few_points_are_checked_too():
    points, normals = flat_fill()
    for count in (1, 2, 5, 9):
        assert check(points[:count], normals[:count]) is None
    normals[1] = [1.0, 0, 0]
    assert "folds" in (check(points[:2], normals[:2]) or "")


def test_a_doubled_sheet_is_too_dense():
    points, normals = flat_fill()
    reason = check(np.vstack([points, points + [0, 0, 0.5]]), np.vstack([normals, normals]))
    assert reason is not None and "needs about" in reason


def test_a_fold_is_a_curtain():
    points, normals = flat_fill()
    standing = np.abs(points[:, 0]) < 1.5  # a wall of new points turned 90° across the middle
    normals[standing] = [1.0, 0, 0]
    reason = check(points, normals)
    assert reason is not None and "folds" in reason


def test_points_beyond_the_rim_s_band_are_a_curtain():
    points, normals = flat_fill()
    assert check(points + [0, 0, 1.5], normals) is None  # within 2 d of the rim's heights
    points[0, 2] = 3.0
    reason = check(points, normals)
    assert reason is not None and "beyond the rim's band" in reason


def sphere_band(radius: float, hole: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Points 1 d apart on a sphere's cap between `hole` and `hole + 4` d from its pole (the
    band a sheet is fitted to), with their outward normals."""
    rng = np.random.default_rng(seed)
    count = int(4 * np.pi * radius**2 * 1.2)
    points = rng.normal(size=(count, 3))
    points *= radius / np.linalg.norm(points, axis=1, keepdims=True)
    arc = radius * np.arccos(np.clip(points[:, 2] / radius, -1, 1))
    band = points[(arc >= hole) & (arc <= hole + 4)]
    return band, band / radius


@settings(max_examples=10, deadline=None)
@given(seed=seeds, radius=st.floats(20, 60), hole=st.floats(6, 14))
def test_the_sheet_of_a_sphere_s_rim_stays_on_the_sphere(seed, radius, hole):
    """A cap of up to 14 d cut from a sphere of radius 20-60 d: the sheet fitted to the band
    around the rim is the sphere (its algebraic sphere fit is exact on one)."""
    band, normals = sphere_band(radius, hole, seed)
    frame = Frame(np.array([0.0, 0, radius]), FLAT.normal, FLAT.u, FLAT.v)
    sheet = RimSheet.fit(frame, band, normals, 1.0)
    assert isinstance(sheet, RimSheet)
    rim_radius = radius * np.sin(hole / radius)
    points, new_normals = sheet_fill(sheet, disc_outline(rim_radius), [], band, 1.0, 0.0)
    assert len(points) > 0.7 * np.pi * rim_radius**2
    assert np.abs(np.linalg.norm(points, axis=1) - radius).max() <= 1e-3
    assert shapes.angle_deg(new_normals, points / radius).max() <= 0.1
    assert sheet.disagreement <= 1e-3


def test_a_steep_rim_has_no_sheet():
    """A rim on a silhouette (the surface around it seen edge-on from the hole's plane)."""
    band, normals = sphere_band(20.0, 8.0, 0)
    side = Frame(np.array([20.0, 0, 0]), FLAT.u, FLAT.v, FLAT.normal)
    reason = RimSheet.fit(side, band, normals, 1.0)
    assert isinstance(reason, str) and "turns more than" in reason


def test_noise_does_not_reach_the_sheet():
    """Depth noise of 0.3 d rms around the rim (peaks of 1 d): the sheet over a flat 8 d hole
    stays within 0.5 d of the plane."""
    rng = np.random.default_rng(1)
    plane, _ = shapes.plane(40.0, 1.0, rng)
    radial = np.hypot(plane[:, 0], plane[:, 1])
    band = plane[(radial >= RIM) & (radial <= RIM + 4)]
    band[:, 2] += rng.normal(0, 0.3, len(band))
    sheet = RimSheet.fit(FLAT, band, np.tile([0.0, 0, 1], (len(band), 1)), tv.spacing(plane))
    assert isinstance(sheet, RimSheet)
    points, _ = sheet_fill(sheet, disc_outline(RIM), [], band, 1.0, 0.0)
    assert np.abs(band[:, 2]).max() >= 0.8 and np.abs(points[:, 2]).max() <= 0.5


@given(seed=seeds, n=st.integers(1, 200))
def test_the_splines_dense_solve_matches_lapack_and_refuses_bad_systems(seed, n):
    """`_core.solve_dense` (the sheet's and the implicit's solver, the same bits on any number
    of threads) solves well-conditioned systems as LAPACK does, to 1e-10 of the solution."""
    rng = np.random.default_rng(seed)
    matrix = rng.normal(size=(n, n)) + n * np.eye(n)  # diagonally dominant: condition about 3
    rhs = rng.normal(size=n)
    solution = _core.solve_dense(matrix, rhs)
    np.testing.assert_allclose(solution, np.linalg.solve(matrix, rhs), atol=1e-10 * np.abs(solution).max())
    for bad_matrix, bad_rhs in (
        (np.zeros((n, n)), rhs),
        (matrix[:, :-1].copy(), rhs),
        (matrix, rhs * np.nan),
    ):
        try:
            _core.solve_dense(np.ascontiguousarray(bad_matrix), bad_rhs)
        except InvalidInputError:
            continue
        raise AssertionError("a singular, misshapen or non-finite system was solved")


def moved_frame(rotation: np.ndarray, translation: np.ndarray) -> Frame:
    return Frame(translation, FLAT.normal @ rotation.T, FLAT.u @ rotation.T, FLAT.v @ rotation.T)


@settings(max_examples=30, deadline=None)
@given(seed=seeds, offset=offsets, gap=st.floats(2.2, 6.0), noise=st.floats(0.0, 0.3))
def test_two_layers_facing_the_same_way_are_layered(seed, offset, gap, noise):
    """A fill of two sheets, one `gap` spacings over the other over half the hole and both
    facing along its normal, is two layers; either sheet alone (noise up to 0.3 d) is one,
    moved and rotated with the hole's frame."""
    rotation, translation = motion(seed, offset)
    rng = np.random.default_rng(seed)
    points, normals = flat_fill()
    points = points + rng.normal(0.0, noise, points.shape) * [0, 0, 1]
    upper = points[points[:, 0] > 0] + [0.0, 0.0, gap]
    frame = moved_frame(rotation, translation)
    both = np.vstack([points, upper]) @ rotation.T + translation
    facing = np.vstack([normals, normals[: len(upper)]]) @ rotation.T
    # A step of 2.5 d: each point has its sheet's neighbours within half a step.
    assert sheet.layered(both, facing, frame, 2.5, 1.0) is not None
    alone = points @ rotation.T + translation
    assert sheet.layered(alone, normals @ rotation.T, frame, 2.5, 1.0) is None


def test_walls_and_steep_faces_are_one_layer():
    """Points one over another on a wall (normals across the hole's plane) or on a face 55°
    steep (heights up to 1.8 d apart within half a step of 2.5 d) are no layers."""
    points, _ = flat_fill()
    wall = np.column_stack([points[:, 0], np.zeros(len(points)), points[:, 1]])
    assert sheet.layered(wall, np.tile([0.0, 1, 0], (len(wall), 1)), FLAT, 2.5, 1.0) is None
    slope = np.tan(np.radians(55.0))
    steep = np.column_stack([points[:, :2], slope * points[:, 0]])
    normal = np.array([-slope, 0.0, 1.0]) / np.hypot(slope, 1.0)
    assert sheet.layered(steep, np.tile(normal, (len(steep), 1)), FLAT, 2.5, 1.0) is None
    # Facing the hole's normal, the wall's points are two layers and more.
    assert sheet.layered(wall, np.tile([0.0, 0, 1], (len(wall), 1)), FLAT, 2.5, 1.0) is not None
