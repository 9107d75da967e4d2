//! Point queries on a [`Mesh`](crate::Mesh): closest point and signed distance ([`sdf`]),
//! position-plus-normal contact projection and contact patches ([`contact`]), winding numbers
//! ([`winding`]).
//!
//! Every query works in the mesh's own frame. Signed distances are **negative inside**.

pub mod contact;
pub mod sdf;
pub mod winding;

use parry3d_f64::partitioning::BvhNode;

use crate::math::{Point3, Real};

/// Squared distance from `p` to a BVH node's box: the admissible lower bound that prunes the
/// best-first searches (squared, so no square root is taken per node).
#[inline]
pub(crate) fn squared_distance_to_node(node: &BvhNode, p: &Point3) -> Real {
    let (lo, hi) = (node.mins(), node.maxs());
    (0..3)
        .map(|i| {
            let d = (lo[i] - p[i]).max(p[i] - hi[i]).max(0.0);
            d * d
        })
        .sum()
}
