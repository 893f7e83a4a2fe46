//! The `tvfill_rs._core` extension: converts numpy arrays, releases the GIL, calls
//! `tvfill-core`, converts the result or maps its error to `ValueError`.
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
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;
use tvfill_core as core;

type Matrix<'py> = Bound<'py, PyArray2<f64>>;
type Tensors<'py> = Bound<'py, PyArray3<f64>>;
type Neighbours<'py> = (Bound<'py, PyArray2<i64>>, Matrix<'py>);
type EigenArrays<'py> = (Matrix<'py>, Tensors<'py>);
type FieldArrays<'py> = (Tensors<'py>, Matrix<'py>, Tensors<'py>, f64, f64, f64, f64, Option<Tensors<'py>>);

/// Releases the GIL, runs `work` (about `cost` neighbour visits) on `workers` threads, or on
/// this thread when it is small (`core::with_threads_for`), and maps a core error to
/// `ValueError`.
fn run<T: Send>(
    py: Python<'_>,
    workers: Option<usize>,
    cost: usize,
    work: impl FnOnce() -> core::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| core::with_threads_for(workers, cost, work).and_then(|result| result))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

fn not_contiguous(name: &str) -> PyErr {
    PyValueError::new_err(format!("{name} must be C-contiguous"))
}

/// Borrows a C-contiguous `(n, 3)` float64 array as points.
fn as_points<'a>(array: &'a PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<&'a [DVec3]> {
    if array.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("{name} must have shape (n, 3)")));
    }
    Ok(bytemuck::cast_slice(array.as_slice().map_err(|_| not_contiguous(name))?))
}

/// Borrows a C-contiguous `(n, 3, 3)` float64 array as its flat row-major values.
fn as_tensor_rows<'a>(array: &'a PyReadonlyArray3<'_, f64>, name: &str) -> PyResult<&'a [f64]> {
    if array.shape()[1..] != [3, 3] {
        return Err(PyValueError::new_err(format!("{name} must have shape (n, 3, 3)")));
    }
    array.as_slice().map_err(|_| not_contiguous(name))
}

/// A zeroed array of `dims` that the core writes into (`fill` gets its values, flat, and runs
/// with the GIL released; `cost` as in [`run`]). Numpy allocates it and asks the kernel for
/// huge pages, which a Rust `Vec` does not get: measured here, writing a fresh (1M, 9) float64
/// array took 14.6 ms that way and 29 ms without huge pages, a third of `eigh3`'s time on 1M
/// tensors.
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

/// 3-vectors as an `(n, 3)` array.
fn vectors<'py>(py: Python<'py>, values: &[DVec3], workers: Option<usize>) -> PyResult<Matrix<'py>> {
    let (array, ()) = filled(py, [values.len(), 3], workers, values.len() / 2, |out: &mut [f64]| {
        out.copy_from_slice(bytemuck::cast_slice(values));
        Ok(())
    })?;
    Ok(array)
}

/// k nearest neighbours: `(indices (m, k) int64, distances (m, k) float64)`.
#[pyfunction]
#[pyo3(signature = (points, k, queries=None, workers=None))]
fn knn<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    k: usize,
    queries: Option<PyReadonlyArray2<'py, f64>>,
    workers: Option<usize>,
) -> PyResult<Neighbours<'py>> {
    let cloud = as_points(&points, "points")?;
    let targets = queries.as_ref().map(|q| as_points(q, "queries")).transpose()?;
    let found = run(py, workers, cloud.len() + targets.map_or(cloud.len(), |q| q.len()) * k, || {
        core::knn(cloud, k, targets)
    })?;
    neighbour_arrays(py, found, k, workers)
}

/// The core's neighbours as numpy arrays.
fn neighbour_arrays<'py>(
    py: Python<'py>,
    found: core::kdtree::Neighbours,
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
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    Ok((indices, distances.into_pyarray(py)))
}

/// Mean nearest-neighbour distance.
#[pyfunction]
#[pyo3(signature = (points, workers=None))]
fn spacing(py: Python<'_>, points: PyReadonlyArray2<'_, f64>, workers: Option<usize>) -> PyResult<f64> {
    let cloud = as_points(&points, "points")?;
    run(py, workers, cloud.len(), || core::spacing(cloud))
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

/// Sparse tensor voting: `(tensors, eigenvalues, eigenvectors, sigma, spacing, area_per_point,
/// duplicate_share, stick_field)`,
/// the last `None` unless asked for and the points are unoriented.
#[pyfunction]
#[pyo3(signature = (points, sigma=None, normals=None, workers=None, stick_field=false, first_pass_only=false))]
fn tensor_field<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    sigma: Option<f64>,
    normals: Option<PyReadonlyArray2<'py, f64>>,
    workers: Option<usize>,
    stick_field: bool,
    first_pass_only: bool,
) -> PyResult<FieldArrays<'py>> {
    let cloud = as_points(&points, "points")?;
    let normals = normals.as_ref().map(|n| as_points(n, "normals")).transpose()?;
    let field = run(py, workers, 300 * cloud.len(), || {
        core::tensor_field(cloud, normals, core::VoteParams { sigma, stick_field, first_pass_only })
    })?;
    let (values, vectors) = decomposed(py, field.tensors.len(), workers, |values, vectors| {
        core::eigh3_columns(&field.tensors, values, vectors)
    })?;
    Ok((
        expand(py, &field.tensors, workers)?,
        values,
        vectors,
        field.sigma,
        field.spacing,
        field.area_per_point,
        field.duplicate_share,
        field.stick_field.map(|sticks| expand(py, &sticks, workers)).transpose()?,
    ))
}

type BoundaryArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Matrix<'py>,
    Matrix<'py>,
    Bound<'py, PyArray2<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    f64,
    f64,
    f64,
);

/// A cloud with its kd-tree, built once for the stages that search it (hole detection: the
/// boundary criteria, then the stick field near the candidate rims; filling: the searches,
/// fits and votes of each step among the same known points).
#[pyclass(frozen)]
struct Cloud {
    points: Vec<DVec3>,
    tree: core::KdTree,
}

#[pymethods]
impl Cloud {
    #[new]
    #[pyo3(signature = (points, workers=None))]
    fn new(py: Python<'_>, points: PyReadonlyArray2<'_, f64>, workers: Option<usize>) -> PyResult<Cloud> {
        let cloud = as_points(&points, "points")?;
        // A build visits each point a few times: small trees (those of the many small searches
        // of filling) are built on the calling thread, not handed to the pool.
        let tree = run(py, workers, cloud.len(), || core::KdTree::new(cloud))?;
        Ok(Cloud { points: cloud.to_vec(), tree })
    }

    /// The `k` nearest of the cloud's points to each query (as the module's `knn`).
    #[pyo3(signature = (queries, k, workers=None))]
    fn knn<'py>(
        &self,
        py: Python<'py>,
        queries: PyReadonlyArray2<'py, f64>,
        k: usize,
        workers: Option<usize>,
    ) -> PyResult<Neighbours<'py>> {
        let targets = as_points(&queries, "queries")?;
        let found = run(py, workers, targets.len() * k, || core::knn_in(&self.tree, k, Some(targets)))?;
        neighbour_arrays(py, found, k, workers)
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
            core::quadric_heights(&self.tree, &self.points, strength, guesses, directions, scale, select)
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
            let tokens = core::vote::tokens_from_rows(rows)?;
            core::vote_at_in(&self.tree, &tokens, targets, sigma)
        })?;
        expand(py, &votes, workers)
    }

    /// What up to 1024 points spread over the cloud tell of its sampling: `(area_per_point,
    /// duplicate_share, spacing_estimate)` (see `kdtree::Sampled`).
    fn sampling(&self) -> (f64, f64, f64) {
        let sampled = self.tree.sampled();
        (sampled.area_per_point, sampled.duplicate_share, sampled.spacing_estimate)
    }

    /// Hole-boundary criteria over the `k` nearest neighbours: `(angle, half_disc, shape,
    /// mean_radius, gap_direction, normal, gap_neighbours, height, roughness, spacing,
    /// area_per_point, duplicate_share)`.
    #[pyo3(signature = (k, workers=None))]
    fn boundary_criteria<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        workers: Option<usize>,
    ) -> PyResult<BoundaryArrays<'py>> {
        let found = run(py, workers, self.points.len() * k, || {
            core::boundary_criteria_in(&self.tree, &self.points, k)
        })?;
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
        Ok((
            found.angle.into_pyarray(py),
            found.half_disc.into_pyarray(py),
            found.shape.into_pyarray(py),
            found.mean_radius.into_pyarray(py),
            vectors(py, &found.gap_direction, workers)?,
            vectors(py, &found.normal, workers)?,
            gaps,
            found.height.into_pyarray(py),
            found.roughness.into_pyarray(py),
            found.spacing,
            found.area_per_point,
            found.duplicate_share,
        ))
    }

    /// The detection field's unit sticks voted near the points `around` (see
    /// `core::stick_field_near`): `(tensors, eigenvalues, eigenvectors)`, zero where not voted.
    #[pyo3(signature = (around, reach, sigma, workers=None))]
    fn stick_field_near<'py>(
        &self,
        py: Python<'py>,
        around: PyReadonlyArray1<'py, i64>,
        reach: f64,
        sigma: f64,
        workers: Option<usize>,
    ) -> PyResult<(Tensors<'py>, Matrix<'py>, Tensors<'py>)> {
        let around = around.as_slice().map_err(|_| not_contiguous("around"))?;
        let around: Vec<u32> = around
            .iter()
            .map(|&i| {
                u32::try_from(i).map_err(|_| PyValueError::new_err(format!("index {i} is out of range")))
            })
            .collect::<PyResult<_>>()?;
        let sticks = run(py, workers, 300 * self.points.len(), || {
            core::stick_field_near_in(&self.tree, &self.points, &around, reach, sigma)
        })?;
        let (values, vectors) = decomposed(py, sticks.len(), workers, |values, vectors| {
            core::eigh3_columns(&sticks, values, vectors)
        })?;
        Ok((expand(py, &sticks, workers)?, values, vectors))
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(knn, m)?)?;
    m.add_function(wrap_pyfunction!(spacing, m)?)?;
    m.add_function(wrap_pyfunction!(spaced_subset, m)?)?;
    m.add_function(wrap_pyfunction!(eigh3, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_field, m)?)?;
    m.add_class::<Cloud>()?;
    m.add("DEFAULT_SIGMA_PER_SPACING", core::vote::DEFAULT_SIGMA_PER_SPACING)?;
    m.add("VOTE_REACH", core::vote::REACH)?;
    Ok(())
}
