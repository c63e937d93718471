//! The wave kernel signature (WKS, Aubry, Schlickewei & Cremers 2011) at log-spaced
//! energies.

use super::*;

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
    use super::*;
    use crate::spectrum::signatures::testing::*;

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
}
