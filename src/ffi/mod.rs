//! The C ABI: the only place with `extern "C"` and `unsafe`. One file per handle, plus
//! `status` (codes, last error, the guard), `args` (pointer checks) and `version`.
//!
//! Every export runs inside `status::guard` (or `guard_or` for the few that cannot fail),
//! so no panic crosses the boundary and every failure sets this thread's message.

// The pointer contract of every export is the same and is stated once, in the header's
// conventions block and the README ("API conventions"), not per function.
#![allow(clippy::missing_safety_doc)]

mod args;
pub mod mesh;
pub mod status;
pub mod version;

pub use mesh::*;
pub use status::*;
pub use version::*;
