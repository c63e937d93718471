//! Scoring as the paper does (docs/results.md, "How the harness scores"): per match
//! the geodesic error on the target between the predicted and the true vertex, over the target's diameter (or sqrt of its area);
//! the cumulative curve of those errors, averaged over a class's pairs, then over
//! classes. Mirror-tolerant: the better of the true vertex and its mirror image.

use std::collections::BTreeMap;

/// The curves' thresholds: `0, 0.0025, ..., 0.25`.
pub const STEPS: usize = 100;
pub const X_MAX: f64 = 0.25;

pub fn thresholds() -> impl Iterator<Item = f64> {
    (0..=STEPS).map(|k| X_MAX * k as f64 / STEPS as f64)
}

/// The fraction of `errors` at or below each threshold.
pub fn curve(errors: &[f64]) -> Vec<f64> {
    let mut sorted = errors.to_vec();
    sorted.sort_by(f64::total_cmp);
    thresholds()
        .map(|r| sorted.partition_point(|&e| e <= r + 1e-12) as f64 / sorted.len().max(1) as f64)
        .collect()
}

/// The fraction of `errors` at or below `r`.
pub fn fraction(errors: &[f64], r: f64) -> f64 {
    errors.iter().filter(|&&e| e <= r).count() as f64 / errors.len().max(1) as f64
}

/// What one curve is of.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Key {
    pub feature: &'static str,
    pub method: &'static str,
    /// "D" (geodesic diameter) or "sqrtA".
    pub unit: &'static str,
    pub mirror_tolerant: bool,
}

/// Every pair's errors, by curve and class.
#[derive(Default)]
pub struct Tally {
    pub errors: BTreeMap<Key, BTreeMap<String, Vec<Vec<f64>>>>,
}

impl Tally {
    pub fn add(&mut self, key: Key, class: &str, errors: Vec<f64>) {
        self.errors
            .entry(key)
            .or_default()
            .entry(class.to_string())
            .or_default()
            .push(errors);
    }

    /// Per class, the mean over its pairs of the curve; and the mean over classes.
    pub fn curves(&self, key: &Key) -> (BTreeMap<String, Vec<f64>>, Vec<f64>) {
        let mut per_class = BTreeMap::new();
        let Some(classes) = self.errors.get(key) else {
            return (per_class, vec![0.0; STEPS + 1]);
        };
        for (class, pairs) in classes {
            let mut mean = vec![0.0; STEPS + 1];
            for e in pairs {
                for (m, c) in mean.iter_mut().zip(curve(e)) {
                    *m += c / pairs.len() as f64;
                }
            }
            per_class.insert(class.clone(), mean);
        }
        let mut all = vec![0.0; STEPS + 1];
        for c in per_class.values() {
            for (a, x) in all.iter_mut().zip(c) {
                *a += x / per_class.len() as f64;
            }
        }
        (per_class, all)
    }

    /// The class-averaged fraction at or below `r` (exact, not read off the curve).
    pub fn at(&self, key: &Key, r: f64) -> f64 {
        let Some(classes) = self.errors.get(key) else {
            return f64::NAN;
        };
        classes
            .values()
            .map(|pairs| pairs.iter().map(|e| fraction(e, r)).sum::<f64>() / pairs.len() as f64)
            .sum::<f64>()
            / classes.len() as f64
    }

    /// The class-averaged mean error.
    pub fn mean_error(&self, key: &Key) -> f64 {
        let Some(classes) = self.errors.get(key) else {
            return f64::NAN;
        };
        classes
            .values()
            .map(|pairs| {
                pairs
                    .iter()
                    .map(|e| e.iter().sum::<f64>() / e.len().max(1) as f64)
                    .sum::<f64>()
                    / pairs.len() as f64
            })
            .sum::<f64>()
            / classes.len() as f64
    }
}
