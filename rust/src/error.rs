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
    /// A batch's results do not fit in the memory this process may use.
    #[error(
        "not enough memory for {what} of {count} rows ({bytes} bytes); query fewer rows at a time"
    )]
    OutOfMemory {
        /// What was being allocated.
        what: &'static str,
        /// How many rows it needed.
        count: usize,
        /// How many bytes that is (saturated at `usize::MAX`).
        bytes: usize,
    },
}

/// An empty vector with room for `count` elements, or [`GeomError::OutOfMemory`].
///
/// Batch outputs scale with the caller's input, so a failed allocation is an input problem to
/// report, not a reason to abort the host process (Rust's `Vec::with_capacity` aborts).
///
/// # Errors
/// [`GeomError::OutOfMemory`] when the allocator refuses (or the size overflows `isize`).
pub fn try_with_capacity<T>(what: &'static str, count: usize) -> Result<Vec<T>, GeomError> {
    let mut out = Vec::new();
    match out.try_reserve_exact(count) {
        Ok(()) => Ok(out),
        Err(_) => Err(GeomError::OutOfMemory {
            what,
            count,
            bytes: count.saturating_mul(std::mem::size_of::<T>()),
        }),
    }
}

/// `count` copies of `value`, or [`GeomError::OutOfMemory`].
///
/// # Errors
/// As [`try_with_capacity`].
pub fn try_filled<T: Clone>(
    what: &'static str,
    count: usize,
    value: T,
) -> Result<Vec<T>, GeomError> {
    let mut out = try_with_capacity(what, count)?;
    out.resize(count, value);
    Ok(out)
}

/// The items of an exact-size iterator, collected into a fallibly allocated vector.
///
/// # Errors
/// As [`try_with_capacity`].
pub fn try_collect<T>(
    what: &'static str,
    items: impl ExactSizeIterator<Item = T>,
) -> Result<Vec<T>, GeomError> {
    let mut out = try_with_capacity(what, items.len())?;
    out.extend(items);
    Ok(out)
}

/// Checks that every row of a batch of 3-vectors is finite.
pub(crate) fn check_finite_rows(name: &'static str, rows: &[[f64; 3]]) -> Result<(), GeomError> {
    match rows.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
        Some(index) => Err(GeomError::NonFiniteInput { name, index }),
        None => Ok(()),
    }
}
