//! The deep belief network that turns LGA-BoFs into local deep features
//! (`method.md` §4): restricted Boltzmann machines trained greedily, bottom up, by
//! contrastive divergence, each layer's hidden probabilities the next one's data; the
//! feature of a row is the top layer's hidden probabilities.
//!
//! * [`Dbn::train`] trains the stack on a row-major `n_rows x n_cols` `f32` matrix;
//!   [`Dbn::forward`] runs it; [`Dbn::save`] / [`Dbn::load`] keep it in libldf's
//!   versioned container (kind `dbn`, see [`mod@file`]).
//! * Training is GEMM-bound: per mini-batch of `b` rows and a `v -> h` layer, three
//!   products of `2 b v h` flops (`v0 W`, `h W'`, `v1 W`) and one of `4 b v h` (the
//!   weight gradient, stacked), each a single-threaded faer GEMM per fixed output
//!   block, blocks in parallel on the current rayon pool, with the elementwise work
//!   fused behind each block (see [`rbm`]). Nothing is allocated per batch.
//! * Deterministic: every random draw is a function of `(seed, layer, epoch, batch,
//!   element)` ([`rng`]) and every sum runs in a fixed order inside a fixed block, so a
//!   seed gives the same bits whatever the thread count.
//!
//! # Memory
//!
//! Training holds the caller's matrix (borrowed, never copied), and for each layer its
//! weights, their momentum increments (and, with early stopping, the best weights so
//! far: three `v x h` `f32` arrays in all), batch buffers of `(2b)(v + h) + b h`
//! values, and the training data of the layer above it (`n_rows x h` `f32`): at most
//! two layers' activations exist at once, the input of the layer being trained and
//! the output it produces for the next, e.g. `n_rows x (1000 + 800) x 4` bytes for the
//! paper's 5050-1000-800-400 net (58 MB at 8,000 rows). The forward pass needs
//! `512 x (widest two layers)` values per worker thread besides its output.

pub mod encoder;
pub mod file;
pub(crate) mod kernels;
pub mod metric;
pub mod rbm;
pub mod rng;

use rayon::prelude::*;

use crate::error::{try_zeroed, Error, Result};
use crate::progress::{Progress, Tracker};
pub use rbm::{CdHyper, CdState, Draws, Rbm};

/// The kind of the first layer's visible units (upper layers are always Bernoulli:
/// their data are probabilities).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VisibleUnits {
    /// Values in `[0, 1]`, taken as probabilities (LGA-BoF entries).
    Bernoulli,
    /// Real values with unit variance (standardize the columns first); the
    /// reconstruction is the mean `W h + a`, without noise. Usually wants a learning
    /// rate 10-100x below the Bernoulli one.
    Gaussian,
}

/// How to train a [`Dbn`]. [`DbnParams::default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct DbnParams {
    /// Hidden layer sizes, bottom up (the input size is the data's column count).
    /// Default `[1000, 800, 400]` (the paper's net).
    pub hidden: Vec<usize>,
    /// The first layer's visible units. Default Bernoulli.
    pub visible: VisibleUnits,
    /// Step on the mean gradient of a mini-batch, > 0. Default 0.1.
    pub learning_rate: f32,
    /// Momentum of the first `momentum_epochs` epochs of each layer, in `[0, 1)`.
    /// Default 0.5.
    pub initial_momentum: f32,
    /// Momentum afterwards, in `[0, 1)`. Default 0.9.
    pub final_momentum: f32,
    /// Epochs at `initial_momentum`. Default 5.
    pub momentum_epochs: usize,
    /// L2 weight decay (on the weights, not the biases), >= 0. Default 2e-4.
    pub weight_decay: f32,
    /// Standard deviation of the initial weights, >= 0. Default 0.01.
    pub init_scale: f32,
    /// Rows per mini-batch, >= 1 (more than the training rows: one batch). Default 100.
    pub batch_size: usize,
    /// Epochs per layer (at most, with early stopping), >= 1. Default 30.
    pub epochs: usize,
    /// Gibbs steps of contrastive divergence, >= 1. Default 1.
    pub cd_k: usize,
    /// Fraction of the rows held out (chosen by the seed) to measure the mean-field
    /// reconstruction error for early stopping, in `[0, 1)`; 0 turns early stopping
    /// off. Default 0.05.
    pub holdout_fraction: f64,
    /// Early stopping: a layer stops after this many epochs without a new best
    /// held-out error and keeps its best weights, >= 1. Default 5.
    pub patience: usize,
    /// Seeds the initial weights, the held-out rows, the batch order and the samples.
    pub seed: u64,
}

impl Default for DbnParams {
    fn default() -> DbnParams {
        DbnParams {
            hidden: vec![1000, 800, 400],
            visible: VisibleUnits::Bernoulli,
            learning_rate: 0.1,
            initial_momentum: 0.5,
            final_momentum: 0.9,
            momentum_epochs: 5,
            weight_decay: 2e-4,
            init_scale: 0.01,
            batch_size: 100,
            epochs: 30,
            cd_k: 1,
            holdout_fraction: 0.05,
            patience: 5,
            seed: 0,
        }
    }
}

/// What a layer's epoch did, as passed to [`DbnObserver::epoch`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpochReport {
    /// The layer being trained, 0-based from the bottom.
    pub layer: usize,
    /// The layers of the stack.
    pub n_layers: usize,
    /// The epoch just finished, 1-based.
    pub epoch: usize,
    /// The most epochs this layer runs.
    pub epochs: usize,
    /// Mean squared error per value of the epoch's reconstructions of its training
    /// batches (`v0` against `v1` of the first Gibbs step, as the batches were
    /// trained).
    pub train_error: f64,
    /// Mean squared error per value of the mean-field reconstruction of the held-out
    /// rows after the epoch; NaN without a hold-out.
    pub holdout_error: f64,
    /// The momentum the epoch used.
    pub momentum: f32,
}

/// Watches training: a progress fraction (about once per mini-batch, rate-limited)
/// and one report per layer per epoch. Either returning `false` cancels the
/// training, which then returns [`Error::Cancelled`] and no network. Both default to
/// "go on".
pub trait DbnObserver: Sync {
    /// The fraction of the training done; `false` cancels.
    fn progress(&self, _fraction: f64) -> bool {
        true
    }
    /// A layer's epoch just finished; `false` cancels.
    fn epoch(&self, _report: &EpochReport) -> bool {
        true
    }
}

/// The observer that watches nothing.
pub struct Quiet;
impl DbnObserver for Quiet {}

struct AsProgress<'a>(&'a dyn DbnObserver);
impl Progress for AsProgress<'_> {
    fn report(&self, fraction: f64) -> bool {
        self.0.progress(fraction)
    }
}

/// A trained stack of RBMs: immutable, `Send + Sync`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dbn {
    layers: Vec<Rbm>,
    params: DbnParams,
    epochs_trained: Vec<usize>,
}

fn invalid(m: String) -> Error {
    Error::InvalidArgument(m)
}

impl DbnParams {
    /// Refuses parameters outside their documented domains.
    pub fn validate(&self) -> Result<()> {
        if self.hidden.is_empty() {
            return Err(invalid(
                "the network needs at least one hidden layer".into(),
            ));
        }
        if let Some(l) = self.hidden.iter().position(|&h| h == 0) {
            return Err(invalid(format!("hidden layer {l} has size 0")));
        }
        let lr = self.learning_rate;
        if !(lr.is_finite() && lr > 0.0) {
            return Err(invalid(format!(
                "learning_rate is {lr}: use a finite value > 0"
            )));
        }
        for (name, m) in [
            ("initial_momentum", self.initial_momentum),
            ("final_momentum", self.final_momentum),
        ] {
            if !(0.0..1.0).contains(&m) {
                return Err(invalid(format!("{name} is {m}: use a value in [0, 1)")));
            }
        }
        for (name, x) in [
            ("weight_decay", self.weight_decay),
            ("init_scale", self.init_scale),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(invalid(format!("{name} is {x}: use a finite value >= 0")));
            }
        }
        for (name, n) in [
            ("batch_size", self.batch_size),
            ("epochs", self.epochs),
            ("cd_k", self.cd_k),
            ("patience", self.patience),
        ] {
            if n == 0 {
                return Err(invalid(format!("{name} is 0: use at least 1")));
            }
        }
        let f = self.holdout_fraction;
        if !(0.0..1.0).contains(&f) {
            return Err(invalid(format!(
                "holdout_fraction is {f}: use a value in [0, 1) (0 = no early stopping)"
            )));
        }
        Ok(())
    }
}

/// Checks a row-major `n_rows x n_cols` matrix: sizes, finiteness, and for Bernoulli
/// units the range `[0, 1]`.
fn check_data(data: &[f32], n_rows: usize, n_cols: usize, visible: VisibleUnits) -> Result<()> {
    if n_rows == 0 {
        return Err(invalid("the data has no rows (n_rows = 0)".into()));
    }
    if n_cols == 0 {
        return Err(invalid("the data has no columns (n_cols = 0)".into()));
    }
    let n = n_rows
        .checked_mul(n_cols)
        .filter(|&n| n <= isize::MAX as usize / 4)
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "{n_rows} x {n_cols} values overflow the address space"
            ))
        })?;
    if data.len() != n {
        return Err(invalid(format!(
            "the data holds {} values, not n_rows x n_cols = {n}",
            data.len()
        )));
    }
    // One pass over rows in parallel; the first bad row (in row order) is then searched
    // for its column.
    let bernoulli = visible == VisibleUnits::Bernoulli;
    let ok = |x: &f32| x.is_finite() && (!bernoulli || (0.0..=1.0).contains(x));
    if let Some(r) = data
        .par_chunks(n_cols)
        .position_first(|row| !row.iter().fold(true, |good, x| good & ok(x)))
    {
        let row = &data[r * n_cols..(r + 1) * n_cols];
        let c = row.iter().position(|x| !ok(x)).unwrap_or(0);
        let x = row[c];
        return Err(invalid(if x.is_finite() {
            format!(
                "the data value at row {r}, column {c} is {x}: Bernoulli visible units take \
                 values in [0, 1] (scale the data, or use Gaussian visible units)"
            )
        } else {
            format!("the data value at row {r}, column {c} is {x}: every value must be finite")
        }));
    }
    Ok(())
}

/// Column means of `rows` of the row-major `data`: partial sums over fixed chunks of
/// rows (in row order, in parallel), then the chunks' sums in chunk order.
fn column_means(data: &[f32], n_cols: usize, rows: &[usize]) -> Vec<f64> {
    const ROWS: usize = 256;
    let partial: Vec<Vec<f64>> = rows
        .par_chunks(ROWS)
        .map(|chunk| {
            let mut acc = vec![0.0f64; n_cols];
            for &r in chunk {
                for (a, &x) in acc.iter_mut().zip(&data[r * n_cols..(r + 1) * n_cols]) {
                    *a += x as f64;
                }
            }
            acc
        })
        .collect();
    let mut means = vec![0.0f64; n_cols];
    for p in &partial {
        for (m, x) in means.iter_mut().zip(p) {
            *m += x;
        }
    }
    for m in means.iter_mut() {
        *m /= rows.len() as f64;
    }
    means
}

/// Initial visible biases (Hinton's guide §8): `log(p / (1 - p))` of each column's
/// mean `p` (clamped to `[0.001, 0.999]`) for Bernoulli units, the mean for Gaussian.
fn initial_visible_bias(
    data: &[f32],
    n_cols: usize,
    rows: &[usize],
    visible: VisibleUnits,
) -> Vec<f32> {
    column_means(data, n_cols, rows)
        .into_iter()
        .map(|m| match visible {
            VisibleUnits::Bernoulli => {
                let p = m.clamp(1e-3, 1.0 - 1e-3);
                (p / (1.0 - p)).ln() as f32
            }
            VisibleUnits::Gaussian => m as f32,
        })
        .collect()
}

/// The data of one layer's training: the caller's matrix or an owned activation.
enum LayerData<'a> {
    Borrowed(&'a [f32]),
    Owned(Vec<f32>),
}

impl LayerData<'_> {
    fn get(&self) -> &[f32] {
        match self {
            LayerData::Borrowed(d) => d,
            LayerData::Owned(d) => d,
        }
    }
}

/// Training progress across layers, in units of `v h` multiply-adds per row.
struct Work {
    base: f64,
    total: f64,
}

impl Dbn {
    /// Trains the network on the row-major `n_rows x n_cols` `data` (not copied).
    /// Errors: zero rows or columns, a data length other than `n_rows * n_cols`, a
    /// non-finite value, a value outside `[0, 1]` with Bernoulli units, parameters
    /// outside their domains (`InvalidArgument`); sizes that overflow or memory that
    /// cannot be had (`TooLarge`); a diverging run (`Numerical`: lower the learning
    /// rate); a cancel by `observer` (`Cancelled`, and no network).
    pub fn train(
        data: &[f32],
        n_rows: usize,
        n_cols: usize,
        params: &DbnParams,
        observer: &dyn DbnObserver,
    ) -> Result<Dbn> {
        params.validate()?;
        check_data(data, n_rows, n_cols, params.visible)?;
        let mut sizes = vec![n_cols];
        sizes.extend_from_slice(&params.hidden);
        for w in sizes.windows(2) {
            rbm_size(w[0], w[1])?;
            rbm_size(n_rows, w[1])?;
        }
        // Held-out rows: a seeded choice, the same for every layer.
        let n_hold = (params.holdout_fraction * n_rows as f64).floor() as usize;
        if n_hold > 0 && n_hold == n_rows {
            return Err(invalid("holdout_fraction leaves no training rows".into()));
        }
        let mut order: Vec<usize> = (0..n_rows).collect();
        if n_hold > 0 {
            rng::Stream::new(params.seed, &[rng::HOLDOUT]).shuffle(&mut order);
        }
        let (train_rows, hold_rows) = order.split_at_mut(n_rows - n_hold);
        train_rows.sort_unstable();
        hold_rows.sort_unstable();
        let (train_rows, hold_rows) = (&*train_rows, &*hold_rows);

        let progress = AsProgress(observer);
        let tracker = Tracker::new(&progress);
        let total: f64 = sizes
            .windows(2)
            .map(|w| (w[0] * w[1]) as f64 * params.epochs as f64 * train_rows.len() as f64)
            .sum();
        let mut work = Work { base: 0.0, total };
        let mut input = LayerData::Borrowed(data);
        let mut layers = Vec::with_capacity(params.hidden.len());
        let mut epochs_trained = Vec::with_capacity(params.hidden.len());
        let n_layers = params.hidden.len();
        for (l, &h) in params.hidden.iter().enumerate() {
            let v = sizes[l];
            let visible = if l == 0 {
                params.visible
            } else {
                VisibleUnits::Bernoulli
            };
            let (rbm, epochs) = train_layer(
                input.get(),
                v,
                h,
                visible,
                train_rows,
                hold_rows,
                l,
                n_layers,
                params,
                observer,
                &tracker,
                &work,
            )?;
            work.base += (v * h) as f64 * params.epochs as f64 * train_rows.len() as f64;
            if l + 1 < n_layers {
                let mut next = try_zeroed(n_rows * h, "the next layer's data")?;
                rbm.hidden_rows(input.get(), &mut next);
                input = LayerData::Owned(next);
            }
            layers.push(rbm);
            epochs_trained.push(epochs);
        }
        tracker.report(1.0);
        tracker.check("DBN training")?;
        Ok(Dbn {
            layers,
            params: params.clone(),
            epochs_trained,
        })
    }

    /// A network from trained layers (each layer's `n_hidden` the next one's
    /// `n_visible`; upper layers Bernoulli), with the parameters that trained it.
    pub fn from_layers(
        layers: Vec<Rbm>,
        params: DbnParams,
        epochs_trained: Vec<usize>,
    ) -> Result<Dbn> {
        if layers.is_empty() || epochs_trained.len() != layers.len() {
            return Err(Error::Format(
                "a network needs at least one layer and one epoch count per layer".into(),
            ));
        }
        for (l, w) in layers.windows(2).enumerate() {
            if w[0].n_hidden() != w[1].n_visible() {
                return Err(Error::Format(format!(
                    "layer {l} has {} hidden units but layer {} has {} visible units",
                    w[0].n_hidden(),
                    l + 1,
                    w[1].n_visible()
                )));
            }
            if w[1].visible_units() != VisibleUnits::Bernoulli {
                return Err(Error::Format(format!(
                    "layer {} has Gaussian visible units; only the first layer may",
                    l + 1
                )));
            }
        }
        let hidden: Vec<usize> = layers.iter().map(Rbm::n_hidden).collect();
        if hidden != params.hidden || layers[0].visible_units() != params.visible {
            return Err(Error::Format(
                "the layers disagree with the parameters' layer sizes or visible units".into(),
            ));
        }
        Ok(Dbn {
            layers,
            params,
            epochs_trained,
        })
    }

    /// The columns the network takes.
    pub fn input_dim(&self) -> usize {
        self.layers[0].n_visible()
    }

    /// The features per row it returns (the top layer's size).
    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].n_hidden()
    }

    /// The trained RBMs, bottom up.
    pub fn layers(&self) -> &[Rbm] {
        &self.layers
    }

    /// The parameters it was trained with.
    pub fn params(&self) -> &DbnParams {
        &self.params
    }

    /// Epochs each layer ran (fewer than `params().epochs` after early stopping;
    /// early stopping keeps the weights of the best epoch).
    pub fn epochs_trained(&self) -> &[usize] {
        &self.epochs_trained
    }

    /// The top layer's hidden probabilities of each row of the row-major
    /// `n_rows x n_cols` `data`: `n_rows x output_dim()` values, row-major.
    pub fn forward(&self, data: &[f32], n_rows: usize, n_cols: usize) -> Result<Vec<f32>> {
        self.check_input(data, n_rows, n_cols)?;
        let mut out = try_zeroed(rbm_size(n_rows, self.output_dim())?, "the features")?;
        self.forward_checked(data, &mut out);
        Ok(out)
    }

    /// As [`Dbn::forward`], into `out` (`n_rows x output_dim()` values).
    pub fn forward_into(
        &self,
        data: &[f32],
        n_rows: usize,
        n_cols: usize,
        out: &mut [f32],
    ) -> Result<()> {
        self.check_input(data, n_rows, n_cols)?;
        let need = rbm_size(n_rows, self.output_dim())?;
        if out.len() != need {
            return Err(Error::BufferTooSmall(format!(
                "the output holds {} values, {need} needed",
                out.len()
            )));
        }
        self.forward_checked(data, out);
        Ok(())
    }

    pub(crate) fn check_input(&self, data: &[f32], n_rows: usize, n_cols: usize) -> Result<()> {
        if n_cols != self.input_dim() && n_cols != 0 {
            return Err(invalid(format!(
                "the data has {n_cols} columns but the network takes {}",
                self.input_dim()
            )));
        }
        check_data(data, n_rows, n_cols, self.params.visible)
    }

    fn forward_checked(&self, data: &[f32], out: &mut [f32]) {
        let v = self.input_dim();
        let widest = self.layers.iter().map(Rbm::n_hidden).max().unwrap_or(0);
        data.par_chunks(rbm::ROW_BLOCK * v)
            .zip(out.par_chunks_mut(rbm::ROW_BLOCK * self.output_dim()))
            .for_each(|(x, y)| {
                let nr = x.len() / v;
                let mut a = vec![0.0f32; nr * widest];
                let mut b = vec![0.0f32; nr * widest];
                let last = self.layers.len() - 1;
                let mut src: &[f32] = x;
                for (l, rbm) in self.layers.iter().enumerate() {
                    let n = nr * rbm.n_hidden();
                    if l == last {
                        rbm.hidden_block(src, y);
                    } else {
                        rbm.hidden_block(src, &mut a[..n]);
                        std::mem::swap(&mut a, &mut b);
                        src = &b[..n];
                    }
                }
            });
    }
}

fn rbm_size(a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b)
        .filter(|&n| n <= isize::MAX as usize / 8)
        .ok_or_else(|| Error::TooLarge(format!("{a} x {b} values overflow the address space")))
}

/// Trains one layer; returns it and the epochs it ran.
#[allow(clippy::too_many_arguments)]
fn train_layer(
    data: &[f32],
    v: usize,
    h: usize,
    visible: VisibleUnits,
    train_rows: &[usize],
    hold_rows: &[usize],
    layer: usize,
    n_layers: usize,
    p: &DbnParams,
    observer: &dyn DbnObserver,
    tracker: &Tracker<'_>,
    work: &Work,
) -> Result<(Rbm, usize)> {
    let a0 = initial_visible_bias(data, v, train_rows, visible);
    let mut rbm = Rbm::init(visible, h, a0, p.init_scale, p.seed, layer)?;
    let b = p.batch_size.min(train_rows.len());
    let mut st = CdState::new(v, h, b)?;
    let mut order = train_rows.to_vec();
    let early = !hold_rows.is_empty();
    let mut best: Option<(f64, Rbm)> = None;
    let mut since_best = 0;
    let cancelled = || Error::Cancelled("DBN training was cancelled by the observer".into());
    let per_row = (v * h) as f64;
    let mut epochs_run = 0;
    for epoch in 0..p.epochs {
        let momentum = if epoch < p.momentum_epochs {
            p.initial_momentum
        } else {
            p.final_momentum
        };
        let hyper = CdHyper {
            learning_rate: p.learning_rate,
            momentum,
            weight_decay: p.weight_decay,
            cd_k: p.cd_k,
        };
        order.copy_from_slice(train_rows);
        rng::Stream::new(p.seed, &[rng::SHUFFLE, layer as u64, epoch as u64]).shuffle(&mut order);
        let mut err = 0.0;
        for (batch, rows) in order.chunks(b).enumerate() {
            st.gather(data, rows);
            let draws = Draws::Seeded(rng::Stream::new(
                p.seed,
                &[rng::SAMPLE, layer as u64, epoch as u64, batch as u64],
            ));
            err += rbm.cd_batch(&mut st, rows.len(), &hyper, &draws);
            let done =
                work.base + per_row * (epoch * train_rows.len() + batch * b + rows.len()) as f64;
            if !tracker.report(done / work.total) {
                return Err(cancelled());
            }
        }
        epochs_run = epoch + 1;
        let train_error = err / (train_rows.len() as f64 * v as f64);
        if !train_error.is_finite() {
            return Err(Error::Numerical(format!(
                "layer {layer} diverged in epoch {} (reconstruction error {train_error}): \
                 lower the learning rate",
                epoch + 1
            )));
        }
        let holdout_error = if early {
            rbm.mean_field_error(&mut st, data, hold_rows)
        } else {
            f64::NAN
        };
        let report = EpochReport {
            layer,
            n_layers,
            epoch: epoch + 1,
            epochs: p.epochs,
            train_error,
            holdout_error,
            momentum,
        };
        if !observer.epoch(&report) {
            return Err(cancelled());
        }
        if early {
            let improved = best.as_ref().is_none_or(|(e, _)| holdout_error < *e);
            if improved {
                match &mut best {
                    Some((e, kept)) => {
                        *e = holdout_error;
                        copy_params(&rbm, kept);
                    }
                    None => best = Some((holdout_error, rbm.clone())),
                }
                since_best = 0;
            } else {
                since_best += 1;
                if since_best >= p.patience {
                    break;
                }
            }
        }
    }
    // Early stopping keeps the best epoch's weights.
    if since_best > 0 {
        if let Some((_, kept)) = best {
            rbm = kept;
        }
    }
    Ok((rbm, epochs_run))
}

/// Copies `src`'s parameters into `dst` (same shape) without reallocating.
fn copy_params(src: &Rbm, dst: &mut Rbm) {
    let (w, a, c) = dst.params_mut();
    w.copy_from_slice(src.weights());
    a.copy_from_slice(src.visible_bias());
    c.copy_from_slice(src.hidden_bias());
}
