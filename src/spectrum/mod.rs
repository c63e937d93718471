//! The Laplace–Beltrami spectrum of a mesh and the signatures built from it.

pub mod eigensolver;
pub mod signatures;

pub use eigensolver::{
    smallest_eigenpairs, smallest_eigenpairs_with_progress, Completeness, EigenOptions, Eigenpairs,
};
pub use signatures::{EigenpairsRef, SihksDerivative, SihksParams};

use std::sync::{Arc, Mutex};

use crate::error::Result;
use crate::mesh::Mesh;
use crate::operators::Laplacian;
use crate::progress::{NoProgress, Progress};

/// The per-mesh cache of the spectrum: the largest `k` computed so far. A request for
/// fewer pairs is served from it (its first pairs are the smallest ones); a request for
/// more recomputes and replaces it.
#[derive(Default)]
pub(crate) struct SpectrumCache(Mutex<Option<Arc<Eigenpairs>>>);

/// The same for the intrinsic Delaunay operator ([`Laplacian::IntrinsicDelaunay`]), a
/// slot of its own.
#[derive(Default)]
pub(crate) struct IntrinsicSpectrumCache(SpectrumCache);

impl Mesh {
    /// This mesh's [`SpectrumCache`] of `kind` (a slot of [`Mesh::cache`]).
    fn spectrum_cache(&self, kind: Laplacian) -> &SpectrumCache {
        match kind {
            Laplacian::Cotan => self.cache(),
            Laplacian::IntrinsicDelaunay => &self.cache::<IntrinsicSpectrumCache>().0,
        }
    }

    /// The `k` smallest eigenpairs of `L phi = lambda M phi` on the working mesh
    /// (working numbering), computed once and cached; thread-safe. See
    /// [`eigensolver`] for the method and its checks.
    pub fn spectrum(&self, k: usize) -> Result<Arc<Eigenpairs>> {
        self.spectrum_with_progress(k, &NoProgress)
    }

    /// As [`Mesh::spectrum`], reporting the eigen-solve's progress (nothing is
    /// reported when the cache already holds `k` pairs) and stopping with
    /// [`crate::Error::Cancelled`] when `progress` returns `false`; a cancelled solve
    /// leaves the cache as it was.
    pub fn spectrum_with_progress(
        &self,
        k: usize,
        progress: &dyn Progress,
    ) -> Result<Arc<Eigenpairs>> {
        self.spectrum_of(Laplacian::Cotan, k, progress)
    }

    /// As [`Mesh::spectrum_with_progress`] for the operators of `kind`
    /// ([`Mesh::operators_of`]), each kind cached apart; the cotangent one is
    /// [`Mesh::spectrum`]'s (what the features use).
    pub fn spectrum_of(
        &self,
        kind: Laplacian,
        k: usize,
        progress: &dyn Progress,
    ) -> Result<Arc<Eigenpairs>> {
        let slot = || {
            self.spectrum_cache(kind)
                .0
                .lock()
                .unwrap_or_else(|e| e.into_inner())
        };
        let hit = |cached: &Option<Arc<Eigenpairs>>| {
            cached.as_ref().and_then(|c| {
                (c.eigenvalues.len() >= k && k > 0).then(|| {
                    if c.eigenvalues.len() == k {
                        c.clone()
                    } else {
                        Arc::new(truncate(c, k))
                    }
                })
            })
        };
        if let Some(h) = hit(&slot()) {
            return Ok(h);
        }
        // Solved without the lock held: the solve runs on the rayon pool, whose worker
        // may steal another call's job that asks this cache, and a lock held further
        // down its own stack would deadlock it. Two threads that miss at once both
        // solve; the first stored is kept.
        let ops = self.operators_of(kind)?;
        let fresh = Arc::new(smallest_eigenpairs_with_progress(
            &ops.stiffness,
            &ops.mass,
            k,
            &EigenOptions::default(),
            progress,
        )?);
        let mut cache = slot();
        if let Some(h) = hit(&cache) {
            return Ok(h);
        }
        *cache = Some(fresh.clone());
        Ok(fresh)
    }
}

impl Eigenpairs {
    /// A borrowed view, the form the signature functions take.
    pub fn view(&self) -> EigenpairsRef<'_> {
        EigenpairsRef {
            eigenvalues: &self.eigenvalues,
            eigenvectors: &self.eigenvectors,
            n: self.n,
        }
    }
}

/// The spectral signatures of a mesh from its cached spectrum of `k` pairs; rows in the
/// working numbering ([`Mesh::scatter_to_input`] maps them back).
impl Mesh {
    /// HKS at the caller's `times` (`n x times.len()`). See [`signatures::hks`].
    pub fn hks(&self, k: usize, times: &[f64], progress: &dyn Progress) -> Result<Vec<f64>> {
        signatures::hks(self.spectrum_with_progress(k, progress)?.view(), times)
    }

    /// SI-HKS (`n x params.frequencies`), with the mesh's own area for the
    /// rescaling of [`SihksParams::reference_area`]. See [`signatures::sihks`].
    pub fn sihks(
        &self,
        k: usize,
        params: &SihksParams,
        progress: &dyn Progress,
    ) -> Result<Vec<f64>> {
        let pairs = self.spectrum_with_progress(k, progress)?;
        signatures::sihks(pairs.view(), self.total_area(), params)
    }

    /// WKS at `energies` log-spaced energies (`n x energies`). See [`signatures::wks`].
    pub fn wks(&self, k: usize, energies: usize, progress: &dyn Progress) -> Result<Vec<f64>> {
        signatures::wks(self.spectrum_with_progress(k, progress)?.view(), energies)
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
        solves: pairs.solves,
        completeness: pairs.completeness,
        shift: pairs.shift,
    }
}
