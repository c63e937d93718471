//! The Minkowski pieces of MWK-means (de Amorim & Mirkin 2012): the `|d|^beta` kernels,
//! the per-feature Minkowski centre, the dispersion-based feature weights and the
//! anomalous-pattern (iMWK) initialisation.
//!
//! Every function here is deterministic whatever the thread count: parallel loops run
//! over fixed blocks and every sum is taken sequentially, in index order, inside one task
//! or over per-block partials combined in block order.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::progress::Tracker;

/// `|d|^beta` of a difference `d`. The special cases keep `powf` out of the hot loops for
/// the exponents people use (1, 1.5, 2); any other exponent pays for `powf`.
pub(crate) trait PowFn: Copy + Send + Sync {
    fn pow(self, d: f64) -> f64;
}

#[derive(Clone, Copy)]
pub(crate) struct Abs;
#[derive(Clone, Copy)]
pub(crate) struct Sq;
#[derive(Clone, Copy)]
pub(crate) struct Pow15;
#[derive(Clone, Copy)]
pub(crate) struct PowGen(pub f64);

impl PowFn for Abs {
    #[inline(always)]
    fn pow(self, d: f64) -> f64 {
        d.abs()
    }
}
impl PowFn for Sq {
    #[inline(always)]
    fn pow(self, d: f64) -> f64 {
        d * d
    }
}
impl PowFn for Pow15 {
    #[inline(always)]
    fn pow(self, d: f64) -> f64 {
        let a = d.abs();
        a * a.sqrt()
    }
}
impl PowFn for PowGen {
    #[inline(always)]
    fn pow(self, d: f64) -> f64 {
        d.abs().powf(self.0)
    }
}

/// Runs `$body` with `$p` bound to the [`PowFn`] of `$beta` (monomorphised per case).
macro_rules! with_pow {
    ($beta:expr, |$p:ident| $body:expr) => {{
        let beta: f64 = $beta;
        if beta == 2.0 {
            let $p = $crate::codebook::minkowski::Sq;
            $body
        } else if beta == 1.0 {
            let $p = $crate::codebook::minkowski::Abs;
            $body
        } else if beta == 1.5 {
            let $p = $crate::codebook::minkowski::Pow15;
            $body
        } else {
            let $p = $crate::codebook::minkowski::PowGen(beta);
            $body
        }
    }};
}
pub(crate) use with_pow;

/// `x^beta` for one value (weights to the power beta, outside the hot loops).
pub(crate) fn pow_beta(x: f64, beta: f64) -> f64 {
    with_pow!(beta, |p| p.pow(x))
}

/// `argmin_c sum_i |y_i - c|^beta` of the values (their order is used for the sums, so
/// pass them in a fixed order). The median (midpoint of the two middle values for an
/// even count, as numpy's) for `beta = 1`, the mean for `beta = 2`, else a safeguarded
/// Newton iteration on the (increasing) derivative inside `[min, max]`, which brackets
/// the minimiser; bisection wherever a Newton step leaves the bracket or the second
/// derivative is infinite (`c` on a data value with `beta < 2`). `values` may be
/// reordered (by the median's selection).
pub(crate) fn centre_1d(values: &mut [f64], beta: f64) -> f64 {
    let n = values.len();
    debug_assert!(n > 0);
    if n == 1 {
        return values[0];
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut sum = 0.0;
    for &v in values.iter() {
        lo = lo.min(v);
        hi = hi.max(v);
        sum += v;
    }
    if lo == hi {
        return lo;
    }
    let mean = (sum / n as f64).clamp(lo, hi);
    if beta == 2.0 {
        return mean;
    }
    if beta == 1.0 {
        let mid = n / 2;
        let (_, &mut upper, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
        if n % 2 == 1 {
            return upper;
        }
        let lower = values[..mid]
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        return 0.5 * (lower + upper);
    }
    // g(c) = sum sign(c - y) |c - y|^(beta-1) (the derivative over beta), increasing;
    // g'(c) = (beta - 1) sum |c - y|^(beta-2).
    let derivative = |c: f64| -> (f64, f64) {
        let (mut g, mut gp) = (0.0, 0.0);
        for &y in values.iter() {
            let d = c - y;
            let a = d.abs();
            if a == 0.0 {
                if beta < 2.0 {
                    gp = f64::INFINITY;
                }
                continue;
            }
            let t = if beta == 1.5 {
                1.0 / a.sqrt()
            } else {
                a.powf(beta - 2.0)
            };
            g += (t * a).copysign(d);
            gp += t;
        }
        (g, (beta - 1.0) * gp)
    };
    let mut c = mean;
    for _ in 0..200 {
        let (g, gp) = derivative(c);
        if g == 0.0 {
            return c;
        }
        if g < 0.0 {
            lo = c;
        } else {
            hi = c;
        }
        let newton = c - g / gp;
        let next = if newton.is_finite() && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let scale = 1.0 + c.abs();
        if (next - c).abs() <= 1e-14 * scale || hi - lo <= 1e-14 * scale {
            return next;
        }
        c = next;
    }
    c
}

/// How the dispersions are regularised before they become weights.
#[derive(Clone, Copy)]
pub(crate) enum Regularise {
    /// `D += mean(D)` over all clusters and features (the reference MWK-means).
    Mean,
    /// `D += constant` (the reference iMWK initialisation uses 0.01).
    Constant(f64),
}

/// Feature weights from dispersions `d` (`k x dim`, `D_kv = sum_{i in S_k} |y_iv -
/// c_kv|^beta`), in place: `w_kv = 1 / sum_u (D_kv / D_ku)^(1/(beta-1))` after the
/// regularisation; for `beta = 1` all of a row's weight goes to its least-dispersed
/// feature (the first on a tie). A row of zero dispersions (possible only when every
/// dispersion is zero and the regularisation adds nothing) gets equal weights. Rows sum
/// to 1.
pub(crate) fn weights_from_dispersion(
    d: &mut [f64],
    dim: usize,
    beta: f64,
    reg: Regularise,
) -> Result<()> {
    let add = match reg {
        Regularise::Mean => d.iter().sum::<f64>() / d.len() as f64,
        Regularise::Constant(c) => c,
    };
    if !add.is_finite() {
        return Err(Error::Numerical(
            "MWK-means: the cluster dispersions overflowed (data too large for this beta)".into(),
        ));
    }
    for row in d.chunks_exact_mut(dim) {
        for x in row.iter_mut() {
            *x += add;
        }
        let (mut arg, mut min) = (0, f64::INFINITY);
        for (v, &x) in row.iter().enumerate() {
            if x < min {
                (arg, min) = (v, x);
            }
        }
        if beta == 1.0 {
            row.fill(0.0);
            row[arg] = 1.0;
        } else if min <= 0.0 {
            row.fill(1.0 / dim as f64);
        } else {
            let e = -1.0 / (beta - 1.0);
            let mut total = 0.0;
            for x in row.iter_mut() {
                let r = *x / min;
                *x = if beta == 2.0 { 1.0 / r } else { r.powf(e) };
                total += *x;
            }
            for x in row.iter_mut() {
                *x /= total;
            }
        }
    }
    Ok(())
}

/// One anomalous cluster of the iMWK initialisation: its centre, its weights and how
/// many points (of the initialisation's set) it took.
pub(crate) struct Anomalous {
    /// The cluster's centre.
    pub centre: Vec<f64>,
    /// Its feature weights (summing to 1).
    pub weights: Vec<f64>,
    /// How many points it took.
    pub size: usize,
}

const BLOCK: usize = 2048;

/// `sum_v a_v |y_v - c_v|^beta` for one point.
#[inline(always)]
pub(crate) fn wdist<P: PowFn>(p: P, y: &[f64], c: &[f64], a: &[f64]) -> f64 {
    let mut s = 0.0;
    for ((&y, &c), &a) in y.iter().zip(c).zip(a) {
        s += a * p.pow(y - c);
    }
    s
}

/// The per-feature Minkowski centre of the rows `members` of `data`.
fn centre_of(data: &[f64], dim: usize, members: &[usize], beta: f64) -> Vec<f64> {
    (0..dim)
        .into_par_iter()
        .map(|v| {
            let mut col: Vec<f64> = members.iter().map(|&i| data[i * dim + v]).collect();
            centre_1d(&mut col, beta)
        })
        .collect()
}

/// The anomalous-pattern clusters of the rows `rows` of `data`, in the order found
/// (de Amorim's `imwk_means`, ported): from the Minkowski centre `c0` of those rows, the
/// remaining point farthest from `c0` (unweighted `|.|^beta` distance, computed once) is a
/// tentative centre `t`; the points with `d_w(y, t) < d_w(y, c0)` (weights `w^beta` of
/// the tentative cluster, equal at first; the farthest point alone if none) form the
/// cluster; `t` moves to their Minkowski centre and `w` follows their dispersions (plus
/// 0.01), until the centre or the membership stops changing (or `max_inner` rounds). The
/// cluster is recorded if it has at least `theta` points, its points are removed, and the
/// search repeats until no point is left.
#[allow(clippy::too_many_arguments)]
pub(crate) fn anomalous_clusters(
    data: &[f64],
    dim: usize,
    rows: &[usize],
    beta: f64,
    theta: usize,
    max_inner: usize,
    tracker: &Tracker,
    progress: (f64, f64),
) -> Result<Vec<Anomalous>> {
    let total = rows.len();
    let c0 = centre_of(data, dim, rows, beta);
    let ones = vec![1.0; dim];
    let far: Vec<f64> = with_pow!(beta, |p| rows
        .par_iter()
        .with_min_len(BLOCK)
        .map(|&i| wdist(p, &data[i * dim..(i + 1) * dim], &c0, &ones))
        .collect());
    // Ascending distance to c0, ties by position: the farthest remaining point is last.
    let mut order: Vec<usize> = (0..total).collect();
    order.sort_by(|&a, &b| far[a].total_cmp(&far[b]).then(a.cmp(&b)));
    let mut remaining: Vec<usize> = order.into_iter().map(|j| rows[j]).collect();
    drop(far);

    let equal = vec![1.0 / dim as f64; dim];
    let mut found = Vec::new();
    let mut member = Vec::new();
    let mut previous: Vec<bool> = Vec::new();
    while !remaining.is_empty() {
        tracker.report(progress.0 + progress.1 * (1.0 - remaining.len() as f64 / total as f64));
        tracker.check("the iMWK-means initialisation")?;
        let last = *remaining.last().unwrap();
        let mut t = data[last * dim..(last + 1) * dim].to_vec();
        let mut w = equal.clone();
        previous.clear();
        for _ in 0..max_inner.max(1) {
            let a: Vec<f64> = w.iter().map(|&x| pow_beta(x, beta)).collect();
            with_pow!(beta, |p| remaining
                .par_iter()
                .with_min_len(BLOCK)
                .map(|&i| {
                    let y = &data[i * dim..(i + 1) * dim];
                    wdist(p, y, &t, &a) < wdist(p, y, &c0, &a)
                })
                .collect_into_vec(&mut member));
            if !member.iter().any(|&b| b) {
                *member.last_mut().unwrap() = true;
            }
            let members: Vec<usize> = remaining
                .iter()
                .zip(&member)
                .filter(|(_, &b)| b)
                .map(|(&i, _)| i)
                .collect();
            let nt = centre_of(data, dim, &members, beta);
            if nt == t || member == previous {
                break;
            }
            t = nt;
            previous.clone_from(&member);
            // The weights of the tentative cluster: its dispersions about t, + 0.01.
            let mut disp: Vec<f64> = with_pow!(beta, |p| (0..dim)
                .into_par_iter()
                .map(|v| members
                    .iter()
                    .map(|&i| p.pow(data[i * dim + v] - t[v]))
                    .sum::<f64>())
                .collect());
            weights_from_dispersion(&mut disp, dim, beta, Regularise::Constant(0.01))?;
            w = disp;
        }
        let size = member.iter().filter(|&&b| b).count();
        if size >= theta {
            found.push(Anomalous {
                centre: t,
                weights: w,
                size,
            });
        }
        let mut keep = member.iter();
        remaining.retain(|_| !*keep.next().unwrap());
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn objective(values: &[f64], c: f64, beta: f64) -> f64 {
        values.iter().map(|&y| (y - c).abs().powf(beta)).sum()
    }

    #[test]
    fn centre_minimises_the_minkowski_objective() {
        let values: Vec<f64> = (0..101)
            .map(|i| ((i * 37 % 101) as f64 / 50.0 - 1.0).powi(3) + 0.01 * i as f64)
            .collect();
        for beta in [1.0, 1.2, 1.5, 2.0, 3.0, 7.5] {
            let mut v = values.clone();
            let c = centre_1d(&mut v, beta);
            let f = objective(&values, c, beta);
            // No grid point nearby does better (beyond rounding).
            for s in 1..=200 {
                for sign in [-1.0, 1.0] {
                    let other = c + sign * s as f64 * 1e-6;
                    assert!(
                        objective(&values, other, beta) >= f * (1.0 - 1e-13),
                        "beta {beta}"
                    );
                }
            }
        }
        // The median convention, the mean, and the degenerate cases.
        assert_eq!(centre_1d(&mut [3.0, 1.0, 2.0, 10.0], 1.0), 2.5);
        assert_eq!(centre_1d(&mut [3.0, 1.0, 10.0], 1.0), 3.0);
        assert_eq!(centre_1d(&mut [1.0, 2.0, 6.0], 2.0), 3.0);
        assert_eq!(centre_1d(&mut [0.7], 1.5), 0.7);
        assert_eq!(centre_1d(&mut [0.7, 0.7, 0.7], 1.5), 0.7);
        // beta < 2 with the minimiser on a data value (infinite second derivative).
        let c = centre_1d(&mut [0.0, 0.0, 0.0, 1.0, -1.0], 1.5);
        assert!(c.abs() < 1e-12, "{c}");
    }

    #[test]
    fn weights_follow_the_reference_formula() {
        // D = [[1, 2, 4], [0, 0, 0]]; mean 7/6 is added everywhere.
        let mut d = vec![1.0, 2.0, 4.0, 0.0, 0.0, 0.0];
        weights_from_dispersion(&mut d, 3, 2.0, Regularise::Mean).unwrap();
        let m = 7.0 / 6.0;
        let r: Vec<f64> = [1.0, 2.0, 4.0].iter().map(|x| x + m).collect();
        for v in 0..3 {
            let want = 1.0 / (0..3).map(|u| r[v] / r[u]).sum::<f64>();
            assert!((d[v] - want).abs() < 1e-15);
            assert!((d[3 + v] - 1.0 / 3.0).abs() < 1e-15);
        }
        let mut d = vec![1.0, 2.0, 4.0];
        weights_from_dispersion(&mut d, 3, 1.5, Regularise::Constant(0.01)).unwrap();
        let r = [1.01f64, 2.01, 4.01];
        for v in 0..3 {
            let want = 1.0 / (0..3).map(|u| (r[v] / r[u]).powi(2)).sum::<f64>();
            assert!((d[v] - want).abs() < 1e-15);
        }
        let mut d = vec![3.0, 1.0, 1.0];
        weights_from_dispersion(&mut d, 3, 1.0, Regularise::Mean).unwrap();
        assert_eq!(d, vec![0.0, 1.0, 0.0]);
        // All zero: equal weights, not NaN.
        let mut d = vec![0.0; 4];
        weights_from_dispersion(&mut d, 2, 2.0, Regularise::Mean).unwrap();
        assert_eq!(d, vec![0.5; 4]);
    }
}
