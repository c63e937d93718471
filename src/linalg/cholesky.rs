//! Simplicial sparse Cholesky (`A = L L^T`, faer's numeric factorization, AMD ordering)
//! with our own blocked triangular solves, shared by the heat method and the
//! eigensolver; for a symmetric indefinite `A`, the same solves on `A = L S L^T`
//! (`S` a diagonal of signs, from `L D L^T`), and the inertia count.
//!
//! Why our own solves: they are bound by streaming the factor from memory, so one pass
//! over it should serve many right-hand sides. Here a block of `W` right-hand sides is
//! stored vertex-major (`[f64; W]` per vertex, in the factor's order), so each factor
//! entry costs one contiguous, vectorized update of `W` lanes (faer's simplicial solve
//! takes 4 strided columns per pass). Measured per field, one thread, SCAPE 12.5k /
//! TOSCA david0 52k: 4 lanes 0.45 / 4.6 ms, 8 lanes 0.33 / 2.9 ms, 16 lanes 0.29 /
//! 2.0 ms (plain loops then; compiled for the vector unit with fused multiply-adds and
//! interleaved partial sums since, see `BlockSolve`: a single heat-method source on
//! SCAPE went from 2.0-2.2 to 1.2 ms). Each lane's arithmetic is independent of `W` and
//! of the other lanes, so the bits of a solution do not depend on how right-hand sides
//! are grouped.
//!
//! One [`Analysis`] (symbolic structure, 32-bit indices) can serve several numeric
//! factors of matrices with the same pattern ([`Analysis::factor`]).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::traits::pulp::{Arch, Simd, WithSimd};
use faer::{Par, Side};

use crate::error::{Error, Result};

/// The symbolic analysis of a symmetric pattern: the input pattern (32-bit), the fill
/// reducing permutation and the structure of the simplicial factor.
pub struct Analysis {
    n: usize,
    /// The input matrix's pattern with 32-bit indices (a third less memory traffic).
    pattern: SymbolicSparseColMat<u32>,
    symbolic: SymbolicCholesky<u32>,
    /// Input vertex -> position in the factor's order.
    to_factor: Vec<u32>,
    /// Structure of the factor, CSC, diagonal first in each column.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
}

/// The inertia of a symmetric matrix `A`, from its `L D L^T` factorization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// How many eigenvalues of `A` are negative (the negative pivots).
    pub negative: usize,
    /// A bound on `||S E S||_2`, `E` the backward error of the factorization (the count
    /// is exact for `A + E`) and `S = diag(scale)`: `|E| <= gamma_c |L| |D| |L^T|` entry
    /// by entry, `c` the longest column of `L`, `gamma_c = c eps / (1 - c eps)` (Higham,
    /// *Accuracy and Stability of Numerical Algorithms*, Theorem 10.3 as it carries over
    /// to `L D L^T`), and the 2-norm of the nonnegative symmetric `S |L||D||L^T| S` is
    /// at most its largest row sum, computed exactly. The count is that of `A` itself
    /// when no eigenvalue of `S A S` is within `rounding` of zero (Weyl's inequality;
    /// `S A S` and `A` have the same inertia, Sylvester). With `S = M^-1/2` and
    /// `A = L - tau M`, `S A S` is `M^-1/2 L M^-1/2 - tau`: its eigenvalues are the
    /// pencil's distances to `tau`.
    pub rounding: f64,
}

/// The numeric values of one factor, in its [`Analysis`]'s structure: `A = L L^T`, or,
/// for a symmetric indefinite `A` ([`Analysis::factor_indefinite`]), `A = L S L^T` with
/// `S` a diagonal of signs.
pub struct Factor {
    values: Vec<f64>,
    /// `S`'s diagonal (each `1.0` or `-1.0`), in the factor's order; `None`: `L L^T`.
    signs: Option<Vec<f64>>,
}

impl Analysis {
    /// Analyses the pattern of `a` (square, both triangles or the lower one stored;
    /// `what` names the caller in error messages).
    pub fn new(a: SparseColMatRef<'_, usize, f64>, what: &str) -> Result<Analysis> {
        let n = a.ncols();
        let narrow = |x: &[usize]| -> Result<Vec<u32>> {
            x.iter()
                .map(|&i| u32::try_from(i))
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| Error::TooLarge(format!("{what}: the matrix has over 2^32 entries")))
        };
        let wide = a.symbolic();
        let pattern = SymbolicSparseColMat::new_checked(
            n,
            n,
            narrow(wide.col_ptr())?,
            None,
            narrow(wide.row_idx())?,
        );
        // Simplicial: the solves here need its plain CSC factor. The supernodal one
        // would factor faster on very large meshes, but on meshes of 10k-50k vertices
        // faer picks simplicial by itself.
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Lower,
            Default::default(),
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
                ..Default::default()
            },
        )
        .map_err(|e| Error::Numerical(format!("{what}: symbolic analysis failed: {e:?}")))?;
        let SymbolicCholeskyRaw::Simplicial(simplicial) = symbolic.raw() else {
            return Err(Error::Numerical(format!(
                "{what}: faer returned a supernodal factor structure"
            )));
        };
        let col_ptr = simplicial.col_ptr().to_vec();
        let row_idx = simplicial.row_idx().to_vec();
        // The solves rely on the diagonal leading each column.
        if !(0..n).all(|j| {
            let start = col_ptr[j] as usize;
            start < col_ptr[j + 1] as usize && row_idx[start] as usize == j
        }) {
            return Err(Error::Numerical(format!(
                "{what}: unexpected Cholesky factor layout"
            )));
        }
        let to_factor: Vec<u32> = match symbolic.perm() {
            Some(perm) => perm.arrays().1.to_vec(),
            None => (0..n as u32).collect(),
        };
        Ok(Analysis {
            n,
            pattern,
            symbolic,
            to_factor,
            col_ptr,
            row_idx,
        })
    }

    /// The order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Column pointers of the analysed (input) pattern, 32-bit.
    pub fn input_col_ptr(&self) -> &[u32] {
        self.pattern.col_ptr()
    }

    /// Row indices of the analysed (input) pattern, 32-bit.
    pub fn input_row_idx(&self) -> &[u32] {
        self.pattern.row_idx()
    }

    /// Input vertex -> its row in the factor's order (where its right-hand side goes).
    pub fn to_factor(&self) -> &[u32] {
        &self.to_factor
    }

    /// Stored entries of one numeric factor (8 bytes each, plus 4 of structure).
    pub fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The numeric factor of the matrix with the analysed pattern and `values` (in the
    /// input's storage order), on this thread. The error is faer's, as text.
    pub fn factor(&self, values: &[f64]) -> std::result::Result<Factor, String> {
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        let mut out = crate::linalg::pages::zeroed_huge(self.symbolic.len_val());
        let mut mem = MemBuffer::new(
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        );
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut out,
                a,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| format!("{e:?}"))?;
        Ok(Factor {
            values: out,
            signs: None,
        })
    }

    /// The factor `A = L S L^T` of the symmetric, possibly indefinite, matrix with the
    /// analysed pattern and `values`: faer's `L D L^T` without pivoting, each column of
    /// its unit `L` scaled by `|d_j|^1/2` and `S = sign(D)`, so that
    /// [`Analysis::solve_block`] serves it with the Cholesky passes and one sign per row
    /// between them. Without pivoting there is no bound on the growth of the factor's
    /// entries: the caller must check what the solves give (the eigensolver checks
    /// every returned pair's residual). `None` when a pivot is zero or not finite.
    pub fn factor_indefinite(&self, values: &[f64]) -> Option<Factor> {
        let mut out = self.ldlt(values)?;
        let mut signs = vec![1.0; self.n];
        let cp = &self.col_ptr;
        for (j, sign) in signs.iter_mut().enumerate() {
            let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
            let d = out[start];
            if !d.is_finite() || d == 0.0 {
                return None;
            }
            *sign = d.signum();
            let root = d.abs().sqrt();
            out[start] = root;
            for v in &mut out[start + 1..end] {
                *v *= root;
            }
        }
        Some(Factor {
            values: out,
            signs: Some(signs),
        })
    }

    /// faer's `L D L^T` without pivoting, `D` first in each column; `None` when faer
    /// refuses.
    fn ldlt(&self, values: &[f64]) -> Option<Vec<f64>> {
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        let mut out = crate::linalg::pages::zeroed_huge(self.symbolic.len_val());
        let mut mem = MemBuffer::new(
            self.symbolic
                .factorize_numeric_ldlt_scratch::<f64>(Par::Seq, Default::default()),
        );
        self.symbolic
            .factorize_numeric_ldlt::<f64>(
                &mut out,
                a,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .ok()?;
        Some(out)
    }

    /// The inertia of the symmetric, possibly indefinite, matrix with the analysed
    /// pattern and `values`: its negative eigenvalues are the negative pivots of its
    /// `L D L^T` factorization (Sylvester's law of inertia), here in the analysed order
    /// without pivoting. `None` when a pivot is zero or not finite: without pivoting
    /// the count is then not to be trusted, and the caller must find out another way.
    /// `scale` (positive, one per vertex, in the input's order) is the `S` of the
    /// rounding bound ([`Inertia::rounding`]); all ones for the plain 2-norm.
    pub fn inertia(&self, values: &[f64], scale: &[f64]) -> Option<Inertia> {
        assert_eq!(scale.len(), self.n, "one scale entry per row");
        let out = self.ldlt(values)?;
        // The simplicial L D L^T keeps D where L L^T keeps the diagonal, first in each
        // column, and the unit lower triangle of L below it.
        let (cp, ri) = (&self.col_ptr, &self.row_idx);
        // The scale in the factor's order.
        let mut t = vec![0.0; self.n];
        for (i, &f) in self.to_factor.iter().enumerate() {
            t[f as usize] = scale[i];
        }
        let mut negative = 0;
        // S |L| |D| |L^T| S 1, the row sums of the scaled bound on the backward error,
        // with the unit diagonal of L: y = |L^T| t, y <- |D| y, w = |L| y, w <- S w.
        let mut y = vec![0.0; self.n];
        let mut longest = 0;
        for j in 0..self.n {
            let (start, end) = (cp[j] as usize, cp[j + 1] as usize);
            let d = out[start];
            if !d.is_finite() || d == 0.0 {
                return None;
            }
            negative += usize::from(d < 0.0);
            let below: f64 = (start + 1..end)
                .map(|p| out[p].abs() * t[ri[p] as usize])
                .sum();
            y[j] = d.abs() * (t[j] + below);
            longest = longest.max(end - start);
        }
        let mut w = y.clone();
        for j in 0..self.n {
            for p in cp[j] as usize + 1..cp[j + 1] as usize {
                w[ri[p] as usize] += out[p].abs() * y[j];
            }
        }
        let row_sum = w.iter().zip(&t).map(|(w, t)| w * t).fold(0.0, f64::max);
        let gamma = longest as f64 * f64::EPSILON / (1.0 - longest as f64 * f64::EPSILON);
        let rounding = gamma * row_sum;
        rounding
            .is_finite()
            .then_some(Inertia { negative, rounding })
    }

    /// `x <- A^-1 x` for `W` right-hand sides at once, `A = L L^T` (or `L S L^T`), `x` in
    /// the factor's order (`x.len() == n`): a forward pass over the columns of `L` and a
    /// backward pass over the same columns (as rows of `L^T`), the signs of `S` between
    /// them. Allocation-free.
    pub fn solve_block<const W: usize>(&self, factor: &Factor, x: &mut [[f64; W]]) {
        assert_eq!(
            x.len(),
            self.n,
            "solve_block: the block has the wrong length"
        );
        Arch::new().dispatch(BlockSolve {
            col_ptr: &self.col_ptr,
            row_idx: &self.row_idx,
            values: &factor.values,
            signs: factor.signs.as_deref(),
            x,
        });
    }
}

/// The two passes of [`Analysis::solve_block`], compiled for the machine's vector unit
/// by `pulp`'s runtime dispatch (as [`crate::linalg::thin`]), with fused multiply-adds.
/// The backward pass sums each row of `L^T` in [`SOLVE_CHAINS`] interleaved partial
/// sums (entry `e` of the row into sum `e % SOLVE_CHAINS`, added in order at the end):
/// one running sum is a chain of dependent fused multiply-adds, bound by their latency.
/// Every lane's arithmetic is the same whatever `W` and the other lanes, so the bits of
/// a solution do not depend on how right-hand sides are grouped (nor on the vector unit:
/// without FMA hardware `f64::mul_add` is the correctly rounded library call).
struct BlockSolve<'a, const W: usize> {
    col_ptr: &'a [u32],
    row_idx: &'a [u32],
    values: &'a [f64],
    signs: Option<&'a [f64]>,
    x: &'a mut [[f64; W]],
}

/// Interleaved partial sums per row in the backward pass of the blocked solve (added
/// pairwise at the end, so exactly 4).
const SOLVE_CHAINS: usize = 4;
const _: () = assert!(SOLVE_CHAINS == 4);

impl<const W: usize> WithSimd for BlockSolve<'_, W> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let BlockSolve {
            col_ptr,
            row_idx,
            values,
            signs,
            x,
        } = self;
        for j in 0..x.len() {
            let (start, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let inv_d = 1.0 / values[start];
            let xj = x[j].map(|v| v * inv_d);
            x[j] = xj;
            for (&i, &lij) in row_idx[start + 1..end].iter().zip(&values[start + 1..end]) {
                let xi = &mut x[i as usize];
                for l in 0..W {
                    xi[l] = (-lij).mul_add(xj[l], xi[l]);
                }
            }
        }
        for j in (0..x.len()).rev() {
            let (start, end) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let mut sums = [[0.0f64; W]; SOLVE_CHAINS];
            let rows = &row_idx[start + 1..end];
            let lvals = &values[start + 1..end];
            let whole = rows.len() / SOLVE_CHAINS * SOLVE_CHAINS;
            for (ri, li) in rows[..whole]
                .chunks_exact(SOLVE_CHAINS)
                .zip(lvals[..whole].chunks_exact(SOLVE_CHAINS))
            {
                for c in 0..SOLVE_CHAINS {
                    let xi = &x[ri[c] as usize];
                    for l in 0..W {
                        sums[c][l] = li[c].mul_add(xi[l], sums[c][l]);
                    }
                }
            }
            for (c, (&i, &lij)) in rows[whole..].iter().zip(&lvals[whole..]).enumerate() {
                let xi = &x[i as usize];
                for l in 0..W {
                    sums[c][l] = lij.mul_add(xi[l], sums[c][l]);
                }
            }
            let inv_d = 1.0 / values[start];
            // S between the passes: a sign flip, exact (so `L L^T` keeps its bits).
            let sign = signs.map_or(1.0, |s| s[j]);
            let mut s = x[j];
            for l in 0..W {
                let total = (sums[0][l] + sums[1][l]) + (sums[2][l] + sums[3][l]);
                s[l] = (sign * s[l] - total) * inv_d;
            }
            x[j] = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::{SparseColMat, Triplet};

    /// `P - tau I`, `P` the Laplacian of the path graph on `n` vertices (both triangles
    /// stored): its eigenvalues are `2 - 2 cos(pi j / n)`, `j = 0..n`.
    fn shifted_path(n: usize, tau: f64) -> SparseColMat<usize, f64> {
        let mut t = Vec::new();
        for i in 0..n {
            let degree = if i == 0 || i == n - 1 { 1.0 } else { 2.0 };
            t.push(Triplet::new(i, i, degree - tau));
            if i + 1 < n {
                t.push(Triplet::new(i, i + 1, -1.0));
                t.push(Triplet::new(i + 1, i, -1.0));
            }
        }
        SparseColMat::try_new_from_triplets(n, n, &t).unwrap()
    }

    #[test]
    fn inertia_counts_the_path_laplacians_eigenvalues_below_tau() {
        let n = 200;
        let exact: Vec<f64> = (0..n)
            .map(|j| 2.0 - 2.0 * (std::f64::consts::PI * j as f64 / n as f64).cos())
            .collect();
        let analysis = Analysis::new(shifted_path(n, 0.0).as_ref(), "test").unwrap();
        let ones = vec![1.0; n];
        for j in [0, 1, 17, 100, 198] {
            let tau = 0.5 * (exact[j] + exact[j + 1]);
            let inertia = analysis.inertia(shifted_path(n, tau).val(), &ones).unwrap();
            assert_eq!(inertia.negative, j + 1, "tau = {tau}");
            // Far below the distance from tau to the nearest eigenvalue.
            assert!(
                inertia.rounding < 1e-12,
                "rounding bound {:e}",
                inertia.rounding
            );
        }
        // Below the spectrum: positive definite.
        let inertia = analysis
            .inertia(shifted_path(n, -1.0).val(), &ones)
            .unwrap();
        assert_eq!(inertia.negative, 0);
    }

    /// The rounding bound is that of `S A S`: on a diagonal matrix (`L = I`, `D = A`,
    /// one entry per column) it is `gamma_1 max_i s_i^2 |a_ii|`, and scaling `S` by 2
    /// multiplies it by 4 on the path.
    #[test]
    fn inertia_rounding_bound_is_scaled_by_s_on_both_sides() {
        let diagonal = [1.0, -100.0, 3.0];
        let t: Vec<_> = (0..3).map(|i| Triplet::new(i, i, diagonal[i])).collect();
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(3, 3, &t).unwrap();
        let analysis = Analysis::new(a.as_ref(), "test").unwrap();
        let inertia = analysis.inertia(a.val(), &[10.0, 0.1, 1.0]).unwrap();
        assert_eq!(inertia.negative, 1);
        let gamma = f64::EPSILON / (1.0 - f64::EPSILON);
        assert_eq!(inertia.rounding, gamma * 100.0);
        let n = 50;
        let path = shifted_path(n, 0.5);
        let analysis = Analysis::new(path.as_ref(), "test").unwrap();
        let one = analysis.inertia(path.val(), &vec![1.0; n]).unwrap();
        let two = analysis.inertia(path.val(), &vec![2.0; n]).unwrap();
        assert_eq!(two.rounding, 4.0 * one.rounding);
    }

    /// A grid Laplacian minus a shift inside its spectrum (indefinite): the `L S L^T`
    /// factor has as many negative signs as the matrix has eigenvalues below the shift,
    /// and the blocked solve solves the system (residual at rounding level).
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn the_indefinite_factor_counts_and_solves_a_shifted_grid() {
        let (w, h) = (17usize, 13usize);
        let n = w * h;
        let tau = 0.9;
        let mut t = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut degree = 0.0;
                for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                    if nx < w && ny < h {
                        let j = ny * w + nx;
                        t.push(Triplet::new(i, j, -1.0));
                        t.push(Triplet::new(j, i, -1.0));
                    }
                }
                for (nx, ny) in [
                    (x as i64 - 1, y as i64),
                    (x as i64 + 1, y as i64),
                    (x as i64, y as i64 - 1),
                    (x as i64, y as i64 + 1),
                ] {
                    if nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h {
                        degree += 1.0;
                    }
                }
                t.push(Triplet::new(i, i, degree - tau));
            }
        }
        // The grid's eigenvalues: (2 - 2 cos(pi a / w)) + (2 - 2 cos(pi b / h)).
        let pi = std::f64::consts::PI;
        let exact: Vec<f64> = (0..w)
            .flat_map(|a| (0..h).map(move |b| (a, b)))
            .map(|(a, b)| {
                4.0 - 2.0 * (pi * a as f64 / w as f64).cos()
                    - 2.0 * (pi * b as f64 / h as f64).cos()
            })
            .collect();
        assert!(exact.iter().all(|e| (e - tau).abs() > 1e-3));
        let below = exact.iter().filter(|&&e| e < tau).count();
        assert!(below > 3, "{below} eigenvalues below the shift");
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t).unwrap();
        let analysis = Analysis::new(a.as_ref(), "test").unwrap();
        let factor = analysis.factor_indefinite(a.val()).unwrap();
        let signs = factor.signs.as_ref().unwrap();
        assert_eq!(signs.iter().filter(|&&s| s < 0.0).count(), below);
        let rhs = |i: usize, l: usize| ((i * 5 + l * 11) % 17) as f64 - 8.0;
        let mut block: Vec<[f64; 8]> = (0..n).map(|i| std::array::from_fn(|l| rhs(i, l))).collect();
        analysis.solve_block(&factor, &mut block);
        let to_factor = analysis.to_factor();
        for l in 0..8 {
            let mut r: Vec<f64> = (0..n).map(|i| -rhs(to_factor[i] as usize, l)).collect();
            for e in &t {
                r[e.row] += e.val * block[to_factor[e.col] as usize][l];
            }
            let worst = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(worst <= 1e-10, "lane {l}: residual {worst:e}");
        }
    }

    /// A grid Laplacian plus the identity: the blocked solve solves it (residual at
    /// rounding level), with the same bits whatever the block width, on a factor whose
    /// columns are long enough to use every partial sum and every remainder.
    #[test]
    #[allow(clippy::needless_range_loop)]
    fn solve_block_solves_with_the_same_bits_in_any_block_width() {
        let (w, h) = (23usize, 19usize);
        let n = w * h;
        let mut t = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut degree = 0.0;
                for (nx, ny) in [
                    (x + 1, y),
                    (x.wrapping_sub(1), y),
                    (x, y + 1),
                    (x, y.wrapping_sub(1)),
                ] {
                    if nx < w && ny < h {
                        t.push(Triplet::new(i, ny * w + nx, -1.0));
                        degree += 1.0;
                    }
                }
                t.push(Triplet::new(i, i, degree + 1.0));
            }
        }
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &t).unwrap();
        let analysis = Analysis::new(a.as_ref(), "test").unwrap();
        let factor = analysis.factor(a.val()).unwrap();
        let longest = analysis
            .col_ptr
            .windows(2)
            .map(|c| c[1] - c[0])
            .max()
            .unwrap();
        assert!(
            longest as usize > 2 * SOLVE_CHAINS + 2,
            "longest column {longest}"
        );
        let rhs = |i: usize, l: usize| ((i * 7 + l * 3) % 13) as f64 - 6.0;
        let mut block: Vec<[f64; 8]> = (0..n).map(|i| std::array::from_fn(|l| rhs(i, l))).collect();
        analysis.solve_block(&factor, &mut block);
        let to_factor = analysis.to_factor();
        for l in 0..8 {
            let mut one: Vec<[f64; 1]> = (0..n).map(|i| [rhs(i, l)]).collect();
            analysis.solve_block(&factor, &mut one);
            let mut three: Vec<[f64; 3]> = (0..n).map(|i| [0.0, rhs(i, l), 1.0]).collect();
            analysis.solve_block(&factor, &mut three);
            for i in 0..n {
                assert_eq!(
                    one[i][0].to_bits(),
                    block[i][l].to_bits(),
                    "lane {l}, row {i}"
                );
                assert_eq!(
                    three[i][1].to_bits(),
                    block[i][l].to_bits(),
                    "lane {l}, row {i}"
                );
            }
            // A x = b in the input's order.
            let mut r: Vec<f64> = (0..n).map(|i| -rhs(to_factor[i] as usize, l)).collect();
            for e in &t {
                r[e.row] += e.val * block[to_factor[e.col] as usize][l];
            }
            let worst = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(worst <= 1e-12, "lane {l}: residual {worst:e}");
        }
    }

    /// A zero pivot leaves the count undetermined without pivoting, and the indefinite
    /// factor unusable: no answer, not a wrong one.
    #[test]
    fn inertia_declines_a_zero_pivot() {
        let t = [
            Triplet::new(0, 0, 0.0),
            Triplet::new(0, 1, 1.0),
            Triplet::new(1, 0, 1.0),
            Triplet::new(1, 1, 0.0),
        ];
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(2, 2, &t).unwrap();
        let analysis = Analysis::new(a.as_ref(), "test").unwrap();
        assert_eq!(analysis.inertia(a.val(), &[1.0, 1.0]), None);
        // Nor does the indefinite factor solve with it.
        assert!(analysis.factor_indefinite(a.val()).is_none());
    }
}
