//! Scalar and geometric type aliases: the engine's precision is chosen here, once.
//!
//! Everything is `f64`: the engine is compared with libigl and trimesh to 1e-6 relative error,
//! and hand-object contact thresholds are millimetres on objects tens of centimetres wide.

/// The scalar type of every coordinate and distance (metres by convention).
pub type Real = f64;
/// A point in 3D.
pub type Point3 = nalgebra::Point3<Real>;
/// A vector in 3D.
pub type Vector3 = nalgebra::Vector3<Real>;
/// A 3x3 matrix.
pub type Matrix3 = nalgebra::Matrix3<Real>;
/// A rigid transform (rotation + translation).
pub type Pose = nalgebra::Isometry3<Real>;

/// `1 / (4 pi)`: the normalisation of solid angles into winding numbers.
pub(crate) const INV_FOUR_PI: Real = 0.25 * std::f64::consts::FRAC_1_PI;

/// Converts a `[x, y, z]` triple into a point.
#[inline]
#[must_use]
pub fn point(xyz: [Real; 3]) -> Point3 {
    Point3::new(xyz[0], xyz[1], xyz[2])
}

/// Converts a `[x, y, z]` triple into a vector.
#[inline]
#[must_use]
pub fn vector(xyz: [Real; 3]) -> Vector3 {
    Vector3::new(xyz[0], xyz[1], xyz[2])
}

/// Builds a rigid pose from a row-major 4x4 homogeneous matrix.
///
/// The matrix must be finite, its last row `0 0 0 1`, and its 3x3 block a rotation (orthonormal
/// within `tolerance`, determinant +1); otherwise `None`. The rotation is re-orthonormalised so
/// that round-off in the input does not leak a scale into distances.
#[must_use]
pub fn pose_from_matrix(m: &[Real; 16], tolerance: Real) -> Option<Pose> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let last_row_ok = m[12].abs() <= tolerance
        && m[13].abs() <= tolerance
        && m[14].abs() <= tolerance
        && (m[15] - 1.0).abs() <= tolerance;
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let orthonormal = (r.transpose() * r - Matrix3::identity()).amax() <= tolerance;
    if !last_row_ok || !orthonormal || r.determinant() <= 0.0 {
        return None;
    }
    let rotation = nalgebra::UnitQuaternion::from_matrix(&r);
    let translation = nalgebra::Translation3::new(m[3], m[7], m[11]);
    Some(Pose::from_parts(translation, rotation))
}
