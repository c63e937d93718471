//! Rayleigh–Ritz steps on the Krylov–Schur matrix: Ritz values and vectors, their
//! residuals, the converged count and the accepted pairs.

use super::*;

/// Pairs the cheap first check of [`Ritz::accepted`] looks at: where a check fails, it
/// is the pairs just below the `k`-th that fail (TOSCA david0: pair 99 of 100, its
/// residual 6e-8 then 1.4e-8 at the two looks before the last), and the full check
/// costs the vectors of all pairs (about 0.15 s there).
pub(super) const PRECHECK: usize = 8;

/// A Rayleigh–Ritz step on the leading `m x m` of the Krylov–Schur matrix `h`: Ritz
/// values in ascending `lambda` (descending `theta` below the spectrum), their vectors
/// in the basis' coordinates, and their couplings to the pending block (`h[m.., ..m] u`, whose column norms are the Ritz residuals).
pub(super) struct Ritz {
    pub(super) theta: Vec<f64>,
    pub(super) u: Mat<f64>,
    pub(super) coupled: Mat<f64>,
}

impl Ritz {
    pub(super) fn of(h: MatRef<'_, f64>, m: usize, shift: Shift) -> Result<Ritz> {
        const W: usize = LANES;
        let evd = h
            .submatrix(0, 0, m, m)
            .self_adjoint_eigen(Side::Lower)
            .map_err(|e| Error::Numerical(format!("Lanczos Rayleigh-Ritz failed: {e:?}")))?;
        // Ascending lambda: descending theta below the spectrum; inside it the negative
        // theta first (a stable sort of the descending order).
        let mut order: Vec<usize> = (0..m).rev().collect();
        if shift.interior() {
            order.sort_by(|&a, &b| {
                shift
                    .lambda(evd.S()[a])
                    .total_cmp(&shift.lambda(evd.S()[b]))
            });
        }
        let theta: Vec<f64> = order.iter().map(|&i| evd.S()[i]).collect();
        let u = Mat::from_fn(m, m, |r, c| evd.U()[(r, order[c])]);
        // Ritz residuals: ||op V u - theta V u|| = ||H[m.., ..m] u||.
        let mut coupled = Mat::<f64>::zeros(W, m);
        gemm(
            coupled.as_mut(),
            Accum::Replace,
            h.submatrix(m, 0, W, m),
            u.as_ref(),
            1.0,
        );
        Ok(Ritz { theta, u, coupled })
    }

    /// How many of the leading Ritz pairs, in order, meet their tolerance (see
    /// [`lanczos`]: the first `tight` the full one, the rest the margin's); a pair that
    /// does not stops the count.
    pub(super) fn converged(
        &self,
        (count, tight): (usize, usize),
        (tolerance, relative, floor): (f64, f64, f64),
        shift: Shift,
    ) -> usize {
        let passes = |j: usize| {
            let theta = self.theta[j].abs();
            let limit = if j < tight {
                tolerance.min(relative * theta)
            } else {
                MARGIN_TOLERANCE * theta
            };
            self.coupled.col(j).norm_l2() <= floor.max(limit)
        };
        let pairs = 0..count.min(self.theta.len());
        if shift.interior() {
            // Both ends of the operator's spectrum converge first (lambda near sigma),
            // the pairs next to the unwanted ones last, at both ends of the wanted range:
            // count them all, so that the next look is placed by how many are missing.
            pairs.filter(|&j| passes(j)).count()
        } else {
            pairs.take_while(|&j| passes(j)).count()
        }
    }

    /// The Ritz residuals `||op y_j - theta_j y_j||` of the pairs `pairs`.
    pub(super) fn residuals(&self, pairs: std::ops::Range<usize>) -> Vec<f64> {
        pairs.map(|j| self.coupled.col(j).norm_l2()).collect()
    }

    /// The Ritz vectors `start .. start + len`, `basis u[:, start..start + len]`; a
    /// block of exactly [`LANES`] through the thin kernels, faster than faer's `matmul`
    /// on that shape ([`crate::linalg::thin`]; the last 8 of SCAPE's 100 on two threads:
    /// 8-13 ms with faer, 3.5-4.6 ms here).
    pub(super) fn vectors(&self, basis: MatRef<'_, f64>, start: usize, len: usize) -> Mat<f64> {
        let mut y = Mat::<f64>::zeros(basis.nrows(), len);
        if len != LANES {
            tall_times_small(y.as_mut(), basis, self.u.subcols(start, len));
            return y;
        }
        // y = 0 - basis (-u).
        let minus_u: Vec<Row> = (0..basis.ncols())
            .map(|j| std::array::from_fn(|l| -self.u[(j, start + l)]))
            .collect();
        let mut rows = vec![[0.0; LANES]; basis.nrows()];
        rows.par_chunks_mut(ROW_BLOCK)
            .enumerate()
            .for_each(|(i, xb)| {
                let block = basis.subrows(i * ROW_BLOCK, xb.len());
                let cols: Vec<&[f64]> = (0..block.ncols())
                    .map(|j| column_slice(block.col(j)))
                    .collect();
                subtract_columns_times(xb, &cols, &minus_u);
            });
        from_rows(&rows, y.as_mut());
        y
    }

    /// The Ritz vectors of the `tight` pairs when the checks pass them (always after three
    /// floor cuts: the caller's final check decides then). The margin's vectors are not
    /// formed: only their values serve (the inertia count's shift), and they would cost
    /// a sixth more of the largest product here (`n x m x count`; SCAPE, `k = 100`: 4.6
    /// ms of 27 on two threads). `precheck` first sees only the last [`PRECHECK`] of the
    /// `tight` pairs (the slowest to converge, the ones a failed check names), whose
    /// vectors are a few percent of the rest's cost and are kept for them; `accept`
    /// then sees all `count` values and residuals, and the `tight` vectors.
    pub(super) fn accepted(
        &self,
        basis: MatRef<'_, f64>,
        state: &LookState<'_>,
        (precheck, accept): (&Check<'_>, &Check<'_>),
    ) -> Option<Columns> {
        let ((count, tight), floor_cuts) = (state.counts, state.floor_cuts);
        let s = tight.min(PRECHECK);
        let suspects = self.vectors(basis, tight - s, s);
        if floor_cuts < 3 {
            let residuals = self.residuals(tight - s..tight);
            if !precheck(&self.theta[tight - s..tight], suspects.as_ref(), &residuals) {
                return None;
            }
        }
        // The test seam drops a pair from what `accept` sees: one vector more keeps
        // `tight` after it.
        #[cfg(test)]
        let formed = (tight + usize::from(testing::seam::DROP_LOWEST.get().is_some())).min(count);
        #[cfg(not(test))]
        let formed = tight;
        let mut y = match state.premapped {
            Some(p) => p.vectors(basis.nrows(), formed),
            None => Columns::zeroed(basis.nrows(), formed),
        };
        tall_times_small(
            y.as_mut().subcols_mut(0, tight - s),
            basis,
            self.u.subcols(0, tight - s),
        );
        y.as_mut().subcols_mut(tight - s, s).copy_from(&suspects);
        if formed > tight {
            let rest = self.vectors(basis, tight, formed - tight);
            y.as_mut()
                .subcols_mut(tight, formed - tight)
                .copy_from(&rest);
        }
        let residuals = self.residuals(0..count);
        (floor_cuts == 3 || accept(&self.theta[..count], y.as_ref(), &residuals)).then_some(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The converged count that places the next look: below the spectrum the leading
    /// run of converged pairs (they converge in order), inside it every converged pair
    /// (the low modes next to the unwanted ones converge last, so a leading run would
    /// read 0 and send the run to a full basis: FAUST 424 solves instead of 280).
    #[test]
    fn the_converged_count_is_the_leading_run_below_and_all_inside() {
        let m = 4;
        let residuals = [1e-3, 1e-12, 1e-12, 1e-12];
        let ritz = |theta: Vec<f64>| Ritz {
            theta,
            u: Mat::identity(m, m),
            coupled: Mat::from_fn(LANES, m, |r, c| if r == 0 { residuals[c] } else { 0.0 }),
        };
        let tolerances = (f64::INFINITY, 1e-9, 0.0);
        let inside = Shift::inside(10.0);
        // Ascending lambda: 0, 5, 15, 30.
        let theta_inside = vec![-1.0, -2.0, 2.0, 0.5];
        let lambda: Vec<f64> = theta_inside.iter().map(|&t| inside.lambda(t)).collect();
        assert_eq!(lambda, vec![0.0, 5.0, 15.0, 30.0]);
        assert_eq!(ritz(theta_inside).converged((m, m), tolerances, inside), 3);
        let below = Shift::below(-1.0);
        let theta_below = vec![1.0, 0.5, 0.25, 0.125];
        assert_eq!(
            ritz(theta_below.clone()).converged((m, m), tolerances, below),
            0
        );
        // With the first pair converged too, both count all four.
        let mut all = ritz(theta_below);
        all.coupled[(0, 0)] = 1e-12;
        assert_eq!(all.converged((m, m), tolerances, below), 4);
    }
}
