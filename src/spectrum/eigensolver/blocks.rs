//! Row-stored blocks of [`LANES`] columns and the products of the Gram–Schmidt with the
//! `n`-row basis (parallel over fixed row blocks, so the bits do not depend on the thread
//! count), and the block QR (Cholesky QR, Householder where it is ill-conditioned).

use super::*;

/// Deterministic pseudo-random numbers (splitmix64) in [-1, 1].
pub(super) struct Rng(pub(super) u64);

impl Rng {
    pub(super) fn next(&mut self) -> f64 {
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
pub(super) const ROW_BLOCK: usize = 2048;

/// `x` split into consecutive blocks of `rows` rows (the last one shorter).
pub(super) fn row_blocks(mut x: MatMut<'_, f64>, rows: usize) -> Vec<MatMut<'_, f64>> {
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
pub(super) fn tall_times_small(dst: MatMut<'_, f64>, src: MatRef<'_, f64>, u: MatRef<'_, f64>) {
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
pub(super) fn project_out_rows(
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
pub(super) fn to_rows(x: MatRef<'_, f64>) -> Vec<Row> {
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
pub(super) fn row_norms(rows: &[Row]) -> [f64; LANES] {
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
pub(super) fn from_rows(rows: &[Row], x: MatMut<'_, f64>) {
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
pub(super) const CHOLESKY_QR_MIN_RATIO: f64 = 1e-5;

/// A thin QR of a row-stored block of [`LANES`] columns, in place: `x <- q` with
/// orthonormal columns, returns the upper triangular `r` (`x_in = q r`). Two passes of
/// Cholesky QR (`r = chol(x^T x)`, `q = x r^-1`) through the row-stored thin kernels:
/// faer's Householder QR works column by column (of a 12 500 x 16 block it took 9 ms, a
/// sixth of the whole eigen-solve then: SCAPE mesh000), and its `matmul` on the
/// column-major block cost about 1 ms per QR on SCAPE. A block too close to rank
/// deficient for Cholesky QR goes to Householder QR.
pub(super) fn thin_qr_rows(x: &mut [Row]) -> Mat<f64> {
    match cholesky_pass_rows(x) {
        None => householder_rows(x),
        // x is now x_in r1^-1; its own QR gives x_in = q (r2 r1).
        Some(r1) => &cholesky_pass_rows(x).unwrap_or_else(|| householder_rows(x)) * &r1,
    }
}

/// Householder QR of a row-stored block, in place (`x <- q`), returning `r`.
pub(super) fn householder_rows(x: &mut [Row]) -> Mat<f64> {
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
pub(super) fn cholesky_pass_rows(x: &mut [Row]) -> Option<Mat<f64>> {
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
pub(super) fn cholesky_factor(gram: Mat<f64>) -> Option<(Mat<f64>, Mat<f64>)> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
