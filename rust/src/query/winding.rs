//! Generalized winding number (Jacobson et al. 2013), evaluated fast with the far-field
//! expansion of Barill et al. 2018 ("Fast Winding Numbers for Soups and Clouds").
//!
//! The expansion lives on the nodes of the mesh's BVH (`bvh.rs`): each node gets the
//! area-weighted centre of its triangles, the exact radius of the ball around that centre
//! holding them, and the order-0, 1 and 2 moments of the normal field (the paper's order-2
//! Taylor expansion of the Green's function gradient), folded into the 23 numbers the
//! expansion actually reads. A node farther than `BETA` radii from the query is replaced by its
//! expansion; nearer nodes recurse, and leaves (at most four triangles) sum the exact solid
//! angles. The traversal reads 32 bytes per visited node (centre and reach); the expansion's
//! 184 only for the nodes it accepts.
//!
//! The tree is built on the first winding query (or [`Mesh::prepare_winding`]), in
//! `O(n log n)`: the moments are shifted up from the children, only the radius looks at every
//! triangle under a node.

use std::time::Instant;

use crate::bvh::{Bvh, MAX_DEPTH};
use crate::math::{Matrix3, Point3, Real, Vector3, INV_FOUR_PI};
use crate::parallel::{install, join};
use crate::triangle::solid_angle;
#[cfg(doc)]
use crate::Mesh;

/// Accuracy parameter of the far-field test: a node is replaced by its expansion when the
/// query is farther than `BETA` times its radius. Barill et al. and libigl use 2; with leaves
/// of 4 triangles (libigl's tree is coarser) more small nodes are accepted near the query, and
/// 2 measured up to twice the error of the engine's former tree (leaves of 8) on the open
/// fixture meshes. 2.5 brings the worst and 99th-percentile errors below that tree's on every
/// benchmark mesh, and the query is still faster (bench/RESULTS.md, open scans).
const BETA: Real = 2.5;

/// What the traversal reads at every node it visits: the centre and `(BETA * radius)^2`.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Reach {
    centre: [Real; 3],
    far_squared: Real,
}

/// The far-field expansion of one node about its centre, pre-scaled so that, with
/// `r = centre - q` and `d = |r|`, the solid angle is
/// `(r . n + t) / d^3 - (r^T S r + r . v) / d^5 + C(r) / d^7`.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Expansion {
    /// Order 0: sum of area times unit normal.
    n: [Real; 3],
    /// Order 1: trace of the first moment `M1 = sum of area * (centroid - centre) (x) normal`.
    t: Real,
    /// Order 1: `3 * sym(M1)` as (xx, yy, zz, xy, xz, yz), off-diagonal terms doubled.
    s: [Real; 6],
    /// Order 2: `1.5 * (2 A + B)`, `A_i = sum_k M2_ikk`, `B_k = sum_i M2_iik`.
    v: [Real; 3],
    /// Order 2: `7.5 * M2` contracted with `r (x) r (x) r`, as the coefficients of the ten
    /// cubic monomials xxx, yyy, zzz, xxy, xxz, yyx, yyz, zzx, zzy, xyz.
    c: [Real; 10],
}

/// The far-field tree over a mesh's BVH.
#[derive(Debug, Clone)]
pub struct WindingTree {
    reach: Vec<Reach>,
    expansions: Vec<Expansion>,
    /// Seconds the build took.
    pub(crate) build_seconds: f64,
}

/// Moments of a subtree about a given centre, while building. `m2[p][k]` is the second moment
/// component `p` (xx, yy, zz, xy, xz, yz) times the normal component `k`.
#[derive(Clone, Copy)]
struct Moments {
    area: Real,
    /// Sum of area times centroid.
    weighted_centroid: Vector3,
    n: Vector3,
    m1: Matrix3,
    m2: [[Real; 3]; 6],
}

/// The symmetric index pairs of `Moments::m2`.
const PAIRS: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

impl WindingTree {
    /// Builds the expansions for every node of `bvh` (big subtrees in parallel).
    pub(crate) fn build(bvh: &Bvh) -> Self {
        let start = Instant::now();
        let n = bvh.nodes.len();
        let mut reach = vec![
            Reach {
                centre: [0.0; 3],
                far_squared: 0.0,
            };
            n
        ];
        let mut expansions = vec![
            Expansion {
                n: [0.0; 3],
                t: 0.0,
                s: [0.0; 6],
                v: [0.0; 3],
                c: [0.0; 10],
            };
            n
        ];
        let out = Out {
            reach: &mut reach,
            expansions: &mut expansions,
        };
        let _ = if n > PARALLEL_NODES {
            install(n, || build_node(bvh, 0, out, 0))
        } else {
            build_node(bvh, 0, out, 0)
        };
        Self {
            reach,
            expansions,
            build_seconds: start.elapsed().as_secs_f64(),
        }
    }

    /// Heap bytes held.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.reach.capacity() * std::mem::size_of::<Reach>()
            + self.expansions.capacity() * std::mem::size_of::<Expansion>()
    }

    /// Generalized winding number of the surface of `bvh` around `q`: 1 inside a closed
    /// outward-oriented mesh, 0 outside, smooth in between across holes.
    #[must_use]
    pub(crate) fn winding_number(&self, bvh: &Bvh, q: &Point3) -> Real {
        let mut total = 0.0;
        let mut stack = [0u32; MAX_DEPTH + 2];
        let mut depth = 1;
        while depth > 0 {
            depth -= 1;
            let id = stack[depth];
            let reach = &self.reach[id as usize];
            let r = Vector3::new(
                reach.centre[0] - q.x,
                reach.centre[1] - q.y,
                reach.centre[2] - q.z,
            );
            let d2 = r.norm_squared();
            if d2 > reach.far_squared {
                total += self.expansions[id as usize].solid_angle(&r, d2);
                continue;
            }
            let node = &bvh.nodes[id as usize];
            if let Some(slots) = node.leaf() {
                for [a, b, c] in &bvh.triangles[slots] {
                    total += solid_angle(q, a, b, c);
                }
            } else {
                let (a, b) = node.children(id);
                stack[depth] = b;
                stack[depth + 1] = a;
                depth += 2;
            }
        }
        total * INV_FOUR_PI
    }
}

/// The expansions of the nodes of one subtree (depth-first, so contiguous), its root first.
struct Out<'a> {
    reach: &'a mut [Reach],
    expansions: &'a mut [Expansion],
}

/// Subtrees of more nodes than this fill their two halves in parallel.
const PARALLEL_NODES: usize = 1 << 14;

/// Fills node `id` and its subtree into `out`; returns the subtree's moments about its centre,
/// that centre and its slot range.
fn build_node(bvh: &Bvh, id: u32, out: Out<'_>, depth: usize) -> (Moments, Point3, usize, usize) {
    debug_assert!(depth <= MAX_DEPTH);
    let node = &bvh.nodes[id as usize];
    let Out { reach, expansions } = out;
    let (own_reach, reach) = reach.split_at_mut(1);
    let (own_expansion, expansions) = expansions.split_at_mut(1);
    let (moments, centre, start, end) = if let Some(slots) = node.leaf() {
        let triangles = &bvh.triangles[slots.clone()];
        let centre = area_weighted_centre(triangles);
        (
            leaf_moments(triangles, &centre),
            centre,
            slots.start,
            slots.end,
        )
    } else {
        let (a, b) = node.children(id);
        let split = (b - a) as usize;
        let parallel = reach.len() > PARALLEL_NODES;
        let (low_reach, high_reach) = reach.split_at_mut(split);
        let (low_expansions, high_expansions) = expansions.split_at_mut(split);
        let low = Out {
            reach: low_reach,
            expansions: low_expansions,
        };
        let high = Out {
            reach: high_reach,
            expansions: high_expansions,
        };
        let ((ma, ca, start, _), (mb, cb, _, end)) = if parallel {
            join(
                || build_node(bvh, a, low, depth + 1),
                || build_node(bvh, b, high, depth + 1),
            )
        } else {
            (
                build_node(bvh, a, low, depth + 1),
                build_node(bvh, b, high, depth + 1),
            )
        };
        let area = ma.area + mb.area;
        let weighted = ma.weighted_centroid + mb.weighted_centroid;
        let centre = if area > 0.0 {
            Point3::from(weighted / area)
        } else {
            Point3::from((ca.coords + cb.coords) * 0.5)
        };
        let mut sum = shifted(&ma, &(ca - centre));
        let other = shifted(&mb, &(cb - centre));
        sum.area = area;
        sum.weighted_centroid = weighted;
        sum.n += other.n;
        sum.m1 += other.m1;
        for (p, q) in sum.m2.iter_mut().zip(&other.m2) {
            for k in 0..3 {
                p[k] += q[k];
            }
        }
        (sum, centre, start, end)
    };
    // The actual extent: the farthest corner of the node's triangles from its centre.
    let radius_squared = bvh.triangles[start..end]
        .iter()
        .flatten()
        .map(|p| (p - centre).norm_squared())
        .fold(0.0, Real::max);
    own_reach[0] = Reach {
        centre: centre.coords.into(),
        far_squared: BETA * BETA * radius_squared,
    };
    own_expansion[0] = Expansion::of(&moments);
    (moments, centre, start, end)
}

/// The area-weighted centre of some triangles (their plain mean if they have no area).
fn area_weighted_centre(triangles: &[[Point3; 3]]) -> Point3 {
    let mut area = 0.0;
    let mut weighted = Vector3::zeros();
    let mut plain = Vector3::zeros();
    for [a, b, c] in triangles {
        let centroid = (a.coords + b.coords + c.coords) / 3.0;
        let w = 0.5 * (b - a).cross(&(c - a)).norm();
        area += w;
        weighted += centroid * w;
        plain += centroid;
    }
    if area > 0.0 {
        Point3::from(weighted / area)
    } else {
        Point3::from(plain / triangles.len() as Real)
    }
}

/// The moments of a leaf's triangles about `centre`.
fn leaf_moments(triangles: &[[Point3; 3]], centre: &Point3) -> Moments {
    let mut m = Moments {
        area: 0.0,
        weighted_centroid: Vector3::zeros(),
        n: Vector3::zeros(),
        m1: Matrix3::zeros(),
        m2: [[0.0; 3]; 6],
    };
    for [a, b, c] in triangles {
        let area_normal = 0.5 * (b - a).cross(&(c - a));
        let area = area_normal.norm();
        if area == 0.0 {
            continue;
        }
        let normal = area_normal / area;
        let g = (a.coords + b.coords + c.coords) / 3.0;
        let offset = g - centre.coords;
        m.area += area;
        m.weighted_centroid += g * area;
        m.n += area_normal;
        m.m1 += offset * area_normal.transpose();
        // Second moment of the triangle about `centre`: about its centroid (area/12 times the
        // sum of the corner outer products), shifted by the parallel-axis term.
        let mut second = offset * offset.transpose() * area;
        for p in [a, b, c] {
            let e = p.coords - g;
            second += e * e.transpose() * (area / 12.0);
        }
        for (row, &(i, j)) in m.m2.iter_mut().zip(&PAIRS) {
            for k in 0..3 {
                row[k] += second[(i, j)] * normal[k];
            }
        }
    }
    m
}

/// `m` about a centre moved by `-delta` (`delta` = old centre - new centre).
fn shifted(m: &Moments, delta: &Vector3) -> Moments {
    let mut out = *m;
    out.m1 += delta * m.n.transpose();
    for (row, &(i, j)) in out.m2.iter_mut().zip(&PAIRS) {
        for (k, x) in row.iter_mut().enumerate() {
            *x += delta[i] * m.m1[(j, k)] + delta[j] * m.m1[(i, k)] + delta[i] * delta[j] * m.n[k];
        }
    }
    out
}

impl Expansion {
    /// Folds the moments into the numbers the far field reads.
    fn of(m: &Moments) -> Self {
        let m1 = &m.m1;
        // m2(i, j, k), symmetric in i and j.
        let m2 = |i: usize, j: usize, k: usize| -> Real {
            let pair = match (i.min(j), i.max(j)) {
                (0, 0) => 0,
                (1, 1) => 1,
                (2, 2) => 2,
                (0, 1) => 3,
                (0, 2) => 4,
                _ => 5,
            };
            m.m2[pair][k]
        };
        let mut v = [0.0; 3];
        for (i, vi) in v.iter_mut().enumerate() {
            let a: Real = (0..3).map(|k| m2(i, k, k)).sum();
            let b: Real = (0..3).map(|j| m2(j, j, i)).sum();
            *vi = 1.5 * (2.0 * a + b);
        }
        // A cubic monomial's coefficient sums M2 over the distinct orderings of its axes:
        // iii once; iij as iij, iji and jii; xyz in all six orders.
        let cube = |i: usize| 7.5 * m2(i, i, i);
        let square_times = |i: usize, j: usize| 7.5 * (m2(i, i, j) + 2.0 * m2(i, j, i));
        let xyz = 15.0 * (m2(0, 1, 2) + m2(0, 2, 1) + m2(1, 2, 0));
        Self {
            n: m.n.into(),
            t: m1.trace(),
            s: [
                3.0 * m1[(0, 0)],
                3.0 * m1[(1, 1)],
                3.0 * m1[(2, 2)],
                3.0 * (m1[(0, 1)] + m1[(1, 0)]),
                3.0 * (m1[(0, 2)] + m1[(2, 0)]),
                3.0 * (m1[(1, 2)] + m1[(2, 1)]),
            ],
            v,
            c: [
                cube(0),
                cube(1),
                cube(2),
                square_times(0, 1),
                square_times(0, 2),
                square_times(1, 0),
                square_times(1, 2),
                square_times(2, 0),
                square_times(2, 1),
                xyz,
            ],
        }
    }

    /// The node's solid angle seen from a point at `centre - r`, `d2 = |r|^2`: the Taylor
    /// expansion of the flux of `G(x) = (x - q) / |x - q|^3` about the centre.
    #[inline]
    fn solid_angle(&self, r: &Vector3, d2: Real) -> Real {
        let (x, y, z) = (r.x, r.y, r.z);
        let inv_d2 = 1.0 / d2;
        let inv_d3 = inv_d2 / d2.sqrt();
        let inv_d5 = inv_d3 * inv_d2;
        let inv_d7 = inv_d5 * inv_d2;
        let [nx, ny, nz] = self.n;
        let order0_1 = x * nx + y * ny + z * nz + self.t;
        let s = &self.s;
        let v = &self.v;
        let quadratic = s[0] * x * x
            + s[1] * y * y
            + s[2] * z * z
            + s[3] * x * y
            + s[4] * x * z
            + s[5] * y * z
            + v[0] * x
            + v[1] * y
            + v[2] * z;
        let c = &self.c;
        let cubic = x * (c[0] * x * x + c[3] * x * y + c[4] * x * z + c[9] * y * z)
            + y * (c[1] * y * y + c[5] * x * y + c[6] * y * z)
            + z * (c[2] * z * z + c[7] * x * z + c[8] * y * z);
        order0_1 * inv_d3 - quadratic * inv_d5 + cubic * inv_d7
    }
}
