//! The recognizer file: the library's container ([`crate::container`], a safetensors
//! file with checksummed metadata) of kind `recognizer`, format version 1.
//!
//! | tensor | type, shape | holds |
//! |---|---|---|
//! | `vocabulary.mean`, `vocabulary.scale` | F64 `[dim]` | the features' standardization |
//! | `vocabulary.centres` | F64 `[words, dim]` | the words |
//! | `train.descriptors` | F64 `[n, words]` | the training shapes' bags of words |
//! | `train.labels` | U32 `[n]` | their labels |
//! | `logistic.mean`, `logistic.scale` | F64 `[words]` | (logistic only) |
//! | `logistic.weights` | F64 `[classes, words + 1]` | (logistic only) |
//!
//! Metadata: `feature_kind` (`ldf`, `lgabof`, `sihks`), `model_id` (decimal),
//! `sigma`, `classifier` (`nearest`, `logistic`), `metric` (`chi2`, `l1`),
//! `temperature`, `class_count`, `class_<i>` (the names). Every field is validated
//! at load: shapes, finite values, positive scales and widths, histograms that are
//! non-negative and sum to 1, labels in range, every class trained, distinct non-empty
//! names; a file that fails is refused with [`Error::Format`].

use std::path::Path;

use crate::container::{TensorData, TensorFile};
use crate::error::{try_copy, Error, Result};
use crate::extract::FeatureKind;

use super::classifier::{ClassifierKind, Logistic};
use super::descriptor::HistogramDistance;
use super::vocabulary::Vocabulary;
use super::{check_labels, Recognizer};

/// The container kind of a recognizer file.
pub const RECOGNIZER_KIND: &str = "recognizer";
/// The recognizer file's format version written (and the newest read).
pub const RECOGNIZER_FORMAT_VERSION: u32 = 1;

/// The most words, values per feature and classes a file may claim (far above any use;
/// they bound what a corrupted file can make the loader allocate).
const MAX_WORDS: usize = 4096;
const MAX_DIM: usize = 1 << 20;
const MAX_CLASSES: usize = 1 << 16;

fn kind_code(kind: FeatureKind) -> &'static str {
    match kind {
        FeatureKind::Ldf => "ldf",
        FeatureKind::LgaBof => "lgabof",
        FeatureKind::Sihks => "sihks",
    }
}

fn bad(msg: String) -> Error {
    Error::Format(format!("recognizer file: {msg}"))
}

fn finite(name: &str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(bad(format!("{name}[{i}] is not finite"))),
        None => Ok(()),
    }
}

impl Recognizer {
    /// The recognizer as a container file (tensors and metadata, see the module notes).
    pub fn to_file(&self) -> TensorFile {
        let v = &self.vocabulary;
        let words = v.words();
        let mut f = TensorFile::new(RECOGNIZER_KIND, RECOGNIZER_FORMAT_VERSION);
        f.set_meta("feature_kind", kind_code(v.kind));
        f.set_meta("model_id", v.model_id);
        f.set_meta("sigma", v.sigma);
        f.set_meta("classifier", self.classifier.name());
        f.set_meta("metric", self.metric.name());
        f.set_meta("temperature", self.temperature);
        f.set_meta("class_count", self.classes.len());
        for (i, c) in self.classes.iter().enumerate() {
            f.set_meta(&format!("class_{i}"), c);
        }
        f.put("vocabulary.mean", &[v.dim], TensorData::F64(v.mean.clone()));
        f.put(
            "vocabulary.scale",
            &[v.dim],
            TensorData::F64(v.scale.clone()),
        );
        f.put(
            "vocabulary.centres",
            &[words, v.dim],
            TensorData::F64(v.centres.clone()),
        );
        f.put(
            "train.descriptors",
            &[self.labels.len(), words],
            TensorData::F64(self.descriptors.clone()),
        );
        f.put(
            "train.labels",
            &[self.labels.len()],
            TensorData::U32(self.labels.clone()),
        );
        if let Some(lr) = &self.logistic {
            f.put("logistic.mean", &[words], TensorData::F64(lr.mean.clone()));
            f.put(
                "logistic.scale",
                &[words],
                TensorData::F64(lr.scale.clone()),
            );
            f.put(
                "logistic.weights",
                &[lr.classes, words + 1],
                TensorData::F64(lr.weights.clone()),
            );
        }
        f
    }

    /// The recognizer of a parsed container file, every field validated
    /// ([`Error::Format`] otherwise).
    pub fn from_file(f: &TensorFile) -> Result<Recognizer> {
        let kind = match f.meta("feature_kind")? {
            "ldf" => FeatureKind::Ldf,
            "lgabof" => FeatureKind::LgaBof,
            "sihks" => FeatureKind::Sihks,
            other => return Err(bad(format!("unknown feature kind '{other}'"))),
        };
        let model_id: u64 = f.meta_parse("model_id")?;
        let sigma: f64 = f.meta_parse("sigma")?;
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(bad(format!("sigma is {sigma}")));
        }
        let classifier = ClassifierKind::from_name(f.meta("classifier")?).ok_or_else(|| {
            bad(format!(
                "unknown classifier '{}'",
                f.meta("classifier").unwrap_or("")
            ))
        })?;
        let metric = HistogramDistance::from_name(f.meta("metric")?).ok_or_else(|| {
            bad(format!(
                "unknown metric '{}'",
                f.meta("metric").unwrap_or("")
            ))
        })?;
        let temperature: f64 = f.meta_parse("temperature")?;
        if !(temperature > 0.0 && temperature.is_finite()) {
            return Err(bad(format!("temperature is {temperature}")));
        }
        let class_count: usize = f.meta_parse("class_count")?;
        if !(2..=MAX_CLASSES).contains(&class_count) {
            return Err(bad(format!("class_count is {class_count}")));
        }
        let classes = (0..class_count)
            .map(|i| f.meta(&format!("class_{i}")).map(str::to_string))
            .collect::<Result<Vec<_>>>()?;
        let centres_shape = f.shape("vocabulary.centres")?.to_vec();
        let [words, dim] = centres_shape[..] else {
            return Err(bad("vocabulary.centres is not a matrix".into()));
        };
        if !(2..=MAX_WORDS).contains(&words) || !(1..=MAX_DIM).contains(&dim) {
            return Err(bad(format!("{words} words of {dim} values")));
        }
        let centres = try_copy(f.f64("vocabulary.centres", &[words, dim])?)?;
        let mean = try_copy(f.f64("vocabulary.mean", &[dim])?)?;
        let scale = try_copy(f.f64("vocabulary.scale", &[dim])?)?;
        finite("vocabulary.centres", &centres)?;
        finite("vocabulary.mean", &mean)?;
        if let Some(i) = scale.iter().position(|s| !(*s > 0.0 && s.is_finite())) {
            return Err(bad(format!(
                "vocabulary.scale[{i}] is not a positive number"
            )));
        }
        let label_shape = f.shape("train.labels")?.to_vec();
        let [n] = label_shape[..] else {
            return Err(bad("train.labels is not a vector".into()));
        };
        let labels = try_copy(f.u32("train.labels", &[n])?)?;
        let descriptors = try_copy(f.f64("train.descriptors", &[n, words])?)?;
        check_labels(n, &labels, &classes).map_err(|e| bad(e.message().to_string()))?;
        for (i, d) in descriptors.chunks_exact(words).enumerate() {
            let sum: f64 = d.iter().sum();
            if d.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || (sum - 1.0).abs() > 1e-6 {
                return Err(bad(format!(
                    "training descriptor {i} is not a histogram (non-negative, summing to 1)"
                )));
            }
        }
        let logistic = match classifier {
            ClassifierKind::NearestClass => None,
            ClassifierKind::Logistic => {
                let lmean = try_copy(f.f64("logistic.mean", &[words])?)?;
                let lscale = try_copy(f.f64("logistic.scale", &[words])?)?;
                let weights = try_copy(f.f64("logistic.weights", &[class_count, words + 1])?)?;
                finite("logistic.mean", &lmean)?;
                finite("logistic.weights", &weights)?;
                if let Some(i) = lscale.iter().position(|s| !(*s > 0.0 && s.is_finite())) {
                    return Err(bad(format!("logistic.scale[{i}] is not a positive number")));
                }
                Some(Logistic {
                    classes: class_count,
                    words,
                    mean: lmean,
                    scale: lscale,
                    weights,
                })
            }
        };
        Ok(Recognizer {
            vocabulary: Vocabulary {
                kind,
                model_id,
                dim,
                mean,
                scale,
                centres,
                sigma,
            },
            classes,
            descriptors,
            labels,
            classifier,
            metric,
            temperature,
            logistic,
        })
    }

    /// Writes the recognizer file (atomically: a temporary sibling, then a rename).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.to_file().save(path.as_ref())
    }

    /// Reads a recognizer file: [`Error::Io`], [`Error::Format`] (truncated, corrupted,
    /// another kind of file, a field that fails validation), [`Error::Unsupported`] (a
    /// newer format version).
    pub fn load(path: impl AsRef<Path>) -> Result<Recognizer> {
        Recognizer::from_file(&TensorFile::load(
            path.as_ref(),
            RECOGNIZER_KIND,
            RECOGNIZER_FORMAT_VERSION,
        )?)
    }

    /// Parses a recognizer file's bytes, with the errors of [`Recognizer::load`] but
    /// [`Error::Io`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Recognizer> {
        Recognizer::from_file(&TensorFile::from_bytes(
            bytes,
            RECOGNIZER_KIND,
            RECOGNIZER_FORMAT_VERSION,
        )?)
    }

    /// The recognizer file's bytes, as [`Recognizer::save`] writes them.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        self.to_file().to_bytes()
    }
}
