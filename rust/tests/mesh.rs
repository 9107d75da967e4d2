//! Mesh construction: validation errors, welding, degenerate triangles, topology flags.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::{GeomError, Mesh};
use common::{cuboid, sphere};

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
