//! Extracting numpy arrays with one clear error per problem (dtype, layout, shape).

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use super::errors::{dtype_error, shape_error};

/// A read-only view of a C-contiguous array, checked for dtype and trailing shape.
pub(crate) struct Rows<'py, T: numpy::Element> {
    array: PyReadonlyArrayDyn<'py, T>,
    shape: Vec<usize>,
}

impl<'py, T: numpy::Element> Rows<'py, T> {
    /// Extracts `obj` as an array of element type `T` whose shape ends in `trailing`
    /// and has `ndim` dimensions in all.
    pub(crate) fn extract(
        name: &str,
        obj: &Bound<'py, PyAny>,
        ndim: usize,
        trailing: &[usize],
        expected: &str,
        dtype_name: &str,
    ) -> PyResult<Self> {
        let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
            return Err(dtype_error(format!(
                "{name} must be a numpy array of {dtype_name} with shape {expected}, got {}",
                obj.get_type()
                    .name()
                    .map_or_else(|_| "an unknown type".to_owned(), |n| n.to_string())
            )));
        };
        let shape = untyped.shape().to_vec();
        let shape_ok = shape.len() == ndim && shape[ndim - trailing.len()..] == *trailing;
        if !shape_ok {
            return Err(shape_error(format!(
                "{name} must have shape {expected}, got {shape:?}"
            )));
        }
        let Ok(typed) = obj.cast::<PyArrayDyn<T>>() else {
            let dtype = untyped
                .dtype()
                .str()
                .map_or_else(|_| "unknown".to_owned(), |s| s.to_string());
            return Err(dtype_error(format!(
                "{name} must have dtype {dtype_name}, got {dtype}"
            )));
        };
        if !untyped.is_c_contiguous() {
            return Err(dtype_error(format!(
                "{name} must be C-contiguous; pass numpy.ascontiguousarray({name})"
            )));
        }
        let array = typed
            .try_readonly()
            .map_err(|e| dtype_error(format!("{name} cannot be read: {e}")))?;
        Ok(Self { array, shape })
    }

    /// Extracts `obj` as an array of element type `T` with `ndim` dimensions of any size.
    pub(crate) fn extract_any(
        name: &str,
        obj: &Bound<'py, PyAny>,
        ndim: usize,
        expected: &str,
        dtype_name: &str,
    ) -> PyResult<Self> {
        Self::extract(name, obj, ndim, &[], expected, dtype_name)
    }

    /// The array's shape.
    pub(crate) fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// The elements, flat.
    pub(crate) fn flat(&self) -> PyResult<&[T]> {
        self.array
            .as_slice()
            .map_err(|e| dtype_error(format!("array is not contiguous: {e}")))
    }
}

/// Views a flat slice as rows of `N`.
pub(crate) fn as_rows<T, const N: usize>(flat: &[T]) -> &[[T; N]] {
    flat.as_chunks::<N>().0
}

/// `(n, 3)` float64 array from rows.
pub(crate) fn rows3_to_py(
    py: Python<'_>,
    rows: Vec<[f64; 3]>,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = rows.len();
    let array = Array2::from_shape_vec((n, 3), rows.into_flattened())
        .map_err(|e| shape_error(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// 1-D array from a vector.
pub(crate) fn vec_to_py<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> Bound<'_, PyArray1<T>> {
    PyArray1::from_vec(py, v)
}
