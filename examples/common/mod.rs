//! Code shared by the `evaluate` and `demo` examples (included with `#[path]`).
#![allow(dead_code)]

pub mod dataset;
pub mod pipeline;
pub mod plot;
pub mod ply;
pub mod render;
pub mod score;
