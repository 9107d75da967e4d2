//! [`Mesh`]: a validated, welded triangle mesh with everything the queries need precomputed.

use std::collections::HashMap;

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy};

use crate::error::GeomError;
use crate::math::{point, Point3, Real, Vector3};
use crate::query::winding::WindingTree;

/// A triangle below this area, relative to its longest edge squared, counts as degenerate: its
/// normal would be noise.
const DEGENERATE_RELATIVE_AREA: Real = 1e-12;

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
#[derive(Debug, Clone)]
pub struct Mesh {
    vertices: Vec<Point3>,
    faces: Vec<[u32; 3]>,
    /// Corners of each face, stored flat so the hot loop reads one cache line per triangle.
    corners: Vec<[Point3; 3]>,
    source_faces: Vec<u32>,
    welded_index: Vec<u32>,
    face_normals: Vec<Vector3>,
    vertex_normals: Vec<Vector3>,
    edge_normals: Vec<[Vector3; 3]>,
    neighbours_offsets: Vec<u32>,
    neighbours: Vec<u32>,
    is_closed: bool,
    is_oriented: bool,
    aabb: Aabb,
    pub(crate) bvh: Bvh,
    pub(crate) winding: WindingTree,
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
        if vertices.is_empty() || faces.is_empty() {
            return Err(GeomError::EmptyMesh);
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
        Ok(Self::index(
            welded,
            kept_faces,
            source_faces,
            welded_index,
            face_normals,
        ))
    }

    fn index(
        vertices: Vec<Point3>,
        faces: Vec<[u32; 3]>,
        source_faces: Vec<u32>,
        welded_index: Vec<u32>,
        face_normals: Vec<Vector3>,
    ) -> Self {
        let topology = Topology::of(vertices.len(), &faces, &face_normals);
        let vertex_normals = angle_weighted_normals(&vertices, &faces, &face_normals);
        let leaves: Vec<Aabb> = faces
            .iter()
            .map(|f| Aabb::from_points(f.iter().map(|&i| vertices[i as usize])))
            .collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &leaves);
        let aabb = Aabb::from_points(vertices.iter().copied());
        let winding = WindingTree::build(&vertices, &faces);
        let corners = faces
            .iter()
            .map(|f| f.map(|i| vertices[i as usize]))
            .collect();
        Self {
            vertices,
            faces,
            corners,
            source_faces,
            welded_index,
            face_normals,
            vertex_normals,
            edge_normals: topology.edge_normals,
            neighbours_offsets: topology.neighbours_offsets,
            neighbours: topology.neighbours,
            is_closed: topology.is_closed,
            is_oriented: topology.is_oriented,
            aabb,
            bvh,
            winding,
        }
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

    /// Unit pseudo-normals of the three edges of each face (edge `i` joins corners `i`, `i+1`).
    #[must_use]
    pub fn edge_normals(&self) -> &[[Vector3; 3]] {
        &self.edge_normals
    }

    /// The welded vertices sharing an edge with vertex `v`.
    #[must_use]
    pub fn neighbours(&self, v: u32) -> &[u32] {
        let start = self.neighbours_offsets[v as usize] as usize;
        let end = self.neighbours_offsets[v as usize + 1] as usize;
        &self.neighbours[start..end]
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
        self.corners[f as usize]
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

/// Merges vertices with bit-identical positions (after folding -0.0 into 0.0).
fn weld(vertices: &[[Real; 3]]) -> (Vec<Point3>, Vec<u32>) {
    let mut first_of: HashMap<[u64; 3], u32> = HashMap::with_capacity(vertices.len());
    let mut welded = Vec::with_capacity(vertices.len());
    let welded_index = vertices
        .iter()
        .map(|v| {
            let key = v.map(|x| (x + 0.0).to_bits());
            *first_of.entry(key).or_insert_with(|| {
                welded.push(point(*v));
                (welded.len() - 1) as u32
            })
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
) -> Vec<Vector3> {
    let mut normals = vec![Vector3::zeros(); vertices.len()];
    for (f, n) in faces.iter().zip(face_normals) {
        for corner in 0..3 {
            let p = vertices[f[corner] as usize];
            let u = vertices[f[(corner + 1) % 3] as usize] - p;
            let w = vertices[f[(corner + 2) % 3] as usize] - p;
            normals[f[corner] as usize] += n * u.angle(&w);
        }
    }
    for n in &mut normals {
        // A vertex that no kept face uses keeps a zero normal; no query ever lands on it.
        let _ = n.try_normalize_mut(0.0);
    }
    normals
}

/// Edge adjacency derived once: closedness, orientation, edge pseudo-normals, vertex neighbours.
struct Topology {
    is_closed: bool,
    is_oriented: bool,
    edge_normals: Vec<[Vector3; 3]>,
    neighbours_offsets: Vec<u32>,
    neighbours: Vec<u32>,
}

#[derive(Default)]
struct EdgeUse {
    faces: u32,
    /// +1 for each use as (low -> high), -1 for each use as (high -> low).
    direction_balance: i32,
    normal_sum: Vector3,
}

impl Topology {
    fn of(n_vertices: usize, faces: &[[u32; 3]], face_normals: &[Vector3]) -> Self {
        let mut edges: HashMap<(u32, u32), EdgeUse> = HashMap::with_capacity(faces.len() * 3 / 2);
        for (f, n) in faces.iter().zip(face_normals) {
            for i in 0..3 {
                let (a, b) = (f[i], f[(i + 1) % 3]);
                let edge = edges.entry((a.min(b), a.max(b))).or_default();
                edge.faces += 1;
                edge.direction_balance += if a < b { 1 } else { -1 };
                edge.normal_sum += n;
            }
        }
        let is_closed = edges.values().all(|e| e.faces == 2);
        let is_oriented = edges
            .values()
            .all(|e| e.faces <= 2 && (e.faces == 1 || e.direction_balance == 0));
        let edge_normals = faces
            .iter()
            .zip(face_normals)
            .map(|(f, n)| {
                [0, 1, 2].map(|i| {
                    let (a, b) = (f[i], f[(i + 1) % 3]);
                    edges[&(a.min(b), a.max(b))]
                        .normal_sum
                        .try_normalize(0.0)
                        .unwrap_or(*n)
                })
            })
            .collect();
        let mut degree = vec![0u32; n_vertices + 1];
        for &(a, b) in edges.keys() {
            degree[a as usize + 1] += 1;
            degree[b as usize + 1] += 1;
        }
        for i in 1..degree.len() {
            degree[i] += degree[i - 1];
        }
        let neighbours_offsets = degree;
        let mut fill = neighbours_offsets.clone();
        let mut neighbours = vec![0u32; neighbours_offsets[n_vertices] as usize];
        let mut sorted_edges: Vec<(u32, u32)> = edges.keys().copied().collect();
        sorted_edges.sort_unstable();
        for (a, b) in sorted_edges {
            neighbours[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            neighbours[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
        Self {
            is_closed,
            is_oriented,
            edge_normals,
            neighbours_offsets,
            neighbours,
        }
    }
}
