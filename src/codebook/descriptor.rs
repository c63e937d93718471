//! The per-vertex low-level descriptor that words are made of: by default the paper's
//! SI-HKS (6 columns) and modified AGD (1), or another signature the mesh computes, or
//! columns the caller supplies (any per-vertex descriptor can feed the framework).

use crate::error::{Error, Result};
use crate::geodesic::DEFAULT_SAMPLES;
use crate::progress::{NoProgress, Progress};
use crate::spectrum::signatures::SihksParams;
use crate::Mesh;

/// The most eigenpairs a descriptor may ask for (`spectrum_k`; the paper's is 100). The
/// eigenvectors take `n x k` doubles, 800 MB for 100,000 vertices at this bound, and the
/// solve's dense work grows as `k^2`: a stored or passed `k` beyond it is a mistake.
pub const MAX_SPECTRUM_K: usize = 1000;

/// The most farthest point samples of the AGD estimate (`agd_samples`; default 400).
/// The sampling keeps one distance field per sample, `samples x n` `f32`: 1.6 GB for
/// 100,000 vertices at this bound.
pub const MAX_AGD_SAMPLES: usize = 4000;

/// The most WKS energies a descriptor may ask for (`wks_energies`; default 6): the
/// descriptor is `n x (energies + 1)` doubles per mesh, and the words, the scaling and
/// every clustering pass are as wide (8 MB per 1000 vertices at this bound).
pub const MAX_WKS_ENERGIES: usize = 1000;

/// Which descriptor the codebook's words describe.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescriptorKind {
    /// SI-HKS then modified AGD: `frequencies + 1` columns (7 by default). The paper's.
    SihksAgd,
    /// SI-HKS alone.
    Sihks,
    /// WKS at `wks_energies` energies, then modified AGD.
    WksAgd,
    /// WKS alone.
    Wks,
    /// Columns the caller computes and passes in (`dim` of them); the mesh computes
    /// nothing.
    Custom(usize),
}

impl DescriptorKind {
    /// The name stored in codebook files.
    pub fn name(&self) -> &'static str {
        match self {
            DescriptorKind::SihksAgd => "sihks+agd",
            DescriptorKind::Sihks => "sihks",
            DescriptorKind::WksAgd => "wks+agd",
            DescriptorKind::Wks => "wks",
            DescriptorKind::Custom(_) => "custom",
        }
    }

    /// The kind of a [`DescriptorKind::name`] (`dim`: the width of a custom descriptor);
    /// `None` for an unknown name.
    pub fn from_name(name: &str, dim: usize) -> Option<DescriptorKind> {
        Some(match name {
            "sihks+agd" => DescriptorKind::SihksAgd,
            "sihks" => DescriptorKind::Sihks,
            "wks+agd" => DescriptorKind::WksAgd,
            "wks" => DescriptorKind::Wks,
            "custom" => DescriptorKind::Custom(dim),
            _ => return None,
        })
    }
}

/// Everything needed to compute the descriptor the same way on every mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct DescriptorParams {
    /// Which descriptor. Default SI-HKS + AGD (the paper's).
    pub kind: DescriptorKind,
    /// Eigenpairs of the spectrum (at most the mesh's vertex count), `2 ..=`
    /// [`MAX_SPECTRUM_K`]. Default 100.
    pub spectrum_k: usize,
    /// The SI-HKS parameters (SI-HKS kinds).
    pub sihks: SihksParams,
    /// WKS energies. Default 6, as many as SI-HKS frequencies.
    pub wks_energies: usize,
    /// Farthest point samples of the AGD estimate, `1 ..=` [`MAX_AGD_SAMPLES`], and their
    /// seed (the mesh caches that sampling, which later stages reuse). Default 400 and 0.
    pub agd_samples: usize,
    /// The seed of the AGD estimate's samples.
    pub agd_seed: u64,
}

impl Default for DescriptorParams {
    fn default() -> Self {
        DescriptorParams {
            kind: DescriptorKind::SihksAgd,
            spectrum_k: 100,
            sihks: SihksParams::default(),
            wks_energies: 6,
            agd_samples: DEFAULT_SAMPLES,
            agd_seed: 0,
        }
    }
}

impl DescriptorParams {
    /// Columns per vertex.
    pub fn dim(&self) -> usize {
        match self.kind {
            DescriptorKind::SihksAgd => self.sihks.frequencies + 1,
            DescriptorKind::Sihks => self.sihks.frequencies,
            DescriptorKind::WksAgd => self.wks_energies + 1,
            DescriptorKind::Wks => self.wks_energies,
            DescriptorKind::Custom(dim) => dim,
        }
    }

    /// Checks what the descriptor's computation takes, before any work; the codebook
    /// loader applies the same to stored parameters. The SI-HKS parameters are checked
    /// for the SI-HKS kinds only (the others do not use them).
    pub fn validate(&self) -> Result<()> {
        if self.dim() == 0 {
            return Err(Error::InvalidArgument(
                "the descriptor has no columns".into(),
            ));
        }
        let custom = matches!(self.kind, DescriptorKind::Custom(_));
        if !custom && !(2..=MAX_SPECTRUM_K).contains(&self.spectrum_k) {
            return Err(Error::InvalidArgument(format!(
                "spectrum_k = {} is out of range (2 ..= {MAX_SPECTRUM_K})",
                self.spectrum_k
            )));
        }
        // Every kind uses the sampling: the LGA-BoF's geodesic diameter comes from it.
        if !(1..=MAX_AGD_SAMPLES).contains(&self.agd_samples) {
            return Err(Error::InvalidArgument(format!(
                "agd_samples = {} is out of range (1 ..= {MAX_AGD_SAMPLES})",
                self.agd_samples
            )));
        }
        if matches!(self.kind, DescriptorKind::WksAgd | DescriptorKind::Wks)
            && !(1..=MAX_WKS_ENERGIES).contains(&self.wks_energies)
        {
            return Err(Error::InvalidArgument(format!(
                "wks_energies = {} is out of range (1 ..= {MAX_WKS_ENERGIES})",
                self.wks_energies
            )));
        }
        if matches!(self.kind, DescriptorKind::SihksAgd | DescriptorKind::Sihks) {
            self.sihks.validate().map_err(|e| {
                Error::InvalidArgument(format!("SI-HKS parameters: {}", e.message()))
            })?;
        }
        Ok(())
    }

    /// The descriptor of every kept vertex of `mesh` (working numbering), `n x dim`
    /// row-major, from the mesh's cached spectrum and samplings.
    pub fn compute(&self, mesh: &Mesh, progress: &dyn Progress) -> Result<Vec<f64>> {
        self.validate()?;
        let n = mesh.vertex_count();
        let k = self.spectrum_k.min(n);
        let (signature, cols, with_agd) =
            match self.kind {
                DescriptorKind::SihksAgd | DescriptorKind::Sihks => (
                    mesh.sihks(k, &self.sihks, progress)?,
                    self.sihks.frequencies,
                    self.kind == DescriptorKind::SihksAgd,
                ),
                DescriptorKind::WksAgd | DescriptorKind::Wks => (
                    mesh.wks(k, self.wks_energies, progress)?,
                    self.wks_energies,
                    self.kind == DescriptorKind::WksAgd,
                ),
                DescriptorKind::Custom(_) => return Err(Error::InvalidArgument(
                    "a custom descriptor is computed by the caller, not the mesh: pass its columns"
                        .into(),
                )),
            };
        if !with_agd {
            return Ok(signature);
        }
        let samples = self.agd_samples.min(n);
        let agd = mesh.agd(samples, self.agd_seed, &NoProgress)?;
        let mut out = Vec::with_capacity(n * (cols + 1));
        for (row, a) in signature.chunks_exact(cols).zip(&agd.values) {
            out.extend_from_slice(row);
            out.push(*a);
        }
        Ok(out)
    }
}
