//! A shape's descriptor from its local features: the bag of words (the mean of its
//! feature points' soft assignments to a [`Vocabulary`]'s words, so it sums to 1, each
//! farthest point sample weighing the same: the samples spread evenly over the surface),
//! and the histogram distances between two descriptors.

use crate::error::{Error, Result};
use crate::extract::{FeatureKind, Features};

use super::vocabulary::Vocabulary;

/// How two descriptors are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum HistogramDistance {
    /// `1/2 sum_w (a_w - b_w)^2 / (a_w + b_w)` (terms with `a_w + b_w = 0` are 0), in
    /// `[0, 1]` for histograms summing to 1. The default.
    #[default]
    ChiSquared,
    /// `sum_w |a_w - b_w|`, in `[0, 2]`.
    L1,
}

impl HistogramDistance {
    /// The distance's name in files and messages (`chi2`, `l1`).
    pub fn name(self) -> &'static str {
        match self {
            HistogramDistance::ChiSquared => "chi2",
            HistogramDistance::L1 => "l1",
        }
    }

    /// The distance of a name as [`HistogramDistance::name`] gives it; `None` if unknown.
    pub fn from_name(name: &str) -> Option<HistogramDistance> {
        match name {
            "chi2" => Some(HistogramDistance::ChiSquared),
            "l1" => Some(HistogramDistance::L1),
            _ => None,
        }
    }

    /// The distance between two descriptors of the same length.
    pub fn between(self, a: &[f64], b: &[f64]) -> f64 {
        match self {
            HistogramDistance::ChiSquared => {
                0.5 * a
                    .iter()
                    .zip(b)
                    .map(|(&x, &y)| {
                        let s = x + y;
                        if s > 0.0 {
                            (x - y) * (x - y) / s
                        } else {
                            0.0
                        }
                    })
                    .sum::<f64>()
            }
            HistogramDistance::L1 => a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum(),
        }
    }
}

/// Checks that `features` can be described with `vocabulary`: the same kind, the same
/// model (when both know theirs), the same width, at least one point, finite values.
pub fn check_features(vocabulary: &Vocabulary, features: &Features, what: &str) -> Result<()> {
    if let Some(kind) = features.kind {
        if kind != vocabulary.kind {
            return Err(Error::InvalidArgument(format!(
                "{what} are {} features but the vocabulary was learned from {} features",
                kind_name(kind),
                kind_name(vocabulary.kind)
            )));
        }
    }
    if features.model_id != 0
        && vocabulary.model_id != 0
        && features.model_id != vocabulary.model_id
    {
        return Err(Error::InvalidArgument(format!(
            "{what} were extracted by another model (id {:016x}) than the vocabulary's \
             training features (id {:016x}): extract them with the same model",
            features.model_id, vocabulary.model_id
        )));
    }
    if features.dim != vocabulary.dim {
        return Err(Error::InvalidArgument(format!(
            "{what} have {} values per point, the vocabulary {}",
            features.dim, vocabulary.dim
        )));
    }
    if features.is_empty() || features.data.len() != features.len() * features.dim {
        return Err(Error::InvalidArgument(format!(
            "{what} hold no feature point (or their data do not match their count)"
        )));
    }
    if features.data.iter().any(|x| !x.is_finite()) {
        return Err(Error::InvalidArgument(format!(
            "{what} hold a non-finite value"
        )));
    }
    Ok(())
}

pub(crate) fn kind_name(kind: FeatureKind) -> &'static str {
    match kind {
        FeatureKind::Ldf => "LDF",
        FeatureKind::LgaBof => "LGA-BoF",
        FeatureKind::Sihks => "SI-HKS",
    }
}

/// The bag of words of `features` (length `vocabulary.words()`, summing to 1).
/// Deterministic whatever the thread count (each point's assignment is computed alone,
/// the sum is sequential in point order).
pub fn bag_of_words(vocabulary: &Vocabulary, features: &Features) -> Result<Vec<f64>> {
    check_features(vocabulary, features, "the features")?;
    let k = vocabulary.words();
    let theta = vocabulary.assign(&features.data);
    let n = features.len();
    let mut bag = vec![0.0; k];
    for row in theta.chunks_exact(k) {
        for (b, t) in bag.iter_mut().zip(row) {
            *b += t;
        }
    }
    bag.iter_mut().for_each(|b| *b /= n as f64);
    Ok(bag)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_are_zero_on_equal_and_maximal_on_disjoint_histograms() {
        let a = [0.5, 0.5, 0.0];
        let b = [0.0, 0.0, 1.0];
        for d in [HistogramDistance::ChiSquared, HistogramDistance::L1] {
            assert_eq!(d.between(&a, &a), 0.0);
            assert!((d.between(&a, &b) - d.between(&b, &a)).abs() < 1e-15);
        }
        assert!((HistogramDistance::ChiSquared.between(&a, &b) - 1.0).abs() < 1e-12);
        assert!((HistogramDistance::L1.between(&a, &b) - 2.0).abs() < 1e-12);
        assert_eq!(
            HistogramDistance::from_name("chi2"),
            Some(HistogramDistance::ChiSquared)
        );
        assert_eq!(HistogramDistance::from_name("x"), None);
    }
}
