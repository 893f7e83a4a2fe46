//! The `tvfill_rs._core` extension: converts numpy arrays, releases the GIL, calls
//! `tvfill-core`, converts the result or maps its error to `ValueError`.
//!
//! Arrays arrive already validated and coerced by the Python layer (`tvfill_rs._validate`):
//! C-contiguous float64 of the right shape, so they are borrowed without copying.

use glam::DVec3;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use tvfill_core as core;

type Tensors<'py> = Bound<'py, PyArray3<f64>>;
type Neighbours<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray2<f64>>);

/// Releases the GIL, runs `work` on `workers` threads and maps a core error to `ValueError`.
fn run<T: Send>(
    py: Python<'_>,
    workers: Option<usize>,
    work: impl FnOnce() -> core::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| core::with_threads(workers, work).and_then(|result| result))
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Borrows a C-contiguous `(n, 3)` float64 array as points.
fn as_points<'a>(array: &'a PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<&'a [DVec3]> {
    if array.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("{name} must have shape (n, 3)")));
    }
    let flat = array.as_slice().map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))?;
    Ok(bytemuck::cast_slice(flat))
}

/// Borrows a C-contiguous `(n, 3, 3)` float64 array as symmetric tensors (upper triangles).
fn as_tensors(array: &PyReadonlyArray3<'_, f64>, name: &str) -> PyResult<Vec<core::Sym3>> {
    if array.shape()[1..] != [3, 3] {
        return Err(PyValueError::new_err(format!("{name} must have shape (n, 3, 3)")));
    }
    let flat = array.as_slice().map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))?;
    Ok(flat.chunks_exact(9).map(|m| core::Sym3::from_rows(m.try_into().expect("chunks of 9"))).collect())
}

fn tensors_to_numpy<'py>(py: Python<'py>, tensors: &[core::Sym3]) -> PyResult<Tensors<'py>> {
    let flat: Vec<f64> = tensors.iter().flat_map(|t| t.to_rows()).collect();
    Ok(Array3::from_shape_vec((tensors.len(), 3, 3), flat).map_err(shape_error)?.into_pyarray(py))
}

type EigenArrays<'py> = (Bound<'py, PyArray2<f64>>, Tensors<'py>);

fn eigen_to_numpy<'py>(py: Python<'py>, eigen: &[core::Eigen3]) -> PyResult<EigenArrays<'py>> {
    let values: Vec<f64> = eigen.iter().flat_map(|e| e.values).collect();
    let vectors: Vec<f64> = eigen.iter().flat_map(|e| e.vectors_as_columns()).collect();
    let n = eigen.len();
    Ok((
        Array2::from_shape_vec((n, 3), values).map_err(shape_error)?.into_pyarray(py),
        Array3::from_shape_vec((n, 3, 3), vectors).map_err(shape_error)?.into_pyarray(py),
    ))
}

fn shape_error(e: numpy::ndarray::ShapeError) -> PyErr {
    PyValueError::new_err(format!("internal shape error: {e}"))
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
    let found = run(py, workers, || core::knn(cloud, k, targets))?;
    let rows = found.indices.len() / k.max(1);
    let indices: Vec<i64> = found.indices.iter().map(|&i| i64::from(i)).collect();
    Ok((
        Array2::from_shape_vec((rows, k), indices).map_err(shape_error)?.into_pyarray(py),
        Array2::from_shape_vec((rows, k), found.distances).map_err(shape_error)?.into_pyarray(py),
    ))
}

/// Mean nearest-neighbour distance.
#[pyfunction]
#[pyo3(signature = (points, workers=None))]
fn spacing(py: Python<'_>, points: PyReadonlyArray2<'_, f64>, workers: Option<usize>) -> PyResult<f64> {
    let cloud = as_points(&points, "points")?;
    run(py, workers, || core::spacing(cloud))
}

/// Eigen-decomposition of `(n, 3, 3)` symmetric tensors.
#[pyfunction]
#[pyo3(signature = (tensors, workers=None))]
fn eigh3<'py>(
    py: Python<'py>,
    tensors: PyReadonlyArray3<'py, f64>,
    workers: Option<usize>,
) -> PyResult<EigenArrays<'py>> {
    let tensors = as_tensors(&tensors, "tensors")?;
    let eigen = run(py, workers, || Ok(core::eigh3_batch(&tensors)))?;
    eigen_to_numpy(py, &eigen)
}

type FieldArrays<'py> = (Tensors<'py>, Bound<'py, PyArray2<f64>>, Tensors<'py>, f64, f64);

/// Sparse tensor voting: `(tensors, eigenvalues, eigenvectors, sigma, spacing)`.
#[pyfunction]
#[pyo3(signature = (points, sigma=None, normals=None, workers=None))]
fn tensor_field<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    sigma: Option<f64>,
    normals: Option<PyReadonlyArray2<'py, f64>>,
    workers: Option<usize>,
) -> PyResult<FieldArrays<'py>> {
    let cloud = as_points(&points, "points")?;
    let normals = normals.as_ref().map(|n| as_points(n, "normals")).transpose()?;
    let params = core::VoteParams { sigma };
    let field = run(py, workers, || core::tensor_field(cloud, normals, params))?;
    let tensors = tensors_to_numpy(py, &field.tensors)?;
    let (values, vectors) = eigen_to_numpy(py, &field.eigen)?;
    Ok((tensors, values, vectors, field.sigma, field.spacing))
}

/// Dense voting at receiver-only `queries` from `voters` with token `tensors`.
#[pyfunction]
#[pyo3(signature = (queries, voters, tensors, sigma, workers=None))]
fn vote_at<'py>(
    py: Python<'py>,
    queries: PyReadonlyArray2<'py, f64>,
    voters: PyReadonlyArray2<'py, f64>,
    tensors: PyReadonlyArray3<'py, f64>,
    sigma: f64,
    workers: Option<usize>,
) -> PyResult<Tensors<'py>> {
    let targets = as_points(&queries, "queries")?;
    let sources = as_points(&voters, "voters")?;
    let tensors = as_tensors(&tensors, "tensors")?;
    let votes = run(py, workers, || {
        let tokens: Vec<core::Token> = tensors.iter().map(core::Token::from_tensor).collect();
        core::vote_at(sources, &tokens, targets, sigma)
    })?;
    tensors_to_numpy(py, &votes)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(knn, m)?)?;
    m.add_function(wrap_pyfunction!(spacing, m)?)?;
    m.add_function(wrap_pyfunction!(eigh3, m)?)?;
    m.add_function(wrap_pyfunction!(tensor_field, m)?)?;
    m.add_function(wrap_pyfunction!(vote_at, m)?)?;
    m.add("DEFAULT_SIGMA_PER_SPACING", core::vote::DEFAULT_SIGMA_PER_SPACING)?;
    Ok(())
}
