//! Mesh construction: validation errors, welding, degenerate triangles, topology flags.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::mesh::{BOUNDARY_EDGE, NON_MANIFOLD_EDGE};
use _geom::{GeomError, Mesh};
use common::{cuboid, sphere, torus};

#[test]
fn rejects_bad_input_with_the_offending_index() {
    assert_eq!(
        Mesh::new(&[], &[[0, 1, 2]]).unwrap_err(),
        GeomError::EmptyMesh
    );
    let v = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0]];
    assert_eq!(
        Mesh::new(&v, &[[0, 1, 2]]).unwrap_err(),
        GeomError::NonFiniteVertex { index: 2 }
    );
    let v = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert_eq!(
        Mesh::new(&v, &[[0, 1, 2], [0, 1, 3]]).unwrap_err(),
        GeomError::FaceIndexOutOfRange {
            face: 1,
            index: 3,
            n_vertices: 3
        }
    );
    assert!(matches!(
        Mesh::new(&v, &[[0, -1, 2]]).unwrap_err(),
        GeomError::FaceIndexOutOfRange { index: -1, .. }
    ));
    let collinear = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    assert_eq!(
        Mesh::new(&collinear, &[[0, 1, 2], [0, 0, 1]]).unwrap_err(),
        GeomError::AllTrianglesDegenerate { n_faces: 2 }
    );
    // Every message is one sentence with the fix in it.
    let msg = GeomError::FaceIndexOutOfRange {
        face: 1,
        index: 3,
        n_vertices: 3,
    }
    .to_string();
    assert!(msg.contains("face 1") && msg.contains("0..3"), "{msg}");
}

#[test]
fn a_triangle_soup_is_welded_into_a_closed_mesh() {
    let (v, f) = cuboid([1.0, 2.0, 3.0]);
    // One distinct vertex per triangle corner, as an STL file stores them.
    let soup_v: Vec<[f64; 3]> = f.iter().flat_map(|t| t.map(|i| v[i as usize])).collect();
    let soup_f: Vec<[i64; 3]> = (0..f.len() as i64)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    let mesh = Mesh::new(&soup_v, &soup_f).unwrap();
    assert_eq!(mesh.vertices().len(), 8);
    assert!(mesh.is_closed() && mesh.is_oriented());
    assert!((mesh.signed_volume() - 48.0).abs() < 1e-12);
    assert!((mesh.area() - 2.0 * (8.0 + 24.0 + 12.0) * 2.0 / 2.0).abs() < 1e-12);
}

#[test]
fn degenerate_triangles_are_dropped_and_ids_map_back() {
    let (mut v, mut f) = cuboid([1.0, 1.0, 1.0]);
    v.push([0.5, 0.5, 0.5]);
    f.insert(3, [0, 0, 8]); // repeated index
    f.insert(5, [0, 7, 7]);
    let mesh = Mesh::new(&v, &f).unwrap();
    assert_eq!(mesh.faces().len(), 12);
    assert_eq!(mesh.source_faces()[3], 4);
    assert_eq!(mesh.source_faces()[4], 6);
    assert!(mesh.is_closed());
}

#[test]
fn topology_flags_see_holes_and_flips() {
    let (v, mut f) = sphere(1.0, 12, 24);
    assert!(common::mesh((v.clone(), f.clone())).is_closed());
    let flipped = f[10];
    f[10] = [flipped[0], flipped[2], flipped[1]];
    let m = Mesh::new(&v, &f).unwrap();
    assert!(m.is_closed() && !m.is_oriented());
    let _ = f.remove(10);
    let m = Mesh::new(&v, &f).unwrap();
    assert!(!m.is_closed() && m.is_oriented());
}

#[test]
fn vertex_normals_of_a_sphere_point_radially() {
    let m = common::mesh(sphere(2.0, 16, 32));
    for (p, n) in m.vertices().iter().zip(m.vertex_normals()) {
        assert!((n - p.coords / 2.0).norm() < 0.02);
    }
}

#[test]
fn the_mesh_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Mesh>();
}

#[test]
fn edge_neighbours_and_pseudo_normals_cover_manifold_boundary_and_non_manifold_edges() {
    // Three triangles on the edge (0, 1), and one of them also has two boundary edges.
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.5, 1.0, 0.0],
        [0.5, -1.0, 0.3],
        [0.5, 0.0, 1.0],
    ];
    let f = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
    let mesh = Mesh::new(&v, &f).unwrap();
    assert!(!mesh.is_closed() && !mesh.is_oriented());
    let n = mesh.face_normals();
    let around = (n[0] + n[1] + n[2]).normalize();
    for face in 0..3u32 {
        // Edge 0 of every face is (0, 1).
        assert_eq!(mesh.edge_neighbours()[face as usize][0], NON_MANIFOLD_EDGE);
        assert!((mesh.edge_normal(face, 0) - around).norm() < 1e-15);
        for edge in 1..3u8 {
            assert_eq!(
                mesh.edge_neighbours()[face as usize][edge as usize],
                BOUNDARY_EDGE
            );
            assert!((mesh.edge_normal(face, edge) - n[face as usize]).norm() < 1e-15);
        }
    }
    // On a closed box every edge has one neighbour, and its pseudo-normal bisects the two.
    let cube = common::mesh(cuboid([1.0, 1.0, 1.0]));
    for (face, neighbours) in cube.edge_neighbours().iter().enumerate() {
        for (edge, &other) in neighbours.iter().enumerate() {
            assert!((other as usize) < 12 && other as usize != face);
            let expected = (cube.face_normals()[face] + cube.face_normals()[other as usize])
                .try_normalize(0.0)
                .unwrap_or(cube.face_normals()[face]);
            assert_eq!(cube.edge_normal(face as u32, edge as u8), expected);
            // The neighbour sees this face across the same edge.
            assert!(cube.edge_neighbours()[other as usize].contains(&(face as u32)));
        }
    }
}

#[test]
fn vertex_neighbours_are_symmetric_and_in_increasing_order() {
    let mesh = common::mesh(sphere(1.0, 10, 20));
    for v in 0..mesh.vertices().len() as u32 {
        let ns = mesh.neighbours(v);
        assert!(ns.windows(2).all(|w| w[0] < w[1]), "vertex {v}: {ns:?}");
        for &w in ns {
            assert!(mesh.neighbours(w).contains(&v));
        }
    }
    // The poles of a UV sphere touch every vertex of their ring.
    assert_eq!(mesh.neighbours(0).len(), 20);
    // With a hole, a fin on one edge (three faces on it) and a loose triangle: each vertex's
    // neighbours are exactly the other ends of its edges.
    let (mut v, mut f) = sphere(1.0, 10, 20);
    let _ = f.remove(30);
    v.extend([
        [0.0, 0.0, 2.0],
        [3.0, 3.0, 3.0],
        [3.0, 4.0, 3.0],
        [4.0, 3.0, 3.0],
    ]);
    let n = v.len() as i64;
    f.push([f[0][0], f[0][1], n - 4]);
    f.push([n - 3, n - 2, n - 1]);
    let mesh = Mesh::new(&v, &f).unwrap();
    assert!(!mesh.is_closed() && !mesh.is_oriented());
    let mut expected = vec![std::collections::BTreeSet::new(); mesh.vertices().len()];
    for t in mesh.faces() {
        for i in 0..3 {
            let (a, b) = (t[i], t[(i + 1) % 3]);
            let _ = expected[a as usize].insert(b);
            let _ = expected[b as usize].insert(a);
        }
    }
    for (vertex, want) in expected.iter().enumerate() {
        let got: Vec<u32> = mesh.neighbours(vertex as u32).to_vec();
        assert_eq!(
            got,
            want.iter().copied().collect::<Vec<u32>>(),
            "vertex {vertex}"
        );
    }
}

#[test]
fn a_mesh_holds_under_200_bytes_per_triangle_until_a_winding_query() {
    // A closed torus of 2 * 200 * 100 = 40,000 triangles and 20,000 vertices.
    let mesh = common::mesh(torus(0.1, 0.04, 200, 100));
    let faces = mesh.faces().len() as f64;
    let (without_tree, tree) = mesh.heap_bytes();
    assert_eq!(tree, 0);
    let per_triangle = without_tree as f64 / faces;
    assert!(per_triangle <= 200.0, "{per_triangle} bytes per triangle");
    let _ = mesh.prepare_winding();
    let tree_per_triangle = mesh.heap_bytes().1 as f64 / faces;
    assert!(
        tree_per_triangle > 0.0 && tree_per_triangle <= 160.0,
        "{tree_per_triangle} bytes per triangle for the winding tree"
    );
}

#[test]
fn welding_merges_exactly_the_bit_identical_positions_and_negative_zero() {
    // A soup of 2,000 random triangles whose corners repeat: each distinct position once, in
    // first-seen order, whatever the table does; -0.0 and 0.0 are one position.
    let mut rng = common::Rng(17);
    let pool: Vec<[f64; 3]> = (0..600).map(|_| rng.point(-1.0, 1.0)).collect();
    let mut v = Vec::new();
    let mut f = Vec::new();
    for _ in 0..2000 {
        let base = v.len() as i64;
        for _ in 0..3 {
            v.push(pool[(rng.next_f64() * pool.len() as f64) as usize % pool.len()]);
        }
        f.push([base, base + 1, base + 2]);
    }
    v.extend([
        [0.0, 0.0, 5.0],
        [-0.0, 0.0, 5.0],
        [1.0, 0.0, 5.0],
        [0.0, 1.0, 5.0],
    ]);
    let n = v.len() as i64;
    f.push([n - 4, n - 2, n - 1]);
    f.push([n - 3, n - 1, n - 2]);
    let mesh = Mesh::new(&v, &f).unwrap();
    let mut first_seen: Vec<[u64; 3]> = Vec::new();
    for (i, p) in v.iter().enumerate() {
        let bits = p.map(|x| (x + 0.0).to_bits());
        let id = match first_seen.iter().position(|b| *b == bits) {
            Some(id) => id,
            None => {
                first_seen.push(bits);
                first_seen.len() - 1
            }
        };
        assert_eq!(mesh.welded_index()[i] as usize, id, "input vertex {i}");
    }
    assert_eq!(mesh.vertices().len(), first_seen.len());
    assert_eq!(
        mesh.welded_index()[v.len() - 4],
        mesh.welded_index()[v.len() - 3]
    );
}
