//! The C ABI: the only place with `extern "C"` and `unsafe`. One file per handle, plus
//! `status` (codes, last error, the guard), `args` (pointer checks) and `version`. (The
//! one other `unsafe` block of the crate, the numerics' huge-page advice, is
//! `linalg::pages`, beside the numerics that use it.)
//!
//! Every export runs inside one of the guards of `status` (`guard` for fallible calls,
//! which also moves the work onto libldf's own thread pool, see `threads`), so no panic
//! crosses the boundary and every failure sets the calling thread's message.

// The pointer contract of every export is the same and is stated once, in the header's
// conventions block and the README ("API conventions"), not per function.
#![allow(clippy::missing_safety_doc)]

mod args;
pub mod codebook;
pub mod collection;
pub mod dbn;
pub mod dense;
pub mod features;
pub mod geodesic;
pub mod matches;
pub mod mesh;
pub mod model;
pub mod progress;
pub mod recognizer;
pub mod signatures;
pub mod spectrum;
pub mod status;
pub mod threads;
pub mod tuning;
pub mod version;

pub use codebook::*;
pub use dbn::*;
pub use dense::*;
pub use features::*;
pub use geodesic::*;
pub use matches::*;
pub use mesh::*;
pub use model::*;
pub use progress::LdfProgressFn;
pub use recognizer::*;
pub use signatures::*;
pub use spectrum::*;
pub use status::*;
pub use threads::{ldf_num_threads, ldf_set_num_threads};
pub use tuning::*;
pub use version::*;
