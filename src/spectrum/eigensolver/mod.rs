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
//! through our thin kernels (`linalg::thin`: 1.2x on the whole solve, SCAPE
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

mod blocks;
mod checks;
mod finish;
mod lanczos;
mod ritz;
mod run;
mod shift;
mod storage;
#[cfg(test)]
mod testing;

use blocks::*;
use checks::*;
use finish::*;
use lanczos::*;
use ritz::*;
use run::*;
use shift::*;
use storage::*;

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
    /// The `k` eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// Row-major `n x k`: row `i` holds `phi_0(i) .. phi_{k-1}(i)`.
    pub eigenvectors: Vec<f64>,
    /// The number of vertices (rows of `eigenvectors`).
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
    let try_inside = testing::seam::INTERIOR
        .get()
        .unwrap_or(wanted >= INTERIOR_SHIFT_MIN_PAIRS);
    #[cfg(not(test))]
    let try_inside = wanted >= INTERIOR_SHIFT_MIN_PAIRS;
    let middle = 2.0 * std::f64::consts::PI * wanted as f64 / area;
    #[cfg(test)]
    let middle = testing::seam::SIGMA.get().unwrap_or(middle);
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

#[cfg(test)]
mod tests {
    use super::testing::{seam, sphere_operators};
    use super::*;
    use crate::Mesh;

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
}
