//! The codebook file: a [`TensorFile`] of kind `codebook`, format version 1.
//!
//! Tensors (all `F64`, row-major): `words` `[K, dim]`, `weights` `[K, dim]`,
//! `scaling_min` `[dim]`, `scaling_max` `[dim]`. Metadata (decimal text; floats in
//! Rust's shortest round-trip form, so they read back bit for bit): `k`, `dim`,
//! `sigma_min`, `k_bof`, the descriptor (`descriptor`, `spectrum_k`, `sihks_alpha`,
//! `sihks_tau_start`, `sihks_tau_end`, `sihks_tau_step`, `sihks_frequencies`,
//! `sihks_derivative`, `sihks_keep_dc`, `sihks_reference_area` (`none` for raw units),
//! `wks_energies`, `agd_samples`, `agd_seed`) and the training record (`train_shapes`,
//! `train_points`, `train_max_points_per_shape`, `train_sample_seed`, `cluster_method`,
//! `cluster_beta`, `cluster_max_iterations`, `cluster_seed`, `cluster_init_sample`,
//! `cluster_tolerance`, `cluster_anomalous_min_size`, `cluster_fixed_weights`,
//! `cluster_iterations`, `cluster_converged`, `cluster_criterion`).

use std::path::Path;

use super::descriptor::{DescriptorKind, DescriptorParams};
use super::kmeans::{ClusterMethod, ClusterParams};
use super::scaling::Scaling;
use super::train::{method_name, Codebook, TrainingRecord};
use crate::container::{TensorData, TensorFile};
use crate::error::{try_copy, Error, Result};
use crate::spectrum::signatures::{SihksDerivative, SihksParams};

/// The kind a codebook file names in its metadata.
pub const KIND: &str = "codebook";
/// The codebook format this build writes and the newest it reads.
pub const CODEBOOK_FORMAT_VERSION: u32 = 1;
/// The most words K a codebook may have, at the C API's training calls and in a file.
/// Each LGA-BoF holds `K (K + 1) / 2` values (8.4 MB of `f32` per feature point at the
/// cap) and is built in a `K x K` double matrix per thread (33.6 MB), so K is what
/// sizes every bag; a file's K is backed by only `16 K dim` bytes of words and weights,
/// so without a cap a small file could ask for bags of any size (docs/limits.md).
pub const MAX_WORDS: usize = 2048;

fn derivative_name(d: SihksDerivative) -> &'static str {
    match d {
        SihksDerivative::Analytic => "analytic",
        SihksDerivative::ForwardDifference => "forward-difference",
    }
}

impl Codebook {
    /// The codebook as a file: named tensors and metadata ([`crate::container`]).
    pub fn to_file(&self) -> TensorFile {
        let (k, dim) = (self.size(), self.dim());
        let mut f = TensorFile::new(KIND, CODEBOOK_FORMAT_VERSION);
        f.put("words", &[k, dim], TensorData::F64(self.words.clone()));
        f.put("weights", &[k, dim], TensorData::F64(self.weights.clone()));
        f.put(
            "scaling_min",
            &[dim],
            TensorData::F64(self.scaling.min.clone()),
        );
        f.put(
            "scaling_max",
            &[dim],
            TensorData::F64(self.scaling.max.clone()),
        );
        f.set_meta("k", k);
        f.set_meta("dim", dim);
        f.set_meta("sigma_min", self.sigma_min);
        f.set_meta("k_bof", self.k_bof);
        let d = &self.descriptor;
        f.set_meta("descriptor", d.kind.name());
        f.set_meta("spectrum_k", d.spectrum_k);
        f.set_meta("sihks_alpha", d.sihks.alpha);
        f.set_meta("sihks_tau_start", d.sihks.tau_start);
        f.set_meta("sihks_tau_end", d.sihks.tau_end);
        f.set_meta("sihks_tau_step", d.sihks.tau_step);
        f.set_meta("sihks_frequencies", d.sihks.frequencies);
        f.set_meta("sihks_derivative", derivative_name(d.sihks.derivative));
        f.set_meta("sihks_keep_dc", d.sihks.keep_dc);
        f.set_meta(
            "sihks_reference_area",
            d.sihks
                .reference_area
                .map_or("none".to_string(), |a| a.to_string()),
        );
        f.set_meta("wks_energies", d.wks_energies);
        f.set_meta("agd_samples", d.agd_samples);
        f.set_meta("agd_seed", d.agd_seed);
        let t = &self.training;
        f.set_meta("train_shapes", t.shapes);
        f.set_meta("train_points", t.points);
        f.set_meta("train_max_points_per_shape", t.max_points_per_shape);
        f.set_meta("train_sample_seed", t.sample_seed);
        f.set_meta("cluster_method", method_name(t.clustering.method));
        f.set_meta("cluster_beta", t.clustering.beta);
        f.set_meta("cluster_max_iterations", t.clustering.max_iterations);
        f.set_meta("cluster_seed", t.clustering.seed);
        f.set_meta("cluster_init_sample", t.clustering.init_sample);
        f.set_meta("cluster_tolerance", t.clustering.tolerance);
        f.set_meta(
            "cluster_anomalous_min_size",
            t.clustering.anomalous_min_size,
        );
        f.set_meta("cluster_fixed_weights", t.clustering.fixed_weights);
        f.set_meta("cluster_iterations", t.iterations);
        f.set_meta("cluster_converged", t.converged);
        f.set_meta("cluster_criterion", t.criterion);
        f
    }

    /// Reads a codebook back, checking that every part agrees with the others.
    pub fn from_file(f: &TensorFile) -> Result<Codebook> {
        let bad = |m: String| Error::Format(format!("codebook file: {m}"));
        let k: usize = f.meta_parse("k")?;
        let dim: usize = f.meta_parse("dim")?;
        if k < 2 || dim == 0 || k.checked_mul(dim).is_none() {
            return Err(bad(format!("{k} words of dimension {dim}")));
        }
        if k > MAX_WORDS {
            return Err(bad(format!("k = {k} words: at most {MAX_WORDS}")));
        }
        let words = try_copy(f.f64("words", &[k, dim])?)?;
        let weights = try_copy(f.f64("weights", &[k, dim])?)?;
        let min = try_copy(f.f64("scaling_min", &[dim])?)?;
        let max = try_copy(f.f64("scaling_max", &[dim])?)?;
        if words
            .iter()
            .chain(&weights)
            .chain(&min)
            .chain(&max)
            .any(|x| !x.is_finite())
            || min.iter().zip(&max).any(|(a, b)| a > b)
        {
            return Err(bad(
                "non-finite values, or a scaling minimum above its maximum".into(),
            ));
        }
        let sigma_min: f64 = f.meta_parse("sigma_min")?;
        let k_bof: f64 = f.meta_parse("k_bof")?;
        if !(sigma_min.is_finite() && sigma_min > 0.0 && k_bof.is_finite() && k_bof > 0.0) {
            return Err(bad(format!(
                "sigma_min {sigma_min} or k_bof {k_bof} is not positive"
            )));
        }
        let reference_area = match f.meta("sihks_reference_area")? {
            "none" => None,
            _ => Some(f.meta_parse::<f64>("sihks_reference_area")?),
        };
        let derivative = match f.meta("sihks_derivative")? {
            "analytic" => SihksDerivative::Analytic,
            "forward-difference" => SihksDerivative::ForwardDifference,
            other => return Err(bad(format!("unknown SI-HKS derivative '{other}'"))),
        };
        let kind_name = f.meta("descriptor")?;
        let kind = DescriptorKind::from_name(kind_name, dim)
            .ok_or_else(|| bad(format!("unknown descriptor '{kind_name}'")))?;
        let descriptor = DescriptorParams {
            kind,
            spectrum_k: f.meta_parse("spectrum_k")?,
            sihks: SihksParams {
                alpha: f.meta_parse("sihks_alpha")?,
                tau_start: f.meta_parse("sihks_tau_start")?,
                tau_end: f.meta_parse("sihks_tau_end")?,
                tau_step: f.meta_parse("sihks_tau_step")?,
                frequencies: f.meta_parse("sihks_frequencies")?,
                derivative,
                keep_dc: f.meta_parse("sihks_keep_dc")?,
                reference_area,
            },
            wks_energies: f.meta_parse("wks_energies")?,
            agd_samples: f.meta_parse("agd_samples")?,
            agd_seed: f.meta_parse("agd_seed")?,
        };
        if descriptor.dim() != dim {
            return Err(bad(format!(
                "the descriptor '{kind_name}' has {} columns, the words {dim}",
                descriptor.dim()
            )));
        }
        descriptor
            .validate()
            .map_err(|e| bad(e.message().to_string()))?;
        let method = match f.meta("cluster_method")? {
            "imwk-means" => ClusterMethod::MinkowskiWeighted,
            "k-means++" => ClusterMethod::KMeansPlusPlus,
            other => return Err(bad(format!("unknown clustering '{other}'"))),
        };
        let clustering = ClusterParams {
            k,
            method,
            beta: f.meta_parse("cluster_beta")?,
            max_iterations: f.meta_parse("cluster_max_iterations")?,
            seed: f.meta_parse("cluster_seed")?,
            init_sample: f.meta_parse("cluster_init_sample")?,
            tolerance: f.meta_parse("cluster_tolerance")?,
            anomalous_min_size: f.meta_parse("cluster_anomalous_min_size")?,
            fixed_weights: f.meta_parse("cluster_fixed_weights")?,
            initial_centres: None,
        };
        Ok(Codebook {
            descriptor,
            scaling: Scaling { min, max },
            words,
            weights,
            sigma_min,
            k_bof,
            training: TrainingRecord {
                shapes: f.meta_parse("train_shapes")?,
                points: f.meta_parse("train_points")?,
                max_points_per_shape: f.meta_parse("train_max_points_per_shape")?,
                sample_seed: f.meta_parse("train_sample_seed")?,
                clustering,
                iterations: f.meta_parse("cluster_iterations")?,
                converged: f.meta_parse("cluster_converged")?,
                criterion: f.meta_parse("cluster_criterion")?,
            },
        })
    }

    /// Writes the codebook file (atomically).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.to_file().save(path.as_ref())
    }

    /// Reads a codebook file; truncated, corrupted, foreign or inconsistent files, and
    /// stored descriptor parameters the API would refuse ([`DescriptorParams::validate`],
    /// the same bounds), give `Error::Format`, files of a newer format
    /// `Error::Unsupported`.
    pub fn load(path: impl AsRef<Path>) -> Result<Codebook> {
        Codebook::from_file(&TensorFile::load(
            path.as_ref(),
            KIND,
            CODEBOOK_FORMAT_VERSION,
        )?)
    }

    /// [`Codebook::load`] from bytes in memory.
    pub fn from_bytes(bytes: &[u8]) -> Result<Codebook> {
        Codebook::from_file(&TensorFile::from_bytes(
            bytes,
            KIND,
            CODEBOOK_FORMAT_VERSION,
        )?)
    }
}
