//! The per-vertex low-level descriptor that words are made of: by default the paper's
//! SI-HKS (6 columns) and modified AGD (1), or another signature the mesh computes, or
//! columns the caller supplies (any per-vertex descriptor can feed the framework).

use crate::error::{Error, Result};
use crate::geodesic::DEFAULT_SAMPLES;
use crate::progress::{NoProgress, Progress};
use crate::spectrum::signatures::SihksParams;
use crate::Mesh;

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
    pub kind: DescriptorKind,
    /// Eigenpairs of the spectrum (at most the mesh's vertex count). Default 100.
    pub spectrum_k: usize,
    pub sihks: SihksParams,
    /// WKS energies. Default 6, as many as SI-HKS frequencies.
    pub wks_energies: usize,
    /// Farthest point samples of the AGD estimate, and their seed (the mesh caches that
    /// sampling, which later stages reuse). Default 400 and 0.
    pub agd_samples: usize,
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

    pub fn validate(&self) -> Result<()> {
        if self.dim() == 0 {
            return Err(Error::InvalidArgument(
                "the descriptor has no columns".into(),
            ));
        }
        if self.spectrum_k < 2 && !matches!(self.kind, DescriptorKind::Custom(_)) {
            return Err(Error::InvalidArgument(format!(
                "spectrum_k = {} is too small (at least 2)",
                self.spectrum_k
            )));
        }
        if self.agd_samples == 0 {
            return Err(Error::InvalidArgument(
                "agd_samples must be at least 1".into(),
            ));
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
