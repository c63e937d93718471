//! Intrinsic symmetry on one shape (method.md §5): a feature point's candidate is its
//! nearest feature among the points outside its own geodesic neighbourhood (the best
//! match is itself or a neighbour); two points that are each other's candidate are a
//! symmetric pair. Confidence as in [`super::raw`], against the next candidate.

use super::{nearest, Match, PointSet};
use crate::error::{Error, Result};

/// Symmetric pairs `(i, j)`, `i < j`, with points within `exclusion` (a fraction of the
/// diameter; the ball radius 0.08 is the natural choice) of a point excluded from its
/// candidates.
pub fn symmetric_pairs(shape: &PointSet, exclusion: f64) -> Result<Vec<Match>> {
    shape.validate("shape", true)?;
    if !(0.0..1.0).contains(&exclusion) {
        return Err(Error::InvalidArgument(format!(
            "exclusion radius {exclusion} must lie in [0, 1) (a fraction of the diameter)"
        )));
    }
    let near = nearest(shape, shape, 2, |i, j| i == j || shape.g(i, j) <= exclusion);
    let mut pairs = Vec::new();
    for (i, best) in near.iter().enumerate() {
        let Some(&(j, _)) = best.first() else {
            continue;
        };
        let j = j as usize;
        if i < j && near[j].first().map(|c| c.0 as usize) == Some(i) {
            pairs.push(Match {
                source: i as u32,
                target: j as u32,
                confidence: super::raw::confidence(best).min(super::raw::confidence(&near[j])),
            });
        }
    }
    Ok(pairs)
}
