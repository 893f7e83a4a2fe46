"""Moving a guessed point onto the surface along its search direction: a weighted quadric fit to
the known points near it (default), or the peak of normalised surface saliency of dense votes
(the paper's plane-guided search, Eq. 13); and the normal and confidence of a new point.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from ._geometry import signed_like
from .voting import eigh3

Array = NDArray[np.float64]

#: Imaginary points along the search direction (the paper's Eq. 13): offsets -3d .. 3d.
SEARCH_OFFSETS = np.arange(-3, 4, dtype=np.float64)


#: The quadric's curvature terms must explain this much more than a plane (the F statistic of
#: the three extra terms, on the effective number of weighted neighbours; about its 10 % critical
#: value). Measured, with the effective count: 2 keeps Fandisk's hole V at 1.09 d (vertex cloud)
#: and 0.10 d (20k), 4 and 10 give 1.23 and 2.19 d on the vertex cloud; a noisy straight edge
#: through an 8 d hole, 0.04 d off the line at 2, 0.03 d at 4 and more.
QUADRIC_F = 2.0


def saliency_peak(
    guess: Array,
    search: Array,
    voters: _core.Cloud,
    normals: Array,
    strength: Array,
    sigma: float,
    d: float,
    workers: int | None,
) -> Array:
    """Each guess moved along its search direction to the peak of normalised surface saliency
    (the paper's Eqs. 13–14, docs/method.md §8): dense votes at seven imaginary points d
    apart and the parabola through the best three, then the same 4x finer around that peak."""
    tokens = _stick_tokens(normals, strength)
    peak = np.zeros(len(guess))
    for spacing in (d, d / 4):
        # Seven imaginary points (Eq. 13) around the current estimate, then again 4x finer.
        offsets = SEARCH_OFFSETS * spacing
        centre = guess + peak[:, None] * search
        probes = (centre[:, None, :] + offsets[None, :, None] * search[:, None, :]).reshape(-1, 3)
        saliency = _normalised_saliency(
            voters.vote_at(probes, tokens, float(sigma), _validate.workers(workers)), workers
        )
        saliency = saliency.reshape(len(guess), len(offsets))
        peak = peak + _parabola_peak(saliency, spacing)
    return guess + peak[:, None] * search


def quadric_height(
    guess: Array,
    search: Array,
    voters: _core.Cloud,
    strength: Array,
    d: float,
    select: bool = False,
    workers: int | None = None,
) -> Array:
    """Each guess moved along its search direction onto the quadric height field fitted, by
    weighted least squares, to its 64 nearest known points (weights: Gaussian of scale 3 d
    times the points' stick strength), in Rust (``tvfill_core::surface``). Falls back to a
    plane where the quadric is ill posed. Measured on a hole of radius 19 d in a cylinder of
    radius 15 d: 32 points at scale 2 d gave a max error of 0.60 d, 64 at 3 d 0.10 d.

    With `select`, the plane is kept wherever the quadric's three curvature terms do not
    explain significantly more (F > QUADRIC_F): fitted at a rim under noise, a quadric bends
    across the hole that the plane does not (see `_refine_curve`)."""
    if len(guess) == 0:
        return guess
    heights = voters.quadric_heights(
        np.ascontiguousarray(strength, dtype=np.float64),
        np.ascontiguousarray(guess),
        np.ascontiguousarray(search),
        float(d),
        QUADRIC_F if select else None,
        _validate.workers(workers),
    )
    return guess + heights[:, None] * search


def voted_normals(
    points: Array,
    search: Array,
    voters: _core.Cloud,
    normals: Array,
    strength: Array,
    sigma: float,
    workers: int | None,
) -> tuple[Array, Array]:
    """Normals (e1 of the dense vote, signed like `search`) and confidence ((λ1 − λ2)/λ1)."""
    tokens = _stick_tokens(normals, strength)
    votes = voters.vote_at(np.ascontiguousarray(points), tokens, float(sigma), _validate.workers(workers))
    values, vectors = eigh3(votes, workers=workers)
    return signed_like(vectors[:, :, 0], search), surface_share(values)


def _normalised_saliency(tensors: Array, workers: int | None) -> Array:
    """``(λ1 − λ2)/λ1`` of every tensor (0 where there is no vote).

    Not the paper's ``λ1 − λ2``: the raw saliency also grows with the vote strength, which is
    larger nearer the voters, so on curved surfaces its peak is pulled towards the rim's side.
    Measured at the centre of a hole of radius 5 d in a sphere of radius 20 d (exact normals):
    raw peak 0.27 d inside the sphere, normalised 0.03 d.
    """
    return surface_share(eigh3(tensors, workers=workers)[0])


def _parabola_peak(saliency: Array, spacing: float) -> Array:
    """Offset of the peak of each row of samples (spacing apart, centred on 0): the parabola
    through the best sample and its two neighbours (closer to the peak than the paper's
    7-point fit, docs/method.md §8)."""
    count = saliency.shape[1]
    best = np.clip(np.argmax(saliency, axis=1), 1, count - 2)
    rows = np.arange(len(saliency))
    left, mid, right = saliency[rows, best - 1], saliency[rows, best], saliency[rows, best + 1]
    curvature = left - 2 * mid + right
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(curvature < 0, 0.5 * (left - right) / curvature, 0.0)
    return (best - count // 2 + np.clip(shift, -1, 1)) * spacing


def surface_share(eigenvalues: Array) -> Array:
    """``(λ1 − λ2)/λ1`` of each row of descending eigenvalues (0 where there is no vote): how
    surely a point lies on a smooth surface (the stick strength of docs/method.md §2)."""
    values = np.maximum(eigenvalues, 0.0)
    return (values[:, 0] - values[:, 1]) / np.where(values[:, 0] > 0, values[:, 0], 1.0)


def _stick_tokens(normals: Array, strength: Array) -> Array:
    """(n, 3, 3) stick tokens ``s n nᵀ``."""
    return normals[:, :, None] * normals[:, None, :] * strength[:, None, None]
