//! [`Mesh`]: a validated, welded triangle mesh with everything the queries need precomputed.

use std::collections::hash_map::RandomState;
use std::hash::BuildHasher;
use std::sync::OnceLock;
use std::time::Instant;

use parry3d_f64::bounding_volume::Aabb;

use crate::bvh::Bvh;
use crate::error::GeomError;
use crate::math::{point, Point3, Real, Vector3};
use crate::parallel::map_indices;
use crate::query::winding::WindingTree;

/// A triangle below this area, relative to its longest edge squared, counts as degenerate: its
/// normal would be noise.
const DEGENERATE_RELATIVE_AREA: Real = 1e-12;

/// [`Mesh::edge_neighbours`] entry of an edge that no other face uses.
pub const BOUNDARY_EDGE: u32 = u32::MAX;
/// [`Mesh::edge_neighbours`] entry of an edge shared by three faces or more.
pub const NON_MANIFOLD_EDGE: u32 = u32::MAX - 1;

/// An immutable triangle mesh ready for queries. `Send + Sync`: share it across threads freely.
///
/// Built by [`Mesh::new`], which validates the input, welds vertices with identical positions
/// (so an STL triangle soup becomes a connected surface) and drops degenerate triangles. All ids
/// a query returns refer to the cleaned mesh: [`Mesh::vertices`] and [`Mesh::faces`];
/// [`Mesh::source_faces`] and [`Mesh::welded_index`] map them back to the input.
///
/// # Inside vs outside
/// Signed distances are **negative inside** and positive outside. "Inside" follows the
/// counter-clockwise (right-hand) orientation of the faces: a closed mesh whose normals point
/// outwards has its interior inside.
///
/// # Cost
/// Building is `O(n log n)` and holds about 175 bytes per triangle (a closed mesh with half as
/// many vertices as faces): the BVH with the triangles' corners in leaf order (about 95),
/// normals, edge adjacency. Two tables are built on the first query that needs them, once, even
/// when many threads ask at the same time: the winding-number tree (about 130 bytes per
/// triangle), so pseudo-normal users never pay for it, and the vertex neighbours (about 14) of
/// contact patches. [`Mesh::heap_bytes`] reports what is held.
#[derive(Debug, Clone)]
pub struct Mesh {
    vertices: Vec<Point3>,
    faces: Vec<[u32; 3]>,
    source_faces: Vec<u32>,
    welded_index: Vec<u32>,
    face_normals: Vec<Vector3>,
    vertex_normals: Vec<Vector3>,
    /// For edge `i` of each face, the other face on it, or a `*_EDGE` marker.
    edge_neighbours: Vec<[u32; 3]>,
    /// Sum of the face normals around each non-manifold edge, by (face, edge), sorted.
    non_manifold_normals: Vec<((u32, u8), Vector3)>,
    /// Built by the first [`Mesh::neighbours`] call (contact patches need it, nothing else).
    neighbours: OnceLock<VertexNeighbours>,
    is_closed: bool,
    is_oriented: bool,
    aabb: Aabb,
    pub(crate) bvh: Bvh,
    winding: OnceLock<WindingTree>,
    build_seconds: f64,
}

impl Mesh {
    /// Validates, welds and indexes a triangle mesh.
    ///
    /// `vertices` are positions (metres by convention), `faces` index into them,
    /// counter-clockwise seen from outside.
    ///
    /// # Errors
    /// [`GeomError::EmptyMesh`], [`GeomError::NonFiniteVertex`],
    /// [`GeomError::FaceIndexOutOfRange`] or [`GeomError::AllTrianglesDegenerate`].
    ///
    /// # Example
    /// ```
    /// use _geom::Mesh;
    /// let v = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    /// let f = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    /// let mesh = Mesh::new(&v, &f).unwrap();
    /// assert!(mesh.is_closed() && mesh.is_oriented());
    /// ```
    pub fn new(vertices: &[[Real; 3]], faces: &[[i64; 3]]) -> Result<Self, GeomError> {
        let start = Instant::now();
        if vertices.is_empty() || faces.is_empty() {
            return Err(GeomError::EmptyMesh);
        }
        // Ids are u32, and two values of it mark boundary and non-manifold edges.
        for (what, count) in [("vertices", vertices.len()), ("faces", faces.len())] {
            if count > (NON_MANIFOLD_EDGE - 1) as usize {
                return Err(GeomError::TooLarge { what, count });
            }
        }
        if let Some(index) = vertices
            .iter()
            .position(|v| v.iter().any(|x| !x.is_finite()))
        {
            return Err(GeomError::NonFiniteVertex { index });
        }
        for (face, f) in faces.iter().enumerate() {
            if let Some(&index) = f
                .iter()
                .find(|&&i| usize::try_from(i).map_or(true, |i| i >= vertices.len()))
            {
                return Err(GeomError::FaceIndexOutOfRange {
                    face,
                    index,
                    n_vertices: vertices.len(),
                });
            }
        }
        let (welded, welded_index) = weld(vertices);
        let mut kept_faces = Vec::with_capacity(faces.len());
        let mut source_faces = Vec::with_capacity(faces.len());
        let mut face_normals = Vec::with_capacity(faces.len());
        for (i, f) in faces.iter().enumerate() {
            // Indices were range-checked above, so they fit in usize and u32 indexing is safe.
            let ids = f.map(|k| welded_index[usize::try_from(k).unwrap_or_default()]);
            if let Some(normal) = triangle_normal(&welded, ids) {
                kept_faces.push(ids);
                source_faces.push(i as u32);
                face_normals.push(normal);
            }
        }
        if kept_faces.is_empty() {
            return Err(GeomError::AllTrianglesDegenerate {
                n_faces: faces.len(),
            });
        }
        let mut mesh = Self::index(welded, kept_faces, source_faces, welded_index, face_normals)?;
        mesh.build_seconds = start.elapsed().as_secs_f64();
        Ok(mesh)
    }

    fn index(
        vertices: Vec<Point3>,
        faces: Vec<[u32; 3]>,
        source_faces: Vec<u32>,
        welded_index: Vec<u32>,
        face_normals: Vec<Vector3>,
    ) -> Result<Self, GeomError> {
        let topology = Topology::of(vertices.len(), &faces, &face_normals);
        let vertex_normals = angle_weighted_normals(&vertices, &faces, &face_normals)?;
        let bvh = Bvh::build(&vertices, &faces)?;
        let aabb = Aabb::from_points(vertices.iter().copied());
        Ok(Self {
            vertices,
            faces,
            source_faces,
            welded_index,
            face_normals,
            vertex_normals,
            edge_neighbours: topology.edge_neighbours,
            non_manifold_normals: topology.non_manifold_normals,
            neighbours: OnceLock::new(),
            is_closed: topology.is_closed,
            is_oriented: topology.is_oriented,
            aabb,
            bvh,
            winding: OnceLock::new(),
            build_seconds: 0.0,
        })
    }

    /// The winding-number tree, built on first use (once, whichever thread asks first; the
    /// others wait for it).
    pub(crate) fn winding_tree(&self) -> &WindingTree {
        self.winding.get_or_init(|| WindingTree::build(&self.bvh))
    }

    /// Whether the winding-number tree has been built (by a winding query or
    /// [`Mesh::prepare_winding`]).
    #[must_use]
    pub fn has_winding_tree(&self) -> bool {
        self.winding.get().is_some()
    }

    /// Builds the winding-number tree now if no query has yet; returns the seconds its build
    /// took (now or earlier).
    pub fn prepare_winding(&self) -> f64 {
        self.winding_tree().build_seconds
    }

    /// Seconds the winding-number tree's build took, or `None` while it is not built.
    #[must_use]
    pub fn winding_build_seconds(&self) -> Option<f64> {
        self.winding.get().map(|tree| tree.build_seconds)
    }

    /// Seconds [`Mesh::new`] took.
    #[must_use]
    pub fn build_seconds(&self) -> f64 {
        self.build_seconds
    }

    /// Heap bytes held by the mesh without its winding-number tree (with the vertex neighbours
    /// once a contact patch has built them), and by that tree (0 until it is built).
    #[must_use]
    pub fn heap_bytes(&self) -> (usize, usize) {
        fn bytes<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let mesh = bytes(&self.vertices)
            + bytes(&self.faces)
            + bytes(&self.source_faces)
            + bytes(&self.welded_index)
            + bytes(&self.face_normals)
            + bytes(&self.vertex_normals)
            + bytes(&self.edge_neighbours)
            + bytes(&self.non_manifold_normals)
            + self
                .neighbours
                .get()
                .map_or(0, |n| bytes(&n.offsets) + bytes(&n.ids))
            + self.bvh.heap_bytes();
        (mesh, self.winding.get().map_or(0, WindingTree::heap_bytes))
    }

    /// The welded vertices.
    #[must_use]
    pub fn vertices(&self) -> &[Point3] {
        &self.vertices
    }

    /// The kept (non-degenerate) faces, indexing [`Mesh::vertices`].
    #[must_use]
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// For each kept face, the index of the input face it came from.
    #[must_use]
    pub fn source_faces(&self) -> &[u32] {
        &self.source_faces
    }

    /// For each input vertex, the index of the welded vertex it became.
    #[must_use]
    pub fn welded_index(&self) -> &[u32] {
        &self.welded_index
    }

    /// Unit normal of each kept face (counter-clockwise orientation).
    #[must_use]
    pub fn face_normals(&self) -> &[Vector3] {
        &self.face_normals
    }

    /// Unit angle-weighted normal of each welded vertex (its pseudo-normal).
    #[must_use]
    pub fn vertex_normals(&self) -> &[Vector3] {
        &self.vertex_normals
    }

    /// For edge `i` of each face (joining corners `i` and `i + 1`), the other face on it, or
    /// [`BOUNDARY_EDGE`] or [`NON_MANIFOLD_EDGE`].
    #[must_use]
    pub fn edge_neighbours(&self) -> &[[u32; 3]] {
        &self.edge_neighbours
    }

    /// Unit pseudo-normal of edge `edge` (0, 1 or 2) of face `face`: the normalised sum of the
    /// normals of the faces on it (the face's own normal if they cancel).
    #[inline]
    #[must_use]
    pub fn edge_normal(&self, face: u32, edge: u8) -> Vector3 {
        let own = self.face_normals[face as usize];
        let sum = match self.edge_neighbours[face as usize][edge as usize] {
            BOUNDARY_EDGE => own,
            NON_MANIFOLD_EDGE => self
                .non_manifold_normals
                .binary_search_by(|(key, _)| key.cmp(&(face, edge)))
                .map_or(own, |i| self.non_manifold_normals[i].1),
            other => own + self.face_normals[other as usize],
        };
        sum.try_normalize(0.0).unwrap_or(own)
    }

    /// The welded vertices sharing an edge with vertex `v`, in increasing order (the first call
    /// builds the table for every vertex).
    #[must_use]
    pub fn neighbours(&self, v: u32) -> &[u32] {
        let n = self.neighbours.get_or_init(|| {
            VertexNeighbours::of(self.vertices.len(), &self.faces, &self.edge_neighbours)
        });
        &n.ids[n.offsets[v as usize] as usize..n.offsets[v as usize + 1] as usize]
    }

    /// Whether every edge is shared by exactly two faces (the mesh is watertight).
    #[must_use]
    pub fn is_closed(&self) -> bool {
        self.is_closed
    }

    /// Whether no edge has more than two faces and every edge with two faces is traversed once
    /// in each direction (neighbouring faces agree on their orientation).
    #[must_use]
    pub fn is_oriented(&self) -> bool {
        self.is_oriented
    }

    /// The axis-aligned bounding box of the vertices.
    #[must_use]
    pub fn aabb(&self) -> &Aabb {
        &self.aabb
    }

    /// Corners of face `f`.
    #[inline]
    #[must_use]
    pub fn triangle(&self, f: u32) -> [Point3; 3] {
        self.faces[f as usize].map(|i| self.vertices[i as usize])
    }

    /// Signed volume enclosed by the faces (positive when a closed mesh's normals point out).
    #[must_use]
    pub fn signed_volume(&self) -> Real {
        self.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| self.vertices[i as usize].coords);
                a.dot(&b.cross(&c))
            })
            .sum::<Real>()
            / 6.0
    }

    /// Total surface area.
    #[must_use]
    pub fn area(&self) -> Real {
        (0..self.faces.len() as u32)
            .map(|f| {
                let [a, b, c] = self.triangle(f);
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }
}

/// The bits of a position, -0.0 folded into 0.0: equal for bit-identical positions only.
#[inline]
fn position_bits(p: &[Real; 3]) -> [u64; 3] {
    p.map(|x| (x + 0.0).to_bits())
}

/// A seeded multiply-xorshift of a position's bits, finished by the `MurmurHash3` mixer (every input
/// bit reaches the low bits that pick a slot).
#[inline]
fn position_hash(bits: &[u64; 3], seed: u64) -> u64 {
    let mut h = seed;
    for &x in bits {
        h = (h ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(29);
    }
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    h = h.wrapping_mul(0xC4CE_B9FE_1A85_EC53);
    h ^ (h >> 33)
}

/// Merges vertices with bit-identical positions (after folding -0.0 into 0.0).
///
/// An open-addressing table of welded-vertex ids (4 bytes a slot, at most half full, linear
/// probing; a general hash map of positions would take 32 bytes a slot and miss the cache
/// eight times as often). The seed is drawn per call, so crafted inputs cannot force
/// collisions.
fn weld(vertices: &[[Real; 3]]) -> (Vec<Point3>, Vec<u32>) {
    const EMPTY: u32 = u32::MAX; // never an id: Mesh::new refuses that many vertices
    let seed = RandomState::new().hash_one(vertices.len());
    let mask = (2 * vertices.len()).next_power_of_two().max(16) - 1;
    let mut table = vec![EMPTY; mask + 1];
    let mut welded: Vec<Point3> = Vec::with_capacity(vertices.len());
    let welded_index = vertices
        .iter()
        .map(|v| {
            let bits = position_bits(v);
            // Truncating the hash to the table's size is the point.
            #[allow(clippy::cast_possible_truncation)]
            let mut slot = position_hash(&bits, seed) as usize & mask;
            loop {
                let id = table[slot];
                if id == EMPTY {
                    table[slot] = welded.len() as u32;
                    welded.push(point(*v));
                    return table[slot];
                }
                if position_bits(&welded[id as usize].coords.into()) == bits {
                    return id;
                }
                slot = (slot + 1) & mask;
            }
        })
        .collect();
    (welded, welded_index)
}

/// Unit normal of a triangle, or `None` when it is degenerate.
fn triangle_normal(vertices: &[Point3], ids: [u32; 3]) -> Option<Vector3> {
    if ids[0] == ids[1] || ids[1] == ids[2] || ids[2] == ids[0] {
        return None;
    }
    let [a, b, c] = ids.map(|i| vertices[i as usize]);
    let cross = (b - a).cross(&(c - a));
    let longest = (b - a)
        .norm_squared()
        .max((c - b).norm_squared())
        .max((a - c).norm_squared());
    let area2 = cross.norm();
    (area2 > DEGENERATE_RELATIVE_AREA * longest).then(|| cross / area2)
}

/// Angle-weighted vertex normals (Thürmer & Wüthrich 1998), the vertex pseudo-normals of
/// Bærentzen & Aanæs 2005.
fn angle_weighted_normals(
    vertices: &[Point3],
    faces: &[[u32; 3]],
    face_normals: &[Vector3],
) -> Result<Vec<Vector3>, GeomError> {
    // The angles (three arc cosines a face) on the pool, a chunk at a time so the scratch stays
    // small; the sums, in face order, here.
    const CHUNK: usize = 1 << 16;
    let mut normals = vec![Vector3::zeros(); vertices.len()];
    for (chunk, first) in faces.chunks(CHUNK).zip((0..).step_by(CHUNK)) {
        let angles = map_indices(chunk.len(), |i| {
            let f = &chunk[i];
            [0, 1, 2].map(|corner| {
                let p = vertices[f[corner] as usize];
                let u = vertices[f[(corner + 1) % 3] as usize] - p;
                let w = vertices[f[(corner + 2) % 3] as usize] - p;
                u.angle(&w)
            })
        })?;
        for ((f, n), angle) in chunk.iter().zip(&face_normals[first..]).zip(angles) {
            for corner in 0..3 {
                normals[f[corner] as usize] += n * angle[corner];
            }
        }
    }
    for n in &mut normals {
        // A vertex that no kept face uses keeps a zero normal; no query ever lands on it.
        let _ = n.try_normalize_mut(0.0);
    }
    Ok(normals)
}

/// Edge adjacency derived once: closedness, orientation, edge neighbours.
struct Topology {
    is_closed: bool,
    is_oriented: bool,
    edge_neighbours: Vec<[u32; 3]>,
    non_manifold_normals: Vec<((u32, u8), Vector3)>,
}

impl Topology {
    /// The half-edges grouped by edge, each edge's uses in face order: a counting sort by the
    /// edge's lower vertex, then a sort of each (small) bucket by the higher vertex.
    fn of(n_vertices: usize, faces: &[[u32; 3]], face_normals: &[Vector3]) -> Self {
        let low_high = |f: &[u32; 3], i: usize| {
            let (a, b) = (f[i], f[(i + 1) % 3]);
            (a.min(b), a.max(b))
        };
        let mut bucket_start = vec![0u32; n_vertices + 1];
        for f in faces {
            for i in 0..3 {
                bucket_start[low_high(f, i).0 as usize + 1] += 1;
            }
        }
        for v in 1..bucket_start.len() {
            bucket_start[v] += bucket_start[v - 1];
        }
        // (higher vertex, face, corner), filled in face order.
        let mut half_edges = vec![(0u32, 0u32, 0u8); 3 * faces.len()];
        let mut fill = bucket_start.clone();
        for (face, f) in faces.iter().enumerate() {
            for i in 0..3 {
                let (low, high) = low_high(f, i);
                half_edges[fill[low as usize] as usize] = (high, face as u32, i as u8);
                fill[low as usize] += 1;
            }
        }
        drop(fill);
        let bucket = |low: usize| bucket_start[low] as usize..bucket_start[low + 1] as usize;
        for low in 0..n_vertices {
            half_edges[bucket(low)].sort_unstable();
        }
        let mut edge_neighbours = vec![[BOUNDARY_EDGE; 3]; faces.len()];
        let mut non_manifold_normals = Vec::new();
        let (mut is_closed, mut is_oriented) = (true, true);
        for low in 0..n_vertices {
            for run in half_edges[bucket(low)].chunk_by(|x, y| x.0 == y.0) {
                let lo = low as u32;
                is_closed &= run.len() == 2;
                match run {
                    [_] => {}
                    [(_, f, i), (_, g, j)] => {
                        edge_neighbours[*f as usize][*i as usize] = *g;
                        edge_neighbours[*g as usize][*j as usize] = *f;
                        // Traversed once in each direction: one of the two uses starts at lo.
                        let starts_low = |f: u32, i: u8| faces[f as usize][i as usize] == lo;
                        is_oriented &= starts_low(*f, *i) != starts_low(*g, *j);
                    }
                    _ => {
                        is_oriented = false;
                        // Summed in face order, as every face on the edge sees it.
                        let sum = run.iter().fold(Vector3::zeros(), |s, &(_, f, _)| {
                            s + face_normals[f as usize]
                        });
                        for &(_, f, i) in run {
                            edge_neighbours[f as usize][i as usize] = NON_MANIFOLD_EDGE;
                            non_manifold_normals.push(((f, i), sum));
                        }
                    }
                }
            }
        }
        non_manifold_normals.sort_unstable_by_key(|(key, _)| *key);
        Self {
            is_closed,
            is_oriented,
            edge_neighbours,
            non_manifold_normals,
        }
    }
}

/// Which vertices share an edge with each vertex (compressed rows), in increasing order.
#[derive(Debug, Clone)]
struct VertexNeighbours {
    offsets: Vec<u32>,
    ids: Vec<u32>,
}

impl VertexNeighbours {
    /// From the edge adjacency: each edge once, from its lower face (a boundary edge from its
    /// only face; a non-manifold one, after sorting those few, once).
    fn of(n_vertices: usize, faces: &[[u32; 3]], edge_neighbours: &[[u32; 3]]) -> Self {
        let mut non_manifold = Vec::new();
        let mut edges = Vec::with_capacity(faces.len() * 3 / 2 + 1);
        for (face, (f, others)) in faces.iter().zip(edge_neighbours).enumerate() {
            for i in 0..3 {
                let (a, b) = (f[i], f[(i + 1) % 3]);
                match others[i] {
                    NON_MANIFOLD_EDGE => non_manifold.push((a.min(b), a.max(b))),
                    other if other == BOUNDARY_EDGE || other as usize > face => edges.push((a, b)),
                    _ => {}
                }
            }
        }
        non_manifold.sort_unstable();
        non_manifold.dedup();
        edges.extend(non_manifold);
        let mut offsets = vec![0u32; n_vertices + 1];
        for &(a, b) in &edges {
            offsets[a as usize + 1] += 1;
            offsets[b as usize + 1] += 1;
        }
        for v in 1..offsets.len() {
            offsets[v] += offsets[v - 1];
        }
        let mut fill = offsets.clone();
        let mut ids = vec![0u32; 2 * edges.len()];
        for (a, b) in edges {
            ids[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            ids[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
        for v in 0..n_vertices {
            ids[offsets[v] as usize..offsets[v + 1] as usize].sort_unstable();
        }
        Self { offsets, ids }
    }
}
