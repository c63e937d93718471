//! Spectral point signatures from Laplace–Beltrami eigenpairs: the heat kernel
//! signature (HKS, Sun, Ovsjanikov & Guibas 2009), its scale-invariant version (SI-HKS,
//! Bronstein & Kokkinos, CVPR 2010; `method.md` §1) and the wave kernel signature (WKS,
//! Aubry, Schlickewei & Cremers 2011).
//!
//! All three take the eigenpairs of `L phi = lambda M phi` ([`EigenpairsRef`]: ascending,
//! M-orthonormal, the constant pair `lambda_0 = 0` included) and return one row of numbers
//! per vertex, row-major, in the numbering of the eigenvectors' rows. Every function
//! works vertex by vertex in parallel (rayon, the current pool); each row is computed
//! alone, in a fixed order, so the result does not depend on the number of threads.
//!
//! # Numerics shared by the three signatures
//!
//! - **Eigenvalues near zero.** An eigenvalue with `|lambda| <= 1e-8 * max |lambda|`
//!   ([`ZERO_EIGENVALUE_RTOL`]) is taken as exactly 0: a solver returns the constant mode's
//!   `lambda_0` as `+-1e-13` or so, and at `t = 1e12` even `1e-13` would wrongly decay the
//!   constant term by `e^-0.1`. A more negative eigenvalue is an error (the matrix was not
//!   positive semi-definite, or the data are not eigenvalues).
//! - **No underflow.** `h(x, t) = sum_k exp(-lambda_k t) phi_k(x)^2` is evaluated with every
//!   exponent shifted by the largest one, `-lambda_min t` (log-sum-exp); the constant mode
//!   makes the shifted sum at least `phi_0(x)^2 = 1 / area`, so for large `t` the sum is
//!   never 0 and `log h` never `-inf`. Where the shifted sum still falls below `1e-290`
//!   (only when the lowest modes vanish at a vertex, e.g. the constant mode was left out),
//!   that vertex and time fall back to a per-vertex log-sum-exp over its own exponents.
//! - **Speed.** The factors `exp(-(lambda_k - lambda_min) t_j)` do not depend on the vertex:
//!   they are tabulated once (`times x k`), so a vertex costs one dot product of length `k`
//!   per time (two for the analytic SI-HKS derivative) and no `exp`; SI-HKS stops each dot
//!   product where the factors have underflowed to 0. 50k vertices x 100 pairs: SI-HKS
//!   0.23 s on one core, 0.13 s on two (AMD EPYC, release).
//! - **No NaN or Inf out.** Inputs that could overflow are rejected up front
//!   ([`Error::InvalidArgument`]); as a last guard, a non-finite result is reported as
//!   [`Error::Numerical`] rather than returned.

use std::f64::consts::PI;

use rayon::prelude::*;

use crate::error::{try_zeroed, Error};
use crate::Result;

/// Eigenvalues with `|lambda| <= ZERO_EIGENVALUE_RTOL * max_k |lambda_k|` are set to exactly 0
/// (the constant mode, which a solver returns as `+-1e-13` or so); eigenvalues below
/// `-ZERO_EIGENVALUE_RTOL * max_k |lambda_k|` are rejected. (With `k = 1` the scale is
/// `|lambda_0|` itself, so a negative `lambda_0` is rejected: pass it as 0.)
pub const ZERO_EIGENVALUE_RTOL: f64 = 1e-8;

/// The most `tau` samples [`sihks`] accepts (the default grid has 96).
pub const MAX_TAU_SAMPLES: usize = 1 << 16;

/// Below this a shifted heat sum is recomputed by the per-vertex log-sum-exp.
const TINY_SUM: f64 = 1e-290;

/// Vertices per parallel task: large enough to amortize scheduling, small enough to
/// balance 50k vertices over many cores. Fixed, so results never depend on the pool.
const ROWS_PER_TASK: usize = 256;

/// The reference area of [`SihksParams::default`]: eigenvalues are rescaled to a mesh of
/// this area before the window `t = 2^1 .. 2^20` is sampled.
///
/// **Why the window needs it.** `method.md` §1: the `|DFT|` cancels a scale only while
/// the whole decay of `h`, from `~1/lambda_max` to `~1/lambda_1`, stays inside the window.
/// After rescaling to area `A`, where the decay falls depends on the shape alone, through
/// the scale-free `c_j = lambda_j * area`: it spans `t = A / c_99 .. A / c_1` (`k = 100`,
/// index 99 the last pair, `lambda_0 = 0` included). Measured (libldf operators, `k = 100`):
///
/// | shape | area | `c_1` | `c_99` |
/// |---|---|---|---|
/// | sphere (icosphere, 642 vertices; exact `8 pi = 25.1`, `360 pi = 1131`) | any | 25.0 | 1000 |
/// | SCAPE `mesh000`, `mesh030` | 2.0 | 4.7, 4.9 | 1221, 1233 |
/// | FAUST `tr_reg_000` | 1.0 | 4.3 | 1140 |
/// | TOSCA cat, centaur, david, dog, gorilla, horse, michael, victoria, wolf (pose 0/1) | 1.6e4 - 6.9e4 | 4.0 - 6.7 | 1153 - 1267 |
///
/// In raw units the unit-area sphere's decay lies wholly below `t = 2` (`1/lambda_1 =
/// 2^-4.6`), SCAPE's too (`2^-9.2 .. 2^-1.2`), TOSCA's inside (`2^3.8 .. 2^13.4`): the
/// paper's window fits TOSCA only. With `A = 2e4` every shape above has `1/lambda_99` at
/// `2^4.0 .. 2^4.3` and `1/lambda_1` at `2^9.6` (sphere) or `2^11.5 .. 2^12.3` (bodies):
/// 3 octaves of margin below, where the signal `|d log h / d tau|` has fallen to at most
/// `0.093 ln(alpha)` (vertex mean `0.05 - 0.06 ln(alpha)`; it is `ln(alpha)` where
/// `h ~ 1/(4 pi t)`), and at least 7.7 octaves above, where it falls like
/// `exp(-lambda_1 t)` and is below `1e-87` at `t = 2^20`. That headroom also takes a
/// larger `k` (Weyl: `c_299 ~ 3800`, `1/lambda_299 ~ 2^2.4`) and shapes far more
/// elongated than these (`c_1 = 0.1` still puts `1/lambda_1` at `2^17.6`).
///
/// **Measured.** Raw nearest-neighbour matching on the 6 SI-HKS values (min-max scaled
/// over the two shapes; 300 random vertices per pair; Dijkstra geodesics / diameter),
/// strict fraction within 0.08 D on 10 SCAPE pairs and within 0.125 D on 12 TOSCA pairs
/// (cat, centaur, dog, gorilla, horse, wolf), analytic derivative, no DC:
///
/// | `A` | raw units | 2e3 | **2e4** | 2e5 | 2e6 |
/// |---|---|---|---|---|---|
/// | SCAPE | 20.1% | 54.5% | 53.3% | 53.2% | 54.7% |
/// | TOSCA | 66.1% | 66.8% | 66.0% | 66.0% | 66.0% |
///
/// Rescaling is what matters (SCAPE: 20% in raw units, near the paper's 20.1% SI-HKS
/// baseline; `method.md` §8 saw the same, and no difference within 2e4 - 2e6); within
/// 2e3 - 2e6 the spread is 1.5 points. `2e4` is chosen because it covers the decay with margins on both sides and is
/// TOSCA's own scale (areas 1.6e4 - 6.9e4; 66.0% against 66.1% raw), so on TOSCA the
/// default reproduces the paper's setting. `2e3` scored 0.8 - 1.2 points higher on both
/// sets but puts `1/lambda_99` at `2^0.7`, below the window's start, so the window opens
/// inside the resolved decay (the signal at `t = 2` is already `0.5 - 0.8 ln(alpha)`)
/// and the descriptor would shift with `k`.
pub const DEFAULT_REFERENCE_AREA: f64 = 2e4;

/// Eigenpairs of `L phi = lambda M phi` for a mesh with `n` vertices: `k` eigenvalues
/// (ascending, `lambda_0 = 0` included) and the `n x k` row-major matrix of M-orthonormal
/// eigenvectors (`phi^T M phi = 1`), row `i` holding `phi_0(i) .. phi_{k-1}(i)`.
#[derive(Clone, Copy, Debug)]
pub struct EigenpairsRef<'a> {
    /// `k` eigenvalues.
    pub eigenvalues: &'a [f64],
    /// `n x k`, row-major.
    pub eigenvectors: &'a [f64],
    /// The number of vertices (rows of `eigenvectors`).
    pub n: usize,
}

/// How [`sihks`] differentiates `log h` in `tau`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SihksDerivative {
    /// `d log h / d tau = -ln(alpha) * sum_k lambda_k t phi_k^2 e^(-lambda_k t) /
    /// sum_k phi_k^2 e^(-lambda_k t)` at each of the `N` samples (Bronstein's `sihks.m`).
    /// Exact, and `N` samples long.
    Analytic,
    /// `(log h(tau_{j+1}) - log h(tau_j)) / tau_step`: `N - 1` samples, each the derivative at
    /// the midpoint `tau_j + tau_step / 2` to `O(tau_step^2)`. Its DC bin telescopes to
    /// `(log h(tau_end) - log h(tau_start)) / tau_step`.
    ForwardDifference,
}

/// Parameters of [`sihks`]. [`SihksParams::default`] is the paper's grid (`alpha = 2`,
/// `tau = 1, 1.2, .., 20`, 6 frequencies) with the choices documented on each field:
/// analytic derivative, DC dropped (bins 1..=6), eigenvalues rescaled to area `2e4`.
#[derive(Clone, Debug, PartialEq)]
pub struct SihksParams {
    /// Base of the logarithmic time scale `t = alpha^tau`; `> 1`. Default 2.
    pub alpha: f64,
    /// First `tau`. Default 1.
    pub tau_start: f64,
    /// Last `tau` (included when it falls on the grid, within `1e-9` of a step). Default 20.
    pub tau_end: f64,
    /// Grid step; `tau_j = tau_start + j * tau_step`. Default 0.2 (96 samples).
    pub tau_step: f64,
    /// How many `|DFT|` bins to keep; `1 ..= samples / 2`. Default 6.
    pub frequencies: usize,
    /// The signal differentiated. Default [`SihksDerivative::Analytic`]. The two tie on
    /// the matching benchmark of [`DEFAULT_REFERENCE_AREA`] (the forward difference is
    /// within -0.1 .. +0.4 points at every rescaled `A`; at `A = 2e4` SCAPE 53.7% vs
    /// 53.3%, TOSCA 66.1% vs 66.0%), so the choice is by argument: the analytic signal is
    /// exact where the forward difference carries an `O(tau_step^2)` error and a half-step
    /// shift (their descriptors differ by 1.1% of the largest value at `tau_step = 0.2`),
    /// and it is Bronstein's reference. Cost: 0.23 s against 0.17 s for 50k vertices x
    /// 100 pairs on one core.
    pub derivative: SihksDerivative,
    /// Keep bin 0 (DC) and return bins `0 .. frequencies`; otherwise bins
    /// `1 ..= frequencies`. Default `false`, as Bronstein's `sihks.m` (which drops bin 0),
    /// and by measurement: dropping the DC gains 0.4 - 1.1 points on SCAPE and 1.5 - 2.0 on
    /// TOSCA at every rescaled `A` and for both derivatives (benchmark of
    /// [`DEFAULT_REFERENCE_AREA`]; at `A = 2e4`, analytic: 53.3% vs 52.9%, 66.0% vs 64.2%).
    /// The DC telescopes to `~ (log h(tau_end) - log h(tau_start)) / tau_step`: one
    /// fine-scale HKS value, not the shape of the decay, and min-max scaling then weighs it
    /// like the shape bins.
    pub keep_dc: bool,
    /// `Some(A)`: the eigenvalues are rescaled to a mesh of area `A`,
    /// `lambda' = lambda * mesh_area / A`, before sampling. This makes the descriptor
    /// exactly invariant to a global scale (`lambda * area` is scale-free, and the constant
    /// that scaling adds to `log h` vanishes in the derivative), where the `|DFT|` alone
    /// removes only shifts that stay inside the window, and it puts every mesh's decay
    /// inside the window. Default `Some(`[`DEFAULT_REFERENCE_AREA`]`)` = `Some(2e4)`.
    /// `None`: raw units, as the paper and Bronstein's code, which suits TOSCA's units only.
    pub reference_area: Option<f64>,
}

impl SihksParams {
    /// The checks [`sihks`] makes of its parameters, without eigenpairs: `alpha`, the
    /// `tau` grid (at most [`MAX_TAU_SAMPLES`]), `frequencies` and `reference_area`.
    /// For what takes them before any work (training, and the loaders of stored ones).
    pub fn validate(&self) -> Result<()> {
        tau_grid(self)?;
        check_reference_area(self.reference_area)
    }
}

fn check_reference_area(reference_area: Option<f64>) -> Result<()> {
    match reference_area {
        Some(a) if !(a.is_finite() && a > 0.0) => Err(invalid(format!(
            "reference_area is {a}, expected finite and > 0"
        ))),
        _ => Ok(()),
    }
}

impl Default for SihksParams {
    fn default() -> Self {
        SihksParams {
            alpha: 2.0,
            tau_start: 1.0,
            tau_end: 20.0,
            tau_step: 0.2,
            frequencies: 6,
            derivative: SihksDerivative::Analytic,
            keep_dc: false,
            reference_area: Some(DEFAULT_REFERENCE_AREA),
        }
    }
}

fn invalid(msg: impl Into<String>) -> Error {
    Error::InvalidArgument(msg.into())
}

/// Validated eigen data.
struct Spectrum<'a> {
    /// Clipped eigenvalues (all `>= 0`).
    lambda: Vec<f64>,
    /// `n x k` row-major.
    phi: &'a [f64],
    n: usize,
    k: usize,
}

impl Spectrum<'_> {
    fn lambda_min(&self) -> f64 {
        self.lambda.iter().fold(f64::INFINITY, |m, &l| m.min(l))
    }
}

fn check_pairs<'a>(pairs: &EigenpairsRef<'a>) -> Result<Spectrum<'a>> {
    let k = pairs.eigenvalues.len();
    let n = pairs.n;
    if k == 0 {
        return Err(invalid("no eigenpairs (k = 0)"));
    }
    if n == 0 {
        return Err(invalid("no vertices (n = 0)"));
    }
    if n.checked_mul(k) != Some(pairs.eigenvectors.len()) {
        return Err(invalid(format!(
            "eigenvectors hold {} values, expected n x k = {} x {}",
            pairs.eigenvectors.len(),
            n,
            k
        )));
    }
    if let Some(i) = pairs.eigenvalues.iter().position(|l| !l.is_finite()) {
        return Err(invalid(format!("eigenvalue {i} is not finite")));
    }
    let scale = pairs.eigenvalues.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let zero = ZERO_EIGENVALUE_RTOL * scale;
    if let Some(i) = pairs.eigenvalues.iter().position(|&l| l < -zero) {
        return Err(invalid(format!(
            "eigenvalue {i} is {:e}, below -{ZERO_EIGENVALUE_RTOL:e} x max |lambda| \
             (L must be positive semi-definite)",
            pairs.eigenvalues[i]
        )));
    }
    let lambda: Vec<f64> = pairs
        .eigenvalues
        .iter()
        .map(|&l| if l.abs() <= zero { 0.0 } else { l })
        .collect();
    // Max |phi|, or +inf if any entry is not finite (max is order-independent).
    let phi_max = pairs
        .eigenvectors
        .par_chunks(1 << 14)
        .map(|c| {
            c.iter().fold(0.0f64, |m, &v| {
                if v.is_finite() {
                    m.max(v.abs())
                } else {
                    f64::INFINITY
                }
            })
        })
        .reduce(|| 0.0, f64::max);
    if !phi_max.is_finite() {
        return Err(invalid("an eigenvector entry is not finite"));
    }
    // sum_k phi_k(x)^2 must stay far from overflow.
    if phi_max * phi_max * k as f64 > f64::MAX / 16.0 {
        return Err(invalid(format!(
            "eigenvector entries up to {phi_max:e} overflow phi^2 (expected M-orthonormal)"
        )));
    }
    Ok(Spectrum {
        lambda,
        phi: pairs.eigenvectors,
        n,
        k,
    })
}

fn checked_len(a: usize, b: usize, what: &str) -> Result<usize> {
    a.checked_mul(b)
        .ok_or_else(|| Error::TooLarge(format!("{what}: {a} x {b} overflows")))
}

fn ensure_finite(out: &[f64], what: &str) -> Result<()> {
    if out
        .par_chunks(1 << 14)
        .all(|c| c.iter().all(|v| v.is_finite()))
    {
        Ok(())
    } else {
        Err(Error::Numerical(format!(
            "{what} overflowed (eigenvalues or parameters out of range)"
        )))
    }
}

/// The shared per-vertex loop of the signatures: `n x width` rows, each computed by
/// `row(scratch, w, out_row)` from the vertex's weights `w_k = phi_k(x)^2`, in parallel
/// over fixed blocks of [`ROWS_PER_TASK`] vertices (so the result does not depend on the
/// pool), with one `scratch` per task from `init`.
fn per_vertex<S>(
    spec: &Spectrum,
    width: usize,
    what: &str,
    init: impl Fn() -> S + Sync + Send,
    row: impl Fn(&mut S, &[f64], &mut [f64]) + Sync + Send,
) -> Result<Vec<f64>> {
    let k = spec.k;
    let mut out = try_zeroed::<f64>(checked_len(spec.n, width, what)?, what)?;
    out.par_chunks_mut(width.saturating_mul(ROWS_PER_TASK))
        .enumerate()
        .for_each_init(
            || (vec![0.0f64; k], init()),
            |(w, scratch), (c, rows)| {
                for (r, o) in rows.chunks_exact_mut(width).enumerate() {
                    let x = c * ROWS_PER_TASK + r;
                    for (wk, &p) in w.iter_mut().zip(&spec.phi[x * k..(x + 1) * k]) {
                        *wk = p * p;
                    }
                    row(scratch, w, o);
                }
            },
        );
    Ok(out)
}

/// Two dot products of `w` with `a` and `b`, in a fixed order, with independent
/// accumulators so that the compiler vectorizes them.
#[inline]
fn dot2(w: &[f64], a: &[f64], b: &[f64]) -> (f64, f64) {
    let n = w.len().min(a.len()).min(b.len());
    let (w, a, b) = (&w[..n], &a[..n], &b[..n]);
    let mut sa = [0.0f64; 4];
    let mut sb = [0.0f64; 4];
    let (wc, ac, bc) = (w.chunks_exact(4), a.chunks_exact(4), b.chunks_exact(4));
    let (wr, ar, br) = (wc.remainder(), ac.remainder(), bc.remainder());
    for ((w4, a4), b4) in wc.zip(ac).zip(bc) {
        for i in 0..4 {
            sa[i] += w4[i] * a4[i];
            sb[i] += w4[i] * b4[i];
        }
    }
    let mut da = (sa[0] + sa[2]) + (sa[1] + sa[3]);
    let mut db = (sb[0] + sb[2]) + (sb[1] + sb[3]);
    for ((w1, a1), b1) in wr.iter().zip(ar).zip(br) {
        da += w1 * a1;
        db += w1 * b1;
    }
    (da, db)
}

#[inline]
fn dot(w: &[f64], a: &[f64]) -> f64 {
    let n = w.len().min(a.len());
    let (w, a) = (&w[..n], &a[..n]);
    let mut s = [0.0f64; 4];
    let (wc, ac) = (w.chunks_exact(4), a.chunks_exact(4));
    let (wr, ar) = (wc.remainder(), ac.remainder());
    for (w4, a4) in wc.zip(ac) {
        for i in 0..4 {
            s[i] += w4[i] * a4[i];
        }
    }
    let mut d = (s[0] + s[2]) + (s[1] + s[3]);
    for (w1, a1) in wr.iter().zip(ar) {
        d += w1 * a1;
    }
    d
}

/// Per-vertex log-sum-exp at one time: `(log h, sum lambda w e / sum w e)`, shifting by
/// this vertex's own largest exponent `max_k (ln w_k - lambda_k t)`. `log h = -inf` and
/// ratio 0 where every `w_k` is 0.
fn log_heat_fallback(w: &[f64], lambda: &[f64], t: f64) -> (f64, f64) {
    let mut m = f64::NEG_INFINITY;
    for (&wk, &lk) in w.iter().zip(lambda) {
        if wk > 0.0 {
            m = m.max(wk.ln() - lk * t);
        }
    }
    if m == f64::NEG_INFINITY {
        return (f64::NEG_INFINITY, 0.0);
    }
    let (mut d, mut num) = (0.0, 0.0);
    for (&wk, &lk) in w.iter().zip(lambda) {
        if wk > 0.0 {
            let e = (wk.ln() - lk * t - m).exp();
            d += e;
            num += lk * e;
        }
    }
    // d >= 1 (the maximal term is exp(0)).
    (m + d.ln(), num / d)
}

/// The heat kernel signature `h(x, t) = sum_k exp(-lambda_k t) phi_k(x)^2` for every vertex
/// and every time: `n x times.len()`, row-major.
///
/// Evaluated in log space (see the module notes), so for large `t` it tends to
/// `phi_0(x)^2 = 1 / area` and is never 0 from underflow, for any finite `t`. The
/// truncated sum is accurate for `t` well above `1 / lambda_{k-1}`: at small `t` it
/// saturates at `sum_k phi_k(x)^2`, below the continuum `1 / (4 pi t)`.
///
/// Errors: [`Error::InvalidArgument`] for inconsistent eigen data (see [`EigenpairsRef`]),
/// an empty `times`, or a time that is not finite and `> 0`.
pub fn hks(pairs: EigenpairsRef, times: &[f64]) -> Result<Vec<f64>> {
    let spec = check_pairs(&pairs)?;
    if times.is_empty() {
        return Err(invalid("no times given"));
    }
    if let Some(i) = times.iter().position(|&t| !(t.is_finite() && t > 0.0)) {
        return Err(invalid(format!(
            "time {i} is {}, expected finite and > 0",
            times[i]
        )));
    }
    let (k, nt) = (spec.k, times.len());
    let lmin = spec.lambda_min();
    // e[j][k] = exp(-(lambda_k - lambda_min) t_j); the shift exp(-lambda_min t_j) is applied
    // after the sum.
    let mut table = try_zeroed::<f64>(checked_len(nt, k, "HKS table")?, "HKS table")?;
    for (row, &t) in table.chunks_exact_mut(k).zip(times) {
        for (e, &l) in row.iter_mut().zip(&spec.lambda) {
            *e = (-(l - lmin) * t).exp();
        }
    }
    let shift: Vec<f64> = times.iter().map(|&t| -lmin * t).collect();
    let out = per_vertex(
        &spec,
        nt,
        "HKS output",
        || (),
        |_, w, h_row| {
            for (j, h) in h_row.iter_mut().enumerate() {
                let d = dot(w, &table[j * k..(j + 1) * k]);
                *h = if d >= TINY_SUM {
                    if shift[j] == 0.0 {
                        d
                    } else {
                        (shift[j] + d.ln()).exp()
                    }
                } else {
                    log_heat_fallback(w, &spec.lambda, times[j]).0.exp()
                };
            }
        },
    )?;
    ensure_finite(&out, "HKS")?;
    Ok(out)
}

/// The validated `tau` grid of [`sihks`].
struct TauGrid {
    /// `t_j = alpha^tau_j`.
    t: Vec<f64>,
    ln_alpha: f64,
    step: f64,
}

fn tau_grid(params: &SihksParams) -> Result<TauGrid> {
    let SihksParams {
        alpha,
        tau_start,
        tau_end,
        tau_step,
        frequencies,
        ..
    } = *params;
    if !(alpha.is_finite() && alpha > 1.0) {
        return Err(invalid(format!(
            "alpha is {alpha}, expected finite and > 1"
        )));
    }
    if !(tau_start.is_finite() && tau_end.is_finite()) {
        return Err(invalid(format!(
            "tau range [{tau_start}, {tau_end}] is not finite"
        )));
    }
    if !(tau_step.is_finite() && tau_step > 0.0) {
        return Err(invalid(format!(
            "tau_step is {tau_step}, expected finite and > 0"
        )));
    }
    if tau_end <= tau_start {
        return Err(invalid(format!(
            "tau_end ({tau_end}) must be greater than tau_start ({tau_start})"
        )));
    }
    let intervals = ((tau_end - tau_start) / tau_step + 1e-9).floor();
    if intervals >= MAX_TAU_SAMPLES as f64 {
        return Err(invalid(format!(
            "the tau grid has more than {MAX_TAU_SAMPLES} samples (step {tau_step} over \
             [{tau_start}, {tau_end}])"
        )));
    }
    let samples = intervals as usize + 1;
    if samples < 2 {
        return Err(invalid(format!(
            "tau_step ({tau_step}) exceeds tau_end - tau_start: one sample only"
        )));
    }
    if frequencies == 0 || frequencies > samples / 2 {
        return Err(invalid(format!(
            "frequencies is {frequencies}, expected 1 ..= {} (half the {samples} tau samples)",
            samples / 2
        )));
    }
    let t: Vec<f64> = (0..samples)
        .map(|j| alpha.powf(tau_start + j as f64 * tau_step))
        .collect();
    if !(t[0] >= f64::MIN_POSITIVE && t[samples - 1].is_finite()) {
        return Err(invalid(format!(
            "t = alpha^tau leaves the f64 range on [{tau_start}, {tau_end}] (alpha {alpha})"
        )));
    }
    Ok(TauGrid {
        t,
        ln_alpha: alpha.ln(),
        step: tau_step,
    })
}

/// Vertex-independent tables of [`sihks`].
struct SihksTables {
    /// Rescaled eigenvalues.
    lambda: Vec<f64>,
    lambda_min: f64,
    k: usize,
    grid: TauGrid,
    /// `e[j][k] = exp(-(lambda_k - lambda_min) t_j)`, `samples x k`.
    e: Vec<f64>,
    /// `b[j][k] = lambda_k e[j][k]`, for the analytic derivative.
    b: Vec<f64>,
    /// Row `j` of `e` is 0 from `len[j]` on (underflow at large `t`; with ascending
    /// eigenvalues it is a prefix): the dot products stop there.
    len: Vec<usize>,
    derivative: SihksDerivative,
}

impl SihksTables {
    fn new(lambda: Vec<f64>, grid: TauGrid, derivative: SihksDerivative) -> Result<Self> {
        let k = lambda.len();
        let lambda_min = lambda.iter().fold(f64::INFINITY, |m, &l| m.min(l));
        let len = checked_len(grid.t.len(), k, "SI-HKS table")?;
        let mut e = try_zeroed::<f64>(len, "SI-HKS table")?;
        let mut b = try_zeroed::<f64>(len, "SI-HKS table")?;
        for ((erow, brow), &t) in e
            .chunks_exact_mut(k)
            .zip(b.chunks_exact_mut(k))
            .zip(&grid.t)
        {
            for ((ek, bk), &l) in erow.iter_mut().zip(brow.iter_mut()).zip(&lambda) {
                *ek = (-(l - lambda_min) * t).exp();
                *bk = l * *ek;
            }
        }
        let len = e
            .chunks_exact(k)
            .map(|row| row.iter().rposition(|&v| v != 0.0).map_or(0, |i| i + 1))
            .collect();
        Ok(SihksTables {
            lambda,
            lambda_min,
            k,
            grid,
            e,
            b,
            len,
            derivative,
        })
    }

    /// Length of the differentiated signal.
    fn signal_len(&self) -> usize {
        match self.derivative {
            SihksDerivative::Analytic => self.grid.t.len(),
            SihksDerivative::ForwardDifference => self.grid.t.len() - 1,
        }
    }

    /// The signal `d log h / d tau` of one vertex, from its weights `w_k = phi_k(x)^2`, into
    /// `s` (`signal_len()` values; `logh` is scratch of `samples` values). A vertex where
    /// every `phi_k` is 0 has `h = 0` at every time and gets the signal 0.
    fn vertex_signal(&self, w: &[f64], s: &mut [f64], logh: &mut [f64]) {
        let k = self.k;
        let ln_alpha = self.grid.ln_alpha;
        match self.derivative {
            SihksDerivative::Analytic => {
                for (j, sj) in s.iter_mut().enumerate() {
                    let t = self.grid.t[j];
                    let row = j * k..j * k + self.len[j];
                    let (d, num) = dot2(w, &self.e[row.clone()], &self.b[row]);
                    let ratio = if d >= TINY_SUM {
                        num / d
                    } else {
                        log_heat_fallback(w, &self.lambda, t).1
                    };
                    *sj = -ln_alpha * t * ratio;
                }
            }
            SihksDerivative::ForwardDifference => {
                for (j, lh) in logh.iter_mut().enumerate() {
                    let t = self.grid.t[j];
                    let d = dot(w, &self.e[j * k..j * k + self.len[j]]);
                    *lh = if d >= TINY_SUM {
                        -self.lambda_min * t + d.ln()
                    } else {
                        log_heat_fallback(w, &self.lambda, t).0
                    };
                }
                if logh[0] == f64::NEG_INFINITY {
                    // Every w_k is 0 (the fallback gives -inf at all times or at none).
                    s.fill(0.0);
                    return;
                }
                let inv = 1.0 / self.grid.step;
                for (j, sj) in s.iter_mut().enumerate() {
                    *sj = (logh[j + 1] - logh[j]) * inv;
                }
            }
        }
    }
}

/// `|DFT(signal)|` at bins `first .. first + out.len()`, with `cos_t[i] = cos(2 pi i / N)`,
/// `sin_t` alike, `N = signal.len()`.
fn dft_magnitudes(signal: &[f64], first: usize, cos_t: &[f64], sin_t: &[f64], out: &mut [f64]) {
    let len = signal.len();
    for (b, o) in out.iter_mut().enumerate() {
        let m = (first + b) % len;
        let (mut re, mut im) = (0.0, 0.0);
        let mut idx = 0usize;
        for &s in signal {
            re += s * cos_t[idx];
            im -= s * sin_t[idx];
            idx += m;
            if idx >= len {
                idx -= len;
            }
        }
        *o = re.hypot(im);
    }
}

/// The scale-invariant heat kernel signature: `n x params.frequencies`, row-major.
///
/// For each vertex: `h` at `t_j = alpha^tau_j` on the `tau` grid (after rescaling the
/// eigenvalues to `params.reference_area`, if set), the signal `d log h / d tau`
/// (`params.derivative`), and the magnitudes of its discrete Fourier transform
/// `|sum_j s_j exp(-2 pi i j m / N)|` (unnormalized, as Bronstein's `abs(fft(.))`) at bins
/// `m = 0 .. frequencies` (`keep_dc`) or `1 ..= frequencies`. `mesh_area` is the total
/// area of the mesh the eigenpairs belong to (their `M`'s trace).
///
/// Cost: `samples x k` multiply-adds twice per vertex, plus `frequencies x samples` for
/// the direct DFT (cheaper than an FFT for a few bins).
///
/// Errors: [`Error::InvalidArgument`] for inconsistent eigen data, `mesh_area` or
/// `reference_area` not finite and `> 0`, `alpha <= 1`, `tau_step <= 0`,
/// `tau_end <= tau_start`, non-finite grid values, more than [`MAX_TAU_SAMPLES`]
/// samples, `frequencies` outside `1 ..= samples / 2`, or eigenvalues so large that the
/// signal overflows.
pub fn sihks(pairs: EigenpairsRef, mesh_area: f64, params: &SihksParams) -> Result<Vec<f64>> {
    let spec = check_pairs(&pairs)?;
    if !(mesh_area.is_finite() && mesh_area > 0.0) {
        return Err(invalid(format!(
            "mesh_area is {mesh_area}, expected finite and > 0"
        )));
    }
    let grid = tau_grid(params)?;
    check_reference_area(params.reference_area)?;
    let scale = params.reference_area.map_or(1.0, |a| mesh_area / a);
    let lambda: Vec<f64> = spec.lambda.iter().map(|&l| l * scale).collect();
    let lmax = lambda.iter().fold(0.0f64, |m, &l| m.max(l));
    let samples = grid.t.len();
    // |s_j| <= ln(alpha) t_j lambda_max, and a DFT bin sums `samples` of them.
    let bound = grid.ln_alpha * grid.t[samples - 1] * lmax * samples as f64;
    if !(bound.is_finite() && bound < 1e300) {
        return Err(invalid(format!(
            "eigenvalues up to {lmax:e} (after rescaling) times t up to {:e} overflow the signal",
            grid.t[samples - 1]
        )));
    }
    let nf = params.frequencies;
    let first = usize::from(!params.keep_dc);
    let tables = SihksTables::new(lambda, grid, params.derivative)?;
    let len = tables.signal_len();
    let cos_t: Vec<f64> = (0..len)
        .map(|i| (2.0 * PI * i as f64 / len as f64).cos())
        .collect();
    let sin_t: Vec<f64> = (0..len)
        .map(|i| (2.0 * PI * i as f64 / len as f64).sin())
        .collect();

    let out = per_vertex(
        &spec,
        nf,
        "SI-HKS output",
        || (vec![0.0f64; len], vec![0.0f64; samples]),
        |(s, logh), w, o| {
            tables.vertex_signal(w, s, logh);
            dft_magnitudes(s, first, &cos_t, &sin_t, o);
        },
    )?;
    ensure_finite(&out, "SI-HKS")?;
    Ok(out)
}

/// The wave kernel signature (Aubry, Schlickewei & Cremers 2011) at `energies` log-spaced
/// energies, as pyFM's `auto_WKS` (scaled): `n x energies`, row-major.
///
/// With `e_min = ln lambda_1` (the smallest nonzero eigenvalue), `e_max = ln lambda_max`,
/// `sigma = 7 (e_max - e_min) / energies`, the energies are `e_j = linspace(e_min + 2 sigma,
/// e_max - 2 sigma, energies)` and
/// `WKS(x, e) = sum_k phi_k(x)^2 c_k(e) / sum_k c_k(e)`,
/// `c_k(e) = exp(-(e - ln lambda_k)^2 / (2 sigma^2))`, over the nonzero eigenvalues only.
/// Each energy's weights are shifted by their largest exponent (the normalization cancels
/// it), so they never all underflow. One difference from pyFM: "nonzero" is relative,
/// `lambda > 1e-8 max lambda` ([`ZERO_EIGENVALUE_RTOL`], the constant mode), where pyFM's
/// `lambda > 1e-5` depends on the mesh's units.
///
/// Errors: [`Error::InvalidArgument`] for inconsistent eigen data, `energies == 0`, or
/// fewer than two distinct nonzero eigenvalues.
pub fn wks(pairs: EigenpairsRef, energies: usize) -> Result<Vec<f64>> {
    let spec = check_pairs(&pairs)?;
    if energies == 0 {
        return Err(invalid("energies is 0, expected >= 1"));
    }
    let k = spec.k;
    let keep: Vec<usize> = (0..k).filter(|&i| spec.lambda[i] > 0.0).collect();
    let log_l: Vec<f64> = keep.iter().map(|&i| spec.lambda[i].ln()).collect();
    let e_lo = log_l.iter().fold(f64::INFINITY, |m, &l| m.min(l));
    let e_hi = log_l.iter().fold(f64::NEG_INFINITY, |m, &l| m.max(l));
    if e_hi <= e_lo {
        return Err(invalid(
            "WKS needs at least two distinct nonzero eigenvalues",
        ));
    }
    let sigma = 7.0 * (e_hi - e_lo) / energies as f64;
    let (a, b) = (e_lo + 2.0 * sigma, e_hi - 2.0 * sigma);
    let energy = |j: usize| {
        if energies == 1 {
            a
        } else {
            a + (b - a) * j as f64 / (energies - 1) as f64
        }
    };
    // c[j][k] over all k (0 for the zero modes), normalized per energy.
    let mut table = try_zeroed::<f64>(checked_len(energies, k, "WKS table")?, "WKS table")?;
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    for (j, row) in table.chunks_exact_mut(k).enumerate() {
        let e = energy(j);
        let dmin = log_l
            .iter()
            .fold(f64::INFINITY, |m, &l| m.min((e - l) * (e - l)));
        let mut sum = 0.0;
        for (&i, &l) in keep.iter().zip(&log_l) {
            let c = (-((e - l) * (e - l) - dmin) * inv2s2).exp();
            row[i] = c;
            sum += c;
        }
        // sum >= 1: the nearest eigenvalue's weight is exp(0).
        for c in row.iter_mut() {
            *c /= sum;
        }
    }
    let out = per_vertex(
        &spec,
        energies,
        "WKS output",
        || (),
        |_, w, o| {
            for (j, v) in o.iter_mut().enumerate() {
                *v = dot(w, &table[j * k..(j + 1) * k]);
            }
        },
    )?;
    ensure_finite(&out, "WKS")?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    //! Known answers on small meshes whose eigenpairs come from a dense solve of
    //! `M^-1/2 L M^-1/2` (all of them, or the first `k`), so every test checks the
    //! signatures, not an iterative eigensolver.

    use super::*;
    use crate::shapes;
    use crate::Mesh;
    use faer::{Mat, Side};

    /// The first `k` eigenpairs of `L phi = lambda M phi`, by a dense solve.
    struct Dense {
        evals: Vec<f64>,
        evecs: Vec<f64>,
        n: usize,
        mass: Vec<f64>,
        area: f64,
    }

    impl Dense {
        fn new(mesh: &Mesh, k: usize) -> Dense {
            let ops = mesh.operators();
            let n = mesh.vertex_count();
            let k = k.min(n);
            let isq: Vec<f64> = ops.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
            let l = &ops.stiffness;
            let sym = l.symbolic();
            let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), l.val());
            let mut a = Mat::<f64>::zeros(n, n);
            for j in 0..n {
                for p in cp[j]..cp[j + 1] {
                    let i = ri[p];
                    a[(i, j)] = v[p] * isq[i] * isq[j];
                }
            }
            let evd = a.self_adjoint_eigen(Side::Lower).expect("dense eigensolve");
            let s = evd.S().column_vector();
            let u = evd.U();
            let evals = (0..k).map(|c| s[c]).collect();
            let mut evecs = vec![0.0; n * k];
            for i in 0..n {
                for c in 0..k {
                    evecs[i * k + c] = u[(i, c)] * isq[i];
                }
            }
            Dense {
                evals,
                evecs,
                n,
                mass: ops.mass.clone(),
                area: mesh.total_area(),
            }
        }
        fn pairs(&self) -> EigenpairsRef<'_> {
            EigenpairsRef {
                eigenvalues: &self.evals,
                eigenvectors: &self.evecs,
                n: self.n,
            }
        }
        /// The first `k` pairs.
        fn first(&self, k: usize) -> Dense {
            let kk = self.evals.len();
            Dense {
                evals: self.evals[..k].to_vec(),
                evecs: (0..self.n)
                    .flat_map(|i| self.evecs[i * kk..][..k].to_vec())
                    .collect(),
                n: self.n,
                mass: self.mass.clone(),
                area: self.area,
            }
        }
        /// The exact eigenpairs of the same mesh scaled by `s`: `lambda / s^2`, `phi / s`.
        fn scaled(&self, s: f64) -> Dense {
            Dense {
                evals: self.evals.iter().map(|l| l / (s * s)).collect(),
                evecs: self.evecs.iter().map(|p| p / s).collect(),
                n: self.n,
                mass: self.mass.iter().map(|m| m * s * s).collect(),
                area: self.area * s * s,
            }
        }
    }

    /// The bumpy sphere (642 vertices) and its first 101 pairs, solved once.
    fn bumpy() -> &'static (Mesh, Dense) {
        static CELL: std::sync::OnceLock<(Mesh, Dense)> = std::sync::OnceLock::new();
        CELL.get_or_init(|| {
            let m = mesh(bumpy_sphere(3, 1.0));
            let d = Dense::new(&m, 101);
            (m, d)
        })
    }

    /// The bumpy sphere scaled by 10, as a new mesh, and its first 100 pairs.
    fn bumpy_times_ten() -> &'static Dense {
        static CELL: std::sync::OnceLock<Dense> = std::sync::OnceLock::new();
        CELL.get_or_init(|| Dense::new(&mesh(bumpy_sphere(3, 10.0)), 100))
    }

    fn mesh(arrays: shapes::Arrays) -> Mesh {
        Mesh::new(&arrays.0, &arrays.1).expect("valid mesh")
    }

    /// An icosphere with each vertex's radius jittered by up to +-5% (deterministic):
    /// no symmetry, so no degenerate eigenvalue straddles the cut at `k`.
    fn bumpy_sphere(subdivisions: usize, scale: f64) -> shapes::Arrays {
        let (mut p, t) = shapes::icosphere(subdivisions);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for v in p.chunks_exact_mut(3) {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let r = 1.0 + 0.05 * ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
            for c in v.iter_mut() {
                *c *= r * scale;
            }
        }
        (p, t)
    }

    fn max_abs(v: &[f64]) -> f64 {
        v.iter().fold(0.0, |m, x| m.max(x.abs()))
    }

    fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
    }

    #[test]
    fn hks_small_t_is_the_flat_heat_kernel() {
        // 30 x 30 cells on the unit square: spacing h = 1/30, every eigenpair (961), so
        // the sum is the exact discrete kernel. The cotangent L of this triangulation is
        // the 5-point stencil (the diagonals' cotangents vanish) and the lumped mass is
        // h^2, so the discrete kernel at an interior vertex is the lattice's,
        // (e^-2s I0(2s))^2 / h^2 with s = t / h^2, whose expansion is
        // 1/(4 pi t) (1 + 1/(8 s) + 5/(128 s^2) + O(s^-3)): it tends to 1/(4 pi t) as
        // h^2 / t -> 0, with a known bias of 3.0%, 1.4%, 0.7% at t = 0.005, 0.01, 0.02.
        // Tolerances: within 3.5% of 1/(4 pi t), and within 5e-4 (relative) of the
        // two-term lattice value. What is left is O(s^-3) (2e-4 at s = 4.5) and the
        // Neumann boundary's images, exp(-(2d)^2 / (4t)) <= 1e-4 each at d >= 0.43.
        let m = mesh(shapes::grid(30, 30, 1.0, 1.0));
        let dense = Dense::new(&m, usize::MAX);
        assert_eq!(dense.evals.len(), 961);
        let times = [0.005, 0.01, 0.02];
        let h = hks(dense.pairs(), &times).unwrap();
        let h2 = 1.0 / 900.0;
        let mut checked = 0;
        for (x, p) in m.positions().iter().enumerate() {
            if (p[0] - 0.5).abs() > 0.07 || (p[1] - 0.5).abs() > 0.07 {
                continue;
            }
            for (j, &t) in times.iter().enumerate() {
                let flat = 1.0 / (4.0 * PI * t);
                let rel = h[x * times.len() + j] / flat - 1.0;
                let s = t / h2;
                let lattice = 1.0 / (8.0 * s) + 5.0 / (128.0 * s * s);
                assert!(rel.abs() < 0.035, "t = {t}: h / (1/(4 pi t)) - 1 = {rel}");
                assert!(
                    (rel - lattice).abs() < 5e-4,
                    "t = {t}: {rel} vs lattice correction {lattice}"
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 25);

        // k = 100 cannot resolve t = 1e-4 (1/lambda_99 ~ 3e-3): the truncated sum
        // saturates at sum_k phi_k^2 ~ 100 / area, far below 1/(4 pi t) = 796.
        let k100 = dense.first(100);
        let centre = m
            .positions()
            .iter()
            .position(|p| (p[0] - 0.5).abs() < 1e-9 && (p[1] - 0.5).abs() < 1e-9)
            .unwrap();
        let h = hks(k100.pairs(), &[1e-4]).unwrap();
        assert!(h[centre] < 0.5 / (4.0 * PI * 1e-4), "{}", h[centre]);
    }

    #[test]
    fn hks_large_t_is_one_over_area_and_never_underflows() {
        let m = mesh(bumpy_sphere(2, 1.0));
        let dense = Dense::new(&m, usize::MAX);
        // lambda_1 ~ 2: by t = 50 every other mode is below e^-100.
        let times = [50.0, 1e3, 1e6, 1e9, 1e12, 1e100, f64::MAX];
        for k in [dense.evals.len(), 10, 2] {
            let sub: Vec<f64> = (0..dense.n)
                .flat_map(|i| dense.evecs[i * dense.evals.len()..][..k].to_vec())
                .collect();
            let pairs = EigenpairsRef {
                eigenvalues: &dense.evals[..k],
                eigenvectors: &sub,
                n: dense.n,
            };
            let h = hks(pairs, &times).unwrap();
            for v in &h {
                assert!(v.is_finite() && *v > 0.0);
                assert!(
                    (v * dense.area - 1.0).abs() < 1e-9,
                    "h * area = {}",
                    v * dense.area
                );
            }
        }
        // The dense solve's lambda_0 is ~1e-14, not 0: without snapping it to 0,
        // exp(-1e-14 * 1e12) would already be off by 1%.
        assert!(dense.evals[0].abs() < 1e-8 * dense.evals[dense.n - 1]);
    }

    #[test]
    fn hks_integrates_to_the_heat_trace() {
        // sum_x M_x h(x, t) = sum_k e^{-lambda_k t}, since phi_k is M-normalized.
        let m = mesh(shapes::torus(1.0, 0.4, 24, 12));
        let dense = Dense::new(&m, 60);
        let times = [1e-3, 0.1, 1.0, 10.0];
        let h = hks(dense.pairs(), &times).unwrap();
        for (j, &t) in times.iter().enumerate() {
            let integral: f64 = (0..dense.n).map(|x| dense.mass[x] * h[x * 4 + j]).sum();
            let trace: f64 = dense
                .evals
                .iter()
                .map(|&l| if l.abs() < 1e-9 { 1.0 } else { (-l * t).exp() })
                .sum();
            assert!((integral / trace - 1.0).abs() < 1e-10, "t = {t}");
        }
    }

    fn sihks_rows(d: &Dense, params: &SihksParams) -> Vec<f64> {
        sihks(d.pairs(), d.area, params).unwrap()
    }

    #[test]
    fn sihks_is_scale_invariant_with_a_reference_area() {
        // Scaling by s multiplies M by s^2 and keeps L: the dense matrix is K / s^2, the
        // same eigenvectors (up to sign, which phi^2 ignores) and eigenvalues / s^2; with
        // the rescaling to the reference area the descriptor is mathematically identical,
        // so the tolerance is rounding in the two eigensolves: 1e-10 of the largest value
        // (measured: 3e-14).
        let full = &bumpy().1;
        let (da, db) = (full.first(100), bumpy_times_ten());
        // The cut at k = 100 does not split a cluster (which would make HKS basis-dependent).
        assert!(full.evals[100] - full.evals[99] > 1e-6 * full.evals[99]);
        for derivative in [
            SihksDerivative::Analytic,
            SihksDerivative::ForwardDifference,
        ] {
            for keep_dc in [false, true] {
                let p = SihksParams {
                    derivative,
                    keep_dc,
                    ..Default::default()
                };
                let (fa, fb) = (sihks_rows(&da, &p), sihks_rows(db, &p));
                let scale = max_abs(&fa);
                assert!(scale > 0.1, "non-degenerate descriptor: {scale}");
                let err = max_abs_diff(&fa, &fb) / scale;
                assert!(
                    err < 1e-10,
                    "{derivative:?} dc {keep_dc}: relative difference {err}"
                );
            }
        }
    }

    #[test]
    fn sihks_in_raw_units_depends_on_scale() {
        // method.md: at unit area lambda_1 ~ 25 and lambda_99 ~ 1e3, so by t = 2 the heat
        // has decayed (e^-50): the signal is ~1e-20 and the descriptor degenerate. Scaled
        // by 10 (area 100) the decay sits inside the window and the values are O(1).
        // Exact eigenpairs of the bumpy sphere scaled to unit area, and of that scaled by 10.
        let base = bumpy().1.first(100);
        let du = base.scaled(1.0 / base.area.sqrt());
        let db = du.scaled(10.0);
        assert!((du.area - 1.0).abs() < 1e-12);
        let raw = SihksParams {
            reference_area: None,
            ..Default::default()
        };
        let (fu, fb) = (sihks_rows(&du, &raw), sihks_rows(&db, &raw));
        let (mu, mb) = (max_abs(&fu), max_abs(&fb));
        assert!(mu < 1e-12, "unit area, raw units: degenerate, max {mu:e}");
        assert!(mb > 0.1, "area 100, raw units: max {mb}");
        assert!(max_abs_diff(&fu, &fb) > 0.5 * mb);
        // The same meshes with the default reference area agree.
        let d = SihksParams::default();
        let (gu, gb) = (sihks_rows(&du, &d), sihks_rows(&db, &d));
        assert!(max_abs_diff(&gu, &gb) < 1e-10 * max_abs(&gu));
    }

    #[test]
    fn sihks_is_invariant_under_rigid_motion_and_vertex_permutation() {
        let (p, t) = bumpy_sphere(3, 1.0);
        let n = p.len() / 3;
        // Rotation about (1, 2, 2)/3 by 1 rad, then a translation.
        let axis = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0];
        let (c, s) = (1f64.cos(), 1f64.sin());
        let rot = |v: [f64; 3]| {
            let d = axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2];
            let x = [
                axis[1] * v[2] - axis[2] * v[1],
                axis[2] * v[0] - axis[0] * v[2],
                axis[0] * v[1] - axis[1] * v[0],
            ];
            [0, 1, 2].map(|i| v[i] * c + x[i] * s + axis[i] * d * (1.0 - c))
        };
        // Permutation: new index of old vertex i is (i * 7 + 3) mod n (7 is coprime to 642).
        let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
        let mut q = vec![0.0; 3 * n];
        for i in 0..n {
            let r = rot([p[3 * i], p[3 * i + 1], p[3 * i + 2]]);
            for a in 0..3 {
                q[3 * perm[i] + a] = r[a] + [3.0, -1.0, 0.5][a];
            }
        }
        let tq: Vec<u32> = t.iter().map(|&v| perm[v as usize] as u32).collect();
        let (ma, da) = bumpy();
        let da = da.first(100);
        let mb = mesh((q, tq));
        let db = Dense::new(&mb, 100);
        let params = SihksParams::default();
        let (fa, fb) = (sihks_rows(&da, &params), sihks_rows(&db, &params));
        let nf = params.frequencies;
        let scale = max_abs(&fa);
        let mut worst = 0.0f64;
        for wa in 0..n {
            let input = ma.to_input()[wa] as usize;
            let wb = mb.working_index(perm[input]).unwrap() as usize;
            for f in 0..nf {
                worst = worst.max((fa[wa * nf + f] - fb[wb * nf + f]).abs());
            }
        }
        // Rounding in two dense solves of differently ordered matrices (measured 2e-14).
        assert!(
            worst < 1e-10 * scale,
            "relative difference {}",
            worst / scale
        );
    }

    #[test]
    fn rows_are_independent_and_deterministic() {
        // Permuting the eigenvector rows permutes the output rows bit for bit, and the
        // result does not depend on the number of threads.
        let d = bumpy().1.first(50);
        let (n, k) = (d.n, 50);
        let perm: Vec<usize> = (0..n).map(|i| (i * 5 + 11) % n).collect();
        let mut rows = vec![0.0; n * k];
        for i in 0..n {
            rows[perm[i] * k..][..k].copy_from_slice(&d.evecs[i * k..][..k]);
        }
        let permuted = EigenpairsRef {
            eigenvalues: &d.evals,
            eigenvectors: &rows,
            n,
        };
        for derivative in [
            SihksDerivative::Analytic,
            SihksDerivative::ForwardDifference,
        ] {
            let p = SihksParams {
                derivative,
                ..Default::default()
            };
            let run = |threads: usize, pairs: EigenpairsRef| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| sihks(pairs, d.area, &p).unwrap())
            };
            let one = run(1, d.pairs());
            assert_eq!(one, run(3, d.pairs()));
            let other = run(2, permuted);
            for i in 0..n {
                assert_eq!(one[i * 6..][..6], other[perm[i] * 6..][..6]);
            }
        }
        let h1 = hks(d.pairs(), &[0.5, 5.0]).unwrap();
        let h2 = hks(permuted, &[0.5, 5.0]).unwrap();
        for i in 0..n {
            assert_eq!(h1[i * 2..][..2], h2[perm[i] * 2..][..2]);
        }
    }

    fn tables(d: &Dense, params: &SihksParams) -> SihksTables {
        let grid = tau_grid(params).unwrap();
        let scale = d.area / params.reference_area.unwrap();
        let spec = check_pairs(&d.pairs()).unwrap();
        let lambda = spec.lambda.iter().map(|l| l * scale).collect();
        SihksTables::new(lambda, grid, params.derivative).unwrap()
    }

    #[test]
    fn forward_difference_converges_to_the_analytic_derivative() {
        let d = bumpy().1.first(100);
        let k = 100;
        let x = 17;
        let w: Vec<f64> = d.evecs[x * k..][..k].iter().map(|p| p * p).collect();
        // Signal level: the forward difference is the derivative at the midpoint to
        // O(step^2): measured 7.5e-4, 1.9e-4, 4.8e-5 of the peak at steps 0.2, 0.1, 0.05.
        let mut errs = Vec::new();
        for step in [0.2, 0.1, 0.05] {
            let base = SihksParams {
                tau_step: step,
                ..Default::default()
            };
            let fd = tables(
                &d,
                &SihksParams {
                    derivative: SihksDerivative::ForwardDifference,
                    ..base.clone()
                },
            );
            let mid = SihksParams {
                tau_start: base.tau_start + step / 2.0,
                tau_end: base.tau_end - step / 2.0,
                ..base.clone()
            };
            let an = tables(&d, &mid);
            let mut s_fd = vec![0.0; fd.signal_len()];
            let mut s_an = vec![0.0; an.signal_len()];
            let mut scratch = vec![0.0; fd.grid.t.len()];
            fd.vertex_signal(&w, &mut s_fd, &mut scratch);
            an.vertex_signal(&w, &mut s_an, &mut scratch);
            assert_eq!(s_fd.len(), s_an.len());
            errs.push(max_abs_diff(&s_fd, &s_an) / max_abs(&s_an));
        }
        assert!(errs[0] < 2e-3, "{errs:?}");
        assert!(
            errs[1] < errs[0] / 3.0 && errs[2] < errs[1] / 3.0,
            "{errs:?}"
        );

        // Descriptor level: step * |DFT| of both approximates the same Fourier integral
        // over the window, to O(step) (their lengths differ by one sample): measured
        // 1.1% of the largest value at the default step 0.2, 0.28% at 0.05, 0.07% at 0.0125.
        let mut errs = Vec::new();
        for step in [0.2, 0.05, 0.0125] {
            let an = SihksParams {
                tau_step: step,
                ..Default::default()
            };
            let fd = SihksParams {
                derivative: SihksDerivative::ForwardDifference,
                ..an.clone()
            };
            let (fa, ff) = (sihks_rows(&d, &an), sihks_rows(&d, &fd));
            errs.push(max_abs_diff(&fa, &ff) / max_abs(&fa));
        }
        assert!(errs[0] < 0.02 && errs[2] < 2e-3, "{errs:?}");
        assert!(
            errs[1] < errs[0] / 3.0 && errs[2] < errs[1] / 3.0,
            "{errs:?}"
        );
    }

    #[test]
    fn signal_survives_a_missing_constant_mode() {
        // Eigenvalues 1 and 2, vertex 0 only in the first mode's nodal set: h = e^{-2t}
        // exactly, so d log h / d tau = -2 t ln(alpha); at t = 2^20 the shifted sum
        // e^{-(2-1)t} underflows and the per-vertex log-sum-exp takes over.
        let evals = [1.0, 2.0];
        let evecs = [0.0, 1.0, 1.0, 0.5];
        let pairs = EigenpairsRef {
            eigenvalues: &evals,
            eigenvectors: &evecs,
            n: 2,
        };
        let params = SihksParams {
            reference_area: None,
            keep_dc: true,
            ..Default::default()
        };
        let grid = tau_grid(&params).unwrap();
        let expected: Vec<f64> = grid.t.iter().map(|t| -2.0 * t * 2f64.ln()).collect();
        for derivative in [
            SihksDerivative::Analytic,
            SihksDerivative::ForwardDifference,
        ] {
            let tab =
                SihksTables::new(evals.to_vec(), tau_grid(&params).unwrap(), derivative).unwrap();
            let mut s = vec![0.0; tab.signal_len()];
            let mut scratch = vec![0.0; grid.t.len()];
            tab.vertex_signal(&[0.0, 1.0], &mut s, &mut scratch);
            for (j, v) in s.iter().enumerate() {
                let want = match derivative {
                    SihksDerivative::Analytic => expected[j],
                    // (log h(j+1) - log h(j)) / step = -2 (t_{j+1} - t_j) / step
                    SihksDerivative::ForwardDifference => {
                        -2.0 * (grid.t[j + 1] - grid.t[j]) / params.tau_step
                    }
                };
                assert!(
                    (v / want - 1.0).abs() < 1e-9,
                    "{derivative:?} j {j}: {v} vs {want}"
                );
            }
            let out = sihks(
                pairs,
                1.0,
                &SihksParams {
                    derivative,
                    ..params.clone()
                },
            )
            .unwrap();
            assert!(out.iter().all(|v| v.is_finite()));
        }
        // A vertex where every phi_k is 0: h = 0, the signal 0, no NaN.
        let zeros = [0.0; 4];
        let pairs = EigenpairsRef {
            eigenvalues: &[0.0, 1.0],
            eigenvectors: &zeros,
            n: 2,
        };
        for derivative in [
            SihksDerivative::Analytic,
            SihksDerivative::ForwardDifference,
        ] {
            let p = SihksParams {
                derivative,
                ..Default::default()
            };
            assert_eq!(sihks(pairs, 1.0, &p).unwrap(), vec![0.0; 12]);
        }
        assert_eq!(hks(pairs, &[1.0]).unwrap(), vec![0.0; 2]);
    }

    #[test]
    fn wks_integrates_to_one_and_scales_as_one_over_area() {
        // sum_x M_x WKS(x, e) = sum_k c_k(e) / sum_k c_k(e) = 1 for every energy, and a
        // scale by s shifts log lambda and the energies alike: WKS scales by 1/s^2.
        let (da, db) = (bumpy().1.first(100), bumpy_times_ten());
        let e = 100;
        let (wa, wb) = (wks(da.pairs(), e).unwrap(), wks(db.pairs(), e).unwrap());
        for j in 0..e {
            let integral: f64 = (0..da.n).map(|x| da.mass[x] * wa[x * e + j]).sum();
            assert!((integral - 1.0).abs() < 1e-10, "energy {j}: {integral}");
        }
        assert!(wa.iter().all(|&v| v >= 0.0));
        let wb100: Vec<f64> = wb.iter().map(|v| v * 100.0).collect();
        assert!(max_abs_diff(&wa, &wb100) < 1e-7 * max_abs(&wa));
        // Many energies: sigma shrinks, the weights of an energy between two distant
        // eigenvalues would all underflow without the shift.
        let w = wks(da.pairs(), 5000).unwrap();
        assert!(w.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn bad_arguments_are_invalid_argument_errors() {
        let evals = [0.0, 1.0, 2.0];
        let evecs = [0.5; 6];
        let ok = EigenpairsRef {
            eigenvalues: &evals,
            eigenvectors: &evecs,
            n: 2,
        };
        let is_invalid = |r: Result<Vec<f64>>| matches!(r, Err(Error::InvalidArgument(_)));
        let d = SihksParams::default();
        assert!(sihks(ok, 1.0, &d).is_ok());
        assert!(hks(ok, &[1.0]).is_ok());
        assert!(wks(ok, 10).is_ok());

        let bad_params = [
            SihksParams {
                alpha: 1.0,
                ..d.clone()
            },
            SihksParams {
                alpha: 0.5,
                ..d.clone()
            },
            SihksParams {
                alpha: f64::NAN,
                ..d.clone()
            },
            SihksParams {
                alpha: f64::INFINITY,
                ..d.clone()
            },
            SihksParams {
                tau_step: 0.0,
                ..d.clone()
            },
            SihksParams {
                tau_step: -0.2,
                ..d.clone()
            },
            SihksParams {
                tau_step: f64::NAN,
                ..d.clone()
            },
            SihksParams {
                tau_step: 1e-9,
                ..d.clone()
            }, // 1.9e10 samples
            SihksParams {
                tau_step: 30.0,
                ..d.clone()
            }, // one sample
            SihksParams {
                tau_end: 1.0,
                ..d.clone()
            },
            SihksParams {
                tau_end: 0.0,
                ..d.clone()
            },
            SihksParams {
                tau_start: f64::NEG_INFINITY,
                ..d.clone()
            },
            SihksParams {
                tau_end: f64::NAN,
                ..d.clone()
            },
            SihksParams {
                tau_end: 2000.0,
                tau_step: 1.0,
                ..d.clone()
            }, // 2^2000
            SihksParams {
                tau_start: -2000.0,
                tau_step: 1.0,
                ..d.clone()
            }, // 2^-2000
            SihksParams {
                frequencies: 0,
                ..d.clone()
            },
            SihksParams {
                frequencies: 49,
                ..d.clone()
            }, // 96 samples
            SihksParams {
                reference_area: Some(0.0),
                ..d.clone()
            },
            SihksParams {
                reference_area: Some(-1.0),
                ..d.clone()
            },
            SihksParams {
                reference_area: Some(f64::NAN),
                ..d.clone()
            },
            SihksParams {
                reference_area: Some(f64::INFINITY),
                ..d.clone()
            },
        ];
        for p in &bad_params {
            assert!(is_invalid(sihks(ok, 1.0, p)), "{p:?}");
        }
        assert!(sihks(
            ok,
            1.0,
            &SihksParams {
                frequencies: 48,
                ..d.clone()
            }
        )
        .is_ok());
        for area in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(is_invalid(sihks(ok, area, &d)), "mesh_area {area}");
        }
        for times in [
            &[][..],
            &[0.0],
            &[-1.0],
            &[f64::NAN],
            &[f64::INFINITY],
            &[1.0, 0.0],
        ] {
            assert!(is_invalid(hks(ok, times)), "{times:?}");
        }
        assert!(is_invalid(wks(ok, 0)));
        let one_nonzero = [0.0, 1.0, 1.0];
        let pairs = EigenpairsRef {
            eigenvalues: &one_nonzero,
            ..ok
        };
        assert!(is_invalid(wks(pairs, 10)));

        // Eigen data: sizes, k = 0, n = 0, non-finite values, negative eigenvalues.
        let short = [0.5; 5];
        let huge = [0.0, 1.0, 1e300];
        let cases: Vec<(Vec<f64>, Vec<f64>, usize)> = vec![
            (evals.to_vec(), short.to_vec(), 2),
            (evals.to_vec(), evecs.to_vec(), 3),
            (vec![], vec![], 2),
            (evals.to_vec(), vec![], 0),
            (vec![0.0, f64::NAN, 2.0], evecs.to_vec(), 2),
            (vec![0.0, 1.0, f64::INFINITY], evecs.to_vec(), 2),
            (evals.to_vec(), vec![0.5, 0.5, f64::NAN, 0.5, 0.5, 0.5], 2),
            (evals.to_vec(), vec![0.5, 0.5, 1e200, 0.5, 0.5, 0.5], 2),
            (vec![-1e-3, 1.0, 2.0], evecs.to_vec(), 2),
            (vec![0.0, -1.0, -2.0], evecs.to_vec(), 2),
        ];
        for (l, v, n) in &cases {
            let pairs = EigenpairsRef {
                eigenvalues: l,
                eigenvectors: v,
                n: *n,
            };
            assert!(is_invalid(sihks(pairs, 1.0, &d)), "{l:?} {} {n}", v.len());
            assert!(is_invalid(hks(pairs, &[1.0])), "{l:?} {} {n}", v.len());
            assert!(is_invalid(wks(pairs, 10)), "{l:?} {} {n}", v.len());
        }
        // Signal overflow: lambda 1e300 at t up to 2^20.
        let pairs = EigenpairsRef {
            eigenvalues: &huge,
            ..ok
        };
        let raw = SihksParams {
            reference_area: None,
            ..d.clone()
        };
        assert!(is_invalid(sihks(pairs, 1.0, &raw)));
        // A tiny negative eigenvalue is rounding: clipped to 0, same answer as 0.
        let tiny = [-1e-12, 1.0, 2.0];
        let pairs = EigenpairsRef {
            eigenvalues: &tiny,
            ..ok
        };
        assert_eq!(sihks(pairs, 1.0, &d).unwrap(), sihks(ok, 1.0, &d).unwrap());
        assert_eq!(hks(pairs, &[3.0]).unwrap(), hks(ok, &[3.0]).unwrap());
    }

    #[test]
    fn odd_inputs_never_panic_or_return_non_finite_values() {
        let values = [
            0.0,
            -0.0,
            1e-300,
            1e-10,
            0.3,
            1.0,
            2.0,
            7.5,
            1e10,
            1e300,
            -1.0,
            f64::NAN,
            f64::INFINITY,
        ];
        let evecs = [0.3, -0.2, 1e-160, 0.7, 0.0, 0.0];
        let mut count = 0;
        for &l1 in &values {
            for &l2 in &[0.0, 1.0, 1e8, 1e200] {
                let evals = [0.0, l1, l2];
                let pairs = EigenpairsRef {
                    eigenvalues: &evals,
                    eigenvectors: &evecs,
                    n: 2,
                };
                for &x in &values {
                    let params = [
                        SihksParams {
                            alpha: x,
                            ..Default::default()
                        },
                        SihksParams {
                            tau_start: x,
                            ..Default::default()
                        },
                        SihksParams {
                            tau_end: x,
                            ..Default::default()
                        },
                        SihksParams {
                            tau_step: x,
                            ..Default::default()
                        },
                        SihksParams {
                            reference_area: Some(x),
                            ..Default::default()
                        },
                        SihksParams {
                            reference_area: None,
                            derivative: SihksDerivative::ForwardDifference,
                            tau_start: -x,
                            ..Default::default()
                        },
                    ];
                    for p in &params {
                        for area in [1.0, x] {
                            if let Ok(v) = sihks(pairs, area, p) {
                                assert!(v.iter().all(|v| v.is_finite()), "{evals:?} {p:?}");
                                count += 1;
                            }
                        }
                    }
                    if let Ok(v) = hks(pairs, &[x, 1.0]) {
                        assert!(v.iter().all(|v| v.is_finite() && *v >= 0.0));
                    }
                    if let Ok(v) = wks(pairs, (x.abs().min(1e4)) as usize) {
                        assert!(v.iter().all(|v| v.is_finite()));
                    }
                }
            }
        }
        assert!(count > 100);
    }
}
