"""Type stubs of the Rust extension module (see tvfill_rs for the documented wrappers)."""

import numpy as np
from numpy.typing import NDArray

DEFAULT_SIGMA_PER_SPACING: float
VOTE_REACH: float

class TvfillError(ValueError): ...
class InvalidInputError(TvfillError): ...
class InvalidParameterError(TvfillError): ...
class FileFormatError(TvfillError): ...

def eigh3(
    tensors: NDArray[np.float64], workers: int | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
def spaced_subset(points: NDArray[np.float64], distance: float) -> NDArray[np.int64]: ...
def coordinate_hashes(points: NDArray[np.float64]) -> NDArray[np.uint64]: ...
def sampling_of_neighbours(rows: NDArray[np.float64]) -> tuple[float, float, float, float, float]: ...
def spacing_sum(distances: NDArray[np.float64], area_per_point: float) -> tuple[int, int]: ...
def spacing_from_sum(high: int, low: int, count: int, area_per_point: float) -> float: ...

SAMPLE_POINTS: int
SAMPLE_NEIGHBOURS: int

class VotedField:
    eigenvalues: NDArray[np.float64]
    eigenvectors: NDArray[np.float64]
    stick_field: NDArray[np.float64] | None
    sigma: float

class Criteria:
    angle: NDArray[np.float64]
    half_disc: NDArray[np.float64]
    shape: NDArray[np.float64]
    mean_radius: NDArray[np.float64]
    gap_direction: NDArray[np.float64]
    normal: NDArray[np.float64]
    gap_neighbours: NDArray[np.int64]
    height: NDArray[np.float64]
    roughness: NDArray[np.float64]

class Sampling:
    area_per_point: float
    duplicate_share: float
    spacing_estimate: float
    nearest_variation: float

def solve_dense(
    matrix: NDArray[np.float64], rhs: NDArray[np.float64], workers: int | None = None
) -> NDArray[np.float64]: ...

class CubicSpline:
    def __init__(
        self,
        centres: NDArray[np.float64],
        values: NDArray[np.float64],
        regularisation: float,
        base: list[float],
        workers: int | None = None,
    ) -> None: ...
    def project(
        self, points: NDArray[np.float64], iterations: int, workers: int | None = None
    ) -> NDArray[np.float64]: ...

class Cloud:
    def __init__(self, points: NDArray[np.float64], workers: int | None = None) -> None: ...
    @staticmethod
    def with_statistics(
        points: NDArray[np.float64],
        statistics: tuple[float, float, float, float, float, float],
        workers: int | None = None,
    ) -> Cloud: ...
    def statistics(self, workers: int | None = None) -> tuple[float, float, float, float, float, float]: ...
    def __len__(self) -> int: ...
    def spacing(self, workers: int | None = None) -> float: ...
    def first_equal(self, workers: int | None = None) -> NDArray[np.int64]: ...
    def distinct_distances(self, workers: int | None = None) -> NDArray[np.float64]: ...
    def sampling(self) -> Sampling: ...
    def within(self, query: NDArray[np.float64], radius: float) -> NDArray[np.int64]: ...
    def knn(
        self, queries: NDArray[np.float64] | None, k: int, workers: int | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]: ...
    def tensor_field(
        self,
        sigma: float | None = None,
        normals: NDArray[np.float64] | None = None,
        workers: int | None = None,
        stick_field: bool = False,
        first_pass_only: bool = False,
    ) -> VotedField: ...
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
        self,
        queries: NDArray[np.float64],
        tensors: NDArray[np.float64],
        sigma: float,
        workers: int | None = None,
    ) -> NDArray[np.float64]: ...
    def boundary_criteria(self, k: int, workers: int | None = None) -> Criteria: ...
    def stick_field_near(
        self, around: NDArray[np.int64], reach: float, sigma: float, workers: int | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
