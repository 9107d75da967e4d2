//! Contact projection: matching a predicted contact (position + normal) onto a surface.
//!
//! The planner predicts where a fingertip touches an object as a position and a surface
//! normal. Two ways to turn that into a real target on the mesh:
//! - [`Mesh::project_contact`]: the surface point nearest the position among the faces whose
//!   normal lies within an angle of the predicted one.
//! - [`Mesh::contact_patch`]: the form used by the paper's released code. The vertices whose
//!   normal lies within the angle are split into edge-connected patches, and the patch holding
//!   the accepted vertex nearest the position is returned.

use std::collections::VecDeque;

use crate::math::{Point3, Real, Vector3};
use crate::mesh::Mesh;

/// A contact matched onto the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactProjection {
    /// The matched surface point.
    pub point: Point3,
    /// The unit normal of the face it lies on.
    pub normal: Vector3,
    /// That face (an index into [`Mesh::faces`]).
    pub face: u32,
    /// Distance from the predicted position to `point`.
    pub distance: Real,
}

/// A connected patch of vertices whose normals agree with a predicted one.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPatch {
    /// The patch's vertices (indices into [`Mesh::vertices`]), nearest-first from `nearest`
    /// in breadth-first order.
    pub vertices: Vec<u32>,
    /// The accepted vertex nearest the predicted position (the first of `vertices`).
    pub nearest: u32,
}

impl Mesh {
    /// The surface point nearest `p` among faces whose unit normal `m` has `m . n >= cos_max`.
    ///
    /// `n` must be a unit vector. `None` when no face is within the angle.
    #[must_use]
    pub fn project_contact(
        &self,
        p: &Point3,
        n: &Vector3,
        cos_max: Real,
    ) -> Option<ContactProjection> {
        let normals = self.face_normals();
        self.closest_point_where(p, Real::INFINITY, |f| normals[f as usize].dot(n) >= cos_max)
            .map(|c| ContactProjection {
                point: c.point,
                normal: normals[c.face as usize],
                face: c.face,
                distance: c.squared_distance.sqrt(),
            })
    }

    /// The edge-connected patch of vertices whose unit normal `m` has `m . n >= cos_max`
    /// that holds the accepted vertex nearest `p`. `None` when no vertex is within the angle.
    #[must_use]
    pub fn contact_patch(&self, p: &Point3, n: &Vector3, cos_max: Real) -> Option<ContactPatch> {
        let normals = self.vertex_normals();
        let accepted = |v: u32| normals[v as usize].dot(n) >= cos_max;
        let nearest = (0..self.vertices().len() as u32)
            .filter(|&v| accepted(v))
            .min_by(|&a, &b| {
                let da = (self.vertices()[a as usize] - p).norm_squared();
                let db = (self.vertices()[b as usize] - p).norm_squared();
                da.total_cmp(&db).then(a.cmp(&b))
            })?;
        let mut seen = vec![false; self.vertices().len()];
        let mut queue = VecDeque::from([nearest]);
        seen[nearest as usize] = true;
        let mut vertices = Vec::new();
        while let Some(v) = queue.pop_front() {
            vertices.push(v);
            for &w in self.neighbours(v) {
                if !seen[w as usize] && accepted(w) {
                    seen[w as usize] = true;
                    queue.push_back(w);
                }
            }
        }
        Some(ContactPatch { vertices, nearest })
    }
}
