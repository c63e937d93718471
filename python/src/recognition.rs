//! `ldf.Recognizer`: the library's `recognition::Recognizer` (as the C ABI's
//! `ldf_recognizer_*`): shape classes from local features, a bag of feature words per
//! shape and a classifier on it.

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use ldf::recognition::{ClassifierKind, Recognizer as RsRecognizer, RecognizerParams};
use ldf::Error;

use crate::{progress_callable, run, to_py, Features};

/// A trained shape recognizer: a vocabulary of feature words, one descriptor per
/// shape (its soft bag of words, summing to 1) and a classifier. Immutable; safe to
/// share between threads.
#[pyclass(frozen, module = "ldf._ldf")]
pub(crate) struct Recognizer {
    rec: RsRecognizer,
}

fn descriptor_of(py: Python<'_>, obj: &Bound<'_, PyAny>, words: usize) -> PyResult<Vec<f64>> {
    let a: Vec<f64> = obj.extract().or_else(|_| {
        py.import("numpy")?
            .getattr("asarray")?
            .call1((obj, "float64"))?
            .call_method0("tolist")?
            .extract()
    })?;
    if a.len() != words {
        return Err(PyValueError::new_err(format!(
            "a descriptor of this recognizer has {words} values, got {}",
            a.len()
        )));
    }
    Ok(a)
}

#[pymethods]
impl Recognizer {
    /// Trains on labelled shapes: ``features[i]`` (one shape's features, all from one
    /// model and of one kind) has class ``labels[i]``, an index into ``classes`` (the
    /// class names). ``words``: vocabulary size (default 64); ``classifier``:
    /// ``"logistic"`` (default) or ``"nearest"`` (the nearest class's training shape);
    /// ``seed``: the vocabulary's k-means seed. Progress: vocabulary 0-85%.
    #[staticmethod]
    #[pyo3(signature = (features, labels, classes, *, words = None, classifier = "logistic", seed = None, progress = None))]
    #[allow(clippy::too_many_arguments)]
    fn train(
        py: Python<'_>,
        features: Vec<Py<Features>>,
        labels: Vec<u32>,
        classes: Vec<String>,
        words: Option<usize>,
        classifier: &str,
        seed: Option<u64>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Recognizer> {
        let cb = progress_callable(py, progress)?;
        let mut params = RecognizerParams::default();
        params.classifier = ClassifierKind::from_name(classifier).ok_or_else(|| {
            to_py(
                py,
                Error::InvalidArgument(format!(
                    "classifier {classifier:?}: use \"logistic\" or \"nearest\""
                )),
            )
        })?;
        if let Some(w) = words {
            params.vocabulary.words = w;
        }
        if let Some(s) = seed {
            params.vocabulary.seed = s;
        }
        let refs: Vec<&ldf::extract::Features> =
            features.iter().map(|f| &f.get().features).collect();
        let rec = run(py, cb.as_ref(), move |p| {
            RsRecognizer::train(&refs, &labels, &classes, &params, p)
        })?;
        Ok(Recognizer { rec })
    }

    /// Loads a recognizer file (refusing a truncated, corrupted or newer one).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Recognizer> {
        let rec = run(py, None, move |_| RsRecognizer::load(&path))?;
        Ok(Recognizer { rec })
    }

    /// A recognizer from the bytes of a recognizer file.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Recognizer> {
        let data = data.to_vec();
        let rec = run(py, None, move |_| RsRecognizer::from_bytes(&data))?;
        Ok(Recognizer { rec })
    }

    /// Writes the recognizer file.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let r = &self.rec;
        run(py, None, move |_| r.save(&path))
    }

    /// The class of a shape from its features (of the training features' model and
    /// kind): ``(label, scores)``, the class index and one score per class (summing to
    /// 1). ``recognizer.classes[label]`` is its name.
    fn classify<'py>(
        &self,
        py: Python<'py>,
        features: &Features,
    ) -> PyResult<(usize, Bound<'py, PyArray1<f64>>)> {
        let (r, f) = (&self.rec, &features.features);
        let c = run(py, None, move |_| r.classify(f))?;
        Ok((c.label, PyArray1::from_vec(py, c.scores)))
    }

    /// A shape's descriptor: ``(words,)`` float64, its soft bag of feature words.
    fn descriptor<'py>(
        &self,
        py: Python<'py>,
        features: &Features,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (r, f) = (&self.rec, &features.features);
        let d = run(py, None, move |_| r.descriptor(f))?;
        Ok(PyArray1::from_vec(py, d))
    }

    /// The distance between two descriptors with the recognizer's metric (chi-squared
    /// by default; 0 for equal descriptors): what retrieval ranks shapes by.
    fn distance(
        &self,
        py: Python<'_>,
        a: &Bound<'_, PyAny>,
        b: &Bound<'_, PyAny>,
    ) -> PyResult<f64> {
        let w = self.rec.words();
        let (a, b) = (descriptor_of(py, a, w)?, descriptor_of(py, b, w)?);
        Ok(self.rec.distance(&a, &b))
    }

    /// The class names, indexed by label.
    #[getter]
    fn classes(&self) -> Vec<String> {
        self.rec.classes.clone()
    }
    /// Words per descriptor.
    #[getter]
    fn words(&self) -> usize {
        self.rec.words()
    }
    /// ``"logistic"`` or ``"nearest"``.
    #[getter]
    fn classifier(&self) -> &'static str {
        self.rec.classifier.name()
    }
    /// ``"chi2"`` or ``"l1"``: the metric of ``distance`` and the nearest class.
    #[getter]
    fn metric(&self) -> &'static str {
        self.rec.metric.name()
    }
    fn __repr__(&self) -> String {
        format!(
            "ldf.Recognizer({} classes, {} words, {})",
            self.rec.class_count(),
            self.rec.words(),
            self.rec.classifier.name()
        )
    }
}
