//! The `LdfDbn` handle: training a deep belief network, running it forward, saving and
//! loading it.

use std::ffi::{c_char, c_void, CStr};
use std::path::Path;

use super::args::{out_ptr, read_params, slice, slice_mut};
use super::progress::LdfProgressFn;
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::dbn::{Dbn, DbnObserver, DbnParams, EpochReport, VisibleUnits};
use crate::error::{Error, Result};

/// The most hidden layers `LdfDbnParams` holds.
pub const LDF_DBN_MAX_LAYERS: usize = 8;
/// First-layer visible units: values in `[0, 1]` taken as probabilities (the default).
pub const LDF_DBN_BERNOULLI: i32 = 0;
/// First-layer visible units: real values of unit variance (standardize the columns).
pub const LDF_DBN_GAUSSIAN: i32 = 1;

/// What one epoch of one layer did, passed to `LdfDbnEpochFn`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfDbnEpochReport {
    /// The layer being trained, 0-based from the bottom.
    pub layer: usize,
    /// Hidden layers in the network.
    pub n_layers: usize,
    /// The epoch just finished, 1-based.
    pub epoch: usize,
    /// The most epochs the layer runs (early stopping may end it sooner).
    pub epochs: usize,
    /// Mean squared error per value of the epoch's training reconstructions.
    pub train_error: f64,
    /// Mean squared error per value of the mean-field reconstruction of the held-out
    /// rows; NaN without a hold-out (`holdout_fraction == 0`).
    pub holdout_error: f64,
}

/// Called after each epoch of each layer, from a libldf worker thread, never from two
/// threads at once. Return 0 to go on, anything else to cancel (`LDF_ERR_CANCELLED`,
/// no network).
pub type LdfDbnEpochFn =
    Option<unsafe extern "C" fn(report: *const LdfDbnEpochReport, user_data: *mut c_void) -> i32>;

/// How to train a DBN. Fill with `ldf_dbn_params_default` and change what you need;
/// `params == NULL` means the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfDbnParams {
    /// Hidden layers used from `layer_sizes`, 1 ..= `LDF_DBN_MAX_LAYERS`. Default 3.
    pub n_layers: usize,
    /// Hidden layer sizes, bottom up; the input size is `n_cols`. Default 1000, 800,
    /// 400 (the paper's net). Entries from `n_layers` on are ignored.
    pub layer_sizes: [usize; LDF_DBN_MAX_LAYERS],
    /// `LDF_DBN_BERNOULLI` (default) or `LDF_DBN_GAUSSIAN`: the first layer's visible units.
    pub visible: i32,
    /// Step on the mean mini-batch gradient, > 0. Default 0.1.
    pub learning_rate: f32,
    /// Momentum of each layer's first `momentum_epochs` epochs, in `[0, 1)`. Default 0.5.
    pub initial_momentum: f32,
    /// Momentum afterwards, in `[0, 1)`. Default 0.9.
    pub final_momentum: f32,
    /// Epochs at `initial_momentum`. Default 5.
    pub momentum_epochs: usize,
    /// L2 weight decay on the weights, >= 0. Default 2e-4.
    pub weight_decay: f32,
    /// Standard deviation of the initial weights, >= 0. Default 0.01.
    pub init_scale: f32,
    /// Rows per mini-batch, >= 1. Default 100.
    pub batch_size: usize,
    /// Epochs per layer (at most), >= 1. Default 30.
    pub epochs: usize,
    /// Gibbs steps of contrastive divergence (CD-k), >= 1. Default 1.
    pub cd_k: usize,
    /// Fraction of rows held out for early stopping, in `[0, 1)`; 0 = off. Default 0.05.
    pub holdout_fraction: f64,
    /// Epochs without a new best held-out error before a layer stops (keeping its
    /// best weights), >= 1. Default 5.
    pub patience: usize,
    /// Seeds everything random in training. Default 0.
    pub seed: u64,
    /// Progress fraction, about once per mini-batch (rate-limited); nonzero cancels.
    /// NULL = no reports.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
    /// Per-layer, per-epoch report; nonzero cancels. NULL = no reports.
    pub on_epoch: LdfDbnEpochFn,
    /// Passed back to `on_epoch` unchanged.
    pub on_epoch_user_data: *mut c_void,
}

pub(crate) fn default_params() -> LdfDbnParams {
    let d = DbnParams::default();
    let mut layer_sizes = [0; LDF_DBN_MAX_LAYERS];
    layer_sizes[..d.hidden.len()].copy_from_slice(&d.hidden);
    LdfDbnParams {
        n_layers: d.hidden.len(),
        layer_sizes,
        visible: LDF_DBN_BERNOULLI,
        learning_rate: d.learning_rate,
        initial_momentum: d.initial_momentum,
        final_momentum: d.final_momentum,
        momentum_epochs: d.momentum_epochs,
        weight_decay: d.weight_decay,
        init_scale: d.init_scale,
        batch_size: d.batch_size,
        epochs: d.epochs,
        cd_k: d.cd_k,
        holdout_fraction: d.holdout_fraction,
        patience: d.patience,
        seed: d.seed,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
        on_epoch: None,
        on_epoch_user_data: std::ptr::null_mut(),
    }
}

pub(crate) fn rust_params(p: &LdfDbnParams) -> Result<DbnParams> {
    if p.n_layers == 0 || p.n_layers > LDF_DBN_MAX_LAYERS {
        return Err(Error::InvalidArgument(format!(
            "n_layers is {}: use 1 to {LDF_DBN_MAX_LAYERS}",
            p.n_layers
        )));
    }
    let visible = match p.visible {
        LDF_DBN_BERNOULLI => VisibleUnits::Bernoulli,
        LDF_DBN_GAUSSIAN => VisibleUnits::Gaussian,
        other => {
            return Err(Error::InvalidArgument(format!(
                "visible is {other}: use LDF_DBN_BERNOULLI (0) or LDF_DBN_GAUSSIAN (1)"
            )))
        }
    };
    let params = DbnParams {
        hidden: p.layer_sizes[..p.n_layers].to_vec(),
        visible,
        learning_rate: p.learning_rate,
        initial_momentum: p.initial_momentum,
        final_momentum: p.final_momentum,
        momentum_epochs: p.momentum_epochs,
        weight_decay: p.weight_decay,
        init_scale: p.init_scale,
        batch_size: p.batch_size,
        epochs: p.epochs,
        cd_k: p.cd_k,
        holdout_fraction: p.holdout_fraction,
        patience: p.patience,
        seed: p.seed,
    };
    params.validate()?;
    Ok(params)
}

/// The caller's two callbacks as a `DbnObserver`.
struct Callbacks {
    progress: LdfProgressFn,
    progress_user_data: *mut c_void,
    on_epoch: LdfDbnEpochFn,
    on_epoch_user_data: *mut c_void,
}

// SAFETY: the header documents that the callbacks run on a libldf worker thread; the
// caller promises that they and their user data may be used from there. Training
// calls them from one thread at a time (the progress tracker serializes its sink; the
// epoch report comes from the training loop).
unsafe impl Sync for Callbacks {}

impl DbnObserver for Callbacks {
    fn progress(&self, fraction: f64) -> bool {
        match self.progress {
            // SAFETY: the caller's function with the caller's user data.
            Some(f) => unsafe { f(fraction, self.progress_user_data) == 0 },
            None => true,
        }
    }

    fn epoch(&self, r: &EpochReport) -> bool {
        let report = LdfDbnEpochReport {
            layer: r.layer,
            n_layers: r.n_layers,
            epoch: r.epoch,
            epochs: r.epochs,
            train_error: r.train_error,
            holdout_error: r.holdout_error,
        };
        match self.on_epoch {
            // SAFETY: as above; `report` lives across the call.
            Some(f) => unsafe { f(&report, self.on_epoch_user_data) == 0 },
            None => true,
        }
    }
}

/// A trained deep belief network (a `Box` around the Rust `Dbn`): immutable, so any
/// number of threads may run `ldf_dbn_forward`, `ldf_dbn_save` and the queries on one
/// network at once; only `ldf_dbn_free` must not race with them.
pub struct LdfDbn {
    magic: u64,
    dbn: Dbn,
}

const LIVE: u64 = 0x4c44_4644_424e_2121; // "LDFDBN!!"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

pub(crate) fn dbn_ref<'a>(dbn: *const LdfDbn) -> Result<&'a Dbn> {
    if dbn.is_null() {
        return Err(Error::Null("dbn is NULL".into()));
    }
    // SAFETY: non-NULL; the caller promises it came from ldf_dbn_train / ldf_dbn_load;
    // the tag catches the common stale or foreign pointer.
    let handle = unsafe { &*dbn };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(
            "dbn is not a live LdfDbn (already freed, or not a network)".into(),
        ));
    }
    Ok(&handle.dbn)
}

pub(crate) fn hand_out(dbn: Dbn, out: *mut *mut LdfDbn) {
    let boxed = Box::new(LdfDbn { magic: LIVE, dbn });
    // SAFETY: `out` was checked non-NULL and aligned before any work.
    unsafe { *out = Box::into_raw(boxed) };
}

unsafe fn path_of<'a>(path: *const c_char) -> Result<&'a Path> {
    if path.is_null() {
        return Err(Error::Null("path is NULL".into()));
    }
    // SAFETY: the caller promises a NUL-terminated string.
    let s = unsafe { CStr::from_ptr(path) };
    let s = s
        .to_str()
        .map_err(|_| Error::InvalidArgument("path is not valid UTF-8".into()))?;
    Ok(Path::new(s))
}

fn values(n_rows: usize, n_cols: usize) -> Result<usize> {
    n_rows.checked_mul(n_cols).ok_or_else(|| {
        Error::TooLarge(format!(
            "{n_rows} x {n_cols} values overflow the address space"
        ))
    })
}

/// What training a network of `n_cols` inputs and `hidden` layers on `n_rows` rows
/// holds at its peak, in bytes, and the layer where it peaks: the layers trained so
/// far, three `v x h` float arrays of the layer in training (its weights, their
/// increments and the best weights of the early stopping), its input rows (the
/// caller's data for the first layer, not counted) and its output rows. Saturating:
/// an absurd size gives a huge figure, never an overflow.
pub(crate) fn training_peak(n_rows: usize, n_cols: usize, hidden: &[usize]) -> (u128, usize) {
    let rows = n_rows as u128;
    let (mut kept, mut peak, mut at) = (0u128, 0u128, 0);
    let mut v = n_cols as u128;
    for (l, &h) in hidden.iter().enumerate() {
        let h = h as u128;
        let weights = v.saturating_mul(h).saturating_mul(4);
        let input = if l == 0 {
            0
        } else {
            rows.saturating_mul(v).saturating_mul(4)
        };
        let need = kept
            .saturating_add(weights.saturating_mul(3))
            .saturating_add(input)
            .saturating_add(rows.saturating_mul(h).saturating_mul(4));
        if need > peak {
            (peak, at) = (need, l);
        }
        kept = kept.saturating_add(weights);
        v = h;
    }
    (peak, at)
}

/// Refuses, before any work, a network whose training cannot have its memory:
/// `extra` bytes held beside it (the model's bags; 0 for the caller's own data) plus
/// [`training_peak`]. `LDF_ERR_TOO_LARGE` with the figure, not a failure layers later.
pub(crate) fn check_training_memory(
    n_rows: usize,
    n_cols: usize,
    hidden: &[usize],
    extra: u128,
) -> Result<()> {
    let (peak, l) = training_peak(n_rows, n_cols, hidden);
    let bytes = peak.saturating_add(extra);
    if crate::error::can_allocate(bytes) {
        return Ok(());
    }
    let v = if l == 0 { n_cols } else { hidden[l - 1] };
    let beside = if extra > 0 {
        format!(", {} of it the training bags", size_text(extra))
    } else {
        String::new()
    };
    Err(Error::TooLarge(format!(
        "training a network of {n_cols} inputs and hidden layers {hidden:?} on {n_rows} \
         rows needs about {} (at layer {l}, {v} x {} weights{beside}), which cannot be \
         allocated; use smaller layers",
        size_text(bytes),
        hidden[l]
    )))
}

/// A byte count for a message: "1.2 GB", "340.0 MB".
fn size_text(bytes: u128) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{bytes} bytes")
    }
}

/// Fills `*out` with the defaults: layers 1000, 800, 400; Bernoulli visible units;
/// learning rate 0.1; momentum 0.5 for 5 epochs, then 0.9; weight decay 2e-4; initial
/// weights 0.01 N(0, 1); batches of 100; 30 epochs per layer; CD-1; 5% held out for
/// early stopping with patience 5; seed 0; no callbacks. NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_params_default(out: *mut LdfDbnParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Trains a DBN on `data`, `n_rows x n_cols` row-major floats (values in `[0, 1]`
/// for Bernoulli visible units, finite for Gaussian ones), greedily layer by layer
/// by contrastive divergence, and stores the new network in `*out`. `params == NULL`:
/// the defaults. Deterministic for a seed, whatever the thread count. Memory: the
/// caller's data is not copied; training holds about three `v x h` float arrays for
/// the layer in training and `n_rows x (h_l + h_(l+1))` floats of activations.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (zero rows or columns, a NaN or
/// infinite value, a value outside `[0, 1]` for Bernoulli units, a layer size 0,
/// parameters outside their domains); `LDF_ERR_TOO_LARGE` (sizes that overflow,
/// memory that cannot be had: refused before any work, with the figure);
/// `LDF_ERR_NUMERICAL` (training diverged: lower the learning rate);
/// `LDF_ERR_CANCELLED`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_train(
    data: *const f32,
    n_rows: usize,
    n_cols: usize,
    params: *const LdfDbnParams,
    out: *mut *mut LdfDbn,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: see `read_params`.
        let p = unsafe { read_params(params, default_params())? };
        let rust = rust_params(&p)?;
        let n = values(n_rows, n_cols)?;
        // SAFETY: the caller promises n_rows * n_cols floats at `data`.
        let data = unsafe { slice(data, n, "data")? };
        check_training_memory(n_rows, n_cols, &rust.hidden, 0)?;
        let callbacks = Callbacks {
            progress: p.progress,
            progress_user_data: p.progress_user_data,
            on_epoch: p.on_epoch,
            on_epoch_user_data: p.on_epoch_user_data,
        };
        let dbn = Dbn::train(data, n_rows, n_cols, &rust, &callbacks)?;
        hand_out(dbn, out);
        Ok(())
    })
}

/// The features of `n_rows` rows of `data` (`n_rows x n_cols` row-major floats,
/// `n_cols == ldf_dbn_input_dim(dbn)`): `out` receives `n_rows x
/// ldf_dbn_output_dim(dbn)` floats, row-major, the top layer's hidden probabilities.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (zero rows, `n_cols` other than the
/// network's input, a NaN or infinite value, a value outside `[0, 1]` for a Bernoulli
/// network); `LDF_ERR_TOO_LARGE`. Nothing is written on failure. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_forward(
    dbn: *const LdfDbn,
    data: *const f32,
    n_rows: usize,
    n_cols: usize,
    out: *mut f32,
) -> LdfStatus {
    guard(|| {
        let d = dbn_ref(dbn)?;
        out_ptr(out, "out")?;
        let n = values(n_rows, n_cols)?;
        // SAFETY: the caller promises n_rows * n_cols floats at `data`.
        let data = unsafe { slice(data, n, "data")? };
        let m = values(n_rows, d.output_dim())?;
        // SAFETY: the caller promises n_rows * output_dim writable floats; the input is
        // checked before anything is written.
        let out = unsafe { slice_mut(out, m, "out")? };
        d.forward_into(data, n_rows, n_cols, out)
    })
}

/// The features per row `ldf_dbn_forward` writes (the top layer's size); 0 for NULL
/// or a handle that is not a live network. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_output_dim(dbn: *const LdfDbn) -> usize {
    guard_or_here(0, || dbn_ref(dbn).map(Dbn::output_dim).unwrap_or(0))
}

/// The columns the network takes (`n_cols` of `ldf_dbn_forward`); 0 for NULL or a
/// handle that is not a live network. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_input_dim(dbn: *const LdfDbn) -> usize {
    guard_or_here(0, || dbn_ref(dbn).map(Dbn::input_dim).unwrap_or(0))
}

/// Writes the network to the file `path` (libldf's safetensors container, kind
/// `dbn`, format version 1: weights and biases as named f32 tensors, layer sizes and
/// every training parameter as metadata), atomically (a temporary sibling, then a
/// rename). Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (path not UTF-8),
/// `LDF_ERR_IO`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_save(dbn: *const LdfDbn, path: *const c_char) -> LdfStatus {
    guard(|| {
        let d = dbn_ref(dbn)?;
        // SAFETY: see `path_of`.
        let path = unsafe { path_of(path)? };
        d.save(path)
    })
}

/// Reads a network written by `ldf_dbn_save` into a new `*out`. Errors:
/// `LDF_ERR_NULL`; `LDF_ERR_IO` (cannot read); `LDF_ERR_FORMAT` (truncated,
/// corrupted, not a libldf dbn file, or inconsistent sizes); `LDF_ERR_UNSUPPORTED_VERSION`
/// (written by a newer libldf). `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_load(path: *const c_char, out: *mut *mut LdfDbn) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: see `path_of`.
        let path = unsafe { path_of(path)? };
        let dbn = Dbn::load(path)?;
        hand_out(dbn, out);
        Ok(())
    })
}

/// Releases a network; NULL is a no-op; a second free is caught in the common case (what
/// is and is not detected: `LDF_ERR_INVALID_ARG`).
#[no_mangle]
pub unsafe extern "C" fn ldf_dbn_free(dbn: *mut LdfDbn) {
    guard_or_here((), || {
        if dbn.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from ldf_dbn_train/_load; the tag check
        // refuses the commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*dbn).magic != LIVE {
                return;
            }
            (*dbn).magic = FREED;
            drop(Box::from_raw(dbn));
        }
    })
}
