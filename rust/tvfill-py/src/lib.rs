//! The `tvfill_rs._core` extension: converts numpy arrays, releases the GIL, calls
//! `tvfill-core`, converts the result or maps its error to the `TvfillError` family.
//!
//! Arrays arrive coerced by the Python layer (`tvfill_rs._validate`): C-contiguous float64
//! of the right shape, so they are borrowed without copying. Their values (finite, enough
//! points, ...) are checked by the core, which reports problems as errors, never panics.

use glam::DVec3;
use numpy::ndarray::{Dimension, IntoDimension};
use numpy::{
    IntoPyArray, PyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;
use tvfill_core as core;

create_exception!(
    tvfill_rs,
    TvfillError,
    PyValueError,
    "Every error tvfill_rs raises for bad input, a bad setting or a bad file (a ValueError)."
);
create_exception!(
    tvfill_rs,
    InvalidInputError,
    TvfillError,
    "The points, normals or tensors given cannot be used: empty, wrong shape, NaN or infinite, too few."
);
create_exception!(
    tvfill_rs,
    InvalidParameterError,
    TvfillError,
    "A parameter is out of its range (k, sigma, weights, threshold, workers, ...) or asks for hours of work."
);
create_exception!(
    tvfill_rs,
    FileFormatError,
    TvfillError,
    "A file cannot be read or written: unknown suffix, malformed or truncated content, missing columns."
);

type Matrix<'py> = Bound<'py, PyArray2<f64>>;
type Tensors<'py> = Bound<'py, PyArray3<f64>>;
type Neighbours<'py> = (Bound<'py, PyArray2<i64>>, Matrix<'py>);
type EigenArrays<'py> = (Matrix<'py>, Tensors<'py>);

/// The cubic polyharmonic spline through values at centres (`tvfill_core::CubicSpline`).
#[pyclass(frozen, module = "tvfill_rs._core")]
struct CubicSpline {
    spline: core::CubicSpline,
}

#[pymethods]
impl CubicSpline {
    #[new]
    #[pyo3(signature = (centres, values, regularisation, base, workers=None))]
    fn new(
        py: Python<'_>,
        centres: PyReadonlyArray2<'_, f64>,
        values: PyReadonlyArray1<'_, f64>,
        regularisation: f64,
        base: [f64; 5],
        workers: Option<usize>,
    ) -> PyResult<CubicSpline> {
        let centres = as_points(&centres, "centres")?;
        let values = values.as_slice().map_err(|_| not_contiguous("values"))?;
        let n = centres.len();
        let spline = run(py, workers, n * n * n / 3, || {
            core::CubicSpline::fit(centres, values, regularisation, base)
        })?;
        Ok(CubicSpline { spline })
    }

    /// `points` moved onto the spline's zero set (`iterations` Newton steps along the gradient).
    #[pyo3(signature = (points, iterations, workers=None))]
    fn project<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        iterations: usize,
        workers: Option<usize>,
    ) -> PyResult<Matrix<'py>> {
        let points = as_points(&points, "points")?;
        let cost = points.len() * self.spline.centres.len() * iterations;
        let moved = run(py, workers, cost, || self.spline.project(points, iterations))?;
        vectors(py, moved)
    }
}

/// The solution of the square system `matrix · x = rhs` (`tvfill_core::spline::solve_dense`:
/// Gaussian elimination with partial pivoting, the same bits on any number of threads).
#[pyfunction]
#[pyo3(signature = (matrix, rhs, workers=None))]
fn solve_dense<'py>(
    py: Python<'py>,
    matrix: PyReadonlyArray2<'py, f64>,
    rhs: PyReadonlyArray1<'py, f64>,
    workers: Option<usize>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let n = rhs.len();
    if matrix.shape() != [n, n] {
        return Err(InvalidInputError::new_err(format!(
            "matrix must have shape ({n}, {n}), as rhs has {n} rows"
        )));
    }
    let mut entries = matrix.as_slice().map_err(|_| not_contiguous("matrix"))?.to_vec();
    let mut solution = rhs.as_slice().map_err(|_| not_contiguous("rhs"))?.to_vec();
    run(py, workers, n * n * n / 3, || core::spline::solve_dense(&mut entries, &mut solution))?;
    Ok(PyArray1::from_vec(py, solution))
}

/// The Python exception of a core error: bad data, or a bad setting.
fn to_python(error: core::Error) -> PyErr {
    match error {
        core::Error::Threads { .. } => TvfillError::new_err(error.to_string()),
        _ if error.is_input() => InvalidInputError::new_err(error.to_string()),
        _ => InvalidParameterError::new_err(error.to_string()),
    }
}

/// Releases the GIL, runs `work` (about `cost` neighbour visits) on `workers` threads, or on
/// this thread when it is small (`core::with_threads_for`), and maps a core error to its
/// Python exception.
fn run<T: Send>(
    py: Python<'_>,
    workers: Option<usize>,
    cost: usize,
    work: impl FnOnce() -> core::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| core::with_threads_for(workers, cost, work).and_then(|result| result)).map_err(to_python)
}

fn not_contiguous(name: &str) -> PyErr {
    InvalidInputError::new_err(format!("{name} must be C-contiguous"))
}

/// Borrows a C-contiguous `(n, 3)` float64 array as points.
fn as_points<'a>(array: &'a PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<&'a [DVec3]> {
    if array.shape()[1] != 3 {
        return Err(InvalidInputError::new_err(format!("{name} must have shape (n, 3)")));
    }
    Ok(bytemuck::cast_slice(array.as_slice().map_err(|_| not_contiguous(name))?))
}

/// Borrows a C-contiguous `(n, 3, 3)` float64 array as its flat row-major values.
fn as_tensor_rows<'a>(array: &'a PyReadonlyArray3<'_, f64>, name: &str) -> PyResult<&'a [f64]> {
    if array.shape()[1..] != [3, 3] {
        return Err(InvalidInputError::new_err(format!("{name} must have shape (n, 3, 3)")));
    }
    array.as_slice().map_err(|_| not_contiguous(name))
}

/// A zeroed array of `dims` that the core writes into (`fill` gets its values, flat, and runs
/// with the GIL released; `cost` as in [`run`]). Numpy allocates it and asks the kernel for
/// huge pages, which a Rust `Vec` does not get: a fresh (1M, 9) float64 array is written in
/// half the time, which is a third of `eigh3`'s time on 1M tensors.
fn filled<'py, T, D, R>(
    py: Python<'py>,
    dims: impl IntoDimension<Dim = D>,
    workers: Option<usize>,
    cost: usize,
    fill: impl FnOnce(&mut [T]) -> core::Result<R> + Send,
) -> PyResult<(Bound<'py, PyArray<T, D>>, R)>
where
    T: numpy::Element + Send,
    D: Dimension,
    R: Send,
{
    let array = PyArray::<T, D>::zeros(py, dims, false);
    let result = {
        let mut writable = array.readwrite();
        let values = writable.as_slice_mut().map_err(|_| not_contiguous("output"))?;
        run(py, workers, cost, || fill(values))?
    };
    Ok((array, result))
}

/// Symmetric tensors as row-major `(n, 3, 3)` values.
fn expand<'py>(py: Python<'py>, sym: &[core::Sym3], workers: Option<usize>) -> PyResult<Tensors<'py>> {
    let (array, ()) = filled(py, [sym.len(), 3, 3], workers, sym.len(), |values: &mut [f64]| {
        values
            .par_chunks_exact_mut(9)
            .zip(sym.par_iter())
            .for_each(|(out, t)| out.copy_from_slice(&t.to_rows()));
        Ok(())
    })?;
    Ok(array)
}

/// 3-vectors as an `(n, 3)` array, their memory handed over (not copied).
fn vectors(py: Python<'_>, values: Vec<DVec3>) -> PyResult<Matrix<'_>> {
    let rows = values.len();
    let flat: Vec<f64> = bytemuck::allocation::cast_vec(values);
    PyArray1::from_vec(py, flat).reshape([rows, 3])
}

/// The core's neighbours as numpy arrays.
fn neighbour_arrays<'py>(
    py: Python<'py>,
    found: core::Neighbours,
    k: usize,
    workers: Option<usize>,
) -> PyResult<Neighbours<'py>> {
    let rows = found.distances.len() / k.max(1);
    let (indices, ()) = filled(py, [rows, k], workers, rows * k / 8, |out: &mut [i64]| {
        out.par_iter_mut().zip(found.indices.par_iter()).for_each(|(o, &i)| *o = i64::from(i));
        Ok(())
    })?;
    // The core's own vector, written already: handed over as it is, not copied.
    let distances = numpy::ndarray::Array2::from_shape_vec((rows, k), found.distances)
        .map_err(|e| TvfillError::new_err(format!("internal shape error: {e}")))?;
    Ok((indices, distances.into_pyarray(py)))
}

/// Greedy thinning in input order: `(m,)` int64 indices of the kept points.
#[pyfunction]
fn spaced_subset<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    distance: f64,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let cloud = as_points(&points, "points")?;
    let kept = run(py, Some(1), cloud.len(), || core::spaced_subset(cloud, distance))?;
    Ok(PyArray1::from_vec(py, kept.into_iter().map(i64::from).collect()))
}

/// `(n, 3)` eigenvalues and `(n, 3, 3)` eigenvectors written by `decompose(values, vectors)`.
fn decomposed<'py>(
    py: Python<'py>,
    n: usize,
    workers: Option<usize>,
    decompose: impl FnOnce(&mut [f64], &mut [f64]) -> core::Result<()> + Send,
) -> PyResult<EigenArrays<'py>> {
    let vectors = PyArray3::<f64>::zeros(py, [n, 3, 3], false);
    let (values, ()) = {
        let mut writable = vectors.readwrite();
        let vector_values = writable.as_slice_mut().map_err(|_| not_contiguous("output"))?;
        filled(py, [n, 3], workers, 5 * n, |values: &mut [f64]| decompose(values, vector_values))?
    };
    Ok((values, vectors))
}

/// Eigen-decomposition of `(n, 3, 3)` symmetric tensors: `(values (n, 3), vectors (n, 3, 3))`.
#[pyfunction]
#[pyo3(signature = (tensors, workers=None))]
fn eigh3<'py>(
    py: Python<'py>,
    tensors: PyReadonlyArray3<'py, f64>,
    workers: Option<usize>,
) -> PyResult<EigenArrays<'py>> {
    let rows = as_tensor_rows(&tensors, "tensors")?;
    decomposed(py, rows.len() / 9, workers, |values, vectors| core::eigh3_rows(rows, values, vectors))
}

/// The tensor field of a cloud (`tvfill_core::TensorField`), as numpy arrays.
#[pyclass(frozen, get_all, module = "tvfill_rs._core")]
struct VotedField {
    eigenvalues: Py<PyArray2<f64>>,
    eigenvectors: Py<PyArray3<f64>>,
    stick_field: Option<Py<PyArray3<f64>>>,
    sigma: f64,
}

/// The boundary criteria of every point (`tvfill_core::BoundaryCriteria`), as numpy arrays.
#[pyclass(frozen, get_all, module = "tvfill_rs._core")]
struct Criteria {
    angle: Py<PyArray1<f64>>,
    half_disc: Py<PyArray1<f64>>,
    shape: Py<PyArray1<f64>>,
    mean_radius: Py<PyArray1<f64>>,
    gap_direction: Py<PyArray2<f64>>,
    normal: Py<PyArray2<f64>>,
    gap_neighbours: Py<PyArray2<i64>>,
    height: Py<PyArray1<f64>>,
    roughness: Py<PyArray1<f64>>,
}

/// What points spread over a cloud tell of its sampling (`tvfill_core::Sampling`).
#[pyclass(frozen, get_all, module = "tvfill_rs._core")]
struct Sampling {
    area_per_point: f64,
    duplicate_share: f64,
    spacing_estimate: f64,
    nearest_variation: f64,
}

/// A cloud with its kd-tree and sampling statistics (`tvfill_core::Cloud`), built once for
/// every stage that searches it.
#[pyclass(frozen, module = "tvfill_rs._core")]
struct Cloud {
    cloud: core::Cloud,
}

#[pymethods]
impl Cloud {
    #[new]
    #[pyo3(signature = (points, workers=None))]
    fn new(py: Python<'_>, points: PyReadonlyArray2<'_, f64>, workers: Option<usize>) -> PyResult<Cloud> {
        let points = as_points(&points, "points")?;
        // A build visits each point a few times: small trees (those of the many small searches
        // of filling) are built on the calling thread, not handed to the pool.
        let cloud = run(py, workers, points.len(), || core::Cloud::new(points))?;
        Ok(Cloud { cloud })
    }

    /// A cloud of `points` searched with the given statistics (those of `statistics()` of the
    /// cloud they are a tile of).
    #[staticmethod]
    #[pyo3(signature = (points, statistics, workers=None))]
    fn with_statistics(
        py: Python<'_>,
        points: PyReadonlyArray2<'_, f64>,
        statistics: Statistics,
        workers: Option<usize>,
    ) -> PyResult<Cloud> {
        let points = as_points(&points, "points")?;
        let (spacing, duplicate_floor2, area_per_point, duplicate_share, spacing_estimate, nearest_variation) =
            statistics;
        let sampling = core::Sampling {
            duplicate_floor2,
            area_per_point,
            duplicate_share,
            spacing_estimate,
            nearest_variation,
        };
        let cloud =
            run(py, workers, points.len(), || core::Cloud::with_statistics(points, spacing, sampling))?;
        Ok(Cloud { cloud })
    }

    /// `(spacing, duplicate_floor2, area_per_point, duplicate_share, spacing_estimate,
    /// nearest_variation)`: what a tile of this cloud is searched with (`with_statistics`).
    #[pyo3(signature = (workers=None))]
    fn statistics(&self, py: Python<'_>, workers: Option<usize>) -> PyResult<Statistics> {
        let spacing = run(py, workers, self.cloud.len(), || self.cloud.spacing())?;
        let s = sampling_tuple(self.cloud.sampling());
        Ok((spacing, s.0, s.1, s.2, s.3, s.4))
    }

    /// `(n,)` float64: each point's distance to its nearest non-duplicate (`spacing` is their
    /// mean, summed by `spacing_sum`).
    #[pyo3(signature = (workers=None))]
    fn distinct_distances<'py>(
        &self,
        py: Python<'py>,
        workers: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let distances = run(py, workers, self.cloud.len(), || Ok(self.cloud.distinct_distances()))?;
        Ok(PyArray1::from_vec(py, distances))
    }

    fn __len__(&self) -> usize {
        self.cloud.len()
    }

    /// The cloud's spacing `d` (computed once).
    #[pyo3(signature = (workers=None))]
    fn spacing(&self, py: Python<'_>, workers: Option<usize>) -> PyResult<f64> {
        run(py, workers, self.cloud.len(), || self.cloud.spacing())
    }

    /// `(n,)` int64: for every point, the smallest index of a point equal to it.
    #[pyo3(signature = (workers=None))]
    fn first_equal<'py>(
        &self,
        py: Python<'py>,
        workers: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let first = run(py, workers, self.cloud.len(), || Ok(self.cloud.first_equal()))?;
        Ok(PyArray1::from_vec(py, first.into_iter().map(i64::from).collect()))
    }

    /// `(m,)` int64, increasing: the indices of the cloud's points within `radius` of `query`.
    fn within<'py>(
        &self,
        py: Python<'py>,
        query: [f64; 3],
        radius: f64,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let found = run(py, None, 0, || self.cloud.within(DVec3::from_array(query), radius))?;
        Ok(PyArray1::from_vec(py, found.into_iter().map(i64::from).collect()))
    }

    /// What up to 1024 points spread over the cloud tell of its sampling (computed once).
    fn sampling(&self, py: Python<'_>) -> Sampling {
        let sampled = py.detach(|| self.cloud.sampling());
        Sampling {
            area_per_point: sampled.area_per_point,
            duplicate_share: sampled.duplicate_share,
            spacing_estimate: sampled.spacing_estimate,
            nearest_variation: sampled.nearest_variation,
        }
    }

    /// The `k` nearest of the cloud's points to each query, or to each point (itself left out)
    /// when `queries` is None: `(indices (m, k) int64, distances (m, k) float64)`.
    #[pyo3(signature = (queries, k, workers=None))]
    fn knn<'py>(
        &self,
        py: Python<'py>,
        queries: Option<PyReadonlyArray2<'py, f64>>,
        k: usize,
        workers: Option<usize>,
    ) -> PyResult<Neighbours<'py>> {
        let targets = queries.as_ref().map(|q| as_points(q, "queries")).transpose()?;
        let cost = targets.map_or(self.cloud.len(), |q| q.len()) * k;
        let found = run(py, workers, cost, || self.cloud.knn(k, targets))?;
        neighbour_arrays(py, found, k, workers)
    }

    /// Sparse tensor voting among the cloud's points (`tvfill_core::tensor_field`); the stick
    /// field is None unless asked for and the points are unoriented.
    #[pyo3(signature = (sigma=None, normals=None, workers=None, stick_field=false, first_pass_only=false))]
    fn tensor_field<'py>(
        &self,
        py: Python<'py>,
        sigma: Option<f64>,
        normals: Option<PyReadonlyArray2<'py, f64>>,
        workers: Option<usize>,
        stick_field: bool,
        first_pass_only: bool,
    ) -> PyResult<VotedField> {
        let normals = normals.as_ref().map(|n| as_points(n, "normals")).transpose()?;
        let params = core::VoteParams { sigma, stick_field, first_pass_only };
        let field =
            run(py, workers, 300 * self.cloud.len(), || core::tensor_field(&self.cloud, normals, params))?;
        let core::TensorField { tensors, stick_field, sigma, .. } = field;
        // The field as its decomposition alone (`TensorField.tensors` rebuilds the tensors from
        // it): 72 bytes a point fewer, kept by every result.
        let (values, vectors) = decomposed(py, tensors.len(), workers, |values, vectors| {
            core::eigh3_columns(&tensors, values, vectors)
        })?;
        drop(tensors);
        let stick_field =
            stick_field.map(|sticks| expand(py, &sticks, workers)).transpose()?.map(Bound::unbind);
        Ok(VotedField { eigenvalues: values.unbind(), eigenvectors: vectors.unbind(), stick_field, sigma })
    }

    /// Heights along `directions` of the quadric fits at `guesses` to the cloud's points with
    /// `strength` (see `tvfill_core::surface`).
    #[pyo3(signature = (strength, guesses, directions, scale, select=None, workers=None))]
    #[allow(clippy::too_many_arguments)]
    fn quadric_heights<'py>(
        &self,
        py: Python<'py>,
        strength: PyReadonlyArray1<'py, f64>,
        guesses: PyReadonlyArray2<'py, f64>,
        directions: PyReadonlyArray2<'py, f64>,
        scale: f64,
        select: Option<f64>,
        workers: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (guesses, directions) = (as_points(&guesses, "guesses")?, as_points(&directions, "directions")?);
        let strength = strength.as_slice().map_err(|_| not_contiguous("strength"))?;
        let heights = run(py, workers, 30 * guesses.len(), || {
            core::quadric_heights(&self.cloud, strength, guesses, directions, scale, select)
        })?;
        Ok(PyArray1::from_vec(py, heights))
    }

    /// Dense votes at receiver-only `queries` from the cloud's points with token `tensors`.
    #[pyo3(signature = (queries, tensors, sigma, workers=None))]
    fn vote_at<'py>(
        &self,
        py: Python<'py>,
        queries: PyReadonlyArray2<'py, f64>,
        tensors: PyReadonlyArray3<'py, f64>,
        sigma: f64,
        workers: Option<usize>,
    ) -> PyResult<Tensors<'py>> {
        let targets = as_points(&queries, "queries")?;
        let rows = as_tensor_rows(&tensors, "tensors")?;
        let votes = run(py, workers, 150 * targets.len(), || {
            let tokens = core::tokens_from_rows(rows)?;
            core::vote_at(&self.cloud, &tokens, targets, sigma)
        })?;
        expand(py, &votes, workers)
    }

    /// Hole-boundary criteria over the `k` nearest neighbours (the cloud's spacing is kept on
    /// the way, from the same search).
    #[pyo3(signature = (k, workers=None))]
    fn boundary_criteria(&self, py: Python<'_>, k: usize, workers: Option<usize>) -> PyResult<Criteria> {
        let found = run(py, workers, self.cloud.len() * k, || core::boundary_criteria(&self.cloud, k))?;
        let (gaps, ()) = filled(
            py,
            [found.gap_neighbours.len(), 2],
            workers,
            found.gap_neighbours.len() / 4,
            |out: &mut [i64]| {
                out.iter_mut()
                    .zip(found.gap_neighbours.iter().flatten())
                    .for_each(|(o, &i)| *o = i64::from(i));
                Ok(())
            },
        )?;
        Ok(Criteria {
            angle: found.angle.into_pyarray(py).unbind(),
            half_disc: found.half_disc.into_pyarray(py).unbind(),
            shape: found.shape.into_pyarray(py).unbind(),
            mean_radius: found.mean_radius.into_pyarray(py).unbind(),
            gap_direction: vectors(py, found.gap_direction)?.unbind(),
            normal: vectors(py, found.normal)?.unbind(),
            gap_neighbours: gaps.unbind(),
            height: found.height.into_pyarray(py).unbind(),
            roughness: found.roughness.into_pyarray(py).unbind(),
        })
    }

    /// The detection field's unit sticks voted near the points `around` (see
    /// `tvfill_core::stick_field_near`), decomposed: `(eigenvalues, eigenvectors)`, zero where
    /// not voted.
    #[pyo3(signature = (around, reach, sigma, workers=None))]
    fn stick_field_near<'py>(
        &self,
        py: Python<'py>,
        around: PyReadonlyArray1<'py, i64>,
        reach: f64,
        sigma: f64,
        workers: Option<usize>,
    ) -> PyResult<EigenArrays<'py>> {
        let around = around.as_slice().map_err(|_| not_contiguous("around"))?;
        let around: Vec<u32> = around
            .iter()
            .map(|&i| {
                u32::try_from(i).map_err(|_| InvalidInputError::new_err(format!("index {i} is out of range")))
            })
            .collect::<PyResult<_>>()?;
        let sticks = run(py, workers, 300 * self.cloud.len(), || {
            core::stick_field_near(&self.cloud, &around, reach, sigma)
        })?;
        decomposed(py, sticks.len(), workers, |values, vectors| core::eigh3_columns(&sticks, values, vectors))
    }
}

/// A cloud's statistics: `(spacing, duplicate_floor2, area_per_point, duplicate_share,
/// spacing_estimate, nearest_variation)`.
type Statistics = (f64, f64, f64, f64, f64, f64);
type SamplingTuple = (f64, f64, f64, f64, f64);

fn sampling_tuple(s: core::Sampling) -> SamplingTuple {
    (s.duplicate_floor2, s.area_per_point, s.duplicate_share, s.spacing_estimate, s.nearest_variation)
}

/// `(n,)` uint64: the hash of each point's coordinates that picks a cloud's sample points
/// (those of smallest hash, then index).
#[pyfunction]
fn coordinate_hashes<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<u64>>> {
    let points = as_points(&points, "points")?;
    let hashes = py.detach(|| points.par_iter().map(|&p| core::sampling::coordinate_hash(p)).collect());
    Ok(PyArray1::from_vec(py, hashes))
}

/// `(duplicate_floor2, area_per_point, duplicate_share, spacing_estimate, nearest_variation)`
/// from the sample points' distances to their nearest other points (`(m, w)`, ascending).
#[pyfunction]
fn sampling_of_neighbours(rows: PyReadonlyArray2<'_, f64>) -> PyResult<SamplingTuple> {
    let width = rows.shape()[1];
    let rows = rows.as_slice().map_err(|_| not_contiguous("rows"))?;
    Ok(sampling_tuple(core::Sampling::of_neighbours(rows, width)))
}

/// The spacing's sum of `distances` as `(high, low)` 64-bit halves of an integer: exact, so
/// sums of parts add up to the whole's (`spacing_from_sum`).
#[pyfunction]
fn spacing_sum(distances: PyReadonlyArray1<'_, f64>, area_per_point: f64) -> PyResult<(u64, u64)> {
    let distances = distances.as_slice().map_err(|_| not_contiguous("distances"))?;
    let quantum = core::sampling::spacing_quantum(area_per_point);
    let sum = core::sampling::quantized_sum(distances.iter().copied(), quantum);
    Ok(((sum >> 64) as u64, sum as u64))
}

/// The spacing of `count` points whose `spacing_sum`s add up to `(high, low)`.
#[pyfunction]
fn spacing_from_sum(high: u64, low: u64, count: usize, area_per_point: f64) -> f64 {
    let sum = (u128::from(high) << 64) | u128::from(low);
    core::sampling::spacing_from_sum(sum, count, core::sampling::spacing_quantum(area_per_point))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(spaced_subset, m)?)?;
    m.add_function(wrap_pyfunction!(eigh3, m)?)?;
    m.add_function(wrap_pyfunction!(coordinate_hashes, m)?)?;
    m.add_function(wrap_pyfunction!(sampling_of_neighbours, m)?)?;
    m.add_function(wrap_pyfunction!(spacing_sum, m)?)?;
    m.add_function(wrap_pyfunction!(spacing_from_sum, m)?)?;
    m.add_function(wrap_pyfunction!(solve_dense, m)?)?;
    m.add("SAMPLE_POINTS", core::sampling::SAMPLE_POINTS)?;
    m.add("SAMPLE_NEIGHBOURS", core::sampling::SAMPLE_NEIGHBOURS)?;
    m.add_class::<Cloud>()?;
    m.add_class::<CubicSpline>()?;
    m.add_class::<VotedField>()?;
    m.add_class::<Criteria>()?;
    m.add_class::<Sampling>()?;
    let py = m.py();
    m.add("TvfillError", py.get_type::<TvfillError>())?;
    m.add("InvalidInputError", py.get_type::<InvalidInputError>())?;
    m.add("InvalidParameterError", py.get_type::<InvalidParameterError>())?;
    m.add("FileFormatError", py.get_type::<FileFormatError>())?;
    m.add("DEFAULT_SIGMA_PER_SPACING", core::vote::DEFAULT_SIGMA_PER_SPACING)?;
    m.add("VOTE_REACH", core::vote::REACH)?;
    Ok(())
}
