//! The one mapping from engine errors to Python exceptions (the classes of `cams.errors`).

use pyo3::exceptions::PyMemoryError;
use pyo3::import_exception;
use pyo3::PyErr;

use crate::error::GeomError;

import_exception!(cams.errors, InvalidMeshError);
import_exception!(cams.errors, InvalidInputError);
import_exception!(cams.errors, ShapeError);
import_exception!(cams.errors, DTypeError);

impl From<GeomError> for PyErr {
    fn from(err: GeomError) -> Self {
        let message = err.to_string();
        match err {
            GeomError::EmptyMesh
            | GeomError::NonFiniteVertex { .. }
            | GeomError::FaceIndexOutOfRange { .. }
            | GeomError::AllTrianglesDegenerate { .. }
            | GeomError::TooLarge { .. } => InvalidMeshError::new_err(message),
            GeomError::LengthMismatch { .. } => ShapeError::new_err(message),
            GeomError::NonFiniteInput { .. }
            | GeomError::ZeroDirection { .. }
            | GeomError::NotRigid { .. }
            | GeomError::BadParameter { .. } => InvalidInputError::new_err(message),
            // Python's own class: callers catch it as they would a failed numpy allocation.
            GeomError::OutOfMemory { .. } => PyMemoryError::new_err(message),
        }
    }
}

/// A wrongly shaped array.
pub(crate) fn shape_error(message: String) -> PyErr {
    ShapeError::new_err(message)
}

/// An array of the wrong dtype or memory layout.
pub(crate) fn dtype_error(message: String) -> PyErr {
    DTypeError::new_err(message)
}
