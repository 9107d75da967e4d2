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

/// Sets how many threads batch queries use (0: back to the default).
#[pyfunction]
fn set_num_threads(threads: usize) {
    crate::parallel::set_num_threads(threads);
}

/// How many threads batch queries use.
#[pyfunction]
fn num_threads() -> usize {
    crate::parallel::num_threads()
}

#[pymodule]
fn _geom(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<mesh::PyMesh>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
