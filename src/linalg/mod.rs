//! Shared linear algebra kernels: the sparse Cholesky, the sequential dense product, and
//! the thin products of the eigensolver's Gram–Schmidt (`thin`), and the zeroed,
//! huge-page-advised allocation of their large buffers (`pages`).

pub mod cholesky;
// The one `unsafe` block of the numerics: huge-page advice (`madvise`) for their large
// buffers (why here and not in `ffi/`: the module's docs).
#[allow(unsafe_code)]
pub(crate) mod pages;
pub(crate) mod thin;

use faer::linalg::matmul::matmul;
use faer::traits::ComplexField;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// `dst (+)= alpha * lhs * rhs` on the calling thread. Every dense product in libldf
/// goes through here, except the Gram–Schmidt products of [`thin`]: callers
/// parallelize over fixed blocks themselves, so a result's bits never depend on the
/// thread count (faer's own parallel split would make them).
#[inline]
pub(crate) fn gemm<T: ComplexField>(
    dst: MatMut<'_, T>,
    accum: Accum,
    lhs: MatRef<'_, T>,
    rhs: MatRef<'_, T>,
    alpha: T,
) {
    matmul(dst, accum, lhs, rhs, alpha, Par::Seq);
}

/// `lhs * rhs` as a new matrix, through [`gemm`] (sequential, so thread-count
/// independent).
pub(crate) fn product(lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(lhs.nrows(), rhs.ncols());
    gemm(out.as_mut(), Accum::Replace, lhs, rhs, 1.0);
    out
}
