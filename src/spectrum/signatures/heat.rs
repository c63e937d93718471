//! The heat kernel signature (HKS, Sun, Ovsjanikov & Guibas 2009) at the caller's times.

use super::*;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;
    use crate::spectrum::signatures::testing::*;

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
}
