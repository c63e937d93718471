//! Soft quantization against the words (method.md §3):
//! `theta_i(x) = exp(-|x - c_i|^2 / (k_BoF sigma_min^2)) / sum_j (...)`, with
//! `sigma_min` the smallest distance between two words. Euclidean, as the paper; the
//! words' Minkowski feature weights shape the clustering only.

use rayon::prelude::*;

use crate::error::{Error, Result};

/// The default `k_BoF` (the paper names none), by measurement
/// (`cargo run --release --example codebook_study`: a K = 100 codebook from SCAPE
/// mesh000-004, raw LGA-BoF matching of 400 FPS points on three test pairs, 1200
/// matches, fraction within 0.08 D strict / mirror-tolerant): 0.25: 49.5% / 86.7%,
/// 0.5: 49.2% / 86.2%, **1: 49.0% / 85.9%**, 2: 46.4% / 84.8%, 4: 47.1% / 88.0%,
/// 8: 46.8% / 89.7%. 0.25 to 1 tie within the noise (about 1.4 points at 1200
/// matches); wider loses strict accuracy. 1 is kept: a vertex then effectively uses 2.1
/// words (exp of the entropy of `theta`), so `theta` varies smoothly across word
/// boundaries instead of being nearly hard. Spectral matching on the same bags
/// (`examples/model_study.rs`): 52.8% /
/// 88.4%.
pub const DEFAULT_K_BOF: f64 = 1.0;

/// Exponents beyond this give a zero share (see [`soft_assign`]).
const CUTOFF: f64 = 40.0;

/// The smallest Euclidean distance between two of the `k` words (`k x dim`, row-major).
/// Refuses fewer than two words, and words that coincide (the quantization width would
/// be 0).
pub fn sigma_min(words: &[f64], dim: usize) -> Result<f64> {
    let k = words.len() / dim.max(1);
    if k < 2 {
        return Err(Error::InvalidArgument(
            "the soft quantization needs at least 2 words".into(),
        ));
    }
    let mut best = f64::INFINITY;
    for a in 0..k {
        for b in a + 1..k {
            let d2: f64 = (0..dim)
                .map(|v| (words[a * dim + v] - words[b * dim + v]).powi(2))
                .sum();
            best = best.min(d2);
        }
    }
    let s = best.sqrt();
    if !(s.is_finite() && s > 1e-12) {
        return Err(Error::Numerical(format!(
            "two words coincide (smallest distance {s}): the soft quantization would be degenerate"
        )));
    }
    Ok(s)
}

/// Soft assignments of `rows` (`n x dim`, already scaled) to the `k` words: `n x k`,
/// each row non-negative and summing to 1. Each exponent is shifted by the nearest
/// word's, so nothing underflows to an all-zero row however far `x` lies; shares below
/// `e^-CUTOFF` of the nearest word's are set to 0 (they cannot change an `f32` bag, and
/// as subnormal numbers they would slow every product they enter a hundredfold).
pub fn soft_assign(words: &[f64], dim: usize, width2: f64, rows: &[f64]) -> Vec<f64> {
    let k = words.len() / dim;
    let n = rows.len() / dim;
    let mut theta = vec![0.0; n * k];
    theta
        .par_chunks_mut(k)
        .zip(rows.par_chunks(dim))
        .with_min_len(256)
        .for_each(|(t, x)| {
            let mut nearest = f64::INFINITY;
            for (c, ti) in words.chunks_exact(dim).zip(t.iter_mut()) {
                let d2: f64 = c.iter().zip(x).map(|(c, x)| (x - c) * (x - c)).sum();
                *ti = d2;
                nearest = nearest.min(d2);
            }
            let mut sum = 0.0;
            for ti in t.iter_mut() {
                let x = (*ti - nearest) / width2;
                *ti = if x < CUTOFF { (-x).exp() } else { 0.0 };
                sum += *ti;
            }
            for ti in t.iter_mut() {
                *ti /= sum;
            }
        });
    theta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_sum_to_one_even_far_away() {
        let words = [0.0, 0.0, 1.0, 0.0, 0.0, 2.0];
        assert_eq!(sigma_min(&words, 2).unwrap(), 1.0);
        let rows = [0.0, 0.0, 1e6, 1e6, 0.5, 0.0];
        let t = soft_assign(&words, 2, 1.0, &rows);
        for r in t.chunks(3) {
            assert!((r.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(r.iter().all(|x| x.is_finite() && *x >= 0.0));
        }
        // Midway between two words: equal shares; the third far less.
        assert!((t[6] - t[7]).abs() < 1e-12 && t[8] < t[6]);
        assert!(sigma_min(&[1.0, 1.0, 1.0, 1.0], 2).is_err());
        assert!(sigma_min(&[1.0, 1.0], 2).is_err());
    }
}
