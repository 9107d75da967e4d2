//! The one error type of the engine. Queries on a built [`Mesh`](crate::Mesh) cannot fail:
//! everything is validated when the mesh, or a batch's inputs, are checked.

use thiserror::Error;

/// Why an input was refused. Each message is one sentence that says what to fix.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GeomError {
    /// The mesh has no vertices or no faces.
    #[error("the mesh is empty: it needs at least one vertex and one triangle")]
    EmptyMesh,
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {index} has a non-finite coordinate (NaN or inf); fix or drop that vertex")]
    NonFiniteVertex {
        /// Index of the offending vertex in the input.
        index: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has only {n_vertices} vertices (valid indices are 0..{n_vertices})")]
    FaceIndexOutOfRange {
        /// Index of the offending face in the input.
        face: usize,
        /// The vertex index it holds.
        index: i64,
        /// How many vertices the mesh has.
        n_vertices: usize,
    },
    /// Every triangle is degenerate (repeated vertices or zero area).
    #[error("all {n_faces} triangles are degenerate (repeated vertices or zero area); the mesh needs at least one triangle with a non-zero area")]
    AllTrianglesDegenerate {
        /// How many faces the input had.
        n_faces: usize,
    },
    /// The mesh has more vertices or faces than 32-bit indices can address.
    #[error(
        "the mesh has {count} {what}, more than the 4,294,967,295 the engine can index; split it"
    )]
    TooLarge {
        /// "vertices" or "faces".
        what: &'static str,
        /// How many there are.
        count: usize,
    },
    /// A query point (or another per-row input) is NaN or infinite.
    #[error(
        "{name}[{index}] is not finite (NaN or inf); every query value must be a finite number"
    )]
    NonFiniteInput {
        /// Which argument.
        name: &'static str,
        /// The row that holds the bad value.
        index: usize,
    },
    /// A query normal or axis has zero length.
    #[error("{name}[{index}] has zero length; a direction must be a non-zero vector")]
    ZeroDirection {
        /// Which argument.
        name: &'static str,
        /// The row that holds the bad value.
        index: usize,
    },
    /// A 4x4 pose is not a rigid transform.
    #[error("{name}[{index}] is not a rigid transform: it needs a rotation block (orthonormal, determinant +1) and a last row of 0 0 0 1")]
    NotRigid {
        /// Which argument.
        name: &'static str,
        /// The frame that holds the bad pose.
        index: usize,
    },
    /// A scalar parameter is outside its allowed range.
    #[error("{name} must be {expected}, got {value}")]
    BadParameter {
        /// Which parameter.
        name: &'static str,
        /// What was expected, in words.
        expected: &'static str,
        /// What was given.
        value: f64,
    },
    /// Array lengths that must agree do not.
    #[error("{name} has {actual} rows but {expected} were expected")]
    LengthMismatch {
        /// Which argument.
        name: &'static str,
        /// The expected row count.
        expected: usize,
        /// The row count given.
        actual: usize,
    },
}

/// Checks that every row of a batch of 3-vectors is finite.
pub(crate) fn check_finite_rows(name: &'static str, rows: &[[f64; 3]]) -> Result<(), GeomError> {
    match rows.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
        Some(index) => Err(GeomError::NonFiniteInput { name, index }),
        None => Ok(()),
    }
}
