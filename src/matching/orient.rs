//! Breaking the left-right ambiguity (method.md §8.1). Intrinsic features and geodesic
//! consistency accept a mirrored map as readily as the true one, so a matcher's output
//! mixes the two, region by region. The mirror reverses the surface's orientation, and
//! that is visible locally: for a match `i -> t` and two matched neighbours `j -> u`,
//! `k -> w`, the sign of `((p_j - p_i) x (p_k - p_i)) . n_i` on the first shape and of
//! the same triple product at `t, u, w` on the second agree for an orientation
//! preserving map and disagree for a mirrored one. Near-isometric bending keeps these
//! signs where the three points are close, so only neighbours within `radius` count.
//!
//! [`refine`] keeps the matches whose neighbourhood agrees (the *anchors*) and re-matches
//! every point of the first shape among its nearest candidates in feature space by
//! geodesic consistency with the anchors, `sum exp(-(g_A(i, s) - g_B(t, s'))^2 / sigma^2)`
//! over anchors `s -> s'`: distances to an orientation-consistent set of anchors tell
//! left from right. A few rounds of this converge. Both shapes' normals must point the
//! same way (outward; [`crate::extract`] makes them so).

use rayon::prelude::*;

use super::{check_matches, nearest, same_dim, Match, PointSet};
use crate::error::{Error, Result};
use crate::mesh::geometry::{cross, dot, norm, sub};

/// Parameters of [`refine`]; distances in units of each shape's diameter.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientParams {
    /// Matched neighbours within this distance (on both shapes) enter a match's
    /// orientation test. Default 0.25.
    pub radius: f64,
    /// At most this many of them, the nearest. Default 20.
    pub neighbours: usize,
    /// A match is an anchor when its orientation score (in `[-1, 1]`: +1 all
    /// neighbour triples agree) exceeds this. Default 0.2.
    pub threshold: f64,
    /// Candidates per point in the re-matching, nearest in feature space. Default 32.
    pub candidates: usize,
    /// Width of the consistency term. Default 0.05.
    pub sigma: f64,
    /// Rounds of scoring and re-matching (fewer when the matches stop changing).
    /// Default 3.
    pub iterations: usize,
}

impl Default for OrientParams {
    fn default() -> Self {
        OrientParams {
            radius: 0.25,
            neighbours: 20,
            threshold: 0.2,
            candidates: 32,
            sigma: 0.05,
            iterations: 3,
        }
    }
}

impl OrientParams {
    /// Refuses out-of-range parameters with an invalid-argument error that names them.
    pub fn validate(&self) -> Result<()> {
        let fraction = |x: f64| x.is_finite() && x > 0.0 && x <= 1.0;
        if !fraction(self.radius) || !fraction(self.sigma) {
            return Err(Error::InvalidArgument(format!(
                "orientation radius {} and sigma {} must lie in (0, 1] (fractions of the diameter)",
                self.radius, self.sigma
            )));
        }
        if self.neighbours < 2 || self.candidates == 0 {
            return Err(Error::InvalidArgument(format!(
                "orientation test: neighbours = {} (at least 2) and candidates = {} (at least 1)",
                self.neighbours, self.candidates
            )));
        }
        if !(-1.0..1.0).contains(&self.threshold) {
            return Err(Error::InvalidArgument(format!(
                "orientation threshold {} must lie in [-1, 1)",
                self.threshold
            )));
        }
        Ok(())
    }
}

/// Fewer anchors than this carry no orientation: the matches are returned as they are.
const MIN_ANCHORS: usize = 3;

/// Each match's orientation score in `[-1, 1]`: the magnitude-weighted agreement of the
/// triple-product signs over pairs of its matched neighbours (0 with fewer than two).
pub fn orientation_scores(
    a: &PointSet,
    b: &PointSet,
    matches: &[Match],
    params: &OrientParams,
) -> Vec<f64> {
    matches
        .par_iter()
        .map(|m| {
            let (i, t) = (m.source as usize, m.target as usize);
            let mut near: Vec<(f64, usize, usize)> = matches
                .iter()
                .map(|x| (x.source as usize, x.target as usize))
                .filter(|&(j, u)| {
                    j != i && u != t && a.g(i, j) <= params.radius && b.g(t, u) <= params.radius
                })
                .map(|(j, u)| (a.g(i, j), j, u))
                .collect();
            near.sort_by(|x, y| x.0.total_cmp(&y.0));
            near.truncate(params.neighbours);
            let (mut agree, mut total) = (0.0, 0.0);
            for (p, &(_, j, u)) in near.iter().enumerate() {
                for &(_, k, w) in &near[p + 1..] {
                    let x = turn(a, i, j, k) * turn(b, t, u, w);
                    agree += x;
                    total += x.abs();
                }
            }
            if total > 0.0 {
                agree / total
            } else {
                0.0
            }
        })
        .collect()
}

/// The signed sine of the angle `j - i - k` seen along `i`'s normal.
fn turn(s: &PointSet, i: usize, j: usize, k: usize) -> f64 {
    let (e1, e2) = (
        sub(s.positions[j], s.positions[i]),
        sub(s.positions[k], s.positions[i]),
    );
    let len = norm(e1) * norm(e2);
    if len > 0.0 {
        dot(cross(e1, e2), s.normals[i]) / len
    } else {
        0.0
    }
}

/// Every point of `a` matched again by geodesic consistency with the orientation
/// consistent matches of `matches` (see the module). Confidence: `1 - second / best`
/// of the consistency scores. Of the input and each round's map, the one of best
/// `quality` is returned: with too few anchors, or when re-matching only makes
/// things worse, that is the input unchanged.
pub fn refine(
    a: &PointSet,
    b: &PointSet,
    matches: &[Match],
    params: &OrientParams,
) -> Result<Vec<Match>> {
    params.validate()?;
    a.validate("first shape", true)?;
    b.validate("second shape", true)?;
    a.validate_frames("first shape")?;
    b.validate_frames("second shape")?;
    same_dim(a, b)?;
    check_matches(a, b, matches)?;
    let candidates = nearest(a, b, params.candidates.min(b.len()), |_, _| false);
    let inv_s2 = 1.0 / (params.sigma * params.sigma);
    let mut current = matches.to_vec();
    let mut scores = orientation_scores(a, b, &current, params);
    let mut best = (quality(a, b, &current, &scores, params), current.clone());
    for _ in 0..params.iterations {
        let anchors: Vec<(usize, usize)> = current
            .iter()
            .zip(&scores)
            .filter(|(_, &o)| o > params.threshold)
            .map(|(m, _)| (m.source as usize, m.target as usize))
            .collect();
        if anchors.len() < MIN_ANCHORS {
            break;
        }
        // Each point's distances to the anchors, one contiguous row per point, so the
        // consistency sums below stream through memory.
        let columns = |s: &PointSet, side: fn(&(usize, usize)) -> usize| -> Vec<f64> {
            (0..s.len())
                .flat_map(|p| anchors.iter().map(move |x| s.g(p, side(x))))
                .collect()
        };
        let (ga, gb) = (columns(a, |x| x.0), columns(b, |x| x.1));
        let n_anchors = anchors.len();
        let next: Vec<Match> = (0..a.len())
            .into_par_iter()
            .map(|i| {
                let row_a = &ga[i * n_anchors..][..n_anchors];
                // A point's own anchor says nothing about where it goes: skip column `k`.
                let k = anchors
                    .iter()
                    .position(|&(s, _)| s == i)
                    .unwrap_or(n_anchors);
                let (a_head, a_tail) = (&row_a[..k], row_a.get(k + 1..).unwrap_or(&[]));
                let (mut best, mut second, mut target) = (-1.0f64, 0.0f64, candidates[i][0].0);
                for &(t, _) in &candidates[i] {
                    let row_b = &gb[t as usize * n_anchors..][..n_anchors];
                    let (b_head, b_tail) = (&row_b[..k], row_b.get(k + 1..).unwrap_or(&[]));
                    let score: f64 = a_head
                        .iter()
                        .zip(b_head)
                        .chain(a_tail.iter().zip(b_tail))
                        .map(|(x, y)| (-(x - y) * (x - y) * inv_s2).exp())
                        .sum();
                    if score > best {
                        second = best.max(0.0);
                        best = score;
                        target = t;
                    } else if score > second {
                        second = score;
                    }
                }
                Match {
                    source: i as u32,
                    target,
                    confidence: if best > 0.0 {
                        (1.0 - second / best).clamp(0.0, 1.0)
                    } else {
                        0.0
                    },
                }
            })
            .collect();
        let settled = next.len() == current.len()
            && next
                .iter()
                .zip(&current)
                .all(|(x, y)| (x.source, x.target) == (y.source, y.target));
        current = next;
        scores = orientation_scores(a, b, &current, params);
        let q = quality(a, b, &current, &scores, params);
        if q > best.0 {
            best = (q, current.clone());
        }
        if settled {
            break;
        }
    }
    Ok(best.1)
}

/// How good a map looks without ground truth: the mean over matches of their geodesic
/// consistency with the other matches (`exp(-(g_A - g_B)^2 / sigma^2)`), counting only
/// the orientation-consistent ones. A mirrored or scrambled map scores low; [`refine`]
/// returns the best-scoring of its input and its rounds, so it never makes a map worse
/// by this measure.
/// `quality` of `matches` with their orientation scores computed here.
pub fn map_quality(a: &PointSet, b: &PointSet, matches: &[Match], params: &OrientParams) -> f64 {
    let scores = orientation_scores(a, b, matches, params);
    quality(a, b, matches, &scores, params)
}

fn quality(
    a: &PointSet,
    b: &PointSet,
    matches: &[Match],
    scores: &[f64],
    params: &OrientParams,
) -> f64 {
    let inv_s2 = 1.0 / (params.sigma * params.sigma);
    let n = matches.len().max(1) as f64;
    matches
        .par_iter()
        .zip(scores)
        .filter(|(_, &o)| o > params.threshold)
        .map(|(m, _)| {
            matches
                .iter()
                .filter(|x| x.source != m.source)
                .map(|x| {
                    let d = a.g(m.source as usize, x.source as usize)
                        - b.g(m.target as usize, x.target as usize);
                    (-d * d * inv_s2).exp()
                })
                .sum::<f64>()
                / n
        })
        .sum::<f64>()
        / n
}
