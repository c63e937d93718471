//! Shape recognition and retrieval with local features (the paper's section 4.3, after
//! Shape Google, Bronstein et al. 2011): a [`Vocabulary`] of feature words learned from
//! training shapes, each shape's bag of words as its descriptor
//! ([`descriptor::bag_of_words`]), and a [`Recognizer`] (the vocabulary, the training
//! shapes' descriptors and labels, the class names, and a classifier: the nearest class
//! by a histogram distance, or multinomial logistic regression), saved and loaded as a
//! file of kind `recognizer` ([`mod@file`]). [`retrieval`] scores a collection as the shape
//! retrieval benchmarks do.
//!
//! Works on any feature kind the library extracts ([`FeatureKind`]): LDF, LGA-BoF,
//! SI-HKS; the features of one recognizer must all be of one kind and one model.

pub mod classifier;
pub mod descriptor;
pub mod file;
pub mod retrieval;
pub mod vocabulary;

pub use classifier::{ClassifierKind, LogisticParams};
pub use descriptor::HistogramDistance;
pub use retrieval::{retrieval_scores, RetrievalScores};
pub use vocabulary::{Vocabulary, VocabularyParams};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::extract::{FeatureKind, Features};
use crate::progress::{Progress, Span, Tracker};

use classifier::{argmax, class_distances, scores_from_distances, Logistic};
use descriptor::{bag_of_words, check_features, kind_name};

/// How [`Recognizer::train`] works. [`Default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RecognizerParams {
    /// How the vocabulary is learned.
    pub vocabulary: VocabularyParams,
    /// Default [`ClassifierKind::Logistic`].
    pub classifier: ClassifierKind,
    /// The distance of the nearest-class classifier and of [`Recognizer::distance`].
    /// Default chi-squared.
    pub metric: HistogramDistance,
    /// How the logistic regression is trained (for [`ClassifierKind::Logistic`]).
    pub logistic: LogisticParams,
}

/// The answer of [`Recognizer::classify`].
#[derive(Clone, Debug, PartialEq)]
pub struct Classification {
    /// The class index (into [`Recognizer::classes`]) of the highest score.
    pub label: usize,
    /// One score per class, in `[0, 1]`, summing to 1: the logistic regression's
    /// probabilities, or for the nearest class `softmax(-d_c / t)` of the distances to
    /// each class's nearest training descriptor, `t` = [`Recognizer::temperature`].
    pub scores: Vec<f64>,
}

/// A trained recognizer. Immutable; shareable across threads.
#[derive(Clone, Debug, PartialEq)]
pub struct Recognizer {
    /// The vocabulary the shapes' features are quantized by.
    pub vocabulary: Vocabulary,
    /// Class names, indexed by label.
    pub classes: Vec<String>,
    /// The training shapes' descriptors, `n x words`, row-major, and their labels.
    pub descriptors: Vec<f64>,
    /// Per training shape, its label (an index into `classes`).
    pub labels: Vec<u32>,
    /// The classifier [`Recognizer::classify`] uses.
    pub classifier: ClassifierKind,
    /// The distance of the nearest-class classifier and of [`Recognizer::distance`].
    pub metric: HistogramDistance,
    /// The nearest-class scores' temperature: the median distance of a training
    /// descriptor to the nearest other one of its class.
    pub temperature: f64,
    /// The logistic regression, for [`ClassifierKind::Logistic`].
    pub logistic: Option<Logistic>,
}

/// Checks labelled training input; returns the per-class shape counts.
pub(crate) fn check_labels(n: usize, labels: &[u32], classes: &[String]) -> Result<Vec<usize>> {
    if n == 0 {
        return Err(Error::InvalidArgument(
            "no training shapes (the list is empty)".into(),
        ));
    }
    if labels.len() != n {
        return Err(Error::InvalidArgument(format!(
            "{} labels for {n} training shapes",
            labels.len()
        )));
    }
    if classes.len() < 2 {
        return Err(Error::InvalidArgument(format!(
            "{} class: a recognizer needs at least 2 classes",
            classes.len()
        )));
    }
    for (i, name) in classes.iter().enumerate() {
        if name.is_empty() {
            return Err(Error::InvalidArgument(format!(
                "class {i} has an empty name"
            )));
        }
        if let Some(j) = classes[..i].iter().position(|c| c == name) {
            return Err(Error::InvalidArgument(format!(
                "classes {j} and {i} have the same name '{name}'"
            )));
        }
    }
    let mut counts = vec![0usize; classes.len()];
    for (i, &l) in labels.iter().enumerate() {
        match counts.get_mut(l as usize) {
            Some(c) => *c += 1,
            None => {
                return Err(Error::InvalidArgument(format!(
                    "label {l} of shape {i} is out of range (there are {} classes)",
                    classes.len()
                )))
            }
        }
    }
    if let Some(c) = counts.iter().position(|&c| c == 0) {
        return Err(Error::InvalidArgument(format!(
            "class {c} ('{}') has no training shape",
            classes[c]
        )));
    }
    Ok(counts)
}

impl Recognizer {
    /// Trains a recognizer on labelled shapes' features (`labels[i]` indexes `classes`):
    /// the vocabulary on their points (progress 0-85%), their descriptors (85-95%),
    /// the classifier. Errors ([`Error::InvalidArgument`], checked before any work): an
    /// empty list, a label count other than the shape count, fewer than 2 classes, an
    /// empty or repeated class name, a label out of range, a class with no shape,
    /// features of different kinds or models or widths, features with no point or a
    /// non-finite value, parameters out of their domains; then k-means' errors (fewer
    /// distinct feature rows than words), [`Error::Cancelled`]. Deterministic for the
    /// parameters' seed, whatever the thread count.
    pub fn train(
        features: &[&Features],
        labels: &[u32],
        classes: &[String],
        params: &RecognizerParams,
        progress: &dyn Progress,
    ) -> Result<Recognizer> {
        check_labels(features.len(), labels, classes)?;
        params.vocabulary.validate()?;
        params.logistic.validate()?;
        let first = features[0];
        let kind = first.kind.unwrap_or(FeatureKind::Ldf);
        for (i, f) in features.iter().enumerate() {
            if let (Some(fk), Some(k0)) = (f.kind, first.kind) {
                if fk != k0 {
                    return Err(Error::InvalidArgument(format!(
                        "training shape {i} has {} features, shape 0 {}: use one kind",
                        kind_name(fk),
                        kind_name(kind)
                    )));
                }
            }
            if f.model_id != first.model_id {
                return Err(Error::InvalidArgument(format!(
                    "training shape {i}'s features come from another model (id {:016x}) \
                     than shape 0's (id {:016x}): extract them all with one model",
                    f.model_id, first.model_id
                )));
            }
            if f.dim != first.dim || f.is_empty() || f.data.len() != f.len() * f.dim {
                return Err(Error::InvalidArgument(format!(
                    "training shape {i} has {} points of {} values (shape 0: {} values): \
                     features must be non-empty and of one width",
                    f.len(),
                    f.dim,
                    first.dim
                )));
            }
        }
        let tracker = Tracker::new(progress);
        let dim = first.dim;
        // Only the rows k-means will see are gathered (the draw of
        // `VocabularyParams::max_points` over all the shapes' points, in order).
        let total: usize = features.iter().map(|f| f.len()).sum();
        let picked = vocabulary::draw(total, params.vocabulary.max_points, params.vocabulary.seed);
        let mut rows = Vec::with_capacity(picked.len() * dim);
        let mut starts = Vec::with_capacity(features.len());
        let mut at = 0;
        for f in features {
            starts.push(at);
            at += f.len();
        }
        let mut shape = 0;
        for &i in &picked {
            while shape + 1 < starts.len() && starts[shape + 1] <= i {
                shape += 1;
            }
            let r = i - starts[shape];
            rows.extend_from_slice(&features[shape].data[r * dim..(r + 1) * dim]);
        }
        let vocabulary = {
            let span = Span::new(&tracker, 0.0, 0.85);
            let inner = Tracker::new(&span);
            let all_drawn = VocabularyParams {
                max_points: 0,
                ..params.vocabulary.clone()
            };
            Vocabulary::train(
                &rows,
                picked.len(),
                dim,
                kind,
                first.model_id,
                &all_drawn,
                &inner,
            )?
        };
        drop(rows);
        tracker.check("recognizer training")?;
        let bags: Vec<Vec<f64>> = features
            .par_iter()
            .map(|f| bag_of_words(&vocabulary, f))
            .collect::<Result<_>>()?;
        tracker.report(0.95);
        let words = vocabulary.words();
        let descriptors: Vec<f64> = bags.into_iter().flatten().collect();
        let temperature = temperature(&descriptors, labels, words, params.metric);
        let logistic = match params.classifier {
            ClassifierKind::Logistic => Some(Logistic::train(
                &descriptors,
                labels,
                words,
                classes.len(),
                &params.logistic,
            )?),
            ClassifierKind::NearestClass => None,
        };
        tracker.finish("recognizer training")?;
        Ok(Recognizer {
            vocabulary,
            classes: classes.to_vec(),
            descriptors,
            labels: labels.to_vec(),
            classifier: params.classifier,
            metric: params.metric,
            temperature,
            logistic,
        })
    }

    /// The same vocabulary, training descriptors and classes with another classifier
    /// (no k-means rerun): what comparing the classifiers needs. Errors: the logistic
    /// parameters' validation, [`Error::Numerical`] if the regression diverges.
    pub fn with_classifier(
        &self,
        classifier: ClassifierKind,
        logistic: &LogisticParams,
    ) -> Result<Recognizer> {
        let logistic = match classifier {
            ClassifierKind::Logistic => Some(Logistic::train(
                &self.descriptors,
                &self.labels,
                self.words(),
                self.classes.len(),
                logistic,
            )?),
            ClassifierKind::NearestClass => None,
        };
        Ok(Recognizer {
            classifier,
            logistic,
            ..self.clone()
        })
    }

    /// Number of classes.
    pub fn class_count(&self) -> usize {
        self.classes.len()
    }

    /// Words per descriptor.
    pub fn words(&self) -> usize {
        self.vocabulary.words()
    }

    /// A shape's descriptor (its bag of words, summing to 1). Errors
    /// ([`Error::InvalidArgument`]): features of another kind, model or width than the
    /// training features, with no point or a non-finite value.
    pub fn descriptor(&self, features: &Features) -> Result<Vec<f64>> {
        bag_of_words(&self.vocabulary, features)
    }

    /// The distance between two descriptors with the recognizer's metric.
    pub fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        self.metric.between(a, b)
    }

    /// The class of a shape from its features (errors as [`Recognizer::descriptor`]).
    /// A shape of a class absent from training gets the nearest trained class.
    pub fn classify(&self, features: &Features) -> Result<Classification> {
        check_features(&self.vocabulary, features, "the features")?;
        let d = self.descriptor(features)?;
        Ok(self.classify_descriptor(&d))
    }

    /// The class of a descriptor of this recognizer's vocabulary.
    pub fn classify_descriptor(&self, descriptor: &[f64]) -> Classification {
        let scores = match &self.logistic {
            Some(lr) if self.classifier == ClassifierKind::Logistic => lr.scores(descriptor),
            _ => {
                let d = class_distances(
                    descriptor,
                    &self.descriptors,
                    &self.labels,
                    self.classes.len(),
                    self.metric,
                );
                scores_from_distances(&d, self.temperature)
            }
        };
        Classification {
            label: argmax(&scores),
            scores,
        }
    }
}

/// The median distance of a descriptor to the nearest other one of its class (classes
/// of one shape left out); without any, the median distance of all pairs; at least 1e-9.
fn temperature(
    descriptors: &[f64],
    labels: &[u32],
    words: usize,
    metric: HistogramDistance,
) -> f64 {
    let n = labels.len();
    let row = |i: usize| &descriptors[i * words..(i + 1) * words];
    let mut nearest = Vec::new();
    let mut all = Vec::new();
    for i in 0..n {
        let mut best = f64::INFINITY;
        for j in 0..n {
            if i == j {
                continue;
            }
            let d = metric.between(row(i), row(j));
            if j > i {
                all.push(d);
            }
            if labels[i] == labels[j] && d < best {
                best = d;
            }
        }
        if best.is_finite() {
            nearest.push(best);
        }
    }
    let pick = if nearest.is_empty() {
        &mut all
    } else {
        &mut nearest
    };
    if pick.is_empty() {
        return 1.0;
    }
    pick.sort_by(f64::total_cmp);
    pick[pick.len() / 2].max(1e-9)
}
