//! Geometric words: the per-vertex low-level descriptor ([`descriptor`]), its scaling to
//! `[-1, 1]` fitted on the training shapes ([`scaling`]), the vocabulary by Minkowski
//! weighted k-means ([`kmeans`]), the soft quantization `theta` ([`quantize`]), and the
//! trained [`Codebook`] that holds them all ([`train`]) with its file format ([`mod@file`]).

pub mod descriptor;
pub mod file;
pub mod kmeans;
mod minkowski;
pub mod quantize;
pub mod scaling;
pub mod train;

pub use train::{Codebook, CodebookParams};
