//! A forked child runs parallel batches instead of waiting forever on its parent's pool.
//!
//! The only test in this binary on purpose: `fork()` copies the memory of every thread, so no
//! other test may be running batches (and holding the engine's locks) when it forks.
#![allow(clippy::pedantic)] // test code
mod common;

use std::time::{Duration, Instant};

use _geom::parallel::{num_threads, set_num_threads, MIN_PARALLEL_BATCH};
use _geom::{Mesh, SignMode};

/// A child that takes longer than this is stuck (a batch takes milliseconds).
const CHILD_TIMEOUT: Duration = Duration::from_secs(20);

const BATCH: usize = 2000;

fn query_points() -> Vec<[f64; 3]> {
    (0..BATCH)
        .map(|i| {
            let t = i as f64 / BATCH as f64;
            [
                0.3 * (40.0 * t).sin(),
                0.3 * (23.0 * t).cos(),
                0.6 * t - 0.3,
            ]
        })
        .collect()
}

fn distances(mesh: &Mesh, points: &[[f64; 3]]) -> Vec<f64> {
    mesh.signed_distance_batch(points, SignMode::PseudoNormal, f64::INFINITY)
        .unwrap()
        .distance
}

/// Forks; the child runs `child` (exit status 0 when it returns true) and the parent waits
/// for it, killing it after [`CHILD_TIMEOUT`]. Returns the child's exit status.
fn in_forked_child(child: impl FnOnce() -> bool) -> i32 {
    // SAFETY: the child only runs engine code (which allocates; glibc's malloc is fork-safe)
    // and leaves with `_exit`, never returning into the test harness.
    let pid = unsafe { libc::fork() };
    assert!(pid >= 0, "fork failed");
    if pid == 0 {
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(child)).unwrap_or(false);
        // SAFETY: ends the child at once, without running the parent's atexit handlers.
        unsafe { libc::_exit(if ok { 0 } else { 1 }) };
    }
    let start = Instant::now();
    loop {
        let mut status = 0;
        // SAFETY: waits on our own child; `status` outlives the call.
        let done = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
        assert!(done >= 0, "waitpid failed");
        if done == pid {
            assert!(libc::WIFEXITED(status), "the child died: status {status}");
            return libc::WEXITSTATUS(status);
        }
        if start.elapsed() > CHILD_TIMEOUT {
            // SAFETY: kills and reaps our own child.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
                libc::waitpid(pid, &mut status, 0);
            }
            panic!(
                "the forked child hung on a {BATCH}-point batch (killed after {CHILD_TIMEOUT:?})"
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_forked_child_runs_parallel_batches() {
    const {
        assert!(
            BATCH >= MIN_PARALLEL_BATCH,
            "the batch must take the parallel path"
        )
    };
    let mesh = common::mesh(common::sphere(0.25, 16, 32));
    let points = query_points();

    // 1. The parent only chose a thread count, then forked.
    set_num_threads(2);
    // The serial reference, query by query: the parent builds no pool before it forks.
    let expected: Vec<f64> = points
        .iter()
        .map(|p| {
            mesh.signed_distance(
                &_geom::math::point(*p),
                SignMode::PseudoNormal,
                f64::INFINITY,
            )
            .distance
        })
        .collect();
    let status = in_forked_child(|| num_threads() == 2 && distances(&mesh, &points) == expected);
    assert_eq!(status, 0, "after set_num_threads only");

    // 2. The parent ran a parallel batch (its pool's threads are live), then forked; the child
    //    forks again after its own batch, and the grandchild gets a pool of its own too.
    assert_eq!(distances(&mesh, &points), expected);
    let status = in_forked_child(|| {
        distances(&mesh, &points) == expected
            && in_forked_child(|| distances(&mesh, &points) == expected) == 0
    });
    assert_eq!(status, 0, "after a parallel batch");

    // 3. The parent's pool is untouched by its children.
    assert_eq!(num_threads(), 2);
    assert_eq!(distances(&mesh, &points), expected);
    set_num_threads(0);
}
