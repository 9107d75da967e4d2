//! Batch outputs are allocated fallibly: a size the allocator refuses is an error, not an abort.
#![allow(clippy::pedantic)] // test code
mod common;

use _geom::error::{try_collect, try_filled, try_with_capacity};
use _geom::GeomError;

#[test]
fn an_impossible_allocation_is_an_out_of_memory_error() {
    // More bytes than `isize::MAX` (capacity overflow), then a size no allocator grants
    // (2^61 bytes: far beyond any address space).
    let overflow = try_with_capacity::<[f64; 3]>("the closest points", usize::MAX / 8).unwrap_err();
    assert_eq!(
        overflow,
        GeomError::OutOfMemory {
            what: "the closest points",
            count: usize::MAX / 8,
            bytes: usize::MAX,
        }
    );
    let refused = try_filled("the distances", 1usize << 58, 0.0f64).unwrap_err();
    assert_eq!(
        refused,
        GeomError::OutOfMemory {
            what: "the distances",
            count: 1 << 58,
            bytes: 1 << 61,
        }
    );
    assert_eq!(
        refused.to_string(),
        "not enough memory for the distances of 288230376151711744 rows \
         (2305843009213693952 bytes); query fewer rows at a time"
    );
}

#[test]
fn a_possible_allocation_has_exactly_the_room_asked_for() {
    let v: Vec<u32> = try_with_capacity("x", 1000).unwrap();
    assert!(v.is_empty() && v.capacity() == 1000);
    assert_eq!(try_filled("x", 3, 7u8).unwrap(), vec![7, 7, 7]);
    assert_eq!(
        try_collect("x", (0..4).map(|i| i * i)).unwrap(),
        vec![0, 1, 4, 9]
    );
}

#[test]
fn batches_still_answer_through_the_fallible_path() {
    // Serial and parallel sizes: both collect into vectors reserved up front.
    let mesh = common::mesh(common::cuboid([0.5, 0.5, 0.5]));
    for n in [0, 10, 2000] {
        let points: Vec<[f64; 3]> = (0..n).map(|i| [0.0, 0.0, 2.0 + i as f64]).collect();
        let sd = mesh
            .signed_distance_batch(&points, _geom::SignMode::PseudoNormal, f64::INFINITY)
            .unwrap();
        assert_eq!(sd.distance.len(), n);
        for (i, d) in sd.distance.iter().enumerate() {
            assert!((d - (1.5 + i as f64)).abs() < 1e-12);
        }
        assert_eq!(mesh.winding_number_batch(&points).unwrap().len(), n);
    }
}
