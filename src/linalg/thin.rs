//! The two products of block Gram–Schmidt against a tall basis `B` (`n x m`, column
//! major): `c = B^T x` and `x <- x - B c`, for a block `x` of [`LANES`] columns stored
//! row by row (`[f64; LANES]` per row, the layout of the blocked solves); and the two
//! of a Cholesky QR of such a block, `x^T x` and `x <- x t` with `t` small.
//!
//! Why not faer's `matmul`: with 8 columns on one side these products are skinny, and
//! faer packs and tiles them like square ones. Measured on one thread, `n = 12 500`,
//! `m = 240` (SCAPE, the eigensolver's full basis), same machine, best of 50:
//! `B^T x` 2.0-2.7 ms with faer against 1.3-1.9 ms here, `x - B c` 5.1-5.7 ms
//! against 1.5-2.7 ms; `n = 52 000`: 10.0 / 7.4 ms and 21.6 / 7.2 ms. The kernels are
//! plain loops over `[f64; 8]` rows that the compiler vectorizes; they are compiled
//! for the machine's vector unit (AVX2 and FMA, AVX-512, NEON) by `pulp`'s runtime
//! dispatch, which faer already uses and re-exports, so the code stays safe Rust.
//!
//! Each result entry is accumulated in a fixed order (rows ascending, basis columns in
//! fixed groups) with fused multiply-adds, so the bits depend on the data and on the
//! machine's instruction set only, never on threads. (Where the CPU has no FMA,
//! `f64::mul_add` is the C library's correctly rounded `fma`: slow, still right.)

use faer::traits::pulp::{Arch, Simd, WithSimd};
use faer::{ColMut, ColRef, MatRef};

/// Columns of the block.
pub(crate) const LANES: usize = 8;

/// One row of the block.
pub(crate) type Row = [f64; LANES];

/// Basis columns per pass of `B^T x`: 6 keeps the 12 vector accumulators (AVX2: 6 x 2
/// registers of 4) and the row in registers; 4 was 15% slower, 8 and 12 spilled.
const TRANSPOSE_GROUP: usize = 6;
/// Basis columns per pass of `x - B c`: the row is loaded and stored once per 12
/// columns (4: 3.5 ms, 8: 2.7, 12: 2.1, 16: 3.3 on SCAPE's basis, in one run).
const UPDATE_GROUP: usize = 12;

/// A column as a slice. Every block these products see is a column range (and row
/// range) of a column-major `Mat`, whose columns are contiguous.
pub(crate) fn column_slice(col: ColRef<'_, f64>) -> &[f64] {
    col.try_as_col_major()
        .expect("thin products: the columns must be contiguous (a column range of a Mat)")
        .as_slice()
}

/// A column as a mutable slice (as [`column_slice`]).
pub(crate) fn column_slice_mut(col: ColMut<'_, f64>) -> &mut [f64] {
    col.try_as_col_major_mut()
        .expect("thin products: the columns must be contiguous (a column range of a Mat)")
        .as_slice_mut()
}

/// The basis's columns as slices.
fn columns<'a>(basis: MatRef<'a, f64>) -> Vec<&'a [f64]> {
    (0..basis.ncols())
        .map(|j| column_slice(basis.col(j)))
        .collect()
}

/// `B^T x`: row `j` of the result holds column `j` of `B` dotted with the block's
/// lanes. `x.len()` must equal `B`'s row count.
pub(crate) fn basis_transpose_times(basis: MatRef<'_, f64>, x: &[Row]) -> Vec<Row> {
    assert_eq!(basis.nrows(), x.len(), "thin products: row counts differ");
    let cols = columns(basis);
    Arch::new().dispatch(TransposeTimes { cols: &cols, x })
}

/// `x <- x - sum_j cols[j] c[j]` for any list of basis columns (each of `x.len()`
/// rows), `c` with one row per column: `x - B c` over a subset of `B`'s columns.
pub(crate) fn subtract_columns_times(x: &mut [Row], cols: &[&[f64]], c: &[Row]) {
    assert_eq!(
        cols.len(),
        c.len(),
        "thin products: one coefficient row per column"
    );
    assert!(
        cols.iter().all(|col| col.len() >= x.len()),
        "thin products: a column is shorter than the block"
    );
    Arch::new().dispatch(SubtractTimes { cols, x, c });
}

/// `x^T x` of a row-stored block, summed over the rows in order: entry `[a][b]` is
/// lane `a` dotted with lane `b`.
pub(crate) fn rows_gram(x: &[Row]) -> [Row; LANES] {
    Arch::new().dispatch(RowsGram { x })
}

/// `x <- x t` for a `LANES x LANES` matrix `t` given by its rows: each row of the block
/// becomes that row times `t`.
pub(crate) fn rows_times_small(x: &mut [Row], t: &[Row; LANES]) {
    Arch::new().dispatch(RowsTimesSmall { x, t });
}

struct RowsGram<'a> {
    x: &'a [Row],
}

impl WithSimd for RowsGram<'_> {
    type Output = [Row; LANES];

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> [Row; LANES] {
        // Half the rows of the result per pass over the block: all 64 accumulators at
        // once do not fit the vector registers (AVX2 has 16) and spilled (SCAPE's 12 500
        // rows, one thread: 0.099 ms in one pass, 0.032 ms in two). Each entry is still
        // summed over the rows in order, so its bits are unchanged.
        const HALF: usize = LANES / 2;
        let mut acc = [[0.0f64; LANES]; LANES];
        for half in 0..2 {
            let mut part = [[0.0f64; LANES]; HALF];
            for xi in self.x {
                for (a, pa) in part.iter_mut().enumerate() {
                    let xa = xi[half * HALF + a];
                    for b in 0..LANES {
                        pa[b] = xa.mul_add(xi[b], pa[b]);
                    }
                }
            }
            acc[half * HALF..(half + 1) * HALF].copy_from_slice(&part);
        }
        acc
    }
}

/// Rows multiplied together by `x t`: each row's product is a chain of dependent fused
/// multiply-adds (one per lane of the row), so rows side by side give independent
/// chains to overlap (one row at a time: 0.052 ms, four: 0.035 ms on SCAPE's 12 500
/// rows, one thread). Each row's own chain, and so its bits, stay as they were.
const ROWS_TOGETHER: usize = 4;

struct RowsTimesSmall<'a> {
    x: &'a mut [Row],
    t: &'a [Row; LANES],
}

impl WithSimd for RowsTimesSmall<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let times = |xi: &Row| {
            let mut out = [0.0f64; LANES];
            for (&xa, ta) in xi.iter().zip(self.t) {
                for (o, &tab) in out.iter_mut().zip(ta) {
                    *o = xa.mul_add(tab, *o);
                }
            }
            out
        };
        const R: usize = ROWS_TOGETHER;
        let mut chunks = self.x.chunks_exact_mut(R);
        for xs in &mut chunks {
            let mut out = [[0.0f64; LANES]; R];
            for (a, ta) in self.t.iter().enumerate() {
                for (o, xr) in out.iter_mut().zip(xs.iter()) {
                    let xa = xr[a];
                    for (ob, &tab) in o.iter_mut().zip(ta) {
                        *ob = xa.mul_add(tab, *ob);
                    }
                }
            }
            xs.copy_from_slice(&out);
        }
        for xi in chunks.into_remainder() {
            *xi = times(xi);
        }
    }
}

struct TransposeTimes<'a> {
    cols: &'a [&'a [f64]],
    x: &'a [Row],
}

impl WithSimd for TransposeTimes<'_> {
    type Output = Vec<Row>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> Vec<Row> {
        let mut out = vec![[0.0; LANES]; self.cols.len()];
        let mut j = 0;
        j = transpose_group::<TRANSPOSE_GROUP>(self.cols, self.x, &mut out, j);
        j = transpose_group::<2>(self.cols, self.x, &mut out, j);
        transpose_group::<1>(self.cols, self.x, &mut out, j);
        out
    }
}

/// Columns `j..` in groups of `G` while a whole group is left; returns where it stopped.
#[inline(always)]
fn transpose_group<const G: usize>(
    cols: &[&[f64]],
    x: &[Row],
    out: &mut [Row],
    mut j: usize,
) -> usize {
    let n = x.len();
    while j + G <= cols.len() {
        let group: [&[f64]; G] = std::array::from_fn(|g| &cols[j + g][..n]);
        let mut acc = [[0.0f64; LANES]; G];
        for (i, xi) in x.iter().enumerate() {
            for g in 0..G {
                let b = group[g][i];
                for l in 0..LANES {
                    acc[g][l] = b.mul_add(xi[l], acc[g][l]);
                }
            }
        }
        out[j..j + G].copy_from_slice(&acc);
        j += G;
    }
    j
}

struct SubtractTimes<'a> {
    cols: &'a [&'a [f64]],
    x: &'a mut [Row],
    c: &'a [Row],
}

impl WithSimd for SubtractTimes<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let mut j = 0;
        j = subtract_group::<UPDATE_GROUP>(self.cols, self.x, self.c, j);
        j = subtract_group::<4>(self.cols, self.x, self.c, j);
        subtract_group::<1>(self.cols, self.x, self.c, j);
    }
}

#[inline(always)]
fn subtract_group<const G: usize>(
    cols: &[&[f64]],
    x: &mut [Row],
    c: &[Row],
    mut j: usize,
) -> usize {
    let n = x.len();
    while j + G <= cols.len() {
        let group: [&[f64]; G] = std::array::from_fn(|g| &cols[j + g][..n]);
        let coeffs: [Row; G] = std::array::from_fn(|g| c[j + g]);
        for (i, xi) in x.iter_mut().enumerate() {
            let mut row = *xi;
            for g in 0..G {
                let b = -group[g][i];
                for l in 0..LANES {
                    row[l] = b.mul_add(coeffs[g][l], row[l]);
                }
            }
            *xi = row;
        }
        j += G;
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// The Gram matrix and the product with a small matrix against plain sums (exact on
    /// small integers).
    #[test]
    fn row_block_products_match_plain_sums() {
        let n = 37;
        let x: Vec<Row> = (0..n)
            .map(|i| std::array::from_fn(|l| ((i * 3 + l * 5) % 11) as f64 - 5.0))
            .collect();
        let gram = rows_gram(&x);
        for a in 0..LANES {
            for b in 0..LANES {
                let want: f64 = x.iter().map(|r| r[a] * r[b]).sum();
                assert_eq!(gram[a][b], want, "gram at ({a}, {b})");
            }
        }
        let t: [Row; LANES] =
            std::array::from_fn(|a| std::array::from_fn(|b| ((a * 5 + b * 3) % 7) as f64 - 3.0));
        let mut y = x.clone();
        rows_times_small(&mut y, &t);
        for i in 0..n {
            for b in 0..LANES {
                let want: f64 = (0..LANES).map(|a| x[i][a] * t[a][b]).sum();
                assert_eq!(y[i][b], want, "x t at ({i}, {b})");
            }
        }
    }

    /// Both products against plain sums, for every group remainder (m = 1..=14) and a
    /// row count that is not a multiple of anything.
    #[test]
    fn thin_products_match_plain_sums() {
        let n = 37;
        for m in 1..=14 {
            let b = Mat::<f64>::from_fn(n, m, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0);
            let x: Vec<Row> = (0..n)
                .map(|i| std::array::from_fn(|l| ((i * 3 + l * 5) % 11) as f64 - 5.0))
                .collect();
            let c = basis_transpose_times(b.as_ref(), &x);
            for j in 0..m {
                for l in 0..LANES {
                    let want: f64 = (0..n).map(|i| b[(i, j)] * x[i][l]).sum();
                    assert_eq!(c[j][l], want, "B^T x at ({j}, {l}), m = {m}");
                }
            }
            let mut y = x.clone();
            subtract_columns_times(&mut y, &columns(b.as_ref()), &c);
            for i in 0..n {
                for l in 0..LANES {
                    let want = x[i][l] - (0..m).map(|j| b[(i, j)] * c[j][l]).sum::<f64>();
                    let scale = 1.0 + want.abs();
                    assert!(
                        (y[i][l] - want).abs() <= 1e-12 * scale,
                        "x - B c at ({i}, {l}), m = {m}: {} vs {want}",
                        y[i][l]
                    );
                }
            }
        }
    }
}
