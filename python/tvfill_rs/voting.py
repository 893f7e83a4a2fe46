"""Tensor voting: the field of a cloud (sparse votes) and votes at chosen locations (dense votes).

The votes are the closed-form stick, plate and ball votes of docs/method.md §2 with decay
``exp(-l²/σ²)``, reaching ``VOTE_REACH · σ`` (2.5σ). See ``rust/tvfill-core/src/vote.rs`` for the formulas.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core, _validate
from .cloud import Cloud

#: Default scale: ``sigma = DEFAULT_SIGMA_PER_SPACING * spacing`` (chosen by measurement, see README).
DEFAULT_SIGMA_PER_SPACING: float = _core.DEFAULT_SIGMA_PER_SPACING
#: Votes reach ``VOTE_REACH * sigma`` (2.5; the paper's 3 costs 44 % more votes for 0.2 % of
#: the weight: see ``REACH`` in ``rust/tvfill-core/src/vote.rs``).
VOTE_REACH: float = _core.VOTE_REACH


@dataclass(frozen=True, eq=False)
class TensorField:
    """The voted tensor of every point, held as its decomposition.

    ``eigenvalues[i]`` are descending (``λ1 ≥ λ2 ≥ λ3``) and column ``c`` of
    ``eigenvectors[i]`` belongs to ``eigenvalues[i, c]``; :attr:`tensors` rebuilds the tensors
    from them. Lengths (``sigma``, ``spacing``) are in model units.
    """

    eigenvalues: NDArray[np.float64]  #: (n, 3) descending
    eigenvectors: NDArray[np.float64]  #: (n, 3, 3), columns are eigenvectors
    sigma: float  #: the voting scale used
    spacing: float  #: the cloud's spacing d (mean nearest-neighbour distance)
    #: the surface area per point (from the median distance to the 8th nearest neighbour; on an
    #: even sampling about 0.8 of the true one, on a random one 0.96): d² against it tells them apart
    area_per_point: float
    #: the share of the points with a duplicate (a neighbour nearer than 5 % of the typical
    #: distance to the 8th neighbour; from 1024 points spread over the cloud)
    duplicate_share: float
    #: (n, 3, 3) when asked for (``vote(..., stick_field=True)``) of unoriented points: the votes
    #: each point receives when every point votes as a unit stick along its first-pass normal.
    #: Its ``λ2/λ1`` is ≈ 0 on faces and ``tan²(φ/2)`` on an edge of angle φ (no plate parts,
    #: unlike ``tensors``); :func:`detect_features` reads it. None otherwise.
    stick_field: NDArray[np.float64] | None = None
    #: True where every token was a unit stick (normals given): the field is its own stick field.
    is_stick_field: bool = False

    def __len__(self) -> int:
        return len(self.eigenvalues)

    @property
    def tensors(self) -> NDArray[np.float64]:
        """(n, 3, 3) the voted tensors, rebuilt from their decomposition (``V diag(λ) Vᵀ``: the
        votes to rounding, about 1e-15 of the largest). The field keeps the decomposition alone,
        72 bytes a point fewer."""
        vectors = self.eigenvectors
        product = (vectors * self.eigenvalues[:, None, :]) @ np.swapaxes(vectors, 1, 2)
        return np.asarray(0.5 * (product + np.swapaxes(product, 1, 2)))  # symmetric to the last bit

    @property
    def normals(self) -> NDArray[np.float64]:
        """(n, 3) unit surface normals ``e1`` (unoriented: the sign carries no meaning)."""
        return self.eigenvectors[:, :, 0]

    @property
    def tangents(self) -> NDArray[np.float64]:
        """(n, 3) unit curve tangents ``e3`` (meaningful where the curve saliency is high)."""
        return self.eigenvectors[:, :, 2]

    def _clipped(self) -> NDArray[np.float64]:
        # Votes are positive semi-definite; rounding can leave eigenvalues like -1e-17.
        return np.maximum(self.eigenvalues, 0.0)

    @property
    def surface_saliency(self) -> NDArray[np.float64]:
        """(n,) ``λ1 − λ2``: how much the point looks like part of a surface."""
        lam = self._clipped()
        return lam[:, 0] - lam[:, 1]

    @property
    def curve_saliency(self) -> NDArray[np.float64]:
        """(n,) ``λ2 − λ3``: how much the point looks like part of a curve (a sharp edge)."""
        lam = self._clipped()
        return lam[:, 1] - lam[:, 2]

    @property
    def junction_saliency(self) -> NDArray[np.float64]:
        """(n,) ``λ3``: how much the point looks like a junction (a corner) or noise."""
        return self._clipped()[:, 2]


def vote(
    points: Any,
    *,
    sigma: float | None = None,
    normals: Any = None,
    workers: int | None = None,
    stick_field: bool = False,
    first_pass_only: bool = False,
) -> TensorField:
    """The tensor field of a point cloud by sparse tensor voting.

    Parameters
    ----------
    points : (n, 3) array-like of float, model units, ``n >= 2``, or a :class:`Cloud`
    sigma : float, optional
        Voting scale in model units; votes decay as ``exp(-l²/σ²)`` and reach ``2.5σ``.
        Default: ``DEFAULT_SIGMA_PER_SPACING`` times the spacing.
    normals : (n, 3) array-like of float, optional
        Known normals (any length, any sign). Without them every point starts as a ball
        token and a second pass refines the stick and plate parts; with them every point
        votes once as a unit stick.
    workers : int, optional
        Threads to use (default: one per core). The result does not depend on it.
    stick_field : bool
        Also compute :attr:`TensorField.stick_field` (in the same pass as the refined votes:
        about 10 % more time, 72 more bytes per point).
    first_pass_only : bool
        Unoriented points only: return the first (ball) pass's field, and with `stick_field`
        cast just the unit sticks in the second pass. What hole and feature detection need
        (they read the stick field alone), in about 70 % of the time (1M points, two cores:
        1.8-2.2 s against 2.8-3.3 s; the same stick field to the last bit). Not for filling, whose normals
        and surface strengths come from the refined field.
    """
    cloud = Cloud.of(points, min_count=2, workers=workers)
    given = None if normals is None else _validate.normals(normals, len(cloud))
    chosen = None if sigma is None else _validate.positive(sigma, "sigma")
    threads = _validate.workers(workers)
    voted = cloud.index.tensor_field(chosen, given, threads, bool(stick_field), bool(first_pass_only))
    return TensorField(
        voted.eigenvalues,
        voted.eigenvectors,
        voted.sigma,
        cloud.spacing(threads),
        cloud.area_per_point,
        cloud.duplicate_share,
        voted.stick_field,
        is_stick_field=given is not None,  # the tokens were unit sticks
    )


def unit_sticks_near(
    cloud: Cloud, around: Any, reach: float, sigma: float, workers: int | None = None
) -> TensorField:
    """The field of unit sticks along the first-pass normals (``vote(points, stick_field=True,
    first_pass_only=True).stick_field``) of the cloud `searched` holds, voted only near the
    points within `reach` of one of the points `around` (indices): there the decomposition of
    the same tensors to the last bit, zero elsewhere; a field that is its own stick field (as
    `vote` with normals gives one). For hole detection, which reads the features only beside
    candidate rims."""
    indices = np.ascontiguousarray(around, dtype=np.int64)
    threads = _validate.workers(workers)
    values, vectors = cloud.index.stick_field_near(indices, float(reach), float(sigma), threads)
    return TensorField(
        values,
        vectors,
        sigma,
        cloud.spacing(threads),
        cloud.area_per_point,
        cloud.duplicate_share,
        is_stick_field=True,
    )


def vote_at(
    queries: Any, points: Any, tensors: Any, *, sigma: float, workers: int | None = None
) -> NDArray[np.float64]:
    """Dense votes: the tensor that `points` with token `tensors` cast at each query location.

    Queries receive votes but cast none (receiver-only locations); a voter exactly
    at a query casts nothing there.

    Parameters
    ----------
    queries : (m, 3) array-like, receiver locations
    points : (n, 3) array-like, voter locations
    tensors : (n, 3, 3) array-like, the voters' tokens (symmetric positive semi-definite;
        e.g. ``field.tensors``, or ``n nᵀ`` for unit sticks)
    sigma : float, voting scale in model units

    Returns
    -------
    (m, 3, 3) float64 accumulated tensors.
    """
    voters = Cloud.of(points, workers=workers)
    tokens = _validate.tensors(tensors, count=len(voters))
    receivers = _validate.points(queries, "queries", min_count=0)
    threads = _validate.workers(workers)
    return voters.index.vote_at(receivers, tokens, _validate.positive(sigma, "sigma"), threads)


def eigh3(tensors: Any, *, workers: int | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eigen-decomposition of symmetric 3x3 matrices (cyclic Jacobi, full double precision).

    Parameters
    ----------
    tensors : (n, 3, 3) array-like of float
        Symmetric matrices; only the upper triangle of each is read.

    Returns
    -------
    eigenvalues : (n, 3) float64, in descending order
    eigenvectors : (n, 3, 3) float64
        Column ``i`` of ``eigenvectors[j]`` is the unit eigenvector of ``eigenvalues[j, i]``
        (numpy's convention with the order reversed). Each vector's largest-magnitude
        component is positive, so the result is deterministic.
    """
    return _core.eigh3(_validate.tensors(tensors), _validate.workers(workers))
