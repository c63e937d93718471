//! The visual vocabulary of shape recognition (Shape Google, Bronstein et al. 2011): the
//! training shapes' local features (LDF, LGA-BoF or SI-HKS, one row per feature point),
//! standardized per column, clustered by Euclidean k-means ([`crate::codebook::kmeans`],
//! k-means++ seeding and Lloyd iterations), and the soft assignment of a feature to the
//! words: `theta_w(x) = exp(-|x - c_w|^2 / (2 sigma^2))`, normalized to sum 1 over the
//! words, with `sigma` a multiple of the median distance of a training point to its
//! nearest word.

use rayon::prelude::*;

use crate::codebook::kmeans::{cluster, ClusterMethod, ClusterParams};
use crate::error::{Error, Result};
use crate::extract::FeatureKind;
use crate::progress::Tracker;

/// How [`Vocabulary::train`] works.
#[derive(Clone, Debug, PartialEq)]
pub struct VocabularyParams {
    /// Number of words. Default 64.
    pub words: usize,
    /// The k-means runs on at most this many feature rows, a seeded draw without
    /// replacement from all training rows (0: all). Default 10,000: k-means cost is
    /// rows x words x dim per pass, which for 5,050-wide LGA-BoFs is what dominates.
    pub max_points: usize,
    /// `sigma` of the soft assignment, as a multiple of the median distance of a
    /// (drawn) training point to its nearest word. Default 1.
    pub sigma_factor: f64,
    /// Lloyd passes at most. Default 50.
    pub max_iterations: usize,
    /// Seed of the draw and of the k-means++ seeding. Default 0.
    pub seed: u64,
}

impl Default for VocabularyParams {
    fn default() -> Self {
        VocabularyParams {
            words: 64,
            max_points: 10_000,
            sigma_factor: 1.0,
            max_iterations: 50,
            seed: 0,
        }
    }
}

impl VocabularyParams {
    /// Checks `words` (2 to 4096), `sigma_factor` (positive, finite) and
    /// `max_iterations` (1 to 100,000); `Error::InvalidArgument` otherwise.
    pub fn validate(&self) -> Result<()> {
        if self.words < 2 || self.words > 4096 {
            return Err(Error::InvalidArgument(format!(
                "words is {}: use 2 to 4096",
                self.words
            )));
        }
        if !(self.sigma_factor > 0.0 && self.sigma_factor.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "sigma_factor is {}: use a positive finite number",
                self.sigma_factor
            )));
        }
        if self.max_iterations == 0 || self.max_iterations > 100_000 {
            return Err(Error::InvalidArgument(format!(
                "vocabulary max_iterations is {}: use 1 to 100000",
                self.max_iterations
            )));
        }
        Ok(())
    }
}

/// A trained vocabulary. Immutable; shareable across threads.
#[derive(Clone, Debug, PartialEq)]
pub struct Vocabulary {
    /// The kind of the features it was learned from; it quantizes only those.
    pub kind: FeatureKind,
    /// The [`crate::model::Model::id`] of the model that extracted them (0: unknown).
    pub model_id: u64,
    /// Values per feature.
    pub dim: usize,
    /// Per-column mean and (floored) standard deviation of the training features.
    pub mean: Vec<f64>,
    /// Per-column standard deviation (floored), dividing the centred features.
    pub scale: Vec<f64>,
    /// `words x dim` word centres, in standardized units, row-major.
    pub centres: Vec<f64>,
    /// The soft assignment's width, in standardized units.
    pub sigma: f64,
}

/// SplitMix64, the seeded draws of the vocabulary (same on every platform).
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x5ce7_a11c_0ffe_e000)
    }
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (n > 0).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        ((self.next() as u128 * n as u128) >> 64) as usize
    }
}

/// `count` distinct indices of `0..n` in increasing order (all when `count >= n`).
pub(crate) fn draw(n: usize, count: usize, seed: u64) -> Vec<usize> {
    if count == 0 || count >= n {
        return (0..n).collect();
    }
    let mut idx: Vec<usize> = (0..n).collect();
    let mut rng = Rng::new(seed);
    for i in 0..count {
        let j = i + rng.below(n - i);
        idx.swap(i, j);
    }
    let mut out = idx[..count].to_vec();
    out.sort_unstable();
    out
}

impl Vocabulary {
    /// Learns `params.words` words from `rows` (`n x dim`, row-major, f32 as features
    /// hold them). Errors: [`Error::InvalidArgument`] for bad parameters, non-finite
    /// values, fewer distinct rows than words; [`Error::Cancelled`].
    pub fn train(
        rows: &[f32],
        n: usize,
        dim: usize,
        kind: FeatureKind,
        model_id: u64,
        params: &VocabularyParams,
        progress: &Tracker,
    ) -> Result<Vocabulary> {
        params.validate()?;
        if n == 0 || dim == 0 || rows.len() != n * dim {
            return Err(Error::InvalidArgument(format!(
                "vocabulary: {} values do not make {n} features of {dim} values",
                rows.len()
            )));
        }
        if let Some(i) = rows.iter().position(|x| !x.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "vocabulary: feature {} has a non-finite value",
                i / dim
            )));
        }
        let picked = draw(n, params.max_points, params.seed);
        let m = picked.len();
        // Column statistics over the drawn rows (sequential sums: thread-count free).
        let mut mean = vec![0.0f64; dim];
        for &i in &picked {
            for (s, &x) in mean.iter_mut().zip(&rows[i * dim..(i + 1) * dim]) {
                *s += x as f64;
            }
        }
        mean.iter_mut().for_each(|s| *s /= m as f64);
        let mut var = vec![0.0f64; dim];
        for &i in &picked {
            for ((v, &x), mu) in var.iter_mut().zip(&rows[i * dim..(i + 1) * dim]).zip(&mean) {
                let d = x as f64 - mu;
                *v += d * d;
            }
        }
        let std: Vec<f64> = var.iter().map(|v| (v / m as f64).sqrt()).collect();
        // A floor so near-constant columns (most of an LGA-BoF's) are not blown up
        // into noise: a hundredth of the mean column spread.
        let mean_std = std.iter().sum::<f64>() / dim as f64;
        let floor = (mean_std * 1e-2).max(1e-12);
        let scale: Vec<f64> = std.iter().map(|&s| s.max(floor)).collect();
        let mut data = Vec::with_capacity(m * dim);
        for &i in &picked {
            data.extend(
                rows[i * dim..(i + 1) * dim]
                    .iter()
                    .zip(&mean)
                    .zip(&scale)
                    .map(|((&x, mu), s)| (x as f64 - mu) / s),
            );
        }
        let cp = ClusterParams {
            k: params.words,
            method: ClusterMethod::KMeansPlusPlus,
            max_iterations: params.max_iterations,
            seed: params.seed,
            init_sample: 0,
            ..ClusterParams::default()
        };
        let clustering = cluster(&data, m, dim, &cp, progress)?;
        let centres = clustering.centres;
        let k = params.words;
        let mut nearest: Vec<f64> = data
            .par_chunks(dim)
            .map(|row| {
                (0..k)
                    .map(|w| sq_dist(row, &centres[w * dim..(w + 1) * dim]))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt()
            })
            .collect();
        nearest.sort_by(f64::total_cmp);
        let median = nearest[m / 2];
        let sigma = if median > 0.0 {
            median * params.sigma_factor
        } else {
            // Every drawn row sits on a word: any width separates them.
            params.sigma_factor
        };
        Ok(Vocabulary {
            kind,
            model_id,
            dim,
            mean,
            scale,
            centres,
            sigma,
        })
    }

    /// Number of words.
    pub fn words(&self) -> usize {
        self.centres.len() / self.dim.max(1)
    }

    /// Adds to `out` (length `words`) `weight` times the soft assignment of `feature`.
    pub fn accumulate(&self, feature: &[f32], weight: f64, out: &mut [f64]) {
        let z: Vec<f64> = feature
            .iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((&x, mu), s)| (x as f64 - mu) / s)
            .collect();
        let k = self.words();
        let d: Vec<f64> = (0..k)
            .map(|w| sq_dist(&z, &self.centres[w * self.dim..(w + 1) * self.dim]))
            .collect();
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let two_s2 = 2.0 * self.sigma * self.sigma;
        let e: Vec<f64> = d.iter().map(|&x| (-(x - dmin) / two_s2).exp()).collect();
        let total: f64 = e.iter().sum();
        for (o, v) in out.iter_mut().zip(&e) {
            *o += weight * v / total;
        }
    }

    /// The soft assignments of `n` features (`n x dim`) as an `n x words` matrix.
    pub fn assign(&self, rows: &[f32]) -> Vec<f64> {
        let k = self.words();
        let mut out = vec![0.0; rows.len() / self.dim * k];
        out.par_chunks_mut(k)
            .zip(rows.par_chunks(self.dim))
            .for_each(|(o, f)| self.accumulate(f, 1.0, o));
        out
    }
}

/// `|a - b|^2`, summed in four interleaved lanes (a fixed order, so the same bits on
/// every machine and thread count) so the additions do not wait on one another.
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| (x - y) * (x - y)).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::NoProgress;

    #[test]
    fn draws_are_distinct_sorted_and_seeded() {
        let a = draw(100, 10, 3);
        assert_eq!(a.len(), 10);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(a, draw(100, 10, 3));
        assert_ne!(a, draw(100, 10, 4));
        assert_eq!(draw(5, 10, 0), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn soft_assignments_sum_to_one_and_prefer_the_nearest_word() {
        // Two tight blobs in 2-d.
        let mut rows = Vec::new();
        for i in 0..40 {
            let e = (i % 5) as f32 * 0.01;
            if i % 2 == 0 {
                rows.extend([0.0 + e, 0.0 - e]);
            } else {
                rows.extend([5.0 - e, 5.0 + e]);
            }
        }
        let t = Tracker::new(&NoProgress);
        let v = Vocabulary::train(
            &rows,
            40,
            2,
            FeatureKind::Sihks,
            0,
            &VocabularyParams {
                words: 2,
                ..Default::default()
            },
            &t,
        )
        .unwrap();
        let a = v.assign(&[0.0, 0.0, 5.0, 5.0]);
        assert!((a[0] + a[1] - 1.0).abs() < 1e-12);
        assert!((a[2] + a[3] - 1.0).abs() < 1e-12);
        // The two points go to different words, each almost entirely.
        let w0 = if a[0] > a[1] { 0 } else { 1 };
        assert!(a[w0] > 0.99 && a[2 + (1 - w0)] > 0.99, "{a:?}");
    }
}
