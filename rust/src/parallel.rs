//! The engine's thread pool: one switch for how many threads batch queries use.
//!
//! The count comes from `set_num_threads`, else the `CAMS_NUM_THREADS` environment variable,
//! else the number of cores. Small batches run on the calling thread.

use std::sync::{Arc, OnceLock, RwLock};

use rayon::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// Batches smaller than this run serially: spawning costs more than it saves.
const MIN_PARALLEL_BATCH: usize = 512;

fn pool_slot() -> &'static RwLock<Option<Arc<ThreadPool>>> {
    static POOL: OnceLock<RwLock<Option<Arc<ThreadPool>>>> = OnceLock::new();
    POOL.get_or_init(|| RwLock::new(None))
}

fn default_threads() -> usize {
    std::env::var("CAMS_NUM_THREADS")
        .ok()
        .and_then(|s| s.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
}

fn build_pool(threads: usize) -> Option<Arc<ThreadPool>> {
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("cams-geom-{i}"))
        .build()
        .ok()
        .map(Arc::new)
}

/// Sets how many threads batch queries use (`0` means: back to the default).
pub fn set_num_threads(threads: usize) {
    let threads = if threads == 0 {
        default_threads()
    } else {
        threads
    };
    let mut slot = pool_slot()
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    *slot = build_pool(threads);
}

/// How many threads batch queries use.
#[must_use]
pub fn num_threads() -> usize {
    current_pool().map_or(1, |p| p.current_num_threads())
}

fn current_pool() -> Option<Arc<ThreadPool>> {
    if let Some(pool) = pool_slot()
        .read()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .as_ref()
    {
        return Some(Arc::clone(pool));
    }
    let mut slot = pool_slot()
        .write()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if slot.is_none() {
        *slot = build_pool(default_threads());
    }
    slot.clone()
}

/// Maps `f` over `0..n` on the engine's pool, in order.
pub fn map_indices<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    let pool = if n >= MIN_PARALLEL_BATCH {
        current_pool()
    } else {
        None
    };
    match pool {
        Some(pool) if pool.current_num_threads() > 1 => {
            pool.install(|| (0..n).into_par_iter().with_min_len(64).map(&f).collect())
        }
        _ => (0..n).map(f).collect(),
    }
}

/// Runs `f` over the indices in `order` on the pool, then hands each `(index, result)` to
/// `sink` on the calling thread, in `order`.
///
/// Visiting spatially sorted queries in order keeps the BVH nodes they touch in cache.
pub fn for_each_in_order<T: Send>(
    order: &[u32],
    f: impl Fn(usize) -> T + Sync + Send,
    mut sink: impl FnMut(usize, T),
) {
    let pool = if order.len() >= MIN_PARALLEL_BATCH {
        current_pool()
    } else {
        None
    };
    let results: Vec<T> = match pool {
        Some(pool) if pool.current_num_threads() > 1 => pool.install(|| {
            order
                .par_iter()
                .with_min_len(64)
                .map(|&i| f(i as usize))
                .collect()
        }),
        _ => order.iter().map(|&i| f(i as usize)).collect(),
    };
    for (&i, value) in order.iter().zip(results) {
        sink(i as usize, value);
    }
}
