//! Closest point and signed distance.
//!
//! # Sign
//! Negative inside, positive outside. Two ways to decide inside:
//! - [`SignMode::PseudoNormal`] (default): the angle-weighted pseudo-normal of the closest
//!   feature (Bærentzen & Aanæs 2005). Exact and cheap on closed, consistently oriented meshes.
//! - [`SignMode::Winding`]: the generalized winding number, inside where it exceeds 1/2. Robust
//!   on meshes with holes, overlapping parts or a few flipped faces.
//!
//! The distance itself is always the exact unsigned distance to the closest triangle.

use crate::math::{Point3, Real, Vector3};
use crate::mesh::Mesh;
use crate::triangle::{closest_point, Feature};

/// How the inside of a mesh is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SignMode {
    /// Angle-weighted pseudo-normal of the closest feature.
    #[default]
    PseudoNormal,
    /// Generalized winding number > 1/2 (fast far-field approximation).
    Winding,
}

/// The closest point of a mesh to a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint {
    /// The closest point on the surface.
    pub point: Point3,
    /// The face it lies on (an index into [`Mesh::faces`]).
    pub face: u32,
    /// The feature of that face it lies on.
    pub feature: Feature,
    /// Squared distance from the query.
    pub squared_distance: Real,
}

/// Signed distance of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedDistance {
    /// Signed distance, negative inside. `±inf` when the surface is farther than the query's
    /// `max_distance` (the sign is still known: it comes from the winding number).
    pub distance: Real,
    /// The closest surface point, or `None` beyond `max_distance`.
    pub closest: Option<ClosestPoint>,
    /// Unit pseudo-normal of the closest feature (face, edge or vertex normal), pointing out.
    pub normal: Vector3,
}

impl Mesh {
    /// The closest surface point to `p`, if one lies within `max_distance`.
    #[must_use]
    pub fn closest_point(&self, p: &Point3, max_distance: Real) -> Option<ClosestPoint> {
        self.closest_point_where(p, max_distance, |_| true)
    }

    /// The closest point to `p` among the faces that `accept`, within `max_distance`.
    pub(crate) fn closest_point_where(
        &self,
        p: &Point3,
        max_distance: Real,
        accept: impl Fn(u32) -> bool,
    ) -> Option<ClosestPoint> {
        let max_cost = if max_distance.is_finite() {
            max_distance * max_distance
        } else {
            Real::MAX
        };
        let bvh = &self.bvh;
        bvh.nearest(p, max_cost, |slot| {
            let face = bvh.faces[slot];
            if !accept(face) {
                return None;
            }
            let [a, b, c] = &bvh.triangles[slot];
            let (point, feature) = closest_point(p, a, b, c);
            let squared_distance = (point - p).norm_squared();
            Some((
                squared_distance,
                ClosestPoint {
                    point,
                    face,
                    feature,
                    squared_distance,
                },
            ))
        })
        .map(|(_, c)| c)
    }

    /// Unit pseudo-normal of a face feature.
    #[inline]
    #[must_use]
    pub fn feature_normal(&self, face: u32, feature: Feature) -> Vector3 {
        match feature {
            Feature::Face => self.face_normals()[face as usize],
            Feature::Edge(i) => self.edge_normal(face, i),
            Feature::Vertex(i) => {
                self.vertex_normals()[self.faces()[face as usize][i as usize] as usize]
            }
        }
    }

    /// Whether `p` is inside by the generalized winding number (> 1/2).
    #[must_use]
    pub fn contains_by_winding(&self, p: &Point3) -> bool {
        self.aabb().contains_local_point(p) && self.winding_number(p) > 0.5
    }

    /// Generalized winding number at `p` (fast far-field approximation). The first call
    /// builds the winding-number tree.
    #[must_use]
    pub fn winding_number(&self, p: &Point3) -> Real {
        self.winding_tree().winding_number(&self.bvh, p)
    }

    /// The exact generalized winding number at `p`: every triangle's solid angle summed
    /// (`O(n)` per point; for tests of the fast one).
    #[must_use]
    pub fn winding_number_exact(&self, p: &Point3) -> Real {
        self.bvh
            .triangles
            .iter()
            .map(|[a, b, c]| crate::triangle::solid_angle(p, a, b, c))
            .sum::<Real>()
            * crate::math::INV_FOUR_PI
    }

    /// Signed distance of `p` (negative inside), its closest point and the normal there.
    ///
    /// Beyond `max_distance` (use `inf` for no limit) the closest point is not searched for:
    /// the distance is `±inf`, with the sign from the winding number in either mode.
    #[must_use]
    pub fn signed_distance(
        &self,
        p: &Point3,
        mode: SignMode,
        max_distance: Real,
    ) -> SignedDistance {
        let Some(closest) = self.closest_point(p, max_distance) else {
            let inside = self.contains_by_winding(p);
            return SignedDistance {
                distance: if inside {
                    Real::NEG_INFINITY
                } else {
                    Real::INFINITY
                },
                closest: None,
                normal: Vector3::repeat(Real::NAN),
            };
        };
        let normal = self.feature_normal(closest.face, closest.feature);
        let inside = match mode {
            SignMode::PseudoNormal => (p - closest.point).dot(&normal) < 0.0,
            SignMode::Winding => self.winding_number(p) > 0.5,
        };
        let unsigned = closest.squared_distance.sqrt();
        SignedDistance {
            distance: if inside { -unsigned } else { unsigned },
            closest: Some(closest),
            normal,
        }
    }
}
