//! # libldf
//!
//! Local deep features (Bu et al., *Local deep feature learning framework for 3D shape*,
//! Computers & Graphics 2014) on triangle meshes, for shape correspondence, symmetry
//! detection and recognition, with a C ABI (`include/ldf.h`).
//!
//! This release provides the foundation: [`Mesh`] (validated, cleaned, immutable, with
//! the map back to the caller's numbering), mesh file reading ([`mesh::io`]), and the
//! Laplace–Beltrami operators ([`operators`]).
//!
//! Numerics here are safe Rust; `unsafe` and `extern "C"` live only in `ffi`.

#![deny(unsafe_op_in_unsafe_fn)]

// The compiler holds every module but `ffi` to safe code.
#[deny(unsafe_code)]
pub mod codebook;
#[deny(unsafe_code)]
pub mod container;
#[deny(unsafe_code)]
pub mod dbn;
#[deny(unsafe_code)]
pub mod error;
#[deny(unsafe_code)]
pub mod extract;
pub mod ffi;
#[deny(unsafe_code)]
pub mod finetune;
#[deny(unsafe_code)]
pub mod geodesic;
#[deny(unsafe_code)]
mod identity;
#[deny(unsafe_code)]
pub mod lgabof;
#[deny(unsafe_code)]
pub mod linalg;
#[deny(unsafe_code)]
pub mod matching;
#[deny(unsafe_code)]
pub mod mesh;
#[deny(unsafe_code)]
pub mod model;
#[deny(unsafe_code)]
pub mod operators;
#[deny(unsafe_code)]
pub mod progress;
#[deny(unsafe_code)]
pub mod recognition;
#[deny(unsafe_code)]
pub mod shapes;
#[deny(unsafe_code)]
pub mod spectrum;

pub use error::{Error, Result};
pub use mesh::{Mesh, MeshReport, TriangleStatus, VertexStatus};
pub use operators::{CsrMatrix, Operators};
pub use recognition::{Recognizer, RecognizerParams};

/// The library version, `major * 10000 + minor * 100 + patch`, from Cargo.toml.
pub const VERSION: u32 = version_number();

pub(crate) const fn parse_u32(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut i = 0;
    let mut v = 0u32;
    while i < b.len() {
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

const fn version_number() -> u32 {
    parse_u32(env!("CARGO_PKG_VERSION_MAJOR")) * 10000
        + parse_u32(env!("CARGO_PKG_VERSION_MINOR")) * 100
        + parse_u32(env!("CARGO_PKG_VERSION_PATCH"))
}
