//! Geodesic distances on the working mesh: the heat method for global fields
//! ([`heat`]), fast marching for accurate local fields and geodesic balls ([`local`]),
//! farthest point sampling and the geodesic diameter ([`sampling`]), and the modified
//! average geodesic distance ([`agd`]).
//!
//! All indices here are working-mesh indices (see [`crate::Mesh`]); the C layer maps
//! them to and from the caller's numbering. The mesh keeps one connected component
//! (its cleaning policy), so every distance here is finite.

pub mod agd;
pub mod anchors;
mod cache;
pub mod heat;
pub mod local;
pub mod sampling;

pub use cache::DEFAULT_SAMPLES;
