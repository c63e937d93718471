//! The accuracy checks: the inertia count that proves no eigenvalue is missing (with
//! Kahan's bounds on the Ritz values) and every returned pair's residual.

use super::*;

/// Pairs that passed the residual check: theta, then lambda, the row-major
/// eigenvectors and the worst relative residual, as [`finish`] would compute them.
pub(super) type CheckedPairs = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

/// Whether no eigenvalue below `lambda[k - 1]` is missing from `lambda` (ascending, the
/// converged pairs of the main run, more than `k` of them): `tau` goes in the widest
/// relative gap between `lambda[k - 1]` and the last computed value, and the count of
/// eigenvalues of the pencil below `tau` (the negative pivots of `L - tau M`,
/// Sylvester's law) must equal the computed ones below it. `false` when there is no
/// gap to put `tau` in or the factorization cannot be trusted (a zero pivot): the
/// caller then searches the deflated operator instead.
///
/// `errors[i]` bounds how far the true eigenvalue matched to `lambda[i]` may lie from it
/// (for Ritz pairs, from their residuals: [`ritz_errors`]); every computed eigenvalue
/// must stay farther than its bound plus the count's rounding from `tau`, else a
/// computed value near `tau` could stand for a true one on its other side and hide a
/// missing one below `lambda[k - 1]`.
pub(super) fn inertia_confirms(
    analysis: &Analysis,
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    (lambda, errors): (&[f64], &[f64]),
    k: usize,
) -> bool {
    if k == 0 || lambda.len() <= k {
        return false;
    }
    let gap = |j: usize| (lambda[j + 1] - lambda[j]) / lambda[j + 1].abs().max(f64::MIN_POSITIVE);
    let Some(j) = (k - 1..lambda.len() - 1).max_by(|&a, &b| gap(a).total_cmp(&gap(b))) else {
        return false;
    };
    // tau is then half a gap away from every computed eigenvalue: far beyond their
    // errors (residuals of 1e-8 and less) and the factorization's rounding.
    if gap(j) < 1e-6 {
        return false;
    }
    let tau = 0.5 * (lambda[j] + lambda[j + 1]);
    // With S = M^-1/2, S (L - tau M) S = M^-1/2 L M^-1/2 - tau: its eigenvalues are the
    // pencil's distances to tau, at least half the gap for every eigenvalue below
    // lambda[k - 1] (computed or missing); the count is exact for those when the
    // rounding bound is less.
    let scale: Vec<f64> = mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    let Some(inertia) = analysis.inertia(shifted(l, mass, tau).val(), &scale) else {
        return false;
    };
    let half_gap = 0.5 * (lambda[j + 1] - lambda[j]);
    let clear = lambda
        .iter()
        .zip(errors)
        .all(|(&l, &e)| (l - tau).abs() > e + inertia.rounding);
    inertia.negative == j + 1 && inertia.rounding < half_gap && clear
}

/// Bounds on the eigenvalue errors of Ritz pairs in the pencil's terms. With `R` the
/// residuals of the orthonormal Ritz vectors, each `theta_i` lies within `||R||_2 <=
/// ||R||_F` of a distinct eigenvalue of the operator (Kahan's theorem for a
/// Rayleigh–Ritz on an orthonormal basis; Parlett, *The Symmetric Eigenvalue Problem*,
/// 11.5); `lambda = sigma + c / theta` ([`Shift`]) turns an error `e` in `theta` into
/// at most `c e / (|theta| (|theta| - e))` (infinite when `e >= |theta|`: the interval
/// reaches `theta = 0`).
pub(super) fn ritz_errors(theta: &[f64], residuals: &[f64], scale: f64) -> Vec<f64> {
    let e = residuals.iter().map(|r| r * r).sum::<f64>().sqrt();
    theta
        .iter()
        .map(|&t| {
            let t = t.abs();
            if t > e {
                scale * e / (t * (t - e))
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

/// Rows per parallel task of [`check_residuals`].
pub(super) const RESIDUAL_ROWS: usize = 1024;

/// Relative residual of every pair; an error naming the worst if any exceeds `limit`.
pub(super) fn check_residuals(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    eigenvalues: &[f64],
    eigenvectors: &[f64],
    limit: f64,
) -> Result<f64> {
    let n = mass.len();
    let k = eigenvalues.len();
    let sym = l.symbolic();
    let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), l.val());
    let l_inf = (0..n)
        .map(|j| v[cp[j]..cp[j + 1]].iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let m_max = mass.iter().cloned().fold(0.0, f64::max);
    // Row by row: L is stored whole (both triangles), so its column `i` is its row `i`,
    // and row `i` of `L Phi` gathers whole rows of the row-major eigenvectors (contiguous,
    // all `k` pairs at once). Fixed row blocks, their sums added in block order: the bits
    // do not depend on the thread count.
    let partials: Vec<(Vec<f64>, Vec<f64>)> = (0..n.div_ceil(RESIDUAL_ROWS))
        .into_par_iter()
        .map(|b| {
            let (mut r2, mut p2, mut lphi) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
            for i in b * RESIDUAL_ROWS..((b + 1) * RESIDUAL_ROWS).min(n) {
                lphi.fill(0.0);
                for p in cp[i]..cp[i + 1] {
                    let vp = v[p];
                    let row = &eigenvectors[ri[p] * k..(ri[p] + 1) * k];
                    for (o, &x) in lphi.iter_mut().zip(row) {
                        *o += vp * x;
                    }
                }
                let phi = &eigenvectors[i * k..(i + 1) * k];
                for c in 0..k {
                    let r = lphi[c] - eigenvalues[c] * mass[i] * phi[c];
                    r2[c] += r * r;
                    p2[c] += phi[c] * phi[c];
                }
            }
            (r2, p2)
        })
        .collect();
    let (mut r2, mut p2) = (vec![0.0; k], vec![0.0; k]);
    for (pr, pp) in &partials {
        for c in 0..k {
            r2[c] += pr[c];
            p2[c] += pp[c];
        }
    }
    let relative: Vec<f64> = (0..k)
        .map(|c| r2[c].sqrt() / ((l_inf + eigenvalues[c].abs() * m_max) * p2[c].sqrt()))
        .collect();
    let mut worst = (0.0, 0);
    for (c, &rel) in relative.iter().enumerate() {
        // NaN counts as the worst.
        if rel.is_nan() || rel > worst.0 {
            worst = (if rel.is_nan() { f64::INFINITY } else { rel }, c);
        }
    }
    if worst.0 > limit {
        return Err(Error::Numerical(format!(
            "eigenpair {} did not converge: relative residual {:.2e} above {:.1e}",
            worst.1, worst.0, limit
        )));
    }
    Ok(worst.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::eigensolver::testing::sphere_operators;

    /// Kahan's bound as [`ritz_errors`] applies it: one residual norm for all pairs, mapped
    /// through `lambda = sigma + c / theta`, below the spectrum (`theta > 0`) and inside
    /// it (`theta` of both signs).
    #[test]
    fn ritz_errors_map_the_residual_norm_to_each_eigenvalue() {
        for shift in [Shift::below(-0.5), Shift::inside(3.0)] {
            let theta = [1.0, 0.25, 1e-9, -1.0, -40.0, -1e-9];
            // ||(3e-4, 4e-4)|| = 5e-4.
            let e = ritz_errors(&theta, &[3e-4, 4e-4], shift.scale);
            for (t, bound) in theta.iter().zip(&e) {
                if t.abs() > 5e-4 {
                    // The farther of lambda(t -+ 5e-4) from lambda(t).
                    let worst = [t - 5e-4, t + 5e-4]
                        .iter()
                        .map(|&u| (shift.scale / u - shift.scale / t).abs())
                        .fold(0.0, f64::max);
                    // (The reference's difference of two near values loses digits.)
                    assert!(
                        (bound - worst).abs() <= 1e-9 * worst,
                        "{bound} against {worst}"
                    );
                } else {
                    assert_eq!(*bound, f64::INFINITY);
                }
            }
        }
    }

    /// The count confirms a complete list, rejects one with a hole below `lambda[k-1]`,
    /// and declines (rather than guesses) when there is no gap to put `tau` in.
    #[test]
    fn inertia_confirms_complete_lists_only() {
        let (l, mass) = sphere_operators();
        let dense = dense_eigenpairs(&l, &mass, 40, &EigenOptions::default()).unwrap();
        let lambda = dense.eigenvalues;
        let analysis = Analysis::new(l.as_ref(), "test").unwrap();
        // Error bounds that reach across the widest gap above lambda[29] (the sphere's
        // next cluster): a computed value there could stand for a true one on the other
        // side, so the count proves nothing.
        let gap = (29..39)
            .map(|j| lambda[j + 1] - lambda[j])
            .fold(0.0, f64::max);
        let wide = vec![0.6 * gap; lambda.len()];
        assert!(!inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&lambda, &wide),
            30
        ));
        let narrow = vec![0.1 * gap; lambda.len()];
        assert!(inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&lambda, &narrow),
            30
        ));
        assert!(inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&lambda, &vec![0.0; lambda.len()]),
            30
        ));
        let mut holed = lambda.clone();
        holed.remove(12);
        assert!(!inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&holed, &vec![0.0; holed.len()]),
            30
        ));
        // Nothing computed beyond k: no gap above lambda[k - 1].
        assert!(!inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&lambda[..30], &vec![0.0; lambda[..30].len()]),
            30
        ));
        // Only one cluster beyond k: every gap is a rounding-level split.
        let flat: Vec<f64> = (0..34)
            .map(|i| if i < 30 { i as f64 } else { 30.0 })
            .collect();
        assert!(!inertia_confirms(
            &analysis,
            &l,
            &mass,
            (&flat, &vec![0.0; flat.len()]),
            30
        ));
    }

    /// The residual check (all pairs at once, row by row) against a plain
    /// one-column-at-a-time computation; the worst pair is the one named.
    #[test]
    fn check_residuals_matches_a_column_by_column_reference_and_names_the_bad_pair() {
        let (l, mass) = sphere_operators();
        let k = 40;
        let pairs = dense_eigenpairs(&l, &mass, k, &EigenOptions::default()).unwrap();
        let (mut lambda, mut phi) = (pairs.eigenvalues, pairs.eigenvectors);
        // A slightly wrong vector (pair 3) and a wrong value (pair 37).
        let n = mass.len();
        for i in 0..n {
            phi[i * k + 3] += 1e-6 * ((i % 7) as f64 - 3.0);
        }
        lambda[37] *= 1.01;
        let l_dense = l.to_dense();
        let l_inf = (0..n)
            .map(|j| l_dense.col(j).iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let m_max = mass.iter().cloned().fold(0.0, f64::max);
        let reference: Vec<f64> = (0..k)
            .map(|c| {
                let x = Mat::from_fn(n, 1, |i, _| phi[i * k + c]);
                let lx = &l_dense * &x;
                let (mut r2, mut p2) = (0.0, 0.0);
                for i in 0..n {
                    let r = lx[(i, 0)] - lambda[c] * mass[i] * x[(i, 0)];
                    r2 += r * r;
                    p2 += x[(i, 0)] * x[(i, 0)];
                }
                r2.sqrt() / ((l_inf + lambda[c].abs() * m_max) * p2.sqrt())
            })
            .collect();
        let worst = reference.iter().cloned().fold(0.0, f64::max);
        assert!(reference[37] == worst && reference[3] > 1e-9);
        let ours = check_residuals(&l, &mass, &lambda, &phi, 1.0).unwrap();
        assert!((ours - worst).abs() <= 1e-12 * worst, "{ours} vs {worst}");
        let without_37: Vec<f64> = lambda[..37].to_vec();
        let phi_36: Vec<f64> = phi.chunks_exact(k).flat_map(|r| r[..37].to_vec()).collect();
        let first_block = check_residuals(&l, &mass, &without_37, &phi_36, 1.0).unwrap();
        let worst_36 = reference[..37].iter().cloned().fold(0.0, f64::max);
        assert!((first_block - worst_36).abs() <= 1e-12 * worst_36);
        let message = check_residuals(&l, &mass, &lambda, &phi, 1e-8)
            .unwrap_err()
            .to_string();
        assert!(message.contains("eigenpair 37 "), "{message}");
    }
}
