//! Code shared by the `evaluate`, `demo` and `dense_eval` examples (included with `#[path]`).
#![allow(dead_code)]

pub mod dataset;
pub mod dense;
pub mod pipeline;
pub mod plot;
pub mod ply;
pub mod render;
pub mod score;
