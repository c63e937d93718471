//! The `LdfModel` handle: a codebook and a network trained together from meshes (or put
//! together from parts), with the extraction parameters, in one file.

use std::ffi::{c_char, c_void};

use super::args::{out_ptr, path_arg, read_params, slice, slice_mut};
use super::codebook::{
    codebook_params, codebook_ref, default_codebook_params, default_lgabof_params, lgabof_params,
    LdfCodebook, LdfCodebookParams, LdfLgaBofParams,
};
use super::dbn::{
    check_training_memory, dbn_ref, default_params as default_dbn_params, rust_params, LdfDbn,
    LdfDbnParams,
};
use super::mesh::{mesh_ref, LdfMesh};
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::lgabof::bof_len;
use crate::model::{Model, ModelParams};
use crate::Mesh;

/// A trained model: a codebook (descriptor, scaling, words), a deep belief network that
/// runs on the codebook's LGA-BoFs, and the extraction parameters (feature points per
/// shape, their seed, the LGA-BoF parameters). Made by `ldf_model_train`,
/// `ldf_model_from_parts` or `ldf_model_load`; released by `ldf_model_free`. Immutable:
/// any number of threads may extract with one model at once; only `ldf_model_free`
/// must not race with them.
pub struct LdfModel {
    magic: u64,
    pub(crate) model: Model,
}

const LIVE: u64 = 0x4c44_464d_4f44_454c; // "LDFMODEL"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

/// How `ldf_model_train` works. Fill with `ldf_model_params_default` and change what
/// you need; `params == NULL` means the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfModelParams {
    /// The codebook's training (see `LdfCodebookParams`; defaults: 100 words, SI-HKS +
    /// AGD). Its `progress` callback is not called: use `progress` below.
    pub codebook: LdfCodebookParams,
    /// The network's training on the training shapes' LGA-BoFs (see `LdfDbnParams`;
    /// defaults: layers 1000, 800, 400, 30 epochs). Its `progress` and `on_epoch`
    /// callbacks are not called: use `progress` below. Its input size is the codebook's
    /// `K (K + 1) / 2`.
    pub dbn: LdfDbnParams,
    /// The LGA-BoF of each feature point, in training and in every later extraction with
    /// the model (see `LdfLgaBofParams`). Its `progress` callback is not called.
    pub lgabof: LdfLgaBofParams,
    /// Feature points per training shape, and per shape in `ldf_extract` when the caller
    /// names none: farthest point samples (fewer on a mesh with fewer kept vertices).
    /// At least 1. Default 400.
    pub samples: usize,
    /// The samples' seed. Default 0 (the sampling the AGD estimate and the geodesic
    /// diameter also use, so a mesh computes it once).
    pub seed: u64,
    /// Called during training with the fraction done (codebook 0-40%, bags 40-60%,
    /// network 60-100%), from a libldf worker thread; NULL = no reports. Return nonzero
    /// to cancel: `LDF_ERR_CANCELLED`, no model made.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

pub(crate) fn default_params() -> LdfModelParams {
    let d = ModelParams::default();
    LdfModelParams {
        codebook: default_codebook_params(),
        dbn: default_dbn_params(),
        lgabof: default_lgabof_params(),
        samples: d.samples,
        seed: d.seed,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

pub(crate) fn model_params(p: &LdfModelParams) -> Result<ModelParams> {
    Ok(ModelParams {
        codebook: codebook_params(&p.codebook, None)?,
        dbn: rust_params(&p.dbn)?,
        samples: p.samples,
        seed: p.seed,
        lgabof: lgabof_params(&p.lgabof)?,
        tuning: crate::finetune::TuningParams::default(),
    })
}

/// Refuses, before any work, a model whose training cannot have its memory: the
/// training bags (`sum over meshes of min(samples, n)` rows of `K (K + 1) / 2` floats,
/// counted twice: they grow by doubling, and fine-tuning keeps a copy per shape) beside
/// the network's training peak ([`super::dbn::training_peak`]).
pub(crate) fn check_model_memory(meshes: &[&Mesh], p: &ModelParams) -> Result<()> {
    let cols = bof_len(p.codebook.clustering.k);
    let rows: usize = meshes.iter().map(|m| p.samples.min(m.vertex_count())).sum();
    let bags = (rows as u128)
        .saturating_mul(cols as u128)
        .saturating_mul(4);
    check_training_memory(rows, cols, &p.dbn.hidden, bags.saturating_mul(2))
}

pub(crate) fn model_ref<'a>(model: *const LdfModel, name: &str) -> Result<&'a Model> {
    if model.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed or foreign handle.
    let handle = unsafe { &*model };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(format!(
            "{name} is not a live LdfModel (already freed, or not a model)"
        )));
    }
    Ok(&handle.model)
}

pub(crate) fn hand_out(model: Model, out: *mut *mut LdfModel) {
    let boxed = Box::new(LdfModel { magic: LIVE, model });
    // SAFETY: `out` was checked non-NULL and aligned before any work.
    unsafe { *out = Box::into_raw(boxed) };
}

/// Fills `*out` with the defaults: the defaults of `ldf_codebook_params_default`,
/// `ldf_dbn_params_default` and `ldf_lgabof_params_default`, 400 samples, seed 0, no
/// callback. NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_params_default(out: *mut LdfModelParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Trains a model on `n_meshes` meshes as the paper does (`params` NULL = defaults):
/// the codebook on every vertex of every mesh (descriptors computed and cached on the
/// meshes), `params->samples` farthest point samples per mesh and their LGA-BoFs, then
/// the network on those bags. Cost: each mesh's eigen-solve, geodesics and bags (as
/// `ldf_codebook_train` and `ldf_mesh_lgabof`), then the network's training on
/// `n_meshes x samples` rows (as `ldf_dbn_train`), which dominates with the default
/// 1000-800-400 network. Memory: the bags, `n_meshes x samples x K (K + 1) / 2` floats
/// (80 MB for 10 shapes of 400 points at K = 100). Deterministic for given seeds,
/// whatever the thread count.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (no meshes, a mesh handle that is not
/// live, `samples == 0`, any parameter outside its domain, an enum value not defined,
/// fewer distinct descriptor rows than words); `LDF_ERR_NUMERICAL` (an eigen-solve
/// failed, or the network diverged: lower `dbn.learning_rate`); `LDF_ERR_TOO_LARGE`;
/// `LDF_ERR_CANCELLED`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_train(
    meshes: *const *const LdfMesh,
    n_meshes: usize,
    params: *const LdfModelParams,
    out: *mut *mut LdfModel,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises n_meshes pointers at `meshes`, and a params struct.
        let (handles, p) = unsafe {
            (
                slice(meshes, n_meshes, "meshes")?,
                read_params(params, default_params())?,
            )
        };
        let meshes = handles
            .iter()
            .enumerate()
            .map(|(i, &m)| mesh_ref(m, &format!("meshes[{i}]")))
            .collect::<Result<Vec<_>>>()?;
        if meshes.is_empty() {
            return Err(Error::InvalidArgument(
                "no training meshes (n_meshes is 0)".into(),
            ));
        }
        let mp = model_params(&p)?;
        check_model_memory(&meshes, &mp)?;
        let watch = Watched::new(p.progress, p.progress_user_data);
        let model = watch.finish(Model::train(&meshes, &mp, &watch), "model training")?;
        hand_out(model, out);
        Ok(())
    })
}

/// A model from a codebook and a network trained apart (both copied: free yours when
/// you like), with `samples` (>= 1) feature points per shape from `seed`, and the
/// LGA-BoF parameters `lgabof` (NULL = the defaults; its callback is not kept).
/// The network must take the codebook's bags: `ldf_dbn_input_dim(dbn) ==
/// ldf_codebook_bof_len(codebook)`, else `LDF_ERR_INVALID_ARG`. A codebook of custom
/// descriptors (`ldf_codebook_train_descriptors`) cannot extract from meshes:
/// `LDF_ERR_INVALID_ARG`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_from_parts(
    codebook: *const LdfCodebook,
    dbn: *const LdfDbn,
    samples: usize,
    seed: u64,
    lgabof: *const LdfLgaBofParams,
    out: *mut *mut LdfModel,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        let cb = codebook_ref(codebook, "codebook")?;
        let net = dbn_ref(dbn)?;
        if let crate::codebook::descriptor::DescriptorKind::Custom(_) = cb.descriptor.kind {
            return Err(Error::InvalidArgument(
                "the codebook's descriptor is custom (caller columns): a model computes \
                 its descriptors from meshes; train the codebook with ldf_codebook_train"
                    .into(),
            ));
        }
        // SAFETY: the caller promises a params struct or NULL.
        let lp = unsafe { read_params(lgabof, default_lgabof_params())? };
        let model = Model::from_parts(cb.clone(), net.clone(), samples, seed, lgabof_params(&lp)?)?;
        hand_out(model, out);
        Ok(())
    })
}

/// Writes the model to `path`: one safetensors file of kind `model` (format version 2)
/// holding the codebook's tensors (`codebook.*`), the pretrained network's (`dbn.*`),
/// a fine-tuned model's encoder (`encoder.*`), and the extraction parameters and the
/// training record (mode, shapes, rounds) as metadata; atomically (a temporary sibling, then a rename).
/// Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (path not UTF-8), `LDF_ERR_IO`.
/// Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_save(model: *const LdfModel, path: *const c_char) -> LdfStatus {
    guard(|| {
        let m = model_ref(model, "model")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        m.save(path)
    })
}

/// Reads a model file written by `ldf_model_save` into a new `*out`. Errors:
/// `LDF_ERR_NULL`; `LDF_ERR_IO` (cannot read); `LDF_ERR_FORMAT` (truncated, corrupted,
/// not a libldf model file, e.g. a codebook or network file, or parts that disagree);
/// `LDF_ERR_UNSUPPORTED_VERSION` (written by a newer libldf). `*out` is written only on
/// success.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_load(path: *const c_char, out: *mut *mut LdfModel) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        hand_out(Model::load(path)?, out);
        Ok(())
    })
}

/// Releases a model. NULL is a no-op; a second free is caught in the common case.
/// Features extracted with the model stay valid (they hold no reference to it).
#[no_mangle]
pub unsafe extern "C" fn ldf_model_free(model: *mut LdfModel) {
    guard_or_here((), || {
        if model.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*model).magic != LIVE {
                return;
            }
            (*model).magic = FREED;
            drop(Box::from_raw(model));
        }
    })
}

/// Values per local deep feature (`LDF_FEATURE_LDF`): the fine-tuned encoder's outputs
/// for a fine-tuned model, else the network's top layer size (0 for NULL or a handle
/// that is not a live model). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_feature_dim(model: *const LdfModel) -> usize {
    guard_or_here(0, || {
        model_ref(model, "model").map_or(0, |m| m.feature_dim())
    })
}

/// Feature points per shape when `ldf_extract` is given none (farthest point samples;
/// fewer on a mesh with fewer kept vertices). 0 for NULL or a dead handle. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_samples(model: *const LdfModel) -> usize {
    guard_or_here(0, || model_ref(model, "model").map_or(0, |m| m.samples))
}

/// A copy of the model's codebook as a new `*out` (free it with `ldf_codebook_free`).
/// Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (not a live model).
#[no_mangle]
pub unsafe extern "C" fn ldf_model_codebook(
    model: *const LdfModel,
    out: *mut *mut LdfCodebook,
) -> LdfStatus {
    guard(|| {
        let m = model_ref(model, "model")?;
        out_ptr(out, "out")?;
        super::codebook::hand_out(m.codebook.clone(), out);
        Ok(())
    })
}

/// A copy of the model's pretrained network as a new `*out` (free it with
/// `ldf_dbn_free`); a fine-tuned model's features come from its encoder, not from this
/// network.
/// Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (not a live model).
#[no_mangle]
pub unsafe extern "C" fn ldf_model_dbn(model: *const LdfModel, out: *mut *mut LdfDbn) -> LdfStatus {
    guard(|| {
        let m = model_ref(model, "model")?;
        out_ptr(out, "out")?;
        super::dbn::hand_out(m.dbn.clone(), out);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_defaults_are_the_rust_defaults() {
        let rust = ModelParams::default();
        let c = model_params(&default_params()).unwrap();
        assert_eq!((c.samples, c.seed), (rust.samples, rust.seed));
        assert_eq!(c.codebook, rust.codebook);
        assert_eq!(c.dbn, rust.dbn);
        assert_eq!(c.lgabof, rust.lgabof);
    }
}
