//! Running work on a chosen number of threads.
//!
//! Rayon's global pool cannot be resized, so callers that ask for a thread count get a
//! pool of that size, built once and kept. Pools are rebuilt after a `fork` (a child process
//! inherits the pool's handle but not its threads, and would wait forever on it).
//!
//! Small work runs on the calling thread itself: handing it to a pool's thread and waking the
//! caller again cost more than the work (measured from Python, a knn of 80 queries among 500
//! points: 50-140 µs per call through a pool, against the few µs of the search; filling the
//! holes of a 100k-point scan makes about 1,500 such calls).

use std::cell::OnceCell;
use std::collections::HashMap;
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
        .map_err(|e| Error::invalid(format!("cannot start {threads} worker threads: {e}")))?;
    let built = Arc::new(built);
    pools.by_size.insert(threads, built.clone());
    Ok(built)
}

/// Runs `work` on `threads` worker threads (`None`: one per core).
pub fn with_threads<R: Send>(threads: Option<usize>, work: impl FnOnce() -> R + Send) -> Result<R> {
    let threads = match threads {
        Some(0) => return Err(Error::invalid("workers must be at least 1")),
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

/// Runs `work` in a one-thread pool whose thread is the caller's own, so that nothing is handed
/// over. Such a pool is built once per calling thread (and kept while the thread lives: rayon
/// cannot release it). Where the caller cannot join a pool (it works for one already), the
/// work goes to `with_threads(Some(1))`.
fn on_this_thread<R: Send>(work: impl FnOnce() -> R + Send) -> Result<R> {
    thread_local! {
        static HERE: OnceCell<Option<ThreadPool>> = const { OnceCell::new() };
    }
    HERE.with(|here| {
        match here.get_or_init(|| ThreadPoolBuilder::new().num_threads(1).use_current_thread().build().ok()) {
            Some(pool) => Ok(pool.install(work)),
            None => with_threads(Some(1), work),
        }
    })
}

fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}
