//! # libldf
//!
//! Local deep features (Bu et al., *Local deep feature learning framework for 3D shape*,
//! Computers & Graphics 2014) on triangle meshes, for shape correspondence, symmetry
//! detection and recognition, with a C ABI (`include/ldf.h`, the [`ffi`] module).
//!
//! The pipeline, one module per stage, each using only the ones before it:
//! [`Mesh`] (validated, cleaned, immutable, with the map back to the caller's numbering;
//! files through [`mesh::io`]) -> [`operators`] (cotangent Laplacian, lumped mass) ->
//! [`spectrum`] (the smallest eigenpairs; HKS, SI-HKS, WKS) -> [`geodesic`] (heat
//! method, fast marching, farthest point samples, AGD) -> [`codebook`] (scaling and
//! Minkowski weighted k-means words) -> [`lgabof`] (local geodesic-aware bags of
//! features) -> [`dbn`] (the network) -> [`model`] (a trained codebook and network, and
//! its file) -> [`extract`] (features of a mesh's points) -> [`matching`] (raw, mutual,
//! spectral, orientation refinement, ZoomOut, cycle consistency, symmetry).
//! A mesh's costly per-shape products (operators, spectrum, distance fields) are
//! computed once and cached on it, thread-safely.
//!
//! # A mesh from arrays
//!
//! ```
//! use ldf::Mesh;
//!
//! // `n x 3` positions and `m x 3` triangles, row-major (here an icosphere).
//! let (positions, triangles) = ldf::shapes::icosphere(2);
//! let mesh = Mesh::new(&positions, &triangles)?;
//! assert_eq!(mesh.vertex_count(), 162);
//! // The 20 smallest eigenpairs of the Laplace-Beltrami operator, cached on the mesh.
//! let pairs = mesh.spectrum(20)?;
//! assert!(pairs.eigenvalues[0].abs() < 1e-8);
//! // SI-HKS per vertex, row-major, in the working numbering.
//! let sihks = mesh.sihks(20, &Default::default(), &ldf::progress::NoProgress)?;
//! assert_eq!(sihks.len(), mesh.vertex_count() * 6);
//! # Ok::<(), ldf::Error>(())
//! ```
//!
//! # Train a model, extract features, match two shapes
//!
//! A tiny model on two poses of a generated tube (the defaults train on real data sets
//! and take minutes; these settings take a second):
//!
//! ```
//! use ldf::codebook::{kmeans::ClusterParams, CodebookParams};
//! use ldf::dbn::DbnParams;
//! use ldf::matching::{match_features, MatchParams};
//! use ldf::model::{Model, ModelParams};
//! use ldf::progress::NoProgress;
//! use ldf::shapes::{articulated_tube_with, ASYMMETRIC_BUMPS};
//! use ldf::Mesh;
//!
//! let tube = |degrees: [f64; 3]| {
//!     let (p, t) = articulated_tube_with(degrees.map(f64::to_radians), 24, 16, &ASYMMETRIC_BUMPS);
//!     Mesh::new(&p, &t)
//! };
//! let (a, b) = (tube([0.0; 3])?, tube([30.0, -20.0, 25.0])?);
//! let params = ModelParams {
//!     codebook: CodebookParams {
//!         clustering: ClusterParams { k: 6, ..ClusterParams::default() },
//!         ..CodebookParams::default()
//!     },
//!     dbn: DbnParams { hidden: vec![16, 8], epochs: 3, batch_size: 20, ..DbnParams::default() },
//!     samples: 30,
//!     ..ModelParams::default()
//! };
//! let model = Model::train(&[&a, &b], &params, &NoProgress)?;
//! // Features of each mesh's farthest point samples, with their geometry.
//! let (fa, fb) = (model.extract(&a, None, &NoProgress)?, model.extract(&b, None, &NoProgress)?);
//! assert_eq!(fa.dim, model.feature_dim());
//! // Raw matching with the orientation refinement (the defaults).
//! let matches = match_features(&fa, &fb, &MatchParams::default())?;
//! assert!(!matches.is_empty());
//! # Ok::<(), ldf::Error>(())
//! ```
//!
//! Numerics here are safe Rust; `unsafe` and `extern "C"` live in `ffi`, apart from one
//! system call (`madvise`, huge-page advice for the eigensolver's large buffers) in the
//! small `linalg::pages` module beside the numerics that use it.

#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

// The compiler holds every module but `ffi` to safe code (`linalg` allows it in its one
// `pages` module: see there).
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
pub use operators::{CsrMatrix, Laplacian, Operators};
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
