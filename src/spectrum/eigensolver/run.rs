//! The shift-invert solve proper: the main block Lanczos run, the completeness search
//! on the deflated operator where the inertia count cannot confirm, the accepted pairs.

use super::*;

/// The shift-invert block Lanczos solve proper: the main run, the completeness search,
/// the checks.
pub(super) fn lanczos_pairs(
    l: &SparseColMat<usize, f64>,
    mass: &[f64],
    k: usize,
    options: &EigenOptions,
    tracker: &Tracker<'_>,
    (analysis, factor, sqrt_mass, shift): (&Analysis, &Factor, &[f64], Shift),
    (storage, spent): (BasisStorage, &AtomicUsize),
) -> Result<Eigenpairs> {
    let n = mass.len();
    let sigma = shift.sigma;
    let scaled: Vec<f64> = sqrt_mass.iter().map(|m| m * shift.scale.sqrt()).collect();
    let scaled = &scaled[..];
    let wanted = (k + options.margin.max(k / 5)).min(n);
    let main_meter = SolveMeter {
        tracker,
        count: spent,
        start: 0.05,
        span: 0.8,
        expected: if shift.interior() {
            EXPECTED_SOLVES_PER_PAIR_INSIDE
        } else {
            EXPECTED_SOLVES_PER_PAIR
        } * wanted as f64,
    };
    let op = ShiftInvert {
        shift,
        analysis,
        factor,
        scaled_sqrt_mass: scaled,
        deflate: None,
        meter: &main_meter,
    };

    // Lanczos's tolerance is absolute; the wanted theta are about 1 / (4 pi k) of the top
    // (Weyl's law, lambda_k ~ 4 pi k / area), so ask that much tighter, with a factor 2;
    // but never below what the operator can resolve: applying it is accurate to about
    // eps * cond(L - sigma M), and asking for more makes Lanczos restart forever.
    //
    // Inside the spectrum the wanted |theta| are about 1 and more, so the relative
    // tolerance alone serves; the operator's norm is c / delta and its condition
    // number's (lambda_max - sigma) / delta, delta the distance from sigma to the
    // nearest eigenvalue, unknown beforehand: taken as a quarter of Weyl's mean spacing
    // (4 pi / area).
    let lambda_max = lambda_max_bound(l, mass);
    let (floor, main_tol) = if shift.interior() {
        let area: f64 = mass.iter().sum();
        let delta = std::f64::consts::PI / area;
        let floor = f64::EPSILON * (lambda_max - sigma) / delta * (shift.scale / delta) / 16.0;
        (floor, f64::INFINITY)
    } else {
        let floor = f64::EPSILON * (lambda_max - sigma) / -sigma / 16.0;
        let tol = options.tolerance / (8.0 * std::f64::consts::PI * wanted as f64 + 1.0);
        (floor, tol.max(floor))
    };
    // The accepted pairs in the pencil's terms: (theta, lambda, phi, worst residual).
    let checked: RefCell<Option<CheckedPairs>> = RefCell::new(None);
    let premapped = Premapped::new(n, k, k);
    // The inertia count's verdict on the accepted pairs (all `wanted` theta, verdict).
    let verdict: RefCell<Option<(Vec<f64>, bool)>> = RefCell::new(None);
    let confirm = |theta: &[f64], residuals: &[f64]| {
        let lambda: Vec<f64> = theta.iter().map(|&t| shift.lambda(t)).collect();
        // The bound is one number for all pairs (the norm of all the residuals together),
        // so the order of `theta` and the test seam's dropped pair do not matter to it.
        let errors = ritz_errors(theta, residuals, shift.scale);
        inertia_confirms(analysis, l, mass, (&lambda, &errors), k)
    };
    let (mut theta, y, residuals) = lanczos(
        &op,
        (wanted, k),
        (main_tol, options.tolerance / 8.0, floor),
        options,
        options.seed,
        (
            &|theta, y, _| {
                let out = crate::linalg::pages::zeroed_huge(n * theta.len());
                let (lambda, phi) =
                    to_pencil(theta, y, theta.len(), sqrt_mass, |t| shift.lambda(t), out);
                check_residuals(l, mass, &lambda, &phi, options.max_residual).is_ok()
            },
            &|theta, y, residuals| {
                // A pair the test seam drops was never seen here either, as in a real skip.
                #[cfg(test)]
                let seen = testing::seam::dropped(theta, y);
                #[cfg(test)]
                let (theta, y) = match &seen {
                    Some((t, m)) => (&t[..], m.as_ref()),
                    None => (theta, y),
                };
                // The pencil residuals of the k pairs the caller gets, as `finish` checks them
                // (kept, so that `finish` need not redo them when nothing changes after),
                // and meanwhile, on another thread, the inertia count (its factorization is
                // sequential; wasted only when the check fails).
                let ((lambda, phi, worst), confirmed) = rayon::join(
                    || {
                        let out = premapped.pencil(n * k);
                        let (lambda, phi) =
                            to_pencil(theta, y, k, sqrt_mass, |t| shift.lambda(t), out);
                        let worst = check_residuals(l, mass, &lambda, &phi, options.max_residual);
                        (lambda, phi, worst)
                    },
                    || confirm(theta, residuals),
                );
                *verdict.borrow_mut() = Some((theta.to_vec(), confirmed));
                match worst {
                    Ok(worst) => {
                        *checked.borrow_mut() = Some((theta[..k].to_vec(), lambda, phi, worst));
                        true
                    }
                    Err(_) => false,
                }
            },
        ),
        (storage, Some(&premapped)),
    )?;
    if theta.len() < k {
        return Err(Error::Numerical(format!(
            "the eigensolver converged {} of the {k} eigenpairs asked for within {} restarts",
            theta.len(),
            options.max_restarts
        )));
    }
    #[cfg(test)]
    let y = testing::seam::drop_pair(&mut theta, y);

    // Completeness: an inertia count confirms it in one factorization; where it cannot,
    // look for what the first run skipped, in the deflated operator.
    let confirmed = match verdict.take() {
        Some((seen, confirmed)) if seen == theta => confirmed,
        _ => confirm(&theta, &residuals),
    };
    if !confirmed && shift.interior() {
        // The deflated search below compares theta with the k-th as below the
        // spectrum; the caller hands over to that run instead.
        return Err(Error::Numerical(
            "the count did not confirm the pairs of the interior shift".into(),
        ));
    }
    // The margin's values (they have no vectors) beyond the pairs with vectors.
    let margin = theta.split_off(y.ncols().min(theta.len()));
    let kth = |theta: &[f64]| theta.iter().chain(&margin).nth(k - 1).copied();
    let mut recovered = 0;
    let probe_count = AtomicUsize::new(0);
    let probe_meter = SolveMeter {
        tracker,
        count: &probe_count,
        start: 0.85,
        span: 0.1,
        expected: 100.0,
    };
    // The rare path (the count disagreed): the vectors as a matrix that can grow.
    let mut deflated: Option<Mat<f64>> = None;
    if !confirmed && theta.len() < n {
        let mut ym = y.as_ref().to_owned();
        for round in 1..=3u64 {
            let probe = ShiftInvert {
                shift,
                analysis,
                factor,
                scaled_sqrt_mass: scaled,
                deflate: Some(ym.as_ref()),
                meter: &probe_meter,
            };
            let extra = 8.min(n - theta.len());
            // The deflated operator's top is about theta_k, not 1: scale the tolerance.
            let Some(kth) = kth(&theta) else { break };
            let tol = (options.tolerance * kth).max(floor);
            let (t2, y2, _) = lanczos(
                &probe,
                (extra, extra),
                (tol, options.tolerance, floor),
                options,
                options.seed ^ (0x5eed * round),
                // Only a missed pair matters here, and `finish` checks it.
                (&|_, _, _| true, &|_, _, _| true),
                (BasisStorage::new(extra, n)?, None),
            )?;
            let missed: Vec<usize> = (0..t2.len())
                .filter(|&i| t2[i] > kth * (1.0 + 1e-9))
                .collect();
            if missed.is_empty() {
                break;
            }
            recovered += missed.len();
            let mut merged = Mat::<f64>::zeros(n, ym.ncols() + missed.len());
            merged.subcols_mut(0, ym.ncols()).copy_from(&ym);
            for (c, &i) in missed.iter().enumerate() {
                merged.col_mut(ym.ncols() + c).copy_from(y2.as_ref().col(i));
                theta.push(t2[i]);
            }
            ym = merged;
            sort_descending(&mut theta, &mut ym);
        }
        deflated = Some(ym);
    }
    let y = match &deflated {
        Some(ym) => ym.as_ref(),
        None => y.as_ref(),
    };

    if theta.len() < k {
        return Err(Error::Numerical(format!(
            "the eigensolver lost {} of the {k} eigenpairs and could not recover them",
            k - theta.len()
        )));
    }
    let solves =
        main_meter.count.load(Ordering::Relaxed) + probe_meter.count.load(Ordering::Relaxed);
    let completeness = if confirmed {
        Completeness::InertiaCount
    } else {
        Completeness::DeflatedSearch
    };
    // Where the first k pairs are still the ones the main run's check accepted (a pair
    // recovered below them changes them), their pencil form and residuals are there.
    let accepted = checked
        .into_inner()
        .filter(|(accepted, ..)| accepted[..] == theta[..k])
        .map(|(_, lambda, phi, worst)| (lambda, phi, worst));
    finish(
        l,
        mass,
        k,
        options,
        &theta,
        y,
        (|t| shift.lambda(t), Some(shift.sigma)),
        (recovered, solves, completeness),
        accepted,
    )
}
