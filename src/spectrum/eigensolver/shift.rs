//! The spectral transformation: the shift `sigma` (below the spectrum or inside it),
//! the shift-invert operator `c M^1/2 A^-1 M^1/2` the Lanczos run iterates with, and the
//! factorizations of `A = L - sigma M`.

use super::*;

/// The spectral transformation: `A = L - sigma M` and the operator's scale `c > 0`, so
/// that the operator `c M^1/2 A^-1 M^1/2` has the eigenvalues `theta = c / (lambda -
/// sigma)`. Below the spectrum (`sigma < 0`, `c = -sigma`) every `theta` is in `(0, 1]`
/// and the smallest `lambda` are the largest `theta`; inside it ([`Shift::interior`])
/// the eigenvalues below `sigma` have negative `theta` and the wanted ones are both
/// ends of the operator's spectrum.
#[derive(Clone, Copy, Debug)]
pub(super) struct Shift {
    pub(super) sigma: f64,
    pub(super) scale: f64,
}

impl Shift {
    /// `sigma < 0`, `c = -sigma`.
    pub(super) fn below(sigma: f64) -> Shift {
        Shift {
            sigma,
            scale: -sigma,
        }
    }

    /// `sigma > 0` inside the spectrum, `c = sigma`.
    pub(super) fn inside(sigma: f64) -> Shift {
        Shift {
            sigma,
            scale: sigma,
        }
    }

    pub(super) fn interior(&self) -> bool {
        self.sigma > 0.0
    }

    /// `lambda = sigma + c / theta` (infinite at `theta = 0`); below the spectrum the
    /// same bits as `sigma - sigma / theta`.
    pub(super) fn lambda(&self, theta: f64) -> f64 {
        if theta == 0.0 {
            f64::INFINITY
        } else {
            self.sigma + self.scale / theta
        }
    }
}

/// `M^1/2 A^-1 M^1/2`, optionally deflated by an orthonormal basis `Y` (`P OP P`,
/// `P = I - Y Y^T`), applied to blocks of [`LANES`] columns.
pub(super) struct ShiftInvert<'a> {
    pub(super) shift: Shift,
    pub(super) analysis: &'a Analysis,
    pub(super) factor: &'a Factor,
    /// `c^1/2 M^1/2` ([`Shift`]): below the spectrum `c = |sigma|` scales the operator's
    /// top eigenvalue (the constant mode's) to 1, so Lanczos's absolute tolerance is a
    /// relative one; inside it `c = sigma` puts the constant mode at `theta = -1`.
    pub(super) scaled_sqrt_mass: &'a [f64],
    pub(super) deflate: Option<MatRef<'a, f64>>,
    pub(super) meter: &'a SolveMeter<'a>,
}

/// Counts operator applications and turns them into progress: the solve's share of the
/// whole run is `[start, start + span)`, reached after about `expected` applications.
pub(super) struct SolveMeter<'a> {
    pub(super) tracker: &'a Tracker<'a>,
    pub(super) count: &'a AtomicUsize,
    pub(super) start: f64,
    pub(super) span: f64,
    pub(super) expected: f64,
}

impl SolveMeter<'_> {
    /// Counts `solves` applications; `false` once the caller asked to stop.
    pub(super) fn tick(&self, solves: usize) -> bool {
        let done = self.count.fetch_add(solves, Ordering::Relaxed) + solves;
        // 1 - exp(-x) keeps rising past the estimate instead of stalling at the end.
        let x = done as f64 / self.expected;
        self.tracker
            .report(self.start + self.span * (1.0 - (-x).exp()))
    }
}

pub(super) fn cancelled() -> Error {
    Error::Cancelled("the eigen-solve was cancelled".into())
}

impl ShiftInvert<'_> {
    pub(super) fn n(&self) -> usize {
        self.scaled_sqrt_mass.len()
    }

    /// `x <- P x` for a row-stored block (Gram–Schmidt against `Y`).
    pub(super) fn project(&self, x: &mut [Row]) {
        if let Some(y) = self.deflate {
            let mut coeffs = Mat::<f64>::zeros(y.ncols(), LANES);
            project_out_rows(y, x, coeffs.as_mut());
        }
    }

    /// `out <- OP x` for the [`LANES`] columns of `x`, `out` row by row (the layout the
    /// Gram–Schmidt that follows works in); `lanes` is the solve's workspace. Fails only
    /// when the caller cancelled.
    pub(super) fn apply(
        &self,
        x: MatRef<'_, f64>,
        out: &mut [Row],
        lanes: &mut [Row],
    ) -> Result<()> {
        if !self.meter.tick(LANES) {
            return Err(cancelled());
        }
        let to_factor = self.analysis.to_factor();
        let s = self.scaled_sqrt_mass;
        // Scale and permute into the factor's order (one row of lanes per vertex), solve,
        // and back.
        if self.deflate.is_some() {
            let mut projected = to_rows(x);
            self.project(&mut projected);
            for ((row, &f), &si) in projected.iter().zip(to_factor).zip(s) {
                lanes[f as usize] = row.map(|v| v * si);
            }
        } else {
            let cols: [&[f64]; LANES] = std::array::from_fn(|c| column_slice(x.col(c)));
            for (i, (&f, &si)) in to_factor.iter().zip(s).enumerate() {
                lanes[f as usize] = std::array::from_fn(|c| cols[c][i] * si);
            }
        }
        self.analysis.solve_block(self.factor, lanes);
        for ((row, &f), &si) in out.iter_mut().zip(to_factor).zip(s) {
            *row = lanes[f as usize].map(|v| v * si);
        }
        self.project(out);
        Ok(())
    }
}

/// Right-hand sides solved per wanted pair, for the progress estimate only (block
/// Lanczos with 8 lanes, `k = 100`, below the spectrum: measured 3.4 on FAUST, SCAPE
/// mesh000 and TOSCA cat0, 2.9 on TOSCA david0).
pub(super) const EXPECTED_SOLVES_PER_PAIR: f64 = 3.5;

/// [`EXPECTED_SOLVES_PER_PAIR`] for the shift inside the spectrum (240-288 solves for
/// the 120 pairs of `k = 100` on the data sets' 251 meshes: 2.0-2.4).
pub(super) const EXPECTED_SOLVES_PER_PAIR_INSIDE: f64 = 2.2;

/// An upper bound of the largest eigenvalue of the pencil (Gershgorin on `M^-1 L`).
pub(super) fn lambda_max_bound(l: &SparseColMat<usize, f64>, mass: &[f64]) -> f64 {
    let sym = l.symbolic();
    let (cp, v) = (sym.col_ptr(), l.val());
    (0..l.ncols())
        .map(|j| v[cp[j]..cp[j + 1]].iter().map(|x| x.abs()).sum::<f64>() / mass[j])
        .fold(0.0, f64::max)
}

/// `L - sigma M` as a new matrix with the same pattern (the diagonal is stored).
pub(super) fn shifted(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    sigma: f64,
) -> SparseColMat<usize, f64> {
    let sym = l.symbolic();
    let (cp, ri) = (sym.col_ptr(), sym.row_idx());
    let mut values = l.val().to_vec();
    for j in 0..l.ncols() {
        for k in cp[j]..cp[j + 1] {
            if ri[k] == j {
                values[k] -= sigma * mass[j];
            }
        }
    }
    let symbolic =
        SymbolicSparseColMat::new_checked(l.nrows(), l.ncols(), cp.to_vec(), None, ri.to_vec());
    SparseColMat::new(symbolic, values)
}

/// Pairs wanted (the `k` asked for and the margin) from which the solve first tries a
/// shift inside the spectrum ([`Shift::inside`]): its Lanczos run converges the same
/// pairs in fewer columns (SCAPE mesh000, 120 pairs: 288 instead of 376 in a block
/// Lanczos prototype), and the Gram–Schmidt cost falls with the square of the columns.
/// For few pairs the shift below the spectrum converges fast already.
pub(super) const INTERIOR_SHIFT_MIN_PAIRS: usize = 48;

/// The most restarts the interior shift's run may take before it hands over.
pub(super) const INTERIOR_SHIFT_MAX_RESTARTS: usize = 2;

/// The Cholesky factor of `L - sigma M` below the spectrum (positive definite).
pub(super) fn factor_below(analysis: &Analysis, values: &[f64]) -> Result<Factor> {
    analysis
        .factor(values)
        .map_err(|e| Error::Numerical(format!("Cholesky factorization of L - sigma M failed: {e}")))
}
