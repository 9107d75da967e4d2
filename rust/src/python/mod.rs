//! The `cams._geom` extension module: thin pyo3 wrappers over the pure-Rust engine.
//!
//! Every binding extracts and checks its arrays while holding the GIL, runs the batch with
//! the GIL released (`Python::detach`), then converts the result. Errors cross into Python in
//! one place, [`errors`], as the exception classes of `cams.errors`.
#![deny(clippy::unwrap_used, clippy::expect_used)]

mod arrays;
mod errors;
mod mesh;

use pyo3::prelude::*;

/// Sets how many threads batch queries use (0: one per core). `cams.geometry` checks the count
/// against its cap before calling this.
#[pyfunction]
fn set_num_threads(threads: usize) {
    crate::parallel::set_num_threads(threads);
}

/// How many threads batch queries use.
#[pyfunction]
fn num_threads() -> usize {
    crate::parallel::num_threads()
}

/// Non-negative least squares for a batch: `a` (F, n, m) holds each problem's columns (A^T,
/// padded), `b` (F, m), `cols` (F,) the columns in use. Returns x (F, n) and residuals (F,).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn nnls_batch<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    cols: &Bound<'py, PyAny>,
) -> PyResult<(
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray1<f64>>,
)> {
    use numpy::PyArrayMethods;

    let a = arrays::Rows::<f64>::extract_any("a", a, 3, "(F, n, m)", "float64")?;
    let (problems, max_cols, rows) = (a.shape()[0], a.shape()[1], a.shape()[2]);
    let expected_b = format!("({problems}, {rows})");
    let b = arrays::Rows::<f64>::extract("b", b, 2, &[rows], &expected_b, "float64")?;
    let expected_cols = format!("({problems},)");
    let cols = arrays::Rows::<i64>::extract("cols", cols, 1, &[problems], &expected_cols, "int64")?;
    if b.shape()[0] != problems {
        return Err(errors::shape_error(format!(
            "b must have shape {expected_b}, got {:?}",
            b.shape()
        )));
    }
    let counts: Vec<usize> = cols
        .flat()?
        .iter()
        .map(|&c| {
            usize::try_from(c)
                .map_err(|_| errors::shape_error(format!("cols must be >= 0, got {c}")))
        })
        .collect::<PyResult<_>>()?;
    let (a_flat, b_flat) = (a.flat()?, b.flat()?);
    let solutions =
        py.detach(|| crate::nnls::nnls_batch(a_flat, b_flat, &counts, rows, max_cols))?;
    let mut x = crate::error::try_filled("the solutions", problems * max_cols, 0.0)?;
    let mut residual = crate::error::try_with_capacity("the residuals", problems)?;
    for (k, s) in solutions.into_iter().enumerate() {
        x[k * max_cols..k * max_cols + s.x.len()].copy_from_slice(&s.x);
        residual.push(s.residual);
    }
    Ok((
        arrays::vec_to_py(py, x).reshape([problems, max_cols])?,
        arrays::vec_to_py(py, residual),
    ))
}

#[pymodule]
fn _geom(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<mesh::PyMesh>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(nnls_batch, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
