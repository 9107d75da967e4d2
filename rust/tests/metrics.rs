//! Per-frame penetration, contact and torque kernels.
#![allow(clippy::pedantic)] // test code: readable casts and fixtures over pedantry
mod common;

use _geom::math::{Point3, Pose, Vector3};
use _geom::metrics::{hand_part_frames, Axis, HandPartParams};
use _geom::GeomError;
use _geom::SignMode;
use common::cuboid;

/// The paper's thresholds (the values of `cams/constants.py`).
const PAPER: HandPartParams = HandPartParams {
    penetration_depth: 0.005,
    contact_distance: 0.002,
    sign: SignMode::PseudoNormal,
};

#[test]
fn sunk_points_give_their_exact_depths_and_shares() {
    // A unit box; "hand" points at heights above and below its top face (z = 0.5).
    let mesh = common::mesh(cuboid([0.5, 0.5, 0.5]));
    let heights = [0.6, 0.501, 0.499, 0.494, 0.49, 0.3];
    let hand: Vec<[f64; 3]> = heights.iter().map(|&z| [0.1, -0.1, z]).collect();
    let out =
        hand_part_frames(&mesh, &hand, hand.len(), &[Pose::identity()], None, &PAPER).unwrap();
    let depths: Vec<f64> = heights.iter().map(|z| (0.5 - z).max(0.0)).collect();
    for (got, want) in out.depth.iter().zip(&depths) {
        assert!((got - want).abs() < 1e-12);
    }
    assert_eq!(out.contact, vec![false, true, true, true, true, true]);
    assert!((out.penetrating_share[0] - 3.0 / 6.0).abs() < 1e-15); // 6 mm, 1 cm, 20 cm
    assert!((out.max_depth[0] - 0.2).abs() < 1e-12);
    assert!((out.contact_normals[1] - Vector3::z()).norm() < 1e-12);
}

#[test]
fn a_moving_part_is_tested_in_its_own_frame() {
    let mesh = common::mesh(cuboid([0.5, 0.5, 0.5]));
    let hand = vec![[0.0, 0.0, 1.49], [10.0, 0.0, 0.49]];
    let poses = [
        Pose::translation(0.0, 0.0, 1.0),
        Pose::translation(10.0, 0.0, 0.0),
    ];
    let out = hand_part_frames(&mesh, &hand, 1, &poses, None, &PAPER).unwrap();
    assert!((out.depth[0] - 0.01).abs() < 1e-12 && (out.depth[1] - 0.01).abs() < 1e-12);
    // Contact points come back in the world frame.
    assert!((out.contact_points[0] - Point3::new(0.0, 0.0, 1.5)).norm() < 1e-12);
    assert!((out.contact_points[1] - Point3::new(10.0, 0.0, 0.5)).norm() < 1e-12);
}

#[test]
fn torque_of_a_push_at_the_front_edge_of_a_lid() {
    // A flat "lid" box hinged along the x axis at y = 0, extending to y = 0.3.
    let (v, f) = cuboid([0.2, 0.15, 0.01]);
    let v: Vec<[f64; 3]> = v.iter().map(|p| [p[0], p[1] + 0.15, p[2]]).collect();
    let mesh = common::mesh((v, f));
    let axis = Axis {
        origin: Point3::origin(),
        direction: Vector3::x(),
    };
    // A fingertip touching the underside (normal -z) at the front, y = 0.28: pushing up (+z)
    // gives torque (r x f) . x = (0.28 y) x (+z) . x = +0.28.
    let hand = vec![[0.0, 0.28, -0.011], [0.0, 0.28, 0.0105]];
    let out = hand_part_frames(&mesh, &hand, 2, &[Pose::identity()], Some(&axis), &PAPER).unwrap();
    assert!((out.torque[0] - 0.28).abs() < 1e-9, "{}", out.torque[0]);
    // Pushing down on the top at the same place turns the other way, with the lever arm's
    // offset in z adding no torque about x.
    assert!((out.torque[1] + 0.28).abs() < 1e-9, "{}", out.torque[1]);
}

#[test]
fn mismatched_lengths_and_nan_are_refused() {
    let mesh = common::mesh(cuboid([0.5, 0.5, 0.5]));
    let params = PAPER;
    let err =
        hand_part_frames(&mesh, &[[0.0; 3]; 3], 2, &[Pose::identity()], None, &params).unwrap_err();
    assert!(matches!(
        err,
        GeomError::LengthMismatch {
            expected: 2,
            actual: 3,
            ..
        }
    ));
    let err = hand_part_frames(
        &mesh,
        &[[0.0, f64::NAN, 0.0]],
        1,
        &[Pose::identity()],
        None,
        &params,
    )
    .unwrap_err();
    assert!(matches!(err, GeomError::NonFiniteInput { index: 0, .. }));
    let bad = HandPartParams {
        contact_distance: -1.0,
        ..params
    };
    assert!(hand_part_frames(&mesh, &[[0.0; 3]], 1, &[Pose::identity()], None, &bad).is_err());
}
