//! Signed distance: against brute force, analytic shapes, and the winding-number sign.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::math::{point, Point3};
use _geom::SignMode;
use common::{box_sdf, brute_force_distance, cuboid, sphere, Rng};

#[test]
fn bvh_search_matches_brute_force() {
    let mesh = common::mesh(sphere(0.1, 20, 40));
    let mut rng = Rng(7);
    let points: Vec<[f64; 3]> = (0..2000).map(|_| rng.point(-0.2, 0.2)).collect();
    let batch = mesh
        .signed_distance_batch(&points, SignMode::PseudoNormal, f64::INFINITY)
        .unwrap();
    for (i, p) in points.iter().enumerate() {
        let expected = brute_force_distance(&mesh, &point(*p));
        assert!(
            (batch.distance[i].abs() - expected).abs() <= 1e-12,
            "point {i}"
        );
        let c = point(batch.closest[i]);
        assert!(((c - point(*p)).norm() - expected).abs() <= 1e-12);
    }
}

#[test]
fn box_matches_its_analytic_signed_distance_exactly() {
    let h = [0.3, 0.2, 0.1];
    let mesh = common::mesh(cuboid(h));
    let mut rng = Rng(3);
    let points: Vec<[f64; 3]> = (0..5000).map(|_| rng.point(-0.5, 0.5)).collect();
    for mode in [SignMode::PseudoNormal, SignMode::Winding] {
        let batch = mesh
            .signed_distance_batch(&points, mode, f64::INFINITY)
            .unwrap();
        for (p, d) in points.iter().zip(&batch.distance) {
            assert!((d - box_sdf(*p, h)).abs() < 1e-12, "{mode:?} {p:?}: {d}");
        }
    }
}

#[test]
fn sphere_matches_its_analytic_distance_within_the_tessellation_error() {
    let r = 0.5;
    let (rings, segments) = (64, 128);
    let mesh = common::mesh(sphere(r, rings, segments));
    // The chord sagitta bounds how far the polyhedron is from the true sphere.
    let step = std::f64::consts::PI / rings as f64;
    let sagitta = r * (1.0 - (step).cos());
    let mut rng = Rng(11);
    for _ in 0..3000 {
        let p = rng.point(-1.0, 1.0);
        let exact = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - r;
        let got = mesh
            .signed_distance(&point(p), SignMode::PseudoNormal, f64::INFINITY)
            .distance;
        assert!(
            (got - exact).abs() <= 2.0 * sagitta,
            "{p:?}: {got} vs {exact}"
        );
    }
}

#[test]
fn max_distance_skips_far_points_but_keeps_their_sign() {
    let mesh = common::mesh(cuboid([1.0, 1.0, 1.0]));
    let near = mesh.signed_distance(&Point3::new(0.0, 0.0, 1.05), SignMode::PseudoNormal, 0.1);
    assert!((near.distance - 0.05).abs() < 1e-12);
    let far_out = mesh.signed_distance(&Point3::new(0.0, 0.0, 3.0), SignMode::PseudoNormal, 0.1);
    assert_eq!(far_out.distance, f64::INFINITY);
    assert!(far_out.closest.is_none());
    let deep_in = mesh.signed_distance(&Point3::new(0.1, 0.0, 0.0), SignMode::PseudoNormal, 0.1);
    assert_eq!(deep_in.distance, f64::NEG_INFINITY);
}

#[test]
fn warm_started_batches_equal_single_queries_for_any_thread_count() {
    let mesh = common::mesh(sphere(0.1, 24, 48));
    let mut rng = Rng(5);
    let points: Vec<[f64; 3]> = (0..5000).map(|_| rng.point(-0.15, 0.15)).collect();
    let single: Vec<f64> = points
        .iter()
        .map(|p| {
            mesh.signed_distance(&point(*p), SignMode::PseudoNormal, f64::INFINITY)
                .distance
        })
        .collect();
    for threads in [1, 2, 3] {
        _geom::parallel::set_num_threads(threads);
        let batch = mesh
            .signed_distance_batch(&points, SignMode::PseudoNormal, f64::INFINITY)
            .unwrap();
        assert_eq!(batch.distance, single, "threads = {threads}");
    }
    _geom::parallel::set_num_threads(0);
}

#[test]
fn fast_winding_number_is_close_to_the_exact_sum() {
    let (v, f) = sphere(0.1, 24, 48);
    let mesh = common::mesh((v.clone(), f.clone()));
    let vertices: Vec<Point3> = mesh.vertices().to_vec();
    let faces: Vec<[u32; 3]> = mesh.faces().to_vec();
    let mut rng = Rng(9);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let p = point(rng.point(-0.3, 0.3));
        let fast = mesh.winding_number(&p);
        let exact: f64 = faces
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                _geom::triangle::solid_angle(&p, &a, &b, &c)
            })
            .sum::<f64>()
            / (4.0 * std::f64::consts::PI);
        worst = worst.max((fast - exact).abs());
        let inside = p.coords.norm() < 0.099;
        let outside = p.coords.norm() > 0.101;
        if inside {
            assert!((exact - 1.0).abs() < 1e-9);
        }
        if outside {
            assert!(exact.abs() < 1e-9);
        }
    }
    println!("worst fast winding number error: {worst}");
    assert!(worst < 0.01, "fast winding number off by {worst}");
}
