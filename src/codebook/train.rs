//! The trained codebook: descriptor parameters, scaling, words (with their Minkowski
//! feature weights), `sigma_min` and `k_BoF`, and how it was trained. Immutable and
//! shareable across threads once trained.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::descriptor::{DescriptorKind, DescriptorParams};
use super::kmeans::{cluster, ClusterMethod, ClusterParams};
use super::quantize::{sigma_min, soft_assign, DEFAULT_K_BOF};
use super::scaling::Scaling;
use crate::error::{Error, Result};
use crate::geodesic::sampling::splitmix64;
use crate::progress::{NoProgress, Progress, Span, Tracker};
use crate::Mesh;

/// How to train a codebook. [`Default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct CodebookParams {
    /// The per-vertex descriptor. Default: SI-HKS (6) + modified AGD (1), as the paper.
    pub descriptor: DescriptorParams,
    /// The clustering; its `k` is the number of words (default 100, the paper's K).
    pub clustering: ClusterParams,
    /// Descriptor rows clustered per training shape, drawn uniformly without
    /// replacement by `sample_seed` (0: every vertex). The scaling is always fitted on
    /// every vertex. Default 0 (all, as the paper: SCAPE's half is 0.44 M points);
    /// set it to bound the clustering's cost on large sets such as TOSCA's 1.5 M.
    pub max_points_per_shape: usize,
    /// Seed of the per-shape row draw when `max_points_per_shape` is set. Default 0.
    pub sample_seed: u64,
    /// Width of the soft quantization, `theta ~ exp(-|x - c|^2 / (k_BoF sigma_min^2))`.
    /// Default [`DEFAULT_K_BOF`].
    pub k_bof: f64,
}

impl Default for CodebookParams {
    fn default() -> Self {
        CodebookParams {
            descriptor: DescriptorParams::default(),
            clustering: ClusterParams::default(),
            max_points_per_shape: 0,
            sample_seed: 0,
            k_bof: DEFAULT_K_BOF,
        }
    }
}

/// How a codebook was trained (kept in its file, for the record).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingRecord {
    /// Training shapes (meshes or descriptor blocks).
    pub shapes: usize,
    /// Descriptor rows the words were clustered from.
    pub points: usize,
    /// [`CodebookParams::max_points_per_shape`] as trained (0: every row).
    pub max_points_per_shape: usize,
    /// [`CodebookParams::sample_seed`] as trained.
    pub sample_seed: u64,
    /// The clustering parameters (without any caller-given initial centres).
    pub clustering: ClusterParams,
    /// Assignment passes the clustering made.
    pub iterations: usize,
    /// Whether the clustering's labels were stable before its iteration limit.
    pub converged: bool,
    /// The clustering's final criterion (see `ClusterResult::criterion`).
    pub criterion: f64,
}

/// A trained vocabulary of geometric words.
#[derive(Clone, Debug, PartialEq)]
pub struct Codebook {
    /// The per-vertex descriptor the words describe.
    pub descriptor: DescriptorParams,
    /// The per-dimension min-max scaling fitted on the training descriptors.
    pub scaling: Scaling,
    /// `k x dim`, row-major, in the scaled space.
    pub words: Vec<f64>,
    /// `k x dim` per-word feature weights of the clustering (rows sum to 1).
    pub weights: Vec<f64>,
    /// The smallest Euclidean distance between two words (the quantization's unit).
    pub sigma_min: f64,
    /// Width of the soft quantization ([`CodebookParams::k_bof`]).
    pub k_bof: f64,
    /// How the codebook was trained.
    pub training: TrainingRecord,
}

impl Codebook {
    /// Trains on the descriptors of `meshes` (computed and cached on each mesh, in
    /// parallel over meshes). Progress: the descriptors take the first 70%.
    pub fn train(
        meshes: &[&Mesh],
        params: &CodebookParams,
        progress: &dyn Progress,
    ) -> Result<Codebook> {
        if matches!(params.descriptor.kind, DescriptorKind::Custom(_)) {
            return Err(Error::InvalidArgument(
                "a custom descriptor has no mesh computation: train on its columns".into(),
            ));
        }
        params.descriptor.validate()?;
        validate(params)?;
        if meshes.is_empty() {
            return Err(Error::InvalidArgument("no training meshes".into()));
        }
        let tracker = Tracker::new(progress);
        let done = AtomicUsize::new(0);
        let blocks: Vec<Vec<f64>> = meshes
            .par_iter()
            .map(|mesh| {
                tracker.check("codebook training")?;
                let d = params.descriptor.compute(mesh, &NoProgress)?;
                let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
                tracker.report(0.7 * finished as f64 / meshes.len() as f64);
                Ok(d)
            })
            .collect::<Result<_>>()?;
        tracker.check("codebook training")?;
        let views: Vec<&[f64]> = blocks.iter().map(Vec::as_slice).collect();
        let codebook = fit(
            &views,
            params.descriptor.clone(),
            params,
            &Span::new(&tracker, 0.7, 0.3),
        )?;
        tracker.finish("codebook training")?;
        Ok(codebook)
    }

    /// Trains on caller-computed descriptors: one `n_i x dim` row-major block per
    /// training shape. The codebook's descriptor is [`DescriptorKind::Custom`]`(dim)`,
    /// so using it takes the same columns again ([`Codebook::lgabof_of_descriptors`]).
    pub fn train_on_descriptors(
        blocks: &[&[f64]],
        dim: usize,
        params: &CodebookParams,
        progress: &dyn Progress,
    ) -> Result<Codebook> {
        validate(params)?;
        if blocks.is_empty() {
            return Err(Error::InvalidArgument("no training descriptors".into()));
        }
        let descriptor = DescriptorParams {
            kind: DescriptorKind::Custom(dim),
            ..params.descriptor.clone()
        };
        descriptor.validate()?;
        fit(blocks, descriptor, params, progress)
    }

    /// Number of words `K`.
    pub fn size(&self) -> usize {
        self.words.len() / self.dim()
    }

    /// Descriptor columns.
    pub fn dim(&self) -> usize {
        self.scaling.dim()
    }

    /// Soft assignments (`n x K`) of unscaled descriptor rows: scaled (clamped) by the
    /// training scaling, then quantized. Non-finite values are refused.
    pub fn assign(&self, descriptors: &[f64]) -> Result<Vec<f64>> {
        let dim = self.dim();
        if !descriptors.len().is_multiple_of(dim) {
            return Err(Error::InvalidArgument(format!(
                "{} descriptor values are not rows of {dim}",
                descriptors.len()
            )));
        }
        if let Some(x) = descriptors.iter().find(|x| !x.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "descriptor value {x} is not finite"
            )));
        }
        // The scaled copy and the `n x K` shares, checked before either is made: both
        // grow with the caller's row count.
        let rows_n = (descriptors.len() / dim) as u128;
        let bytes = rows_n * (dim as u128 + self.size() as u128) * 8;
        if !crate::error::can_allocate(bytes) {
            return Err(Error::TooLarge(format!(
                "soft assignments of {rows_n} rows to {} words: about {:.1} GB, which cannot \
                 be allocated",
                self.size(),
                bytes as f64 / 1e9
            )));
        }
        let mut rows = descriptors.to_vec();
        self.scaling.apply(&mut rows);
        Ok(soft_assign(
            &self.words,
            dim,
            self.k_bof * self.sigma_min * self.sigma_min,
            &rows,
        ))
    }
}

fn validate(params: &CodebookParams) -> Result<()> {
    if params.clustering.k < 2 {
        return Err(Error::InvalidArgument(format!(
            "a codebook needs at least 2 words, asked for {}",
            params.clustering.k
        )));
    }
    if !(params.k_bof.is_finite() && params.k_bof > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "k_BoF {} must be positive and finite",
            params.k_bof
        )));
    }
    Ok(())
}

/// Scaling on every row, clustering on the (sub)sampled scaled rows.
fn fit(
    blocks: &[&[f64]],
    descriptor: DescriptorParams,
    params: &CodebookParams,
    progress: &dyn Progress,
) -> Result<Codebook> {
    let dim = descriptor.dim();
    let scaling = Scaling::fit(blocks.iter().copied(), dim)?;
    let mut points = Vec::new();
    for (s, block) in blocks.iter().enumerate() {
        let rows = block.len() / dim;
        let start = points.len();
        match params.max_points_per_shape {
            cap if cap == 0 || cap >= rows => points.extend_from_slice(block),
            cap => {
                for r in sample_rows(rows, cap, params.sample_seed, s as u64) {
                    points.extend_from_slice(&block[r * dim..(r + 1) * dim]);
                }
            }
        }
        scaling.apply(&mut points[start..]);
    }
    let n = points.len() / dim;
    let tracker = Tracker::new(progress);
    let clustering = cluster(&points, n, dim, &params.clustering, &tracker)?;
    let sigma = sigma_min(&clustering.centres, dim)?;
    Ok(Codebook {
        descriptor,
        scaling,
        words: clustering.centres,
        weights: clustering.weights,
        sigma_min: sigma,
        k_bof: params.k_bof,
        training: TrainingRecord {
            shapes: blocks.len(),
            points: n,
            max_points_per_shape: params.max_points_per_shape,
            sample_seed: params.sample_seed,
            // Initial centres given by the caller are not kept in the record.
            clustering: ClusterParams {
                initial_centres: None,
                ..params.clustering.clone()
            },
            iterations: clustering.iterations,
            converged: clustering.converged,
            criterion: clustering.criterion,
        },
    })
}

/// `take` distinct row indices of `0..rows`, ascending, by a partial Fisher–Yates
/// shuffle seeded by `(seed, shape)`.
fn sample_rows(rows: usize, take: usize, seed: u64, shape: u64) -> Vec<usize> {
    let mut state = splitmix64(seed ^ splitmix64(shape));
    let mut idx: Vec<usize> = (0..rows).collect();
    for i in 0..take {
        state = splitmix64(state);
        let j = i + (state % (rows - i) as u64) as usize;
        idx.swap(i, j);
    }
    idx.truncate(take);
    idx.sort_unstable();
    idx
}

/// The method's name in files and messages.
pub fn method_name(m: ClusterMethod) -> &'static str {
    match m {
        ClusterMethod::MinkowskiWeighted => "imwk-means",
        ClusterMethod::KMeansPlusPlus => "k-means++",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_sample_is_distinct_seeded_and_sorted() {
        let a = sample_rows(1000, 100, 7, 3);
        assert_eq!(a.len(), 100);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(a, sample_rows(1000, 100, 7, 3));
        assert_ne!(a, sample_rows(1000, 100, 7, 4));
        assert_eq!(sample_rows(10, 10, 0, 0), (0..10).collect::<Vec<_>>());
    }
}
