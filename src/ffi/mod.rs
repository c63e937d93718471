//! The C ABI: the only place with `extern "C"` and `unsafe`. One file per handle, plus
//! `status` (codes, last error, the guard), `args` (pointer checks) and `version`; and
//! `pages`, the one system call the numerics make (huge-page advice for their large
//! buffers), here because it needs `unsafe`.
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
mod pages;
pub mod progress;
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
pub(crate) use pages::zeroed_huge;
pub use progress::LdfProgressFn;
pub use signatures::*;
pub use spectrum::*;
pub use status::*;
pub use threads::{ldf_num_threads, ldf_set_num_threads};
pub use tuning::*;
pub use version::*;
