//! Batched queries: validate a whole batch once, then run it on the engine's thread pool.
//!
//! Results are struct-of-arrays, row `i` answering query `i`, so the bindings hand them to
//! numpy without reshuffling.

use crate::bvh::morton_code;
use crate::error::{check_finite_rows, try_collect, try_filled, try_with_capacity, GeomError};
use crate::math::{point, vector, Real, Vector3};
use crate::mesh::Mesh;
use crate::parallel::{for_each_in_order, map_indices};
use crate::query::sdf::SignMode;

/// Signed distances of a batch of points. Face `-1` and NaN rows mark points beyond
/// `max_distance`.
#[derive(Debug, Clone, PartialEq)]
pub struct SignedDistanceBatch {
    /// Signed distance, negative inside (`±inf` beyond `max_distance`).
    pub distance: Vec<Real>,
    /// Closest surface point.
    pub closest: Vec<[Real; 3]>,
    /// Face of the closest point (index into [`Mesh::faces`]), `-1` beyond `max_distance`.
    pub face: Vec<i64>,
    /// Unit outward pseudo-normal at the closest point.
    pub normal: Vec<[Real; 3]>,
}

/// Contact projections of a batch of (position, normal) queries. Face `-1` and NaN rows mark
/// queries with no face within the angle.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactBatch {
    /// The matched surface point.
    pub point: Vec<[Real; 3]>,
    /// The unit normal of its face.
    pub normal: Vec<[Real; 3]>,
    /// Its face (index into [`Mesh::faces`]), `-1` when none is within the angle.
    pub face: Vec<i64>,
    /// Distance from the query position to the matched point.
    pub distance: Vec<Real>,
}

const NAN3: [Real; 3] = [Real::NAN; 3];

/// Indices of `points` sorted along a Morton (Z-order) curve over their bounding box, so that
/// consecutive queries touch the same BVH nodes (a 1.5x speed-up on 100k random points).
///
/// 10 bits per axis (a 1024^3 grid) is plenty for locality; the 30-bit code and the 32-bit
/// index pack into one `u64`, so one integer sort does it, ties broken by index.
///
/// # Errors
/// [`GeomError::OutOfMemory`] when the ordering does not fit in memory.
pub fn spatial_order(points: &[[Real; 3]]) -> Result<Vec<u32>, GeomError> {
    let (lo, hi) = points
        .iter()
        .fold(([Real::MAX; 3], [Real::MIN; 3]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        });
    let extent = (0..3)
        .map(|k| hi[k] - lo[k])
        .fold(Real::MIN_POSITIVE, Real::max);
    let scale = 1023.0 / extent;
    let mut keyed = try_collect(
        "the spatial order",
        points.iter().enumerate().map(|(i, p)| {
            // In [0, 1023] since lo <= p <= lo + extent; the cast saturates regardless.
            #[allow(clippy::cast_sign_loss)]
            let q = [0, 1, 2].map(|k| ((p[k] - lo[k]) * scale) as u64);
            let code = morton_code(q);
            (code << 32) | i as u64
        }),
    )?;
    keyed.sort_unstable();
    try_collect("the spatial order", keyed.into_iter().map(|k| k as u32))
}

fn check_max_distance(max_distance: Real) -> Result<(), GeomError> {
    if max_distance.is_nan() || max_distance <= 0.0 {
        return Err(GeomError::BadParameter {
            name: "max_distance",
            expected: "a positive distance (or inf for no limit)",
            value: max_distance,
        });
    }
    Ok(())
}

/// The cosine of a cone half-angle given in degrees, checked to lie in `[0, 180]`.
///
/// # Errors
/// [`GeomError::BadParameter`] outside that range.
pub fn cos_of_angle_degrees(max_angle_degrees: Real) -> Result<Real, GeomError> {
    if !(0.0..=180.0).contains(&max_angle_degrees) {
        return Err(GeomError::BadParameter {
            name: "max_angle",
            expected: "an angle in degrees between 0 and 180",
            value: max_angle_degrees,
        });
    }
    Ok(max_angle_degrees.to_radians().cos())
}

/// Unit versions of a batch of directions.
///
/// # Errors
/// [`GeomError::NonFiniteInput`], [`GeomError::ZeroDirection`] or [`GeomError::OutOfMemory`].
pub fn unit_directions(name: &'static str, rows: &[[Real; 3]]) -> Result<Vec<Vector3>, GeomError> {
    check_finite_rows(name, rows)?;
    let mut out = try_with_capacity(name, rows.len())?;
    for (index, r) in rows.iter().enumerate() {
        let unit = vector(*r)
            .try_normalize(0.0)
            .filter(|n| n.iter().all(|x| x.is_finite()))
            .ok_or(GeomError::ZeroDirection { name, index })?;
        out.push(unit);
    }
    Ok(out)
}

impl Mesh {
    /// Signed distance (negative inside) of every point, on the engine's thread pool.
    ///
    /// # Errors
    /// [`GeomError::NonFiniteInput`] for a NaN or inf point, [`GeomError::BadParameter`] for a
    /// `max_distance` that is not positive, [`GeomError::OutOfMemory`] when the results do not
    /// fit in memory (checked before any query runs).
    pub fn signed_distance_batch(
        &self,
        points: &[[Real; 3]],
        mode: SignMode,
        max_distance: Real,
    ) -> Result<SignedDistanceBatch, GeomError> {
        check_finite_rows("points", points)?;
        check_max_distance(max_distance)?;
        let n = points.len();
        let mut out = SignedDistanceBatch {
            distance: try_filled("the distances", n, 0.0)?,
            closest: try_filled("the closest points", n, NAN3)?,
            face: try_filled("the faces", n, -1)?,
            normal: try_filled("the normals", n, NAN3)?,
        };
        for_each_in_order(
            &spatial_order(points)?,
            |i| self.signed_distance(&point(points[i]), mode, max_distance),
            |i, sd| {
                out.distance[i] = sd.distance;
                out.normal[i] = sd.normal.into();
                if let Some(c) = sd.closest {
                    out.closest[i] = c.point.into();
                    out.face[i] = i64::from(c.face);
                }
            },
        )?;
        Ok(out)
    }

    /// Winding number of every point (fast far-field approximation).
    ///
    /// # Errors
    /// [`GeomError::NonFiniteInput`] for a NaN or inf point, [`GeomError::OutOfMemory`].
    pub fn winding_number_batch(&self, points: &[[Real; 3]]) -> Result<Vec<Real>, GeomError> {
        check_finite_rows("points", points)?;
        map_indices(points.len(), |i| self.winding_number(&point(points[i])))
    }

    /// Contact projection of every (position, normal) query: the nearest surface point among
    /// faces whose normal is within `max_angle_degrees` of the query normal.
    ///
    /// # Errors
    /// [`GeomError::NonFiniteInput`], [`GeomError::ZeroDirection`],
    /// [`GeomError::LengthMismatch`], [`GeomError::BadParameter`] or
    /// [`GeomError::OutOfMemory`].
    pub fn project_contact_batch(
        &self,
        positions: &[[Real; 3]],
        normals: &[[Real; 3]],
        max_angle_degrees: Real,
    ) -> Result<ContactBatch, GeomError> {
        check_finite_rows("positions", positions)?;
        if normals.len() != positions.len() {
            return Err(GeomError::LengthMismatch {
                name: "normals",
                expected: positions.len(),
                actual: normals.len(),
            });
        }
        let normals = unit_directions("normals", normals)?;
        let cos_max = cos_of_angle_degrees(max_angle_degrees)?;
        let n = positions.len();
        let mut out = ContactBatch {
            point: try_with_capacity("the contact points", n)?,
            normal: try_with_capacity("the contact normals", n)?,
            face: try_with_capacity("the contact faces", n)?,
            distance: try_with_capacity("the contact distances", n)?,
        };
        let rows = map_indices(n, |i| {
            self.project_contact(&point(positions[i]), &normals[i], cos_max)
        })?;
        for row in rows {
            if let Some(c) = row {
                out.point.push(c.point.into());
                out.normal.push(c.normal.into());
                out.face.push(i64::from(c.face));
                out.distance.push(c.distance);
            } else {
                out.point.push(NAN3);
                out.normal.push(NAN3);
                out.face.push(-1);
                out.distance.push(Real::NAN);
            }
        }
        Ok(out)
    }
}
