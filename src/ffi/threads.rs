//! libldf's own worker threads. Every fallible export runs its body on this pool, so the
//! library never configures, or competes for, the host's global rayon pool, and the host
//! chooses how many threads libldf uses (`ldf_set_num_threads`). Results do not depend
//! on the thread count.

use std::cell::Cell;
use std::sync::{Arc, RwLock};

use rayon::{ThreadPool, ThreadPoolBuilder};

use super::status::{guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};

/// Above this, a thread count is taken for a mistake rather than a wish.
const MAX_THREADS: usize = 1024;

static POOL: RwLock<Option<Arc<ThreadPool>>> = RwLock::new(None);

thread_local! {
    static IS_WORKER: Cell<bool> = const { Cell::new(false) };
}

/// Whether the current thread is one of libldf's workers.
pub(crate) fn is_worker() -> bool {
    IS_WORKER.with(|w| w.get())
}

fn build(threads: usize) -> Result<ThreadPool> {
    // 0 lets rayon choose: RAYON_NUM_THREADS if set, else one thread per core.
    ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("ldf-worker-{i}"))
        .start_handler(|_| IS_WORKER.with(|w| w.set(true)))
        .build()
        .map_err(|e| Error::InvalidArgument(format!("cannot start {threads} worker threads: {e}")))
}

fn pool() -> Result<Arc<ThreadPool>> {
    if let Some(p) = POOL.read().unwrap_or_else(|e| e.into_inner()).as_ref() {
        return Ok(p.clone());
    }
    let mut slot = POOL.write().unwrap_or_else(|e| e.into_inner());
    if slot.is_none() {
        *slot = Some(Arc::new(build(0)?));
    }
    Ok(slot.as_ref().expect("just set").clone())
}

/// Moves a value to another thread and back. Sound here because `ThreadPool::install`
/// blocks the calling thread until the job has finished: the job, and whatever it points
/// to (the caller's arrays), is used by one thread at a time and outlives the call. The
/// jobs never touch thread-affine state of the calling thread (the error message is set
/// by the caller after `install` returns).
struct CrossThread<T>(T);
// SAFETY: see above; only `run_on_pool` constructs it, around a blocking `install`.
unsafe impl<T> Send for CrossThread<T> {}

/// Runs `job` on libldf's pool and returns its result; inline if already on it.
pub(crate) fn run_on_pool<R>(job: impl FnOnce() -> R) -> Result<R> {
    if is_worker() {
        return Ok(job());
    }
    let pool = pool()?;
    let job = CrossThread(job);
    let out = pool.install(move || {
        let job = job;
        CrossThread((job.0)())
    });
    Ok(out.0)
}

/// Sets how many worker threads libldf uses for its parallel work: `n >= 1` threads, or
/// 0 for the default (the `RAYON_NUM_THREADS` environment variable if set, else one per
/// core). Calls already running finish on the threads they started with; later calls
/// use the new setting. Results are bitwise identical whatever the thread count.
/// `n > 1024`: `LDF_ERR_INVALID_ARG`. Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_set_num_threads(n: usize) -> LdfStatus {
    guard_here(|| {
        if n > MAX_THREADS {
            return Err(Error::InvalidArgument(format!(
                "{n} threads requested; at most {MAX_THREADS} (0 means the default)"
            )));
        }
        let fresh = Arc::new(build(n)?);
        *POOL.write().unwrap_or_else(|e| e.into_inner()) = Some(fresh);
        Ok(())
    })
}

/// The number of worker threads libldf's parallel work runs on (starting the pool with
/// the default size if nothing has used it yet); 0 if it cannot be started.
/// Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_num_threads() -> usize {
    guard_or_here(0, || pool().map(|p| p.current_num_threads()).unwrap_or(0))
}
