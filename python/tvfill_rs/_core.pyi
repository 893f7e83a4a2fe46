"""Type stubs of the Rust extension module (see tvfill_rs for documented wrappers)."""

import numpy as np
from numpy.typing import NDArray

DEFAULT_SIGMA_PER_SPACING: float
VOTE_REACH: float

def knn(
    points: NDArray[np.float64], k: int, queries: NDArray[np.float64] | None = None, workers: int | None = None
) -> tuple[NDArray[np.int64], NDArray[np.float64]]: ...
def spacing(points: NDArray[np.float64], workers: int | None = None) -> float: ...
def eigh3(
    tensors: NDArray[np.float64], workers: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def spaced_subset(points: NDArray[np.float64], distance: float) -> NDArray[np.int64]: ...
def tensor_field(
    points: NDArray[np.float64],
    sigma: float | None = None,
    normals: NDArray[np.float64] | None = None,
    workers: int | None = None,
    stick_field: bool = False,
    first_pass_only: bool = False,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    float,
    float,
    float,
    float,
    NDArray[np.float64] | None,
]: ...
class Cloud:
    def __init__(self, points: NDArray[np.float64], workers: int | None = None) -> None: ...
    def sampling(self) -> tuple[float, float, float]: ...
    def knn(
        self, queries: NDArray[np.float64], k: int, workers: int | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]: ...
    def quadric_heights(
        self,
        strength: NDArray[np.float64],
        guesses: NDArray[np.float64],
        directions: NDArray[np.float64],
        scale: float,
        select: float | None = None,
        workers: int | None = None,
    ) -> NDArray[np.float64]: ...
    def vote_at(
        self, queries: NDArray[np.float64], tensors: NDArray[np.float64], sigma: float, workers: int | None = None
    ) -> NDArray[np.float64]: ...
    def boundary_criteria(
        self, k: int, workers: int | None = None
    ) -> tuple[
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
        float,
        float,
        float,
    ]: ...
    def stick_field_near(
        self, around: NDArray[np.int64], reach: float, sigma: float, workers: int | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
