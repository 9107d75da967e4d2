//! Per-frame hand-object kernels: penetration, contacts and torque about an axis.
//!
//! A hand vertex sequence `(T, V)` (world frame) is tested against one part mesh that moves
//! with a rigid pose per frame. Everything is computed in the part's frame, where the mesh
//! lives; contact points and normals are returned in the world frame. The scorer builds the
//! paper's Pen / Mov / Art metrics on these.

use parry3d_f64::bounding_volume::BoundingVolume;

use crate::error::{try_filled, GeomError};
use crate::math::{Point3, Pose, Real, Vector3};
use crate::mesh::Mesh;
use crate::parallel::map_indices;
use crate::query::sdf::SignMode;

/// Thresholds of the kernels (metres). No defaults here: the caller passes every value (the
/// Python wrapper passes the named constants of `cams/constants.py`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandPartParams {
    /// A vertex deeper than this inside the part counts as penetrating (paper: 5 mm).
    pub penetration_depth: Real,
    /// A vertex inside the part or closer than this to its surface is in contact (paper: 2 mm).
    pub contact_distance: Real,
    /// How inside is decided.
    pub sign: SignMode,
}

/// A directed axis in the part's frame (for a revolute joint: its hinge).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// A point on the axis.
    pub origin: Point3,
    /// Unit direction.
    pub direction: Vector3,
}

/// What the kernels found, frame by frame. Per-vertex arrays are flat, frame-major `(T * V)`.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPartFrames {
    /// Frames `T`.
    pub frames: usize,
    /// Hand vertices per frame `V`.
    pub vertices: usize,
    /// How deep each vertex is inside the part (0 outside), metres.
    pub depth: Vec<Real>,
    /// Per frame: share of vertices deeper than `penetration_depth`.
    pub penetrating_share: Vec<Real>,
    /// Per frame: the largest depth (0 when nothing is inside), metres.
    pub max_depth: Vec<Real>,
    /// Whether each vertex is in contact (inside, or within `contact_distance` of the surface).
    pub contact: Vec<bool>,
    /// Closest surface point of each contact vertex, world frame (zero where no contact).
    pub contact_points: Vec<Point3>,
    /// Outward unit normal there, world frame (zero where no contact).
    pub contact_normals: Vec<Vector3>,
    /// Torque about the axis of a unit push along the inward normal at each contact (zero where
    /// no contact); empty when no axis was given.
    pub torque: Vec<Real>,
}

/// Runs the kernels for a hand sequence against one moving part.
///
/// `hand` holds `frames * vertices` world points, frame-major; `poses[t]` maps the part's frame
/// to the world at frame `t`; `axis`, when given, is in the part's frame.
///
/// # Errors
/// [`GeomError::LengthMismatch`] when `hand` and `poses` disagree, [`GeomError::NonFiniteInput`]
/// for NaN or inf points, [`GeomError::BadParameter`] for negative thresholds,
/// [`GeomError::OutOfMemory`] when the per-vertex results do not fit in memory.
pub fn hand_part_frames(
    mesh: &Mesh,
    hand: &[[Real; 3]],
    vertices: usize,
    poses: &[Pose],
    axis: Option<&Axis>,
    params: &HandPartParams,
) -> Result<HandPartFrames, GeomError> {
    let frames = poses.len();
    if hand.len() != frames * vertices {
        return Err(GeomError::LengthMismatch {
            name: "hand vertices",
            expected: frames * vertices,
            actual: hand.len(),
        });
    }
    crate::error::check_finite_rows("hand vertices", hand)?;
    for (name, value) in [
        ("penetration_depth", params.penetration_depth),
        ("contact_distance", params.contact_distance),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(GeomError::BadParameter {
                name,
                expected: "a finite distance >= 0",
                value,
            });
        }
    }
    let n = hand.len();
    let mut out = HandPartFrames {
        frames,
        vertices,
        depth: try_filled("the depths", n, 0.0)?,
        penetrating_share: try_filled("the penetrating shares", frames, 0.0)?,
        max_depth: try_filled("the maximum depths", frames, 0.0)?,
        contact: try_filled("the contacts", n, false)?,
        contact_points: try_filled("the contact points", n, Point3::origin())?,
        contact_normals: try_filled("the contact normals", n, Vector3::zeros())?,
        torque: try_filled("the torques", if axis.is_some() { n } else { 0 }, 0.0)?,
    };
    let reach = mesh.aabb().loosened(params.contact_distance);
    let per_vertex = map_indices(hand.len(), |i| {
        let pose = &poses[i / vertices.max(1)];
        let local = pose.inverse_transform_point(&crate::math::point(hand[i]));
        if !reach.contains_local_point(&local) {
            return None;
        }
        let sd = mesh.signed_distance(&local, params.sign, Real::INFINITY);
        let closest = sd.closest?;
        (sd.distance <= params.contact_distance).then_some((sd.distance, closest.point, sd.normal))
    })?;
    for (i, hit) in per_vertex.into_iter().enumerate() {
        let Some((distance, local_point, local_normal)) = hit else {
            continue;
        };
        let t = i / vertices;
        let depth = (-distance).max(0.0);
        out.depth[i] = depth;
        out.max_depth[t] = out.max_depth[t].max(depth);
        if depth > params.penetration_depth {
            out.penetrating_share[t] += 1.0;
        }
        out.contact[i] = true;
        out.contact_points[i] = poses[t] * local_point;
        out.contact_normals[i] = poses[t] * local_normal;
        if let Some(axis) = axis {
            out.torque[i] = (local_point - axis.origin)
                .cross(&(-local_normal))
                .dot(&axis.direction);
        }
    }
    if vertices > 0 {
        for share in &mut out.penetrating_share {
            *share /= vertices as Real;
        }
    }
    Ok(out)
}
