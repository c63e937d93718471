//! Correspondence between the feature points of two shapes, and symmetry on one
//! (method.md §5): [`raw`] (nearest feature, optionally mutual), [`spectral`]
//! (Leordeanu & Hebert's spectral matching with geodesic consistency), [`symmetry`]
//! (mutual second-best matches on one shape), [`orient`] (a refinement that breaks
//! the left-right ambiguity by the surfaces' orientation), and [`zoomout`] (a refinement
//! through a smooth dense map in the shapes' spectral bases). [`match_points`] runs the
//! method [`MatchParams`] names, then the refinements it asks for. Over a collection
//! of shapes, [`cycle`] picks each pair's map among ZoomOut's candidates by agreement
//! with the maps composed through the other shapes.
//!
//! Inputs are plain matrices, so any per-point feature works (LDF, LGA-BoF, SI-HKS):
//! `features` row-major `n x dim` `f32`, and for the geometric terms the `n x n`
//! geodesic distances between a shape's feature points with the shape's diameter, so
//! every parameter is scale-free (in units of `D`).

pub mod cycle;
pub mod dense;
mod dense_search;
pub mod fmap_energy;
pub mod orient;
pub mod raw;
pub mod spectral;
pub mod symmetry;
pub mod zoomout;

use crate::error::{Error, Result};
use crate::extract::Features;
pub use orient::OrientParams;
pub use spectral::SpectralParams;
pub use zoomout::ZoomOutParams;

/// One correspondence: feature point `source` of the first shape (an index into its
/// points) to `target` of the second, with a confidence in `[0, 1]` (see each method).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Index of the point in the first shape's points.
    pub source: u32,
    /// Index of the matched point in the second shape's points.
    pub target: u32,
    /// Confidence in `[0, 1]`; higher is surer.
    pub confidence: f64,
}

/// Matches of feature rows as (vertex of A, vertex of B) pairs, through the points'
/// vertex ids `a` and `b` (the seeds of a functional map).
pub(crate) fn vertex_pairs(matches: &[Match], a: &[u32], b: &[u32]) -> Vec<(u32, u32)> {
    matches
        .iter()
        .map(|m| (a[m.source as usize], b[m.target as usize]))
        .collect()
}

/// The feature points of one shape as matching sees them.
#[derive(Clone, Copy, Debug)]
pub struct PointSet<'a> {
    /// `n x dim`, row-major.
    pub features: &'a [f32],
    /// Values per point (the width of a row of `features`).
    pub dim: usize,
    /// `n x n` geodesic distances between the points (symmetric), or empty when only
    /// feature-space methods are used.
    pub distances: &'a [f64],
    /// The shape's geodesic diameter (the unit of the geometric parameters).
    pub diameter: f64,
    /// The points' positions and unit outward normals, or empty when the orientation
    /// test is not used.
    pub positions: &'a [[f64; 3]],
    /// Per point, its unit outward normal (see `positions`).
    pub normals: &'a [[f64; 3]],
    /// The shape's spectral basis and the points' vertices, for the ZoomOut refinement;
    /// `None` when it is not used.
    pub surface: Option<Surface<'a>>,
}

/// What the ZoomOut refinement needs of a shape besides its points.
#[derive(Clone, Copy, Debug)]
pub struct Surface<'a> {
    /// The shape's eigenvectors and vertex areas.
    pub basis: zoomout::Basis<'a>,
    /// Per point, its vertex (a row of the basis).
    pub vertices: &'a [u32],
}

impl<'a> PointSet<'a> {
    /// Features alone (raw and mutual matching only).
    pub fn new(features: &'a [f32], dim: usize) -> PointSet<'a> {
        PointSet {
            features,
            dim,
            distances: &[],
            diameter: 0.0,
            positions: &[],
            normals: &[],
            surface: None,
        }
    }

    /// With the points' `n x n` geodesic distances and the shape's diameter.
    pub fn with_distances(self, distances: &'a [f64], diameter: f64) -> PointSet<'a> {
        PointSet {
            distances,
            diameter,
            ..self
        }
    }

    /// With the points' positions and outward normals.
    pub fn with_frames(self, positions: &'a [[f64; 3]], normals: &'a [[f64; 3]]) -> PointSet<'a> {
        PointSet {
            positions,
            normals,
            ..self
        }
    }

    /// With the shape's spectral basis and the points' vertices (for ZoomOut).
    pub fn with_surface(self, basis: zoomout::Basis<'a>, vertices: &'a [u32]) -> PointSet<'a> {
        PointSet {
            surface: Some(Surface { basis, vertices }),
            ..self
        }
    }

    /// Number of points (`features.len() / dim`).
    pub fn len(&self) -> usize {
        self.features.len() / self.dim.max(1)
    }

    /// Whether there is no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn row(&self, i: usize) -> &[f32] {
        &self.features[i * self.dim..(i + 1) * self.dim]
    }

    /// Geodesic distance between points `i` and `j` in units of the diameter.
    fn g(&self, i: usize, j: usize) -> f64 {
        self.distances[i * self.len() + j] / self.diameter
    }

    fn validate(&self, what: &str, geometric: bool) -> Result<()> {
        if self.dim == 0
            || self.features.is_empty()
            || !self.features.len().is_multiple_of(self.dim)
        {
            return Err(Error::InvalidArgument(format!(
                "{what}: {} feature values are not rows of {} (and at least one row)",
                self.features.len(),
                self.dim
            )));
        }
        if let Some(x) = self.features.iter().find(|x| !x.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "{what}: feature value {x} is not finite"
            )));
        }
        if geometric {
            let n = self.len();
            if self.distances.len() != n * n {
                return Err(Error::InvalidArgument(format!(
                    "{what}: {} distances for {n} points (need n x n)",
                    self.distances.len()
                )));
            }
            if !(self.diameter.is_finite() && self.diameter > 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "{what}: diameter {} must be positive",
                    self.diameter
                )));
            }
            if let Some(x) = self
                .distances
                .iter()
                .find(|x| !(x.is_finite() && **x >= 0.0))
            {
                return Err(Error::InvalidArgument(format!(
                    "{what}: distance {x} is not finite and non-negative"
                )));
            }
        }
        Ok(())
    }

    fn validate_frames(&self, what: &str) -> Result<()> {
        let n = self.len();
        if self.positions.len() != n || self.normals.len() != n {
            return Err(Error::InvalidArgument(format!(
                "{what}: {} positions and {} normals for {n} points (the orientation test \
                 needs both)",
                self.positions.len(),
                self.normals.len()
            )));
        }
        if self
            .positions
            .iter()
            .chain(self.normals)
            .flatten()
            .any(|x| !x.is_finite())
        {
            return Err(Error::InvalidArgument(format!(
                "{what}: a position or normal is not finite"
            )));
        }
        Ok(())
    }
}

/// How two shapes' points are put in correspondence.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MatchMethod {
    /// Nearest feature ([`raw::raw_matches`]).
    Raw,
    /// Pairs that are each other's nearest feature.
    Mutual,
    /// Leordeanu–Hebert with geodesic consistency ([`spectral::spectral_matches`]).
    Spectral,
}

/// What [`match_points`] does.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchParams {
    /// Default [`MatchMethod::Raw`] (with the refinement on).
    pub method: MatchMethod,
    /// The parameters of [`MatchMethod::Spectral`] (unused by the other methods).
    pub spectral: SpectralParams,
    /// Refine the method's matches with the orientation test ([`orient::refine`]);
    /// `None` leaves them as they are. Needs the points' geometry. Default: on, with
    /// [`OrientParams::default`].
    pub orient: Option<OrientParams>,
    /// Then refine the map by ZoomOut ([`zoomout::refine`]): every point of the first
    /// shape is matched again through a smooth dense map seeded by the matches so far.
    /// Needs both shapes' [`Surface`]. Default: off: it needs the bases, which
    /// extraction keeps only when asked, and it helps near-isometric pairs only (after
    /// the orientation refinement, strict accuracy: SCAPE +4 to +7 points for LDF and
    /// LGA-BoF, 0 for SI-HKS; TOSCA -1.5 to 0; FAUST, across people, -7 to +0.4:
    /// README, "Evaluation"). [`ZoomOutParams::flips`] grows several starts and keeps
    /// the least distorted (SCAPE, LDF: 85.0% within 0.08 D, 84.4% from one start; but
    /// about 10 points lost on TOSCA).
    pub zoomout: Option<ZoomOutParams>,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            // Raw then refined: the refinement re-matches every point anyway, and started
            // from raw matches it ends better than started from spectral ones, on SCAPE,
            // TOSCA and FAUST alike (README, "Evaluation"), at a third of the cost.
            method: MatchMethod::Raw,
            spectral: SpectralParams::default(),
            // On by default: on SCAPE it lifts strict accuracy at 0.08 D from about 50%
            // to 80-85% (README, "Evaluation").
            orient: Some(OrientParams::default()),
            zoomout: None,
        }
    }
}

/// The matches of `a`'s points on `b` by `params.method`, refined when asked. Every
/// parameter in `params` is checked, whichever method runs.
pub fn match_points(a: &PointSet, b: &PointSet, params: &MatchParams) -> Result<Vec<Match>> {
    params.spectral.validate()?;
    if let Some(o) = &params.orient {
        o.validate()?;
    }
    if let Some(z) = &params.zoomout {
        z.validate()?;
        if a.surface.is_none() || b.surface.is_none() {
            return Err(Error::InvalidArgument(
                "ZoomOut needs both shapes' spectral bases (extract the features with the \
                 basis)"
                    .into(),
            ));
        }
    }
    let matches = match params.method {
        MatchMethod::Raw => raw::raw_matches(a, b, false)?,
        MatchMethod::Mutual => raw::raw_matches(a, b, true)?,
        MatchMethod::Spectral => spectral::spectral_matches(a, b, &params.spectral)?,
    };
    let matches = match &params.orient {
        Some(o) => orient::refine(a, b, &matches, o)?,
        None => matches,
    };
    match &params.zoomout {
        Some(z) => zoomout::refine(a, b, &matches, z),
        None => Ok(matches),
    }
}

/// `Ok` when features `a` and `b` may be matched: of the same width ("the shapes'
/// features have .. columns" otherwise), made by the same model (equal
/// [`Features::model_id`], or either unknown, 0) and of the same kind (equal
/// [`Features::kind`], or either unknown); else `Error::InvalidArgument` ("features of
/// different models" / "of different kinds"). Features of two models of the same width
/// otherwise match without complaint and mean nothing. A [`PointSet`] carries no
/// identity, so [`match_points`] cannot check it: callers holding features use
/// [`match_features`] (or this check first).
pub fn check_same_source(a: &Features, b: &Features) -> Result<()> {
    // The widths first: they were checked before identities existed, and a width
    // mismatch is the plainer message.
    same_dim(&a.point_set(), &b.point_set())?;
    if a.model_id != 0 && b.model_id != 0 && a.model_id != b.model_id {
        return Err(Error::InvalidArgument(format!(
            "features of different models (model ids {:016x} and {:016x}): features are \
             comparable only when one model made them",
            a.model_id, b.model_id
        )));
    }
    if let (Some(x), Some(y)) = (a.kind, b.kind) {
        if x != y {
            return Err(Error::InvalidArgument(format!(
                "features of different kinds ({x:?} and {y:?})"
            )));
        }
    }
    Ok(())
}

/// [`match_points`] on two shapes' features, after [`check_same_source`].
pub fn match_features(a: &Features, b: &Features, params: &MatchParams) -> Result<Vec<Match>> {
    check_same_source(a, b)?;
    match_points(&a.point_set(), &b.point_set(), params)
}

/// Every match's source a point of `a` and its target a point of `b`.
fn check_matches(a: &PointSet, b: &PointSet, matches: &[Match]) -> Result<()> {
    if let Some(m) = matches
        .iter()
        .find(|m| m.source as usize >= a.len() || m.target as usize >= b.len())
    {
        return Err(Error::InvalidArgument(format!(
            "match {} -> {} is out of range ({} and {} points)",
            m.source,
            m.target,
            a.len(),
            b.len()
        )));
    }
    Ok(())
}

fn same_dim(a: &PointSet, b: &PointSet) -> Result<()> {
    if a.dim != b.dim {
        return Err(Error::InvalidArgument(format!(
            "the shapes' features have {} and {} columns",
            a.dim, b.dim
        )));
    }
    Ok(())
}

/// Squared L2 distance of two feature rows, accumulated in f64.
fn dist2(x: &[f32], y: &[f32]) -> f64 {
    x.iter()
        .zip(y)
        .map(|(a, b)| {
            let d = (*a - *b) as f64;
            d * d
        })
        .sum()
}

/// Feature widths from which [`nearest`] screens candidates by a matrix product.
const GEMM_MIN_DIM: usize = 32;
/// Rows of `a` per product block (fixed, so results do not depend on the threads).
const ROW_BLOCK: usize = 32;
/// Candidates screened by the product beyond `k`, then ranked by exact distances.
const SCREEN_MARGIN: usize = 8;

/// For every row of `a`, the `k` nearest rows of `b` (ascending distance, ties to the
/// lower index) with their squared distances. Parallel over fixed blocks of rows of
/// `a`. Wide features are screened by `|x|^2 + |y|^2 - 2 x.y` (centred, f64) from one
/// product per block (5050-wide LGA-BoFs: 400 x 400 in milliseconds instead of seconds), the best
/// `k + 8` then ranked by exact f64 distances.
fn nearest(
    a: &PointSet,
    b: &PointSet,
    k: usize,
    skip: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<Vec<(u32, f64)>> {
    use faer::{Accum, MatMut, MatRef};
    use rayon::prelude::*;
    let (na, nb, dim) = (a.len(), b.len(), a.dim);
    let exact_best = |i: usize, candidates: &mut dyn Iterator<Item = usize>| {
        let q = a.row(i);
        let mut best: Vec<(u32, f64)> = Vec::with_capacity(k + 1);
        for j in candidates {
            if skip(i, j) {
                continue;
            }
            let d = dist2(q, b.row(j));
            if best.len() == k && d >= best[k - 1].1 {
                continue;
            }
            let pos = best.partition_point(|&(_, e)| e <= d);
            best.insert(pos, (j as u32, d));
            best.truncate(k);
        }
        best
    };
    if dim < GEMM_MIN_DIM || nb <= k + SCREEN_MARGIN {
        return (0..na)
            .into_par_iter()
            .map(|i| exact_best(i, &mut (0..nb)))
            .collect();
    }
    // Centred on b's mean and in f64: the screen must not lose the nearest row to
    // cancellation when rows differ little (a collapsed network's outputs do).
    let mut mean = vec![0.0f64; dim];
    for j in 0..nb {
        for (m, &x) in mean.iter_mut().zip(b.row(j)) {
            *m += x as f64 / nb as f64;
        }
    }
    let centred = |s: &PointSet, i: usize| -> Vec<f64> {
        s.row(i)
            .iter()
            .zip(&mean)
            .map(|(&x, m)| x as f64 - m)
            .collect()
    };
    let bc: Vec<f64> = (0..nb).flat_map(|j| centred(b, j)).collect();
    let bn: Vec<f64> = bc
        .chunks_exact(dim)
        .map(|r| r.iter().map(|x| x * x).sum())
        .collect();
    let bmat = MatRef::from_row_major_slice(&bc, nb, dim);
    let screen = k + SCREEN_MARGIN;
    let blocks: Vec<usize> = (0..na).step_by(ROW_BLOCK).collect();
    blocks
        .par_iter()
        .flat_map_iter(|&r0| {
            let r = ROW_BLOCK.min(na - r0);
            let ac: Vec<f64> = (r0..r0 + r).flat_map(|i| centred(a, i)).collect();
            let mut g = vec![0.0f64; r * nb];
            crate::linalg::gemm(
                MatMut::from_row_major_slice_mut(&mut g, r, nb),
                Accum::Replace,
                MatRef::from_row_major_slice(&ac, r, dim),
                bmat.transpose(),
                1.0,
            );
            let exact_best = &exact_best;
            let bn = &bn;
            let skip = &skip;
            (0..r).map(move |x| {
                let i = r0 + x;
                let an: f64 = ac[x * dim..(x + 1) * dim].iter().map(|v| v * v).sum();
                let mut approx: Vec<(f64, usize)> = g[x * nb..(x + 1) * nb]
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| !skip(i, j))
                    .map(|(j, &p)| (an + bn[j] - 2.0 * p, j))
                    .collect();
                if approx.len() > screen {
                    approx.select_nth_unstable_by(screen, |x, y| {
                        x.0.total_cmp(&y.0).then(x.1.cmp(&y.1))
                    });
                    approx.truncate(screen);
                }
                approx.sort_by_key(|&(_, j)| j);
                exact_best(i, &mut approx.into_iter().map(|(_, j)| j))
            })
        })
        .collect()
}
