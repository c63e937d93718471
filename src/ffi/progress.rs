//! The C progress/cancel callback and its adapter to [`crate::progress::Progress`].

use std::ffi::c_void;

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
