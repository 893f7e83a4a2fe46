"""Hypothesis strategies and placements shared by the property tests."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from numpy.typing import NDArray

from . import shapes

#: Seeds of numpy generators (a test may also use `seed + 1`).
seeds = st.integers(0, 2**32 - 2)
#: Translations of up to a million units in each coordinate: georeferenced coordinates.
offsets = st.floats(-1e6, 1e6)


def motion(seed: int, offset: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A random rotation and a translation of up to `offset` in each coordinate."""
    rng = np.random.default_rng(seed)
    return shapes.random_rotation(rng), rng.uniform(-1, 1, 3) * offset
