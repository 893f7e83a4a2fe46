//! Running work on a chosen number of threads.
//!
//! Rayon's global pool cannot be resized, so callers that ask for a thread count get a
//! pool of that size, built once and kept. Pools are rebuilt after a `fork` (a child process
//! inherits the pool's handle but not its threads, and would wait forever on it).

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
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    Ok(pool(threads)?.install(work))
}
