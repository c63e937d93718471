//! Progress reporting and cancellation for long computations (the eigen-solve, and
//! later the geodesic and training loops).
//!
//! A caller hands in a [`Progress`]: it receives a fraction in `[0, 1]` and returns
//! `false` to ask the computation to stop, which then ends with [`Error::Cancelled`]
//! and leaves nothing half-built behind (caches are only filled on success).
//! [`Tracker`] is what the numerics hold: it makes the reported fractions
//! non-decreasing, rate-limits the calls, never calls the sink from two threads at
//! once, and remembers a cancel request so every worker can see it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use crate::error::{Error, Result};

/// A sink for progress reports. `report` returns `true` to go on, `false` to cancel.
/// Called at most once per `Tracker::MIN_STEP` (1e-3) of progress, from one thread at a
/// time, but not necessarily from the thread that started the computation.
pub trait Progress: Sync {
    /// The fraction done, in `[0, 1]`; `false` asks to stop.
    fn report(&self, fraction: f64) -> bool;
}

/// Any `Fn(f64) -> bool + Sync` closure is a progress sink.
impl<F: Fn(f64) -> bool + Sync> Progress for F {
    fn report(&self, fraction: f64) -> bool {
        self(fraction)
    }
}

/// The sink that ignores reports and never cancels.
pub struct NoProgress;

impl Progress for NoProgress {
    fn report(&self, _fraction: f64) -> bool {
        true
    }
}

/// Wraps a [`Progress`] for the numerics: monotone, rate-limited, serialized, sticky
/// cancellation. A sub-range (`span`) maps a stage's own `0..1` into the whole's.
pub struct Tracker<'a> {
    sink: &'a dyn Progress,
    cancelled: AtomicBool,
    /// The last fraction passed to the sink; the lock also serializes the calls.
    last: Mutex<f64>,
}

impl<'a> Tracker<'a> {
    /// Reports closer together than this are dropped (1000 calls at most per run).
    pub(crate) const MIN_STEP: f64 = 1e-3;

    /// A tracker that reports to `sink`.
    pub fn new(sink: &'a dyn Progress) -> Tracker<'a> {
        Tracker {
            sink,
            cancelled: AtomicBool::new(false),
            last: Mutex::new(f64::NEG_INFINITY),
        }
    }

    /// Reports `fraction` (clamped to `[0, 1]`, never below an earlier report) and
    /// returns whether to go on.
    pub fn report(&self, fraction: f64) -> bool {
        if self.is_cancelled() {
            return false;
        }
        let fraction = if fraction.is_nan() {
            0.0
        } else {
            fraction.clamp(0.0, 1.0)
        };
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        let due = fraction >= *last + Self::MIN_STEP || (fraction == 1.0 && *last < 1.0);
        if !due {
            return true;
        }
        *last = fraction;
        let go_on = self.sink.report(fraction);
        if !go_on {
            self.cancelled.store(true, Ordering::Relaxed);
        }
        go_on
    }

    /// Whether the sink has asked to stop.
    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }

    /// Reports the end (1.0) and then [`Tracker::check`]s: the last report is a chance to
    /// cancel like any other, so a computation calls this before it keeps or returns
    /// its result, never a bare `report(1.0)` whose answer is dropped.
    pub fn finish(&self, what: &str) -> Result<()> {
        self.report(1.0);
        self.check(what)
    }

    /// `Err(Error::Cancelled)` once a cancel was asked for.
    pub fn check(&self, what: &str) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled(format!(
                "{what} was cancelled by the progress callback"
            )))
        } else {
            Ok(())
        }
    }
}

/// A stage's own `0..1` mapped onto `start .. start + span` of a whole run's
/// [`Tracker`]: hand it to the stage as its [`Progress`].
pub struct Span<'a, 'b> {
    outer: &'a Tracker<'b>,
    start: f64,
    span: f64,
}

impl<'a, 'b> Span<'a, 'b> {
    /// The part `[start, start + span)` of `outer`'s run: a fraction `f` of the span
    /// reports `start + f * span`.
    pub fn new(outer: &'a Tracker<'b>, start: f64, span: f64) -> Span<'a, 'b> {
        Span { outer, start, span }
    }
}

impl Progress for Span<'_, '_> {
    fn report(&self, fraction: f64) -> bool {
        let f = if fraction.is_nan() {
            0.0
        } else {
            fraction.clamp(0.0, 1.0)
        };
        self.outer.report(self.start + self.span * f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_are_monotone_rate_limited_and_cancel_sticks() {
        let seen = Mutex::new(Vec::new());
        let sink = |f: f64| {
            seen.lock().unwrap().push(f);
            f < 0.5
        };
        let t = Tracker::new(&sink);
        assert!(t.report(0.1));
        assert!(t.report(0.05)); // lower: dropped
        assert!(t.report(0.1000001)); // too close: dropped
        assert!(t.report(f64::NAN)); // NaN reads as 0: dropped
        assert!(!t.report(0.7)); // the sink cancels
        assert!(!t.report(0.9)); // sticky, the sink is not called again
        assert!(t.check("the test").is_err());
        assert_eq!(*seen.lock().unwrap(), vec![0.1, 0.7]);
    }

    #[test]
    fn a_cancel_at_the_final_report_is_an_error() {
        let sink = |f: f64| f < 1.0;
        let t = Tracker::new(&sink);
        assert!(t.report(0.5));
        match t.finish("the test") {
            Err(Error::Cancelled(m)) => assert!(m.contains("the test was cancelled"), "{m}"),
            other => panic!("expected a cancel, got {other:?}"),
        }
        let go_on = |_: f64| true;
        assert!(Tracker::new(&go_on).finish("the test").is_ok());
    }

    #[test]
    fn the_final_report_always_goes_through() {
        let seen = Mutex::new(Vec::new());
        let sink = |f: f64| {
            seen.lock().unwrap().push(f);
            true
        };
        let t = Tracker::new(&sink);
        t.report(0.9995);
        t.report(1.0);
        t.report(1.0);
        assert_eq!(*seen.lock().unwrap(), vec![0.9995, 1.0]);
    }
}
