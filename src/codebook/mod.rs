//! Geometric words: the vocabulary ("codebook") of the LGA-BoF (method.md §3).
//!
//! [`kmeans`] clusters scaled low-level descriptors into `K` words with Minkowski
//! weighted k-means and anomalous-pattern initialisation (de Amorim & Mirkin 2012), or
//! with plain Euclidean k-means++ for comparison.

pub mod kmeans;
mod minkowski;
