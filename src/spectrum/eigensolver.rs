//! The `k` smallest eigenpairs of the pencil `(L, M)`: `L phi = lambda M phi`, `M` the
//! lumped (diagonal) mass, eigenvalues ascending, eigenvectors `M`-orthonormal.
//!
//! Method: shift-invert. One sparse factorization of `A = L - sigma M` (faer, AMD
//! ordering) serves every iteration, with our blocked triangular solves
//! ([`crate::linalg::cholesky`]). Our own block thick-restart Lanczos (Krylov–Schur form,
//! blocks of 8 right-hand sides) finds the extreme eigenvalues `theta = c / (lambda -
//! sigma)` of the symmetric operator `c M^1/2 A^-1 M^1/2`; then `lambda = sigma + c /
//! theta` and `phi = M^-1/2 y`.
//!
//! **The shift sits inside the wanted range** when 48 or more pairs are wanted (`k =
//! 100` with its margin: 120): at `sigma = 2 pi wanted / area`, the middle of the range
//! by Weyl's law (`lambda_j ~ 4 pi j / area`), `c = sigma`. The eigenvalues below `sigma`
//! become negative `theta`, those above it positive ones, and the wanted pairs are both
//! ends of the operator's spectrum, the unwanted ones the middle: Lanczos converges
//! both ends at once, and the wanted range's far end (`lambda_wanted`, the slowest) sits
//! twice as far from its unwanted neighbours, relatively, as with a shift below 0. The
//! same pairs to the same checks in fewer columns: 240-288 solves (median 256) instead
//! of 320-376 (median 352) on the data sets' 251 meshes (`k = 100`; SCAPE mesh000 344 ->
//! 248), and the Gram–Schmidt cost falls with the square of the columns. `A` is then indefinite: it is factored as
//! `L S L^T` (faer's `L D L^T` without pivoting, rescaled,
//! [`crate::linalg::cholesky::Analysis::factor_indefinite`]), which bounds nothing about
//! the growth of its entries, so the run is trusted only as far as its checks go: the
//! inertia count must confirm it and every pair's residual must pass. Where they do not
//! (or the factorization meets a zero pivot), the solve starts again **below the
//! spectrum**: `sigma = -1 / area`, `A` positive definite (Cholesky), `c = -sigma`, every
//! `theta` in `(0, 1]` and the wanted pairs the largest (and, there, a deflated search
//! when the count cannot confirm). Below the spectrum serves fewer pairs too: they
//! converge fast there already.
//!
//! Why our own Lanczos: faer 0.24's `partial_self_adjoint_eigen` loops forever in its
//! reorthogonalization when the new Lanczos vector becomes tiny (a 40 x 40 grid with
//! `k = 30`, the bumpy ellipsoid with `k = 60`). Here every loop is bounded: at most
//! `max_restarts` restarts, each a fixed number of block steps; the block Gram–Schmidt
//! (classical passes, each followed by a QR of the block, all matrix-matrix products,
//! repeated only where the DGKS test asks) takes at most 4 passes; a column that
//! breaks down (its norm falls to rounding level: an invariant subspace) is replaced by
//! a seeded random vector orthogonalized against the basis. Running out of restarts is
//! an `Error::Numerical`. Why a block: the triangular solves stream the factor from memory,
//! so one pass serves 8 right-hand sides, and a block sees clusters of up to 8 equal
//! eigenvalues at once (larger ones come in over the restarts, and the inertia count
//! below checks them). Why 8 and not 16: the solves are the cheap part (0.33 ms per
//! right-hand side with 8 lanes, 0.29 with 16, SCAPE); the products with the basis
//! dominate, and they grow with the block (the basis is at least `k + 4` blocks). Timed
//! on one thread, best of 3, same machine: SCAPE mesh000 0.71 s with 8 against 0.99 s
//! with 16, TOSCA cat0 1.77 against 1.90 s, david0 2.84 against 3.78 s.
//!
//! The products with the `n`-row basis run in parallel over fixed blocks of rows
//! (partial sums added in block order), everything else is sequential, so the bits do
//! not depend on the thread count. Gram–Schmidt's two products (`B^T x`, `x - B c`) go
//! through our thin kernels ([`crate::linalg::thin`]: 1.2x on the whole solve, SCAPE
//! and TOSCA david0), the update only over the basis columns whose coefficients are
//! above their own rounding level, and the block stays row-stored from the solve to its
//! QR (also on the thin kernels): together 5-10% on the whole solve (one thread, FAUST to
//! david0). The thick-restart rotation goes through faer's `matmul`.
//!
//! Where memory allows (`BASIS_BYTES`), the first fill of the basis may grow to
//! `FIRST_FILL` times the wanted count, with Rayleigh–Ritz looks on the way (at twice
//! the count, then where the count of converged pairs says the rest should be): on the
//! data sets' meshes the `k = 100` solve then ends without a single restart, saving the
//! rotations (SCAPE mesh000: 408 -> 384 solves, no rotation against three of
//! `12 500 x 240 x 180` each). The margin pairs beyond `k` are converged only to a
//! relative Ritz residual of `MARGIN_TOLERANCE` (they place the inertia count's shift,
//! nothing more; the count checks their error bounds), which ends the run when the `k`
//! returned pairs are in (SCAPE 384 -> 344 solves, FAUST 400 -> 352).
//!
//! Memory at 200k vertices, `k = 100` (120 pairs with the margin, a 248-column basis:
//! the larger first fill would take more than `BASIS_BYTES`):
//! the basis 200k x 248 doubles (400 MB, its pages mapped as the run reaches them), the
//! 100 returned vectors (160 MB, and as much again for the row-major result), the
//! factor (about 12 bytes per entry, ~100 MB for a typical mesh; the inertia count's
//! `L D L^T` needs as much again for a moment) and one 8-lane block workspace (13 MB):
//! under 1 GB.
//!
//! Trust, not hope:
//! - it computes `k + margin` pairs and keeps `k`, because a single-vector Lanczos that
//!   stops at `k` can skip members of an exactly degenerate cluster (spheres, tori);
//! - it then proves that none is missing: `tau` goes in the widest gap among the
//!   computed eigenvalues above `lambda_k`, and the number of eigenvalues of the pencil
//!   below `tau` (the negative pivots of an `L D L^T` factorization of `L - tau M`,
//!   Sylvester's law of inertia; one factorization, a few milliseconds) must equal the
//!   number computed below it, with the factorization's rounding bound below half the
//!   gap ([`crate::linalg::cholesky::Inertia`]; 3 400 to 6 x 10^6 times below on
//!   the seven FAUST, SCAPE and TOSCA meshes printed, and the count confirmed all 251
//!   meshes of the data sets), and with every computed eigenvalue farther from `tau`
//!   than its error bound (Kahan's theorem on the Ritz residuals: `ritz_errors`), so
//!   no computed value can stand for a true one across `tau`;
//! - only where the count cannot confirm (no clear gap, a zero pivot, too much
//!   rounding, a count that differs) does it search for missed eigenvalues: a second
//!   Lanczos run on the operator deflated by every pair found, from another start
//!   vector; an eigenvalue it finds below `lambda_k` is a missed one, added before the
//!   answer is returned (this search took a third of the solve when it ran every time);
//! - every returned pair's relative residual `||L phi - lambda M phi|| / ((||L||_inf +
//!   |lambda| max M) ||phi||)` is checked against the tolerance; a pair that fails is an
//!   `Error::Numerical`, never a silent wrong answer.

use crate::linalg::gemm;
use crate::linalg::thin::{
    basis_transpose_times, column_slice, column_slice_mut, rows_gram, rows_times_small,
    subtract_columns_times, Row, LANES,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Accum, Mat, MatMut, MatRef, Side};

use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::linalg::cholesky::{Analysis, Factor};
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
    /// Shift-invert operator applications (one sparse triangular solve pair per
    /// right-hand side; a block of `b` counts `b`), all Lanczos runs together: the cost
    /// measure of the solve.
    pub solves: usize,
    /// How the solver established that no eigenvalue below the returned ones is missing.
    pub completeness: Completeness,
    /// The shift `sigma` of the shift-invert run whose pairs were returned: inside the
    /// wanted range when that run delivered, below 0 otherwise (see the module's docs);
    /// `None` for the dense path.
    pub shift: Option<f64>,
}

/// How an [`Eigenpairs`]' completeness was established.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Completeness {
    /// A dense eigen-decomposition (small meshes): every eigenvalue at once.
    Dense,
    /// The inertia count of `L - tau M` equals the number of computed eigenvalues below
    /// `tau`, above the `k`-th: a proof, up to the stated rounding bound.
    InertiaCount,
    /// The count could not confirm (no clear gap above the `k`-th eigenvalue, a zero
    /// pivot, too much rounding, or a mismatch), so a Lanczos run on the deflated
    /// operator searched for missed pairs (and added those it found, `recovered`).
    DeflatedSearch,
}

/// Block size of the main run: one pass over the factor serves this many right-hand
/// sides (why 8: the module's docs).
const BLOCK: usize = 8;
// The Gram–Schmidt kernels take blocks of exactly `LANES` columns (the completeness
// search too).
const _: () = assert!(BLOCK == LANES);

/// The spectral transformation: `A = L - sigma M` and the operator's scale `c > 0`, so
/// that the operator `c M^1/2 A^-1 M^1/2` has the eigenvalues `theta = c / (lambda -
/// sigma)`. Below the spectrum (`sigma < 0`, `c = -sigma`) every `theta` is in `(0, 1]`
/// and the smallest `lambda` are the largest `theta`; inside it ([`Shift::interior`])
/// the eigenvalues below `sigma` have negative `theta` and the wanted ones are both
/// ends of the operator's spectrum.
#[derive(Clone, Copy, Debug)]
struct Shift {
    sigma: f64,
    scale: f64,
}

impl Shift {
    /// `sigma < 0`, `c = -sigma`.
    fn below(sigma: f64) -> Shift {
        Shift {
            sigma,
            scale: -sigma,
        }
    }

    /// `sigma > 0` inside the spectrum, `c = sigma`.
    fn inside(sigma: f64) -> Shift {
        Shift {
            sigma,
            scale: sigma,
        }
    }

    fn interior(&self) -> bool {
        self.sigma > 0.0
    }

    /// `lambda = sigma + c / theta` (infinite at `theta = 0`); below the spectrum the
    /// same bits as `sigma - sigma / theta`.
    fn lambda(&self, theta: f64) -> f64 {
        if theta == 0.0 {
            f64::INFINITY
        } else {
            self.sigma + self.scale / theta
        }
    }
}

/// `M^1/2 A^-1 M^1/2`, optionally deflated by an orthonormal basis `Y` (`P OP P`,
/// `P = I - Y Y^T`), applied to blocks of [`LANES`] columns.
struct ShiftInvert<'a> {
    shift: Shift,
    analysis: &'a Analysis,
    factor: &'a Factor,
    /// `c^1/2 M^1/2` ([`Shift`]): below the spectrum `c = |sigma|` scales the operator's
    /// top eigenvalue (the constant mode's) to 1, so Lanczos's absolute tolerance is a
    /// relative one; inside it `c = sigma` puts the constant mode at `theta = -1`.
    scaled_sqrt_mass: &'a [f64],
    deflate: Option<MatRef<'a, f64>>,
    meter: &'a SolveMeter<'a>,
}

/// Counts operator applications and turns them into progress: the solve's share of the
/// whole run is `[start, start + span)`, reached after about `expected` applications.
struct SolveMeter<'a> {
    tracker: &'a Tracker<'a>,
    count: &'a AtomicUsize,
    start: f64,
    span: f64,
    expected: f64,
}

impl SolveMeter<'_> {
    /// Counts `solves` applications; `false` once the caller asked to stop.
    fn tick(&self, solves: usize) -> bool {
        let done = self.count.fetch_add(solves, Ordering::Relaxed) + solves;
        // 1 - exp(-x) keeps rising past the estimate instead of stalling at the end.
        let x = done as f64 / self.expected;
        self.tracker
            .report(self.start + self.span * (1.0 - (-x).exp()))
    }
}

fn cancelled() -> Error {
    Error::Cancelled("the eigen-solve was cancelled".into())
}

impl ShiftInvert<'_> {
    fn n(&self) -> usize {
        self.scaled_sqrt_mass.len()
    }

    /// `x <- P x` for a row-stored block (Gram–Schmidt against `Y`).
    fn project(&self, x: &mut [Row]) {
        if let Some(y) = self.deflate {
            let mut coeffs = Mat::<f64>::zeros(y.ncols(), LANES);
            project_out_rows(y, x, coeffs.as_mut());
        }
    }

    /// `out <- OP x` for the [`LANES`] columns of `x`, `out` row by row (the layout the
    /// Gram–Schmidt that follows works in); `lanes` is the solve's workspace. Fails only
    /// when the caller cancelled.
    fn apply(&self, x: MatRef<'_, f64>, out: &mut [Row], lanes: &mut [Row]) -> Result<()> {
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
const EXPECTED_SOLVES_PER_PAIR: f64 = 3.5;

/// [`EXPECTED_SOLVES_PER_PAIR`] for the shift inside the spectrum (240-288 solves for
/// the 120 pairs of `k = 100` on the data sets' 251 meshes: 2.0-2.4).
const EXPECTED_SOLVES_PER_PAIR_INSIDE: f64 = 2.2;

/// Deterministic pseudo-random numbers (splitmix64) in [-1, 1].
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Rows per parallel task in the products with the `n`-row basis. Fixed, so the
/// partial sums, and with them the bits, do not depend on the number of threads. 2 048
/// rather than 4 096: SCAPE's 12 500 rows then split 4 + 3 over two threads, not 2 + 2
/// with one block nearly empty (two threads 0.51 -> 0.46 s, best of 6; one thread the
/// same; 1 024 was slower on one thread).
const ROW_BLOCK: usize = 2048;

/// `x` split into consecutive blocks of `rows` rows (the last one shorter).
fn row_blocks(mut x: MatMut<'_, f64>, rows: usize) -> Vec<MatMut<'_, f64>> {
    let mut out = Vec::new();
    while x.nrows() > rows {
        let (top, rest) = x.split_at_row_mut(rows);
        out.push(top);
        x = rest;
    }
    out.push(x);
    out
}

/// `dst <- src * u` for `n`-row `src` and `dst`, in parallel over [`ROW_BLOCK`] rows.
fn tall_times_small(dst: MatMut<'_, f64>, src: MatRef<'_, f64>, u: MatRef<'_, f64>) {
    row_blocks(dst, ROW_BLOCK)
        .into_par_iter()
        .enumerate()
        .for_each(|(i, d)| {
            let rows = d.nrows();
            gemm(d, Accum::Replace, src.subrows(i * ROW_BLOCK, rows), u, 1.0);
        });
}

/// Block Gram–Schmidt against `basis` (orthonormal columns) of a block stored row by
/// row: `x <- x - basis (basis^T x)`, adding the coefficients to `coeffs`, through the
/// thin kernels (faster than faer's `matmul` on these shapes: [`crate::linalg::thin`]). Both products run in
/// parallel over fixed row blocks; the partial `basis^T x` are summed in block order.
///
/// Only the columns with a coefficient above the rounding level of its own computation
/// (`sqrt(n) eps ||x_l||` in some lane `l`: the error of a dot product of `n` terms) are
/// subtracted; the others are left in `x` and out of `coeffs`, so `x_in = basis coeffs +
/// x_out` still holds exactly, and `x_out` keeps at most that rounding-level component
/// along them, which a full subtraction would leave too (its coefficients are wrong by
/// as much). Many basis columns have every lane's coefficient at that level (SCAPE
/// mesh000: 3 in 8 of the columns of the passes against the whole basis, k = 100), and
/// their share of the update is skipped. Returns the block's column norms before the
/// pass (the skip's reference, and the caller's for its breakdown and DGKS tests).
fn project_out_rows(
    basis: MatRef<'_, f64>,
    x: &mut [Row],
    mut coeffs: MatMut<'_, f64>,
) -> [f64; LANES] {
    let partials: Vec<Vec<Row>> = x
        .par_chunks(ROW_BLOCK)
        .enumerate()
        .map(|(i, xb)| basis_transpose_times(basis.subrows(i * ROW_BLOCK, xb.len()), xb))
        .collect();
    let mut c = vec![[0.0; LANES]; basis.ncols()];
    for p in &partials {
        for (cj, pj) in c.iter_mut().zip(p) {
            for l in 0..LANES {
                cj[l] += pj[l];
            }
        }
    }
    let level = (x.len() as f64).sqrt() * f64::EPSILON;
    let norms = row_norms(x);
    let floor = norms.map(|norm| level * norm);
    let kept: Vec<usize> = (0..c.len())
        .filter(|&j| (0..LANES).any(|l| c[j][l].abs() > floor[l]))
        .collect();
    let kept_c: Vec<Row> = kept.iter().map(|&j| c[j]).collect();
    x.par_chunks_mut(ROW_BLOCK).enumerate().for_each(|(i, xb)| {
        let rows = basis.subrows(i * ROW_BLOCK, xb.len());
        let cols: Vec<&[f64]> = kept.iter().map(|&j| column_slice(rows.col(j))).collect();
        subtract_columns_times(xb, &cols, &kept_c);
    });
    for (&j, cj) in kept.iter().zip(&kept_c) {
        for l in 0..LANES {
            coeffs[(j, l)] += cj[l];
        }
    }
    norms
}

/// The block's rows, `[f64; LANES]` each.
fn to_rows(x: MatRef<'_, f64>) -> Vec<Row> {
    let mut rows = vec![[0.0; LANES]; x.nrows()];
    for l in 0..LANES {
        for (row, v) in rows.iter_mut().zip(x.col(l).iter()) {
            row[l] = *v;
        }
    }
    rows
}

/// The Euclidean norms of a row-stored block's columns, summed plainly (so it vectorizes
/// over the lanes and its bits depend on the data only). faer's `norm_l2` guards against
/// overflow by scaling, and on these tall columns it took a fifth of the whole solve
/// (perf, SCAPE mesh000); the columns here hold values of order one (basis vectors and
/// their images under an operator of norm 1), far from overflow or underflow.
fn row_norms(rows: &[Row]) -> [f64; LANES] {
    let mut sums = [0.0; LANES];
    for row in rows {
        for l in 0..LANES {
            sums[l] += row[l] * row[l];
        }
    }
    sums.map(f64::sqrt)
}

/// Writes rows back into a column-major block: one pass over the rows into the block's
/// column slices, in parallel over [`ROW_BLOCK`] rows (a pass per column through faer's
/// column iterators took 7.5 ms of the SCAPE solve, 43 blocks; one pass 5.2 ms; in
/// parallel on two threads 3.0 ms).
fn from_rows(rows: &[Row], x: MatMut<'_, f64>) {
    assert_eq!(
        x.ncols(),
        LANES,
        "from_rows: the block must have LANES columns"
    );
    assert_eq!(x.nrows(), rows.len(), "from_rows: row counts differ");
    let mut cols: Vec<_> = x
        .col_iter_mut()
        .map(|c| column_slice_mut(c).chunks_mut(ROW_BLOCK))
        .collect();
    let blocks: Vec<[&mut [f64]; LANES]> = (0..rows.len().div_ceil(ROW_BLOCK))
        .map(|_| std::array::from_fn(|l| cols[l].next().expect("a chunk per block")))
        .collect();
    blocks
        .into_par_iter()
        .zip(rows.par_chunks(ROW_BLOCK))
        .for_each(|(mut block, rows)| {
            for (i, row) in rows.iter().enumerate() {
                for (col, &v) in block.iter_mut().zip(row) {
                    col[i] = v;
                }
            }
        });
}

/// The smallest ratio of `R`'s diagonal entries to its largest that Cholesky QR accepts:
/// it bounds the block's condition number by about 1e5, where two passes of Cholesky QR
/// are as orthogonal as Householder's (Yamamoto et al., 2015: CholeskyQR2 is stable up
/// to a condition number of about eps^-1/2 = 7e7).
const CHOLESKY_QR_MIN_RATIO: f64 = 1e-5;

/// A thin QR of a row-stored block of [`LANES`] columns, in place: `x <- q` with
/// orthonormal columns, returns the upper triangular `r` (`x_in = q r`). Two passes of
/// Cholesky QR (`r = chol(x^T x)`, `q = x r^-1`) through the row-stored thin kernels:
/// faer's Householder QR works column by column (of a 12 500 x 16 block it took 9 ms, a
/// sixth of the whole eigen-solve then: SCAPE mesh000), and its `matmul` on the
/// column-major block cost about 1 ms per QR on SCAPE. A block too close to rank
/// deficient for Cholesky QR goes to Householder QR.
fn thin_qr_rows(x: &mut [Row]) -> Mat<f64> {
    match cholesky_pass_rows(x) {
        None => householder_rows(x),
        // x is now x_in r1^-1; its own QR gives x_in = q (r2 r1).
        Some(r1) => &cholesky_pass_rows(x).unwrap_or_else(|| householder_rows(x)) * &r1,
    }
}

/// Householder QR of a row-stored block, in place (`x <- q`), returning `r`.
fn householder_rows(x: &mut [Row]) -> Mat<f64> {
    let mut w = Mat::<f64>::zeros(x.len(), LANES);
    from_rows(x, w.as_mut());
    let qr = w.qr();
    x.copy_from_slice(&to_rows(qr.compute_thin_Q().as_ref()));
    qr.thin_R().to_owned()
}

/// One pass of Cholesky QR on a row-stored block, in place (`x <- x r^-1`): `r`, or
/// `None` (and `x` untouched) when the block is too ill-conditioned for it. The Gram
/// matrix is summed over fixed row blocks in block order, so the bits do not depend on
/// the thread count.
fn cholesky_pass_rows(x: &mut [Row]) -> Option<Mat<f64>> {
    let partials: Vec<[Row; LANES]> = x.par_chunks(ROW_BLOCK).map(rows_gram).collect();
    let mut gram = Mat::<f64>::zeros(LANES, LANES);
    for p in &partials {
        for a in 0..LANES {
            for b in 0..LANES {
                gram[(a, b)] += p[a][b];
            }
        }
    }
    let (r, inverse) = cholesky_factor(gram)?;
    let t: [Row; LANES] = std::array::from_fn(|a| std::array::from_fn(|b| inverse[(a, b)]));
    x.par_chunks_mut(ROW_BLOCK)
        .for_each(|xb| rows_times_small(xb, &t));
    Some(r)
}

/// `(r, r^-1)` with `r^T r = gram` (`r` upper triangular), or `None` when `r`'s
/// diagonal spreads more than [`CHOLESKY_QR_MIN_RATIO`] allows.
fn cholesky_factor(gram: Mat<f64>) -> Option<(Mat<f64>, Mat<f64>)> {
    let lower = gram.llt(Side::Lower).ok()?.L().to_owned();
    let diag: Vec<f64> = (0..lower.ncols()).map(|i| lower[(i, i)]).collect();
    let (lo, hi) = diag.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &d| {
        (lo.min(d), hi.max(d))
    });
    if !(lo.is_finite() && lo > CHOLESKY_QR_MIN_RATIO * hi) {
        return None;
    }
    // r^-1 = (L^-1)^T, from L X = I.
    let mut inverse = Mat::<f64>::identity(lower.nrows(), lower.ncols());
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        lower.as_ref(),
        inverse.as_mut(),
        faer::Par::Seq,
    );
    Some((lower.transpose().to_owned(), inverse.transpose().to_owned()))
}

/// A column whose norm falls below this fraction of its norm before the projection
/// carries nothing but rounding: the Krylov space is (numerically) invariant in that
/// direction, and the column is replaced by a fresh random one.
const BREAKDOWN: f64 = 64.0 * f64::EPSILON;

/// Extends the orthonormal `basis` by the row-stored block `rows`: on return `rows`
/// holds orthonormal columns orthogonal to `basis`, and `rows_in = basis * coeffs +
/// rows * b`, up to the
/// dropped rounding-level parts of broken-down columns. Block classical Gram–Schmidt:
/// first against the last two blocks, then against the whole basis, each pass followed
/// by a QR of the block ([`thin_qr_rows`]), and again ("twice is enough") only where the DGKS
/// test says orthogonality may have been lost (about 1 step in 40 on SCAPE); all
/// matrix-matrix products. Broken-down columns (the invariant-subspace case that makes
/// plain Lanczos stall) are replaced by seeded random vectors. Bounded: at most 4
/// passes against the whole basis, then an error.
fn extend_basis(
    basis: MatRef<'_, f64>,
    rows: &mut [Row],
    rng: &mut Rng,
) -> Result<(Mat<f64>, Mat<f64>)> {
    let b = LANES;
    let mut coeffs = Mat::<f64>::zeros(basis.ncols(), b);
    // In exact arithmetic the image of the newest block is orthogonal to all but the
    // last two blocks: take those (large) components out first, so the pass against the
    // whole basis removes only small ones and usually needs no repeat (below).
    let m = basis.ncols();
    let local = (2 * b).min(m);
    let before = if local < m {
        project_out_rows(
            basis.subcols(m - local, local),
            rows,
            coeffs.rb_mut().subrows_mut(m - local, local),
        )
    } else {
        row_norms(rows)
    };
    let before_global = project_out_rows(basis, rows, coeffs.as_mut());
    let after = row_norms(rows);
    // Breakdown: keep the tiny remainder's coefficients out, start a random direction.
    let mut broken = vec![false; b];
    for c in 0..b {
        let after = after[c];
        // NaN counts as broken down too.
        if after.is_nan() || after <= BREAKDOWN * before[c] || after == 0.0 {
            broken[c] = true;
        }
    }
    let any_broken = broken.iter().any(|&x| x);
    let remainder = if any_broken {
        rows.to_vec()
    } else {
        Vec::new()
    };
    if any_broken {
        for c in 0..b {
            if broken[c] {
                for row in rows.iter_mut() {
                    row[c] = rng.next();
                }
            }
        }
        let mut junk = Mat::<f64>::zeros(basis.ncols(), b);
        project_out_rows(basis, rows, junk.as_mut());
        project_out_rows(basis, rows, junk.as_mut());
    }
    let mut r = thin_qr_rows(rows);
    // w_in = basis coeffs + remainder, remainder = q r except in the broken columns,
    // whose coefficient on q is q^T remainder_c (rounding-level).
    for c in 0..b {
        if broken[c] {
            for a in 0..b {
                r[(a, c)] = rows.iter().zip(&remainder).map(|(q, w)| q[a] * w[c]).sum();
            }
        }
    }
    // Further passes restore orthogonality to `basis` lost in the first. Not needed
    // when the pass against the whole basis removed little (every column kept more
    // than 1/sqrt(2) of its norm: the Daniel–Gragg–Kaufman–Stewart test), which bounds
    // the loss of orthogonality by a small multiple of the rounding error.
    let mild = !any_broken
        && (0..b).all(|c| after[c] > std::f64::consts::FRAC_1_SQRT_2 * before_global[c]);
    for pass in 1.. {
        if mild {
            break;
        }
        let mut c2 = Mat::<f64>::zeros(basis.ncols(), b);
        project_out_rows(basis, rows, c2.as_mut());
        let r2 = thin_qr_rows(rows);
        // q_old = basis c2 + q_new r2, so w_in = basis (coeffs + c2 r) + q_new (r2 r).
        gemm(coeffs.as_mut(), Accum::Add, c2.as_ref(), r.as_ref(), 1.0);
        r = &r2 * &r;
        let worst = (0..b)
            .map(|c| r2[(c, c)].abs())
            .fold(f64::INFINITY, f64::min);
        if worst > 0.5 {
            break;
        }
        if pass >= 3 {
            return Err(Error::Numerical(
                "the Lanczos basis could not be kept orthogonal".into(),
            ));
        }
    }
    Ok((coeffs, r))
}

/// Block thick-restart Lanczos (Krylov–Schur form) for the `count` pairs of `op` with
/// the smallest `lambda` ([`Shift`]; below the spectrum, the largest `theta`): the first
/// `tight` with Ritz residuals `||op y - theta y|| <= max(floor, min(tolerance, relative
/// |theta|))`, the others (the margin, which only has to place the
/// inertia count's shift) with residuals `<= max(floor, MARGIN_TOLERANCE theta)`;
/// returns `(theta, Y, residuals)` in ascending `lambda`, `Y` the vectors of the `tight`
/// pairs only ([`Ritz::accepted`]). The relative part matters for the
/// small theta (high lambda): the pencil's residual is the operator's divided by theta.
fn lanczos(
    op: &ShiftInvert<'_>,
    (count, tight): (usize, usize),
    (tolerance, relative, floor): (f64, f64, f64),
    options: &EigenOptions,
    seed: u64,
    (precheck, accept): (&Check<'_>, &Check<'_>),
    (mut storage, premapped): (BasisStorage, Option<&Premapped>),
) -> Result<RitzPairs> {
    // The accuracy floor is an estimate (Gershgorin bounds the condition number from
    // above, and how much of it a Ritz vector feels depends on the mesh): when the
    // pairs it lets through fail `accept` (the true residual check), the floor is
    // lowered 16 times and the iteration goes on from the same basis, at most 3 times.
    const W: usize = LANES;
    let mut state = LookState {
        shift: op.shift,
        counts: (count, tight),
        tolerances: (tolerance, relative, floor),
        floor_cuts: 0,
        premapped,
    };
    let checks = (precheck, accept);
    let n = op.n();
    let (max_dim, keep) = (storage.max_dim, storage.keep);
    let cap = max_dim + W;
    let mut v = storage.columns.as_mut();
    assert_eq!(
        (v.nrows(), v.ncols()),
        (n, cap),
        "lanczos: basis storage of the wrong size"
    );
    let mut h = Mat::<f64>::zeros(cap, cap);
    let mut rng = Rng(seed);
    // Drawn column by column (the order of the numbers is the start vector's bits).
    let mut image = to_rows(Mat::from_fn(n, W, |_, _| rng.next()).as_ref());
    op.project(&mut image);
    let (_, _) = extend_basis(v.rb().subcols(0, 0), &mut image, &mut rng)?;
    from_rows(&image, v.rb_mut().subcols_mut(0, W));
    // Columns `active - W .. active` are the block whose image is not taken yet.
    let mut active = W;
    let mut lanes = vec![[0.0; LANES]; n];
    // Where the first fill of the basis looks at its Ritz pairs before it is full.
    let mut next_check = first_check(count, max_dim);
    for restart in 0..=options.max_restarts {
        loop {
            let p = active - W;
            // The solve is sequential: meanwhile the other thread maps the pages of the
            // block it is for (beyond the first look's columns, mapped at the start).
            let (done, mut ahead) = v.rb_mut().split_at_col_mut(active);
            let current = done.rb().subcols(p, W);
            let (applied, ()) = rayon::join(
                || op.apply(current, &mut image, &mut lanes),
                || {
                    for c in 0..W {
                        map_pages(column_slice_mut(ahead.rb_mut().col_mut(c)));
                    }
                },
            );
            applied?;
            let (coeffs, b) = extend_basis(v.rb().subcols(0, active), &mut image, &mut rng)?;
            for c in 0..W {
                for r in 0..p {
                    h[(r, p + c)] = coeffs[(r, c)];
                    h[(p + c, r)] = coeffs[(r, c)];
                }
                for r in 0..W {
                    h[(p + r, p + c)] = 0.5 * (coeffs[(p + r, c)] + coeffs[(p + c, r)]);
                    h[(active + r, p + c)] = b[(r, c)];
                    h[(p + c, active + r)] = b[(r, c)];
                }
            }
            from_rows(&image, v.rb_mut().subcols_mut(active, W));
            active += W;
            // Full when the next block would not fit (`keep` need not be a multiple of
            // the block).
            if active > max_dim {
                break;
            }
            let m = active - W;
            if restart > 0 || m < next_check {
                continue;
            }
            // An early look (first fill only): stop here when every wanted pair has
            // converged, else guess how much further to go.
            let converged = match look(h.as_ref(), v.rb().subcols(0, m), &mut state, checks)? {
                Look::Done(pairs) => return Ok(pairs),
                Look::Going(_, converged) => converged,
            };
            // The tight pairs set the pace; once they are in, the margin's rest.
            let missing = if converged < tight {
                tight - converged
            } else {
                count - converged.min(count)
            };
            next_check = m + further_columns(missing);
        }
        let m = active - W;
        let ritz = match look(h.as_ref(), v.rb().subcols(0, m), &mut state, checks)? {
            Look::Done(pairs) => return Ok(pairs),
            Look::Going(ritz, _) => ritz,
        };
        // Thick restart: V[:, ..keep] <- V[:, ..m] U[:, ..keep], in parallel row blocks,
        // each through its own small temporary (no n x keep copy); the pending block
        // moves after them.
        let uk = ritz.u.subcols(0, keep);
        row_blocks(v.rb_mut(), ROW_BLOCK)
            .into_par_iter()
            .for_each(|vb| {
                let mut t = Mat::<f64>::zeros(vb.nrows(), keep);
                gemm(t.as_mut(), Accum::Replace, vb.rb().subcols(0, m), uk, 1.0);
                vb.subcols_mut(0, keep).copy_from(&t);
            });
        let pending = v.rb().subcols(m, W).to_owned();
        v.rb_mut().subcols_mut(keep, W).copy_from(&pending);
        h.fill(0.0);
        for j in 0..keep {
            h[(j, j)] = ritz.theta[j];
            for r in 0..W {
                h[(keep + r, j)] = ritz.coupled[(r, j)];
                h[(j, keep + r)] = ritz.coupled[(r, j)];
            }
        }
        active = keep + W;
    }
    Err(Error::Numerical(format!(
        "the eigensolver did not converge {count} eigenpairs within {} restarts",
        options.max_restarts
    )))
}

/// What [`lanczos`]'s looks share: the pair counts `(count, tight)`, the tolerances
/// `(tolerance, relative, floor)`, the floor cuts so far, and the output buffers to map
/// meanwhile.
struct LookState<'a> {
    shift: Shift,
    counts: (usize, usize),
    tolerances: (f64, f64, f64),
    floor_cuts: usize,
    premapped: Option<&'a Premapped>,
}

/// The outcome of a Rayleigh–Ritz look.
enum Look {
    /// Every pair converged and the checks passed them: what [`lanczos`] returns.
    Done(RitzPairs),
    /// Not yet: the Ritz pairs and how many of them, in order, have converged.
    Going(Ritz, usize),
}

/// A Rayleigh–Ritz look at the leading `m x m` of `h` (`m` the basis' columns): done
/// when all `count` pairs have converged and the checks pass them; when they converged
/// but a check failed, the floor cut that [`lanczos`] describes.
fn look(
    h: MatRef<'_, f64>,
    basis: MatRef<'_, f64>,
    state: &mut LookState<'_>,
    checks: (&Check<'_>, &Check<'_>),
) -> Result<Look> {
    // The dense eigen-decomposition is sequential: the other thread meanwhile maps an
    // output buffer of the accepting look.
    let (ritz, ()) = rayon::join(
        || Ritz::of(h, basis.ncols(), state.shift),
        || {
            let m = basis.ncols();
            if let Some(p) = state.premapped {
                p.map(m.saturating_mul(m).saturating_mul(m) / 16);
            }
        },
    );
    let ritz = ritz?;
    let (count, _) = state.counts;
    let converged = ritz.converged(state.counts, state.tolerances, state.shift);
    if converged >= count {
        match ritz.accepted(basis, state, checks) {
            Some(y) => {
                let pairs = (ritz.theta[..count].to_vec(), y, ritz.residuals(0..count));
                return Ok(Look::Done(pairs));
            }
            None => {
                state.tolerances.2 /= 16.0;
                state.floor_cuts += 1;
            }
        }
    }
    Ok(Look::Going(ritz, converged))
}

/// Relative Ritz residual (`||op y - theta y|| / theta`) asked of the margin pairs,
/// those beyond the `k` returned. They only place the inertia count's shift `tau` in a
/// gap, so eigenvalues good to a few parts in 10^4 do (the widest gap among the margin's
/// eigenvalues is typically a few percent), not the returned pairs' 1e-8 residuals;
/// [`inertia_confirms`] checks that their error bounds stay clear of `tau`. The margin is
/// the slowest part of the spectrum to converge, so this ends the run sooner (SCAPE
/// mesh000 392 -> 344 solves, FAUST tr_reg_000 400 -> 352; 1e-6 gave 360 and 368, 1e-3
/// no fewer than 1e-4).
const MARGIN_TOLERANCE: f64 = 1e-4;

/// `(theta, Y, residuals)` of [`lanczos`]: all `count` values and residuals, the
/// vectors of the first `tight`.
type RitzPairs = (Vec<f64>, Columns, Vec<f64>);

/// A check of Ritz pairs `(theta, Y, residuals)` before [`lanczos`] returns them.
type Check<'a> = dyn Fn(&[f64], MatRef<'_, f64>, &[f64]) -> bool + 'a;

/// Pairs the cheap first check of [`Ritz::accepted`] looks at: where a check fails, it
/// is the pairs just below the `k`-th that fail (TOSCA david0: pair 99 of 100, its
/// residual 6e-8 then 1.4e-8 at the two looks before the last), and the full check
/// costs the vectors of all pairs (about 0.15 s there).
const PRECHECK: usize = 8;

/// The most bytes the Lanczos basis may take for the first fill to grow to
/// [`FIRST_FILL`] times the wanted count (beyond it the basis is the classical twice
/// the count, and restarts come sooner): 512 MiB, so `k = 100` takes the larger basis
/// up to about 150k vertices and the memory stated above for 200k holds.
const BASIS_BYTES: usize = 512 << 20;

/// How far the basis may grow, in multiples of the wanted count, when memory allows.
/// Block Lanczos on shift-invert converges the 120 pairs of `k = 100` within 2.7 to
/// 3.2 times as many columns without a restart (TOSCA david0 320, cat0 368, SCAPE
/// mesh000 and FAUST tr_reg_000 384): a basis that holds them saves every thick-restart
/// rotation (an `n x m x keep` product each, the largest single cost of the restarted
/// run), for a few more Rayleigh–Ritz looks on the way.
const FIRST_FILL: f64 = 3.5;

/// `(max_dim, keep)`: the basis size (a multiple of the block, smaller than `n`) and
/// the columns kept at a thick restart.
fn basis_size(count: usize, n: usize) -> Result<(usize, usize)> {
    const W: usize = LANES;
    // Room for the wanted pairs, the kept extra Ritz vectors and a few blocks of new
    // directions; as much as [`FIRST_FILL`] asks when that fits [`BASIS_BYTES`].
    let classical = (2 * count).max(count + 4 * W).div_ceil(W) * W;
    #[cfg(test)]
    let (fill, budget) = (
        tests::seam::FIRST_FILL.get().unwrap_or(FIRST_FILL),
        tests::seam::BASIS_BYTES.get().unwrap_or(BASIS_BYTES),
    );
    #[cfg(not(test))]
    let (fill, budget) = (FIRST_FILL, BASIS_BYTES);
    let roomy = ((fill * count as f64) as usize).div_ceil(W) * W;
    let mut max_dim = if (roomy + W) * n * 8 <= budget {
        roomy.max(classical)
    } else {
        classical
    };
    if max_dim + 2 * W > n {
        max_dim = (n.saturating_sub(2 * W) / W) * W;
    }
    if max_dim < count + W {
        return Err(Error::Numerical(format!(
            "the eigensolver needs a basis of {} vectors on a mesh of {n} vertices",
            count + 2 * W
        )));
    }
    // Kept at a restart: the wanted pairs plus half of the rest (Wu & Simon's advice),
    // leaving at least one block to expand.
    let keep = (count + (max_dim - count) / 2).min(max_dim - W);
    Ok((max_dim, keep))
}

/// A zero `nrows x ncols` column-major matrix from the system's zeroed allocation: its
/// pages are mapped where it is first written, so columns never reached cost nothing
/// and the mapping is shared by the threads that write it (a faer `Mat::zeros` writes
/// every entry, on one thread, before anything else can start). Mapping fresh pages is
/// not free: `Mat::zeros(12 500, 352)` alone took 35 ms here (so about 43 ms for the
/// whole `12 500 x 432` Lanczos basis of SCAPE, `k = 100`: a seventh of the solve), and
/// a fresh `12 500 x 100` buffer about 9 ms.
struct Columns {
    data: Vec<f64>,
    nrows: usize,
    ncols: usize,
}

impl Columns {
    fn zeroed(nrows: usize, ncols: usize) -> Columns {
        Columns {
            data: crate::linalg::pages::zeroed_huge(nrows * ncols),
            nrows,
            ncols,
        }
    }

    /// A copy of `m` (for the test seam).
    #[cfg(test)]
    fn of(m: MatRef<'_, f64>) -> Columns {
        let mut c = Columns::zeroed(m.nrows(), m.ncols());
        c.as_mut().copy_from(m);
        c
    }

    fn ncols(&self) -> usize {
        self.ncols
    }

    fn as_ref(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.data, self.nrows, self.ncols)
    }

    fn as_mut(&mut self) -> MatMut<'_, f64> {
        MatMut::from_column_major_slice_mut(&mut self.data, self.nrows, self.ncols)
    }

    /// Maps the pages of the first `columns` columns ([`map_pages`]).
    fn map_columns(&mut self, columns: usize) {
        let len = (self.nrows * columns).min(self.data.len());
        map_pages(&mut self.data[..len]);
    }
}

/// Maps the pages of zero memory by writing one zero into each, so that a thread which
/// would be idle does it ahead of the first real write.
fn map_pages(zeros: &mut [f64]) {
    const PAGE_VALUES: usize = 4096 / std::mem::size_of::<f64>();
    // Hidden from the optimizer, which may know the allocation is zero already.
    let zeros = std::hint::black_box(zeros);
    for x in zeros.iter_mut().step_by(PAGE_VALUES) {
        *x = 0.0;
    }
}

/// The storage of a Lanczos basis, `n x (max_dim + block)` ([`basis_size`]), and the
/// columns kept at a restart; its first columns can be mapped ahead
/// ([`Columns::map_columns`]) while the factorization runs.
struct BasisStorage {
    columns: Columns,
    max_dim: usize,
    keep: usize,
}

impl BasisStorage {
    fn new(count: usize, n: usize) -> Result<BasisStorage> {
        let (max_dim, keep) = basis_size(count, n)?;
        Ok(BasisStorage {
            columns: Columns::zeroed(n, max_dim + LANES),
            max_dim,
            keep,
        })
    }
}

/// Zero output buffers of the accepted pairs, mapped ahead where a thread would be idle
/// (during a Rayleigh–Ritz look's dense eigen-decomposition: [`look`]): the Ritz
/// vectors (`n x tight`) and their row-major pencil form (`n x k`, [`to_pencil`]).
/// Their pages otherwise cost the accepting look about 20 ms on SCAPE (`k = 100`),
/// mapped by the thread that writes them.
struct Premapped {
    /// The buffers (allocated at the first [`Premapped::map`]) and how many of their
    /// leading values are mapped.
    vectors: Mutex<(Option<Columns>, usize)>,
    pencil: Mutex<(Option<Vec<f64>>, usize)>,
    shape: (usize, usize, usize),
}

impl Premapped {
    /// For `n` rows, `tight` Ritz vectors and `k` pencil columns.
    fn new(n: usize, tight: usize, k: usize) -> Premapped {
        Premapped {
            vectors: Mutex::new((None, 0)),
            pencil: Mutex::new((None, 0)),
            shape: (n, tight, k),
        }
    }

    /// Maps up to `budget` more values of the buffers (the Ritz vectors first), where a
    /// look of `m` columns leaves time for about `m^3 / 16` values: a page costs about as
    /// long to map as the decomposition takes for a few hundred thousand flops (SCAPE:
    /// 10 MB of vectors in 7-9 ms, against 6.5 ms for the look at 240 columns and 16 ms
    /// at 344). Mapping a whole buffer per look made SCAPE's first look wait 8 ms more,
    /// and on a large mesh would make it wait for the whole `n x k` buffer.
    fn map(&self, mut budget: usize) {
        let (n, tight, k) = self.shape;
        let mut vectors = self.vectors.lock().unwrap_or_else(|e| e.into_inner());
        let (buffer, done) = &mut *vectors;
        let buffer = buffer.get_or_insert_with(|| Columns::zeroed(n, tight));
        let end = done.saturating_add(budget).min(buffer.data.len());
        map_pages(&mut buffer.data[*done..end]);
        budget -= end - *done;
        *done = end;
        let mut pencil = self.pencil.lock().unwrap_or_else(|e| e.into_inner());
        let (buffer, done) = &mut *pencil;
        let buffer = buffer.get_or_insert_with(|| crate::linalg::pages::zeroed_huge(n * k));
        let end = done.saturating_add(budget).min(buffer.len());
        map_pages(&mut buffer[*done..end]);
        *done = end;
    }

    /// Zero `nrows x ncols` storage: the mapped one when it has that shape.
    fn vectors(&self, nrows: usize, ncols: usize) -> Columns {
        let mut slot = self.vectors.lock().unwrap_or_else(|e| e.into_inner());
        slot.1 = 0;
        match slot.0.take() {
            Some(c) if (c.nrows, c.ncols) == (nrows, ncols) => c,
            _ => Columns::zeroed(nrows, ncols),
        }
    }

    /// `len` zeros: the mapped pencil buffer when it has that length.
    fn pencil(&self, len: usize) -> Vec<f64> {
        let mut slot = self.pencil.lock().unwrap_or_else(|e| e.into_inner());
        slot.1 = 0;
        match slot.0.take() {
            Some(p) if p.len() == len => p,
            _ => crate::linalg::pages::zeroed_huge(len),
        }
    }
}

/// The basis size of the first Rayleigh–Ritz look: twice the wanted count (where the
/// classical restarted run looks first), a multiple of the block.
fn first_check(count: usize, max_dim: usize) -> usize {
    ((2 * count).div_ceil(LANES) * LANES).clamp(LANES, max_dim)
}

/// Columns to add before the next look when `missing` wanted pairs have not converged:
/// 2.5 columns per missing pair, at least one block. From the look at twice the count,
/// the meshes of [`FIRST_FILL`] needed 2.0-2.7; a look costs about as much as three
/// blocks at these sizes (the dense eigen-decomposition: 12 ms at `m = 240`, 35 ms at
/// 384, SCAPE), so overshooting by a block or two is cheaper than looking again
/// (2 columns per pair: SCAPE 384 solves with three looks; 2.5: 392 with two; both before
/// the margin converged only to [`MARGIN_TOLERANCE`]).
fn further_columns(missing: usize) -> usize {
    (5 * missing).div_ceil(2 * LANES).max(1) * LANES
}

/// A Rayleigh–Ritz step on the leading `m x m` of the Krylov–Schur matrix `h`: Ritz
/// values in ascending `lambda` (descending `theta` below the spectrum), their vectors
/// in the basis' coordinates, and their couplings to the pending block (`h[m.., ..m] u`, whose column norms are the Ritz residuals).
struct Ritz {
    theta: Vec<f64>,
    u: Mat<f64>,
    coupled: Mat<f64>,
}

impl Ritz {
    fn of(h: MatRef<'_, f64>, m: usize, shift: Shift) -> Result<Ritz> {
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
    fn converged(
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
    fn residuals(&self, pairs: std::ops::Range<usize>) -> Vec<f64> {
        pairs.map(|j| self.coupled.col(j).norm_l2()).collect()
    }

    /// The Ritz vectors `start .. start + len`, `basis u[:, start..start + len]`; a
    /// block of exactly [`LANES`] through the thin kernels, faster than faer's `matmul`
    /// on that shape ([`crate::linalg::thin`]; the last 8 of SCAPE's 100 on two threads:
    /// 8-13 ms with faer, 3.5-4.6 ms here).
    fn vectors(&self, basis: MatRef<'_, f64>, start: usize, len: usize) -> Mat<f64> {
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
    fn accepted(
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
        let formed = (tight + usize::from(tests::seam::DROP_LOWEST.get().is_some())).min(count);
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
    // A cancel at the last report counts too: the caller then caches nothing.
    tracker.finish("the eigen-solve")?;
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
    // Block Lanczos needs a basis of max(2 wanted, wanted + 4 blocks) vectors plus two
    // blocks, smaller than n; on a mesh that small a dense solve is exact and cheap.
    let dense = n <= (2 * wanted).max(wanted + 4 * BLOCK) + 3 * BLOCK;
    check_memory(n, k, wanted, dense)?;
    if dense {
        return dense_eigenpairs(l, mass, k, options);
    }
    let area: f64 = mass.iter().sum();
    // Below 0 at the spectrum's own scale: lambda_1 * area lies between about 2.5 (long
    // thin shapes) and 25 (a sphere), so sigma sits a few to 25 times below lambda_1:
    // near enough to converge the low end first, far enough to keep L - sigma M well
    // conditioned (the operator's accuracy is eps times its condition number).
    let below = Shift::below(-1.0 / area);
    // Inside: the middle of the wanted range by Weyl's law (lambda_j ~ 4 pi j / area).
    #[cfg(test)]
    let try_inside = tests::seam::INTERIOR
        .get()
        .unwrap_or(wanted >= INTERIOR_SHIFT_MIN_PAIRS);
    #[cfg(not(test))]
    let try_inside = wanted >= INTERIOR_SHIFT_MIN_PAIRS;
    let middle = 2.0 * std::f64::consts::PI * wanted as f64 / area;
    #[cfg(test)]
    let middle = tests::seam::SIGMA.get().unwrap_or(middle);
    let inside = try_inside.then(|| Shift::inside(middle));
    if !tracker.report(0.0) {
        return Err(cancelled());
    }
    let first = inside.unwrap_or(below);
    // The factorization is sequential: the other thread meanwhile maps the pages of the
    // basis the Lanczos run fills first.
    let (factored, storage) = rayon::join(
        || -> Result<(Analysis, Option<Factor>)> {
            let a = shifted(l, mass, first.sigma);
            let analysis = Analysis::new(a.as_ref(), "the eigen-solve")?;
            let factor = if first.interior() {
                analysis.factor_indefinite(a.val())
            } else {
                Some(factor_below(&analysis, a.val())?)
            };
            Ok((analysis, factor))
        },
        || new_storage(wanted, n),
    );
    let (analysis, factor) = factored?;
    let storage = storage?;
    let sqrt_mass: Vec<f64> = mass.iter().map(|m| m.sqrt()).collect();
    // Every run's solves, the interior shift's too when it hands over: the cost of the
    // solve, and where its progress stands.
    let spent = AtomicUsize::new(0);
    let run_below = |factor: Factor, storage: BasisStorage| {
        lanczos_pairs(
            l,
            mass,
            k,
            options,
            tracker,
            (&analysis, &factor, &sqrt_mass, below),
            (storage, &spent),
        )
    };
    let Some(shift) = inside else {
        let factor = factor.expect("below the spectrum a failed factorization is an error");
        return run_below(factor, storage);
    };
    // The basis is still unused when the indefinite factorization met a zero pivot.
    let unused = match factor {
        None => Some(storage),
        Some(f) => {
            // A few restarts at most: it needs none on the data sets' meshes, even in
            // the classical basis of twice the wanted count (SCAPE: 248 solves, against
            // 344 with restarts below the spectrum), and a shift that lands next to an
            // eigenvalue would otherwise spend many restarts before it hands over (the
            // sphere test below, 1e-6 from a cluster: 3 064 solves in all with the
            // default restarts, 776 with these two, 272 for the run below alone).
            let brief = EigenOptions {
                max_restarts: options.max_restarts.min(INTERIOR_SHIFT_MAX_RESTARTS),
                ..options.clone()
            };
            let run = lanczos_pairs(
                l,
                mass,
                k,
                &brief,
                tracker,
                (&analysis, &f, &sqrt_mass, shift),
                (storage, &spent),
            );
            match run {
                Ok(pairs) => return Ok(pairs),
                Err(e @ Error::Cancelled(_)) => return Err(e),
                // Where the interior shift does not deliver, the shift below the
                // spectrum does (slower, and never needs the indefinite factor).
                Err(_) => None,
            }
        }
    };
    let (factor, storage) = rayon::join(
        || factor_below(&analysis, shifted(l, mass, below.sigma).val()),
        || unused.map_or_else(|| new_storage(wanted, n), Ok),
    );
    run_below(factor?, storage?)
}

/// Pairs wanted (the `k` asked for and the margin) from which the solve first tries a
/// shift inside the spectrum ([`Shift::inside`]): its Lanczos run converges the same
/// pairs in fewer columns (SCAPE mesh000, 120 pairs: 288 instead of 376 in a block
/// Lanczos prototype), and the Gram–Schmidt cost falls with the square of the columns.
/// For few pairs the shift below the spectrum converges fast already.
const INTERIOR_SHIFT_MIN_PAIRS: usize = 48;

/// The most restarts the interior shift's run may take before it hands over.
const INTERIOR_SHIFT_MAX_RESTARTS: usize = 2;

/// The Cholesky factor of `L - sigma M` below the spectrum (positive definite).
fn factor_below(analysis: &Analysis, values: &[f64]) -> Result<Factor> {
    analysis
        .factor(values)
        .map_err(|e| Error::Numerical(format!("Cholesky factorization of L - sigma M failed: {e}")))
}

/// The basis storage of a main run, its first look's columns mapped.
fn new_storage(wanted: usize, n: usize) -> Result<BasisStorage> {
    let mut storage = BasisStorage::new(wanted, n)?;
    let first = first_check(wanted, storage.max_dim);
    storage.columns.map_columns(first);
    Ok(storage)
}

/// The shift-invert block Lanczos solve proper: the main run, the completeness search,
/// the checks.
fn lanczos_pairs(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    tracker: &Tracker<'_>,
    (analysis, factor, sqrt_mass, shift): (&Analysis, &Factor, &[f64], Shift),
    (storage, spent): (BasisStorage, &AtomicUsize),
) -> Result<Eigenpairs> {
    let n = mass.len();
    let sigma = shift.sigma;
    let scaled: Vec<f64> = sqrt_mass.iter().map(|m| m * shift.scale.sqrt()).collect();
    let scaled = &scaled[..];
    let wanted = (k + options.margin.max(k / 5)).min(n);
    let main_meter = SolveMeter {
        tracker,
        count: spent,
        start: 0.05,
        span: 0.8,
        expected: if shift.interior() {
            EXPECTED_SOLVES_PER_PAIR_INSIDE
        } else {
            EXPECTED_SOLVES_PER_PAIR
        } * wanted as f64,
    };
    let op = ShiftInvert {
        shift,
        analysis,
        factor,
        scaled_sqrt_mass: scaled,
        deflate: None,
        meter: &main_meter,
    };

    // Lanczos's tolerance is absolute; the wanted theta are about 1 / (4 pi k) of the top
    // (Weyl's law, lambda_k ~ 4 pi k / area), so ask that much tighter, with a factor 2;
    // but never below what the operator can resolve: applying it is accurate to about
    // eps * cond(L - sigma M), and asking for more makes Lanczos restart forever.
    //
    // Inside the spectrum the wanted |theta| are about 1 and more, so the relative
    // tolerance alone serves; the operator's norm is c / delta and its condition
    // number's (lambda_max - sigma) / delta, delta the distance from sigma to the
    // nearest eigenvalue, unknown beforehand: taken as a quarter of Weyl's mean spacing
    // (4 pi / area).
    let lambda_max = lambda_max_bound(l, mass);
    let (floor, main_tol) = if shift.interior() {
        let area: f64 = mass.iter().sum();
        let delta = std::f64::consts::PI / area;
        let floor = f64::EPSILON * (lambda_max - sigma) / delta * (shift.scale / delta) / 16.0;
        (floor, f64::INFINITY)
    } else {
        let floor = f64::EPSILON * (lambda_max - sigma) / -sigma / 16.0;
        let tol = options.tolerance / (8.0 * std::f64::consts::PI * wanted as f64 + 1.0);
        (floor, tol.max(floor))
    };
    // The accepted pairs in the pencil's terms: (theta, lambda, phi, worst residual).
    let checked: RefCell<Option<CheckedPairs>> = RefCell::new(None);
    let premapped = Premapped::new(n, k, k);
    // The inertia count's verdict on the accepted pairs (all `wanted` theta, verdict).
    let verdict: RefCell<Option<(Vec<f64>, bool)>> = RefCell::new(None);
    let confirm = |theta: &[f64], residuals: &[f64]| {
        let lambda: Vec<f64> = theta.iter().map(|&t| shift.lambda(t)).collect();
        // The bound is one number for all pairs (the norm of all the residuals together),
        // so the order of `theta` and the test seam's dropped pair do not matter to it.
        let errors = ritz_errors(theta, residuals, shift.scale);
        inertia_confirms(analysis, l, mass, (&lambda, &errors), k)
    };
    let (mut theta, y, residuals) = lanczos(
        &op,
        (wanted, k),
        (main_tol, options.tolerance / 8.0, floor),
        options,
        options.seed,
        (
            &|theta, y, _| {
                let out = crate::linalg::pages::zeroed_huge(n * theta.len());
                let (lambda, phi) =
                    to_pencil(theta, y, theta.len(), sqrt_mass, |t| shift.lambda(t), out);
                check_residuals(l, mass, &lambda, &phi, options.max_residual).is_ok()
            },
            &|theta, y, residuals| {
                // A pair the test seam drops was never seen here either, as in a real skip.
                #[cfg(test)]
                let seen = tests::seam::dropped(theta, y);
                #[cfg(test)]
                let (theta, y) = match &seen {
                    Some((t, m)) => (&t[..], m.as_ref()),
                    None => (theta, y),
                };
                // The pencil residuals of the k pairs the caller gets, as `finish` checks them
                // (kept, so that `finish` need not redo them when nothing changes after),
                // and meanwhile, on another thread, the inertia count (its factorization is
                // sequential; wasted only when the check fails).
                let ((lambda, phi, worst), confirmed) = rayon::join(
                    || {
                        let out = premapped.pencil(n * k);
                        let (lambda, phi) =
                            to_pencil(theta, y, k, sqrt_mass, |t| shift.lambda(t), out);
                        let worst = check_residuals(l, mass, &lambda, &phi, options.max_residual);
                        (lambda, phi, worst)
                    },
                    || confirm(theta, residuals),
                );
                *verdict.borrow_mut() = Some((theta.to_vec(), confirmed));
                match worst {
                    Ok(worst) => {
                        *checked.borrow_mut() = Some((theta[..k].to_vec(), lambda, phi, worst));
                        true
                    }
                    Err(_) => false,
                }
            },
        ),
        (storage, Some(&premapped)),
    )?;
    if theta.len() < k {
        return Err(Error::Numerical(format!(
            "the eigensolver converged {} of the {k} eigenpairs asked for within {} restarts",
            theta.len(),
            options.max_restarts
        )));
    }
    #[cfg(test)]
    let y = tests::seam::drop_pair(&mut theta, y);

    // Completeness: an inertia count confirms it in one factorization; where it cannot,
    // look for what the first run skipped, in the deflated operator.
    let confirmed = match verdict.take() {
        Some((seen, confirmed)) if seen == theta => confirmed,
        _ => confirm(&theta, &residuals),
    };
    if !confirmed && shift.interior() {
        // The deflated search below compares theta with the k-th as below the
        // spectrum; the caller hands over to that run instead.
        return Err(Error::Numerical(
            "the count did not confirm the pairs of the interior shift".into(),
        ));
    }
    // The margin's values (they have no vectors) beyond the pairs with vectors.
    let margin = theta.split_off(y.ncols().min(theta.len()));
    let kth = |theta: &[f64]| theta.iter().chain(&margin).nth(k - 1).copied();
    let mut recovered = 0;
    let probe_count = AtomicUsize::new(0);
    let probe_meter = SolveMeter {
        tracker,
        count: &probe_count,
        start: 0.85,
        span: 0.1,
        expected: 100.0,
    };
    // The rare path (the count disagreed): the vectors as a matrix that can grow.
    let mut deflated: Option<Mat<f64>> = None;
    if !confirmed && theta.len() < n {
        let mut ym = y.as_ref().to_owned();
        for round in 1..=3u64 {
            let probe = ShiftInvert {
                shift,
                analysis,
                factor,
                scaled_sqrt_mass: scaled,
                deflate: Some(ym.as_ref()),
                meter: &probe_meter,
            };
            let extra = 8.min(n - theta.len());
            // The deflated operator's top is about theta_k, not 1: scale the tolerance.
            let Some(kth) = kth(&theta) else { break };
            let tol = (options.tolerance * kth).max(floor);
            let (t2, y2, _) = lanczos(
                &probe,
                (extra, extra),
                (tol, options.tolerance, floor),
                options,
                options.seed ^ (0x5eed * round),
                // Only a missed pair matters here, and `finish` checks it.
                (&|_, _, _| true, &|_, _, _| true),
                (BasisStorage::new(extra, n)?, None),
            )?;
            let missed: Vec<usize> = (0..t2.len())
                .filter(|&i| t2[i] > kth * (1.0 + 1e-9))
                .collect();
            if missed.is_empty() {
                break;
            }
            recovered += missed.len();
            let mut merged = Mat::<f64>::zeros(n, ym.ncols() + missed.len());
            merged.subcols_mut(0, ym.ncols()).copy_from(&ym);
            for (c, &i) in missed.iter().enumerate() {
                merged.col_mut(ym.ncols() + c).copy_from(y2.as_ref().col(i));
                theta.push(t2[i]);
            }
            ym = merged;
            sort_descending(&mut theta, &mut ym);
        }
        deflated = Some(ym);
    }
    let y = match &deflated {
        Some(ym) => ym.as_ref(),
        None => y.as_ref(),
    };

    if theta.len() < k {
        return Err(Error::Numerical(format!(
            "the eigensolver lost {} of the {k} eigenpairs and could not recover them",
            k - theta.len()
        )));
    }
    let solves =
        main_meter.count.load(Ordering::Relaxed) + probe_meter.count.load(Ordering::Relaxed);
    let completeness = if confirmed {
        Completeness::InertiaCount
    } else {
        Completeness::DeflatedSearch
    };
    // Where the first k pairs are still the ones the main run's check accepted (a pair
    // recovered below them changes them), their pencil form and residuals are there.
    let accepted = checked
        .into_inner()
        .filter(|(accepted, ..)| accepted[..] == theta[..k])
        .map(|(_, lambda, phi, worst)| (lambda, phi, worst));
    finish(
        l,
        mass,
        k,
        options,
        &theta,
        y,
        (|t| shift.lambda(t), Some(shift.sigma)),
        (recovered, solves, completeness),
        accepted,
    )
}

/// Pairs that passed the residual check: theta, then lambda, the row-major
/// eigenvectors and the worst relative residual, as [`finish`] would compute them.
type CheckedPairs = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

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
fn inertia_confirms(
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
fn ritz_errors(theta: &[f64], residuals: &[f64], scale: f64) -> Vec<f64> {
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

/// Refuses, before any work, a solve whose largest buffers cannot be had: `k` close to
/// `n` on a large mesh (every pair of a 28k-vertex mesh takes the dense path's `n x n`
/// matrices, 19 GB) must give [`Error::TooLarge`] with the figure, not an allocation
/// failure inside faer. The estimate counts the dense path's matrix, eigenvectors and
/// workspace (`3 n^2` doubles) or the Lanczos basis (`max(2 wanted, wanted + 32) + 16`
/// columns of `n`), and the result (`2 n k`, column- and row-major); the factor, a
/// fraction of that on a mesh, is left out. The probe reserves that much address space
/// and frees it at once, touching no page: it fails where the allocations would (an
/// address-space limit, memory and swap too small to overcommit).
fn check_memory(n: usize, k: usize, wanted: usize, dense: bool) -> Result<()> {
    let columns = if dense {
        3 * n
    } else {
        (2 * wanted).max(wanted + 4 * BLOCK) + 2 * BLOCK
    };
    let doubles = (n as u128) * (columns as u128 + 2 * k as u128);
    let bytes = 8 * doubles;
    let fits = usize::try_from(bytes)
        .ok()
        .is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok());
    if fits {
        return Ok(());
    }
    let path = if dense {
        "a dense eigendecomposition"
    } else {
        "a Lanczos basis"
    };
    Err(Error::TooLarge(format!(
        "k = {k} eigenpairs of a {n}-vertex mesh need about {:.1} GB ({path} and the \
         result), which cannot be allocated; ask for fewer pairs",
        bytes as f64 / 1e9
    )))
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
    finish(
        l,
        mass,
        k,
        options,
        &theta,
        y.as_ref(),
        (|t: f64| -t, None),
        (0, 0, Completeness::Dense),
        None,
    )
}

/// Turns `k` transformed pairs (in ascending lambda, columns of `y` in `M^1/2` form) into
/// checked eigenpairs of the pencil; `accepted` is that conversion and check when the
/// caller already has them for exactly these pairs.
#[allow(clippy::too_many_arguments)]
fn finish(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    theta: &[f64],
    y: MatRef<'_, f64>,
    (lambda_of, shift): (impl Fn(f64) -> f64, Option<f64>),
    (recovered, solves, completeness): (usize, usize, Completeness),
    accepted: Option<(Vec<f64>, Vec<f64>, f64)>,
) -> Result<Eigenpairs> {
    let n = mass.len();
    let (eigenvalues, eigenvectors, max_residual) = match accepted {
        Some(pairs) => pairs,
        None => {
            let sqrt_mass: Vec<f64> = mass.iter().map(|m| m.sqrt()).collect();
            let out = crate::linalg::pages::zeroed_huge(mass.len() * k);
            let (eigenvalues, eigenvectors) = to_pencil(theta, y, k, &sqrt_mass, lambda_of, out);
            let max_residual =
                check_residuals(l, mass, &eigenvalues, &eigenvectors, options.max_residual)?;
            (eigenvalues, eigenvectors, max_residual)
        }
    };
    Ok(Eigenpairs {
        eigenvalues,
        eigenvectors,
        n,
        max_residual,
        recovered,
        solves,
        completeness,
        shift,
    })
}

/// The first `k` transformed pairs back in the pencil's terms: `lambda = lambda_of(theta)`
/// (clipped at 0), `phi = M^-1/2 y` as an `n x k` row-major matrix written into
/// `eigenvectors` (`n k` long, each entry overwritten), each column signed
/// so that its largest-magnitude entry is positive (results then do not flip between
/// runs or thread counts).
fn to_pencil(
    theta: &[f64],
    y: MatRef<'_, f64>,
    k: usize,
    sqrt_mass: &[f64],
    lambda_of: impl Fn(f64) -> f64,
    mut eigenvectors: Vec<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let n = sqrt_mass.len();
    assert_eq!(
        eigenvectors.len(),
        n * k,
        "to_pencil: output of the wrong size"
    );
    let eigenvalues: Vec<f64> = theta[..k].iter().map(|&t| lambda_of(t).max(0.0)).collect();
    let signs: Vec<f64> = (0..k)
        .map(|c| {
            let col = y.col(c);
            let mut pivot = 0;
            for i in 0..n {
                if col[i].abs() > col[pivot].abs() {
                    pivot = i;
                }
            }
            if col[pivot] < 0.0 {
                -1.0
            } else {
                1.0
            }
        })
        .collect();
    // Transposed in tiles of rows, so the row-major writes of a tile stay in cache
    // (column by column, each write was a cache line of its own).
    const TILE: usize = 64;
    eigenvectors
        .par_chunks_mut(TILE * k)
        .enumerate()
        .for_each(|(t, out)| {
            let r0 = t * TILE;
            let rows = out.len() / k;
            for (c, &sign) in signs.iter().enumerate() {
                let col = &column_slice(y.col(c))[r0..r0 + rows];
                for (i, &x) in col.iter().enumerate() {
                    out[i * k + c] = sign * x / sqrt_mass[r0 + i];
                }
            }
        });
    (eigenvalues, eigenvectors)
}

fn sort_descending(theta: &mut Vec<f64>, y: &mut Mat<f64>) {
    if theta.windows(2).all(|w| w[0] >= w[1]) {
        return;
    }
    let mut order: Vec<usize> = (0..theta.len()).collect();
    order.sort_by(|&a, &b| theta[b].total_cmp(&theta[a]));
    let sorted_theta: Vec<f64> = order.iter().map(|&i| theta[i]).collect();
    let sorted_y = Mat::from_fn(y.nrows(), order.len(), |r, c| y[(r, order[c])]);
    *theta = sorted_theta;
    *y = sorted_y;
}

/// Rows per parallel task of [`check_residuals`].
const RESIDUAL_ROWS: usize = 1024;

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
    use crate::Mesh;

    /// A seam for the completeness tests: drops one pair from the main run's result, as
    /// if the block Lanczos run had skipped it.
    pub(super) mod seam {
        use super::super::Columns;
        use faer::{Mat, MatRef};
        use std::cell::Cell;

        thread_local! {
            /// The index, counted from the lowest eigenvalue, of the pair to drop.
            pub static DROP_LOWEST: Cell<Option<usize>> = const { Cell::new(None) };
            /// Replaces `super::super::BASIS_BYTES`, the budget of the larger first fill.
            pub static BASIS_BYTES: Cell<Option<usize>> = const { Cell::new(None) };
            /// Replaces `super::super::FIRST_FILL`.
            pub static FIRST_FILL: Cell<Option<f64>> = const { Cell::new(None) };
            /// Whether to try the interior shift first, whatever the pair count.
            pub static INTERIOR: Cell<Option<bool>> = const { Cell::new(None) };
            /// Replaces the interior shift's `sigma`.
            pub static SIGMA: Cell<Option<f64>> = const { Cell::new(None) };
        }

        pub fn drop_pair(theta: &mut Vec<f64>, y: Columns) -> Columns {
            match dropped(theta, y.as_ref()) {
                Some((t, m)) => {
                    *theta = t;
                    Columns::of(m.as_ref())
                }
                None => y,
            }
        }

        /// The pairs without the dropped one, when one is to be dropped.
        pub fn dropped(theta: &[f64], y: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>)> {
            let i = DROP_LOWEST.get()?;
            // ascending lambda: the lowest eigenvalue comes first. `theta` may hold more
            // pairs (the margin) than `y` has vectors.
            let kept = |len: usize| (0..len).filter(|&c| c != i).collect::<Vec<usize>>();
            let (kept_theta, kept_y) = (kept(theta.len()), kept(y.ncols()));
            Some((
                kept_theta.iter().map(|&c| theta[c]).collect(),
                Mat::from_fn(y.nrows(), kept_y.len(), |r, c| y[(r, kept_y[c])]),
            ))
        }
    }

    /// [`smallest_eigenpairs`] with the interior shift tried first or not (and at
    /// `sigma`, when given), the seams reset after.
    fn solve_with(
        (l, mass): (&SparseColMat<usize, f64>, &[f64]),
        k: usize,
        options: &EigenOptions,
        (interior, sigma): (bool, Option<f64>),
    ) -> Result<Eigenpairs> {
        seam::INTERIOR.set(Some(interior));
        seam::SIGMA.set(sigma);
        let pairs = smallest_eigenpairs(l, mass, k, options);
        seam::SIGMA.set(None);
        seam::INTERIOR.set(None);
        pairs
    }

    /// The sphere's `k = 64` pairs, densely: the reference of the interior-shift tests.
    fn sphere_reference() -> (SparseColMat<usize, f64>, Vec<f64>, Eigenpairs) {
        let (l, mass) = sphere_operators();
        let dense = dense_eigenpairs(&l, &mass, 64, &EigenOptions::default()).unwrap();
        (l, mass, dense)
    }

    /// `pairs` has the reference's eigenvalues, to 1e-9 relative, and residuals within
    /// the limit.
    fn assert_matches(pairs: &Eigenpairs, reference: &Eigenpairs, what: &str) {
        assert!(
            pairs.max_residual <= EigenOptions::default().max_residual,
            "{what}"
        );
        for (a, b) in pairs.eigenvalues.iter().zip(&reference.eigenvalues) {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{what}: {a} against {b}"
            );
        }
    }

    /// The cotangent stiffness and lumped mass of an icosphere (642 vertices, large
    /// enough for the Lanczos path).
    fn sphere_operators() -> (SparseColMat<usize, f64>, Vec<f64>) {
        let (p, t) = crate::shapes::icosphere(3);
        let mesh = Mesh::new(&p, &t).unwrap();
        let ops = mesh.operators();
        (ops.stiffness.clone(), ops.mass.clone())
    }

    /// A pair the main run skipped, inside a degenerate cluster: the inertia count sees
    /// the hole, the deflated search fills it, and the result is the full solve's.
    #[test]
    fn a_pair_skipped_by_the_main_run_is_detected_and_recovered() {
        let (l, mass) = sphere_operators();
        let options = EigenOptions::default();
        let full = smallest_eigenpairs(&l, &mass, 30, &options).unwrap();
        assert_eq!(full.recovered, 0);
        // Index 5 is in the l = 2 cluster (indices 4..=8 hold 6 = 2 (2 + 1)).
        seam::DROP_LOWEST.set(Some(5));
        let patched = smallest_eigenpairs(&l, &mass, 30, &options);
        seam::DROP_LOWEST.set(None);
        let patched = patched.unwrap();
        assert_eq!(patched.recovered, 1);
        // The interior shift's run sees the same hole; it does not search, it hands
        // over to the run below the spectrum, which does.
        assert!(full.shift.unwrap() > 0.0, "{:?}", full.shift);
        assert!(patched.shift.unwrap() < 0.0, "{:?}", patched.shift);
        assert_eq!(full.completeness, Completeness::InertiaCount);
        assert_eq!(patched.completeness, Completeness::DeflatedSearch);
        for (a, b) in full.eigenvalues.iter().zip(&patched.eigenvalues) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
        }
        assert!(patched.max_residual <= options.max_residual);
    }

    /// A residual limit no pair can meet: every look's checks fail (the cheap one on
    /// the last pairs first), the floor is cut three times, and the call returns
    /// `Error::Numerical` naming a pair, in bounded time; with too few restarts allowed,
    /// the error says so. (A Lanczos `tolerance` below reach is no such case: the
    /// accuracy floor caps it, and the run converges to the floor.)
    #[test]
    fn an_unreachable_residual_is_a_numerical_error_not_a_hang() {
        let (l, mass) = sphere_operators();
        let strict = EigenOptions {
            max_residual: 1e-30,
            ..EigenOptions::default()
        };
        let started = std::time::Instant::now();
        let message = smallest_eigenpairs(&l, &mass, 30, &strict)
            .unwrap_err()
            .to_string();
        assert!(message.contains("did not converge"), "{message}");
        assert!(started.elapsed().as_secs() < 30);
        // In the classical basis (twice the 50 wanted pairs) the sphere's k = 30 needs
        // more than one fill, at either shift: with no restart allowed, the run stops
        // and says why.
        let impatient = EigenOptions {
            max_restarts: 0,
            ..EigenOptions::default()
        };
        seam::BASIS_BYTES.set(Some(0));
        let message = solve_with((&l, &mass), 30, &impatient, (false, None))
            .unwrap_err()
            .to_string();
        seam::BASIS_BYTES.set(None);
        assert!(message.contains("restarts"), "{message}");
    }

    /// The shift inside the wanted range (negative and positive `theta`, the wanted
    /// pairs at both ends of the operator's spectrum) and the shift below it give the
    /// dense solve's eigenvalues, clusters complete (the sphere's l = 0..=7 hold the
    /// first 64), with residuals within the limit, and the count confirms both.
    #[test]
    fn the_interior_and_the_lower_shift_agree_with_the_dense_solve() {
        let (l, mass, dense) = sphere_reference();
        let options = EigenOptions::default();
        for (interior, expected) in [(true, 1.0), (false, -1.0)] {
            let pairs = solve_with((&l, &mass), 64, &options, (interior, None)).unwrap();
            assert_eq!(pairs.shift.unwrap().signum(), expected, "{:?}", pairs.shift);
            assert_eq!(pairs.completeness, Completeness::InertiaCount);
            assert_eq!(pairs.recovered, 0);
            assert_matches(&pairs, &dense, &format!("interior {interior}"));
        }
    }

    /// An interior shift on an eigenvalue (the sphere's l = 3 cluster, to rounding) or
    /// next to it makes `L - sigma M` singular or nearly so: the answer is still the
    /// dense solve's, from the interior run where its checks pass, else from the run
    /// below the spectrum, and the interior run's failed attempt costs at most a few
    /// times the run below (its restarts are capped); its solves are counted.
    #[test]
    fn an_interior_shift_on_an_eigenvalue_still_gives_the_right_pairs() {
        let (l, mass, dense) = sphere_reference();
        let options = EigenOptions::default();
        let below = solve_with((&l, &mass), 64, &options, (false, None))
            .unwrap()
            .solves;
        let on = dense.eigenvalues[10];
        for sigma in [
            on,
            on * (1.0 + 1e-12),
            on * (1.0 + 1e-6),
            dense.eigenvalues[63],
        ] {
            let pairs = solve_with((&l, &mass), 64, &options, (true, Some(sigma))).unwrap();
            assert!(
                pairs.solves <= 4 * below,
                "sigma {sigma}: {} solves",
                pairs.solves
            );
            if pairs.shift.unwrap() < 0.0 {
                assert!(
                    pairs.solves > below,
                    "the failed attempt's solves are counted"
                );
            }
            assert_matches(&pairs, &dense, &format!("sigma {sigma}"));
        }
    }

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

    /// The two ways through the main run agree: a large first fill, which ends at an
    /// early Rayleigh–Ritz look before the basis is full, and the classical basis of
    /// twice the wanted count, which must restart (its memory budget set to nothing).
    #[test]
    fn the_restarted_run_and_the_larger_first_fill_agree() {
        let (p, t) = crate::shapes::articulated_tube([0.3, -0.5, 0.8], 60, 24);
        let mesh = Mesh::new(&p, &t).unwrap();
        let ops = mesh.operators();
        let (l, mass) = (ops.stiffness.clone(), ops.mass.clone());
        // 20 + 20 wanted: a first fill of 6 x 40 = 240 columns, or the classical 80.
        let k = 20;
        let options = EigenOptions::default();
        seam::FIRST_FILL.set(Some(6.0));
        let roomy = smallest_eigenpairs(&l, &mass, k, &options);
        seam::FIRST_FILL.set(None);
        seam::BASIS_BYTES.set(Some(0));
        let restarted = smallest_eigenpairs(&l, &mass, k, &options);
        seam::BASIS_BYTES.set(None);
        let (roomy, restarted) = (roomy.unwrap(), restarted.unwrap());
        assert!(
            roomy.solves < 240,
            "an early look ends the run: {} solves",
            roomy.solves
        );
        assert!(
            restarted.solves > 80,
            "the classical basis restarts: {} solves",
            restarted.solves
        );
        assert_eq!(roomy.completeness, Completeness::InertiaCount);
        assert_eq!(restarted.completeness, Completeness::InertiaCount);
        for (a, b) in roomy.eigenvalues.iter().zip(&restarted.eigenvalues) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} against {b}");
        }
        assert!(roomy.max_residual <= options.max_residual);
        assert!(restarted.max_residual <= options.max_residual);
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

    /// Cholesky QR: orthonormal, `w = q r` with `r` upper triangular, for a well
    /// conditioned block, a moderately ill-conditioned one (1e4, still Cholesky QR) and one
    /// too close to rank deficient for it (1e12: Householder QR), over more than one
    /// row block.
    #[test]
    fn thin_qr_is_orthonormal_and_reproduces_the_block() {
        let mut rng = Rng(11);
        let n = ROW_BLOCK + 952;
        for decay in [1.0, 1e-4, 1e-12f64] {
            let last = (LANES - 1) as f64;
            let w = Mat::from_fn(n, LANES, |_, c| rng.next() * decay.powf(c as f64 / last));
            let mut rows = to_rows(w.as_ref());
            let r = thin_qr_rows(&mut rows);
            let mut q = Mat::<f64>::zeros(n, LANES);
            from_rows(&rows, q.as_mut());
            let gram = q.transpose() * &q;
            let off = (&gram - Mat::<f64>::identity(LANES, LANES)).norm_max();
            assert!(off <= 1e-13, "decay {decay}: |q^T q - I| = {off:e}");
            let err = (&q * &r - &w).norm_max() / w.norm_max();
            assert!(err <= 1e-13, "decay {decay}: |q r - w| / |w| = {err:e}");
            for i in 0..LANES {
                for j in 0..i {
                    assert_eq!(r[(i, j)], 0.0, "r below its diagonal at ({i}, {j})");
                }
            }
        }
    }

    /// One Gram–Schmidt pass: `x_in = basis coeffs + x_out` to rounding, `x_out`
    /// orthogonal to the basis to rounding, and the columns whose true coefficients are
    /// below rounding level in every lane skipped (left out of `coeffs`), over more than
    /// one row block.
    #[test]
    fn project_out_rows_keeps_the_decomposition_and_skips_rounding_level_columns() {
        let mut rng = Rng(5);
        let (n, m, significant) = (ROW_BLOCK + 300, 20, 12);
        let q = Mat::from_fn(n, m, |_, _| rng.next()).qr().compute_thin_Q();
        let mut z = Mat::from_fn(n, LANES, |_, _| rng.next());
        for _ in 0..2 {
            let c = q.transpose() * &z;
            z -= &q * &c;
        }
        let c_true = Mat::from_fn(m, LANES, |j, l| {
            if j < significant {
                (j + l) as f64 * 0.25 - 1.0
            } else {
                1e-18 * (l + 1) as f64
            }
        });
        let x_in = &z + &q * &c_true;
        let mut rows = to_rows(x_in.as_ref());
        let mut coeffs = Mat::<f64>::zeros(m, LANES);
        project_out_rows(q.as_ref(), &mut rows, coeffs.as_mut());
        for j in 0..m {
            for l in 0..LANES {
                if j < significant {
                    let err = (coeffs[(j, l)] - c_true[(j, l)]).abs();
                    assert!(err <= 1e-12, "coefficient ({j}, {l}) off by {err:e}");
                } else {
                    assert_eq!(coeffs[(j, l)], 0.0, "column {j} should have been skipped");
                }
            }
        }
        let mut x_out = Mat::<f64>::zeros(n, LANES);
        from_rows(&rows, x_out.as_mut());
        let scale = x_in.norm_max();
        let orth = (q.transpose() * &x_out).norm_max() / scale;
        assert!(orth <= 1e-13, "|basis^T x_out| = {orth:e}");
        let rebuilt = (&(&q * &coeffs + &x_out) - &x_in).norm_max() / scale;
        assert!(
            rebuilt <= 1e-13,
            "|basis coeffs + x_out - x_in| = {rebuilt:e}"
        );
    }

    /// The plain norms must agree with faer's careful one, for blocks of every length
    /// around a few row counts (an empty block included).
    /// Mapping pages ahead writes nothing but zeros, stops at the storage's end, and the
    /// buffers mapped ahead are handed out only in the shape asked for (else fresh zeros
    /// of that shape), each once.
    #[test]
    fn premapped_storage_is_zero_and_of_the_shape_asked_for() {
        let (n, tight, k) = (1000, 5, 4);
        let mut c = Columns::zeroed(n, tight);
        c.map_columns(tight + 3);
        assert!(c.data.iter().all(|&x| x == 0.0));
        assert_eq!((c.as_ref().nrows(), c.as_ref().ncols()), (n, tight));

        let p = Premapped::new(n, tight, k);
        p.map(3000);
        assert_eq!(p.vectors.lock().unwrap().1, 3000);
        assert_eq!(p.pencil.lock().unwrap().1, 0);
        p.map(4000);
        assert_eq!(p.vectors.lock().unwrap().1, n * tight);
        assert_eq!(p.pencil.lock().unwrap().1, 2000);
        p.map(usize::MAX / 2);
        assert_eq!(p.pencil.lock().unwrap().1, n * k);
        let other = p.vectors(n, tight + 1);
        assert_eq!((other.nrows, other.ncols), (n, tight + 1));
        // The mismatch dropped the mapped buffer: the next request gets fresh zeros.
        let again = p.vectors(n, tight);
        assert_eq!((again.nrows, again.ncols), (n, tight));
        assert!(again.data.iter().all(|&x| x == 0.0));
        let pencil = p.pencil(n * k);
        assert_eq!(pencil.len(), n * k);
        assert!(pencil.iter().all(|&x| x == 0.0));
        assert!(p.pencil.lock().unwrap().0.is_none());
        assert_eq!(p.pencil(7).len(), 7);
    }

    /// Rows written into a column-major block come back as they were, across several
    /// parallel row blocks and a short last one.
    #[test]
    fn from_rows_writes_every_row_across_row_blocks() {
        let n = 2 * ROW_BLOCK + 37;
        let rows: Vec<Row> = (0..n)
            .map(|i| std::array::from_fn(|l| (i * LANES + l) as f64))
            .collect();
        let mut block = Mat::<f64>::zeros(n, LANES);
        from_rows(&rows, block.as_mut());
        for i in 0..n {
            for l in 0..LANES {
                assert_eq!(block[(i, l)], (i * LANES + l) as f64, "row {i}, lane {l}");
            }
        }
        assert_eq!(to_rows(block.as_ref()), rows);
    }

    #[test]
    fn row_norms_agree_with_faer() {
        let mut rng = Rng(7);
        for n in [0, 1, 7, 8, 9, 15, 16, 17, 1000, 12_501] {
            let m = Mat::from_fn(n, LANES, |_, _| rng.next());
            let ours = row_norms(&to_rows(m.as_ref()));
            for (c, ours) in ours.iter().enumerate() {
                let faers = m.col(c).norm_l2();
                assert!(
                    (ours - faers).abs() <= 1e-14 * faers.max(1.0),
                    "n = {n}, column {c}: {ours} vs {faers}"
                );
            }
        }
    }
}
