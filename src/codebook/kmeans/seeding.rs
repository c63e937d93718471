//! The seeds of a run: the anomalous-pattern clusters (iMWK), k-means++ and its greedy
//! draws, the top-up of missing seeds, and the seeded random numbers they draw with.

use super::*;

/// SplitMix64 (Steele, Lea & Flood 2014): small, seedable, and the same on every
/// platform.
pub(super) struct SplitMix64(pub(super) u64);

impl SplitMix64 {
    pub(super) fn new(seed: u64) -> Self {
        SplitMix64(seed ^ 0x6a09_e667_f3bc_c909)
    }
    pub(super) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub(super) fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in `0..n` (`n > 0`).
    pub(super) fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }
}

/// A draw proportional to `mass` (non-negative): the first index whose running sum
/// exceeds `u * total`, found through per-block sums (combined in block order). `None`
/// when the total is zero.
pub(super) fn draw_proportional(mass: &[f64], rng: &mut SplitMix64) -> Option<usize> {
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
pub(super) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Greedy k-means++ seeding (Arthur & Vassilvitskii 2007, with scikit-learn's
/// `2 + floor(ln k)` candidates per centre, keeping the one that lowers the potential
/// most; ties: the first drawn).
pub(super) fn kmeans_plus_plus(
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
pub(super) fn trials(k: usize) -> usize {
    2 + (k as f64).ln().floor() as usize
}

/// `closest[i] = min(closest[i], sum_v a_v |y_iv - c_v|^beta)`.
pub(super) fn fold_closest<P: PowFn>(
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
pub(super) fn greedy_draw<P: PowFn>(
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
pub(super) fn imwk_seeds(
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
pub(super) fn top_up(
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

#[cfg(test)]
mod tests {
    use super::*;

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
