//! Point queries on a [`Mesh`](crate::Mesh): closest point and signed distance ([`sdf`]),
//! position-plus-normal contact projection and contact patches ([`contact`]), winding numbers
//! ([`winding`]).
//!
//! Every query works in the mesh's own frame. Signed distances are **negative inside**.

pub mod contact;
pub mod sdf;
pub mod winding;
