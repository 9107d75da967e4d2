//! The engine's thread pool: one switch for how many threads batch queries use.
//!
//! The count comes from [`set_num_threads`], else the number of cores. Small batches run on the
//! calling thread. The pool is built on first use and rebuilt in a forked child (see
//! [`current_pool`]).

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use rayon::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::error::{try_with_capacity, GeomError};

/// Batches smaller than this run serially: spawning costs more than it saves.
pub const MIN_PARALLEL_BATCH: usize = 512;

/// A pool and the process that built it.
struct OwnedPool {
    pid: u32,
    pool: Arc<ThreadPool>,
}

struct PoolState {
    /// Threads asked for by [`set_num_threads`]; `None`: one per core.
    requested: Option<usize>,
    /// Built lazily by the first parallel batch.
    pool: Option<OwnedPool>,
}

static STATE: Mutex<PoolState> = Mutex::new(PoolState {
    requested: None,
    pool: None,
});

fn state() -> MutexGuard<'static, PoolState> {
    // The state stays consistent whatever panicked while it was held: every write is one store.
    STATE.lock().unwrap_or_else(PoisonError::into_inner)
}

fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

fn build_pool(threads: usize) -> Option<Arc<ThreadPool>> {
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("cams-geom-{i}"))
        .build()
        .ok()
        .map(Arc::new)
}

/// Sets how many threads batch queries use (`0` means: back to one per core).
///
/// The pool itself is (re)built by the next parallel batch.
pub fn set_num_threads(threads: usize) {
    let stale = {
        let mut state = state();
        state.requested = (threads > 0).then_some(threads);
        state.pool.take()
    };
    if let Some(stale) = stale {
        retire(stale);
    }
}

/// How many threads batch queries use (1 when no pool can be started).
#[must_use]
pub fn num_threads() -> usize {
    current_pool().map_or(1, |p| p.current_num_threads())
}

/// Drops a pool of this process; forgets one inherited through `fork()`.
///
/// A forked child inherits the pool's memory but none of its threads. Dropping it would signal
/// those threads through locks and condition variables copied in whatever state the parent's
/// threads left them, so the child leaks it instead (a few kilobytes, once per fork).
fn retire(owned: OwnedPool) {
    if owned.pid == std::process::id() {
        drop(owned);
    } else {
        std::mem::forget(owned);
    }
}

/// The pool of this process, built on first use.
///
/// Fork safety: a child created by `fork()` (multiprocessing, torch's `DataLoader` workers)
/// inherits a pool whose threads exist only in the parent, and a batch handed to it waits
/// forever. So the pool records the id of the process that built it, and a process that finds
/// someone else's pool builds its own (with the thread count asked for before the fork).
///
/// Why the process id rather than a `pthread_atfork` child handler that clears the pool: it
/// needs no `unsafe` FFI and no handler registered before the first fork, and it sees every
/// way a child can be created, including `clone` calls that skip the atfork handlers. Its cost
/// is one `getpid` per parallel batch (nanoseconds against a batch of at least 512 queries).
/// A child's id differs from its living parent's, so a child never takes its parent's pool for
/// its own. (The one gap: a grandchild that is given the id of a grandparent that has exited,
/// through a middle process that forked without ever running a parallel batch.)
///
/// The lock is held only to read or store the pool, never while a pool is built or used, so
/// a thread forking while another runs a batch leaves the child a free lock.
fn current_pool() -> Option<Arc<ThreadPool>> {
    let pid = std::process::id();
    let (threads, inherited) = {
        let mut state = state();
        match &state.pool {
            Some(owned) if owned.pid == pid => return Some(Arc::clone(&owned.pool)),
            _ => (
                state.requested.unwrap_or_else(default_threads),
                state.pool.take(),
            ),
        }
    };
    if let Some(inherited) = inherited {
        retire(inherited);
    }
    let built = build_pool(threads)?;
    let mut state = state();
    match &state.pool {
        // Another thread of this process built one meanwhile: use it, drop ours.
        Some(owned) if owned.pid == pid => Some(Arc::clone(&owned.pool)),
        _ => {
            state.pool = Some(OwnedPool {
                pid,
                pool: Arc::clone(&built),
            });
            Some(built)
        }
    }
}

/// The pool to run a batch of `n` queries on, or `None` to run it on the calling thread.
fn pool_for(n: usize) -> Option<Arc<ThreadPool>> {
    if n < MIN_PARALLEL_BATCH {
        return None;
    }
    current_pool().filter(|pool| pool.current_num_threads() > 1)
}

/// Runs `f` on the engine's pool when `n` items of work are worth it and the pool has more
/// than one thread, else on the calling thread. Inside `f`, [`join`] runs its halves in
/// parallel.
pub(crate) fn install<R: Send>(n: usize, f: impl FnOnce() -> R + Send) -> R {
    match pool_for(n) {
        Some(pool) => pool.install(f),
        None => f(),
    }
}

/// `rayon::join` on a pool's thread (inside [`install`]); one after the other anywhere else,
/// so the engine never starts rayon's global pool (which a forked child could not use).
pub(crate) fn join<RA: Send, RB: Send>(
    a: impl FnOnce() -> RA + Send,
    b: impl FnOnce() -> RB + Send,
) -> (RA, RB) {
    if rayon::current_thread_index().is_some() {
        rayon::join(a, b)
    } else {
        (a(), b())
    }
}

/// Maps `f` over `0..n` on the engine's pool, in order.
///
/// # Errors
/// [`GeomError::OutOfMemory`] when the `n` results do not fit in memory.
pub fn map_indices<T: Send>(
    n: usize,
    f: impl Fn(usize) -> T + Sync + Send,
) -> Result<Vec<T>, GeomError> {
    let mut out = try_with_capacity("the results", n)?;
    match pool_for(n) {
        // `collect_into_vec` fills the reserved capacity without reallocating.
        Some(pool) => pool.install(|| {
            (0..n)
                .into_par_iter()
                .with_min_len(64)
                .map(&f)
                .collect_into_vec(&mut out);
        }),
        None => out.extend((0..n).map(f)),
    }
    Ok(out)
}

/// Runs `f` over the indices in `order` on the pool, then hands each `(index, result)` to
/// `sink` on the calling thread, in `order`.
///
/// Visiting spatially sorted queries in order keeps the BVH nodes they touch in cache.
///
/// # Errors
/// [`GeomError::OutOfMemory`] when the results do not fit in memory.
pub fn for_each_in_order<T: Send>(
    order: &[u32],
    f: impl Fn(usize) -> T + Sync + Send,
    mut sink: impl FnMut(usize, T),
) -> Result<(), GeomError> {
    let mut results: Vec<T> = try_with_capacity("the results", order.len())?;
    match pool_for(order.len()) {
        Some(pool) => pool.install(|| {
            order
                .par_iter()
                .with_min_len(64)
                .map(|&i| f(i as usize))
                .collect_into_vec(&mut results);
        }),
        None => results.extend(order.iter().map(|&i| f(i as usize))),
    }
    for (&i, value) in order.iter().zip(results) {
        sink(i as usize, value);
    }
    Ok(())
}
