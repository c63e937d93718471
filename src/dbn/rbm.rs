//! One restricted Boltzmann machine and its contrastive-divergence training.
//!
//! # Layout and blocking
//!
//! A mini-batch of `b` rows lives in two stacked row-major buffers: `v_stack` holds the
//! data `v0` (rows `0..b`) over the reconstruction `v1` (rows `b..2b`), `h_stack` holds
//! `p(h | v0)` over `-p(h | v1)`, so the weight gradient `v0' p(h|v0) - v1' p(h|v1)` is
//! one product `[v0; v1]' [p0; -p1]` with inner dimension `2b`. Row-major everything
//! is the layout faer's kernels run fastest on for these shapes (measured, one thread,
//! b = 100, 5050 x 1000: `v0 W` 115 GFLOP/s against 76 with unit-major batches).
//!
//! Each product is split into fixed blocks of output columns (hidden units, visible
//! units) or weight rows, each block one single-threaded faer GEMM, the blocks in
//! parallel on the current rayon pool. The elementwise work (bias, logistic, sampling,
//! errors) follows in a parallel pass over rows, the bias gradients in a pass over
//! fixed column blocks, and the momentum and weight update is fused into the gradient
//! product's blocks while they are hot in cache. Every sum runs inside one block in a
//! fixed order, so the result bits do not depend on the thread count.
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

/// The most hidden units per output block of the two `v W` products.
const HIDDEN_BLOCK: usize = 128;
/// The most visible units per output block of the reconstruction `h W'`.
const VISIBLE_BLOCK: usize = 256;
/// The most weight rows per output block of the gradient product and the update.
const WEIGHT_BLOCK: usize = 256;

/// The block width for a dimension of `n` units: about an eighth of it (so small
/// layers still give every core work), a multiple of 16, between 32 and `max` (wide
/// enough for the GEMM kernels to run near their peak). A function of the shape alone,
/// never of the thread count, so the arithmetic is the same on any pool.
fn block_width(n: usize, max: usize) -> usize {
    n.div_ceil(8).next_multiple_of(16).clamp(32, max)
}
/// Rows per block of the inference products (next layer's data, forward pass).
pub(crate) const ROW_BLOCK: usize = 512;

/// Runs `f(first column, block)` on the fixed blocks of `width` columns of `m`, in
/// parallel (a recursive split, so no allocation).
fn par_col_blocks<F>(m: MatMut<'_, f32>, j0: usize, width: usize, f: &F)
where
    F: Fn(usize, MatMut<'_, f32>) + Sync,
{
    let n = m.ncols();
    if n <= width {
        if n > 0 {
            f(j0, m);
        }
        return;
    }
    let half = n.div_ceil(width) / 2 * width;
    let (l, r) = m.split_at_col_mut(half);
    rayon::join(
        || par_col_blocks(l, j0, width, f),
        || par_col_blocks(r, j0 + half, width, f),
    );
}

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
    /// The step size.
    pub learning_rate: f32,
    /// The share of the previous increment added to this one.
    pub momentum: f32,
    /// L2 decay of the weights per step.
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
    row_err: Vec<f64>,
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
            row_err: vec![0.0; max_batch],
        })
    }

    /// The momentum increments of the weights (`n_visible x n_hidden`, row-major), as
    /// left by the last update.
    pub fn weight_increment(&self) -> &[f32] {
        &self.inc_w
    }

    /// The last update's increment of the visible biases (the momentum's memory).
    pub fn visible_bias_increment(&self) -> &[f32] {
        &self.inc_a
    }

    /// The last update's increment of the hidden biases.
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

    /// Visible units.
    pub fn n_visible(&self) -> usize {
        self.n_visible
    }

    /// Hidden units.
    pub fn n_hidden(&self) -> usize {
        self.n_hidden
    }

    /// Bernoulli or Gaussian visible units.
    pub fn visible_units(&self) -> VisibleUnits {
        self.visible
    }

    /// `n_visible x n_hidden`, row-major.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// The visible biases.
    pub fn visible_bias(&self) -> &[f32] {
        &self.visible_bias
    }

    /// The hidden biases.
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

    /// `h_stack[part] = sigmoid(v_stack[part] W + c)`, then what `mode` says.
    fn hidden_pass(
        &self,
        st: &mut CdState,
        b: usize,
        part: usize,
        mode: HiddenMode,
        draws: &Draws<'_>,
    ) {
        let (v, h) = (self.n_visible, self.n_hidden);
        let vpart =
            MatRef::from_row_major_slice(&st.v_stack[part * b * v..(part + 1) * b * v], b, v);
        let wmat = MatRef::from_row_major_slice(&self.weights, v, h);
        let c = &self.hidden_bias;
        let (top, bottom) = st.h_stack[..2 * b * h].split_at_mut(b * h);
        let hpart = if part == 0 { top } else { &mut *bottom };
        let hb = block_width(h, HIDDEN_BLOCK);
        par_col_blocks(
            MatMut::from_row_major_slice_mut(hpart, b, h),
            0,
            hb,
            &|j0, dst| {
                let nj = dst.ncols();
                gemm(dst, Accum::Replace, vpart, wmat.subcols(j0, nj), 1.0);
            },
        );
        let samples = &mut st.h_sample[..b * h];
        match mode {
            HiddenMode::Sample(step) => hpart
                .par_chunks_mut(h)
                .zip(samples.par_chunks_mut(h))
                .enumerate()
                .for_each(|(r, (p, out))| {
                    let base = (step * b + r) * h;
                    for (j, ((x, o), cj)) in p.iter_mut().zip(out.iter_mut()).zip(c).enumerate() {
                        *x = sigmoid(*x + cj);
                        *o = if draws.at(base + j) < *x { 1.0 } else { 0.0 };
                    }
                }),
            HiddenMode::Copy => hpart
                .par_chunks_mut(h)
                .zip(samples.par_chunks_mut(h))
                .for_each(|(p, out)| {
                    for ((x, o), cj) in p.iter_mut().zip(out.iter_mut()).zip(c) {
                        *x = sigmoid(*x + cj);
                        *o = *x;
                    }
                }),
            HiddenMode::Final => {
                hpart.par_chunks_mut(h).for_each(|p| {
                    for (x, cj) in p.iter_mut().zip(c) {
                        *x = -sigmoid(*x + cj);
                    }
                });
                // sum_r p0 - p1, in row order per unit, over fixed blocks of units.
                let (top, bottom) = st.h_stack[..2 * b * h].split_at(b * h);
                st.grad_c
                    .par_chunks_mut(hb)
                    .enumerate()
                    .for_each(|(blk, g)| {
                        let j0 = blk * hb;
                        g.fill(0.0);
                        for r in 0..b {
                            let p0 = &top[r * h + j0..r * h + j0 + g.len()];
                            let p1 = &bottom[r * h + j0..r * h + j0 + g.len()];
                            for ((g, x0), x1) in g.iter_mut().zip(p0).zip(p1) {
                                *g += x0 + x1;
                            }
                        }
                    });
            }
        }
    }

    /// `v_stack[1] = reconstruction(h_sample W' + a)`; returns the squared error
    /// against `v_stack[0]` when `first`, and stores the visible bias gradient when
    /// `last`.
    fn visible_pass(&self, st: &mut CdState, b: usize, first: bool, last: bool) -> f64 {
        let (v, h) = (self.n_visible, self.n_hidden);
        let hmat = MatRef::from_row_major_slice(&st.h_sample[..b * h], b, h);
        let wmat = MatRef::from_row_major_slice(&self.weights, v, h);
        let a = &self.visible_bias;
        let visible = self.visible;
        let (v0, v1) = st.v_stack[..2 * b * v].split_at_mut(b * v);
        let vb = block_width(v, VISIBLE_BLOCK);
        par_col_blocks(
            MatMut::from_row_major_slice_mut(v1, b, v),
            0,
            vb,
            &|i0, dst| {
                let ni = dst.ncols();
                gemm(
                    dst,
                    Accum::Replace,
                    hmat,
                    wmat.subrows(i0, ni).transpose(),
                    1.0,
                );
            },
        );
        v1.par_chunks_mut(v)
            .zip(v0.par_chunks(v))
            .zip(st.row_err[..b].par_iter_mut())
            .for_each(|((x1, x0), e)| {
                match visible {
                    VisibleUnits::Bernoulli => {
                        for (x, ai) in x1.iter_mut().zip(a) {
                            *x = sigmoid(*x + ai);
                        }
                    }
                    VisibleUnits::Gaussian => {
                        for (x, ai) in x1.iter_mut().zip(a) {
                            *x += ai;
                        }
                    }
                }
                if first {
                    let mut se = 0.0f64;
                    for (p, q) in x0.iter().zip(x1.iter()) {
                        let d = (p - q) as f64;
                        se += d * d;
                    }
                    *e = se;
                }
            });
        if last {
            let (v0, v1) = (&*v0, &*v1);
            st.grad_a
                .par_chunks_mut(vb)
                .enumerate()
                .for_each(|(blk, g)| {
                    let i0 = blk * vb;
                    g.fill(0.0);
                    for r in 0..b {
                        let p = &v0[r * v + i0..r * v + i0 + g.len()];
                        let q = &v1[r * v + i0..r * v + i0 + g.len()];
                        for ((g, x0), x1) in g.iter_mut().zip(p).zip(q) {
                            *g += x0 - x1;
                        }
                    }
                });
        }
        if first {
            st.row_err[..b].iter().sum()
        } else {
            0.0
        }
    }

    /// Over fixed blocks of weight rows: `inc = m inc - lr wd W`, then
    /// `inc += alpha [v0; v1]' [p0; -p1]`, then `W += inc`.
    fn weight_pass(&mut self, st: &mut CdState, b: usize, alpha: f32, m: f32, decay: f32) {
        let (v, h) = (self.n_visible, self.n_hidden);
        let vmat = MatRef::from_row_major_slice(&st.v_stack[..2 * b * v], 2 * b, v);
        let hmat = MatRef::from_row_major_slice(&st.h_stack[..2 * b * h], 2 * b, h);
        let wb = block_width(v, WEIGHT_BLOCK);
        self.weights
            .par_chunks_mut(wb * h)
            .zip(st.inc_w.par_chunks_mut(wb * h))
            .enumerate()
            .for_each(|(blk, (wc, ic))| {
                let ni = wc.len() / h;
                for (i, x) in ic.iter_mut().zip(wc.iter()) {
                    *i = m * *i - decay * *x;
                }
                gemm(
                    MatMut::from_row_major_slice_mut(ic, ni, h),
                    Accum::Add,
                    vmat.subcols(blk * wb, ni).transpose(),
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

/// Copies `rows` of the row-major `data` (`n_visible` columns) into the top half of
/// `v_stack`.
pub(crate) fn gather(data: &[f32], n_visible: usize, rows: &[usize], v_stack: &mut [f32]) {
    v_stack[..rows.len() * n_visible]
        .par_chunks_mut(n_visible)
        .zip(rows.par_iter())
        .for_each(|(dst, &r)| dst.copy_from_slice(&data[r * n_visible..(r + 1) * n_visible]));
}
