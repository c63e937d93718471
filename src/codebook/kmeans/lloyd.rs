//! The alternating iterations from the seeds: assignment (blocked, the squared kernel
//! for `beta = 2`), re-seeding of empty clusters, centres and weights, until the labels
//! settle.

use super::*;

/// The iteration's state: centres and weights of the `k` clusters.
pub(super) struct State<'a> {
    pub(super) data: &'a [f64],
    pub(super) n: usize,
    pub(super) dim: usize,
    pub(super) k: usize,
    pub(super) beta: f64,
    pub(super) centres: Vec<f64>,
    pub(super) weights: Vec<f64>,
    pub(super) update_weights: bool,
    /// Plain Euclidean k-means: the distance coefficients are 1, not `w^beta`.
    pub(super) unit_coefficients: bool,
}

impl State<'_> {
    /// Alternates assignment and update until the labels are stable or the cap.
    pub(super) fn run(&mut self, params: &ClusterParams, progress: &Tracker) -> Result<Clustering> {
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
    pub(super) fn assign(
        &self,
        labels: &mut [u32],
        previous: &[u32],
        contrib: &mut [f64],
    ) -> (f64, usize) {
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
    pub(super) fn assign_squared(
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
    pub(super) fn reseed_empty(&self, labels: &mut [u32], contrib: &mut [f64]) -> usize {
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
    pub(super) fn update(&mut self, labels: &[u32]) {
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
pub(super) fn first_min(d: &[f64]) -> usize {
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
pub(super) const SUB: usize = 256;
/// Clusters per register block of the assignment kernel.
pub(super) const LANES: usize = 8;

/// Assigns one block of rows; returns (sum of contributions, labels changed). `ct` and
/// `at` are `dim x kp` (clusters padded to a multiple of [`LANES`] with zero
/// coefficients), so each group of `LANES` distances stays in registers over the
/// dimensions.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub(super) fn assign_block<P: PowFn>(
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
}
