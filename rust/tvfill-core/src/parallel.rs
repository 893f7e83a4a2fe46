//! Running work on a chosen number of threads.
//!
//! Rayon's global pool cannot be resized, so callers that ask for a thread count get a
//! pool of that size, built once and kept. Pools are rebuilt after a `fork` (a child process
//! inherits the pool's handle but not its threads, and would wait forever on it).
//!
//! Small work runs on the calling thread itself: handing it to a pool's thread and waking the
//! caller again costs more than the work (from Python, a knn of 80 queries among 500 points:
//! 50-140 µs per call through a pool, against the few µs of the search; filling the holes of a
//! 100k-point scan makes about 1,500 such calls).

use std::cell::OnceCell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::{Error, Result};

struct Pools {
    pid: u32,
    by_size: HashMap<usize, Arc<ThreadPool>>,
}

fn pool(threads: usize) -> Result<Arc<ThreadPool>> {
    static POOLS: OnceLock<Mutex<Pools>> = OnceLock::new();
    let pools = POOLS.get_or_init(|| Mutex::new(Pools { pid: std::process::id(), by_size: HashMap::new() }));
    let mut pools = pools.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if pools.pid != std::process::id() {
        pools.pid = std::process::id();
        pools.by_size.clear();
    }
    if let Some(found) = pools.by_size.get(&threads) {
        return Ok(found.clone());
    }
    let built = ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Threads { message: format!("cannot start {threads} worker threads: {e}") })?;
    let built = Arc::new(built);
    pools.by_size.insert(threads, built.clone());
    Ok(built)
}

/// Runs `work` on `threads` worker threads (`None`: one per core).
pub fn with_threads<R: Send>(threads: Option<usize>, work: impl FnOnce() -> R + Send) -> Result<R> {
    let threads = match threads {
        Some(0) => return Err(Error::parameter("workers must be at least 1")),
        Some(n) => n,
        None => cores(),
    };
    Ok(pool(threads)?.install(work))
}

/// Work of less than this many neighbour visits (about 20 ns each) runs on the calling thread:
/// a pool's hand-off costs about as much as 0.1-0.2 ms of work (see the module docs).
pub const SMALL_WORK: usize = 10_000;

/// [`with_threads`] for work of about `cost` neighbour visits: on the calling thread alone
/// when that is less than [`SMALL_WORK`] and at most one thread or none in particular was
/// asked for. The result is the same either way (every parallel loop here is independent of
/// the thread count).
pub fn with_threads_for<R: Send>(
    threads: Option<usize>,
    cost: usize,
    work: impl FnOnce() -> R + Send,
) -> Result<R> {
    if cost < SMALL_WORK && matches!(threads, None | Some(1)) {
        on_this_thread(work)
    } else {
        with_threads(threads, work)
    }
}

/// At most this many threads get a pool of their own ([`on_this_thread`]). Such a pool is never
/// freed, not even when its thread ends (about 8 KB a thread), so a program
/// that starts a thread per call would grow without bound; past this many, small work goes to
/// the shared one-thread pool instead (the same results, with a hand-off's cost).
const OWN_POOLS_MAX: usize = 64;

/// Runs `work` in a one-thread pool whose thread is the caller's own, so that nothing is handed
/// over. Such a pool is built once per calling thread, for the first [`OWN_POOLS_MAX`] threads.
/// Where the caller has none (or cannot join one: it works for a pool already), the work goes
/// to `with_threads(Some(1))`.
fn on_this_thread<R: Send>(work: impl FnOnce() -> R + Send) -> Result<R> {
    static OWN_POOLS: AtomicUsize = AtomicUsize::new(0);
    thread_local! {
        static HERE: OnceCell<Option<ThreadPool>> = const { OnceCell::new() };
    }
    HERE.with(|here| {
        let own = here.get_or_init(|| {
            let earlier = OWN_POOLS.fetch_add(1, Ordering::Relaxed);
            (earlier < OWN_POOLS_MAX)
                .then(|| ThreadPoolBuilder::new().num_threads(1).use_current_thread().build().ok())
                .flatten()
        });
        match own {
            Some(pool) => Ok(pool.install(work)),
            None => with_threads(Some(1), work),
        }
    })
}

fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_work_on_more_threads_than_own_pools_gives_the_same_results() {
        use rayon::prelude::*;
        let sum = || (0..1000u64).into_par_iter().map(|i| i * i).sum::<u64>();
        let expected = sum();
        // Threads one after another, more than get a pool of their own.
        for _ in 0..OWN_POOLS_MAX + 8 {
            let got = std::thread::spawn(move || with_threads_for(None, 1, sum).unwrap()).join().unwrap();
            assert_eq!(got, expected);
        }
    }
}
