//! The Laplace–Beltrami spectrum of an `LdfMesh`.

use super::args::slice_mut;
use super::mesh::{mesh_ref, LdfMesh};
use super::status::{guard, LdfStatus};
use crate::error::Error;

/// Computes (once per mesh, then cached) the `k` smallest eigenpairs of
/// `L phi = lambda M phi` on the kept part of the mesh, and copies them out.
///
/// `eigenvalues` receives `k` values, ascending, the first 0 (the constant mode).
/// `eigenvectors`, if not NULL, receives `ldf_mesh_vertex_count(mesh) x k` values,
/// row-major in the caller's vertex numbering (row `i` holds `phi_0(i) .. phi_{k-1}(i)`),
/// M-orthonormal, NaN on rows of left-out vertices; each vector's largest-magnitude
/// entry is positive. Method: shift-invert block Lanczos on a sparse Cholesky
/// factorization, with `k + max(20, k/5)` pairs computed, a search for skipped members
/// of degenerate clusters, and every returned pair's relative residual checked (<= 1e-8).
/// `k` 0 or above the kept vertex count: `LDF_ERR_INVALID_ARG`; no convergence:
/// `LDF_ERR_NUMERICAL`, nothing written. NULL `mesh` or `eigenvalues`: `LDF_ERR_NULL`.
/// Memory: about `(2 (k + margin) + 16) * n` doubles for the Lanczos basis, twice
/// `k * n` for the result, plus the Cholesky factor: about 0.9 GB at 200k vertices and
/// `k = 100`. Thread-safe; concurrent calls on
/// one mesh compute it once.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_spectrum(
    mesh: *const LdfMesh,
    k: usize,
    eigenvalues: *mut f64,
    eigenvectors: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        if eigenvalues.is_null() {
            return Err(Error::Null("eigenvalues is NULL".into()));
        }
        let rows = m.input_vertex_count();
        let total = rows
            .checked_mul(k)
            .ok_or_else(|| Error::TooLarge(format!("{rows} x {k} eigenvector entries overflow")))?;
        let pairs = m.spectrum(k)?;
        // SAFETY: the caller promises k doubles at `eigenvalues` and, if non-NULL,
        // rows * k doubles at `eigenvectors`.
        unsafe {
            slice_mut(eigenvalues, k, "eigenvalues")?.copy_from_slice(&pairs.eigenvalues);
            if !eigenvectors.is_null() {
                let out = slice_mut(eigenvectors, total, "eigenvectors")?;
                m.scatter_to_input_into(&pairs.eigenvectors, k, out);
            }
        }
        Ok(())
    })
}
