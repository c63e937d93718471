//! The Laplace–Beltrami spectrum of a mesh and the signatures built from it.

pub mod eigensolver;
pub mod signatures;

pub use eigensolver::{smallest_eigenpairs, EigenOptions, Eigenpairs};

use std::sync::{Arc, Mutex};

use crate::error::Result;
use crate::mesh::Mesh;

/// The per-mesh cache of the spectrum: the largest `k` computed so far. A request for
/// fewer pairs is served from it (its first pairs are the smallest ones); a request for
/// more recomputes and replaces it.
#[derive(Default)]
pub(crate) struct SpectrumCache(Mutex<Option<Arc<Eigenpairs>>>);

impl Mesh {
    /// The `k` smallest eigenpairs of `L phi = lambda M phi` on the working mesh
    /// (working numbering), computed once and cached; thread-safe. See
    /// [`eigensolver`] for the method and its checks.
    pub fn spectrum(&self, k: usize) -> Result<Arc<Eigenpairs>> {
        let mut slot = self
            .spectrum_cache()
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        if let Some(cached) = slot.as_ref() {
            if cached.eigenvalues.len() >= k && k > 0 {
                return Ok(if cached.eigenvalues.len() == k {
                    cached.clone()
                } else {
                    Arc::new(truncate(cached, k))
                });
            }
        }
        let ops = self.operators();
        let fresh = Arc::new(smallest_eigenpairs(
            &ops.stiffness,
            &ops.mass,
            k,
            &EigenOptions::default(),
        )?);
        *slot = Some(fresh.clone());
        Ok(fresh)
    }
}

fn truncate(pairs: &Eigenpairs, k: usize) -> Eigenpairs {
    let kk = pairs.eigenvalues.len();
    let mut eigenvectors = Vec::with_capacity(pairs.n * k);
    for row in pairs.eigenvectors.chunks_exact(kk) {
        eigenvectors.extend_from_slice(&row[..k]);
    }
    Eigenpairs {
        eigenvalues: pairs.eigenvalues[..k].to_vec(),
        eigenvectors,
        n: pairs.n,
        max_residual: pairs.max_residual,
        recovered: pairs.recovered,
    }
}
