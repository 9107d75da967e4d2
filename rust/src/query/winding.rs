//! Generalized winding number (Jacobson et al. 2013), evaluated fast with the far-field
//! expansion of Barill et al. 2018 ("Fast Winding Numbers for Soups and Clouds").
//!
//! parry's BVH has no room for per-node data, so the expansion lives in a small tree of its own:
//! each node stores the area-weighted centre of its triangles, the radius of a ball around it
//! holding them, and the order-0, 1 and 2 moments of the normal field (the paper's order-2
//! Taylor expansion of the Green's function gradient). A node farther than
//! `BETA` radii from the query is replaced by its expansion; nearer nodes recurse, and leaves
//! sum the exact solid angles.

use crate::math::{Matrix3, Point3, Real, Vector3, INV_FOUR_PI};
use crate::triangle::solid_angle;

/// Accuracy parameter of the far-field test (Barill et al. use 2).
const BETA: Real = 2.0;
/// Triangles per leaf.
const LEAF_SIZE: usize = 8;

#[derive(Debug, Clone)]
struct Node {
    center: Point3,
    radius: Real,
    /// Sum over triangles of area * unit normal.
    order0: Vector3,
    /// Sum over triangles of area * (centroid - center) (x) unit normal.
    order1: Matrix3,
    /// `order2[k]`: sum over triangles of (integral of (x - center)(x - center)^T dA) times `n[k]`.
    order2: [Matrix3; 3],
    /// Leaf: `first..first + count` in `WindingTree::order`; inner: children `first`, `first+1`.
    first: u32,
    count: u32,
}

/// The far-field tree over a mesh's triangles.
#[derive(Debug, Clone)]
pub struct WindingTree {
    nodes: Vec<Node>,
    /// Triangle corners, in leaf order.
    triangles: Vec<[Point3; 3]>,
}

struct Item {
    corners: [Point3; 3],
    centroid: Point3,
    /// Area times unit normal (half the cross product).
    area_normal: Vector3,
}

impl WindingTree {
    /// Builds the tree (median splits along the widest axis of the centroids).
    pub(crate) fn build(vertices: &[Point3], faces: &[[u32; 3]]) -> Self {
        let mut items: Vec<Item> = faces
            .iter()
            .map(|f| {
                let corners = f.map(|i| vertices[i as usize]);
                let [a, b, c] = corners;
                Item {
                    corners,
                    centroid: Point3::from((a.coords + b.coords + c.coords) / 3.0),
                    area_normal: 0.5 * (b - a).cross(&(c - a)),
                }
            })
            .collect();
        let mut tree = Self {
            nodes: Vec::with_capacity(2 * faces.len() / LEAF_SIZE + 1),
            triangles: Vec::with_capacity(faces.len()),
        };
        tree.nodes.push(Node::empty());
        tree.build_node(0, &mut items);
        tree
    }

    fn build_node(&mut self, node: usize, items: &mut [Item]) {
        let area: Real = items.iter().map(|t| t.area_normal.norm()).sum();
        let center = if area > 0.0 {
            Point3::from(
                items
                    .iter()
                    .map(|t| t.centroid.coords * t.area_normal.norm())
                    .sum::<Vector3>()
                    / area,
            )
        } else {
            Point3::from(
                items.iter().map(|t| t.centroid.coords).sum::<Vector3>() / items.len() as Real,
            )
        };
        let radius = items
            .iter()
            .flat_map(|t| t.corners.iter())
            .map(|p| (p - center).norm())
            .fold(0.0, Real::max);
        let order0 = items.iter().map(|t| t.area_normal).sum();
        let order1 = items
            .iter()
            .map(|t| (t.centroid - center) * t.area_normal.transpose())
            .sum();
        let mut order2 = [Matrix3::zeros(); 3];
        for t in items.iter() {
            let area = t.area_normal.norm();
            if area == 0.0 {
                continue;
            }
            let g = t.centroid.coords;
            // Second moment of the triangle about `center`: about its centroid (area/12 times
            // the sum of the corner outer products), shifted by the parallel-axis term.
            let mut moment = (t.centroid - center) * (t.centroid - center).transpose() * area;
            for p in &t.corners {
                let e = p.coords - g;
                moment += e * e.transpose() * (area / 12.0);
            }
            let n = t.area_normal / area;
            for (k, m) in order2.iter_mut().enumerate() {
                *m += moment * n[k];
            }
        }
        self.nodes[node] = Node {
            center,
            radius,
            order0,
            order1,
            order2,
            first: 0,
            count: 0,
        };
        if items.len() <= LEAF_SIZE {
            self.nodes[node].first = self.triangles.len() as u32;
            self.nodes[node].count = items.len() as u32;
            self.triangles.extend(items.iter().map(|t| t.corners));
            return;
        }
        let (lo, hi) = items.iter().fold(
            (Vector3::repeat(Real::MAX), Vector3::repeat(Real::MIN)),
            |(lo, hi), t| (lo.inf(&t.centroid.coords), hi.sup(&t.centroid.coords)),
        );
        let axis = (hi - lo).imax();
        let mid = items.len() / 2;
        let _ =
            items.select_nth_unstable_by(mid, |x, y| x.centroid[axis].total_cmp(&y.centroid[axis]));
        let left = self.nodes.len();
        self.nodes.push(Node::empty());
        self.nodes.push(Node::empty());
        self.nodes[node].first = left as u32;
        let (low_items, high_items) = items.split_at_mut(mid);
        self.build_node(left, low_items);
        self.build_node(left + 1, high_items);
    }

    /// Generalized winding number of the surface around `q`: 1 inside a closed outward-oriented
    /// mesh, 0 outside, smooth in between across holes.
    #[must_use]
    pub fn winding_number(&self, q: &Point3) -> Real {
        let mut total = 0.0;
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(id) = stack.pop() {
            let node = &self.nodes[id as usize];
            let r = node.center - q;
            let d2 = r.norm_squared();
            if d2 > (BETA * node.radius) * (BETA * node.radius) {
                total += node.far_field(&r, d2) * INV_FOUR_PI;
            } else if node.count > 0 {
                let start = node.first as usize;
                let end = start + node.count as usize;
                total += self.triangles[start..end]
                    .iter()
                    .map(|[a, b, c]| solid_angle(q, a, b, c))
                    .sum::<Real>()
                    * INV_FOUR_PI;
            } else {
                stack.push(node.first);
                stack.push(node.first + 1);
            }
        }
        total
    }

    /// The exact winding number (every solid angle summed), for tests of the expansion.
    #[must_use]
    pub fn winding_number_exact(&self, q: &Point3) -> Real {
        self.triangles
            .iter()
            .map(|[a, b, c]| solid_angle(q, a, b, c))
            .sum::<Real>()
            * INV_FOUR_PI
    }
}

impl Node {
    /// The node's solid angle (times 4 pi) seen from a point at `center - r`, `d2 = |r|^2`:
    /// the Taylor expansion of the flux of G(x) = (x - q) / |x - q|^3 about the centre.
    #[inline]
    fn far_field(&self, r: &Vector3, d2: Real) -> Real {
        let d = d2.sqrt();
        let inv_d3 = 1.0 / (d2 * d);
        let inv_d5 = inv_d3 / d2;
        let inv_d7 = inv_d5 / d2;
        let order0 = r.dot(&self.order0) * inv_d3;
        let order1 = self.order1.trace() * inv_d3 - 3.0 * r.dot(&(self.order1 * r)) * inv_d5;
        // Second derivatives of G contracted with the order-2 moments (symmetric in i, j).
        let mut a = 0.0; // sum_ij r_i M_ijj
        let mut b = 0.0; // sum_k r_k tr(M_k)
        let mut c = 0.0; // sum_k r_k r^T M_k r
        for (k, m) in self.order2.iter().enumerate() {
            a += m.column(k).dot(r);
            b += r[k] * m.trace();
            c += r[k] * r.dot(&(m * r));
        }
        let order2 = 0.5 * (-3.0 * (2.0 * a + b) * inv_d5 + 15.0 * c * inv_d7);
        order0 + order1 + order2
    }

    fn empty() -> Self {
        Self {
            center: Point3::origin(),
            radius: 0.0,
            order0: Vector3::zeros(),
            order1: Matrix3::zeros(),
            order2: [Matrix3::zeros(); 3],
            first: 0,
            count: 0,
        }
    }
}
