//! Dense refinement of a sparse correspondence by ZoomOut (Melzi et al., "ZoomOut:
//! spectral upsampling for efficient shape correspondence", SIGGRAPH Asia 2019).
//!
//! A map `T: A -> B` pulls functions back, `f -> f o T`; in the shapes' Laplace–Beltrami
//! bases (the first `k` eigenvectors, `M`-orthonormal) it is the `k x k` matrix `C` with
//! `Phi_A C ~ Phi_B[T]` (row `x` of `Phi_A C` is approximately the spectral embedding of
//! `T(x)`). ZoomOut alternates the two views while it raises `k`: the pointwise map from
//! `C` (each point `x` of `A` goes to the vertex `y` of `B` whose row of `Phi_B C^T` is
//! nearest to `Phi_A[x]`), then `C` one size up, fitted by least squares to that map.
//! Started at a small `k`, where a noisy or partly wrong start still fits a good `C`, it
//! ends with a smooth, near-isometric map at the full `k`: the matches' local errors go
//! (a sparse start lands wherever its feature space put it; ZoomOut's map follows the
//! shapes' intrinsic geometry).
//!
//! What it cannot do: leave the start's basin. A start that is mostly mirrored or turned
//! stays so (intrinsic bases cannot tell a left hand from a right one); the caller's
//! orientation-aware start ([`super::orient`]) is what decides that. [`refine`] can try
//! several basins instead ([`ZoomOutParams::flips`]): the start map with the signs of its
//! first non-constant columns flipped every way, ZoomOut from each, and the result whose
//! matches are orientation-consistent and least distort the local geodesic distances
//! kept (see [`local_distortion`] for why that measure).
//!
//! Cost: the iterations run on `samples` points of each shape (spread by a stride over
//! the vertex order, weighted by vertex area), so each is one `samples x samples x k`
//! product; the final map of the caller's points is against the candidates they name
//! (every vertex of `B` for [`FunctionalMap::map_points`], `B`'s points for [`refine`]).
//! About 0.15-0.25 s per start and SCAPE pair (12.5k vertices) on 2 threads; one start
//! by default ([`ZoomOutParams::flips`]).

use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Side};
use rayon::prelude::*;

use super::orient::{orientation_scores, OrientParams};
use super::{check_matches, Match, PointSet};
use crate::error::{Error, Result};

/// A shape's spectral basis as ZoomOut reads it.
#[derive(Clone, Copy, Debug)]
pub struct Basis<'a> {
    /// `n x width`, row-major: row `i` holds `phi_0(i) .. phi_{width-1}(i)`,
    /// `M`-orthonormal columns, eigenvalues ascending.
    pub eigenvectors: &'a [f64],
    /// Eigenvectors per vertex (the number of columns of `eigenvectors`).
    pub width: usize,
    /// Lumped vertex areas (`n`), the least-squares weights.
    pub mass: &'a [f64],
}

impl Basis<'_> {
    pub(crate) fn n(&self) -> usize {
        self.mass.len()
    }

    pub(crate) fn validate(&self, what: &str, k: usize) -> Result<()> {
        let n = self.n();
        if n == 0 || self.width == 0 || self.eigenvectors.len() != n * self.width {
            return Err(Error::InvalidArgument(format!(
                "{what}: {} eigenvector values for {n} vertices and {} eigenvectors",
                self.eigenvectors.len(),
                self.width
            )));
        }
        if self.width < k {
            return Err(Error::InvalidArgument(format!(
                "{what}: ZoomOut up to k = {k} needs that many eigenvectors, the basis has {}",
                self.width
            )));
        }
        if let Some(x) = self.mass.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            return Err(Error::InvalidArgument(format!(
                "{what}: vertex area {x} is not finite and positive"
            )));
        }
        if self.eigenvectors.iter().any(|x| !x.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "{what}: an eigenvector value is not finite"
            )));
        }
        Ok(())
    }

    /// The first `k` columns of rows `rows`, packed `rows.len() x k`.
    pub(crate) fn rows(&self, rows: &[u32], k: usize) -> Mat<f64> {
        Mat::from_fn(rows.len(), k, |i, j| {
            self.eigenvectors[rows[i] as usize * self.width + j]
        })
    }
}

/// What [`zoomout`] does. Defaults: `k` from 6 to 40 one function at a time, 1000
/// points per shape (chosen with `examples/match_study.rs` on 40 SCAPE test pairs:
/// steps of 2 lost 5 points of strict accuracy, 2000 points or `k` up to 60 gained
/// nothing), one start (`flips = 0`: 8 starts, `flips = 3`, gain 0.6-5.5 points within
/// 0.08 D on SCAPE, but lose up to 1.7 from raw matches (LGA-BoF), and about 10 points
/// on TOSCA, at 8 times the cost: README, "ZoomOut").
#[derive(Clone, Debug, PartialEq)]
pub struct ZoomOutParams {
    /// The basis size of the fit to the start (the seeds): small enough that a partly
    /// wrong start still gives the right coarse map.
    pub k_start: usize,
    /// The final basis size (at most the bases' width).
    pub k_end: usize,
    /// Basis functions added per iteration.
    pub step: usize,
    /// Points per shape in the iterations (all vertices when the mesh has fewer).
    pub samples: usize,
    /// [`refine`] only: `0` grows the one start map. `f >= 1` grows `2^f` starts, the
    /// start map with the signs of its columns `1..=f` flipped every way, and keeps,
    /// among the results whose matches keep the orientation on the whole (a positive
    /// mean orientation score, [`super::orient::orientation_scores`] with
    /// [`OrientParams::default`]; among all results when none does), the one with the
    /// least [`local_distortion`], the unflipped start's unless another's is lower by
    /// more than [`REPLACE_MARGIN`]. At most [`MAX_FLIPS`] and below `k_start`; needs
    /// both point sets' geometry (distances, positions and normals). Costs `2^f`
    /// ZoomOuts.
    pub flips: usize,
}

/// The most sign flips [`ZoomOutParams::flips`] takes (64 ZoomOuts).
pub const MAX_FLIPS: usize = 6;

/// Point pairs closer than this (fraction of the first shape's diameter) enter
/// [`local_distortion`].
pub const LOCAL_DISTORTION_RADIUS: f64 = 0.15;

/// With several starts, another start's result replaces the unflipped start's only when
/// its [`local_distortion`] is lower by more than this fraction. On the SCAPE study
/// pairs (README, "ZoomOut") margins of 0 to 0.15 pick equally well, 0.2 loses 1.5
/// points; the C++ test's coarse tube needs one above 0.007.
pub const REPLACE_MARGIN: f64 = 0.15;

impl Default for ZoomOutParams {
    fn default() -> Self {
        ZoomOutParams {
            k_start: 6,
            k_end: 40,
            step: 1,
            samples: 1000,
            flips: 0,
        }
    }
}

impl ZoomOutParams {
    /// Checks every parameter's range; an out-of-range one gives `Error::InvalidArgument`.
    pub fn validate(&self) -> Result<()> {
        if self.k_start == 0 || self.k_end < self.k_start {
            return Err(Error::InvalidArgument(format!(
                "ZoomOut k from {} to {}: need 1 <= k_start <= k_end",
                self.k_start, self.k_end
            )));
        }
        if self.step == 0 {
            return Err(Error::InvalidArgument(
                "ZoomOut step must be at least 1".into(),
            ));
        }
        if self.samples == 0 {
            return Err(Error::InvalidArgument(
                "ZoomOut samples must be at least 1".into(),
            ));
        }
        if self.flips > MAX_FLIPS || (self.flips > 0 && self.flips >= self.k_start) {
            return Err(Error::InvalidArgument(format!(
                "ZoomOut flips {}: at most {MAX_FLIPS}, and below k_start ({}): the start \
                 map's columns 1..=flips are flipped",
                self.flips, self.k_start
            )));
        }
        Ok(())
    }
}

/// The result of [`zoomout`]: the functional map at the final size.
#[derive(Clone, Debug, PartialEq)]
pub struct FunctionalMap {
    /// Size of the functional map (the basis size it ends at).
    pub k: usize,
    /// `k x k`, row-major, with `Phi_A C ~ Phi_B[T]`.
    pub c: Vec<f64>,
}

/// Rows of the query block per product (fixed, so results do not depend on threads).
const QUERY_BLOCK: usize = 64;

/// For each row of `queries` (`q x k`), the index of the nearest row of `targets`
/// (`t x k`), ties to the lower index, with the squared distances to the nearest and the
/// second nearest (infinite when there is one target).
pub(crate) fn nearest_rows(
    queries: MatRef<'_, f64>,
    targets: MatRef<'_, f64>,
) -> Vec<(u32, f64, f64)> {
    let (q, t) = (queries.nrows(), targets.nrows());
    let norms = |m: MatRef<'_, f64>| -> Vec<f64> {
        (0..m.nrows())
            .map(|j| (0..m.ncols()).map(|c| m[(j, c)].powi(2)).sum())
            .collect()
    };
    let target_norms = norms(targets);
    let query_norms = norms(queries);
    let blocks: Vec<usize> = (0..q).step_by(QUERY_BLOCK).collect();
    blocks
        .par_iter()
        .flat_map_iter(|&r0| {
            let r = QUERY_BLOCK.min(q - r0);
            let mut g = Mat::<f64>::zeros(r, t);
            crate::linalg::gemm(
                g.as_mut(),
                Accum::Replace,
                queries.subrows(r0, r),
                targets.transpose(),
                1.0,
            );
            let (target_norms, query_norms) = (&target_norms, &query_norms);
            (0..r)
                .map(move |i| {
                    let (mut best, mut second) = ((f64::INFINITY, 0u32), f64::INFINITY);
                    for (j, &nj) in target_norms.iter().enumerate() {
                        let d = nj - 2.0 * g[(i, j)];
                        if d < best.0 {
                            second = best.0;
                            best = (d, j as u32);
                        } else if d < second {
                            second = d;
                        }
                    }
                    let qn = query_norms[r0 + i];
                    (best.1, (best.0 + qn).max(0.0), (second + qn).max(0.0))
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// `C` (`k x k`) minimizing `sum_p w_p |Phi_A[p] C - Phi_B[t_p]|^2`. A ridge of `1e-9` of
/// the Gram's mean diagonal keeps it solvable when the points cannot tell two functions
/// apart.
pub(crate) fn fit(
    a: &Basis,
    b: &Basis,
    points: &[u32],
    targets: &[u32],
    weights: &[f64],
    k: usize,
) -> Result<Mat<f64>> {
    let pa = a.rows(points, k);
    let pb = b.rows(targets, k);
    let wa = Mat::from_fn(points.len(), k, |i, j| weights[i] * pa[(i, j)]);
    // (W Phi_A)^T x, for the normal equations' two sides.
    let weighted_transpose_times = |x: MatRef<'_, f64>| {
        let mut out = Mat::<f64>::zeros(k, k);
        crate::linalg::gemm(out.as_mut(), Accum::Replace, wa.transpose(), x, 1.0);
        out
    };
    let mut gram = weighted_transpose_times(pa.as_ref());
    let ridge = 1e-9 * (0..k).map(|i| gram[(i, i)]).sum::<f64>() / k as f64;
    for i in 0..k {
        gram[(i, i)] += ridge.max(f64::MIN_POSITIVE);
    }
    let rhs = weighted_transpose_times(pb.as_ref());
    let llt = gram.llt(Side::Lower).map_err(|_| {
        Error::Numerical("ZoomOut: the least-squares Gram matrix is not positive definite".into())
    })?;
    Ok(llt.solve(rhs))
}

/// `count` vertices of an `n`-vertex mesh spread by a stride (all when `count >= n`).
pub(crate) fn stride_points(n: usize, count: usize) -> Vec<u32> {
    if count >= n {
        return (0..n as u32).collect();
    }
    (0..count).map(|i| (i * n / count) as u32).collect()
}

/// Refines the correspondence `seeds` (vertex of `A`, vertex of `B`) into a functional
/// map of size `params.k_end`. Deterministic whatever the thread count.
pub fn zoomout(
    a: &Basis,
    b: &Basis,
    seeds: &[(u32, u32)],
    params: &ZoomOutParams,
) -> Result<FunctionalMap> {
    params.validate()?;
    a.validate("first shape", params.k_end)?;
    b.validate("second shape", params.k_end)?;
    let start = fit_seeds(a, b, seeds, params.k_start)?;
    Ok(FunctionalMap::from_mat(&grow(a, b, start, params)?))
}

/// ZoomOut from the functional map `start` (of any size up to `params.k_end`).
pub fn zoomout_from(
    a: &Basis,
    b: &Basis,
    start: &FunctionalMap,
    params: &ZoomOutParams,
) -> Result<FunctionalMap> {
    params.validate()?;
    a.validate("first shape", params.k_end)?;
    b.validate("second shape", params.k_end)?;
    let k = start.k;
    if k == 0 || k > params.k_end || start.c.len() != k * k {
        return Err(Error::InvalidArgument(format!(
            "a start map of size {k} ({} values) for ZoomOut up to {}",
            start.c.len(),
            params.k_end
        )));
    }
    let c = Mat::from_fn(k, k, |i, j| start.c[i * k + j]);
    Ok(FunctionalMap::from_mat(&grow(a, b, c, params)?))
}

/// The least-squares map of size `k` of `seeds` (checked against the shapes), each seed
/// weighted by its vertex area on `A`. The bases must be valid to `k`.
fn fit_seeds(a: &Basis, b: &Basis, seeds: &[(u32, u32)], k: usize) -> Result<Mat<f64>> {
    if seeds.is_empty() {
        return Err(Error::InvalidArgument(
            "ZoomOut needs at least one seed match".into(),
        ));
    }
    if let Some(&(x, y)) = seeds
        .iter()
        .find(|&&(x, y)| x as usize >= a.n() || y as usize >= b.n())
    {
        return Err(Error::InvalidArgument(format!(
            "seed match {x} -> {y} is out of range (the shapes have {} and {} vertices)",
            a.n(),
            b.n()
        )));
    }
    let (sa, sb): (Vec<u32>, Vec<u32>) = seeds.iter().copied().unzip();
    let weights: Vec<f64> = sa.iter().map(|&x| a.mass[x as usize]).collect();
    fit(a, b, &sa, &sb, &weights, k)
}

/// ZoomOut's rounds from `c` up to `params.k_end` (parameters and bases already
/// checked).
fn grow(a: &Basis, b: &Basis, mut c: Mat<f64>, params: &ZoomOutParams) -> Result<Mat<f64>> {
    let mut k = c.nrows();
    let points = stride_points(a.n(), params.samples);
    let weights: Vec<f64> = points.iter().map(|&p| a.mass[p as usize]).collect();
    let candidates = stride_points(b.n(), params.samples);
    while k < params.k_end {
        let targets = map_on(a, b, &c, &points, &candidates);
        k = (k + params.step).min(params.k_end);
        c = fit(a, b, &points, &targets, &weights, k)?;
    }
    Ok(c)
}

/// The images of `points` of `A` among `candidates` of `B` by the functional map `c`:
/// the candidate `y` whose `Phi_B[y] C^T` is nearest to `Phi_A[x]`, as an index into
/// `candidates`, with the squared distances to it and to the second nearest. (Pushing
/// `B`'s embedding through `C^T`, rather than `A`'s through `C`, is what makes the
/// iterations converge: seeded by the ground truth at `k = 6`, the other form ended at
/// 84% within 0.08 D on 40 SCAPE pairs, this one at 94-96%; pyFM's `FM_to_p2p` does the
/// same.)
fn nearest_under(
    a: &Basis,
    b: &Basis,
    c: &Mat<f64>,
    points: &[u32],
    candidates: &[u32],
) -> Vec<(u32, f64, f64)> {
    let k = c.nrows();
    let queries = a.rows(points, k);
    let pb = b.rows(candidates, k);
    let mut targets = Mat::<f64>::zeros(candidates.len(), k);
    crate::linalg::gemm(
        targets.as_mut(),
        Accum::Replace,
        pb.as_ref(),
        c.transpose(),
        1.0,
    );
    nearest_rows(queries.as_ref(), targets.as_ref())
}

/// [`nearest_under`] as vertices of `B`.
fn map_on(a: &Basis, b: &Basis, c: &Mat<f64>, points: &[u32], candidates: &[u32]) -> Vec<u32> {
    nearest_under(a, b, c, points, candidates)
        .into_iter()
        .map(|(j, _, _)| candidates[j as usize])
        .collect()
}

impl FunctionalMap {
    pub(crate) fn from_mat(c: &Mat<f64>) -> FunctionalMap {
        let k = c.nrows();
        FunctionalMap {
            k,
            c: (0..k * k).map(|i| c[(i / k, i % k)]).collect(),
        }
    }

    /// The least-squares map of size `k` of the matches `seeds` (vertex of `A`, vertex
    /// of `B`), each weighted by its vertex area on `A`.
    pub fn fit_seeds(
        a: &Basis,
        b: &Basis,
        seeds: &[(u32, u32)],
        k: usize,
    ) -> Result<FunctionalMap> {
        a.validate("first shape", k)?;
        b.validate("second shape", k)?;
        Ok(FunctionalMap::from_mat(&fit_seeds(a, b, seeds, k)?))
    }

    /// The image on `B` (a vertex) of each of `points` of `A`, the nearest vertex of `B`
    /// in the spectral embedding.
    pub fn map_points(&self, a: &Basis, b: &Basis, points: &[u32]) -> Result<Vec<u32>> {
        let all: Vec<u32> = (0..b.n() as u32).collect();
        self.map_points_to(a, b, points, &all)
    }

    /// The image of each of `points` of `A` among `candidates` (vertices of `B`), the
    /// nearest in the spectral embedding, as an index into `candidates`.
    pub fn map_points_to(
        &self,
        a: &Basis,
        b: &Basis,
        points: &[u32],
        candidates: &[u32],
    ) -> Result<Vec<u32>> {
        Ok(self
            .nearest_candidates(a, b, points, candidates)?
            .into_iter()
            .map(|(j, _, _)| j)
            .collect())
    }

    /// [`FunctionalMap::map_points_to`] with the squared embedding distances to the
    /// nearest and the second nearest candidate.
    fn nearest_candidates(
        &self,
        a: &Basis,
        b: &Basis,
        points: &[u32],
        candidates: &[u32],
    ) -> Result<Vec<(u32, f64, f64)>> {
        a.validate("first shape", self.k)?;
        b.validate("second shape", self.k)?;
        let k = self.k;
        let c = Mat::from_fn(k, k, |i, j| self.c[i * k + j]);
        nearest_checked(a, b, &c, points, candidates)
    }
}

/// [`nearest_under`] once `points` and `candidates` are checked against the shapes
/// (the bases must be valid to the size of `c`).
fn nearest_checked(
    a: &Basis,
    b: &Basis,
    c: &Mat<f64>,
    points: &[u32],
    candidates: &[u32],
) -> Result<Vec<(u32, f64, f64)>> {
    if let Some(&p) = points.iter().find(|&&p| p as usize >= a.n()) {
        return Err(Error::InvalidArgument(format!(
            "point {p} is out of range (the first shape has {} vertices)",
            a.n()
        )));
    }
    if let Some(&p) = candidates.iter().find(|&&p| p as usize >= b.n()) {
        return Err(Error::InvalidArgument(format!(
            "candidate {p} is out of range (the second shape has {} vertices)",
            b.n()
        )));
    }
    if candidates.is_empty() {
        return Err(Error::InvalidArgument(
            "no candidate vertex on the second shape".into(),
        ));
    }
    Ok(nearest_under(a, b, c, points, candidates))
}

/// The matching refinement: ZoomOut seeded by `matches` (points of `a` to points of
/// `b`), then every point of `a` matched to the point of `b` nearest in the final
/// map's spectral embedding, with confidence `1 - d_1 / d_2` (squared embedding
/// distances to the nearest and the second nearest point of `b`). Both point sets need
/// their [`super::Surface`]. With [`ZoomOutParams::flips`], the pick among the starts'
/// results ([`refine_candidates`]).
pub fn refine(
    a: &PointSet,
    b: &PointSet,
    matches: &[Match],
    params: &ZoomOutParams,
) -> Result<Vec<Match>> {
    let mut c = refine_candidates(a, b, matches, params)?;
    Ok(c.results.swap_remove(c.pick))
}

/// What ZoomOut from several starts found: every start's result, which of them keep
/// the orientation on the whole (the pool a pick is made from), and the pick.
#[derive(Clone, Debug)]
pub struct Candidates {
    /// Per start (the start map with the signs of its columns `1..=flips` flipped as
    /// the bits of the start's index say), the final matches.
    pub results: Vec<Vec<Match>>,
    /// Per start: whether its result may be picked (a positive mean orientation score;
    /// every start when none has one).
    pub eligible: Vec<bool>,
    /// Among the eligible results the least distorted ([`local_distortion`]), the
    /// unflipped start kept unless another is more than [`REPLACE_MARGIN`] less so.
    pub pick: usize,
}

impl Candidates {
    /// One map, the only candidate and the pick.
    pub fn single(matches: Vec<Match>) -> Candidates {
        Candidates {
            results: vec![matches],
            eligible: vec![true],
            pick: 0,
        }
    }
}

/// [`refine`], returning every start's result and the pick among them (one result,
/// picked, when `flips = 0`): the candidates a collection-level pick
/// ([`super::cycle`]) chooses from.
pub fn refine_candidates(
    a: &PointSet,
    b: &PointSet,
    matches: &[Match],
    params: &ZoomOutParams,
) -> Result<Candidates> {
    let (Some(sa), Some(sb)) = (a.surface, b.surface) else {
        return Err(Error::InvalidArgument(
            "ZoomOut needs both shapes' spectral bases".into(),
        ));
    };
    for (what, s, p) in [("first", &sa, a), ("second", &sb, b)] {
        if s.vertices.len() != p.len() {
            return Err(Error::InvalidArgument(format!(
                "{what} shape: {} point vertices for {} points",
                s.vertices.len(),
                p.len()
            )));
        }
    }
    check_matches(a, b, matches)?;
    params.validate()?;
    sa.basis.validate("first shape", params.k_end)?;
    sb.basis.validate("second shape", params.k_end)?;
    if params.flips > 0 {
        for (what, p) in [("first shape", a), ("second shape", b)] {
            p.validate(what, true)
                .and_then(|_| p.validate_frames(what))
                .map_err(|e| {
                    Error::InvalidArgument(format!(
                        "ZoomOut from several starts (flips = {}) picks by the points' \
                         geometry: {e}; flips = 0 grows the one start without it",
                        params.flips
                    ))
                })?;
        }
    }
    let seeds = super::vertex_pairs(matches, sa.vertices, sb.vertices);
    let start = fit_seeds(&sa.basis, &sb.basis, &seeds, params.k_start)?;
    let grown = |start: Mat<f64>| -> Result<Vec<Match>> {
        let c = grow(&sa.basis, &sb.basis, start, params)?;
        let near = nearest_checked(&sa.basis, &sb.basis, &c, sa.vertices, sb.vertices)?;
        Ok(point_matches(near))
    };
    if params.flips == 0 {
        return Ok(Candidates::single(grown(start)?));
    }
    // Every start is grown in turn (each ZoomOut is parallel inside); the first of equal
    // scores wins, so the pick does not depend on the thread count.
    let orient = OrientParams::default();
    let mut results = Vec::with_capacity(1 << params.flips);
    for signs in 0..1usize << params.flips {
        let mut c = start.clone();
        for j in 0..params.flips {
            if signs >> j & 1 == 1 {
                for i in 0..c.nrows() {
                    c[(i, j + 1)] = -c[(i, j + 1)];
                }
            }
        }
        let m = grown(c)?;
        let consistent = orientation_scores(a, b, &m, &orient).iter().sum::<f64>() > 0.0;
        results.push((consistent, distortion_of(a, b, &m), m));
    }
    // Among the orientation-consistent results (all, when none is), the least distorted,
    // the first of equals.
    let any_consistent = results.iter().any(|r| r.0);
    let eligible: Vec<bool> = results.iter().map(|r| r.0 || !any_consistent).collect();
    let pool: Vec<usize> = (0..results.len()).filter(|&i| eligible[i]).collect();
    let mut best = pool[0];
    for &i in &pool[1..] {
        if results[i].1 < results[best].1 {
            best = i;
        }
    }
    // The unflipped start keeps its result unless another is clearly less distorted:
    // between near-equal distortions the measure is noise (on a coarse tube a turned
    // map came within 0.7% of the right one), and the caller's start is the better bet.
    if pool[0] == 0 && results[best].1 >= (1.0 - REPLACE_MARGIN) * results[0].1 {
        best = 0;
    }
    Ok(Candidates {
        results: results.into_iter().map(|r| r.2).collect(),
        eligible,
        pick: best,
    })
}

/// Matches from each point's nearest and second-nearest candidate, with confidence
/// `1 - d_1 / d_2`.
fn point_matches(near: Vec<(u32, f64, f64)>) -> Vec<Match> {
    near.into_iter()
        .enumerate()
        .map(|(i, (j, d1, d2))| Match {
            source: i as u32,
            target: j,
            confidence: if d2 > 0.0 && d2.is_finite() {
                (1.0 - d1 / d2).clamp(0.0, 1.0)
            } else {
                0.0
            },
        })
        .collect()
}

/// The mean relative distortion of the geodesic distances between nearby matched
/// points: `|g_A(i, j) - g_B(T i, T j)| / g_A(i, j)` over the pairs of matched points
/// of `a` closer than [`LOCAL_DISTORTION_RADIUS`] (distances in units of each shape's
/// diameter); 0 without such pairs. Why this measure picks among ZoomOut's results: a
/// map that is wrong over a region stretches the short distances there by a large
/// factor, while a measure of absolute distortion over all pairs is dominated by the
/// long distances, which a turned or partly mirrored body keeps nearly intact (on the
/// asymmetric tube of `tests/end_to_end.rs`: 0.04 for the truth, 0.25 for the map turned
/// end for end). Chosen with `match_study --zo-study 3` (8 starts from the LDF matches
/// of 40 SCAPE pairs; results with a positive mean orientation score only): 88.6% of
/// the matches within 0.08 D, against 80.2% for the one start and 84.5-86.6% for a pick
/// by the global distortion, the Gaussian consistency of
/// [`super::orient::map_quality`], the orientation score, the feature distances, or the
/// maps' departure from orthogonality or from commuting with the Laplacians; checked on
/// 60 pairs of 24 shapes (83.3% -> 87.3%). From SI-HKS matches, whose one start is
/// already right more often, it neither gains nor loses (90.5% both).
///
/// Both point sets need their distances and diameter, and every match must name points
/// of them; otherwise an error says which is missing.
pub fn local_distortion(a: &PointSet, b: &PointSet, matches: &[Match]) -> Result<f64> {
    a.validate("first shape", true)?;
    b.validate("second shape", true)?;
    check_matches(a, b, matches)?;
    Ok(distortion_of(a, b, matches))
}

/// [`local_distortion`] of checked point sets and matches.
fn distortion_of(a: &PointSet, b: &PointSet, matches: &[Match]) -> f64 {
    let (sum, count) = matches
        .par_iter()
        .map(|x| {
            let (i, t) = (x.source as usize, x.target as usize);
            matches.iter().filter(|y| (y.source as usize) > i).fold(
                (0.0, 0usize),
                |(sum, count), y| {
                    let da = a.g(i, y.source as usize);
                    if da > 0.0 && da < LOCAL_DISTORTION_RADIUS {
                        let db = b.g(t, y.target as usize);
                        (sum + (da - db).abs() / da, count + 1)
                    } else {
                        (sum, count)
                    }
                },
            )
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0, 0usize), |(s, c), (x, y)| (s + x, c + y));
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}
