//! The C progress/cancel callback and its adapter to [`crate::progress::Progress`].

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Error, Result};
use crate::progress::{NoProgress, Progress};

/// A progress callback: `fraction` in `[0, 1]`, non-decreasing, an estimate. Return 0 to
/// go on, anything else to cancel: the call then returns `LDF_ERR_CANCELLED` and caches
/// nothing. It is called from a libldf worker thread (not necessarily the caller's),
/// never from two threads at once, at most about 1000 times per solve.
pub type LdfProgressFn = Option<unsafe extern "C" fn(fraction: f64, user_data: *mut c_void) -> i32>;

/// A C callback as a [`Progress`] sink.
struct CallbackProgress {
    callback: unsafe extern "C" fn(f64, *mut c_void) -> i32,
    user_data: *mut c_void,
}

// SAFETY: the header documents that the callback runs on a libldf worker thread; the
// caller promises that it and its user_data may be used from there. `Tracker` never
// calls it from two threads at once.
unsafe impl Sync for CallbackProgress {}

impl Progress for CallbackProgress {
    fn report(&self, fraction: f64) -> bool {
        // SAFETY: the caller's function pointer with the caller's own user_data.
        unsafe { (self.callback)(fraction, self.user_data) == 0 }
    }
}

/// The sink for a caller's optional callback (NULL = no reports).
pub(crate) fn progress_sink(callback: LdfProgressFn, user_data: *mut c_void) -> Box<dyn Progress> {
    match callback {
        Some(callback) => Box::new(CallbackProgress {
            callback,
            user_data,
        }),
        None => Box::new(NoProgress),
    }
}

/// A caller's optional callback that remembers a cancel request, for calls whose last
/// report (at 1.0) comes after their last check: [`Watched::finish`] turns a request
/// the computation did not see into `Error::Cancelled`, so a callback that returns
/// nonzero always gets `LDF_ERR_CANCELLED` and nothing made, as the header promises.
pub(crate) struct Watched {
    sink: Box<dyn Progress>,
    cancelled: AtomicBool,
}

impl Watched {
    pub(crate) fn new(callback: LdfProgressFn, user_data: *mut c_void) -> Watched {
        Watched {
            sink: progress_sink(callback, user_data),
            cancelled: AtomicBool::new(false),
        }
    }

    /// `result`, unless the callback asked to stop; `what` names the call.
    pub(crate) fn finish<T>(&self, result: Result<T>, what: &str) -> Result<T> {
        let value = result?;
        if self.cancelled.load(Ordering::Relaxed) {
            return Err(Error::Cancelled(format!(
                "{what} was cancelled by the progress callback"
            )));
        }
        Ok(value)
    }
}

impl Progress for Watched {
    fn report(&self, fraction: f64) -> bool {
        let go_on = self.sink.report(fraction);
        if !go_on {
            self.cancelled.store(true, Ordering::Relaxed);
        }
        go_on
    }
}
