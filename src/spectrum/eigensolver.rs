//! The `k` smallest eigenpairs of the pencil `(L, M)`: `L phi = lambda M phi`, `M` the
//! lumped (diagonal) mass, eigenvalues ascending, eigenvectors `M`-orthonormal.
//!
//! Method: shift-invert. `A = L - sigma M` with `sigma` just below 0 is symmetric positive
//! definite; one sparse Cholesky factorization of it (faer, AMD ordering) serves every
//! iteration. Thick-restart Lanczos (faer's `partial_self_adjoint_eigen`) finds the
//! largest eigenvalues `theta` of the symmetric operator `M^1/2 A^-1 M^1/2`; then
//! `lambda = sigma + 1/theta` and `phi = M^-1/2 y`.
//!
//! Trust, not hope:
//! - it computes `k + margin` pairs and keeps `k`, because a single-vector Lanczos that
//!   stops at `k` can skip members of an exactly degenerate cluster (spheres, tori);
//! - it then searches for missed eigenvalues: a second Lanczos run on the operator
//!   deflated by every pair found, from another start vector; an eigenvalue it finds
//!   below `lambda_k` is a missed one, added before the answer is returned;
//! - every returned pair's relative residual `||L phi - lambda M phi|| / ((||L||_inf +
//!   |lambda| max M) ||phi||)` is checked against the tolerance; a pair that fails is an
//!   `Error::Numerical`, never a silent wrong answer.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::solvers::Solve;
use faer::matrix_free::eigen::{
    partial_self_adjoint_eigen, partial_self_adjoint_eigen_scratch, PartialEigenParams,
};
use faer::matrix_free::LinOp;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Col, Mat, MatMut, MatRef, Par, Side};

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::{Error, Result};
use crate::progress::{NoProgress, Progress, Tracker};

/// How the solve is run. `Default` suits meshes of any size and scale.
#[derive(Debug, Clone, PartialEq)]
pub struct EigenOptions {
    /// Lanczos convergence tolerance on the transformed operator.
    pub tolerance: f64,
    /// The largest relative residual accepted for a returned pair.
    pub max_residual: f64,
    /// Extra pairs computed beyond `k` (at least this, and at least k / 5).
    pub margin: usize,
    /// Lanczos restarts before giving up.
    pub max_restarts: usize,
    /// Seed of the start vectors (results depend on it only to rounding).
    pub seed: u64,
}

impl Default for EigenOptions {
    fn default() -> Self {
        EigenOptions {
            tolerance: 1e-10,
            max_residual: 1e-8,
            margin: 20,
            max_restarts: 300,
            seed: 0x1df_2014,
        }
    }
}

/// The result: `k` eigenvalues ascending and the `n x k` row-major eigenvectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Eigenpairs {
    pub eigenvalues: Vec<f64>,
    /// Row-major `n x k`: row `i` holds `phi_0(i) .. phi_{k-1}(i)`.
    pub eigenvectors: Vec<f64>,
    pub n: usize,
    /// The largest relative residual among the returned pairs.
    pub max_residual: f64,
    /// Pairs the completeness search found that the first run had skipped.
    pub recovered: usize,
    /// Shift-invert operator applications (one sparse triangular solve pair each), all
    /// Lanczos runs together: the cost measure of the solve.
    pub solves: usize,
}

/// `M^1/2 A^-1 M^1/2` as a faer linear operator, optionally deflated by an orthonormal
/// basis `Y` (`P OP P`, `P = I - Y Y^T`).
struct ShiftInvert<'a> {
    llt: &'a Llt<usize, f64>,
    /// `|sigma|^1/2 M^1/2`: the `|sigma|` scales the operator's top eigenvalue (the
    /// constant mode's) to 1, so Lanczos's absolute tolerance is a relative one.
    scaled_sqrt_mass: &'a [f64],
    deflate: Option<MatRef<'a, f64>>,
    meter: &'a SolveMeter<'a>,
}

/// Counts operator applications and turns them into progress: the solve's share of the
/// whole run is `[start, start + span)`, reached after about `expected` applications.
struct SolveMeter<'a> {
    tracker: &'a Tracker<'a>,
    count: AtomicUsize,
    start: f64,
    span: f64,
    expected: f64,
}

impl SolveMeter<'_> {
    /// Counts one application; `false` once the caller asked to stop.
    fn tick(&self) -> bool {
        let done = self.count.fetch_add(1, Ordering::Relaxed) + 1;
        // 1 - exp(-x) keeps rising past the estimate instead of stalling at the end.
        let x = done as f64 / self.expected;
        self.tracker
            .report(self.start + self.span * (1.0 - (-x).exp()))
    }
}

impl std::fmt::Debug for ShiftInvert<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShiftInvert")
            .field("n", &self.scaled_sqrt_mass.len())
            .finish()
    }
}

impl ShiftInvert<'_> {
    fn project(&self, mut x: MatMut<'_, f64>) {
        if let Some(y) = self.deflate {
            let coeffs = y.transpose() * x.as_ref();
            x -= y * coeffs;
        }
    }
}

impl LinOp<f64> for ShiftInvert<'_> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.scaled_sqrt_mass.len()
    }
    fn ncols(&self) -> usize {
        self.scaled_sqrt_mass.len()
    }
    fn apply(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        _par: Par,
        _stack: &mut MemStack,
    ) {
        if !self.meter.tick() {
            // Cancelled. faer's Lanczos has no stop hook (and a zero operator makes it
            // spin), so unwind out of it; `resume_unwind` skips the panic hook, so
            // nothing is printed, and `lanczos` catches exactly this payload.
            std::panic::resume_unwind(Box::new(CancelSignal));
        }
        let mut x = rhs.to_owned();
        self.project(x.as_mut());
        for j in 0..x.ncols() {
            for i in 0..x.nrows() {
                x[(i, j)] *= self.scaled_sqrt_mass[i];
            }
        }
        self.llt.solve_in_place(x.as_mut());
        for j in 0..x.ncols() {
            for i in 0..x.nrows() {
                x[(i, j)] *= self.scaled_sqrt_mass[i];
            }
        }
        self.project(x.as_mut());
        out.copy_from(&x);
    }
    fn conj_apply(
        &self,
        out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        par: Par,
        stack: &mut MemStack,
    ) {
        self.apply(out, rhs, par, stack)
    }
}

/// The unwind payload that carries a cancel out of faer's Lanczos.
struct CancelSignal;

/// Lanczos applications per wanted pair, for the progress estimate only (measured
/// 2 - 3 on TOSCA, SCAPE and FAUST meshes with `k = 100`).
const EXPECTED_SOLVES_PER_PAIR: f64 = 2.5;

/// A deterministic start vector (splitmix64 values in [-1, 1]).
fn start_vector(n: usize, seed: u64) -> Col<f64> {
    let mut state = seed;
    Col::from_fn(n, |_| {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    })
}

/// Runs Lanczos for the `count` largest `theta` of `op`; returns `(theta, Y)` converged.
fn lanczos(
    op: &ShiftInvert<'_>,
    count: usize,
    tolerance: f64,
    options: &EigenOptions,
    seed: u64,
) -> Result<(Vec<f64>, Mat<f64>)> {
    let n = op.nrows();
    let count = count.min(n);
    let params = PartialEigenParams {
        max_restarts: options.max_restarts,
        ..Default::default()
    };
    let mut vectors = Mat::<f64>::zeros(n, count);
    let mut values = vec![0.0; count];
    let mut mem = MemBuffer::new(partial_self_adjoint_eigen_scratch::<f64>(
        op,
        count,
        Par::Seq,
        params,
    ));
    let v0 = start_vector(n, seed);
    // Everything the closure touches is dropped or overwritten if it unwinds.
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        partial_self_adjoint_eigen(
            vectors.as_mut(),
            &mut values,
            op,
            v0.as_ref(),
            tolerance,
            Par::Seq,
            MemStack::new(&mut mem),
            params,
        )
    }));
    let info = match run {
        Ok(info) => info,
        Err(payload) if payload.is::<CancelSignal>() => {
            return Err(Error::Cancelled("the eigen-solve was cancelled".into()))
        }
        Err(payload) => std::panic::resume_unwind(payload),
    };
    let found = info.n_converged_eigen.min(count);
    values.truncate(found);
    let y = vectors.subcols(0, found).to_owned();
    Ok((values, y))
}

/// An upper bound of the largest eigenvalue of the pencil (Gershgorin on `M^-1 L`).
fn lambda_max_bound(l: &SparseColMat<usize, f64>, mass: &[f64]) -> f64 {
    let sym = l.symbolic();
    let (cp, v) = (sym.col_ptr(), l.val());
    (0..l.ncols())
        .map(|j| v[cp[j]..cp[j + 1]].iter().map(|x| x.abs()).sum::<f64>() / mass[j])
        .fold(0.0, f64::max)
}

/// `L - sigma M` as a new matrix with the same pattern (the diagonal is stored).
fn shifted(l: &SparseColMat<usize, f64>, mass: &[f64], sigma: f64) -> SparseColMat<usize, f64> {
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

/// The `k` smallest eigenpairs of `L phi = lambda M phi` (`M` diagonal, positive).
pub fn smallest_eigenpairs(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
) -> Result<Eigenpairs> {
    smallest_eigenpairs_with_progress(l, mass, k, options, &NoProgress)
}

/// As [`smallest_eigenpairs`], reporting progress to `progress` (the fraction is an
/// estimate from the expected number of solves) and stopping with
/// [`Error::Cancelled`] when it returns `false`.
pub fn smallest_eigenpairs_with_progress(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    progress: &dyn Progress,
) -> Result<Eigenpairs> {
    let tracker = Tracker::new(progress);
    let result = solve(l, mass, k, options, &tracker);
    tracker.check("the eigen-solve")?;
    let pairs = result?;
    tracker.report(1.0);
    Ok(pairs)
}

fn solve(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    tracker: &Tracker<'_>,
) -> Result<Eigenpairs> {
    let n = mass.len();
    if k == 0 || k > n {
        return Err(Error::InvalidArgument(format!(
            "k = {k}: ask for 1 to {n} eigenpairs (the vertex count)"
        )));
    }
    if !mass.iter().all(|&m| m > 0.0 && m.is_finite()) {
        return Err(Error::Numerical(
            "the mass matrix has a zero or non-finite entry".into(),
        ));
    }
    let wanted = (k + options.margin.max(k / 5)).min(n);
    // Lanczos needs a basis of up to max(64, 2 * wanted) vectors, smaller than n; on a
    // mesh that small a dense solve is exact and cheap.
    if n <= 2 * wanted.max(32) + 1 {
        return dense_eigenpairs(l, mass, k, options);
    }
    let area: f64 = mass.iter().sum();
    // Below 0 at the spectrum's own scale: lambda_1 * area lies between about 2.5 (long
    // thin shapes) and 25 (a sphere), so sigma sits a few to 25 times below lambda_1:
    // near enough to converge the low end first, far enough to keep L - sigma M well
    // conditioned (the operator's accuracy is eps times its condition number).
    let sigma = -1.0 / area;
    if !tracker.report(0.0) {
        return Err(Error::Cancelled("the eigen-solve was cancelled".into()));
    }
    let a = shifted(l, mass, sigma);
    let llt = a.sp_cholesky(Side::Lower).map_err(|e| {
        Error::Numerical(format!(
            "Cholesky factorization of L - sigma M failed: {e:?}"
        ))
    })?;
    let sqrt_mass: Vec<f64> = mass.iter().map(|m| m.sqrt()).collect();
    let scaled: Vec<f64> = sqrt_mass.iter().map(|m| m * (-sigma).sqrt()).collect();
    let main_meter = SolveMeter {
        tracker,
        count: AtomicUsize::new(0),
        start: 0.05,
        span: 0.8,
        expected: EXPECTED_SOLVES_PER_PAIR * wanted as f64,
    };
    let op = ShiftInvert {
        llt: &llt,
        scaled_sqrt_mass: &scaled,
        deflate: None,
        meter: &main_meter,
    };

    // Lanczos's tolerance is absolute; the wanted theta are about 1 / (4 pi k) of the top
    // (Weyl's law, lambda_k ~ 4 pi k / area), so ask that much tighter, with a factor 2;
    // but never below what the operator can resolve: applying it is accurate to about
    // eps * cond(L - sigma M), and asking for more makes Lanczos restart forever.
    let floor = 2.0 * f64::EPSILON * (lambda_max_bound(l, mass) - sigma) / -sigma;
    let main_tol =
        (options.tolerance / (8.0 * std::f64::consts::PI * wanted as f64 + 1.0)).max(floor);
    let (mut theta, mut y) = lanczos(&op, wanted, main_tol, options, options.seed)?;
    if theta.len() < k {
        return Err(Error::Numerical(format!(
            "the eigensolver converged {} of the {k} eigenpairs asked for within {} restarts",
            theta.len(),
            options.max_restarts
        )));
    }
    sort_descending(&mut theta, &mut y);

    // Completeness: look for what the first run skipped, in the deflated operator.
    let mut recovered = 0;
    let probe_meter = SolveMeter {
        tracker,
        count: AtomicUsize::new(0),
        start: 0.85,
        span: 0.1,
        expected: 100.0,
    };
    if theta.len() < n {
        for round in 1..=3u64 {
            let probe = ShiftInvert {
                llt: &llt,
                scaled_sqrt_mass: &scaled,
                deflate: Some(y.as_ref()),
                meter: &probe_meter,
            };
            let extra = 8.min(n - theta.len());
            // The deflated operator's top is about theta_k, not 1: scale the tolerance.
            let tol = (options.tolerance * theta[k - 1]).max(floor);
            let (t2, y2) = lanczos(&probe, extra, tol, options, options.seed ^ (0x5eed * round))?;
            let kth = theta[k - 1];
            let missed: Vec<usize> = (0..t2.len())
                .filter(|&i| t2[i] > kth * (1.0 + 1e-9))
                .collect();
            if missed.is_empty() {
                break;
            }
            recovered += missed.len();
            let mut merged = Mat::<f64>::zeros(n, y.ncols() + missed.len());
            merged.subcols_mut(0, y.ncols()).copy_from(&y);
            for (c, &i) in missed.iter().enumerate() {
                merged.col_mut(y.ncols() + c).copy_from(y2.col(i));
                theta.push(t2[i]);
            }
            y = merged;
            sort_descending(&mut theta, &mut y);
        }
    }

    let solves =
        main_meter.count.load(Ordering::Relaxed) + probe_meter.count.load(Ordering::Relaxed);
    finish(
        l,
        mass,
        k,
        options,
        &theta,
        &y,
        |t| sigma - sigma / t,
        (recovered, solves),
    )
}

/// Small meshes: the dense symmetric eigenproblem of `M^-1/2 L M^-1/2`.
fn dense_eigenpairs(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
) -> Result<Eigenpairs> {
    let n = mass.len();
    let sym = l.symbolic();
    let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), l.val());
    let mut dense = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for p in cp[j]..cp[j + 1] {
            dense[(ri[p], j)] = v[p] / (mass[ri[p]] * mass[j]).sqrt();
        }
    }
    let evd = dense
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| Error::Numerical(format!("dense eigendecomposition failed: {e:?}")))?;
    // Ascending lambda; `finish` expects descending theta with lambda = f(theta), so pass
    // theta = -lambda.
    let theta: Vec<f64> = (0..k).map(|i| -evd.S()[i]).collect();
    let y = evd.U().subcols(0, k).to_owned();
    finish(l, mass, k, options, &theta, &y, |t| -t, (0, 0))
}

/// Turns `k` transformed pairs (theta descending, columns of `y` in `M^1/2` form) into
/// checked eigenpairs of the pencil.
#[allow(clippy::too_many_arguments)]
fn finish(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    theta: &[f64],
    y: &Mat<f64>,
    lambda_of: impl Fn(f64) -> f64,
    (recovered, solves): (usize, usize),
) -> Result<Eigenpairs> {
    let n = mass.len();
    let sqrt_mass: Vec<f64> = mass.iter().map(|m| m.sqrt()).collect();
    // Back to the pencil: lambda = lambda_of(theta), phi = M^-1/2 y; ascending.
    let mut eigenvalues: Vec<f64> = theta[..k].iter().map(|&t| lambda_of(t).max(0.0)).collect();
    let mut eigenvectors = vec![0.0; n * k];
    for c in 0..k {
        // Sign convention: the largest-magnitude entry of each eigenvector is positive,
        // so results do not flip between runs or thread counts.
        let col = y.col(c);
        let mut pivot = 0;
        for i in 0..n {
            if col[i].abs() > col[pivot].abs() {
                pivot = i;
            }
        }
        let sign = if col[pivot] < 0.0 { -1.0 } else { 1.0 };
        for i in 0..n {
            eigenvectors[i * k + c] = sign * col[i] / sqrt_mass[i];
        }
    }
    if eigenvalues.first().is_some_and(|&l| l < 0.0) {
        eigenvalues[0] = 0.0;
    }
    let max_residual = check_residuals(l, mass, &eigenvalues, &eigenvectors, options.max_residual)?;
    Ok(Eigenpairs {
        eigenvalues,
        eigenvectors,
        n,
        max_residual,
        recovered,
        solves,
    })
}

fn sort_descending(theta: &mut Vec<f64>, y: &mut Mat<f64>) {
    let mut order: Vec<usize> = (0..theta.len()).collect();
    order.sort_by(|&a, &b| theta[b].total_cmp(&theta[a]));
    let sorted_theta: Vec<f64> = order.iter().map(|&i| theta[i]).collect();
    let sorted_y = Mat::from_fn(y.nrows(), order.len(), |r, c| y[(r, order[c])]);
    *theta = sorted_theta;
    *y = sorted_y;
}

/// Relative residual of every pair; an error naming the worst if any exceeds `limit`.
fn check_residuals(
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
    let mut worst = (0.0, 0);
    let mut lphi = vec![0.0; n];
    for c in 0..k {
        lphi.fill(0.0);
        // L is symmetric: column j of L times phi_j accumulates into L phi.
        for j in 0..n {
            let x = eigenvectors[j * k + c];
            for p in cp[j]..cp[j + 1] {
                lphi[ri[p]] += v[p] * x;
            }
        }
        let lambda = eigenvalues[c];
        let (mut r2, mut p2) = (0.0, 0.0);
        for i in 0..n {
            let phi = eigenvectors[i * k + c];
            let r = lphi[i] - lambda * mass[i] * phi;
            r2 += r * r;
            p2 += phi * phi;
        }
        let rel = r2.sqrt() / ((l_inf + lambda.abs() * m_max) * p2.sqrt());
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
