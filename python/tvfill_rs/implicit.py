"""The surface a hole's whole rim predicts, as an implicit function (docs/method.md §8).

A front that moves each new point onto a quadric fitted to the points nearest it extrapolates
each fit from one side of the hole: across a hole of 8-25 d on an organic surface it drifts
off and fronts from opposite sides meet at different heights. `RimImplicit` is solved for the
whole hole at once: the rim's algebraic sphere plus the smoothest correction (a cubic
polyharmonic spline, Carr et al. 2001) that makes it zero on the points around the rim and
±`OFFSET` spacings along their normals. A front grown on its zero set continues the rim's
curvature to the hole's middle and need not be a height field over the hole's plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._geometry import algebraic_sphere, spaced_subset, tangent_axes
from .cloud import knn
from .errors import InvalidInputError

Array = NDArray[np.float64]

#: The rim's points are taken this many spacings apart.
CENTRE_SPACING = 1.5

#: Off-surface constraints lie this many spacings along the normals, either side (on the
#: organic holes of the real-scans benchmark, 0.5 d kept the fill nearer the surface than 1-4 d).
OFFSET = 0.5

#: A point whose normal turns more than this from the hole's (degrees) may be oriented either
#: way (the normals are signed like the hole's): it constrains the surface, not its sides.
STEEP_ANGLE = 70.0

#: Each centre is moved onto the quadric of this many points nearest it (about 3 d round it).
LOCAL_POINTS = 32

#: Newton steps onto the zero set from a guess one spacing off the front.
NEWTON_STEPS = 4

#: Fewer points than this around the rim: no implicit.
MIN_CENTRES = 20

#: The kernel's diagonal is raised by this (in the fit's unit coordinates): a smoothing spline,
#: which follows the rim's shape rather than its noise (the flat floor of a scan with 0.3 d
#: noise, a shadow 10 d deep: at 1e-6 the fill bulged 1.1 d off it, at 1e-2 0.22 d; on the
#: organic holes of the real-scans benchmark the median max error moved by under 0.1 d).
SMOOTHING = 1e-2


@dataclass(frozen=True)
class RimImplicit:
    """The cubic spline f(x) = Σ w_i |x - c_i|³ + a · (1, x) + b |x|² (`tvfill_core::spline`) in
    coordinates about `origin` scaled by `scale`: zero on the rim's surface, positive on the
    side its normals point to."""

    origin: Array
    scale: float
    spline: _core.CubicSpline

    @staticmethod
    def fit(
        points: Array, normals: Array, pool: Array, axis: Array, d: float, workers: int | None = None
    ) -> RimImplicit | None:
        """The implicit through `points` around a rim (`normals` signed like the hole's normal
        `axis`; `pool`: the surface's points round them, `points` among them), or None where
        there are too few or they tell no surface."""
        keep = spaced_subset(points, CENTRE_SPACING * d)
        if len(keep) < MIN_CENTRES or len(pool) < LOCAL_POINTS:
            return None
        on, out = _on_local_quadrics(points[keep], normals[keep], pool, d)
        sided = np.abs(out @ axis) >= np.cos(np.radians(STEEP_ANGLE))
        offset = OFFSET * d
        centres = np.vstack([on, on[sided] + offset * out[sided], on[sided] - offset * out[sided]])
        count = int(np.count_nonzero(sided))
        values = np.concatenate([np.zeros(len(on)), np.full(count, offset), np.full(count, -offset)])
        origin = on.mean(axis=0)
        scale = float(np.linalg.norm(on - origin, axis=1).max())
        # Over the algebraic sphere of the rim (exact on spheres and planes, about the distance
        # to the surface near it), the spline is the smoothest correction: alone, the spline
        # flattens a sphere's cap (a hole of 20 d in a sphere of 60 d: 0.3 d off).
        sphere = algebraic_sphere((on - origin) / scale, out)
        try:
            spline = _core.CubicSpline(
                np.ascontiguousarray((centres - origin) / scale),
                values / scale,
                SMOOTHING,
                [float(u) for u in sphere],
                workers,
            )
        except InvalidInputError:  # every centre in one plane (none off the surface): no surface told
            return None
        return RimImplicit(origin, scale, spline)

    def project(self, points: Array, workers: int | None = None) -> Array:
        """`points` moved onto the zero set along the gradient (Newton steps)."""
        if len(points) == 0:
            return points
        local = np.ascontiguousarray((points - self.origin) / self.scale)
        return self.origin + self.scale * self.spline.project(local, NEWTON_STEPS, workers)


def _on_local_quadrics(points: Array, normals: Array, pool: Array, d: float) -> tuple[Array, Array]:
    """Each of `points` moved onto the quadric height field fitted by least squares to its
    LOCAL_POINTS nearest `pool` points over the plane of its normal, and that quadric's normal
    there (signed like `normals`). Scanner noise averages out, and on a curved surface neither
    moves off it where the points lie on one side (at a rim, the plane of a half-disc of
    neighbours tilts: 17° at a band's edge on a sphere, and the fill went 0.2 d off)."""
    neighbours = knn(pool, LOCAL_POINTS, points)[0]
    offsets = (pool[neighbours] - points[:, None, :]) / d
    a, b = tangent_axes(normals, offsets[:, -1])  # along the farthest: the frame turns with the cloud
    x, y = np.einsum("nkc,nc->nk", offsets, a), np.einsum("nkc,nc->nk", offsets, b)
    h = np.einsum("nkc,nc->nk", offsets, normals)
    design = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=2)
    ridge = 1e-9 * np.eye(6)  # a posed system where the neighbours lie on a line
    gram = np.einsum("nki,nkj->nij", design, design) + ridge
    c = np.linalg.solve(gram, np.einsum("nki,nk->ni", design, h)[..., None])[..., 0]
    moved = points + (c[:, 0] * d)[:, None] * normals
    turned = normals - c[:, 1:2] * a - c[:, 2:3] * b
    return moved, turned / np.linalg.norm(turned, axis=1, keepdims=True)
