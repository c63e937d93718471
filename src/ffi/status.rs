//! Status codes, the per-thread last-error message, and the one guard every export
//! goes through (null checks, panic capture, status mapping).

use std::cell::{Cell, RefCell};
use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Mutex, Once};

use super::threads;
use crate::error::Error;

/// The result of every fallible call: `LDF_OK` (0) or one of the `LDF_ERR_*` codes
/// (all positive). Codes are never renumbered or reused.
pub type LdfStatus = i32;

/// Success.
pub const LDF_OK: LdfStatus = 0;
/// A required pointer argument was NULL.
pub const LDF_ERR_NULL: LdfStatus = 1;
/// An argument is outside its documented domain; also a handle that is not live, as far
/// as a tag check can tell. What is detected, exactly: every handle (`LdfMesh`,
/// `LdfCodebook`, `LdfDbn`, `LdfModel`, `LdfFeatures`, `LdfMatches`) carries a tag of its
/// type that creation sets and `*_free` overwrites before releasing the memory, and every
/// call reads the tag before anything else. So `LDF_ERR_INVALID_ARG` (and a no-op from
/// `*_free`) comes for: a zeroed or other fake struct, a handle of another type, and a
/// handle already freed by its `*_free` (a second free, a use after free) while its
/// memory still holds the overwritten tag or the allocator's bookkeeping, which with the
/// common allocators is until a new handle of the same type takes that memory. That last
/// case reads freed memory: it works in practice, is undefined behaviour by the letter,
/// and memory checkers (AddressSanitizer, Valgrind) report it. Not detected, undefined
/// behaviour as with any C library: a pointer to unmapped or unreadable memory (the
/// process crashes, on the calling thread or a libldf worker thread), a misaligned
/// pointer, memory that happens to hold the tag, a freed handle whose memory now holds a
/// new handle of the same type (the call uses that handle; a second free frees it), and a
/// `*_free` racing another call on the same handle. libldf keeps no registry of live
/// handles: a pointer is trusted to be one it handed out.
pub const LDF_ERR_INVALID_ARG: LdfStatus = 2;
/// The mesh cannot be used: no vertices or triangles, a non-finite coordinate, an index
/// out of range, or no usable triangle after cleaning.
pub const LDF_ERR_INVALID_MESH: LdfStatus = 3;
/// A count whose byte size overflows the address space.
pub const LDF_ERR_TOO_LARGE: LdfStatus = 4;
/// An output buffer is smaller than the result; the message gives the size needed.
pub const LDF_ERR_BUFFER_TOO_SMALL: LdfStatus = 5;
/// A file could not be opened or read.
pub const LDF_ERR_IO: LdfStatus = 6;
/// A file's content is malformed (truncated, wrong counts, bad syntax).
pub const LDF_ERR_FORMAT: LdfStatus = 7;
/// A numerical method failed (factorization, convergence).
pub const LDF_ERR_NUMERICAL: LdfStatus = 8;
/// A progress callback asked to stop; nothing was built.
pub const LDF_ERR_CANCELLED: LdfStatus = 9;
/// A bug inside libldf was caught at the boundary; the message says where. Please report it.
pub const LDF_ERR_PANIC: LdfStatus = 10;
/// A file (codebook, network, model) was written by a newer libldf: its format version
/// is above the one this library reads. Upgrade libldf to read it.
pub const LDF_ERR_UNSUPPORTED_VERSION: LdfStatus = 11;

pub(crate) fn status_of(e: &Error) -> LdfStatus {
    match e {
        Error::Null(_) => LDF_ERR_NULL,
        Error::InvalidArgument(_) => LDF_ERR_INVALID_ARG,
        Error::InvalidMesh(_) => LDF_ERR_INVALID_MESH,
        Error::TooLarge(_) => LDF_ERR_TOO_LARGE,
        Error::BufferTooSmall(_) => LDF_ERR_BUFFER_TOO_SMALL,
        Error::Io(_) => LDF_ERR_IO,
        Error::Format(_) => LDF_ERR_FORMAT,
        Error::Numerical(_) => LDF_ERR_NUMERICAL,
        Error::Cancelled(_) => LDF_ERR_CANCELLED,
        Error::Unsupported(_) => LDF_ERR_UNSUPPORTED_VERSION,
    }
}

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
    /// Set while this thread runs the body of an export, so the panic hook stays quiet.
    static IN_GUARD: Cell<bool> = const { Cell::new(false) };
}

/// Where recent panics inside libldf happened, as `(payload, location)`. Global rather
/// than per thread: a panic in a parallel loop happens on one worker and is caught on
/// another. The catcher finds its entry by payload; the list is kept short.
static PANIC_LOCATIONS: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());
const PANIC_LOCATIONS_KEPT: usize = 16;

fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic payload".into())
}

pub(crate) fn set_last_error(message: &str) {
    LAST_ERROR.with(|m| {
        let mut m = m.borrow_mut();
        m.clear();
        m.push_str(message);
    });
}

static HOOK: Once = Once::new();

/// Panics inside libldf calls are reported through the status and message, never on
/// stderr; panics elsewhere in the process go to the hook that was there before.
fn install_panic_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_GUARD.with(|g| g.get()) || threads::is_worker() {
                let place = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                let mut kept = PANIC_LOCATIONS.lock().unwrap_or_else(|e| e.into_inner());
                if kept.len() == PANIC_LOCATIONS_KEPT {
                    kept.remove(0);
                }
                kept.push((payload_text(info.payload()), place));
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `f` on this thread with panics caught; `Err` carries the panic's message.
fn caught<T>(f: impl FnOnce() -> T) -> std::result::Result<T, String> {
    install_panic_hook();
    let was_inside = IN_GUARD.with(|g| g.replace(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    IN_GUARD.with(|g| g.set(was_inside));
    result.map_err(|payload| {
        let text = payload_text(payload.as_ref());
        let mut kept = PANIC_LOCATIONS.lock().unwrap_or_else(|e| e.into_inner());
        let place = kept
            .iter()
            .rposition(|(p, _)| *p == text)
            .map(|i| kept.remove(i).1);
        match place {
            Some(place) => format!("internal error in libldf (please report): {text} at {place}"),
            None => format!("internal error in libldf (please report): {text}"),
        }
    })
}

fn to_status(result: std::result::Result<Result<(), Error>, String>) -> LdfStatus {
    match result {
        Ok(Ok(())) => LDF_OK,
        Ok(Err(e)) => {
            set_last_error(e.message());
            status_of(&e)
        }
        Err(panic) => {
            set_last_error(&panic);
            LDF_ERR_PANIC
        }
    }
}

/// The guard of every fallible export: runs `f` on libldf's worker pool with panics
/// caught, then, back on the calling thread, sets the message and maps it to a status.
pub(crate) fn guard(f: impl FnOnce() -> Result<(), Error>) -> LdfStatus {
    let result = match threads::run_on_pool(|| caught(f)) {
        Ok(r) => r,
        Err(e) => Ok(Err(e)),
    };
    to_status(result)
}

/// As `guard`, but on the calling thread: for calls that must see or change this thread's
/// state, or that manage the pool itself.
pub(crate) fn guard_here(f: impl FnOnce() -> Result<(), Error>) -> LdfStatus {
    to_status(caught(f))
}

/// For the few exports that cannot fail: runs `f` on the calling thread with panics
/// caught, returning `on_panic` (and setting the message) if one happens.
pub(crate) fn guard_or_here<T>(on_panic: T, f: impl FnOnce() -> T) -> T {
    caught(f).unwrap_or_else(|panic| {
        set_last_error(&panic);
        on_panic
    })
}

/// Copies this thread's last failure message into `buf` as a NUL-terminated string,
/// truncated to fit `len` bytes, and returns the length it needs, NUL included (so a
/// return value larger than `len` means it was truncated).
///
/// The message is the one of the most recent call on this thread that returned a
/// failure status; successful calls leave it as it was. With no failure yet it is the
/// empty string (returns 1). `buf` may be NULL (then `len` is ignored and nothing is
/// written): call once with NULL to learn the size. Thread-safe; never fails.
#[no_mangle]
pub unsafe extern "C" fn ldf_last_error(buf: *mut c_char, len: usize) -> usize {
    guard_or_here(0, || {
        LAST_ERROR.with(|m| {
            let m = m.borrow();
            let bytes = m.as_bytes();
            if !buf.is_null() && len > 0 {
                let n = bytes.len().min(len - 1);
                // SAFETY: the caller promises `buf` holds `len` writable bytes; we write n + 1 <= len.
                unsafe {
                    std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf.cast::<u8>(), n);
                    *buf.add(n) = 0;
                }
            }
            bytes.len() + 1
        })
    })
}

/// The name of a status code as a static NUL-terminated string ("LDF_OK",
/// "LDF_ERR_NULL", ...; "LDF_ERR_UNKNOWN" for a value this library does not define).
/// Never NULL, never to be freed. Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_status_name(status: LdfStatus) -> *const c_char {
    guard_or_here(c"LDF_ERR_UNKNOWN".as_ptr(), || status_name(status).as_ptr())
}

fn status_name(status: LdfStatus) -> &'static CStr {
    match status {
        LDF_OK => c"LDF_OK",
        LDF_ERR_NULL => c"LDF_ERR_NULL",
        LDF_ERR_INVALID_ARG => c"LDF_ERR_INVALID_ARG",
        LDF_ERR_INVALID_MESH => c"LDF_ERR_INVALID_MESH",
        LDF_ERR_TOO_LARGE => c"LDF_ERR_TOO_LARGE",
        LDF_ERR_BUFFER_TOO_SMALL => c"LDF_ERR_BUFFER_TOO_SMALL",
        LDF_ERR_IO => c"LDF_ERR_IO",
        LDF_ERR_FORMAT => c"LDF_ERR_FORMAT",
        LDF_ERR_NUMERICAL => c"LDF_ERR_NUMERICAL",
        LDF_ERR_CANCELLED => c"LDF_ERR_CANCELLED",
        LDF_ERR_PANIC => c"LDF_ERR_PANIC",
        LDF_ERR_UNSUPPORTED_VERSION => c"LDF_ERR_UNSUPPORTED_VERSION",
        _ => c"LDF_ERR_UNKNOWN",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn last_error() -> String {
        LAST_ERROR.with(|m| m.borrow().clone())
    }

    #[test]
    fn a_panic_becomes_a_status_and_a_message() {
        let status = guard(|| panic!("boom {}", 7));
        assert_eq!(status, LDF_ERR_PANIC);
        let msg = last_error();
        assert!(msg.contains("boom 7") && msg.contains("status.rs"), "{msg}");
        assert_eq!(guard_or_here(42usize, || panic!("x")), 42);
    }

    #[test]
    fn a_panic_in_a_parallel_loop_is_caught_too() {
        use rayon::prelude::*;
        let status = guard(|| {
            (0..10_000)
                .into_par_iter()
                .for_each(|i| assert!(i != 5_000, "deep {i}"));
            Ok(())
        });
        assert_eq!(status, LDF_ERR_PANIC);
        let msg = last_error();
        assert!(msg.contains("deep 5000"), "{msg}");
    }

    #[test]
    fn guarded_work_runs_on_the_pool_and_the_message_lands_here() {
        let on_worker = std::cell::Cell::new(false);
        let status = guard(|| {
            on_worker.set(threads::is_worker());
            Err(Error::InvalidArgument("seen by the caller".into()))
        });
        assert!(on_worker.get());
        assert_eq!(status, LDF_ERR_INVALID_ARG);
        assert_eq!(last_error(), "seen by the caller");
    }

    #[test]
    fn errors_map_to_their_codes() {
        assert_eq!(guard(|| Err(Error::Format("bad".into()))), LDF_ERR_FORMAT);
        assert_eq!(last_error(), "bad");
        // Success leaves the previous message in place.
        assert_eq!(guard(|| Ok(())), LDF_OK);
        assert_eq!(last_error(), "bad");
    }

    #[test]
    fn last_error_copies_and_truncates() {
        set_last_error("hello");
        let mut buf = [1 as c_char; 4];
        // SAFETY: buf has 4 bytes.
        let need = unsafe { ldf_last_error(buf.as_mut_ptr(), buf.len()) };
        assert_eq!(need, 6);
        assert_eq!(&buf.map(|c| c as u8), b"hel\0");
        // SAFETY: NULL is allowed.
        assert_eq!(unsafe { ldf_last_error(std::ptr::null_mut(), 0) }, 6);
    }
}
