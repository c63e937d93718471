//! Minkowski weighted k-means with anomalous-pattern initialisation (iMWK-means, de
//! Amorim & Mirkin, *Minkowski metric, feature weighting and anomalous cluster
//! initializing in K-Means clustering*, Pattern Recognition 45, 2012), and plain
//! Euclidean k-means++ / Lloyd for comparison, on a row-major `n x dim` point matrix.
//!
//! # MWK-means
//!
//! Minimises `sum_k sum_{i in S_k} sum_v w_kv^beta |y_iv - c_kv|^beta` over the partition
//! `S`, the centres `c` and per-cluster feature weights `w` (rows summing to 1), by
//! alternating, as de Amorim's reference code does:
//!
//! 1. assign every point to the cluster of least weighted distance (ties: lowest index);
//! 2. stop when no label changed (or at most [`ClusterParams::tolerance`] of them), or
//!    after [`ClusterParams::max_iterations`] assignments;
//! 3. re-seed empty clusters (below);
//! 4. centres: per feature, `argmin_c sum_i |y_iv - c|^beta` (median for `beta = 1`,
//!    mean for `beta = 2`, else a safeguarded Newton/bisection search inside the
//!    cluster's `[min, max]`, to about 1e-14 relative);
//! 5. weights from the dispersions `D_kv = sum_{i in S_k} |y_iv - c_kv|^beta`, regularised
//!    as in the reference, `D += mean(D)`, then `w_kv = 1 / sum_u (D_kv/D_ku)^(1/(beta-1))`
//!    (`beta = 1`: all of a row's weight on its least-dispersed feature).
//!
//! **Initialisation (iMWK).** The anomalous-pattern clusters of the data (see
//! `minkowski::anomalous_clusters`; each is found by an iterative pass over the points
//! not yet taken, weights from dispersions + 0.01) are computed, and the `k` largest
//! (ties: the one found first) seed the run with their centres and weights. When there are
//! fewer than `k`, the others are seeded k-means++-style (seeded, greedy as the k-means++
//! option: of `2 + ln k` points drawn with probability proportional to their weighted
//! distance to the nearest seed, the one that lowers the total most), with equal weights. On large inputs the anomalous clusters are searched on a seeded subsample of
//! [`ClusterParams::init_sample`] points (the full run still uses every point).
//!
//! **Empty clusters.** The reference aborts and retries the run; here an empty cluster
//! takes the point with the largest contribution to the criterion among clusters of two
//! points or more (ties: lowest index; if every such contribution is zero, the largest
//! unweighted Euclidean distance to its centre), which is deterministic and can only
//! lower the criterion's current value.
//!
//! # Determinism
//!
//! Results depend on the data, the parameters and the seed only, never on the thread
//! count: parallel loops run over fixed blocks of points, each point's label is computed
//! alone, and every sum is either sequential inside one task or a per-block partial
//! combined in block order.

use std::collections::HashSet;

use faer::{Accum, MatMut, MatRef};

use crate::linalg::gemm;
use rayon::prelude::*;

use super::minkowski::{
    anomalous_clusters, centre_1d, pow_beta, wdist, weights_from_dispersion, with_pow, PowFn,
    Regularise, Sq,
};
use crate::error::{Error, Result};
use crate::progress::Tracker;

mod lloyd;
mod seeding;

use lloyd::*;
use seeding::*;

/// Which clustering [`cluster`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClusterMethod {
    /// iMWK-means: Minkowski weighted k-means from the anomalous-pattern initialisation.
    MinkowskiWeighted,
    /// Euclidean k-means: greedy k-means++ seeding (as scikit-learn's, `2 + ln k` trials
    /// per centre), then Lloyd iterations. `beta` is ignored; the weights are all `1/dim`.
    KMeansPlusPlus,
}

/// The parameters of [`cluster`]. [`Default`] gives the documented defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterParams {
    /// Number of clusters (words). Default 100 (the paper's K).
    pub k: usize,
    /// Default [`ClusterMethod::MinkowskiWeighted`].
    pub method: ClusterMethod,
    /// The Minkowski exponent, used both as the distance exponent `p` and the weight
    /// exponent (`beta = p`, as in the paper and the reference code), in `[1, 16]`.
    /// Default 2: the reference tool's fixed `optimal_p`, mean centres and the fastest
    /// kernels; 1 and 1.5 also have `powf`-free kernels, other values pay for `powf`.
    pub beta: f64,
    /// Cap on the assignment passes (the reference's `max_ite`). Default 100.
    pub max_iterations: usize,
    /// Seed of the subsample and of the k-means++ draws. Default 0.
    pub seed: u64,
    /// The iMWK initialisation searches its anomalous clusters on a seeded subsample of
    /// this many points when there are more (0: always on all points), and so does the
    /// k-means++-style top-up. Default 20,000: on 0.5 M x 7 points the initialisation
    /// then takes about 0.2 s instead of about 6 s, with no loss in the final criterion
    /// measured (README, "Geometric words: MWK-means"); the largest anomalous patterns,
    /// the ones that seed the run, are found in the sample too.
    pub init_sample: usize,
    /// The reference's `theta`: anomalous clusters with fewer points are dropped before the
    /// `k` largest are chosen. Default 0 (keep all, as the reference).
    pub anomalous_min_size: usize,
    /// Converged when at most `floor(tolerance * n)` labels changed in a pass. Default
    /// 1e-4: on 0.5 M points strictly stable labels can take hundreds of passes (Lloyd
    /// and MWK-means alike) for no change in the words; below 10,000 points it means
    /// stable labels, as in the reference. 0: always stable labels.
    pub tolerance: f64,
    /// MWK-means only: hold every weight at `1/dim` (MWK-means becomes Minkowski k-means,
    /// and for `beta = 2` Lloyd's k-means). Default false. Mostly a test hook.
    pub fixed_weights: bool,
    /// Start from these centres (`k x dim`, row-major) instead of the initialisation
    /// (with equal weights for MWK-means). Default none.
    pub initial_centres: Option<Vec<f64>>,
}

impl Default for ClusterParams {
    fn default() -> Self {
        ClusterParams {
            k: 100,
            method: ClusterMethod::MinkowskiWeighted,
            beta: 2.0,
            max_iterations: 100,
            seed: 0,
            init_sample: 20_000,
            anomalous_min_size: 0,
            tolerance: 1e-4,
            fixed_weights: false,
            initial_centres: None,
        }
    }
}

/// The result of [`cluster`].
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// Clusters.
    pub k: usize,
    /// Dimensions of the points.
    pub dim: usize,
    /// `k x dim`, row-major.
    pub centres: Vec<f64>,
    /// `k x dim` per-cluster feature weights; rows sum to 1 (MWK-means), or all `1/dim`
    /// (k-means++ and `fixed_weights`).
    pub weights: Vec<f64>,
    /// One label in `0..k` per point.
    pub labels: Vec<u32>,
    /// The criterion at the last assignment: `sum_i sum_v w_kv^beta |y_iv - c_kv|^beta`
    /// for MWK-means (with the centres and weights returned), the sum of squared
    /// Euclidean distances (inertia) for k-means++.
    pub criterion: f64,
    /// Assignment passes made (the last one found the labels stable if `converged`).
    pub iterations: usize,
    /// The labels were stable (within `tolerance`) before `max_iterations`.
    pub converged: bool,
    /// MWK-means: how many anomalous clusters the initialisation found (before `theta`
    /// and before keeping the `k` largest); 0 when it did not run.
    pub anomalous_clusters: usize,
    /// Clusters that were emptied and re-seeded during the run.
    pub reseeded: usize,
}

/// Rows per parallel task.
const BLOCK: usize = 2048;
/// Largest accepted `beta`.
const MAX_BETA: f64 = 16.0;
/// Largest accepted `max_iterations`.
const MAX_ITERATIONS: usize = 1_000_000;
/// Cap on the rounds that settle one anomalous cluster (the reference has none).
const ANOMALOUS_ROUNDS: usize = 100;
/// Fraction of the progress range given to the initialisation.
const INIT_SHARE: f64 = 0.2;

/// Clusters the `n x dim` row-major `data` (see the module documentation).
///
/// Errors: [`Error::InvalidArgument`] for empty or mis-sized data, a non-finite value,
/// `k = 0`, fewer distinct points than `k`, `beta` outside `[1, 16]` or NaN, a zero or
/// absurd iteration cap, a tolerance outside `[0, 1)`, or mis-sized or non-finite initial
/// centres; [`Error::Cancelled`] when the progress callback asks to stop.
pub fn cluster(
    data: &[f64],
    n: usize,
    dim: usize,
    params: &ClusterParams,
    progress: &Tracker,
) -> Result<Clustering> {
    validate(data, n, dim, params)?;
    let k = params.k;
    let mwk = params.method == ClusterMethod::MinkowskiWeighted;
    let beta = if mwk { params.beta } else { 2.0 };
    let mut rng = SplitMix64::new(params.seed);

    let mut anomalous = 0;
    let (centres, weights) = if let Some(c) = &params.initial_centres {
        (c.clone(), vec![1.0 / dim as f64; k * dim])
    } else if mwk {
        let (c, w, found) = imwk_seeds(data, n, dim, params, &mut rng, progress)?;
        anomalous = found;
        (c, w)
    } else {
        let c = kmeans_plus_plus(data, n, dim, k, &mut rng, progress)?;
        (c, vec![1.0 / dim as f64; k * dim])
    };
    progress.report(INIT_SHARE);
    progress.check("k-means")?;

    let mut state = State {
        data,
        n,
        dim,
        k,
        beta,
        centres,
        weights: if mwk && params.fixed_weights {
            vec![1.0 / dim as f64; k * dim]
        } else {
            weights
        },
        update_weights: mwk && !params.fixed_weights,
        unit_coefficients: !mwk,
    };
    let mut result = state.run(params, progress)?;
    result.anomalous_clusters = anomalous;
    progress.finish("k-means")?;
    Ok(result)
}

fn invalid(msg: String) -> Error {
    Error::InvalidArgument(msg)
}

fn validate(data: &[f64], n: usize, dim: usize, params: &ClusterParams) -> Result<()> {
    let k = params.k;
    if n == 0 || dim == 0 {
        return Err(invalid(format!(
            "k-means: no data ({n} points of {dim} dimensions)"
        )));
    }
    match n.checked_mul(dim) {
        Some(len) if len == data.len() => {}
        _ => {
            return Err(invalid(format!(
                "k-means: {} values do not make {n} points of {dim} dimensions",
                data.len()
            )))
        }
    }
    if let Some(i) = data.iter().position(|x| !x.is_finite()) {
        return Err(invalid(format!(
            "k-means: point {} has a non-finite value ({}) in dimension {}",
            i / dim,
            data[i],
            i % dim
        )));
    }
    if k == 0 {
        return Err(invalid("k-means: k must be at least 1".into()));
    }
    if k > n {
        return Err(invalid(format!(
            "k-means: {n} points cannot make k = {k} clusters"
        )));
    }
    if params.method == ClusterMethod::MinkowskiWeighted
        && !(params.beta >= 1.0 && params.beta <= MAX_BETA)
    {
        return Err(invalid(format!(
            "MWK-means: beta must be in [1, {MAX_BETA}], not {}",
            params.beta
        )));
    }
    if params.max_iterations == 0 || params.max_iterations > MAX_ITERATIONS {
        return Err(invalid(format!(
            "k-means: max_iterations must be in 1..={MAX_ITERATIONS}, not {}",
            params.max_iterations
        )));
    }
    if !(params.tolerance >= 0.0 && params.tolerance < 1.0) {
        return Err(invalid(format!(
            "k-means: tolerance must be in [0, 1), not {}",
            params.tolerance
        )));
    }
    if let Some(c) = &params.initial_centres {
        if c.len() != k * dim {
            return Err(invalid(format!(
                "k-means: {} initial centre values for k = {k} centres of {dim} dimensions",
                c.len()
            )));
        }
        if c.iter().any(|x| !x.is_finite()) {
            return Err(invalid("k-means: an initial centre is not finite".into()));
        }
    }
    // At least k distinct points (-0.0 and 0.0 are the same point); stops at k.
    let mut seen: HashSet<Vec<u64>> = HashSet::with_capacity(k.min(1 << 16));
    for row in data.chunks_exact(dim) {
        seen.insert(row.iter().map(|&x| (x + 0.0).to_bits()).collect());
        if seen.len() >= k {
            return Ok(());
        }
    }
    Err(invalid(format!(
        "k-means: {} distinct points cannot make k = {k} clusters",
        seen.len()
    )))
}
