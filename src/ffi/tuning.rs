//! Fine-tuning a model's network for correspondence from C: `LdfTuningParams`, a model
//! trained and fine-tuned in one call (`ldf_model_train_tuned`), an existing model
//! fine-tuned (`ldf_model_fine_tune`), and what a model's file says of its training.
//! New functions beside `ldf_model_train`, so `LdfModelParams` keeps its layout.

use std::ffi::c_void;

use super::args::{out_ptr, read_params, slice, slice_mut};
use super::mesh::{mesh_ref, LdfMesh};
use super::model::{default_params as default_model_params, hand_out, model_params, model_ref};
use super::model::{LdfModel, LdfModelParams};
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, LdfStatus};
use crate::error::{Error, Result};
use crate::finetune::{Supervision, TrainingMode, TuningParams};
use crate::model::Model;
use crate::Mesh;

/// The pretrained network alone (the paper's method; the default).
pub const LDF_TRAINING_UNSUPERVISED: i32 = 0;
/// Fine-tuned on the caller's correspondences.
pub const LDF_TRAINING_SUPERVISED: i32 = 1;
/// Fine-tuned on the library's own confident maps among the training shapes.
pub const LDF_TRAINING_SELF: i32 = 2;

/// How a model's network is fine-tuned after its pretraining. Fill with
/// `ldf_tuning_params_default` and change what you need. Every field is checked
/// whatever the mode (except with `LDF_TRAINING_UNSUPERVISED`, which ignores them).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfTuningParams {
    /// `LDF_TRAINING_UNSUPERVISED` (default), `LDF_TRAINING_SUPERVISED` or
    /// `LDF_TRAINING_SELF`.
    pub mode: i32,
    /// Optimizer steps (Adam), one ordered pair of training shapes each; 1 to 10^6.
    /// Default 1500.
    pub steps: usize,
    /// Adam's step size, > 0. Default 1e-3.
    pub learning_rate: f32,
    /// Softmax temperature of the soft InfoNCE loss, > 0. Default 0.07.
    pub temperature: f32,
    /// Width of the target around the true point, in geodesic diameters, > 0.
    /// Default 0.02.
    pub sigma: f64,
    /// Source points per step, >= 1. Default 128.
    pub points_per_step: usize,
    /// Target points per step (the sources' true points and a seeded draw of the
    /// others; 0: every point of the target shape). Default 256.
    pub targets_per_step: usize,
    /// Outputs of the linear layer put on the pretrained stack (0: none, the stack's top
    /// layer is the output); at most 4096. The features are unit vectors either way.
    /// Default 64.
    pub head: usize,
    /// Pretrained layers kept in the encoder, bottom up (0: all). Default 1 (measured:
    /// as good as the whole stack on SCAPE, better on small training sets).
    pub layers: usize,
    /// Decoupled weight decay, >= 0. Default 0.
    pub weight_decay: f32,
    /// Seeds the head's initial weights and each step's draws. Default 0.
    pub seed: u64,
    /// Self-supervised: rounds of matching then fine-tuning (`steps` shared among them), 1
    /// to 16. Default 2.
    pub rounds: usize,
    /// Self-supervised: share of the round-trip-consistent matches kept (the most
    /// confident), in (0, 1]. Default 0.5.
    pub keep: f64,
    /// Self-supervised: a match is round-trip consistent when the reverse map sends its
    /// target back within this many geodesic diameters, > 0. Default 0.05.
    pub cycle_tolerance: f64,
    /// Self-supervised: each shape is matched to at most this many others of its group,
    /// >= 1. Default 8.
    pub partners: usize,
}

fn mode_of(m: i32) -> Result<TrainingMode> {
    match m {
        LDF_TRAINING_UNSUPERVISED => Ok(TrainingMode::Unsupervised),
        LDF_TRAINING_SUPERVISED => Ok(TrainingMode::Supervised),
        LDF_TRAINING_SELF => Ok(TrainingMode::SelfSupervised),
        other => Err(Error::InvalidArgument(format!(
            "mode is {other}: use LDF_TRAINING_UNSUPERVISED (0), LDF_TRAINING_SUPERVISED (1) \
             or LDF_TRAINING_SELF (2)"
        ))),
    }
}

fn mode_code(m: TrainingMode) -> i32 {
    match m {
        TrainingMode::Unsupervised => LDF_TRAINING_UNSUPERVISED,
        TrainingMode::Supervised => LDF_TRAINING_SUPERVISED,
        TrainingMode::SelfSupervised => LDF_TRAINING_SELF,
    }
}

fn default_tuning() -> LdfTuningParams {
    let d = TuningParams::default();
    LdfTuningParams {
        mode: mode_code(d.mode),
        steps: d.tune.steps,
        learning_rate: d.tune.learning_rate,
        temperature: d.tune.temperature,
        sigma: d.tune.sigma,
        points_per_step: d.tune.points_per_step,
        targets_per_step: d.tune.targets_per_step,
        head: d.tune.head,
        layers: d.tune.layers,
        weight_decay: d.tune.weight_decay,
        seed: d.tune.seed,
        rounds: d.self_supervised.rounds,
        keep: d.self_supervised.keep,
        cycle_tolerance: d.self_supervised.cycle_tolerance,
        partners: d.self_supervised.partners,
    }
}

fn tuning_params(p: &LdfTuningParams) -> Result<TuningParams> {
    let mut t = TuningParams {
        mode: mode_of(p.mode)?,
        ..TuningParams::default()
    };
    t.tune.steps = p.steps;
    t.tune.learning_rate = p.learning_rate;
    t.tune.temperature = p.temperature;
    t.tune.sigma = p.sigma;
    t.tune.points_per_step = p.points_per_step;
    t.tune.targets_per_step = p.targets_per_step;
    t.tune.head = p.head;
    t.tune.layers = p.layers;
    t.tune.weight_decay = p.weight_decay;
    t.tune.seed = p.seed;
    t.self_supervised.rounds = p.rounds;
    t.self_supervised.keep = p.keep;
    t.self_supervised.cycle_tolerance = p.cycle_tolerance;
    t.self_supervised.partners = p.partners;
    t.validate()?;
    Ok(t)
}

/// Fills `*out` with the defaults (`LDF_TRAINING_UNSUPERVISED`, 1500 steps, learning
/// rate 1e-3, temperature 0.07, sigma 0.02, 128 source and 256 target points per step, a 64-output head, no
/// weight decay, seed 0; self-supervised: 2 rounds, keep 0.5, tolerance 0.05, 8
/// partners). NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_tuning_params_default(out: *mut LdfTuningParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_tuning() };
        Ok(())
    })
}

/// The meshes, and the supervision read from the caller's arrays.
///
/// # Safety
/// As the functions below promise: `n` mesh pointers at `meshes`; `correspondences`
/// NULL or `n` pointers, each NULL or to the mesh's input vertex count of `uint32_t`;
/// `groups` NULL or `n` values.
unsafe fn training_set<'a>(
    meshes: *const *const LdfMesh,
    n: usize,
    correspondences: *const *const u32,
    groups: *const u32,
) -> Result<(Vec<&'a Mesh>, Supervision<'a>)> {
    // SAFETY: the caller promises n pointers.
    let handles = unsafe { slice(meshes, n, "meshes")? };
    let meshes = handles
        .iter()
        .enumerate()
        .map(|(i, &m)| mesh_ref(m, &format!("meshes[{i}]")))
        .collect::<Result<Vec<_>>>()?;
    if meshes.is_empty() {
        return Err(Error::InvalidArgument("no meshes (n_meshes is 0)".into()));
    }
    let mut sup = Supervision::default();
    if !correspondences.is_null() {
        // SAFETY: the caller promises n pointers.
        let ptrs = unsafe { slice(correspondences, n, "correspondences")? };
        for (i, (&p, m)) in ptrs.iter().zip(&meshes).enumerate() {
            sup.correspondences.push(if p.is_null() {
                None
            } else {
                // SAFETY: the caller promises one value per input vertex of mesh i.
                Some(unsafe { slice(p, m.input_vertex_count(), &format!("correspondences[{i}]"))? })
            });
        }
    }
    if !groups.is_null() {
        // SAFETY: the caller promises n values.
        sup.groups = unsafe { slice(groups, n, "groups")? }.to_vec();
    }
    Ok((meshes, sup))
}

/// `ldf_model_train` followed by fine-tuning (`tuning` NULL = the defaults, which do
/// none). Supervised: `correspondences[i]` is NULL or points to one `uint32_t` per input
/// vertex of `meshes[i]` (its vertex count as passed to `ldf_mesh_new` or read from the
/// file): the vertex's template index, `UINT32_MAX` where it has none. Shared numbering
/// (poses of one body) is the identity; a template (FAUST's `corr/`) its inverse map.
/// At least two meshes need one. `groups` (NULL: all one group) gives each mesh a
/// template group: meshes of different groups are never paired (e.g. TOSCA's classes,
/// each numbered on its own). Self-supervised: `correspondences` must be NULL; `groups`
/// as above. Progress: `params->progress`, codebook 0-30%, bags 30-45%, network
/// 45-70%, fine-tuning 70-100% (unsupervised: as `ldf_model_train`). Cost: the
/// pretraining's, then `tuning->steps` steps of about `6 (points_per_step + samples)
/// x (the network's weights)` flops each (about 0.1-0.3 s with the default network on
/// two cores); self-supervised adds each round's matching. Deterministic for given
/// seeds, whatever the thread count.
/// Errors: those of `ldf_model_train`; `LDF_ERR_INVALID_ARG` (a tuning field outside
/// its domain or an undefined mode; fewer than two meshes with a correspondence; no
/// two meshes of one group sharing a template index; correspondences with another mode
/// than supervised). A correspondence array's length cannot be checked: it must hold
/// the mesh's input vertex count of values. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_train_tuned(
    meshes: *const *const LdfMesh,
    n_meshes: usize,
    params: *const LdfModelParams,
    tuning: *const LdfTuningParams,
    correspondences: *const *const u32,
    groups: *const u32,
    out: *mut *mut LdfModel,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises what training_set and read_params say.
        let (meshes, sup, p, t) = unsafe {
            let (m, s) = training_set(meshes, n_meshes, correspondences, groups)?;
            (
                m,
                s,
                read_params(params, default_model_params())?,
                read_params(tuning, default_tuning())?,
            )
        };
        let mut mp = model_params(&p)?;
        mp.tuning = tuning_params(&t)?;
        super::model::check_model_memory(&meshes, &mp)?;
        let watch = Watched::new(p.progress, p.progress_user_data);
        let model = watch.finish(
            Model::train_with(&meshes, &sup, &mp, &watch),
            "model training",
        )?;
        hand_out(model, out);
        Ok(())
    })
}

/// A new `*out`: `model` with its pretrained network fine-tuned on `meshes` (the
/// codebook and extraction parameters kept; a fine-tuned model is tuned again from its
/// pretrained network). `correspondences` and `groups` as for `ldf_model_train_tuned`;
/// `tuning` NULL = the defaults (unsupervised: a copy of the pretrained model).
/// `progress` (NULL = none) is called with the fraction done from a libldf worker
/// thread; nonzero cancels (`LDF_ERR_CANCELLED`, nothing made). Errors as
/// `ldf_model_train_tuned`'s, and `LDF_ERR_INVALID_ARG` for a model that is not live.
/// `model` is not changed; several threads may fine-tune one model at once.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ldf_model_fine_tune(
    model: *const LdfModel,
    meshes: *const *const LdfMesh,
    n_meshes: usize,
    tuning: *const LdfTuningParams,
    correspondences: *const *const u32,
    groups: *const u32,
    progress: LdfProgressFn,
    user_data: *mut c_void,
    out: *mut *mut LdfModel,
) -> LdfStatus {
    guard(|| {
        let m = model_ref(model, "model")?;
        out_ptr(out, "out")?;
        // SAFETY: the caller promises what training_set and read_params say.
        let (meshes, sup, t) = unsafe {
            let (ms, s) = training_set(meshes, n_meshes, correspondences, groups)?;
            (ms, s, read_params(tuning, default_tuning())?)
        };
        let t = tuning_params(&t)?;
        let watch = Watched::new(progress, user_data);
        let tuned = watch.finish(m.fine_tune(&meshes, &sup, &t, &watch), "fine-tuning")?;
        hand_out(tuned, out);
        Ok(())
    })
}

/// How the model's network was trained, as its file records it: the mode
/// (`LDF_TRAINING_*`), the training shapes and the rounds of fine-tuning (0 and 0
/// when unsupervised). Any out-pointer may be NULL. A file written before fine-tuning
/// existed reads as unsupervised. Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (not a
/// live model). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_model_training(
    model: *const LdfModel,
    mode: *mut i32,
    shapes: *mut usize,
    rounds: *mut usize,
) -> LdfStatus {
    guard(|| {
        let m = model_ref(model, "model")?;
        let r = &m.training;
        // SAFETY: each pointer is NULL or, as the caller promises, writable.
        unsafe {
            if !mode.is_null() {
                slice_mut(mode, 1, "mode")?[0] = mode_code(r.mode);
            }
            if !shapes.is_null() {
                slice_mut(shapes, 1, "shapes")?[0] = r.shapes;
            }
            if !rounds.is_null() {
                slice_mut(rounds, 1, "rounds")?[0] = r.rounds;
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_defaults_are_the_rust_defaults() {
        assert_eq!(
            tuning_params(&default_tuning()).unwrap(),
            TuningParams::default()
        );
        for m in [
            TrainingMode::Unsupervised,
            TrainingMode::Supervised,
            TrainingMode::SelfSupervised,
        ] {
            assert_eq!(mode_of(mode_code(m)).unwrap(), m);
        }
        assert!(mode_of(3)
            .unwrap_err()
            .message()
            .contains("LDF_TRAINING_SELF"));
    }
}
