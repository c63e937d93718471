//! The `LdfRecognizer` handle: shape recognition and retrieval with local features
//! ([`crate::recognition`]): a vocabulary of feature words, the training shapes' bags of
//! words and labels, the class names and a classifier, trained in one call, saved and
//! loaded as a file.

use std::ffi::{c_char, c_void, CStr};

use super::args::{capacity, out_ptr, path_arg, read_params, slice, slice_mut};
use super::features::{
    features_ref, LdfFeatures, LDF_FEATURE_LDF, LDF_FEATURE_LGABOF, LDF_FEATURE_SIHKS,
};
use super::mesh::{mesh_ref, LdfMesh};
use super::model::{model_ref, LdfModel};
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::extract::{ExtractParams, FeatureKind, Features};
use crate::progress::{NoProgress, Span, Tracker};
use crate::recognition::{
    ClassifierKind, HistogramDistance, LogisticParams, Recognizer, RecognizerParams,
    VocabularyParams,
};

/// A trained recognizer: a vocabulary of feature words (k-means on the training
/// shapes' features), the training shapes' descriptors (soft bags of words) and labels,
/// the class names and a classifier. Made by `ldf_recognizer_train`,
/// `ldf_recognizer_train_meshes` or `ldf_recognizer_load`; released by
/// `ldf_recognizer_free`. Immutable: any number of threads may classify with one at
/// once; only `ldf_recognizer_free` must not race with them.
pub struct LdfRecognizer {
    magic: u64,
    pub(crate) recognizer: Recognizer,
}

const LIVE: u64 = 0x4c44_4652_4543_4f47; // "LDFRECOG"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

/// Classifier: the class of the nearest training descriptor by `metric` (the default).
pub const LDF_CLASSIFIER_NEAREST: i32 = 0;
/// Classifier: multinomial logistic regression on the descriptors' square roots.
pub const LDF_CLASSIFIER_LOGISTIC: i32 = 1;
/// Histogram distance: chi-squared, `1/2 sum (a - b)^2 / (a + b)`, in [0, 1] (the default).
pub const LDF_DISTANCE_CHI2: i32 = 0;
/// Histogram distance: L1, `sum |a - b|`, in [0, 2].
pub const LDF_DISTANCE_L1: i32 = 1;

/// How `ldf_recognizer_train` works. Fill with `ldf_recognizer_params_default` and
/// change what you need; `params == NULL` means the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfRecognizerParams {
    /// Words of the vocabulary (the descriptor's length), 2 to 4096. Default 64.
    pub words: usize,
    /// k-means runs on at most this many feature rows, a seeded draw from all the
    /// training shapes' points (0: all). Default 10000.
    pub max_points: usize,
    /// The soft assignment's width as a multiple of the median distance of a training
    /// point to its nearest word (> 0). Default 1.
    pub sigma_factor: f64,
    /// k-means passes at most (>= 1). Default 50.
    pub max_iterations: usize,
    /// Seed of the draw and of the k-means++ seeding. Default 0.
    pub seed: u64,
    /// `LDF_CLASSIFIER_LOGISTIC` (default) or `LDF_CLASSIFIER_NEAREST`.
    pub classifier: i32,
    /// `LDF_DISTANCE_CHI2` (default) or `LDF_DISTANCE_L1`: the nearest-class
    /// classifier's distance and `ldf_shape_distance`'s.
    pub metric: i32,
    /// The logistic regression's L2 penalty (>= 0). Default 0.01.
    pub logistic_l2: f64,
    /// Its gradient steps (>= 1). Default 500.
    pub logistic_iterations: usize,
    /// Called during training with the fraction done, from a libldf worker thread;
    /// NULL = no reports. Return nonzero to cancel: `LDF_ERR_CANCELLED`, nothing made.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

fn default_params() -> LdfRecognizerParams {
    let d = RecognizerParams::default();
    LdfRecognizerParams {
        words: d.vocabulary.words,
        max_points: d.vocabulary.max_points,
        sigma_factor: d.vocabulary.sigma_factor,
        max_iterations: d.vocabulary.max_iterations,
        seed: d.vocabulary.seed,
        classifier: LDF_CLASSIFIER_LOGISTIC,
        metric: LDF_DISTANCE_CHI2,
        logistic_l2: d.logistic.l2,
        logistic_iterations: d.logistic.iterations,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

fn rust_params(p: &LdfRecognizerParams) -> Result<RecognizerParams> {
    let classifier = match p.classifier {
        LDF_CLASSIFIER_NEAREST => ClassifierKind::NearestClass,
        LDF_CLASSIFIER_LOGISTIC => ClassifierKind::Logistic,
        other => {
            return Err(Error::InvalidArgument(format!(
                "classifier is {other}: use LDF_CLASSIFIER_NEAREST (0) or \
                 LDF_CLASSIFIER_LOGISTIC (1)"
            )))
        }
    };
    let metric = match p.metric {
        LDF_DISTANCE_CHI2 => HistogramDistance::ChiSquared,
        LDF_DISTANCE_L1 => HistogramDistance::L1,
        other => {
            return Err(Error::InvalidArgument(format!(
                "metric is {other}: use LDF_DISTANCE_CHI2 (0) or LDF_DISTANCE_L1 (1)"
            )))
        }
    };
    let r = RecognizerParams {
        vocabulary: VocabularyParams {
            words: p.words,
            max_points: p.max_points,
            sigma_factor: p.sigma_factor,
            max_iterations: p.max_iterations,
            seed: p.seed,
        },
        classifier,
        metric,
        logistic: LogisticParams {
            l2: p.logistic_l2,
            iterations: p.logistic_iterations,
        },
    };
    r.vocabulary.validate()?;
    r.logistic.validate()?;
    Ok(r)
}

fn recognizer_ref<'a>(rec: *const LdfRecognizer, name: &str) -> Result<&'a Recognizer> {
    if rec.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed or foreign handle.
    let handle = unsafe { &*rec };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(format!(
            "{name} is not a live LdfRecognizer (already freed, or not a recognizer)"
        )));
    }
    Ok(&handle.recognizer)
}

fn hand_out(recognizer: Recognizer, out: *mut *mut LdfRecognizer) {
    let boxed = Box::new(LdfRecognizer {
        magic: LIVE,
        recognizer,
    });
    // SAFETY: `out` was checked non-NULL and aligned before any work.
    unsafe { *out = Box::into_raw(boxed) };
}

/// The class names: the caller's `n_classes` NUL-terminated UTF-8 strings, or
/// "class0", "class1", ... when `names` is NULL.
unsafe fn class_names(names: *const *const c_char, n_classes: usize) -> Result<Vec<String>> {
    if names.is_null() {
        return Ok((0..n_classes).map(|i| format!("class{i}")).collect());
    }
    // SAFETY: the caller promises n_classes pointers at `names`.
    let ptrs = unsafe { slice(names, n_classes, "class_names")? };
    ptrs.iter()
        .enumerate()
        .map(|(i, &p)| {
            if p.is_null() {
                return Err(Error::Null(format!("class_names[{i}] is NULL")));
            }
            // SAFETY: non-NULL; the caller promises a NUL-terminated string.
            unsafe { CStr::from_ptr(p) }
                .to_str()
                .map(str::to_string)
                .map_err(|_| Error::InvalidArgument(format!("class_names[{i}] is not UTF-8")))
        })
        .collect()
}

/// Fills `*out` with the defaults: 64 words, at most 10000 rows for k-means, sigma
/// factor 1, 50 k-means passes, seed 0, the nearest class by chi-squared, logistic L2
/// 0.01 and 500 steps, no callback. NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_params_default(out: *mut LdfRecognizerParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Trains a recognizer on `n` labelled shapes' features (from `ldf_extract`, all of one
/// kind and one model; `labels[i]` in `0..n_classes` is shape i's class; `class_names`
/// holds `n_classes` NUL-terminated UTF-8 names, copied, or NULL for "class0",
/// "class1", ...). Cost: k-means on at most `params->max_points` feature rows, then
/// one bag of words per shape. Deterministic for `params->seed`, whatever the thread
/// count. Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (an empty list, fewer than 2
/// classes, an empty or repeated name, a label out of range, a class with no shape,
/// features of different kinds, models or widths, a handle that is not live, a
/// parameter outside its domain, fewer distinct feature rows than words);
/// `LDF_ERR_CANCELLED`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_train(
    features: *const *const LdfFeatures,
    labels: *const u32,
    n: usize,
    class_names: *const *const c_char,
    n_classes: usize,
    params: *const LdfRecognizerParams,
    out: *mut *mut LdfRecognizer,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        if n == 0 {
            return Err(Error::InvalidArgument("no training shapes (n is 0)".into()));
        }
        // SAFETY: the caller promises n handles and n labels, names and a params struct.
        let (handles, labels, names, p) = unsafe {
            (
                slice(features, n, "features")?,
                slice(labels, n, "labels")?,
                self::class_names(class_names, n_classes)?,
                read_params(params, default_params())?,
            )
        };
        let feats = handles
            .iter()
            .enumerate()
            .map(|(i, &f)| features_ref(f, &format!("features[{i}]")).map(|h| &h.features))
            .collect::<Result<Vec<&Features>>>()?;
        let rp = rust_params(&p)?;
        let watch = Watched::new(p.progress, p.progress_user_data);
        let rec = watch.finish(
            Recognizer::train(&feats, labels, &names, &rp, &watch),
            "recognizer training",
        )?;
        hand_out(rec, out);
        Ok(())
    })
}

fn feature_kind(kind: i32) -> Result<FeatureKind> {
    match kind {
        LDF_FEATURE_LDF => Ok(FeatureKind::Ldf),
        LDF_FEATURE_LGABOF => Ok(FeatureKind::LgaBof),
        LDF_FEATURE_SIHKS => Ok(FeatureKind::Sihks),
        other => Err(Error::InvalidArgument(format!(
            "kind is {other}: use LDF_FEATURE_LDF (0), LDF_FEATURE_LGABOF (1) or \
             LDF_FEATURE_SIHKS (2)"
        ))),
    }
}

/// `ldf_recognizer_train` from meshes: extracts each mesh's features of `kind`
/// (`LDF_FEATURE_*`) with `model` at the model's own samples, without geometry
/// (progress 0-50%), then trains (50-100%). Errors as `ldf_recognizer_train` and
/// `ldf_extract`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_train_meshes(
    model: *const LdfModel,
    meshes: *const *const LdfMesh,
    labels: *const u32,
    n: usize,
    class_names: *const *const c_char,
    n_classes: usize,
    kind: i32,
    params: *const LdfRecognizerParams,
    out: *mut *mut LdfRecognizer,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        let model = model_ref(model, "model")?;
        if n == 0 {
            return Err(Error::InvalidArgument("no training meshes (n is 0)".into()));
        }
        // SAFETY: as for ldf_recognizer_train.
        let (handles, labels, names, p) = unsafe {
            (
                slice(meshes, n, "meshes")?,
                slice(labels, n, "labels")?,
                self::class_names(class_names, n_classes)?,
                read_params(params, default_params())?,
            )
        };
        let meshes = handles
            .iter()
            .enumerate()
            .map(|(i, &m)| mesh_ref(m, &format!("meshes[{i}]")))
            .collect::<Result<Vec<_>>>()?;
        crate::recognition::check_labels(n, labels, &names)?;
        let rp = rust_params(&p)?;
        let ep = ExtractParams {
            kind: feature_kind(kind)?,
            geometry: false,
            basis: false,
        };
        let watch = Watched::new(p.progress, p.progress_user_data);
        let tracker = Tracker::new(&watch);
        let mut feats = Vec::with_capacity(n);
        for (i, mesh) in meshes.iter().enumerate() {
            tracker.check("recognizer training")?;
            feats.push(model.extract_with(mesh, None, &ep, &NoProgress)?);
            tracker.report(0.5 * (i + 1) as f64 / n as f64);
        }
        let refs: Vec<&Features> = feats.iter().collect();
        let span = Span::new(&tracker, 0.5, 0.5);
        let rec = watch.finish(
            Recognizer::train(&refs, labels, &names, &rp, &span),
            "recognizer training",
        )?;
        tracker.check("recognizer training")?;
        hand_out(rec, out);
        Ok(())
    })
}

/// Classifies one shape from its features (extracted with the training features'
/// model and kind): `*label` the class index of the highest score; `scores` (NULL, or
/// room for `n_scores >= ldf_recognizer_class_count(rec)` doubles) one score per class
/// in [0, 1] summing to 1 (logistic: the probabilities; nearest class:
/// `softmax(-d_c / t)` of the distance to each class's nearest training descriptor). A
/// shape of a class absent from training gets the nearest trained class: no error.
/// Errors: `LDF_ERR_NULL` (`rec`, `features`, `label`); `LDF_ERR_INVALID_ARG` (features
/// of another kind, model or width; not live handles); `LDF_ERR_BUFFER_TOO_SMALL`.
/// Outputs are written only on success. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_classify(
    rec: *const LdfRecognizer,
    features: *const LdfFeatures,
    label: *mut u32,
    scores: *mut f64,
    n_scores: usize,
) -> LdfStatus {
    guard(|| {
        let r = recognizer_ref(rec, "rec")?;
        let f = features_ref(features, "features")?;
        out_ptr(label, "label")?;
        if !scores.is_null() {
            capacity(r.class_count(), n_scores, "scores")?;
        }
        let c = r.classify(&f.features)?;
        if !scores.is_null() {
            // SAFETY: checked non-NULL, aligned, and n_scores >= class count.
            let dst = unsafe { slice_mut(scores, n_scores, "scores")? };
            dst[..c.scores.len()].copy_from_slice(&c.scores);
        }
        // SAFETY: checked non-NULL and aligned.
        unsafe { *label = c.label as u32 };
        Ok(())
    })
}

/// The number of classes (0 for NULL or a dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_class_count(rec: *const LdfRecognizer) -> usize {
    guard_or_here(0, || {
        recognizer_ref(rec, "rec").map_or(0, |r| r.class_count())
    })
}

/// The descriptor length: the vocabulary's words (0 for NULL or a dead handle).
/// Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_words(rec: *const LdfRecognizer) -> usize {
    guard_or_here(0, || recognizer_ref(rec, "rec").map_or(0, |r| r.words()))
}

/// The kind (`LDF_FEATURE_*`) of features the recognizer takes (-1 for NULL or a dead
/// handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_feature_kind(rec: *const LdfRecognizer) -> i32 {
    guard_or_here(-1, || {
        recognizer_ref(rec, "rec").map_or(-1, |r| match r.vocabulary.kind {
            FeatureKind::Ldf => LDF_FEATURE_LDF,
            FeatureKind::LgaBof => LDF_FEATURE_LGABOF,
            FeatureKind::Sihks => LDF_FEATURE_SIHKS,
        })
    })
}

/// Copies class `index`'s name into `buf` as a NUL-terminated UTF-8 string, truncated
/// to fit `len` bytes, and returns the length it needs, NUL included (as
/// `ldf_last_error`; `buf` may be NULL to learn the size). Returns 0 for NULL or a dead
/// handle or an index out of range. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_class_name(
    rec: *const LdfRecognizer,
    index: usize,
    buf: *mut c_char,
    len: usize,
) -> usize {
    guard_or_here(0, || {
        let Ok(r) = recognizer_ref(rec, "rec") else {
            return 0;
        };
        let Some(name) = r.classes.get(index) else {
            return 0;
        };
        let bytes = name.as_bytes();
        if !buf.is_null() && len > 0 {
            let k = bytes.len().min(len - 1);
            // SAFETY: the caller promises `buf` holds `len` writable bytes; k + 1 <= len.
            unsafe {
                std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf.cast::<u8>(), k);
                *buf.add(k) = 0;
            }
        }
        bytes.len() + 1
    })
}

/// A shape's descriptor with the recognizer's vocabulary: its soft bag of words,
/// `ldf_recognizer_words(rec)` doubles summing to 1, into `out` (room for `len`).
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (features of another kind, model or
/// width); `LDF_ERR_BUFFER_TOO_SMALL`. `out` is written only on success. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_shape_descriptor(
    rec: *const LdfRecognizer,
    features: *const LdfFeatures,
    out: *mut f64,
    len: usize,
) -> LdfStatus {
    guard(|| {
        let r = recognizer_ref(rec, "rec")?;
        let f = features_ref(features, "features")?;
        out_ptr(out, "out")?;
        capacity(r.words(), len, "out")?;
        let d = r.descriptor(&f.features)?;
        // SAFETY: checked non-NULL and aligned; the caller promises `len` doubles.
        let dst = unsafe { slice_mut(out, len, "out")? };
        dst[..d.len()].copy_from_slice(&d);
        Ok(())
    })
}

/// The distance between two descriptors of `len` values (from `ldf_shape_descriptor`)
/// with the recognizer's metric, into `*out`: 0 for equal descriptors, larger for less
/// alike shapes (chi-squared in [0, 1], L1 in [0, 2]). Errors: `LDF_ERR_NULL`;
/// `LDF_ERR_INVALID_ARG` (`len` other than `ldf_recognizer_words(rec)`, a negative or
/// non-finite value). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_shape_distance(
    rec: *const LdfRecognizer,
    a: *const f64,
    b: *const f64,
    len: usize,
    out: *mut f64,
) -> LdfStatus {
    guard_here(|| {
        let r = recognizer_ref(rec, "rec")?;
        out_ptr(out, "out")?;
        if len != r.words() {
            return Err(Error::InvalidArgument(format!(
                "len is {len}: descriptors of this recognizer have {} values",
                r.words()
            )));
        }
        // SAFETY: the caller promises `len` doubles at a and b.
        let (a, b) = unsafe { (slice(a, len, "a")?, slice(b, len, "b")?) };
        if a.iter().chain(b).any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(Error::InvalidArgument(
                "a descriptor holds a negative or non-finite value".into(),
            ));
        }
        // SAFETY: checked non-NULL and aligned.
        unsafe { *out = r.distance(a, b) };
        Ok(())
    })
}

/// Writes the recognizer to `path`: one safetensors file of kind `recognizer` (format
/// version 1; docs/recognition.md lists its tensors and metadata), atomically.
/// Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (path not UTF-8), `LDF_ERR_IO`.
/// Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_save(
    rec: *const LdfRecognizer,
    path: *const c_char,
) -> LdfStatus {
    guard(|| {
        let r = recognizer_ref(rec, "rec")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        r.save(path)
    })
}

/// Reads a recognizer file written by `ldf_recognizer_save` into a new `*out`. Errors:
/// `LDF_ERR_NULL`; `LDF_ERR_IO`; `LDF_ERR_FORMAT` (truncated, corrupted, another kind
/// of libldf file, a field that fails validation); `LDF_ERR_UNSUPPORTED_VERSION`.
/// `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_load(
    path: *const c_char,
    out: *mut *mut LdfRecognizer,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        hand_out(Recognizer::load(path)?, out);
        Ok(())
    })
}

/// Releases a recognizer. NULL is a no-op; a second free is caught in the common case.
#[no_mangle]
pub unsafe extern "C" fn ldf_recognizer_free(rec: *mut LdfRecognizer) {
    guard_or_here((), || {
        if rec.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*rec).magic != LIVE {
                return;
            }
            (*rec).magic = FREED;
            drop(Box::from_raw(rec));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_defaults_are_the_rust_defaults() {
        assert_eq!(
            rust_params(&default_params()).unwrap(),
            RecognizerParams::default()
        );
    }
}
