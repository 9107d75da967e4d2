//! Contact projection and contact patches against brute force.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::math::{point, vector, Point3, Vector3};
use _geom::triangle::closest_point;
use common::{cuboid, sphere, Rng};

#[test]
fn projection_keeps_only_faces_within_the_angle() {
    let mesh = common::mesh(sphere(0.1, 16, 32));
    let mut rng = Rng(1);
    let cos_max = 45f64.to_radians().cos();
    for _ in 0..500 {
        let p = point(rng.point(-0.2, 0.2));
        let n = vector(rng.point(-1.0, 1.0)).normalize();
        let got = mesh
            .project_contact(&p, &n, cos_max)
            .expect("a sphere has every normal");
        let brute = (0..mesh.faces().len() as u32)
            .filter(|&f| mesh.face_normals()[f as usize].dot(&n) >= cos_max)
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                (closest_point(&p, &a, &b, &c).0 - p).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!((got.distance - brute).abs() < 1e-12);
        assert!(got.normal.dot(&n) >= cos_max);
    }
}

#[test]
fn projection_onto_a_box_picks_the_face_facing_the_normal() {
    let mesh = common::mesh(cuboid([1.0, 1.0, 1.0]));
    let cos_max = 45f64.to_radians().cos();
    // Near the +x face, but asking for a +z normal: the answer is on the top face.
    let got = mesh
        .project_contact(&Point3::new(1.2, 0.0, 0.5), &Vector3::z(), cos_max)
        .unwrap();
    assert!((got.point - Point3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
    assert_eq!(got.normal, Vector3::z());
    // No face of a box is within 10 degrees of a diagonal.
    let diagonal = Vector3::new(1.0, 1.0, 1.0).normalize();
    assert!(mesh
        .project_contact(&Point3::origin(), &diagonal, 10f64.to_radians().cos())
        .is_none());
}

#[test]
fn patch_is_the_connected_component_holding_the_nearest_accepted_vertex() {
    // Two separate boxes: normals +z are accepted on both tops, but only the nearer box's top
    // forms the patch.
    let (mut v, mut f) = cuboid([0.5, 0.5, 0.5]);
    let (v2, f2) = cuboid([0.5, 0.5, 0.5]);
    let offset = v.len() as i64;
    v.extend(v2.iter().map(|p| [p[0] + 3.0, p[1], p[2]]));
    f.extend(f2.iter().map(|t| t.map(|i| i + offset)));
    let mesh = common::mesh((v, f));
    let cos_max = 60f64.to_radians().cos();
    let patch = mesh
        .contact_patch(&Point3::new(3.2, 0.1, 0.9), &Vector3::z(), cos_max)
        .unwrap();
    let mut ids = patch.vertices.clone();
    ids.sort_unstable();
    // The vertex normals of a box corner are within 55 degrees of each face's normal, so the
    // four top corners of the second box, and nothing of the first.
    assert_eq!(ids, vec![12, 13, 14, 15]);
    assert_eq!(patch.vertices[0], patch.nearest);
    assert_eq!(patch.nearest, 15);
}
