//! From transformed pairs to the answer: eigenvalues from `theta`, eigenvectors in the
//! pencil's form (`M`-orthonormal, row-major), checked.

use super::*;

/// Turns `k` transformed pairs (in ascending lambda, columns of `y` in `M^1/2` form) into
/// checked eigenpairs of the pencil; `accepted` is that conversion and check when the
/// caller already has them for exactly these pairs.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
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
pub(super) fn to_pencil(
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
    pub(super) const TILE: usize = 64;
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

pub(super) fn sort_descending(theta: &mut Vec<f64>, y: &mut Mat<f64>) {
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
