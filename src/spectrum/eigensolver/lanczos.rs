//! The block thick-restart Lanczos iteration (Krylov–Schur form): extending the basis by
//! a block, the Rayleigh–Ritz looks on the way, the restarts.

use super::*;

/// A column whose norm falls below this fraction of its norm before the projection
/// carries nothing but rounding: the Krylov space is (numerically) invariant in that
/// direction, and the column is replaced by a fresh random one.
pub(super) const BREAKDOWN: f64 = 64.0 * f64::EPSILON;

/// Extends the orthonormal `basis` by the row-stored block `rows`: on return `rows`
/// holds orthonormal columns orthogonal to `basis`, and `rows_in = basis * coeffs +
/// rows * b`, up to the
/// dropped rounding-level parts of broken-down columns. Block classical Gram–Schmidt:
/// first against the last two blocks, then against the whole basis, each pass followed
/// by a QR of the block ([`thin_qr_rows`]), and again ("twice is enough") only where the DGKS
/// test says orthogonality may have been lost (about 1 step in 40 on SCAPE); all
/// matrix-matrix products. Broken-down columns (the invariant-subspace case that makes
/// plain Lanczos stall) are replaced by seeded random vectors. Bounded: at most 4
/// passes against the whole basis, then an error.
pub(super) fn extend_basis(
    basis: MatRef<'_, f64>,
    rows: &mut [Row],
    rng: &mut Rng,
) -> Result<(Mat<f64>, Mat<f64>)> {
    let b = LANES;
    let mut coeffs = Mat::<f64>::zeros(basis.ncols(), b);
    // In exact arithmetic the image of the newest block is orthogonal to all but the
    // last two blocks: take those (large) components out first, so the pass against the
    // whole basis removes only small ones and usually needs no repeat (below).
    let m = basis.ncols();
    let local = (2 * b).min(m);
    let before = if local < m {
        project_out_rows(
            basis.subcols(m - local, local),
            rows,
            coeffs.rb_mut().subrows_mut(m - local, local),
        )
    } else {
        row_norms(rows)
    };
    let before_global = project_out_rows(basis, rows, coeffs.as_mut());
    let after = row_norms(rows);
    // Breakdown: keep the tiny remainder's coefficients out, start a random direction.
    let mut broken = vec![false; b];
    for c in 0..b {
        let after = after[c];
        // NaN counts as broken down too.
        if after.is_nan() || after <= BREAKDOWN * before[c] || after == 0.0 {
            broken[c] = true;
        }
    }
    let any_broken = broken.iter().any(|&x| x);
    let remainder = if any_broken {
        rows.to_vec()
    } else {
        Vec::new()
    };
    if any_broken {
        for c in 0..b {
            if broken[c] {
                for row in rows.iter_mut() {
                    row[c] = rng.next();
                }
            }
        }
        let mut junk = Mat::<f64>::zeros(basis.ncols(), b);
        project_out_rows(basis, rows, junk.as_mut());
        project_out_rows(basis, rows, junk.as_mut());
    }
    let mut r = thin_qr_rows(rows);
    // w_in = basis coeffs + remainder, remainder = q r except in the broken columns,
    // whose coefficient on q is q^T remainder_c (rounding-level).
    for c in 0..b {
        if broken[c] {
            for a in 0..b {
                r[(a, c)] = rows.iter().zip(&remainder).map(|(q, w)| q[a] * w[c]).sum();
            }
        }
    }
    // Further passes restore orthogonality to `basis` lost in the first. Not needed
    // when the pass against the whole basis removed little (every column kept more
    // than 1/sqrt(2) of its norm: the Daniel–Gragg–Kaufman–Stewart test), which bounds
    // the loss of orthogonality by a small multiple of the rounding error.
    let mild = !any_broken
        && (0..b).all(|c| after[c] > std::f64::consts::FRAC_1_SQRT_2 * before_global[c]);
    for pass in 1.. {
        if mild {
            break;
        }
        let mut c2 = Mat::<f64>::zeros(basis.ncols(), b);
        project_out_rows(basis, rows, c2.as_mut());
        let r2 = thin_qr_rows(rows);
        // q_old = basis c2 + q_new r2, so w_in = basis (coeffs + c2 r) + q_new (r2 r).
        gemm(coeffs.as_mut(), Accum::Add, c2.as_ref(), r.as_ref(), 1.0);
        r = &r2 * &r;
        let worst = (0..b)
            .map(|c| r2[(c, c)].abs())
            .fold(f64::INFINITY, f64::min);
        if worst > 0.5 {
            break;
        }
        if pass >= 3 {
            return Err(Error::Numerical(
                "the Lanczos basis could not be kept orthogonal".into(),
            ));
        }
    }
    Ok((coeffs, r))
}

/// Block thick-restart Lanczos (Krylov–Schur form) for the `count` pairs of `op` with
/// the smallest `lambda` ([`Shift`]; below the spectrum, the largest `theta`): the first
/// `tight` with Ritz residuals `||op y - theta y|| <= max(floor, min(tolerance, relative
/// |theta|))`, the others (the margin, which only has to place the
/// inertia count's shift) with residuals `<= max(floor, MARGIN_TOLERANCE theta)`;
/// returns `(theta, Y, residuals)` in ascending `lambda`, `Y` the vectors of the `tight`
/// pairs only ([`Ritz::accepted`]). The relative part matters for the
/// small theta (high lambda): the pencil's residual is the operator's divided by theta.
pub(super) fn lanczos(
    op: &ShiftInvert<'_>,
    (count, tight): (usize, usize),
    (tolerance, relative, floor): (f64, f64, f64),
    options: &EigenOptions,
    seed: u64,
    (precheck, accept): (&Check<'_>, &Check<'_>),
    (mut storage, premapped): (BasisStorage, Option<&Premapped>),
) -> Result<RitzPairs> {
    // The accuracy floor is an estimate (Gershgorin bounds the condition number from
    // above, and how much of it a Ritz vector feels depends on the mesh): when the
    // pairs it lets through fail `accept` (the true residual check), the floor is
    // lowered 16 times and the iteration goes on from the same basis, at most 3 times.
    pub(super) const W: usize = LANES;
    let mut state = LookState {
        shift: op.shift,
        counts: (count, tight),
        tolerances: (tolerance, relative, floor),
        floor_cuts: 0,
        premapped,
    };
    let checks = (precheck, accept);
    let n = op.n();
    let (max_dim, keep) = (storage.max_dim, storage.keep);
    let cap = max_dim + W;
    let mut v = storage.columns.as_mut();
    assert_eq!(
        (v.nrows(), v.ncols()),
        (n, cap),
        "lanczos: basis storage of the wrong size"
    );
    let mut h = Mat::<f64>::zeros(cap, cap);
    let mut rng = Rng(seed);
    // Drawn column by column (the order of the numbers is the start vector's bits).
    let mut image = to_rows(Mat::from_fn(n, W, |_, _| rng.next()).as_ref());
    op.project(&mut image);
    let (_, _) = extend_basis(v.rb().subcols(0, 0), &mut image, &mut rng)?;
    from_rows(&image, v.rb_mut().subcols_mut(0, W));
    // Columns `active - W .. active` are the block whose image is not taken yet.
    let mut active = W;
    let mut lanes = vec![[0.0; LANES]; n];
    // Where the first fill of the basis looks at its Ritz pairs before it is full.
    let mut next_check = first_check(count, max_dim);
    for restart in 0..=options.max_restarts {
        loop {
            let p = active - W;
            // The solve is sequential: meanwhile the other thread maps the pages of the
            // block it is for (beyond the first look's columns, mapped at the start).
            let (done, mut ahead) = v.rb_mut().split_at_col_mut(active);
            let current = done.rb().subcols(p, W);
            let (applied, ()) = rayon::join(
                || op.apply(current, &mut image, &mut lanes),
                || {
                    for c in 0..W {
                        map_pages(column_slice_mut(ahead.rb_mut().col_mut(c)));
                    }
                },
            );
            applied?;
            let (coeffs, b) = extend_basis(v.rb().subcols(0, active), &mut image, &mut rng)?;
            for c in 0..W {
                for r in 0..p {
                    h[(r, p + c)] = coeffs[(r, c)];
                    h[(p + c, r)] = coeffs[(r, c)];
                }
                for r in 0..W {
                    h[(p + r, p + c)] = 0.5 * (coeffs[(p + r, c)] + coeffs[(p + c, r)]);
                    h[(active + r, p + c)] = b[(r, c)];
                    h[(p + c, active + r)] = b[(r, c)];
                }
            }
            from_rows(&image, v.rb_mut().subcols_mut(active, W));
            active += W;
            // Full when the next block would not fit (`keep` need not be a multiple of
            // the block).
            if active > max_dim {
                break;
            }
            let m = active - W;
            if restart > 0 || m < next_check {
                continue;
            }
            // An early look (first fill only): stop here when every wanted pair has
            // converged, else guess how much further to go.
            let converged = match look(h.as_ref(), v.rb().subcols(0, m), &mut state, checks)? {
                Look::Done(pairs) => return Ok(pairs),
                Look::Going(_, converged) => converged,
            };
            // The tight pairs set the pace; once they are in, the margin's rest.
            let missing = if converged < tight {
                tight - converged
            } else {
                count - converged.min(count)
            };
            next_check = m + further_columns(missing);
        }
        let m = active - W;
        let ritz = match look(h.as_ref(), v.rb().subcols(0, m), &mut state, checks)? {
            Look::Done(pairs) => return Ok(pairs),
            Look::Going(ritz, _) => ritz,
        };
        // Thick restart: V[:, ..keep] <- V[:, ..m] U[:, ..keep], in parallel row blocks,
        // each through its own small temporary (no n x keep copy); the pending block
        // moves after them.
        let uk = ritz.u.subcols(0, keep);
        row_blocks(v.rb_mut(), ROW_BLOCK)
            .into_par_iter()
            .for_each(|vb| {
                let mut t = Mat::<f64>::zeros(vb.nrows(), keep);
                gemm(t.as_mut(), Accum::Replace, vb.rb().subcols(0, m), uk, 1.0);
                vb.subcols_mut(0, keep).copy_from(&t);
            });
        let pending = v.rb().subcols(m, W).to_owned();
        v.rb_mut().subcols_mut(keep, W).copy_from(&pending);
        h.fill(0.0);
        for j in 0..keep {
            h[(j, j)] = ritz.theta[j];
            for r in 0..W {
                h[(keep + r, j)] = ritz.coupled[(r, j)];
                h[(j, keep + r)] = ritz.coupled[(r, j)];
            }
        }
        active = keep + W;
    }
    Err(Error::Numerical(format!(
        "the eigensolver did not converge {count} eigenpairs within {} restarts",
        options.max_restarts
    )))
}

/// What [`lanczos`]'s looks share: the pair counts `(count, tight)`, the tolerances
/// `(tolerance, relative, floor)`, the floor cuts so far, and the output buffers to map
/// meanwhile.
pub(super) struct LookState<'a> {
    pub(super) shift: Shift,
    pub(super) counts: (usize, usize),
    pub(super) tolerances: (f64, f64, f64),
    pub(super) floor_cuts: usize,
    pub(super) premapped: Option<&'a Premapped>,
}

/// The outcome of a Rayleigh–Ritz look.
pub(super) enum Look {
    /// Every pair converged and the checks passed them: what [`lanczos`] returns.
    Done(RitzPairs),
    /// Not yet: the Ritz pairs and how many of them, in order, have converged.
    Going(Ritz, usize),
}

/// A Rayleigh–Ritz look at the leading `m x m` of `h` (`m` the basis' columns): done
/// when all `count` pairs have converged and the checks pass them; when they converged
/// but a check failed, the floor cut that [`lanczos`] describes.
pub(super) fn look(
    h: MatRef<'_, f64>,
    basis: MatRef<'_, f64>,
    state: &mut LookState<'_>,
    checks: (&Check<'_>, &Check<'_>),
) -> Result<Look> {
    // The dense eigen-decomposition is sequential: the other thread meanwhile maps an
    // output buffer of the accepting look.
    let (ritz, ()) = rayon::join(
        || Ritz::of(h, basis.ncols(), state.shift),
        || {
            let m = basis.ncols();
            if let Some(p) = state.premapped {
                p.map(m.saturating_mul(m).saturating_mul(m) / 16);
            }
        },
    );
    let ritz = ritz?;
    let (count, _) = state.counts;
    let converged = ritz.converged(state.counts, state.tolerances, state.shift);
    if converged >= count {
        match ritz.accepted(basis, state, checks) {
            Some(y) => {
                let pairs = (ritz.theta[..count].to_vec(), y, ritz.residuals(0..count));
                return Ok(Look::Done(pairs));
            }
            None => {
                state.tolerances.2 /= 16.0;
                state.floor_cuts += 1;
            }
        }
    }
    Ok(Look::Going(ritz, converged))
}

/// Relative Ritz residual (`||op y - theta y|| / theta`) asked of the margin pairs,
/// those beyond the `k` returned. They only place the inertia count's shift `tau` in a
/// gap, so eigenvalues good to a few parts in 10^4 do (the widest gap among the margin's
/// eigenvalues is typically a few percent), not the returned pairs' 1e-8 residuals;
/// [`inertia_confirms`] checks that their error bounds stay clear of `tau`. The margin is
/// the slowest part of the spectrum to converge, so this ends the run sooner (SCAPE
/// mesh000 392 -> 344 solves, FAUST tr_reg_000 400 -> 352; 1e-6 gave 360 and 368, 1e-3
/// no fewer than 1e-4).
pub(super) const MARGIN_TOLERANCE: f64 = 1e-4;

/// `(theta, Y, residuals)` of [`lanczos`]: all `count` values and residuals, the
/// vectors of the first `tight`.
pub(super) type RitzPairs = (Vec<f64>, Columns, Vec<f64>);

/// A check of Ritz pairs `(theta, Y, residuals)` before [`lanczos`] returns them.
pub(super) type Check<'a> = dyn Fn(&[f64], MatRef<'_, f64>, &[f64]) -> bool + 'a;
