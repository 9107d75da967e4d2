//! The winding-number tree: built lazily (once, whichever thread asks first), and accurate on
//! open meshes of many shells, where the far field has to work hardest.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::math::point;
use _geom::SignMode;
use common::{exact_winding, open_boxes, sphere, torus, Rng};

#[test]
fn the_tree_is_built_by_the_first_winding_query_and_not_before() {
    let mesh = common::mesh(torus(0.1, 0.04, 60, 30));
    assert!(!mesh.has_winding_tree());
    assert_eq!(mesh.heap_bytes().1, 0);
    assert_eq!(mesh.winding_build_seconds(), None);
    let mut rng = Rng(1);
    let points: Vec<[f64; 3]> = (0..1000).map(|_| rng.point(-0.2, 0.2)).collect();
    // Pseudo-normal queries and contact projections never need it.
    let _ = mesh
        .signed_distance_batch(&points, SignMode::PseudoNormal, f64::INFINITY)
        .unwrap();
    let normals = vec![[0.0, 0.0, 1.0]; points.len()];
    let _ = mesh.project_contact_batch(&points, &normals, 45.0).unwrap();
    assert!(!mesh.has_winding_tree());
    let _ = mesh.winding_number(&point(points[0]));
    assert!(mesh.has_winding_tree());
    assert!(mesh.heap_bytes().1 > 0);
    assert!(mesh.winding_build_seconds().is_some());
}

#[test]
fn a_lazy_tree_answers_exactly_as_a_prepared_one() {
    let shape = torus(0.1, 0.04, 80, 40);
    let lazy = common::mesh(shape.clone());
    let prepared = common::mesh(shape);
    let seconds = prepared.prepare_winding();
    assert!(seconds >= 0.0 && prepared.has_winding_tree());
    assert_eq!(prepared.prepare_winding(), seconds, "built once");
    let mut rng = Rng(2);
    let points: Vec<[f64; 3]> = (0..2000).map(|_| rng.point(-0.2, 0.2)).collect();
    let a = lazy
        .signed_distance_batch(&points, SignMode::Winding, f64::INFINITY)
        .unwrap();
    let b = prepared
        .signed_distance_batch(&points, SignMode::Winding, f64::INFINITY)
        .unwrap();
    assert_eq!(a, b);
    assert_eq!(
        lazy.winding_number_batch(&points).unwrap(),
        prepared.winding_number_batch(&points).unwrap()
    );
}

#[test]
fn threads_racing_to_the_first_winding_query_build_one_tree_and_agree() {
    // 2 * 120 * 60 = 14400 triangles: big enough for the parallel build paths.
    let shape = torus(0.1, 0.04, 120, 60);
    let reference = common::mesh(shape.clone());
    let mut rng = Rng(3);
    let points: Vec<[f64; 3]> = (0..300).map(|_| rng.point(-0.2, 0.2)).collect();
    let expected: Vec<f64> = points
        .iter()
        .map(|p| reference.winding_number(&point(*p)))
        .collect();
    for _ in 0..3 {
        let mesh = common::mesh(shape.clone());
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..4)
                .map(|_| {
                    scope.spawn(|| {
                        points
                            .iter()
                            .map(|p| mesh.winding_number(&point(*p)))
                            .collect::<Vec<f64>>()
                    })
                })
                .collect();
            for h in handles {
                assert_eq!(h.join().unwrap(), expected);
            }
        });
    }
}

/// Fast vs exact winding numbers on `points`; returns the worst difference and checks the
/// inside/outside verdict wherever the exact value is clear of 1/2.
fn check_against_exact(shape: &(Vec<[f64; 3]>, Vec<[i64; 3]>), points: &[[f64; 3]]) -> f64 {
    let mesh = common::mesh(shape.clone());
    let mut worst: f64 = 0.0;
    for p in points {
        let exact = exact_winding(&shape.0, &shape.1, *p);
        let fast = mesh.winding_number(&point(*p));
        worst = worst.max((fast - exact).abs());
        if (exact - 0.5).abs() > 0.02 {
            assert_eq!(fast > 0.5, exact > 0.5, "{p:?}: fast {fast}, exact {exact}");
        }
    }
    worst
}

#[test]
fn open_shells_in_a_slab_match_the_exact_winding_number() {
    let mut rng = Rng(5);
    let shape = open_boxes(150, &mut rng);
    assert_eq!(shape.1.len(), 1500);
    let mut points: Vec<[f64; 3]> = (0..1500)
        .map(|_| {
            [
                rng.uniform(-0.03, 0.6),
                rng.uniform(-0.03, 0.43),
                rng.uniform(-0.03, 0.03),
            ]
        })
        .collect();
    // And points hugging the walls, where the far field is tried closest.
    points.extend((0..500).map(|i| {
        let b = i % 150;
        let c = [(b % 15) as f64 * 0.04, (b / 15) as f64 * 0.04, 0.0];
        [
            c[0] + rng.uniform(-0.02, 0.02),
            c[1] + rng.uniform(-0.02, 0.02),
            rng.uniform(-0.02, 0.02),
        ]
    }));
    let worst = check_against_exact(&shape, &points);
    println!("worst fast winding number error on the slab: {worst}");
    // 0.0018 measured; the far-field test of the paper (2 radii) gave 0.0044 here.
    assert!(worst < 0.004, "fast winding number off by {worst}");
}

#[test]
fn open_caps_above_the_treelet_size_match_the_exact_winding_number() {
    // Twelve spheres with their bottom rings cut away: open, separate shells, 12 * 1408
    // triangles, so the tree has Morton top levels.
    let (sv, sf) = sphere(0.05, 24, 32);
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for k in 0..12 {
        let offset = v.len() as i64;
        let centre = [(k % 4) as f64 * 0.12, (k / 4) as f64 * 0.12, 0.0];
        v.extend(
            sv.iter()
                .map(|p| [p[0] + centre[0], p[1] + centre[1], p[2]]),
        );
        f.extend(
            sf.iter()
                .filter(|t| t.iter().any(|&i| sv[i as usize][2] > -0.03))
                .map(|t| t.map(|i| i + offset)),
        );
    }
    let shape = (v, f);
    assert!(shape.1.len() > 4096);
    let mut rng = Rng(6);
    let points: Vec<[f64; 3]> = (0..600)
        .map(|_| {
            [
                rng.uniform(-0.08, 0.45),
                rng.uniform(-0.08, 0.33),
                rng.uniform(-0.08, 0.08),
            ]
        })
        .collect();
    let worst = check_against_exact(&shape, &points);
    println!("worst fast winding number error on the open caps: {worst}");
    // 0.0038 measured; the far-field test of the paper (2 radii) gave 0.0125 here.
    assert!(worst < 0.008, "fast winding number off by {worst}");
}
