//! The CAMS geometry engine: signed distance, contact projection and per-frame hand-object
//! metrics on triangle meshes, in `f64`, batched over a rayon pool.
//!
//! - [`Mesh`] validates and indexes a triangle mesh once ([`mesh`]).
//! - [`query`] asks things of one point: closest point, signed distance (negative inside),
//!   winding number, contact projection and contact patches.
//! - [`batch`] runs those queries over arrays of points in parallel.
//! - [`metrics`] runs the per-frame penetration, contact and torque kernels over a hand
//!   vertex sequence against a moving part.
//!
//! Everything but parry's bounding-box type is this crate's: the BVH (Morton top levels over SAH
//! treelets, `f32` boxes, the triangles in leaf order), the point-triangle kernels,
//! pseudo-normals, the lazily built winding-number expansion on the BVH's nodes, and the
//! metrics. With the `python` feature the crate is also the extension module `cams._geom`.
#![warn(missing_docs)]
#![deny(unused_results)]

pub mod batch;
mod bvh;
pub mod error;
pub mod math;
pub mod mesh;
pub mod metrics;
pub mod nnls;
pub mod parallel;
pub mod query;
pub mod triangle;

#[cfg(feature = "python")]
mod python;

pub use error::GeomError;
pub use mesh::Mesh;
pub use query::sdf::{SignMode, SignedDistance};
