//! The classifiers on shape descriptors: the nearest class (the distance of a query to
//! its nearest training descriptor of each class) and multinomial logistic regression on
//! the descriptors' square roots (the Hellinger map, which makes a linear model's dot
//! product the Bhattacharyya similarity of two histograms), centred and scaled by one
//! common spread.
//! Both are deterministic: fixed iteration counts, sequential sums.

use crate::error::{Error, Result};

use super::descriptor::HistogramDistance;

/// Which classifier a recognizer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ClassifierKind {
    /// The class of the nearest training descriptor ([`HistogramDistance`]).
    NearestClass,
    /// Multinomial logistic regression ([`LogisticParams`]). The default: it measured
    /// better than the nearest class in every row of `docs/recognition.md` but one.
    #[default]
    Logistic,
}

impl ClassifierKind {
    /// The classifier's name in files and messages (`nearest`, `logistic`).
    pub fn name(self) -> &'static str {
        match self {
            ClassifierKind::NearestClass => "nearest",
            ClassifierKind::Logistic => "logistic",
        }
    }
    /// The classifier of a name as [`ClassifierKind::name`] gives it; `None` if unknown.
    pub fn from_name(name: &str) -> Option<ClassifierKind> {
        match name {
            "nearest" => Some(ClassifierKind::NearestClass),
            "logistic" => Some(ClassifierKind::Logistic),
            _ => None,
        }
    }
}

/// How the logistic regression is trained: full-batch accelerated gradient descent
/// (Nesterov) on the mean cross-entropy plus `l2 / 2 |W|^2` (the biases excluded), a
/// fixed number of steps of size `1 / L` for `L` the bound `1/2 mean |x|^2 + l2` of the
/// loss's curvature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogisticParams {
    /// Default 1e-2.
    pub l2: f64,
    /// Default 500.
    pub iterations: usize,
}

impl Default for LogisticParams {
    fn default() -> Self {
        LogisticParams {
            l2: 1e-2,
            iterations: 500,
        }
    }
}

impl LogisticParams {
    /// Checks `l2` (finite, `>= 0`) and `iterations` (1 to 1,000,000);
    /// `Error::InvalidArgument` otherwise.
    pub fn validate(&self) -> Result<()> {
        if !(self.l2 >= 0.0 && self.l2.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "logistic l2 is {}: use a finite number >= 0",
                self.l2
            )));
        }
        if self.iterations == 0 || self.iterations > 1_000_000 {
            return Err(Error::InvalidArgument(format!(
                "logistic iterations is {}: use 1 to 1000000",
                self.iterations
            )));
        }
        Ok(())
    }
}

/// A trained logistic regression: `scores = softmax(W [z; 1])`, `z` the standardized
/// square-rooted descriptor.
#[derive(Clone, Debug, PartialEq)]
pub struct Logistic {
    /// Number of classes (rows of `weights`).
    pub classes: usize,
    /// Words per descriptor (the input width).
    pub words: usize,
    /// Per-word mean of the training descriptors' square roots, and their scale (one
    /// value, the root mean variance over the words, repeated per word).
    pub mean: Vec<f64>,
    /// The scale dividing the centred square roots, per word.
    pub scale: Vec<f64>,
    /// `classes x (words + 1)`, row-major, the bias last.
    pub weights: Vec<f64>,
}

impl Logistic {
    /// Trains on `n` descriptors (`n x words`) with labels in `0..classes`.
    pub fn train(
        descriptors: &[f64],
        labels: &[u32],
        words: usize,
        classes: usize,
        params: &LogisticParams,
    ) -> Result<Logistic> {
        params.validate()?;
        let n = labels.len();
        let roots: Vec<f64> = descriptors.iter().map(|x| x.max(0.0).sqrt()).collect();
        let mut mean = vec![0.0; words];
        for r in roots.chunks_exact(words) {
            mean.iter_mut().zip(r).for_each(|(m, x)| *m += x);
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        let mut var = vec![0.0; words];
        for r in roots.chunks_exact(words) {
            for ((v, x), m) in var.iter_mut().zip(r).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        // One scale for every word (the root mean variance): per-word scaling would
        // blow rare words' noise up to the size of the frequent words' signal.
        let spread = (var.iter().sum::<f64>() / (n * words) as f64)
            .sqrt()
            .max(1e-12);
        let scale = vec![spread; words];
        let mut model = Logistic {
            classes,
            words,
            mean,
            scale,
            weights: vec![0.0; classes * (words + 1)],
        };
        let x: Vec<f64> = roots
            .chunks_exact(words)
            .flat_map(|r| {
                let mut z = model.standardize_roots(r);
                z.push(1.0);
                z
            })
            .collect();
        let cols = words + 1;
        let mean_sq = x.iter().map(|v| v * v).sum::<f64>() / n as f64;
        let step = 1.0 / (0.5 * mean_sq + params.l2);
        let mut w = model.weights.clone();
        let mut w_prev = w.clone();
        let mut grad = vec![0.0; w.len()];
        let mut p = vec![0.0; classes];
        for it in 0..params.iterations {
            // Nesterov look-ahead point.
            let mom = it as f64 / (it as f64 + 3.0);
            let y: Vec<f64> = w
                .iter()
                .zip(&w_prev)
                .map(|(a, b)| a + mom * (a - b))
                .collect();
            grad.iter_mut().for_each(|g| *g = 0.0);
            for (i, xi) in x.chunks_exact(cols).enumerate() {
                softmax_scores(&y, xi, classes, &mut p);
                p[labels[i] as usize] -= 1.0;
                for c in 0..classes {
                    let g = &mut grad[c * cols..(c + 1) * cols];
                    for (gv, xv) in g.iter_mut().zip(xi) {
                        *gv += p[c] * xv;
                    }
                }
            }
            w_prev.copy_from_slice(&w);
            for c in 0..classes {
                for j in 0..cols {
                    let idx = c * cols + j;
                    let reg = if j < words { params.l2 * y[idx] } else { 0.0 };
                    w[idx] = y[idx] - step * (grad[idx] / n as f64 + reg);
                }
            }
        }
        if w.iter().any(|v| !v.is_finite()) {
            return Err(Error::Numerical(
                "logistic regression diverged (non-finite weights)".into(),
            ));
        }
        model.weights = w;
        Ok(model)
    }

    fn standardize_roots(&self, roots: &[f64]) -> Vec<f64> {
        roots
            .iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((x, m), s)| (x - m) / s)
            .collect()
    }

    /// The class probabilities of one descriptor.
    pub fn scores(&self, descriptor: &[f64]) -> Vec<f64> {
        let roots: Vec<f64> = descriptor.iter().map(|x| x.max(0.0).sqrt()).collect();
        let mut z = self.standardize_roots(&roots);
        z.push(1.0);
        let mut p = vec![0.0; self.classes];
        softmax_scores(&self.weights, &z, self.classes, &mut p);
        p
    }
}

/// `p = softmax(W x)` for `W` (`classes x x.len()`).
fn softmax_scores(w: &[f64], x: &[f64], classes: usize, p: &mut [f64]) {
    let cols = x.len();
    for (c, pc) in p.iter_mut().enumerate().take(classes) {
        *pc = w[c * cols..(c + 1) * cols]
            .iter()
            .zip(x)
            .map(|(a, b)| a * b)
            .sum();
    }
    let max = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut total = 0.0;
    for v in p.iter_mut() {
        *v = (*v - max).exp();
        total += *v;
    }
    p.iter_mut().for_each(|v| *v /= total);
}

/// Per class, the distance of `query` to the nearest of its training descriptors.
pub fn class_distances(
    query: &[f64],
    descriptors: &[f64],
    labels: &[u32],
    classes: usize,
    metric: HistogramDistance,
) -> Vec<f64> {
    let words = query.len();
    let mut best = vec![f64::INFINITY; classes];
    for (d, &l) in descriptors.chunks_exact(words).zip(labels) {
        let v = metric.between(query, d);
        let b = &mut best[l as usize];
        if v < *b {
            *b = v;
        }
    }
    best
}

/// Scores from per-class distances: `softmax(-d / t)`, `t` the recognizer's temperature
/// (the median distance of a training descriptor to its nearest other one of its
/// class), so that the nearest class scores highest and the scores sum to 1.
pub fn scores_from_distances(distances: &[f64], temperature: f64) -> Vec<f64> {
    let min = distances.iter().copied().fold(f64::INFINITY, f64::min);
    let e: Vec<f64> = distances
        .iter()
        .map(|&d| (-(d - min) / temperature).exp())
        .collect();
    let total: f64 = e.iter().sum();
    e.iter().map(|v| v / total).collect()
}

/// The index of the highest score (ties: the lowest index).
pub fn argmax(scores: &[f64]) -> usize {
    let mut best = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > scores[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logistic_regression_separates_two_histogram_classes() {
        // Class 0 heavy on word 0, class 1 on word 2, with some jitter.
        let mut d = Vec::new();
        let mut l = Vec::new();
        for i in 0..10 {
            let e = i as f64 * 0.01;
            if i % 2 == 0 {
                d.extend([0.6 + e, 0.3 - e, 0.1]);
                l.push(0);
            } else {
                d.extend([0.1, 0.3 - e, 0.6 + e]);
                l.push(1);
            }
        }
        let m = Logistic::train(&d, &l, 3, 2, &LogisticParams::default()).unwrap();
        assert!(m.scores(&[0.7, 0.2, 0.1])[0] > 0.9);
        assert!(m.scores(&[0.1, 0.2, 0.7])[1] > 0.9);
        let s = m.scores(&[0.3, 0.4, 0.3]);
        assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn distance_scores_rank_the_nearest_class_first() {
        let s = scores_from_distances(&[0.3, 0.1, 0.2], 0.05);
        assert_eq!(argmax(&s), 1);
        assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(argmax(&[0.5, 0.5]), 0);
    }
}
