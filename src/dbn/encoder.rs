//! The pretrained stack unrolled as a feed-forward encoder (the RBMs' up weights and
//! hidden biases, sigmoid layers, optionally a linear layer on top, optionally each
//! output row scaled to unit length), with the backward pass that fine-tuning needs.
//!
//! Every product is faer's single-threaded GEMM on fixed blocks of the output, the
//! blocks in parallel (`par_gemm`): the blocks, not the threads, decide the
//! arithmetic, so a forward or backward pass gives the same bits on any pool.

use faer::{Accum, MatMut, MatRef};
use rayon::prelude::*;

use super::kernels::{gemm, sigmoid};
use super::Dbn;
use crate::error::{try_zeroed, Error, Result};

/// What a layer applies to `x W + b`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// The logistic function `1 / (1 + e^-z)` (the RBMs' hidden units).
    Sigmoid,
    /// The identity.
    Linear,
}

/// One fully connected layer: `y = f(x W + b)`, `W` `n_in x n_out` row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    /// Inputs.
    pub n_in: usize,
    /// Outputs.
    pub n_out: usize,
    /// `W`, `n_in x n_out` row-major.
    pub weights: Vec<f32>,
    /// `b`, `n_out` values.
    pub bias: Vec<f32>,
    /// What the layer applies to `x W + b`.
    pub activation: Activation,
}

/// The encoder: layers bottom up, and whether each output row is scaled to unit length.
#[derive(Clone, Debug, PartialEq)]
pub struct Encoder {
    /// The layers, bottom up.
    pub layers: Vec<Dense>,
    /// Whether each output row is scaled to unit length.
    pub normalize: bool,
}

/// Output rows (or columns, when the output has few rows) per block of [`par_gemm`].
const GEMM_BLOCK: usize = 128;
/// Rows per block of the inference pass.
const ROW_BLOCK: usize = 256;

/// `dst (=|+=) lhs rhs`, in parallel over fixed blocks of `dst`'s longer side, each
/// block one sequential GEMM.
pub(crate) fn par_gemm(
    dst: MatMut<'_, f32>,
    accum: Accum,
    lhs: MatRef<'_, f32>,
    rhs: MatRef<'_, f32>,
) {
    if dst.nrows() >= dst.ncols() {
        if dst.nrows() <= GEMM_BLOCK {
            return gemm(dst, accum, lhs, rhs, 1.0);
        }
        let half = dst.nrows().div_ceil(GEMM_BLOCK) / 2 * GEMM_BLOCK;
        let (top, bottom) = dst.split_at_row_mut(half);
        let (lt, lb) = (lhs.subrows(0, half), lhs.subrows(half, lhs.nrows() - half));
        rayon::join(
            || par_gemm(top, accum, lt, rhs),
            || par_gemm(bottom, accum, lb, rhs),
        );
    } else {
        if dst.ncols() <= GEMM_BLOCK {
            return gemm(dst, accum, lhs, rhs, 1.0);
        }
        let half = dst.ncols().div_ceil(GEMM_BLOCK) / 2 * GEMM_BLOCK;
        let (left, right) = dst.split_at_col_mut(half);
        let (rl, rr) = (rhs.subcols(0, half), rhs.subcols(half, rhs.ncols() - half));
        rayon::join(
            || par_gemm(left, accum, lhs, rl),
            || par_gemm(right, accum, lhs, rr),
        );
    }
}

impl Dense {
    fn w(&self) -> MatRef<'_, f32> {
        MatRef::from_row_major_slice(&self.weights, self.n_in, self.n_out)
    }

    /// `out = f(x W + b)` for the rows of `x`, on the calling thread.
    fn forward_block(&self, x: &[f32], out: &mut [f32]) {
        let nr = x.len() / self.n_in;
        gemm(
            MatMut::from_row_major_slice_mut(out, nr, self.n_out),
            Accum::Replace,
            MatRef::from_row_major_slice(x, nr, self.n_in),
            self.w(),
            1.0,
        );
        self.activate(out);
    }

    fn activate(&self, out: &mut [f32]) {
        for row in out.chunks_exact_mut(self.n_out) {
            for (o, b) in row.iter_mut().zip(&self.bias) {
                *o = match self.activation {
                    Activation::Sigmoid => sigmoid(*o + b),
                    Activation::Linear => *o + b,
                };
            }
        }
    }
}

/// Scales each row of `z` (`dim` columns) to unit length; returns nothing, writes the
/// lengths (floored at 1e-12) into `norms`.
fn normalize_rows(z: &mut [f32], dim: usize, norms: &mut [f32]) {
    for (row, n) in z.chunks_exact_mut(dim).zip(norms.iter_mut()) {
        let len = row.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
        for x in row.iter_mut() {
            *x /= len;
        }
        *n = len;
    }
}

impl Encoder {
    /// The first `layers` RBMs of `dbn` (0 or more than it has: all) as sigmoid layers
    /// (their weights and hidden biases), then a linear layer of `head` outputs when
    /// `head > 0`, its weights Gaussian of standard deviation `1 / sqrt(inputs)` from
    /// `seed`.
    pub fn from_dbn(
        dbn: &Dbn,
        layers: usize,
        head: usize,
        normalize: bool,
        seed: u64,
    ) -> Result<Encoder> {
        let kept = if layers == 0 {
            dbn.layers().len()
        } else {
            layers.min(dbn.layers().len())
        };
        let mut layers: Vec<Dense> = dbn.layers()[..kept]
            .iter()
            .map(|r| Dense {
                n_in: r.n_visible(),
                n_out: r.n_hidden(),
                weights: r.weights().to_vec(),
                bias: r.hidden_bias().to_vec(),
                activation: Activation::Sigmoid,
            })
            .collect();
        if head > 0 {
            let n_in = layers[layers.len() - 1].n_out;
            let scale = 1.0 / (n_in as f64).sqrt();
            let s = super::rng::Stream::new(seed, &[super::rng::HEAD]);
            let mut weights = try_zeroed(n_in * head, "the head's weights")?;
            for (i, w) in weights.iter_mut().enumerate() {
                *w = (scale * s.normal(i as u64)) as f32;
            }
            layers.push(Dense {
                n_in,
                n_out: head,
                weights,
                bias: vec![0.0; head],
                activation: Activation::Linear,
            });
        }
        Encoder::new(layers, normalize)
    }

    /// An encoder from its layers; each layer's outputs must be the next one's inputs
    /// and the values finite.
    pub fn new(layers: Vec<Dense>, normalize: bool) -> Result<Encoder> {
        if layers.is_empty() {
            return Err(Error::InvalidArgument("an encoder needs a layer".into()));
        }
        for (l, d) in layers.iter().enumerate() {
            if d.n_in == 0
                || d.n_out == 0
                || d.weights.len() != d.n_in * d.n_out
                || d.bias.len() != d.n_out
            {
                return Err(Error::InvalidArgument(format!(
                    "encoder layer {l}: {} weights and {} biases for {} x {} units",
                    d.weights.len(),
                    d.bias.len(),
                    d.n_in,
                    d.n_out
                )));
            }
            if !d.weights.iter().chain(&d.bias).all(|x| x.is_finite()) {
                return Err(Error::InvalidArgument(format!(
                    "encoder layer {l} has a non-finite parameter"
                )));
            }
        }
        if let Some(l) = layers.windows(2).position(|w| w[0].n_out != w[1].n_in) {
            return Err(Error::InvalidArgument(format!(
                "encoder layer {l} has {} outputs but layer {} takes {}",
                layers[l].n_out,
                l + 1,
                layers[l + 1].n_in
            )));
        }
        Ok(Encoder { layers, normalize })
    }

    /// The width of an input row.
    pub fn input_dim(&self) -> usize {
        self.layers[0].n_in
    }

    /// The width of an output row.
    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].n_out
    }

    fn widest(&self) -> usize {
        self.layers.iter().map(|d| d.n_out).max().unwrap_or(0)
    }

    /// The encoding of each row of the row-major `data` (`input_dim()` columns), into
    /// `out` (`output_dim()` columns), in parallel over fixed blocks of rows.
    pub fn forward_into(&self, data: &[f32], out: &mut [f32]) {
        let (v, d) = (self.input_dim(), self.output_dim());
        let widest = self.widest();
        data.par_chunks(ROW_BLOCK * v)
            .zip(out.par_chunks_mut(ROW_BLOCK * d))
            .for_each(|(x, y)| {
                let nr = x.len() / v;
                let mut a = vec![0.0f32; nr * widest];
                let mut b = vec![0.0f32; nr * widest];
                let last = self.layers.len() - 1;
                let mut src: &[f32] = x;
                for (l, layer) in self.layers.iter().enumerate() {
                    if l == last {
                        layer.forward_block(src, y);
                    } else {
                        let n = nr * layer.n_out;
                        layer.forward_block(src, &mut a[..n]);
                        std::mem::swap(&mut a, &mut b);
                        src = &b[..n];
                    }
                }
                if self.normalize {
                    let mut norms = vec![0.0f32; nr];
                    normalize_rows(y, d, &mut norms);
                }
            });
    }

    /// Number of parameters (weights and biases).
    pub fn parameter_count(&self) -> usize {
        self.layers
            .iter()
            .map(|d| d.weights.len() + d.bias.len())
            .sum()
    }
}

/// The buffers of a training pass for batches of up to `max_rows` rows, allocated once.
pub struct Workspace {
    max_rows: usize,
    /// `acts[0]` the input rows, `acts[l + 1]` layer `l`'s outputs (before the scaling
    /// to unit length, for the top one).
    acts: Vec<Vec<f32>>,
    /// The encoding (unit rows when the encoder normalizes) and its row lengths.
    pub(crate) z: Vec<f32>,
    norms: Vec<f32>,
    /// The loss gradient on `z`, filled by the caller before [`Encoder::backward`].
    pub(crate) dz: Vec<f32>,
    delta: Vec<f32>,
    delta_below: Vec<f32>,
}

/// Gradients of every layer's weights and biases, in the layers' layouts.
pub struct Gradients {
    /// Per layer, the gradient of its weights (the layer's layout).
    pub weights: Vec<Vec<f32>>,
    /// Per layer, the gradient of its bias.
    pub bias: Vec<Vec<f32>>,
}

impl Gradients {
    /// Zero gradients in `e`'s layouts; an error when they cannot be allocated.
    pub fn zeros_like(e: &Encoder) -> Result<Gradients> {
        Ok(Gradients {
            weights: e
                .layers
                .iter()
                .map(|d| try_zeroed(d.weights.len(), "the weight gradients"))
                .collect::<Result<_>>()?,
            bias: e.layers.iter().map(|d| vec![0.0; d.n_out]).collect(),
        })
    }
}

impl Workspace {
    /// Buffers for `e`'s passes over batches of at most `max_rows` rows; an error when they
    /// cannot be allocated.
    pub fn new(e: &Encoder, max_rows: usize) -> Result<Workspace> {
        let mut acts = vec![try_zeroed(max_rows * e.input_dim(), "the batch")?];
        for d in &e.layers {
            acts.push(try_zeroed(max_rows * d.n_out, "the activations")?);
        }
        let widest = e.widest().max(e.input_dim());
        Ok(Workspace {
            max_rows,
            acts,
            z: vec![0.0; max_rows * e.output_dim()],
            norms: vec![0.0; max_rows],
            dz: vec![0.0; max_rows * e.output_dim()],
            delta: try_zeroed(max_rows * widest, "the deltas")?,
            delta_below: try_zeroed(max_rows * widest, "the deltas")?,
        })
    }

    /// Rows `start..start + rows.len()` of the next pass: `rows` of the row-major
    /// `data` (`cols` columns).
    pub fn gather_at(&mut self, start: usize, data: &[f32], cols: usize, rows: &[u32]) {
        assert!(start + rows.len() <= self.max_rows);
        self.acts[0][start * cols..(start + rows.len()) * cols]
            .par_chunks_mut(cols)
            .zip(rows.par_iter())
            .for_each(|(dst, &r)| {
                dst.copy_from_slice(&data[r as usize * cols..(r as usize + 1) * cols])
            });
    }
}

impl Encoder {
    /// The forward pass of training on the first `rows` gathered rows: keeps every
    /// layer's output, and leaves the encoding in `ws.z`.
    pub fn forward_train(&self, ws: &mut Workspace, rows: usize) {
        for (l, d) in self.layers.iter().enumerate() {
            let (below, above) = ws.acts.split_at_mut(l + 1);
            let x = &below[l][..rows * d.n_in];
            let y = &mut above[0][..rows * d.n_out];
            par_gemm(
                MatMut::from_row_major_slice_mut(y, rows, d.n_out),
                Accum::Replace,
                MatRef::from_row_major_slice(x, rows, d.n_in),
                d.w(),
            );
            y.par_chunks_mut(d.n_out * 32)
                .for_each(|block| d.activate(block));
        }
        let dim = self.output_dim();
        let z = &mut ws.z[..rows * dim];
        z.copy_from_slice(&ws.acts[self.layers.len()][..rows * dim]);
        if self.normalize {
            normalize_rows(z, dim, &mut ws.norms[..rows]);
        }
    }

    /// The backward pass of the last [`Encoder::forward_train`], from the loss gradient
    /// in `ws.dz`: writes every layer's gradients into `g` (replacing them).
    pub fn backward(&self, ws: &mut Workspace, rows: usize, g: &mut Gradients) {
        let dim = self.output_dim();
        let top = self.layers.len();
        // Through the unit-length scaling: dz/du = (I - z z^T) / |u|.
        {
            let delta = &mut ws.delta[..rows * dim];
            for r in 0..rows {
                let dz = &ws.dz[r * dim..(r + 1) * dim];
                let out = &mut delta[r * dim..(r + 1) * dim];
                if self.normalize {
                    let z = &ws.z[r * dim..(r + 1) * dim];
                    let dot: f32 = z.iter().zip(dz).map(|(a, b)| a * b).sum();
                    let inv = 1.0 / ws.norms[r];
                    for ((o, &a), &b) in out.iter_mut().zip(z).zip(dz) {
                        *o = (b - a * dot) * inv;
                    }
                } else {
                    out.copy_from_slice(dz);
                }
            }
        }
        for l in (0..top).rev() {
            let d = &self.layers[l];
            let delta = &mut ws.delta[..rows * d.n_out];
            // Through the activation, on the layer's output.
            if d.activation == Activation::Sigmoid {
                let y = &ws.acts[l + 1][..rows * d.n_out];
                delta
                    .par_chunks_mut(d.n_out * 32)
                    .zip(y.par_chunks(d.n_out * 32))
                    .for_each(|(dl, yl)| {
                        for (x, &y) in dl.iter_mut().zip(yl) {
                            *x *= y * (1.0 - y);
                        }
                    });
            }
            let x = &ws.acts[l][..rows * d.n_in];
            par_gemm(
                MatMut::from_row_major_slice_mut(&mut g.weights[l], d.n_in, d.n_out),
                Accum::Replace,
                MatRef::from_row_major_slice(x, rows, d.n_in).transpose(),
                MatRef::from_row_major_slice(delta, rows, d.n_out),
            );
            let gb = &mut g.bias[l];
            gb.fill(0.0);
            for row in delta.chunks_exact(d.n_out) {
                for (s, &v) in gb.iter_mut().zip(row) {
                    *s += v;
                }
            }
            if l > 0 {
                let below = &mut ws.delta_below[..rows * d.n_in];
                par_gemm(
                    MatMut::from_row_major_slice_mut(below, rows, d.n_in),
                    Accum::Replace,
                    MatRef::from_row_major_slice(delta, rows, d.n_out),
                    d.w().transpose(),
                );
                std::mem::swap(&mut ws.delta, &mut ws.delta_below);
            }
        }
    }
}
