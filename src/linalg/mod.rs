//! Shared sparse linear algebra kernels.

pub mod cholesky;
