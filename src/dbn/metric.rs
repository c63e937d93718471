//! Fine-tuning an [`Encoder`] for correspondence: a soft InfoNCE loss on pairs of
//! training shapes whose points have known (or trusted) counterparts, minimized by Adam
//! on mini-batches of one pair each.
//!
//! For an ordered pair `(a, b)` and a point `i` of `a` whose true counterpart on `b` is
//! the point `t_i`, the encodings `z` (unit rows) give logits `s_ij = z_i . z_j / T`
//! over every point `j` of `b`, and the loss is the cross-entropy of `softmax(s_i)`
//! against the target `q_ij ~ exp(-(g_b(j, t_i) / D_b)^2 / (2 sigma^2))`: a point near
//! the true one is a near miss and costs little, a far one costs more the farther it is.
//! Chosen over a plain contrastive or a triplet loss because it uses every point of `b`
//! as a negative at once (one GEMM), needs no margin, and grades the negatives by
//! geodesic distance as asked; the probe of method.md §9 measured it on SCAPE.
//!
//! Deterministic: each step's pair and points are a function of `(seed, step)`
//! ([`rng`](super::rng)), every product runs on fixed blocks ([`super::encoder`]), and
//! the elementwise work is per value; nothing is allocated per step.

use faer::{Accum, MatMut, MatRef};
use rayon::prelude::*;

use super::encoder::{Encoder, Gradients, Workspace};
use super::kernels::gemm;
use super::rng::{Stream, TUNE};
use crate::error::{try_zeroed, Error, Result};
use crate::progress::{Progress, Tracker};

/// How [`tune`] works. [`TuneParams::default`] gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneParams {
    /// Optimizer steps, one ordered pair each, >= 1. Default 1500.
    pub steps: usize,
    /// Adam's step size, > 0. Default 1e-3.
    pub learning_rate: f32,
    /// Softmax temperature `T`, > 0. Default 0.07.
    pub temperature: f32,
    /// Width of the target around the true point, in units of the target shape's
    /// geodesic diameter, > 0. Default 0.02.
    pub sigma: f64,
    /// Source points per step (a seeded draw among those with a counterpart), >= 1.
    /// Default 128.
    pub points_per_step: usize,
    /// Target points per step, the softmax's candidates: the chosen sources' true
    /// points and a seeded draw of the others, up to this many (fewer when the shape
    /// has fewer); 0 takes every point of the target shape. Default 256.
    pub targets_per_step: usize,
    /// Outputs of the linear layer put on top of the pretrained stack; 0 keeps the
    /// stack's top layer as the output. Default 64.
    pub head: usize,
    /// Pretrained layers kept in the encoder, bottom up (0: all). Default 1: on SCAPE
    /// the first layer alone, fine-tuned, matches as well as the whole 1000-800-400
    /// stack (raw 62.4% either way, raw+orient 96.6% / 96.5%), costs less, and on small
    /// training sets generalizes where the deeper stack memorizes (tests/finetune.rs).
    pub layers: usize,
    /// Decoupled weight decay (AdamW) on the weights, >= 0. Default 0.
    pub weight_decay: f32,
    /// Seeds the head's initial weights and every step's draws.
    pub seed: u64,
}

impl Default for TuneParams {
    fn default() -> TuneParams {
        TuneParams {
            steps: 1500,
            learning_rate: 1e-3,
            temperature: 0.07,
            sigma: 0.02,
            points_per_step: 128,
            targets_per_step: 256,
            head: 64,
            layers: 1,
            weight_decay: 0.0,
            seed: 0,
        }
    }
}

/// The most steps and head outputs [`TuneParams::validate`] accepts.
pub const MAX_TUNE_STEPS: usize = 1_000_000;
/// The most outputs of the head [`TuneParams::validate`] accepts.
pub const MAX_HEAD: usize = 4096;

impl TuneParams {
    /// Refuses out-of-range parameters with an invalid-argument error that names them.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::InvalidArgument(m));
        if self.steps == 0 || self.steps > MAX_TUNE_STEPS {
            return bad(format!(
                "fine-tuning steps is {}: use 1 to {MAX_TUNE_STEPS}",
                self.steps
            ));
        }
        for (name, x) in [
            ("learning_rate", self.learning_rate as f64),
            ("temperature", self.temperature as f64),
            ("sigma", self.sigma),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return bad(format!("fine-tuning {name} is {x}: use a finite value > 0"));
            }
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return bad(format!(
                "fine-tuning weight_decay is {}: use a finite value >= 0",
                self.weight_decay
            ));
        }
        if self.points_per_step == 0 {
            return bad("fine-tuning points_per_step is 0: use at least 1".into());
        }
        if self.head > MAX_HEAD {
            return bad(format!(
                "fine-tuning head is {}: use 0 (none) to {MAX_HEAD}",
                self.head
            ));
        }
        Ok(())
    }
}

/// One training shape's feature points as fine-tuning sees them.
#[derive(Clone, Copy, Debug)]
pub struct TuneShape<'a> {
    /// `k x input_dim` encoder inputs (the points' LGA-BoFs), row-major.
    pub rows: &'a [f32],
    /// `k x k` geodesic distances between the points.
    pub distances: &'a [f64],
    /// The shape's geodesic diameter, > 0.
    pub diameter: f64,
}

impl TuneShape<'_> {
    fn len(&self, cols: usize) -> usize {
        self.rows.len() / cols
    }
}

/// An ordered pair of training shapes and, for each point of `a`, its counterpart among
/// the points of `b` (`u32::MAX`: none).
#[derive(Clone, Debug, PartialEq)]
pub struct TunePair {
    /// The first shape (index into the shapes).
    pub a: usize,
    /// The second shape.
    pub b: usize,
    /// Per point of `a`, its corresponding point of `b` (`u32::MAX`: none).
    pub target: Vec<u32>,
}

/// What fine-tuning did: the mean loss of each block of [`LOSS_BLOCK`] steps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TuneTrace {
    /// Per block of [`LOSS_BLOCK`] steps, the mean loss.
    pub losses: Vec<f64>,
}

/// Steps per block of [`TuneTrace::losses`].
pub const LOSS_BLOCK: usize = 50;

/// Adam's moment estimates, one pair of buffers per parameter array.
struct Adam {
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    t: i32,
}

const BETA1: f32 = 0.9;
const BETA2: f32 = 0.999;
const EPS: f32 = 1e-8;

impl Adam {
    fn new(e: &Encoder) -> Result<Adam> {
        let mut m = Vec::new();
        for d in &e.layers {
            m.push(try_zeroed(d.weights.len(), "the optimizer's state")?);
            m.push(vec![0.0; d.bias.len()]);
        }
        Ok(Adam {
            v: m.clone(),
            m,
            t: 0,
        })
    }

    fn step(&mut self, e: &mut Encoder, g: &Gradients, lr: f32, decay: f32) {
        self.t += 1;
        let c1 = 1.0 - BETA1.powi(self.t);
        let c2 = 1.0 - BETA2.powi(self.t);
        let a = lr * c2.sqrt() / c1;
        let eps = EPS * c2.sqrt();
        for (l, d) in e.layers.iter_mut().enumerate() {
            for (k, (p, gr, dec)) in [
                (&mut d.weights, &g.weights[l], decay),
                (&mut d.bias, &g.bias[l], 0.0),
            ]
            .into_iter()
            .enumerate()
            {
                let (m, v) = (&mut self.m[2 * l + k], &mut self.v[2 * l + k]);
                p.par_chunks_mut(4096)
                    .zip(gr.par_chunks(4096))
                    .zip(m.par_chunks_mut(4096).zip(v.par_chunks_mut(4096)))
                    .for_each(|((p, gr), (m, v))| {
                        for i in 0..p.len() {
                            m[i] = BETA1 * m[i] + (1.0 - BETA1) * gr[i];
                            v[i] = BETA2 * v[i] + (1.0 - BETA2) * gr[i] * gr[i];
                            p[i] -= a * m[i] / (v[i].sqrt() + eps) + lr * dec * p[i];
                        }
                    });
            }
        }
    }
}

/// The loss's buffers for up to `m` source and `n` target points.
pub(crate) struct LossBuffers {
    logits: Vec<f32>,
    targets: Vec<f32>,
}

impl LossBuffers {
    pub(crate) fn new(m: usize, n: usize) -> LossBuffers {
        LossBuffers {
            logits: vec![0.0; m * n],
            targets: vec![0.0; m * n],
        }
    }
}

/// The soft InfoNCE loss of the encodings in `ws.z` (rows `0..m` the source points,
/// `m..m + n` every point of the target shape) and its gradient, written into
/// `ws.dz`. `target[i]` is source row `i`'s true point among the `n`; `dist` the
/// target shape's `n x n` distances over its diameter.
// The loss reads the step's layout and writes into buffers the caller owns for the whole
// run (no per-step allocation), hence the argument count.
#[allow(clippy::too_many_arguments)]
pub(crate) fn soft_infonce(
    ws: &mut Workspace,
    dim: usize,
    m: usize,
    n: usize,
    target: &[u32],
    dist: impl Fn(usize, usize) -> f64,
    p: &TuneParams,
    buf: &mut LossBuffers,
) -> f64 {
    let (za, zb) = ws.z[..(m + n) * dim].split_at(m * dim);
    let logits = &mut buf.logits[..m * n];
    gemm(
        MatMut::from_row_major_slice_mut(logits, m, n),
        Accum::Replace,
        MatRef::from_row_major_slice(za, m, dim),
        MatRef::from_row_major_slice(zb, n, dim).transpose(),
        1.0 / p.temperature,
    );
    let q = &mut buf.targets[..m * n];
    let inv = 1.0 / (2.0 * p.sigma * p.sigma);
    let mut loss = 0.0f64;
    for i in 0..m {
        let t = target[i] as usize;
        let qi = &mut q[i * n..(i + 1) * n];
        let mut sum = 0.0f64;
        for (j, x) in qi.iter_mut().enumerate() {
            let d = dist(j, t);
            let w = (-d * d * inv).exp();
            *x = w as f32;
            sum += w;
        }
        let si = &mut logits[i * n..(i + 1) * n];
        let max = si.iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
        let z: f64 = si.iter().map(|&s| ((s - max) as f64).exp()).sum();
        let log_z = z.ln() + max as f64;
        // dL/ds_ij = (p_ij - q_ij) / m, written over the logits.
        for (s, x) in si.iter_mut().zip(qi.iter_mut()) {
            let qn = *x as f64 / sum;
            loss -= qn * (*s as f64 - log_z);
            let pij = (*s as f64 - log_z).exp();
            *s = ((pij - qn) / m as f64) as f32;
        }
    }
    // ds/dz: s = za zb^T / T.
    let ds = &buf.logits[..m * n];
    let (dza, dzb) = ws.dz[..(m + n) * dim].split_at_mut(m * dim);
    let scale = 1.0 / p.temperature;
    gemm(
        MatMut::from_row_major_slice_mut(dza, m, dim),
        Accum::Replace,
        MatRef::from_row_major_slice(ds, m, n),
        MatRef::from_row_major_slice(zb, n, dim),
        scale,
    );
    gemm(
        MatMut::from_row_major_slice_mut(dzb, n, dim),
        Accum::Replace,
        MatRef::from_row_major_slice(ds, m, n).transpose(),
        MatRef::from_row_major_slice(za, m, dim),
        scale,
    );
    loss / m as f64
}

/// Fine-tunes `encoder` on `pairs` of `shapes`: `params.steps` Adam steps, each on one
/// ordered pair drawn by the seed, `params.points_per_step` of its source points with
/// a counterpart and `params.targets_per_step` points of its target. Progress from 0 to 1; a cancel gives
/// `Cancelled` and leaves the encoder as it was.
pub fn tune(
    encoder: &Encoder,
    shapes: &[TuneShape],
    pairs: &[TunePair],
    params: &TuneParams,
    progress: &dyn Progress,
) -> Result<(Encoder, TuneTrace)> {
    params.validate()?;
    let cols = encoder.input_dim();
    for (s, shape) in shapes.iter().enumerate() {
        let k = shape.len(cols);
        if shape.rows.len() != k * cols || k == 0 {
            return Err(Error::InvalidArgument(format!(
                "training shape {s}: {} input values are not rows of {cols}",
                shape.rows.len()
            )));
        }
        if shape.distances.len() != k * k || shape.diameter.is_nan() || shape.diameter <= 0.0 {
            return Err(Error::InvalidArgument(format!(
                "training shape {s}: distances and a diameter > 0 are needed"
            )));
        }
    }
    // The source points with a counterpart, per pair.
    let mut sources: Vec<Vec<u32>> = Vec::with_capacity(pairs.len());
    for (i, pair) in pairs.iter().enumerate() {
        let (a, b) = (shapes.get(pair.a), shapes.get(pair.b));
        let (Some(a), Some(b)) = (a, b) else {
            return Err(Error::InvalidArgument(format!(
                "pair {i} names a shape out of range ({} shapes)",
                shapes.len()
            )));
        };
        let (ka, kb) = (a.len(cols), b.len(cols));
        if pair.target.len() != ka {
            return Err(Error::InvalidArgument(format!(
                "pair {i}: {} targets for {ka} points",
                pair.target.len()
            )));
        }
        if let Some(&t) = pair
            .target
            .iter()
            .find(|&&t| t != u32::MAX && t as usize >= kb)
        {
            return Err(Error::InvalidArgument(format!(
                "pair {i}: target {t} is out of range ({kb} points)"
            )));
        }
        let s: Vec<u32> = (0..ka as u32)
            .filter(|&p| pair.target[p as usize] != u32::MAX)
            .collect();
        sources.push(s);
    }
    let usable: Vec<usize> = (0..pairs.len())
        .filter(|&i| !sources[i].is_empty())
        .collect();
    if usable.is_empty() {
        return Err(Error::InvalidArgument(
            "no training pair has a point with a counterpart: nothing to fine-tune on".into(),
        ));
    }
    let max_m = usable
        .iter()
        .map(|&i| sources[i].len().min(params.points_per_step))
        .max()
        .unwrap_or(1);
    let max_n = shapes.iter().map(|s| s.len(cols)).max().unwrap_or(1);
    let mut enc = encoder.clone();
    let mut ws = Workspace::new(&enc, max_m + max_n)?;
    let mut g = Gradients::zeros_like(&enc)?;
    let mut adam = Adam::new(&enc)?;
    let mut buf = LossBuffers::new(max_m, max_n);
    let mut chosen = vec![0u32; sources.iter().map(Vec::len).max().unwrap_or(0)];
    let mut target = vec![0u32; max_m];
    // The target subset of a step, and each target point's place in it.
    let mut subset: Vec<u32> = Vec::with_capacity(max_n);
    let mut others: Vec<u32> = Vec::with_capacity(max_n);
    let mut place = vec![u32::MAX; max_n];
    let dim = enc.output_dim();
    let tracker = Tracker::new(progress);
    let mut trace = TuneTrace::default();
    let mut block = 0.0;
    for step in 0..params.steps {
        let s = Stream::new(params.seed, &[TUNE, step as u64]);
        let pi = usable[s.below(0, usable.len())];
        let pair = &pairs[pi];
        let (a, b) = (&shapes[pair.a], &shapes[pair.b]);
        let src = &sources[pi];
        let m = src.len().min(params.points_per_step);
        // A partial Fisher–Yates draw of m sources.
        let pool = &mut chosen[..src.len()];
        pool.copy_from_slice(src);
        for i in 0..m {
            let j = i + s.below(1 + i as u64, pool.len() - i);
            pool.swap(i, j);
        }
        pool[..m].sort_unstable();
        let nb = b.len(cols);
        // The sources' true points, then a seeded draw of the others.
        subset.clear();
        for &p in &pool[..m] {
            let t = pair.target[p as usize];
            if place[t as usize] == u32::MAX {
                place[t as usize] = 0;
                subset.push(t);
            }
        }
        let want = if params.targets_per_step == 0 {
            nb
        } else {
            params.targets_per_step.clamp(subset.len(), nb)
        };
        others.clear();
        others.extend((0..nb as u32).filter(|&j| place[j as usize] == u32::MAX));
        let extra = want - subset.len();
        for i in 0..extra {
            let j = i + s.below(1_000_000 + i as u64, others.len() - i);
            others.swap(i, j);
        }
        subset.extend_from_slice(&others[..extra]);
        subset.sort_unstable();
        for (k, &j) in subset.iter().enumerate() {
            place[j as usize] = k as u32;
        }
        for (t, &p) in target.iter_mut().zip(&pool[..m]) {
            *t = place[pair.target[p as usize] as usize];
        }
        let n = subset.len();
        ws.gather_at(0, a.rows, cols, &pool[..m]);
        ws.gather_at(m, b.rows, cols, &subset);
        enc.forward_train(&mut ws, m + n);
        let diam = b.diameter;
        let loss = soft_infonce(
            &mut ws,
            dim,
            m,
            n,
            &target[..m],
            |j, t| b.distances[subset[j] as usize * nb + subset[t] as usize] / diam,
            params,
            &mut buf,
        );
        for &j in &subset {
            place[j as usize] = u32::MAX;
        }
        if !loss.is_finite() {
            return Err(Error::Numerical(format!(
                "fine-tuning diverged at step {} (loss {loss}): lower the learning rate",
                step + 1
            )));
        }
        enc.backward(&mut ws, m + n, &mut g);
        adam.step(&mut enc, &g, params.learning_rate, params.weight_decay);
        block += loss;
        if (step + 1) % LOSS_BLOCK == 0 || step + 1 == params.steps {
            let len = (step % LOSS_BLOCK + 1) as f64;
            trace.losses.push(block / len);
            block = 0.0;
        }
        if !tracker.report((step + 1) as f64 / params.steps as f64) {
            break;
        }
    }
    tracker.check("fine-tuning")?;
    Ok((enc, trace))
}

#[cfg(test)]
mod tests {
    use super::super::encoder::{Activation, Dense};
    use super::*;

    fn tiny(normalize: bool, seed: u64) -> Encoder {
        let s = Stream::new(seed, &[99]);
        let mut k = 0;
        let mut dense = |n_in: usize, n_out: usize, activation| {
            let mut draw = |len: usize| {
                (0..len)
                    .map(|_| {
                        k += 1;
                        (0.8 * s.normal(k)) as f32
                    })
                    .collect::<Vec<f32>>()
            };
            Dense {
                n_in,
                n_out,
                weights: draw(n_in * n_out),
                bias: draw(n_out),
                activation,
            }
        };
        let layers = vec![
            dense(5, 4, Activation::Sigmoid),
            dense(4, 3, Activation::Sigmoid),
            dense(3, 3, Activation::Linear),
        ];
        Encoder::new(layers, normalize).unwrap()
    }

    /// The loss of sources `0..m` of `x` against every row `m..m+n`, targets `t`.
    fn loss_of(e: &Encoder, x: &[f32], m: usize, n: usize, t: &[u32], p: &TuneParams) -> f64 {
        let mut ws = Workspace::new(e, m + n).unwrap();
        let rows: Vec<u32> = (0..(m + n) as u32).collect();
        ws.gather_at(0, x, e.input_dim(), &rows);
        e.forward_train(&mut ws, m + n);
        let mut buf = LossBuffers::new(m, n);
        soft_infonce(
            &mut ws,
            e.output_dim(),
            m,
            n,
            t,
            |j, k| (j as f64 - k as f64).abs() * 0.01,
            p,
            &mut buf,
        )
    }

    #[test]
    fn the_backpropagated_gradient_matches_finite_differences() {
        for normalize in [true, false] {
            let e = tiny(normalize, 3);
            let (m, n) = (3, 4);
            let s = Stream::new(5, &[1]);
            let x: Vec<f32> = (0..(m + n) * 5).map(|i| s.uniform(i as u64)).collect();
            let t = [2u32, 0, 3];
            let p = TuneParams {
                temperature: 0.5,
                ..TuneParams::default()
            };
            let mut ws = Workspace::new(&e, m + n).unwrap();
            let rows: Vec<u32> = (0..(m + n) as u32).collect();
            ws.gather_at(0, &x, 5, &rows);
            e.forward_train(&mut ws, m + n);
            let mut buf = LossBuffers::new(m, n);
            soft_infonce(
                &mut ws,
                3,
                m,
                n,
                &t,
                |j, k| (j as f64 - k as f64).abs() * 0.01,
                &p,
                &mut buf,
            );
            let mut g = Gradients::zeros_like(&e).unwrap();
            e.backward(&mut ws, m + n, &mut g);
            let h = 1e-2f32;
            let mut worst = 0.0f64;
            for l in 0..e.layers.len() {
                let layer = &e.layers[l];
                for (is_bias, count) in [(false, layer.weights.len()), (true, layer.n_out)] {
                    for k in 0..count {
                        let bump = |e: &mut Encoder, d: f32| {
                            if is_bias {
                                e.layers[l].bias[k] += d
                            } else {
                                e.layers[l].weights[k] += d
                            }
                        };
                        let mut plus = e.clone();
                        let mut minus = e.clone();
                        bump(&mut plus, h);
                        bump(&mut minus, -h);
                        let fd = (loss_of(&plus, &x, m, n, &t, &p)
                            - loss_of(&minus, &x, m, n, &t, &p))
                            / (2.0 * h as f64);
                        let an = if is_bias {
                            g.bias[l][k]
                        } else {
                            g.weights[l][k]
                        } as f64;
                        worst = worst.max((fd - an).abs() / (fd.abs() + an.abs()).max(1e-3));
                    }
                }
            }
            assert!(
                worst < 2e-2,
                "normalize {normalize}: worst relative error {worst}"
            );
        }
    }
}
