//! The bounding-volume hierarchy over a mesh's triangles: one tree for the closest-point
//! search and, with expansions attached to its nodes, for the fast winding number.
//!
//! A binary tree with leaves of at most [`LEAF_SIZE`] triangles. Small meshes are split by
//! the binned surface-area heuristic (SAH) all the way; big ones take their top levels from the
//! triangles' Morton order and SAH-build the treelets below ([`TREELET`]), so the build is
//! `O(n log n)` with a small constant; the per-face work around it runs on the engine's pool.
//!
//! Nodes are 32 bytes: a box in `f32`, rounded outwards so that it still holds its triangles
//! exactly, and two indices. They are stored depth-first, so a node's first child is the next
//! node. Each leaf's triangles sit next to each other in leaf order ([`Bvh::triangles`]), so a
//! leaf reads one contiguous run; every distance is computed in `f64`.

use crate::error::GeomError;
use crate::math::{Point3, Real};
use crate::parallel::map_indices;

/// Most triangles per leaf: small leaves let the winding number's far field start close to the
/// surface, and four is still cheap for the closest-point search.
const LEAF_SIZE: usize = 4;

/// Bins per axis of the binned SAH build.
const BINS: usize = 16;

/// Deepest node the build makes. Close to it the build splits at the median, so the tree never
/// gets deeper whatever the input, and a traversal stack of this many entries always suffices.
pub(crate) const MAX_DEPTH: usize = 64;

/// One node: a conservative box and either two children or a run of leaf slots.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub(crate) struct Node {
    lo: [f32; 3],
    /// Inner node: index of the second child (the first is the next node). Leaf: first slot.
    index: u32,
    hi: [f32; 3],
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
}

impl Node {
    /// Squared distance from `p` to the box (0 inside): a lower bound for its triangles.
    #[inline]
    pub(crate) fn squared_distance(&self, p: &Point3) -> Real {
        let mut sum = 0.0;
        for k in 0..3 {
            let d = (Real::from(self.lo[k]) - p[k])
                .max(p[k] - Real::from(self.hi[k]))
                .max(0.0);
            sum += d * d;
        }
        sum
    }

    /// For a leaf, its slots; `None` for an inner node.
    #[inline]
    pub(crate) fn leaf(&self) -> Option<std::ops::Range<usize>> {
        (self.count > 0).then(|| self.index as usize..(self.index + self.count) as usize)
    }

    /// For an inner node at `id`, its two children.
    #[inline]
    pub(crate) fn children(&self, id: u32) -> (u32, u32) {
        (id + 1, self.index)
    }
}

/// The tree, the face of each leaf slot and its corners.
#[derive(Debug, Clone)]
pub(crate) struct Bvh {
    /// Depth-first; the root is node 0.
    pub(crate) nodes: Vec<Node>,
    /// The face (index into `Mesh::faces`) of each leaf slot.
    pub(crate) faces: Vec<u32>,
    /// The corners of each leaf slot's face.
    pub(crate) triangles: Vec<[Point3; 3]>,
}

/// A triangle during the build: its conservative box and its face.
#[derive(Clone, Copy)]
struct Prim {
    lo: [f32; 3],
    face: u32,
    hi: [f32; 3],
}

impl Prim {
    #[inline]
    fn centre(&self, axis: usize) -> f32 {
        0.5 * (self.lo[axis] + self.hi[axis])
    }
}

/// The largest `f32` not above `x`.
fn round_down(x: Real) -> f32 {
    #[allow(clippy::cast_possible_truncation)]
    let y = x as f32;
    if Real::from(y) > x {
        y.next_down()
    } else {
        y
    }
}

/// The smallest `f32` not below `x`.
fn round_up(x: Real) -> f32 {
    #[allow(clippy::cast_possible_truncation)]
    let y = x as f32;
    if Real::from(y) < x {
        y.next_up()
    } else {
        y
    }
}

// Plain comparisons (no NaN handling: boxes are finite or infinite, never NaN), which the
// compiler turns into single min/max instructions.
#[inline]
fn min(a: f32, b: f32) -> f32 {
    if b < a {
        b
    } else {
        a
    }
}

#[inline]
fn max(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

#[derive(Clone, Copy)]
struct Bounds {
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Bounds {
    const EMPTY: Self = Self {
        lo: [f32::INFINITY; 3],
        hi: [f32::NEG_INFINITY; 3],
    };

    #[inline]
    fn grow(&mut self, lo: &[f32; 3], hi: &[f32; 3]) {
        for k in 0..3 {
            self.lo[k] = min(self.lo[k], lo[k]);
            self.hi[k] = max(self.hi[k], hi[k]);
        }
    }

    /// Half the surface area (the SAH only compares them). 0 when empty.
    fn half_area(&self) -> f32 {
        let d = [0, 1, 2].map(|k| max(self.hi[k] - self.lo[k], 0.0));
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    }

    /// The bounds of the box centres of `prims`.
    fn of_centres(prims: &[Prim]) -> Self {
        let mut b = Self::EMPTY;
        for p in prims {
            let c = [0, 1, 2].map(|k| p.centre(k));
            b.grow(&c, &c);
        }
        b
    }

    fn of_boxes(prims: &[Prim]) -> Self {
        let mut b = Self::EMPTY;
        for p in prims {
            b.grow(&p.lo, &p.hi);
        }
        b
    }
}

impl Bvh {
    /// Builds the tree over the faces (all non-degenerate, indices in range), its big parts on
    /// the engine's pool.
    ///
    /// # Errors
    /// [`GeomError::OutOfMemory`] when its arrays do not fit in memory.
    pub(crate) fn build(vertices: &[Point3], faces: &[[u32; 3]]) -> Result<Self, GeomError> {
        // Each vertex rounded outwards once; a face's box is then the f32 bounds of its corners.
        let rounded = map_indices(vertices.len(), |i| {
            let v = &vertices[i];
            (
                [0, 1, 2].map(|k| round_down(v[k])),
                [0, 1, 2].map(|k| round_up(v[k])),
            )
        })?;
        let prim = |face: u32| {
            let [a, b, c] = faces[face as usize].map(|i| &rounded[i as usize]);
            Prim {
                lo: [0, 1, 2].map(|k| min(min(a.0[k], b.0[k]), c.0[k])),
                face,
                hi: [0, 1, 2].map(|k| max(max(a.1[k], b.1[k]), c.1[k])),
            }
        };
        // Leaves hold 3.3 triangles on average, so about 0.6 nodes a triangle.
        let mut nodes = Vec::with_capacity(2 * faces.len() / 3 + 1);
        let prims = if faces.len() <= TREELET {
            let mut prims = map_indices(faces.len(), |face| prim(face as u32))?;
            let _ = build_treelet(&mut nodes, &mut prims, 0, 0);
            prims
        } else {
            // Made straight in Morton order: one array of prims, not a second sorted copy.
            let order = morton_order(faces.len(), &prim)?;
            let mut prims = map_indices(order.len(), |i| prim(order[i] as u32))?;
            let codes: Vec<u32> = order.into_iter().map(|k| (k >> 32) as u32).collect();
            let _ = build_top(&mut nodes, &mut prims, &codes, MORTON_BITS, 0, 0);
            prims
        };
        drop(rounded);
        nodes.shrink_to_fit();
        let faces_in_order: Vec<u32> = prims.iter().map(|p| p.face).collect();
        drop(prims); // freed before the corners are copied
        let triangles = map_indices(faces_in_order.len(), |slot| {
            faces[faces_in_order[slot] as usize].map(|i| vertices[i as usize])
        })?;
        Ok(Self {
            nodes,
            faces: faces_in_order,
            triangles,
        })
    }

    /// Heap bytes held.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.faces.capacity() * std::mem::size_of::<u32>()
            + self.triangles.capacity() * std::mem::size_of::<[Point3; 3]>()
    }

    /// The best leaf slot for `p` by `cost`, among costs below `max_cost`.
    ///
    /// `cost(slot)` gives a slot's cost (a squared distance, so the boxes' squared distances
    /// bound it from below) and a payload, or `None` to skip the slot. Depth-first, the nearer
    /// child first; a subtree is skipped once its box cannot hold anything as good.
    ///
    /// Costs within [`TIE`] (relative) of each other count as equal, and the lowest face wins
    /// among equals: the answer does not depend on the order the tree happens to visit
    /// near-equidistant faces in (after a rigid motion, say, when a point is as close to a
    /// face's interior as to its neighbour's edge, and rounding alone would pick one).
    #[inline]
    pub(crate) fn nearest<T>(
        &self,
        p: &Point3,
        max_cost: Real,
        mut cost: impl FnMut(usize) -> Option<(Real, T)>,
    ) -> Option<(Real, T)> {
        // No box or cost above `bound` can win or tie: `max_cost` until something is found
        // (which must be strictly below it), then the smallest cost plus its tie margin.
        let mut bound = max_cost;
        let mut lowest = Real::INFINITY;
        let mut best: Option<(Real, u32, T)> = None;
        let mut stack = [(0u32, 0.0); MAX_DEPTH + 1];
        let mut depth = 0;
        if self.nodes[0].squared_distance(p) > bound {
            return None;
        }
        let mut id = 0u32;
        loop {
            let node = &self.nodes[id as usize];
            if let Some(slots) = node.leaf() {
                for slot in slots {
                    let Some((c, payload)) = cost(slot) else {
                        continue;
                    };
                    if c > bound {
                        continue; // the common case: no better, no tie
                    }
                    let face = self.faces[slot];
                    let better = match &best {
                        None => c < max_cost,
                        Some((chosen, f, _)) => {
                            // The lowest face among those tying with the smallest cost.
                            let least = lowest.min(c);
                            let ties = |x: Real| x <= least + TIE * least;
                            !ties(*chosen) || (ties(c) && face < *f)
                        }
                    };
                    if c < lowest && (better || best.is_some()) {
                        lowest = c;
                        bound = lowest + TIE * lowest;
                    }
                    if better {
                        best = Some((c, face, payload));
                    }
                }
            } else {
                let (a, b) = node.children(id);
                let da = self.nodes[a as usize].squared_distance(p);
                let db = self.nodes[b as usize].squared_distance(p);
                let (near, d_near, far, d_far) = if da <= db {
                    (a, da, b, db)
                } else {
                    (b, db, a, da)
                };
                if d_far <= bound {
                    stack[depth] = (far, d_far);
                    depth += 1;
                }
                if d_near <= bound {
                    id = near;
                    continue;
                }
            }
            // Back up to the nearest pending subtree that can still hold something as good.
            loop {
                if depth == 0 {
                    return best.map(|(c, _, payload)| (c, payload));
                }
                depth -= 1;
                let (next, d) = stack[depth];
                if d <= bound {
                    id = next;
                    break;
                }
            }
        }
    }
}

/// Relative difference below which two squared distances tie in [`Bvh::nearest`] (a few
/// hundred ulps: rounding, never geometry, at the scale of any mesh).
const TIE: Real = 1e-13;

/// Trees over more triangles than this take their top levels from the triangles' Morton
/// order (a split at the highest bit where a node's codes differ: one binary search, no pass
/// over the triangles), down to treelets of about this many triangles, which SAH builds while
/// they sit in cache (as in HLBVH, Pantaleoni & Luebke 2010).
const TREELET: usize = 4096;

/// Bits of a Morton code: 10 per axis.
const MORTON_BITS: u32 = 30;

// The tree itself is built on the calling thread (the per-face work around it runs on the
// pool). Building subtrees in parallel was measured: 1.3x faster on two free cores, but every
// second half built apart and appended left 30-60 MB freed behind in the allocator's
// per-thread arenas at a million triangles (RSS 207 bytes per triangle instead of 169).

/// The `n` faces' `(Morton code of the box centre << 32) | face`, sorted by code (ties by face);
/// `prim(face)` gives a face's box.
fn morton_order(n: usize, prim: &(impl Fn(u32) -> Prim + Sync)) -> Result<Vec<u64>, GeomError> {
    let mut centres = Bounds::EMPTY;
    for face in 0..n as u32 {
        let p = prim(face);
        let c = [0, 1, 2].map(|k| p.centre(k));
        centres.grow(&c, &c);
    }
    let scale = [0, 1, 2].map(|k| {
        let extent = centres.hi[k] - centres.lo[k];
        if extent > 0.0 {
            1023.0 / extent
        } else {
            0.0
        }
    });
    let mut keyed = map_indices(n, |face| {
        let p = prim(face as u32);
        let cell = [0, 1, 2].map(|k| {
            // In [0, 1023] up to rounding; the cast saturates.
            #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
            let q = ((p.centre(k) - centres.lo[k]) * scale[k]) as u32;
            u64::from(q.min(1023))
        });
        let code = morton_code(cell);
        (code << 32) | face as u64
    })?;
    radix_sort_codes(&mut keyed);
    Ok(keyed)
}

/// Sorts `(code << 32) | index` keys by code, ties in index order: three stable counting
/// passes over the code's 30 bits (a comparison sort takes several times longer on a million).
fn radix_sort_codes(keys: &mut Vec<u64>) {
    let mut buffer = vec![0u64; keys.len()];
    for pass in 0..3 {
        let shift = 32 + 10 * pass;
        let digit = |k: u64| ((k >> shift) & 0x3ff) as usize;
        let mut start = [0usize; 1025];
        for &k in keys.iter() {
            start[digit(k) + 1] += 1;
        }
        for d in 1..start.len() {
            start[d] += start[d - 1];
        }
        for &k in keys.iter() {
            let d = digit(k);
            buffer[start[d]] = k;
            start[d] += 1;
        }
        std::mem::swap(keys, &mut buffer);
    }
}

/// The 30-bit Morton (Z-order) code of a cell of a 1024^3 grid: its coordinates' bits
/// interleaved, x lowest. Cells close in space get close codes.
pub(crate) fn morton_code(cell: [u64; 3]) -> u64 {
    spread_bits(cell[0]) | spread_bits(cell[1]) << 1 | spread_bits(cell[2]) << 2
}

/// Spreads the low 10 bits of `x` so that two zero bits separate each.
fn spread_bits(x: u64) -> u64 {
    let mut x = x & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    x = (x | x << 2) & 0x0924_9249;
    x
}

/// Builds the subtree over `prims` (Morton-sorted, `codes` theirs, equal above `bit`) as node
/// `nodes.len()`; returns its box.
fn build_top(
    nodes: &mut Vec<Node>,
    prims: &mut [Prim],
    codes: &[u32],
    bit: u32,
    first_slot: usize,
    depth: usize,
) -> Bounds {
    if prims.len() <= TREELET {
        return build_treelet(nodes, prims, first_slot, depth);
    }
    // The highest bit below `bit` on which the codes differ splits them (they are sorted).
    let mut bit = bit;
    let mid = loop {
        if bit == 0 {
            // Every code equal: one cell holds them all.
            return build_treelet(nodes, prims, first_slot, depth);
        }
        bit -= 1;
        let mask = 1u32 << bit;
        let mid = codes.partition_point(|c| c & mask == 0);
        if mid > 0 && mid < codes.len() {
            break mid;
        }
    };
    let id = nodes.len();
    nodes.push(Node {
        lo: [0.0; 3],
        index: 0,
        hi: [0.0; 3],
        count: 0,
    });
    let (low_prims, high_prims) = prims.split_at_mut(mid);
    let (low_codes, high_codes) = codes.split_at(mid);
    let mut boxes = build_top(nodes, low_prims, low_codes, bit, first_slot, depth + 1);
    let second = nodes.len() as u32;
    let high_boxes = build_top(
        nodes,
        high_prims,
        high_codes,
        bit,
        first_slot + mid,
        depth + 1,
    );
    boxes.grow(&high_boxes.lo, &high_boxes.hi);
    nodes[id] = Node {
        lo: boxes.lo,
        index: second,
        hi: boxes.hi,
        count: 0,
    };
    boxes
}

/// Builds the subtree over `prims` by SAH as node `nodes.len()`; returns its box.
fn build_treelet(
    nodes: &mut Vec<Node>,
    prims: &mut [Prim],
    first_slot: usize,
    depth: usize,
) -> Bounds {
    let (boxes, centres) = (Bounds::of_boxes(prims), Bounds::of_centres(prims));
    let mut scratch = prims.to_vec();
    build_node(
        nodes,
        prims,
        &mut scratch,
        &boxes,
        &centres,
        first_slot,
        depth,
    );
    boxes
}

/// Builds the subtree over `prims` as node `nodes.len()`. `boxes` bounds their boxes,
/// `centres` their box centres (loosely: it only sets the binning range).
fn build_node(
    nodes: &mut Vec<Node>,
    prims: &mut [Prim],
    scratch: &mut [Prim],
    boxes: &Bounds,
    centres: &Bounds,
    first_slot: usize,
    depth: usize,
) {
    let id = nodes.len();
    nodes.push(Node {
        lo: boxes.lo,
        index: first_slot as u32,
        hi: boxes.hi,
        count: prims.len() as u32,
    });
    if prims.len() <= LEAF_SIZE {
        return;
    }
    let [low, high] = split(prims, scratch, centres, depth);
    let mid = low.count;
    let (low_prims, high_prims) = prims.split_at_mut(mid);
    build_node(
        nodes,
        low_prims,
        scratch,
        &low.boxes,
        &low.centres,
        first_slot,
        depth + 1,
    );
    let second = nodes.len() as u32;
    build_node(
        nodes,
        high_prims,
        scratch,
        &high.boxes,
        &high.centres,
        first_slot + mid,
        depth + 1,
    );
    nodes[id].index = second;
    nodes[id].count = 0;
}

/// One side of a split: how many prims, their boxes' bounds and (loose) centre bounds.
struct Side {
    count: usize,
    boxes: Bounds,
    centres: Bounds,
}

/// Reorders `prims` into two non-empty halves, the first `count` of the first [`Side`].
fn split(prims: &mut [Prim], scratch: &mut [Prim], centres: &Bounds, depth: usize) -> [Side; 2] {
    let n = prims.len();
    // Splitting at the median from here on keeps the depth under MAX_DEPTH: each level then
    // halves the count, and `depth + log2(n)` never grows.
    let bits = (usize::BITS - (n - 1).leading_zeros()) as usize;
    let sah_allowed = depth + bits < MAX_DEPTH - 1;
    let mut centres = *centres;
    for exact in [false, true] {
        if exact {
            // The loose bounds put everything in one bin: retry with the exact ones.
            let tight = Bounds::of_centres(prims);
            let bits = |b: &Bounds| (b.lo.map(f32::to_bits), b.hi.map(f32::to_bits));
            if bits(&tight) == bits(&centres) {
                break;
            }
            centres = tight;
        }
        let extent = [0, 1, 2].map(|k| centres.hi[k] - centres.lo[k]);
        let axis = widest(&extent);
        if !sah_allowed || extent[axis].is_nan() || extent[axis] <= 0.0 {
            break;
        }
        let scale = BINS as f32 / extent[axis];
        let lo = centres.lo[axis];
        if let Some((bin, low_boxes, high_boxes)) = best_sah_split(prims, axis, lo, scale) {
            let mid = partition(prims, scratch, |p| bin_of(p.centre(axis), lo, scale) <= bin);
            debug_assert!(mid > 0 && mid < n);
            // Centres lie in their own boxes, and on `axis` in their bins' range.
            let cut = lo + (bin + 1) as f32 / scale;
            let side = |count: usize, boxes: Bounds, lower: bool| {
                let mut c = boxes;
                if lower {
                    c.hi[axis] = min(c.hi[axis], cut);
                } else {
                    c.lo[axis] = max(c.lo[axis], cut.next_down());
                }
                Side {
                    count,
                    boxes,
                    centres: c,
                }
            };
            return [side(mid, low_boxes, true), side(n - mid, high_boxes, false)];
        }
    }
    // All centres equal, no SAH split found, or too deep: the median along the widest axis.
    let extent = [0, 1, 2].map(|k| centres.hi[k] - centres.lo[k]);
    let axis = widest(&extent);
    let mid = n / 2;
    let _ = prims.select_nth_unstable_by(mid, |a, b| a.centre(axis).total_cmp(&b.centre(axis)));
    let (low, high) = prims.split_at(mid);
    [
        Side {
            count: mid,
            boxes: Bounds::of_boxes(low),
            centres: Bounds::of_centres(low),
        },
        Side {
            count: n - mid,
            boxes: Bounds::of_boxes(high),
            centres: Bounds::of_centres(high),
        },
    ]
}

fn widest(extent: &[f32; 3]) -> usize {
    if extent[0] >= extent[1] && extent[0] >= extent[2] {
        0
    } else if extent[1] >= extent[2] {
        1
    } else {
        2
    }
}

#[inline]
fn bin_of(centre: f32, lo: f32, scale: f32) -> usize {
    // Truncation towards zero is the binning (a centre below `lo` lands in bin 0); the cast
    // saturates, and the top edge goes to the last bin.
    #[allow(clippy::cast_sign_loss, clippy::cast_possible_truncation)]
    let bin = ((centre - lo) * scale) as usize;
    bin.min(BINS - 1)
}

/// The cheapest SAH split along `axis`: the last bin of the lower half and both halves'
/// box bounds, or `None` when every prim falls in one bin.
fn best_sah_split(
    prims: &[Prim],
    axis: usize,
    lo: f32,
    scale: f32,
) -> Option<(usize, Bounds, Bounds)> {
    // Two sets of bins, for even and odd prims: neighbouring prims tend to fall in the same
    // bin, and one set would make each update wait for the previous one.
    let mut bins = [[Bounds::EMPTY; BINS]; 2];
    let mut counts = [[0u32; BINS]; 2];
    let (pairs, rest) = prims.as_chunks::<2>();
    for [p, q] in pairs {
        let (bp, bq) = (
            bin_of(p.centre(axis), lo, scale),
            bin_of(q.centre(axis), lo, scale),
        );
        bins[0][bp].grow(&p.lo, &p.hi);
        counts[0][bp] += 1;
        bins[1][bq].grow(&q.lo, &q.hi);
        counts[1][bq] += 1;
    }
    for p in rest {
        let b = bin_of(p.centre(axis), lo, scale);
        bins[0][b].grow(&p.lo, &p.hi);
        counts[0][b] += 1;
    }
    let [mut bins, odd_bins] = bins;
    let [mut counts, odd_counts] = counts;
    for b in 0..BINS {
        bins[b].grow(&odd_bins[b].lo, &odd_bins[b].hi);
        counts[b] += odd_counts[b];
    }
    // Cost of the split after bin i: area(lower) * count(lower) + area(upper) * count(upper).
    let mut lower = [Bounds::EMPTY; BINS];
    let mut lower_cost = [0.0f32; BINS];
    let mut acc = Bounds::EMPTY;
    let mut count = 0u32;
    for i in 0..BINS - 1 {
        acc.grow(&bins[i].lo, &bins[i].hi);
        count += counts[i];
        lower[i] = acc;
        lower_cost[i] = acc.half_area() * count as f32;
    }
    let total = prims.len() as u32;
    let mut best: Option<(f32, usize, Bounds)> = None;
    let mut acc = Bounds::EMPTY;
    let mut count = 0u32;
    for i in (0..BINS - 1).rev() {
        acc.grow(&bins[i + 1].lo, &bins[i + 1].hi);
        count += counts[i + 1];
        if count == 0 || count == total {
            continue;
        }
        let cost = lower_cost[i] + acc.half_area() * count as f32;
        if best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
            best = Some((cost, i, acc));
        }
    }
    best.map(|(_, bin, upper)| (bin, lower[bin], upper))
}

/// Moves the items for which `lower` holds to the front; returns how many there are.
///
/// Without branches on the outcome (which is unpredictable): each item is written to the next
/// free place at the front or the back of `scratch`, which is then copied back.
fn partition(prims: &mut [Prim], scratch: &mut [Prim], lower: impl Fn(&Prim) -> bool) -> usize {
    let n = prims.len();
    let scratch = &mut scratch[..n];
    let (mut front, mut back) = (0, n);
    for p in prims.iter() {
        let low = lower(p);
        back -= usize::from(!low);
        scratch[if low { front } else { back }] = *p;
        front += usize::from(low);
    }
    prims.copy_from_slice(scratch);
    front
}
