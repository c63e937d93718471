//! Test seams of the solver (a pair dropped from the main run, the first fill's budget,
//! the shift) and the fixture the tests share.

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

/// The cotangent stiffness and lumped mass of an icosphere (642 vertices, large
/// enough for the Lanczos path).
pub(super) fn sphere_operators() -> (SparseColMat<usize, f64>, Vec<f64>) {
    let (p, t) = crate::shapes::icosphere(3);
    let mesh = Mesh::new(&p, &t).unwrap();
    let ops = mesh.operators();
    (ops.stiffness.clone(), ops.mass.clone())
}
