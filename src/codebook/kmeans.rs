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
    pub k: usize,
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

/// SplitMix64 (Steele, Lea & Flood 2014): small, seedable, and the same on every
/// platform.
struct SplitMix64(u64);

impl SplitMix64 {
    fn new(seed: u64) -> Self {
        SplitMix64(seed ^ 0x6a09_e667_f3bc_c909)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// A draw proportional to `mass` (non-negative): the first index whose running sum
/// exceeds `u * total`, found through per-block sums (combined in block order). `None`
/// when the total is zero.
fn draw_proportional(mass: &[f64], rng: &mut SplitMix64) -> Option<usize> {
    let sums: Vec<f64> = mass.par_chunks(BLOCK).map(|b| b.iter().sum()).collect();
    let total: f64 = sums.iter().sum();
    if total <= 0.0 {
        return None;
    }
    let mut r = rng.unit() * total;
    let mut last_positive = None;
    for (b, &s) in sums.iter().enumerate() {
        if r < s {
            let lo = b * BLOCK;
            for (j, &m) in mass[lo..(lo + BLOCK).min(mass.len())].iter().enumerate() {
                if m > 0.0 {
                    last_positive = Some(lo + j);
                    if r < m {
                        return Some(lo + j);
                    }
                    r -= m;
                }
            }
            // Rounding between the block sum and its terms: the block's last mass.
            return last_positive;
        }
        r -= s;
        if s > 0.0 {
            last_positive = Some(b);
        }
    }
    // Rounding past the end: the last positive mass.
    let b = last_positive?;
    let lo = b * BLOCK;
    mass[lo..(lo + BLOCK).min(mass.len())]
        .iter()
        .rposition(|&m| m > 0.0)
        .map(|j| lo + j)
}

#[inline(always)]
fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Greedy k-means++ seeding (Arthur & Vassilvitskii 2007, with scikit-learn's
/// `2 + floor(ln k)` candidates per centre, keeping the one that lowers the potential
/// most; ties: the first drawn).
fn kmeans_plus_plus(
    data: &[f64],
    n: usize,
    dim: usize,
    k: usize,
    rng: &mut SplitMix64,
    progress: &Tracker,
) -> Result<Vec<f64>> {
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    let ones = vec![1.0; dim];
    let first = rng.below(n);
    let mut centres = row(first).to_vec();
    let mut closest = vec![f64::INFINITY; n];
    fold_closest(Sq, data, dim, &mut closest, row(first), &ones);
    for c in 1..k {
        progress.report(INIT_SHARE * c as f64 / k as f64);
        progress.check("the k-means++ seeding")?;
        let chosen = greedy_draw(Sq, data, dim, &mut closest, &ones, trials(k), rng)
            .expect("at least k distinct points");
        centres.extend_from_slice(row(chosen));
    }
    Ok(centres)
}

/// Candidates per greedy k-means++ step (scikit-learn's choice).
fn trials(k: usize) -> usize {
    2 + (k as f64).ln().floor() as usize
}

/// `closest[i] = min(closest[i], sum_v a_v |y_iv - c_v|^beta)`.
fn fold_closest<P: PowFn>(
    p: P,
    data: &[f64],
    dim: usize,
    closest: &mut [f64],
    c: &[f64],
    a: &[f64],
) {
    closest
        .par_iter_mut()
        .with_min_len(BLOCK)
        .zip(data.par_chunks(dim))
        .for_each(|(d, y)| *d = d.min(wdist(p, y, c, a)));
}

/// One greedy k-means++ step: `trials` points drawn proportionally to `closest`, the one
/// whose addition (distance coefficients `a`) leaves the smallest potential wins (ties:
/// the first drawn); `closest` is updated with it. `None` when every mass is zero.
fn greedy_draw<P: PowFn>(
    p: P,
    data: &[f64],
    dim: usize,
    closest: &mut [f64],
    a: &[f64],
    trials: usize,
    rng: &mut SplitMix64,
) -> Option<usize> {
    let mut candidates = Vec::with_capacity(trials);
    for _ in 0..trials {
        candidates.push(draw_proportional(closest, rng)?);
    }
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    // The potential with each candidate added, per block, then in block order.
    let partials: Vec<Vec<f64>> = data
        .par_chunks(BLOCK * dim)
        .zip(closest.par_chunks(BLOCK))
        .map(|(rows, near)| {
            candidates
                .iter()
                .map(|&cand| {
                    rows.chunks_exact(dim)
                        .zip(near)
                        .map(|(y, &d)| d.min(wdist(p, y, row(cand), a)))
                        .sum()
                })
                .collect()
        })
        .collect();
    let mut best = 0;
    let mut best_pot = f64::INFINITY;
    for t in 0..trials {
        let pot: f64 = partials.iter().map(|q| q[t]).sum();
        if pot < best_pot {
            (best, best_pot) = (t, pot);
        }
    }
    let chosen = candidates[best];
    fold_closest(p, data, dim, closest, row(chosen), a);
    Some(chosen)
}

/// The iMWK seeds: the `k` largest anomalous clusters (on the subsample), topped up
/// k-means++-style when there are fewer. Returns centres, weights and the number of
/// anomalous clusters found.
fn imwk_seeds(
    data: &[f64],
    n: usize,
    dim: usize,
    params: &ClusterParams,
    rng: &mut SplitMix64,
    progress: &Tracker,
) -> Result<(Vec<f64>, Vec<f64>, usize)> {
    let k = params.k;
    let beta = params.beta;
    let rows: Vec<usize> = if params.init_sample > 0 && n > params.init_sample {
        // Partial Fisher-Yates, then in index order.
        let mut idx: Vec<usize> = (0..n).collect();
        for i in 0..params.init_sample {
            let j = i + rng.below(n - i);
            idx.swap(i, j);
        }
        idx.truncate(params.init_sample);
        idx.sort_unstable();
        idx
    } else {
        (0..n).collect()
    };
    let found = anomalous_clusters(
        data,
        dim,
        &rows,
        beta,
        params.anomalous_min_size,
        ANOMALOUS_ROUNDS,
        progress,
        (0.0, 0.8 * INIT_SHARE),
    )?;
    let count = found.len();
    // The k largest, ties to the one found first.
    let mut order: Vec<usize> = (0..count).collect();
    order.sort_by(|&a, &b| found[b].size.cmp(&found[a].size).then(a.cmp(&b)));
    order.truncate(k);
    let mut centres = Vec::with_capacity(k * dim);
    let mut weights = Vec::with_capacity(k * dim);
    for &j in &order {
        centres.extend_from_slice(&found[j].centre);
        weights.extend_from_slice(&found[j].weights);
    }
    let have = order.len();
    if have < k {
        // The top-up runs on the initialisation's points, or on all when those have too
        // few distinct points left.
        let sub: Vec<f64>;
        let (pts, m) = if rows.len() < n {
            sub = rows
                .iter()
                .flat_map(|&i| &data[i * dim..(i + 1) * dim])
                .copied()
                .collect();
            (&sub[..], rows.len())
        } else {
            (data, n)
        };
        if !top_up(
            pts,
            m,
            dim,
            beta,
            k,
            &mut centres,
            &mut weights,
            rng,
            progress,
        )? {
            centres.truncate(have * dim);
            weights.truncate(have * dim);
            let done = top_up(
                data,
                n,
                dim,
                beta,
                k,
                &mut centres,
                &mut weights,
                rng,
                progress,
            )?;
            debug_assert!(done, "at least k distinct points");
        }
    }
    Ok((centres, weights, count))
}

/// Greedy k-means++-style top-up of the seeds to `k`, drawing from the `m` points `pts`:
/// of `2 + ln k` candidates drawn with probability proportional to the weighted distance
/// to the nearest seed (each seed with its own weights), the one that lowers the total
/// most; the new seeds get equal weights. `false` when the points ran out of positive
/// distances (too few distinct points among them).
#[allow(clippy::too_many_arguments)]
fn top_up(
    pts: &[f64],
    m: usize,
    dim: usize,
    beta: f64,
    k: usize,
    centres: &mut Vec<f64>,
    weights: &mut Vec<f64>,
    rng: &mut SplitMix64,
    progress: &Tracker,
) -> Result<bool> {
    let have = centres.len() / dim;
    let equal = vec![1.0 / dim as f64; dim];
    let coef = |w: &[f64]| -> Vec<f64> { w.iter().map(|&x| pow_beta(x, beta)).collect() };
    let a_equal = coef(&equal);
    let ones = vec![1.0; dim];
    let mut closest = vec![f64::INFINITY; m];
    let mut euclid = vec![f64::INFINITY; m];
    for j in 0..have {
        let (c, a) = (
            &centres[j * dim..(j + 1) * dim],
            coef(&weights[j * dim..(j + 1) * dim]),
        );
        with_pow!(beta, |p| fold_closest(p, pts, dim, &mut closest, c, &a));
        fold_closest(Sq, pts, dim, &mut euclid, c, &ones);
    }
    for j in have..k {
        progress.report(INIT_SHARE * (0.8 + 0.2 * j as f64 / k as f64));
        progress.check("the iMWK-means initialisation")?;
        let pick = if j == 0 {
            Some(rng.below(m))
        } else {
            match with_pow!(beta, |p| greedy_draw(
                p,
                pts,
                dim,
                &mut closest,
                &a_equal,
                trials(k),
                rng
            )) {
                Some(i) => Some(i),
                // Every point sits on a seed under the seeds' weights (beta = 1 weights
                // can ignore features): draw by Euclidean distance instead.
                None => draw_proportional(&euclid, rng),
            }
        };
        let Some(i) = pick else {
            return Ok(false);
        };
        let c = &pts[i * dim..(i + 1) * dim];
        with_pow!(beta, |p| fold_closest(
            p,
            pts,
            dim,
            &mut closest,
            c,
            &a_equal
        ));
        fold_closest(Sq, pts, dim, &mut euclid, c, &ones);
        centres.extend_from_slice(c);
        weights.extend_from_slice(&equal);
    }
    Ok(true)
}

/// The iteration's state: centres and weights of the `k` clusters.
struct State<'a> {
    data: &'a [f64],
    n: usize,
    dim: usize,
    k: usize,
    beta: f64,
    centres: Vec<f64>,
    weights: Vec<f64>,
    update_weights: bool,
    /// Plain Euclidean k-means: the distance coefficients are 1, not `w^beta`.
    unit_coefficients: bool,
}

impl State<'_> {
    /// Alternates assignment and update until the labels are stable or the cap.
    fn run(&mut self, params: &ClusterParams, progress: &Tracker) -> Result<Clustering> {
        let (n, k, dim) = (self.n, self.k, self.dim);
        let mut labels = vec![u32::MAX; n];
        let mut previous = vec![u32::MAX; n];
        let mut contrib = vec![0.0; n];
        let allowed = (params.tolerance * n as f64).floor() as usize;
        let mut reseeded = 0;
        let mut iterations = 0;
        let mut converged = false;
        let mut criterion;
        loop {
            iterations += 1;
            let (crit, changed) = self.assign(&mut labels, &previous, &mut contrib);
            criterion = crit;
            if iterations > 1 && changed <= allowed {
                converged = true;
                break;
            }
            if iterations >= params.max_iterations {
                break;
            }
            progress.report(
                INIT_SHARE + (1.0 - INIT_SHARE) * iterations as f64 / params.max_iterations as f64,
            );
            progress.check("k-means")?;
            reseeded += self.reseed_empty(&mut labels, &mut contrib);
            self.update(&labels);
            std::mem::swap(&mut labels, &mut previous);
        }
        let weights = if self.unit_coefficients {
            vec![1.0 / dim as f64; k * dim]
        } else {
            std::mem::take(&mut self.weights)
        };
        Ok(Clustering {
            k,
            dim,
            centres: std::mem::take(&mut self.centres),
            weights,
            labels,
            criterion,
            iterations,
            converged,
            anomalous_clusters: 0,
            reseeded,
        })
    }

    /// Labels (ties: lowest cluster), contributions, the criterion and how many labels
    /// differ from `previous`.
    fn assign(&self, labels: &mut [u32], previous: &[u32], contrib: &mut [f64]) -> (f64, usize) {
        let (k, dim, beta) = (self.k, self.dim, self.beta);
        if beta == 2.0 {
            return self.assign_squared(labels, previous, contrib);
        }
        // Transposed (dim x kp) centres and coefficients, padded with zero coefficients:
        // the inner loop runs over clusters.
        let kp = k.div_ceil(LANES) * LANES;
        let mut ct = vec![0.0; dim * kp];
        let mut at = vec![0.0; dim * kp];
        for j in 0..k {
            for v in 0..dim {
                ct[v * kp + j] = self.centres[j * dim + v];
                at[v * kp + j] = if self.unit_coefficients {
                    1.0
                } else {
                    pow_beta(self.weights[j * dim + v], beta)
                };
            }
        }
        let partials: Vec<(f64, usize)> = with_pow!(beta, |p| labels
            .par_chunks_mut(BLOCK)
            .zip(contrib.par_chunks_mut(BLOCK))
            .zip(self.data.par_chunks(BLOCK * dim))
            .zip(previous.par_chunks(BLOCK))
            .map(|(((lab, con), rows), prev)| {
                assign_block(p, rows, dim, k, &ct, &at, lab, con, prev)
            })
            .collect());
        let mut criterion = 0.0;
        let mut changed = 0;
        for (c, m) in partials {
            criterion += c;
            changed += m;
        }
        (criterion, changed)
    }

    /// [`Self::assign`] for `beta = 2`: `sum_v a_kv (y_v - c_kv)^2 = sum_v a_kv y_v^2 -
    /// 2 sum_v a_kv c_kv y_v + sum_v a_kv c_kv^2`, the first two terms for a sub-block of
    /// points as one matrix product (faer's, sequential, SIMD chosen at run time), as
    /// scikit-learn does; the chosen cluster's distance is then recomputed directly, so
    /// the contributions and the criterion carry no cancellation error. Only labels at a
    /// near-tie (within rounding) can differ from the direct kernel.
    fn assign_squared(
        &self,
        labels: &mut [u32],
        previous: &[u32],
        contrib: &mut [f64],
    ) -> (f64, usize) {
        let (k, dim) = (self.k, self.dim);
        let coef: Vec<f64> = if self.unit_coefficients {
            vec![1.0; k * dim]
        } else {
            self.weights.iter().map(|&w| w * w).collect()
        };
        // K x (2dim + 1), column-major: [a | -2 a c | sum_v a c^2], against
        // [y^2; y; 1] per point.
        let depth = 2 * dim + 1;
        let mut wt = vec![0.0; k * depth];
        for j in 0..k {
            for v in 0..dim {
                let (a, c) = (coef[j * dim + v], self.centres[j * dim + v]);
                wt[v * k + j] = a;
                wt[(dim + v) * k + j] = -2.0 * a * c;
                wt[2 * dim * k + j] += a * c * c;
            }
        }
        let wt = MatRef::from_column_major_slice(&wt, k, depth);
        let centres = &self.centres;
        let partials: Vec<(f64, usize)> = labels
            .par_chunks_mut(BLOCK)
            .zip(contrib.par_chunks_mut(BLOCK))
            .zip(self.data.par_chunks(BLOCK * dim))
            .zip(previous.par_chunks(BLOCK))
            .map(|(((lab, con), rows), prev)| {
                let mut yt = vec![1.0; SUB * depth];
                let mut dst = vec![0.0; k * SUB];
                let (mut sum, mut changed) = (0.0, 0usize);
                for (((rows, lab), con), prev) in rows
                    .chunks(SUB * dim)
                    .zip(lab.chunks_mut(SUB))
                    .zip(con.chunks_mut(SUB))
                    .zip(prev.chunks(SUB))
                {
                    let r = lab.len();
                    for (col, y) in yt.chunks_exact_mut(depth).zip(rows.chunks_exact(dim)) {
                        for v in 0..dim {
                            col[v] = y[v] * y[v];
                            col[dim + v] = y[v];
                        }
                    }
                    gemm(
                        MatMut::from_column_major_slice_mut(&mut dst[..k * r], k, r),
                        Accum::Replace,
                        wt,
                        MatRef::from_column_major_slice(&yt[..depth * r], depth, r),
                        1.0,
                    );
                    for (i, d) in dst[..k * r].chunks_exact(k).enumerate() {
                        let best = first_min(d);
                        let y = &rows[i * dim..(i + 1) * dim];
                        let exact = wdist(
                            Sq,
                            y,
                            &centres[best * dim..(best + 1) * dim],
                            &coef[best * dim..(best + 1) * dim],
                        );
                        lab[i] = best as u32;
                        con[i] = exact;
                        sum += exact;
                        changed += (best as u32 != prev[i]) as usize;
                    }
                }
                (sum, changed)
            })
            .collect();
        let mut criterion = 0.0;
        let mut changed = 0;
        for (c, m) in partials {
            criterion += c;
            changed += m;
        }
        (criterion, changed)
    }

    /// Gives every empty cluster the point of largest contribution from a cluster of two
    /// points or more; returns how many were re-seeded.
    fn reseed_empty(&self, labels: &mut [u32], contrib: &mut [f64]) -> usize {
        let (k, dim) = (self.k, self.dim);
        let mut counts = vec![0usize; k];
        for &l in labels.iter() {
            counts[l as usize] += 1;
        }
        let mut reseeded = 0;
        for e in 0..k {
            if counts[e] > 0 {
                continue;
            }
            let mut best: Option<(usize, f64)> = None;
            for (i, (&l, &c)) in labels.iter().zip(contrib.iter()).enumerate() {
                if counts[l as usize] >= 2 && best.is_none_or(|(_, b)| c > b) {
                    best = Some((i, c));
                }
            }
            let Some((mut pick, top)) = best else {
                break; // cannot happen: k <= n
            };
            if top <= 0.0 {
                let mut far = -1.0;
                for (i, &l) in labels.iter().enumerate() {
                    if counts[l as usize] >= 2 {
                        let c = &self.centres[l as usize * dim..(l as usize + 1) * dim];
                        let d = sq_dist(&self.data[i * dim..(i + 1) * dim], c);
                        if d > far {
                            (pick, far) = (i, d);
                        }
                    }
                }
            }
            counts[labels[pick] as usize] -= 1;
            counts[e] = 1;
            labels[pick] = e as u32;
            contrib[pick] = 0.0;
            reseeded += 1;
        }
        reseeded
    }

    /// Minkowski centres and, for MWK-means, the weights of the partition `labels`.
    fn update(&mut self, labels: &[u32]) {
        let (n, k, dim, beta) = (self.n, self.k, self.dim, self.beta);
        // Members of each cluster in index order (counting sort).
        let mut start = vec![0usize; k + 1];
        for &l in labels {
            start[l as usize + 1] += 1;
        }
        for j in 0..k {
            start[j + 1] += start[j];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; n];
        for (i, &l) in labels.iter().enumerate() {
            members[fill[l as usize]] = i as u32;
            fill[l as usize] += 1;
        }
        let data = self.data;
        let want_dispersion = self.update_weights;
        let rows: Vec<Option<(Vec<f64>, Vec<f64>)>> = (0..k)
            .into_par_iter()
            .map(|j| {
                let m = &members[start[j]..start[j + 1]];
                if m.is_empty() {
                    return None;
                }
                let mut centre = vec![0.0; dim];
                let mut disp = vec![0.0; dim];
                let mut col = Vec::with_capacity(m.len());
                for v in 0..dim {
                    col.clear();
                    col.extend(m.iter().map(|&i| data[i as usize * dim + v]));
                    let c = centre_1d(&mut col, beta);
                    centre[v] = c;
                    if want_dispersion {
                        disp[v] =
                            with_pow!(beta, |p| col.iter().map(|&y| p.pow(y - c)).sum::<f64>());
                    }
                }
                Some((centre, disp))
            })
            .collect();
        let mut dispersion = vec![0.0; k * dim];
        for (j, r) in rows.into_iter().enumerate() {
            if let Some((c, d)) = r {
                self.centres[j * dim..(j + 1) * dim].copy_from_slice(&c);
                dispersion[j * dim..(j + 1) * dim].copy_from_slice(&d);
            }
        }
        if want_dispersion {
            // Finite data and beta <= 16: dispersions of points in f64 range stay finite
            // unless the data are astronomically spread; keep the old weights then.
            let mut w = dispersion;
            if weights_from_dispersion(&mut w, dim, beta, Regularise::Mean).is_ok()
                && w.iter().all(|x| x.is_finite())
            {
                self.weights = w;
            }
        }
    }
}

/// The index of the first smallest value (`d` non-empty, no NaN): a minimum and its
/// index per lane, then the lowest index among the lanes holding the minimum.
#[inline(always)]
fn first_min(d: &[f64]) -> usize {
    let mut mins = [f64::INFINITY; LANES];
    let mut idx = [usize::MAX; LANES];
    let mut chunks = d.chunks_exact(LANES);
    for (c, chunk) in chunks.by_ref().enumerate() {
        for t in 0..LANES {
            if chunk[t] < mins[t] {
                mins[t] = chunk[t];
                idx[t] = c * LANES + t;
            }
        }
    }
    let base = d.len() - chunks.remainder().len();
    for (t, &x) in chunks.remainder().iter().enumerate() {
        if x < mins[t] {
            mins[t] = x;
            idx[t] = base + t;
        }
    }
    let m = mins
        .iter()
        .fold(f64::INFINITY, |a, &b| if b < a { b } else { a });
    let mut best = usize::MAX;
    for t in 0..LANES {
        if mins[t] == m && idx[t] < best {
            best = idx[t];
        }
    }
    best.min(d.len() - 1)
}

/// Points per matrix product in the `beta = 2` assignment.
const SUB: usize = 256;
/// Clusters per register block of the assignment kernel.
const LANES: usize = 8;

/// Assigns one block of rows; returns (sum of contributions, labels changed). `ct` and
/// `at` are `dim x kp` (clusters padded to a multiple of [`LANES`] with zero
/// coefficients), so each group of `LANES` distances stays in registers over the
/// dimensions.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn assign_block<P: PowFn>(
    p: P,
    rows: &[f64],
    dim: usize,
    k: usize,
    ct: &[f64],
    at: &[f64],
    labels: &mut [u32],
    contrib: &mut [f64],
    previous: &[u32],
) -> (f64, usize) {
    let kp = ct.len() / dim;
    let mut sum = 0.0;
    let mut changed = 0;
    for (((y, l), c), &prev) in rows
        .chunks_exact(dim)
        .zip(labels.iter_mut())
        .zip(contrib.iter_mut())
        .zip(previous)
    {
        let (mut best, mut bd) = (0usize, f64::INFINITY);
        for j0 in (0..k).step_by(LANES) {
            let mut acc = [0.0f64; LANES];
            for (v, &yv) in y.iter().enumerate() {
                let cr: &[f64; LANES] = ct[v * kp + j0..v * kp + j0 + LANES].try_into().unwrap();
                let ar: &[f64; LANES] = at[v * kp + j0..v * kp + j0 + LANES].try_into().unwrap();
                for t in 0..LANES {
                    acc[t] += ar[t] * p.pow(yv - cr[t]);
                }
            }
            let valid = &acc[..LANES.min(k - j0)];
            // A vector minimum first; the (first) index only when it improves.
            let m = valid
                .iter()
                .fold(f64::INFINITY, |a, &b| if b < a { b } else { a });
            if m < bd {
                bd = m;
                best = j0 + valid.iter().position(|&d| d == m).unwrap_or(0);
            }
        }
        *l = best as u32;
        *c = bd;
        sum += bd;
        changed += (best as u32 != prev) as usize;
    }
    (sum, changed)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The matrix-product kernel (beta = 2) and the direct one give the same labels and
    /// the same contributions (both recomputed directly) on random data and weights.
    #[test]
    fn squared_kernel_matches_the_direct_kernel() {
        let (n, dim, k) = (3000, 7, 37);
        let mut rng = SplitMix64::new(3);
        let data: Vec<f64> = (0..n * dim).map(|_| 2.0 * rng.unit() - 1.0).collect();
        let centres: Vec<f64> = (0..k * dim).map(|_| 2.0 * rng.unit() - 1.0).collect();
        let mut weights: Vec<f64> = (0..k * dim).map(|_| rng.unit() + 0.01).collect();
        for row in weights.chunks_mut(dim) {
            let s: f64 = row.iter().sum();
            row.iter_mut().for_each(|w| *w /= s);
        }
        let state = State {
            data: &data,
            n,
            dim,
            k,
            beta: 2.0,
            centres: centres.clone(),
            weights: weights.clone(),
            update_weights: true,
            unit_coefficients: false,
        };
        let previous = vec![u32::MAX; n];
        let (mut l1, mut c1) = (vec![0; n], vec![0.0; n]);
        let (crit, changed) = state.assign_squared(&mut l1, &previous, &mut c1);
        assert_eq!(changed, n);
        // The direct kernel on the same padded layout as `assign` builds.
        let kp = k.div_ceil(LANES) * LANES;
        let (mut ct, mut at) = (vec![0.0; dim * kp], vec![0.0; dim * kp]);
        for j in 0..k {
            for v in 0..dim {
                ct[v * kp + j] = centres[j * dim + v];
                at[v * kp + j] = weights[j * dim + v].powi(2);
            }
        }
        let (mut l2, mut c2) = (vec![0; n], vec![0.0; n]);
        let (crit2, _) = assign_block(Sq, &data, dim, k, &ct, &at, &mut l2, &mut c2, &previous);
        assert_eq!(l1, l2);
        for (a, b) in c1.iter().zip(&c2) {
            assert!((a - b).abs() <= 1e-15 * b.max(1e-300), "{a} {b}");
        }
        assert!((crit - crit2).abs() <= 1e-12 * crit2);
    }

    #[test]
    fn first_min_is_the_first_smallest() {
        let mut rng = SplitMix64::new(5);
        for len in 1..40 {
            let d: Vec<f64> = (0..len).map(|_| (rng.unit() * 4.0).floor()).collect();
            let want = (0..len).fold(0, |b, j| if d[j] < d[b] { j } else { b });
            assert_eq!(first_min(&d), want, "{d:?}");
        }
    }

    #[test]
    fn proportional_draws_follow_the_masses() {
        let mut rng = SplitMix64::new(1);
        let mut mass = vec![0.0; 3 * BLOCK + 5];
        mass[7] = 1.0;
        mass[2 * BLOCK + 1] = 3.0;
        let mut hits = [0usize; 2];
        for _ in 0..4000 {
            match draw_proportional(&mass, &mut rng) {
                Some(7) => hits[0] += 1,
                Some(i) if i == 2 * BLOCK + 1 => hits[1] += 1,
                other => panic!("{other:?}"),
            }
        }
        assert!((hits[1] as f64 / 4000.0 - 0.75).abs() < 0.03, "{hits:?}");
        assert_eq!(draw_proportional(&[0.0; 10], &mut rng), None);
    }
}
