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

mod heat;
mod scale_invariant;
#[cfg(test)]
mod testing;
mod wave;

pub use heat::hks;
pub use scale_invariant::sihks;
pub use scale_invariant::SihksDerivative;
pub use scale_invariant::SihksParams;
pub use scale_invariant::DEFAULT_REFERENCE_AREA;
pub use scale_invariant::MAX_TAU_SAMPLES;
pub use wave::wks;

/// Eigenvalues with `|lambda| <= ZERO_EIGENVALUE_RTOL * max_k |lambda_k|` are set to exactly 0
/// (the constant mode, which a solver returns as `+-1e-13` or so); eigenvalues below
/// `-ZERO_EIGENVALUE_RTOL * max_k |lambda_k|` are rejected. (With `k = 1` the scale is
/// `|lambda_0|` itself, so a negative `lambda_0` is rejected: pass it as 0.)
pub const ZERO_EIGENVALUE_RTOL: f64 = 1e-8;

/// Below this a shifted heat sum is recomputed by the per-vertex log-sum-exp.
const TINY_SUM: f64 = 1e-290;

/// Vertices per parallel task: large enough to amortize scheduling, small enough to
/// balance 50k vertices over many cores. Fixed, so results never depend on the pool.
const ROWS_PER_TASK: usize = 256;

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

#[cfg(test)]
mod tests {
    //! Known answers on small meshes whose eigenpairs come from a dense solve of
    //! `M^-1/2 L M^-1/2` (all of them, or the first `k`), so every test checks the
    //! signatures, not an iterative eigensolver.

    use super::testing::*;
    use super::*;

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
