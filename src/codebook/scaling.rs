//! Min-max scaling of each descriptor dimension to `[-1, 1]`, fitted on the training
//! shapes and applied unchanged (clamped) to new ones (method.md §1, "Assembly and
//! scaling").

use crate::error::{Error, Result};

/// Per dimension, the training minimum and maximum.
#[derive(Clone, Debug, PartialEq)]
pub struct Scaling {
    /// Per dimension, the training minimum.
    pub min: Vec<f64>,
    /// Per dimension, the training maximum.
    pub max: Vec<f64>,
}

impl Scaling {
    /// Fits on row-major `dim`-column blocks (one per training shape). Every value must
    /// be finite.
    pub fn fit<'a>(blocks: impl IntoIterator<Item = &'a [f64]>, dim: usize) -> Result<Scaling> {
        if dim == 0 {
            return Err(Error::InvalidArgument("descriptor dimension is 0".into()));
        }
        let mut min = vec![f64::INFINITY; dim];
        let mut max = vec![f64::NEG_INFINITY; dim];
        let mut rows = 0usize;
        for block in blocks {
            if block.len() % dim != 0 {
                return Err(Error::InvalidArgument(format!(
                    "a descriptor block of {} values is not a multiple of dimension {dim}",
                    block.len()
                )));
            }
            for row in block.chunks_exact(dim) {
                for (v, &x) in row.iter().enumerate() {
                    if !x.is_finite() {
                        return Err(Error::InvalidArgument(format!(
                            "descriptor value {x} (dimension {v}) is not finite"
                        )));
                    }
                    min[v] = min[v].min(x);
                    max[v] = max[v].max(x);
                }
            }
            rows += block.len() / dim;
        }
        if rows == 0 {
            return Err(Error::InvalidArgument(
                "no descriptor rows to fit the scaling on".into(),
            ));
        }
        Ok(Scaling { min, max })
    }

    /// The number of dimensions.
    pub fn dim(&self) -> usize {
        self.min.len()
    }

    /// `x` to `2 (x - min) / (max - min) - 1`, clamped to `[-1, 1]`; a dimension that
    /// was constant in training maps to 0. Non-finite values are left as they are (the
    /// callers' descriptors are checked before).
    pub fn apply(&self, rows: &mut [f64]) {
        let dim = self.dim();
        for row in rows.chunks_exact_mut(dim) {
            for (v, x) in row.iter_mut().enumerate() {
                let span = self.max[v] - self.min[v];
                *x = if span > 0.0 {
                    (2.0 * (*x - self.min[v]) / span - 1.0).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_training_range_to_unit_interval_and_clamps() {
        let a = [0.0, 5.0, 1.0, 2.0, 5.0, 3.0];
        let b = [4.0, 5.0, 2.0];
        let s = Scaling::fit([&a[..], &b[..]], 3).unwrap();
        assert_eq!(s.min, vec![0.0, 5.0, 1.0]);
        assert_eq!(s.max, vec![4.0, 5.0, 3.0]);
        let mut x = vec![0.0, 5.0, 1.0, 4.0, 7.0, 3.0, 2.0, -1.0, 2.0, 9.0, 5.0, -9.0];
        s.apply(&mut x);
        assert_eq!(
            x,
            vec![-1.0, 0.0, -1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0]
        );
        assert!(Scaling::fit([&a[..2]], 3).is_err());
        assert!(Scaling::fit([&[f64::NAN, 1.0, 2.0][..]], 3).is_err());
        assert!(Scaling::fit(std::iter::empty::<&[f64]>(), 3).is_err());
    }
}
