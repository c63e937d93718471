//! The scale-invariant heat kernel signature (SI-HKS, Bronstein & Kokkinos 2010): its
//! parameters, the log-spaced time grid, the tabulated heat factors and the DFT magnitudes
//! of the derivative of `log h` in log-time.

use super::*;

/// The most `tau` samples [`sihks`] accepts (the default grid has 96).
pub const MAX_TAU_SAMPLES: usize = 1 << 16;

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

pub(super) fn check_reference_area(reference_area: Option<f64>) -> Result<()> {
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

/// The validated `tau` grid of [`sihks`].
pub(super) struct TauGrid {
    /// `t_j = alpha^tau_j`.
    pub(super) t: Vec<f64>,
    pub(super) ln_alpha: f64,
    pub(super) step: f64,
}

pub(super) fn tau_grid(params: &SihksParams) -> Result<TauGrid> {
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
pub(super) struct SihksTables {
    /// Rescaled eigenvalues.
    pub(super) lambda: Vec<f64>,
    pub(super) lambda_min: f64,
    pub(super) k: usize,
    pub(super) grid: TauGrid,
    /// `e[j][k] = exp(-(lambda_k - lambda_min) t_j)`, `samples x k`.
    pub(super) e: Vec<f64>,
    /// `b[j][k] = lambda_k e[j][k]`, for the analytic derivative.
    pub(super) b: Vec<f64>,
    /// Row `j` of `e` is 0 from `len[j]` on (underflow at large `t`; with ascending
    /// eigenvalues it is a prefix): the dot products stop there.
    pub(super) len: Vec<usize>,
    pub(super) derivative: SihksDerivative,
}

impl SihksTables {
    pub(super) fn new(
        lambda: Vec<f64>,
        grid: TauGrid,
        derivative: SihksDerivative,
    ) -> Result<Self> {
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
    pub(super) fn signal_len(&self) -> usize {
        match self.derivative {
            SihksDerivative::Analytic => self.grid.t.len(),
            SihksDerivative::ForwardDifference => self.grid.t.len() - 1,
        }
    }

    /// The signal `d log h / d tau` of one vertex, from its weights `w_k = phi_k(x)^2`, into
    /// `s` (`signal_len()` values; `logh` is scratch of `samples` values). A vertex where
    /// every `phi_k` is 0 has `h = 0` at every time and gets the signal 0.
    pub(super) fn vertex_signal(&self, w: &[f64], s: &mut [f64], logh: &mut [f64]) {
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
pub(super) fn dft_magnitudes(
    signal: &[f64],
    first: usize,
    cos_t: &[f64],
    sin_t: &[f64],
    out: &mut [f64],
) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectrum::signatures::testing::*;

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
}
