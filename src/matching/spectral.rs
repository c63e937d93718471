//! Spectral correspondence (Leordeanu & Hebert, ICCV 2005): candidate assignments
//! `(a, a')` are the few nearest points of the second shape in feature space; the
//! affinity of two assignments `(a, a')`, `(b, b')` rewards geodesic consistency,
//! `exp(-(g_A(a, b) - g_B(a', b'))^2 / sigma^2)` with distances in units of each shape's
//! diameter (0 beyond `3 sigma`, and 0 for assignments that share a point), the
//! diagonal the feature similarity `exp(-d^2 / median d^2)`; the principal eigenvector of
//! that non-negative symmetric matrix (power iteration), discretized greedily under
//! one-to-one constraints, is the match. Confidence: the assignment's eigenvector entry
//! over the largest.

use rayon::prelude::*;

use super::{nearest, same_dim, Match, PointSet};
use crate::error::{Error, Result};

/// Parameters of [`spectral_matches`]; all scale-free.
#[derive(Clone, Debug, PartialEq)]
pub struct SpectralParams {
    /// Candidates per point of the first shape (nearest in feature space). Default 4.
    pub candidates: usize,
    /// Width of the geodesic consistency term, in units of the diameter. Default 0.05.
    pub sigma: f64,
    /// Assignments whose eigenvector entry is below this fraction of the largest are
    /// not taken. Default 1e-3.
    pub min_confidence: f64,
    /// Points left without an assignment take their raw nearest match, with confidence
    /// 0, so every point has an image. Default true.
    pub fill_unmatched: bool,
}

impl Default for SpectralParams {
    fn default() -> Self {
        SpectralParams {
            candidates: 4,
            sigma: 0.05,
            min_confidence: 1e-3,
            fill_unmatched: true,
        }
    }
}

impl SpectralParams {
    /// Refuses out-of-range parameters with an invalid-argument error that names them.
    pub fn validate(&self) -> Result<()> {
        if self.candidates == 0 {
            return Err(Error::InvalidArgument(
                "candidates must be at least 1".into(),
            ));
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "sigma {} must be positive (a fraction of the diameter)",
                self.sigma
            )));
        }
        if !(self.min_confidence.is_finite() && (0.0..1.0).contains(&self.min_confidence)) {
            return Err(Error::InvalidArgument(format!(
                "min_confidence {} must lie in [0, 1)",
                self.min_confidence
            )));
        }
        Ok(())
    }
}

/// The most candidate assignments the dense affinity may hold (8 bytes each, squared:
/// 288 MB at the cap).
pub const MAX_ASSIGNMENTS: usize = 6000;

const POWER_ITERATIONS: usize = 1000;
const POWER_TOLERANCE: f64 = 1e-10;

/// Spectral matching of `a`'s points to `b`'s (the method: the module's docs), one-to-one.
/// Both point sets need their geodesic distances and features of one width; refused with an
/// invalid-argument error otherwise or for invalid `params`, and with a too-large error
/// beyond [`MAX_ASSIGNMENTS`] candidate assignments.
pub fn spectral_matches(a: &PointSet, b: &PointSet, params: &SpectralParams) -> Result<Vec<Match>> {
    a.validate("first shape", true)?;
    b.validate("second shape", true)?;
    same_dim(a, b)?;
    params.validate()?;
    let c = params.candidates.min(b.len());
    let near = nearest(a, b, c, |_, _| false);
    // Assignments, row-major by source point.
    let mut assign: Vec<(u32, u32, f64)> = Vec::with_capacity(a.len() * c);
    for (i, best) in near.iter().enumerate() {
        for &(j, d2) in best {
            assign.push((i as u32, j, d2));
        }
    }
    let l = assign.len();
    if l > MAX_ASSIGNMENTS {
        return Err(Error::TooLarge(format!(
            "{l} candidate assignments exceed {MAX_ASSIGNMENTS}: use fewer points or candidates"
        )));
    }
    let mut d2s: Vec<f64> = assign.iter().map(|x| x.2).collect();
    d2s.sort_by(f64::total_cmp);
    let scale = d2s[l / 2].max(f64::MIN_POSITIVE);
    let (sigma2, cutoff) = (params.sigma * params.sigma, 3.0 * params.sigma);
    let mut m = vec![0.0f64; l * l];
    m.par_chunks_mut(l).enumerate().for_each(|(p, row)| {
        let (ia, ja, d2) = assign[p];
        for (q, &(ib, jb, _)) in assign.iter().enumerate() {
            row[q] = if p == q {
                (-d2 / scale).exp()
            } else if ia == ib || ja == jb {
                0.0
            } else {
                let delta = a.g(ia as usize, ib as usize) - b.g(ja as usize, jb as usize);
                if delta.abs() < cutoff {
                    (-delta * delta / sigma2).exp()
                } else {
                    0.0
                }
            };
        }
    });
    let x = principal_eigenvector(&m, l);
    let top = x.iter().cloned().fold(0.0, f64::max);
    let mut order: Vec<usize> = (0..l).collect();
    order.sort_by(|&p, &q| x[q].total_cmp(&x[p]).then(p.cmp(&q)));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut out = Vec::with_capacity(a.len());
    for p in order {
        if top <= 0.0 || x[p] < params.min_confidence * top {
            break;
        }
        let (i, j, _) = assign[p];
        if used_a[i as usize] || used_b[j as usize] {
            continue;
        }
        used_a[i as usize] = true;
        used_b[j as usize] = true;
        out.push(Match {
            source: i,
            target: j,
            confidence: x[p] / top,
        });
    }
    if params.fill_unmatched {
        for (i, best) in near.iter().enumerate() {
            if !used_a[i] {
                out.push(Match {
                    source: i as u32,
                    target: best[0].0,
                    confidence: 0.0,
                });
            }
        }
    }
    out.sort_by_key(|m| m.source);
    Ok(out)
}

/// The Perron vector of the non-negative symmetric `l x l` matrix `m`, by power
/// iteration from the uniform vector (rows in parallel, each summed in order).
fn principal_eigenvector(m: &[f64], l: usize) -> Vec<f64> {
    let mut x = vec![1.0 / (l as f64).sqrt(); l];
    let mut y = vec![0.0; l];
    for _ in 0..POWER_ITERATIONS {
        y.par_iter_mut()
            .zip(m.par_chunks(l))
            .for_each(|(yi, row)| *yi = row.iter().zip(&x).map(|(a, b)| a * b).sum());
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return vec![0.0; l];
        }
        let mut change = 0.0f64;
        for (xi, yi) in x.iter_mut().zip(&y) {
            let v = yi / norm;
            change = change.max((v - *xi).abs());
            *xi = v;
        }
        if change < POWER_TOLERANCE {
            break;
        }
    }
    x
}
