//! The BVH's closest-point search against brute force, on the shapes that stress its build:
//! meshes big enough for the Morton top levels, triangle sizes in geometric progression (the
//! SAH's most unbalanced splits), and many triangles with one centre.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::math::point;
use _geom::triangle::closest_point;
use _geom::{Mesh, SignMode};
use common::{brute_force_distance, sphere, torus, Rng};

fn assert_matches_brute_force(mesh: &Mesh, points: &[[f64; 3]]) {
    let batch = mesh
        .signed_distance_batch(points, SignMode::PseudoNormal, f64::INFINITY)
        .unwrap();
    for (i, p) in points.iter().enumerate() {
        let expected = brute_force_distance(mesh, &point(*p));
        let got = batch.distance[i].abs();
        assert!(
            (got - expected).abs() <= 1e-12 * (1.0 + expected),
            "point {i} {p:?}: {got} vs {expected}"
        );
        // The face reported holds a point at that distance.
        let [a, b, c] = mesh.triangle(batch.face[i] as u32);
        let on_face = (closest_point(&point(*p), &a, &b, &c).0 - point(*p)).norm();
        assert!((on_face - expected).abs() <= 1e-12 * (1.0 + expected));
    }
}

#[test]
fn a_mesh_above_the_treelet_size_matches_brute_force() {
    // 2 * 96 * 48 = 9216 triangles: Morton top levels over SAH treelets.
    let mesh = common::mesh(torus(0.1, 0.04, 96, 48));
    assert!(mesh.faces().len() > 8192);
    let mut rng = Rng(21);
    let points: Vec<[f64; 3]> = (0..400).map(|_| rng.point(-0.2, 0.2)).collect();
    assert_matches_brute_force(&mesh, &points);
    let far: Vec<[f64; 3]> = (0..50).map(|_| rng.point(-50.0, 50.0)).collect();
    assert_matches_brute_force(&mesh, &far);
}

#[test]
fn triangles_in_geometric_progression_keep_the_tree_within_its_depth_bound() {
    // Each triangle 1.5 times the size and distance of the last: every SAH split peels one
    // off, so only the depth bound's median splits keep the tree shallow enough for the
    // fixed traversal stack. 180 doublings span 1e-13 to 1e19.
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for k in 0..180 {
        let s = 1.5f64.powi(k - 70);
        let base = v.len() as i64;
        v.extend([[s, 0.0, 0.0], [2.0 * s, 0.0, 0.0], [s, s, 0.5 * s]]);
        f.push([base, base + 1, base + 2]);
    }
    let mesh = Mesh::new(&v, &f).unwrap();
    let mut rng = Rng(4);
    let points: Vec<[f64; 3]> = (0..300)
        .map(|_| {
            let s = 1.5f64.powf(rng.uniform(-75.0, 115.0));
            [
                s * rng.uniform(-2.0, 3.0),
                s * rng.uniform(-1.0, 2.0),
                s * rng.uniform(-1.0, 1.0),
            ]
        })
        .collect();
    assert_matches_brute_force(&mesh, &points);
    // The winding traversal shares the tree and its stack bound.
    for p in points.iter().take(50) {
        let fast = mesh.winding_number(&point(*p));
        assert!(fast.is_finite());
    }
}

#[test]
fn many_triangles_with_one_centre_are_split_at_the_median() {
    // 6000 copies of a small fan around one point, rotated: every box centre is the same, so
    // neither Morton codes nor SAH bins can tell them apart.
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for k in 0..6000 {
        let angle = k as f64 * 0.001;
        let (c, s) = (angle.cos(), angle.sin());
        let base = v.len() as i64;
        v.extend([[c, s, 0.0], [-c, -s, 0.0], [0.0, 0.0, 1.0]]);
        f.push([base, base + 1, base + 2]);
    }
    let mesh = Mesh::new(&v, &f).unwrap();
    let mut rng = Rng(8);
    let points: Vec<[f64; 3]> = (0..60).map(|_| rng.point(-2.0, 2.0)).collect();
    assert_matches_brute_force(&mesh, &points);
}

#[test]
fn contact_projection_still_filters_faces_by_normal_on_a_big_mesh() {
    let mesh = common::mesh(sphere(1.0, 64, 128));
    assert!(mesh.faces().len() > 4096);
    let mut rng = Rng(12);
    for _ in 0..100 {
        let p = point(rng.point(-1.5, 1.5));
        let n = _geom::math::vector(rng.point(-1.0, 1.0)).normalize();
        let cos_max = 0.5f64;
        let got = mesh.project_contact(&p, &n, cos_max);
        let expected = (0..mesh.faces().len() as u32)
            .filter(|&f| mesh.face_normals()[f as usize].dot(&n) >= cos_max)
            .map(|f| {
                let [a, b, c] = mesh.triangle(f);
                (closest_point(&p, &a, &b, &c).0 - p).norm()
            })
            .fold(f64::INFINITY, f64::min);
        let got = got.expect("a sphere has faces in every direction").distance;
        assert!((got - expected).abs() <= 1e-12, "{got} vs {expected}");
    }
}

#[test]
fn among_equidistant_faces_the_lowest_index_wins_whatever_the_face_order() {
    // A 20 x 20 grid of unit squares (two triangles each), queried above grid vertices and
    // edge midpoints: every answer is a tie between two to six faces.
    let n = 20;
    let v: Vec<[f64; 3]> = (0..=n)
        .flat_map(|i| (0..=n).map(move |j| [i as f64, j as f64, 0.0]))
        .collect();
    let id = |i: usize, j: usize| (i * (n + 1) + j) as i64;
    let mut f = Vec::new();
    for i in 0..n {
        for j in 0..n {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let points: Vec<[f64; 3]> = (0..2 * n + 1)
        .flat_map(|i| (0..2 * n + 1).map(move |j| [i as f64 * 0.5, j as f64 * 0.5, 0.7]))
        .collect();
    let mut rng = Rng(31);
    for _ in 0..4 {
        // Shuffle the faces (Fisher-Yates): a different tree, different visiting orders.
        for k in (1..f.len()).rev() {
            let r = (rng.next_f64() * (k + 1) as f64) as usize;
            f.swap(k, r.min(k));
        }
        let mesh = Mesh::new(&v, &f).unwrap();
        let batch = mesh
            .signed_distance_batch(&points, SignMode::PseudoNormal, f64::INFINITY)
            .unwrap();
        for (p, &face) in points.iter().zip(&batch.face) {
            let p = point(*p);
            let distance = |g: u32| {
                let [a, b, c] = mesh.triangle(g);
                (closest_point(&p, &a, &b, &c).0 - p).norm()
            };
            let best = (0..f.len() as u32)
                .map(distance)
                .fold(f64::INFINITY, f64::min);
            let lowest = (0..f.len() as u32)
                .find(|&g| distance(g) <= best * (1.0 + 1e-12))
                .unwrap();
            assert_eq!(face, i64::from(lowest), "{p:?}");
        }
    }
}
