//! Raw correspondence: each feature point of the first shape takes the point of the
//! second with the nearest feature (L2). Confidence is Lowe's ratio `1 - d1 / d2` of the
//! nearest and second-nearest feature distances (0: ambiguous, 1: unique).

use super::{nearest, same_dim, Match, PointSet};
use crate::error::Result;

/// Every point of `a` to its nearest of `b`; with `mutual`, only the pairs that are
/// each other's nearest.
pub fn raw_matches(a: &PointSet, b: &PointSet, mutual: bool) -> Result<Vec<Match>> {
    a.validate("first shape", false)?;
    b.validate("second shape", false)?;
    same_dim(a, b)?;
    let ab = nearest(a, b, 2, |_, _| false);
    let ba = if mutual {
        nearest(b, a, 1, |_, _| false)
    } else {
        Vec::new()
    };
    Ok(ab
        .iter()
        .enumerate()
        .filter(|(i, best)| !mutual || ba[best[0].0 as usize][0].0 as usize == *i)
        .map(|(i, best)| Match {
            source: i as u32,
            target: best[0].0,
            confidence: confidence(best),
        })
        .collect())
}

pub(super) fn confidence(best: &[(u32, f64)]) -> f64 {
    match best {
        [(_, d1), (_, d2), ..] if *d2 > 0.0 => (1.0 - (d1 / d2).sqrt()).clamp(0.0, 1.0),
        [_, _, ..] => 0.0,
        _ => 1.0,
    }
}
