//! One restricted Boltzmann machine and its contrastive-divergence training.
//!
//! # Layout and blocking
//!
//! A mini-batch of `b` rows lives in two stacked buffers, each stored unit-major (all
//! the batch's values of one unit are contiguous):
//!
//! * `v_stack`: `n_visible` columns of `2b` values, the data `v0` (rows `0..b`) over
//!   the reconstruction `v1` (rows `b..2b`);
//! * `h_stack`: `n_hidden` columns of `2b` values, `p(h | v0)` over `-p(h | v1)`.
//!
//! so the weight gradient `v0' p(h|v0) - v1' p(h|v1)` is one product
//! `[v0; v1]' [p0; -p1]` with inner dimension `2b`, and every parallel output block
//! (a range of hidden units, of visible units, or of weight rows) is one contiguous
//! chunk. Each block is one single-threaded faer GEMM followed, while the block is hot
//! in cache, by its fused elementwise pass (bias, logistic, sampling, error, momentum
//! and weight update). Blocks have fixed sizes and every sum runs inside one block in
//! a fixed order, so the result bits do not depend on the thread count.
//!
//! # Sampling convention (Hinton, *A practical guide to training RBMs*, 2010, §3)
//!
//! The hidden states that drive each reconstruction are sampled (`h = 1` where a
//! uniform draw is below `p(h | v)`); everything else uses probabilities: the
//! reconstruction `v1` is `p(v | h)` (Bernoulli) or the mean `W h + a` (Gaussian, unit
//! variance, no noise), and both the positive and the negative statistics use the
//! hidden probabilities `p(h | v0)` and `p(h | v1)`. With CD-k, `k > 1`, the hidden
//! probabilities of each intermediate step are sampled again to drive the next one.

use faer::{Accum, MatMut, MatRef};
use rayon::prelude::*;

use super::kernels::{gemm, sigmoid};
use super::rng::{self, Stream};
use super::VisibleUnits;
use crate::error::{try_zeroed, Error, Result};

/// Hidden units per output block of the two `v W` products.
pub(crate) const HIDDEN_BLOCK: usize = 128;
/// Visible units per output block of the reconstruction `h W'`.
pub(crate) const VISIBLE_BLOCK: usize = 256;
/// Weight rows per output block of the gradient product and the update.
pub(crate) const WEIGHT_BLOCK: usize = 128;
/// Rows per block of the inference products (next layer's data, forward pass).
pub(crate) const ROW_BLOCK: usize = 512;
/// Visible units per block when a batch is gathered into `v_stack`.
const GATHER_BLOCK: usize = 64;

/// A trained (or being trained) RBM: `n_visible x n_hidden` weights, row-major, and the
/// two bias vectors. `p(h_j = 1 | v) = sigmoid(sum_i v_i W_ij + c_j)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rbm {
    n_visible: usize,
    n_hidden: usize,
    visible: VisibleUnits,
    weights: Vec<f32>,
    visible_bias: Vec<f32>,
    hidden_bias: Vec<f32>,
}

/// The hyper-parameters of one CD update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CdHyper {
    pub learning_rate: f32,
    pub momentum: f32,
    pub weight_decay: f32,
    /// Gibbs steps of the negative phase (CD-k), >= 1.
    pub cd_k: usize,
}

/// Where the uniform draws of the hidden-state sampling come from. The draw for step
/// `s` (`0..cd_k`), batch row `r` and hidden unit `j` is at index
/// `(s * b + r) * n_hidden + j`; a hidden unit is on when its draw is below its
/// probability.
#[derive(Clone, Copy, Debug)]
pub enum Draws<'a> {
    /// From a counter-based stream (what training uses).
    Seeded(Stream),
    /// Given by the caller: `cd_k * b * n_hidden` values in `[0, 1)`.
    Given(&'a [f32]),
}

impl Draws<'_> {
    #[inline(always)]
    fn at(&self, i: usize) -> f32 {
        match self {
            Draws::Seeded(s) => s.uniform(i as u64),
            Draws::Given(d) => d[i],
        }
    }
}

/// The buffers of CD training, allocated once per layer (nothing is allocated per
/// batch): the stacked batch buffers, the momentum increments, the bias gradients.
pub struct CdState {
    n_visible: usize,
    n_hidden: usize,
    max_batch: usize,
    v_stack: Vec<f32>,
    h_stack: Vec<f32>,
    h_sample: Vec<f32>,
    inc_w: Vec<f32>,
    inc_a: Vec<f32>,
    inc_c: Vec<f32>,
    grad_a: Vec<f32>,
    grad_c: Vec<f32>,
    err_parts: Vec<f64>,
}

fn product(a: usize, b: usize, what: &str) -> Result<usize> {
    a.checked_mul(b)
        .filter(|&n| n <= isize::MAX as usize / 8)
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "{what}: {a} x {b} values overflow the address space"
            ))
        })
}

impl CdState {
    /// Buffers for batches of up to `max_batch` rows.
    pub fn new(n_visible: usize, n_hidden: usize, max_batch: usize) -> Result<CdState> {
        let two_b = product(max_batch, 2, "batch")?;
        Ok(CdState {
            n_visible,
            n_hidden,
            max_batch,
            v_stack: try_zeroed(product(n_visible, two_b, "batch buffer")?, "batch buffer")?,
            h_stack: try_zeroed(product(n_hidden, two_b, "batch buffer")?, "batch buffer")?,
            h_sample: try_zeroed(
                product(n_hidden, max_batch, "batch buffer")?,
                "batch buffer",
            )?,
            inc_w: try_zeroed(
                product(n_visible, n_hidden, "weights")?,
                "weight increments",
            )?,
            inc_a: vec![0.0; n_visible],
            inc_c: vec![0.0; n_hidden],
            grad_a: vec![0.0; n_visible],
            grad_c: vec![0.0; n_hidden],
            err_parts: vec![0.0; n_visible.div_ceil(VISIBLE_BLOCK)],
        })
    }

    /// The momentum increments of the weights (`n_visible x n_hidden`, row-major), as
    /// left by the last update.
    pub fn weight_increment(&self) -> &[f32] {
        &self.inc_w
    }

    pub fn visible_bias_increment(&self) -> &[f32] {
        &self.inc_a
    }

    pub fn hidden_bias_increment(&self) -> &[f32] {
        &self.inc_c
    }

    /// Gathers `rows` of the row-major `data` as the next batch.
    pub(crate) fn gather(&mut self, data: &[f32], rows: &[usize]) {
        gather(data, self.n_visible, rows, &mut self.v_stack);
    }
}

/// What the hidden pass does after `sigmoid(x + c)`.
#[derive(Clone, Copy, PartialEq)]
enum HiddenMode {
    /// Keep `p`, sample the states of Gibbs step `step` into `h_sample`.
    Sample(usize),
    /// Keep `p` and copy it into `h_sample` (mean field, for the held-out error).
    Copy,
    /// Store `-p` and the hidden bias gradient `sum_r p0 - p1`.
    Final,
}

impl Rbm {
    /// An RBM from its parts; lengths must agree and every value be finite.
    pub fn from_parts(
        visible: VisibleUnits,
        n_visible: usize,
        n_hidden: usize,
        weights: Vec<f32>,
        visible_bias: Vec<f32>,
        hidden_bias: Vec<f32>,
    ) -> Result<Rbm> {
        if n_visible == 0 || n_hidden == 0 {
            return Err(Error::InvalidArgument(format!(
                "an RBM needs at least one visible and one hidden unit ({n_visible} x {n_hidden})"
            )));
        }
        let nw = product(n_visible, n_hidden, "weights")?;
        if weights.len() != nw || visible_bias.len() != n_visible || hidden_bias.len() != n_hidden {
            return Err(Error::InvalidArgument(format!(
                "RBM {n_visible} x {n_hidden}: {} weights, {} visible and {} hidden biases given",
                weights.len(),
                visible_bias.len(),
                hidden_bias.len()
            )));
        }
        let finite = |v: &[f32]| v.par_iter().all(|x| x.is_finite());
        if !(finite(&weights) && finite(&visible_bias) && finite(&hidden_bias)) {
            return Err(Error::InvalidArgument(
                "RBM parameters must all be finite".into(),
            ));
        }
        Ok(Rbm {
            n_visible,
            n_hidden,
            visible,
            weights,
            visible_bias,
            hidden_bias,
        })
    }

    /// A fresh RBM: weights `init_scale * N(0, 1)` drawn per element from `(seed,
    /// layer)`, the given visible biases, zero hidden biases.
    pub(crate) fn init(
        visible: VisibleUnits,
        n_hidden: usize,
        visible_bias: Vec<f32>,
        init_scale: f32,
        seed: u64,
        layer: usize,
    ) -> Result<Rbm> {
        let n_visible = visible_bias.len();
        let mut weights = try_zeroed(product(n_visible, n_hidden, "weights")?, "weights")?;
        let stream = Stream::new(seed, &[rng::INIT, layer as u64]);
        weights
            .par_chunks_mut(n_hidden)
            .enumerate()
            .for_each(|(i, row)| {
                for (j, w) in row.iter_mut().enumerate() {
                    *w = init_scale * stream.normal((i * n_hidden + j) as u64) as f32;
                }
            });
        Ok(Rbm {
            n_visible,
            n_hidden,
            visible,
            weights,
            visible_bias,
            hidden_bias: vec![0.0; n_hidden],
        })
    }

    pub fn n_visible(&self) -> usize {
        self.n_visible
    }

    pub fn n_hidden(&self) -> usize {
        self.n_hidden
    }

    pub fn visible_units(&self) -> VisibleUnits {
        self.visible
    }

    /// `n_visible x n_hidden`, row-major.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    pub fn visible_bias(&self) -> &[f32] {
        &self.visible_bias
    }

    pub fn hidden_bias(&self) -> &[f32] {
        &self.hidden_bias
    }

    /// One CD-k update on the `n_rows x n_visible` row-major `batch` (the public,
    /// allocating face of the training step, for tests and experiments): updates the
    /// parameters and `state`'s increments and returns the summed squared error of the
    /// first reconstruction. `n_rows` must not exceed the state's batch size.
    pub fn cd_step(
        &mut self,
        state: &mut CdState,
        batch: &[f32],
        n_rows: usize,
        hyper: &CdHyper,
        draws: Draws<'_>,
    ) -> Result<f64> {
        if state.n_visible != self.n_visible || state.n_hidden != self.n_hidden {
            return Err(Error::InvalidArgument(
                "the CD state was made for another RBM shape".into(),
            ));
        }
        if n_rows == 0 || n_rows > state.max_batch || batch.len() != n_rows * self.n_visible {
            return Err(Error::InvalidArgument(format!(
                "batch of {n_rows} rows ({} values) for a state of at most {} rows of {}",
                batch.len(),
                state.max_batch,
                self.n_visible
            )));
        }
        if hyper.cd_k == 0 {
            return Err(Error::InvalidArgument("cd_k must be >= 1".into()));
        }
        if let Draws::Given(d) = draws {
            if d.len() != hyper.cd_k * n_rows * self.n_hidden {
                return Err(Error::InvalidArgument(format!(
                    "{} draws given, {} needed (cd_k x rows x hidden)",
                    d.len(),
                    hyper.cd_k * n_rows * self.n_hidden
                )));
            }
        }
        let rows: Vec<usize> = (0..n_rows).collect();
        gather(batch, self.n_visible, &rows, &mut state.v_stack);
        Ok(self.cd_batch(state, n_rows, hyper, &draws))
    }

    /// The CD-k update on the batch of `b` rows already gathered in `st.v_stack`.
    /// Returns the summed squared error of the first reconstruction.
    pub(crate) fn cd_batch(
        &mut self,
        st: &mut CdState,
        b: usize,
        hyper: &CdHyper,
        draws: &Draws<'_>,
    ) -> f64 {
        let k = hyper.cd_k;
        let mut err = 0.0;
        self.hidden_pass(st, b, 0, HiddenMode::Sample(0), draws);
        for step in 0..k {
            let last = step + 1 == k;
            let e = self.visible_pass(st, b, step == 0, last);
            if step == 0 {
                err = e;
            }
            let mode = if last {
                HiddenMode::Final
            } else {
                HiddenMode::Sample(step + 1)
            };
            self.hidden_pass(st, b, 1, mode, draws);
        }
        let alpha = hyper.learning_rate / b as f32;
        let m = hyper.momentum;
        for ((c, inc), g) in self
            .hidden_bias
            .iter_mut()
            .zip(&mut st.inc_c)
            .zip(&st.grad_c)
        {
            *inc = m * *inc + alpha * g;
            *c += *inc;
        }
        for ((a, inc), g) in self
            .visible_bias
            .iter_mut()
            .zip(&mut st.inc_a)
            .zip(&st.grad_a)
        {
            *inc = m * *inc + alpha * g;
            *a += *inc;
        }
        self.weight_pass(st, b, alpha, m, hyper.learning_rate * hyper.weight_decay);
        err
    }

    /// `h_stack[part] = sigmoid(v_stack[part] W + c)` over fixed blocks of hidden
    /// units, then what `mode` says.
    fn hidden_pass(
        &self,
        st: &mut CdState,
        b: usize,
        part: usize,
        mode: HiddenMode,
        draws: &Draws<'_>,
    ) {
        let (v, h) = (self.n_visible, self.n_hidden);
        let s = 2 * b;
        let vmat = MatRef::from_column_major_slice_with_stride(&st.v_stack[..v * s], s, v, s)
            .subrows(part * b, b);
        let wmat = MatRef::from_row_major_slice(&self.weights, v, h);
        let c = &self.hidden_bias;
        st.h_stack[..h * s]
            .par_chunks_mut(HIDDEN_BLOCK * s)
            .zip(st.h_sample[..h * b].par_chunks_mut(HIDDEN_BLOCK * b))
            .zip(st.grad_c.par_chunks_mut(HIDDEN_BLOCK))
            .enumerate()
            .for_each(|(blk, ((hc, hs), gc))| {
                let j0 = blk * HIDDEN_BLOCK;
                let nj = gc.len();
                let dst = MatMut::from_column_major_slice_with_stride_mut(hc, s, nj, s)
                    .subrows_mut(part * b, b);
                gemm(dst, Accum::Replace, vmat, wmat.subcols(j0, nj), 1.0);
                for jj in 0..nj {
                    let j = j0 + jj;
                    let cj = c[j];
                    let col = &mut hc[jj * s..(jj + 1) * s];
                    for x in col[part * b..(part + 1) * b].iter_mut() {
                        *x = sigmoid(*x + cj);
                    }
                    let out = &mut hs[jj * b..(jj + 1) * b];
                    match mode {
                        HiddenMode::Sample(step) => {
                            let p = &col[part * b..(part + 1) * b];
                            let base = step * b * h + j;
                            for (r, (o, &q)) in out.iter_mut().zip(p).enumerate() {
                                *o = if draws.at(base + r * h) < q { 1.0 } else { 0.0 };
                            }
                        }
                        HiddenMode::Copy => out.copy_from_slice(&col[part * b..(part + 1) * b]),
                        HiddenMode::Final => {
                            let (p0, p1) = col.split_at_mut(b);
                            let mut g = 0.0f32;
                            for (x0, x1) in p0.iter().zip(p1.iter_mut()) {
                                g += *x0 - *x1;
                                *x1 = -*x1;
                            }
                            gc[jj] = g;
                        }
                    }
                }
            });
    }

    /// `v_stack[1] = reconstruction(h_sample W' + a)` over fixed blocks of visible
    /// units; returns the squared error against `v_stack[0]` when `first`, and stores
    /// the visible bias gradient when `last`.
    fn visible_pass(&self, st: &mut CdState, b: usize, first: bool, last: bool) -> f64 {
        let (v, h) = (self.n_visible, self.n_hidden);
        let s = 2 * b;
        let hmat = MatRef::from_column_major_slice_with_stride(&st.h_sample[..h * b], b, h, b);
        let wmat = MatRef::from_row_major_slice(&self.weights, v, h);
        let a = &self.visible_bias;
        let visible = self.visible;
        st.v_stack[..v * s]
            .par_chunks_mut(VISIBLE_BLOCK * s)
            .zip(st.grad_a.par_chunks_mut(VISIBLE_BLOCK))
            .zip(st.err_parts.par_iter_mut())
            .enumerate()
            .for_each(|(blk, ((vc, ga), err))| {
                let i0 = blk * VISIBLE_BLOCK;
                let ni = ga.len();
                let dst =
                    MatMut::from_column_major_slice_with_stride_mut(vc, s, ni, s).subrows_mut(b, b);
                gemm(
                    dst,
                    Accum::Replace,
                    hmat,
                    wmat.subrows(i0, ni).transpose(),
                    1.0,
                );
                let mut e = 0.0f64;
                for ii in 0..ni {
                    let ai = a[i0 + ii];
                    let (v0, v1) = vc[ii * s..(ii + 1) * s].split_at_mut(b);
                    match visible {
                        VisibleUnits::Bernoulli => {
                            for x in v1.iter_mut() {
                                *x = sigmoid(*x + ai);
                            }
                        }
                        VisibleUnits::Gaussian => {
                            for x in v1.iter_mut() {
                                *x += ai;
                            }
                        }
                    }
                    if first {
                        let mut se = 0.0f32;
                        for (x0, x1) in v0.iter().zip(v1.iter()) {
                            let d = x0 - x1;
                            se += d * d;
                        }
                        e += se as f64;
                    }
                    if last {
                        let mut g = 0.0f32;
                        for (x0, x1) in v0.iter().zip(v1.iter()) {
                            g += x0 - x1;
                        }
                        ga[ii] = g;
                    }
                }
                *err = e;
            });
        st.err_parts.iter().sum()
    }

    /// Over fixed blocks of weight rows: `inc = m inc - lr wd W`, then
    /// `inc += alpha [v0; v1]' [p0; -p1]`, then `W += inc`.
    fn weight_pass(&mut self, st: &mut CdState, b: usize, alpha: f32, m: f32, decay: f32) {
        let (v, h) = (self.n_visible, self.n_hidden);
        let s = 2 * b;
        let hmat = MatRef::from_column_major_slice_with_stride(&st.h_stack[..h * s], s, h, s);
        self.weights
            .par_chunks_mut(WEIGHT_BLOCK * h)
            .zip(st.inc_w.par_chunks_mut(WEIGHT_BLOCK * h))
            .zip(st.v_stack[..v * s].par_chunks(WEIGHT_BLOCK * s))
            .for_each(|((wc, ic), vc)| {
                let ni = wc.len() / h;
                for (i, x) in ic.iter_mut().zip(wc.iter()) {
                    *i = m * *i - decay * *x;
                }
                gemm(
                    MatMut::from_row_major_slice_mut(ic, ni, h),
                    Accum::Add,
                    MatRef::from_row_major_slice(vc, ni, s),
                    hmat,
                    alpha,
                );
                for (x, i) in wc.iter_mut().zip(ic.iter()) {
                    *x += *i;
                }
            });
    }

    /// The mean squared error per value of the mean-field reconstruction
    /// (`v -> p(h|v) -> p(v|h)`, no sampling) of `rows` of `data`, in batches.
    pub(crate) fn mean_field_error(&self, st: &mut CdState, data: &[f32], rows: &[usize]) -> f64 {
        let mut total = 0.0;
        for chunk in rows.chunks(st.max_batch) {
            gather(data, self.n_visible, chunk, &mut st.v_stack);
            let b = chunk.len();
            self.hidden_pass(st, b, 0, HiddenMode::Copy, &Draws::Given(&[]));
            total += self.visible_pass(st, b, true, false);
        }
        total / (rows.len() as f64 * self.n_visible as f64)
    }

    /// `out = sigmoid(x W + c)` for the `x.len() / n_visible` rows of `x` (row-major),
    /// on the calling thread.
    pub(crate) fn hidden_block(&self, x: &[f32], out: &mut [f32]) {
        let nr = x.len() / self.n_visible;
        gemm(
            MatMut::from_row_major_slice_mut(out, nr, self.n_hidden),
            Accum::Replace,
            MatRef::from_row_major_slice(x, nr, self.n_visible),
            MatRef::from_row_major_slice(&self.weights, self.n_visible, self.n_hidden),
            1.0,
        );
        for row in out.chunks_exact_mut(self.n_hidden) {
            for (o, c) in row.iter_mut().zip(&self.hidden_bias) {
                *o = sigmoid(*o + c);
            }
        }
    }

    /// `p(h | v)` of every row of the row-major `data` (`data.len() / n_visible` rows)
    /// into `out`, in parallel over fixed blocks of rows.
    pub(crate) fn hidden_rows(&self, data: &[f32], out: &mut [f32]) {
        data.par_chunks(ROW_BLOCK * self.n_visible)
            .zip(out.par_chunks_mut(ROW_BLOCK * self.n_hidden))
            .for_each(|(x, y)| self.hidden_block(x, y));
    }

    pub(crate) fn params_mut(&mut self) -> (&mut Vec<f32>, &mut Vec<f32>, &mut Vec<f32>) {
        (
            &mut self.weights,
            &mut self.visible_bias,
            &mut self.hidden_bias,
        )
    }
}

/// Copies `rows` of the row-major `data` (`n_visible` columns) into the top half of the
/// unit-major `v_stack` (a blocked transpose, parallel over visible units).
pub(crate) fn gather(data: &[f32], n_visible: usize, rows: &[usize], v_stack: &mut [f32]) {
    let s = 2 * rows.len();
    v_stack[..n_visible * s]
        .par_chunks_mut(GATHER_BLOCK * s)
        .enumerate()
        .for_each(|(blk, vc)| {
            let i0 = blk * GATHER_BLOCK;
            let ni = vc.len() / s;
            for (r, &row) in rows.iter().enumerate() {
                let src = &data[row * n_visible + i0..row * n_visible + i0 + ni];
                for (ii, &x) in src.iter().enumerate() {
                    vc[ii * s + r] = x;
                }
            }
        });
}
