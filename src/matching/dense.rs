//! Dense maps: every vertex of one mesh to a point of the other, seeded by the feature
//! matches the library makes ([`super::match_points`]: raw LDF matching refined by the
//! orientation test by default), refined through the shapes' spectral bases.
//!
//! The steps (docs/dense.md gives the figures that chose each parameter):
//!
//! 1. **Seeds**: the feature points' matches, as vertex pairs.
//! 2. **Start map**: the functional map of size [`DenseParams::k_start`] fitted to the
//!    seeds by least squares (`Phi_A[s] C ~ Phi_B[t]`, weighted by the seeds' vertex
//!    areas); with [`DenseParams::trim`], the seeds the first fit explains worst are
//!    dropped and the map fitted again (a few wrong seeds pull a small map off).
//! 3. **ZoomOut** (Melzi et al. 2019) on [`DenseParams::samples`] vertices of each
//!    shape, `k` raised by [`DenseParams::step`] a round up to [`DenseParams::k_end`]:
//!    the pointwise map from `C` (nearest rows of `Phi_B C^T` among `B`'s samples, an
//!    exhaustive search in single precision, `matching::dense_search::nearest_f32`),
//!    then `C` one size up fitted to it.
//! 4. **Every vertex**: [`DenseParams::vertex_rounds`] more rounds at `k_end` on all
//!    vertices, then each vertex of `A` to its nearest vertex of `B` in the final map's
//!    spectral embedding (by descent on `B`'s mesh graph from the image of the
//!    nearest sample, or, with [`DenseParams::exact_search`], a blocked brute-force
//!    GEMM search in double precision), and, with
//!    [`DenseParams::barycentric`], to the nearest point of the triangles around that
//!    vertex (the embedding interpolated linearly over a triangle).
//!
//! What it cannot do by default: choose the orientation. The seeds decide left from
//! right (the orientation refinement of [`super::orient`] is on by default); a map
//! seeded mostly mirrored stays mirrored. [`StartFit::Oriented`] makes the start map
//! by the orientation-preserving functional-map energy instead
//! ([`super::fmap_energy`]), which maps a symmetric tube right side right from seeds up
//! to 80% mirrored (tests/dense.rs); it is an option, not the default (docs/dense.md,
//! "The orientation-preserving start map").

use faer::{Mat, MatRef};
use rayon::prelude::*;

use super::fmap_energy::{oriented_start, EnergyWeights, Shape};
use super::zoomout::{fit, nearest_rows, stride_points, Basis, FunctionalMap};
use super::{check_same_source, match_points, MatchParams};
use crate::error::{Error, Result};
use crate::extract::Features;
use crate::operators::Laplacian;
use crate::progress::{Progress, Span, Tracker};
use crate::Mesh;

/// The target of a vertex the library left out of the working mesh (unreferenced, or
/// in a dropped component); its confidence is NaN.
pub const LEFT_OUT: u32 = u32::MAX;

/// The most basis functions [`DenseParams::k_end`] may ask for.
pub const MAX_K: usize = 300;

/// How the start map of size [`DenseParams::k_start`] is made from the seeds.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum StartFit {
    /// The least-squares fit to the seeds alone (with [`DenseParams::trim`]). The
    /// default.
    #[default]
    Seeds,
    /// The orientation-preserving functional-map energy (Ren et al. 2018: the seeds,
    /// descriptor preservation, Laplacian and descriptor-operator commutativity and the
    /// orientation term), solved exactly as one linear least-squares problem
    /// ([`super::fmap_energy`]; docs/dense.md, "The orientation-preserving start map").
    Oriented(EnergyWeights),
}

/// What [`dense_map`] does. The defaults were chosen on SCAPE and FAUST_r test pairs
/// with `examples/dense_eval.rs` (docs/dense.md, "Parameters").
#[derive(Clone, Debug, PartialEq)]
pub struct DenseParams {
    /// How the feature points are matched into seeds (default: raw matching with the
    /// orientation refinement, [`MatchParams::default`]).
    pub seeds: MatchParams,
    /// The size of the start map fitted to the seeds. Default 20.
    pub k_start: usize,
    /// The final basis size (each mesh's spectrum is computed to this size, cached on
    /// the mesh). Default 100.
    pub k_end: usize,
    /// Basis functions added per ZoomOut round. Default 2.
    pub step: usize,
    /// Vertices per shape in the ZoomOut rounds (spread by a stride over the vertex
    /// order; all when the mesh has fewer). Default 2000.
    pub samples: usize,
    /// Fraction of the seeds, in `[0, 0.9]`, with the largest residual under the first
    /// start fit that are dropped before it is fitted again. Default 0.2.
    pub trim: f64,
    /// ZoomOut rounds at `k_end` on every vertex after the sampled ones. Default 1.
    pub vertex_rounds: usize,
    /// Also give each vertex's image as a point of a triangle (its three corners and
    /// barycentric weights). Default false.
    pub barycentric: bool,
    /// Find each vertex's image by an exhaustive search over `B` (an `n_A x n_B x k`
    /// product) instead of the descent on `B`'s mesh graph of
    /// `matching::dense_search`. Default false.
    pub exact_search: bool,
    /// The Laplace–Beltrami operator whose eigenfunctions are the bases and whose
    /// lumped mass weighs the fits ([`Mesh::operators_of`], [`Mesh::spectrum_of`]).
    /// Default [`Laplacian::Cotan`] (docs/dense.md, "The operator").
    pub laplacian: Laplacian,
    /// How the start map is made. Default [`StartFit::Seeds`] (docs/dense.md, "The
    /// orientation-preserving start map", for why).
    pub start: StartFit,
}

impl Default for DenseParams {
    fn default() -> Self {
        DenseParams {
            seeds: MatchParams::default(),
            k_start: 20,
            k_end: 100,
            step: 2,
            samples: 2000,
            trim: 0.2,
            vertex_rounds: 1,
            barycentric: false,
            exact_search: false,
            laplacian: Laplacian::Cotan,
            start: StartFit::Seeds,
        }
    }
}

impl DenseParams {
    /// Checks every parameter's range; an out-of-range one gives `Error::InvalidArgument`.
    pub fn validate(&self) -> Result<()> {
        if self.k_start < 1 || self.k_end < self.k_start || self.k_end > MAX_K {
            return Err(Error::InvalidArgument(format!(
                "dense map k from {} to {}: need 1 <= k_start <= k_end <= {MAX_K}",
                self.k_start, self.k_end
            )));
        }
        if self.step == 0 || self.samples == 0 {
            return Err(Error::InvalidArgument(format!(
                "dense map step {} and samples {} must be at least 1",
                self.step, self.samples
            )));
        }
        if !(self.trim.is_finite() && (0.0..=0.9).contains(&self.trim)) {
            return Err(Error::InvalidArgument(format!(
                "dense map trim {} must lie in [0, 0.9]",
                self.trim
            )));
        }
        if self.vertex_rounds > 10 {
            return Err(Error::InvalidArgument(format!(
                "dense map vertex_rounds {} must be at most 10",
                self.vertex_rounds
            )));
        }
        if let StartFit::Oriented(w) = &self.start {
            w.validate()?;
        }
        Ok(())
    }
}

/// A dense map from `A` to `B`, per vertex of `A` in the caller's numbering.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseMap {
    /// Per input vertex of `A`: its image, a vertex of `B` (caller's numbering), or
    /// [`LEFT_OUT`].
    pub target: Vec<u32>,
    /// Per input vertex of `A`: in `(0, 1]`, `1 / (1 + d / s)` with `d` the squared
    /// spectral-embedding distance to its image and `s` the median `d` (at least
    /// `1e-12` of the embedding's mean squared norm), so 1 is an exact fit and 0.5 a
    /// typical one; NaN for a vertex left out.
    pub confidence: Vec<f64>,
    /// With [`DenseParams::barycentric`]: per input vertex of `A`, the corners (`B`'s
    /// caller numbering) of the triangle its image lies on, `[LEFT_OUT; 3]` for a
    /// vertex left out; else empty.
    pub corners: Vec<[u32; 3]>,
    /// With [`DenseParams::barycentric`]: the image's barycentric weights on
    /// `corners` (non-negative, sum 1; NaN for a vertex left out); else empty.
    pub weights: Vec<[f64; 3]>,
    /// The final functional map (`k_end x k_end`, `Phi_A C ~ Phi_B[T]`).
    pub map: FunctionalMap,
    /// Seed matches the map started from (before trimming).
    pub seeds: usize,
}

/// The dense map from `mesh_a` to `mesh_b`, seeded by matching their features `fa`
/// and `fb` (extracted from these meshes, by one model, of one kind) with
/// `params.seeds`. Progress: seeds to 10%, spectra to 40%, ZoomOut to 90%, then every
/// vertex; a cancel returns `Error::Cancelled`. Deterministic whatever the thread count.
pub fn dense_map(
    mesh_a: &Mesh,
    fa: &Features,
    mesh_b: &Mesh,
    fb: &Features,
    params: &DenseParams,
    progress: &dyn Progress,
) -> Result<DenseMap> {
    params.validate()?;
    check_same_source(fa, fb)?;
    features_of(mesh_a, fa, "first")?;
    features_of(mesh_b, fb, "second")?;
    if params.seeds.orient.is_some() || params.seeds.method == super::MatchMethod::Spectral {
        for (f, what) in [(fa, "first"), (fb, "second")] {
            if !f.has_geometry() {
                return Err(Error::InvalidArgument(format!(
                    "the {what} shape's features were extracted without geometry: the seed \
                     matching (orientation test or spectral matching) needs it; extract \
                     with geometry, or seed by raw matching without the orientation test"
                )));
            }
        }
    }
    let tracker = Tracker::new(progress);
    let matches = match_points(&fa.point_set(), &fb.point_set(), &params.seeds)?;
    let seeds = super::vertex_pairs(&matches, &fa.vertices, &fb.vertices);
    if !tracker.report(0.1) {
        return Err(cancelled());
    }
    dense_from_working_seeds(mesh_a, mesh_b, &seeds, params, &tracker, 0.1)
}

/// The dense map from `mesh_a` to `mesh_b` seeded by the caller's correspondences
/// `seeds` (vertex of `A`, vertex of `B`, both in the caller's numbering); seeds on
/// vertices the library left out are skipped. `params.seeds` is not used.
pub fn dense_map_from_seeds(
    mesh_a: &Mesh,
    mesh_b: &Mesh,
    seeds: &[(u32, u32)],
    params: &DenseParams,
    progress: &dyn Progress,
) -> Result<DenseMap> {
    params.validate()?;
    let (na, nb) = (mesh_a.input_vertex_count(), mesh_b.input_vertex_count());
    if let Some(&(x, y)) = seeds
        .iter()
        .find(|&&(x, y)| x as usize >= na || y as usize >= nb)
    {
        return Err(Error::InvalidArgument(format!(
            "seed {x} -> {y} is out of range (the meshes have {na} and {nb} vertices)"
        )));
    }
    let working: Vec<(u32, u32)> = seeds
        .iter()
        .filter_map(|&(x, y)| {
            Some((
                mesh_a.working_index(x as usize)?,
                mesh_b.working_index(y as usize)?,
            ))
        })
        .collect();
    let tracker = Tracker::new(progress);
    dense_from_working_seeds(mesh_a, mesh_b, &working, params, &tracker, 0.0)
}

fn cancelled() -> Error {
    Error::Cancelled("the dense map was cancelled by the progress callback".into())
}

/// `Ok` when `f` can have been extracted from `mesh`: its points are vertices of it
/// (and, with geometry, at their positions), its basis of its size.
fn features_of(mesh: &Mesh, f: &Features, what: &str) -> Result<()> {
    let n = mesh.vertex_count();
    let wrong = || {
        Error::InvalidArgument(format!(
            "the {what} shape's features were not extracted from the {what} mesh (their \
             points are not its vertices)"
        ))
    };
    if f.is_empty() || f.vertices.iter().any(|&v| v as usize >= n) {
        return Err(wrong());
    }
    if f.has_geometry()
        && (f.positions.len() != f.len()
            || f.vertices
                .iter()
                .zip(&f.positions)
                .any(|(&v, p)| mesh.positions()[v as usize] != *p))
    {
        return Err(wrong());
    }
    if let Some(b) = &f.basis {
        if b.mass.len() != n {
            return Err(wrong());
        }
    }
    Ok(())
}

/// Steps 2-4 from working-id seeds, progress from `from` to 1 on `tracker`.
fn dense_from_working_seeds(
    mesh_a: &Mesh,
    mesh_b: &Mesh,
    seeds: &[(u32, u32)],
    params: &DenseParams,
    tracker: &Tracker,
    from: f64,
) -> Result<DenseMap> {
    if seeds.is_empty() {
        return Err(Error::InvalidArgument(
            "the dense map needs at least one seed match".into(),
        ));
    }
    let rest = 1.0 - from;
    let spectrum = |mesh: &Mesh, start: f64| {
        let k = params.k_end.min(mesh.vertex_count());
        let span = Span::new(tracker, from + start * rest, 0.15 * rest / 0.9);
        mesh.spectrum_of(params.laplacian, k, &span)
    };
    let (sa, sb) = (spectrum(mesh_a, 0.0)?, spectrum(mesh_b, 0.15 / 0.9)?);
    tracker.check("the dense map")?;
    let k_end = params
        .k_end
        .min(sa.eigenvalues.len())
        .min(sb.eigenvalues.len());
    let ba = Basis {
        eigenvectors: &sa.eigenvectors,
        width: sa.eigenvalues.len(),
        mass: &mesh_a.operators_of(params.laplacian)?.mass,
    };
    let bb = Basis {
        eigenvectors: &sb.eigenvectors,
        width: sb.eigenvalues.len(),
        mass: &mesh_b.operators_of(params.laplacian)?.mass,
    };
    let mut p = params.clone();
    p.k_end = k_end;
    p.k_start = p.k_start.min(k_end);
    let zoom_from = from + rest / 3.0;
    let graphs = (!p.exact_search).then(|| {
        super::dense_search::Graphs::new(
            mesh_a,
            mesh_b,
            &stride_points(mesh_a.vertex_count(), p.samples),
        )
    });
    let shapes = (
        Shape {
            mesh: mesh_a,
            basis: &ba,
            eigenvalues: &sa.eigenvalues,
        },
        Shape {
            mesh: mesh_b,
            basis: &bb,
            eigenvalues: &sb.eigenvalues,
        },
    );
    let working = refine(
        &ba,
        &bb,
        Some(shapes),
        seeds,
        &p,
        graphs.as_ref(),
        tracker,
        zoom_from,
        0.9 - zoom_from,
    )?;
    if !tracker.report(0.95) {
        return Err(cancelled());
    }
    let out = to_caller(mesh_a, mesh_b, &ba, &bb, working, &p);
    if !tracker.report(1.0) {
        return Err(cancelled());
    }
    Ok(out)
}

/// What [`refine`] ends with, in working ids.
pub(crate) struct WorkingMap {
    /// `k x k`.
    pub c: Mat<f64>,
    /// Per vertex of `A`: the nearest vertex of `B` and the squared embedding distance.
    pub nearest: Vec<(u32, f64)>,
    pub seeds: usize,
}

/// Steps 2-4 on the bases (valid to `params.k_end`), progress on `tracker` from
/// `from` over `span`. `shapes` (the meshes and eigenvalues of `a` and `b`) are what
/// [`StartFit::Oriented`] needs beyond the bases.
#[allow(clippy::too_many_arguments)]
pub(crate) fn refine(
    a: &Basis,
    b: &Basis,
    shapes: Option<(Shape, Shape)>,
    seeds: &[(u32, u32)],
    params: &DenseParams,
    graphs: Option<&super::dense_search::Graphs>,
    tracker: &Tracker,
    from: f64,
    span: f64,
) -> Result<WorkingMap> {
    a.validate("first shape", params.k_end)?;
    b.validate("second shape", params.k_end)?;
    if let Some(&(x, y)) = seeds
        .iter()
        .find(|&&(x, y)| x as usize >= a.n() || y as usize >= b.n())
    {
        return Err(Error::InvalidArgument(format!(
            "seed {x} -> {y} is out of range ({} and {} vertices)",
            a.n(),
            b.n()
        )));
    }
    let mut c = match (&params.start, shapes) {
        (StartFit::Seeds, _) => start_map(a, b, seeds, params.k_start, params.trim)?,
        (StartFit::Oriented(w), Some((sa, sb))) => {
            oriented_start(sa, sb, seeds, params.k_start, params.trim, w)?
        }
        (StartFit::Oriented(_), None) => {
            return Err(Error::InvalidArgument(
                "the oriented start map needs the meshes and their eigenvalues".into(),
            ))
        }
    };
    let points = stride_points(a.n(), params.samples);
    let weights: Vec<f64> = points.iter().map(|&p| a.mass[p as usize]).collect();
    let candidates = stride_points(b.n(), params.samples);
    // The samples' rows of `Phi_A` to `k_end`, in single precision for the search.
    let queries = Mat::<f32>::from_fn(points.len(), params.k_end, |i, j| {
        a.eigenvectors[points[i] as usize * a.width + j] as f32
    });
    let sample_images = |c: &Mat<f64>| -> Vec<u32> {
        sample_image(b, c, queries.as_ref(), &candidates)
            .into_iter()
            .map(|j| candidates[j as usize])
            .collect()
    };
    let mut k = c.nrows();
    let rounds = (params.k_end - k).div_ceil(params.step) + params.vertex_rounds;
    let mut round = 0usize;
    let report = |round: usize| {
        if tracker.report(from + span * round as f64 / rounds.max(1) as f64) {
            Ok(())
        } else {
            Err(cancelled())
        }
    };
    while k < params.k_end {
        let targets = sample_images(&c);
        k = (k + params.step).min(params.k_end);
        c = fit(a, b, &points, &targets, &weights, k)?;
        round += 1;
        report(round)?;
    }
    let all_a: Vec<u32> = (0..a.n() as u32).collect();
    let all_b: Vec<u32> = (0..b.n() as u32).collect();
    // Every vertex's image under `c`: exhaustively, or by descent from the images of
    // the samples (found exhaustively among `B`'s samples, in single precision).
    let every = |c: &Mat<f64>| -> Vec<(u32, f64)> {
        match graphs {
            Some(g) => super::dense_search::descend(a, b, c, g, &sample_images(c)),
            None => image(a, b, c, &all_a, &all_b)
                .into_iter()
                .map(|(j, d1, _)| (j, d1))
                .collect(),
        }
    };
    for _ in 0..params.vertex_rounds {
        let targets: Vec<u32> = every(&c).into_iter().map(|(j, _)| j).collect();
        c = fit(a, b, &all_a, &targets, a.mass, k)?;
        round += 1;
        report(round)?;
    }
    let nearest = every(&c);
    Ok(WorkingMap {
        c,
        nearest,
        seeds: seeds.len(),
    })
}

/// The seeds a start map `c` explains best: all but the `trim` share of rows of `pa`
/// (the seeds' source basis rows, `n x k`) whose image `pa c` lies farthest from their
/// target rows `pb`, in seed order (ties by index); `None` when trimming drops nothing
/// or would leave fewer seeds than `k` (the fit is kept as it is). Shared by the seed fit
/// and the energy fit ([`super::fmap_energy`]).
pub(super) fn best_explained(
    pa: &Mat<f64>,
    pb: &Mat<f64>,
    c: &Mat<f64>,
    trim: f64,
) -> Option<Vec<usize>> {
    let (n, k) = (pa.nrows(), pa.ncols());
    let drop = (trim * n as f64).floor() as usize;
    if drop == 0 || n - drop < k {
        return None;
    }
    let fitted = crate::linalg::product(pa.as_ref(), c.as_ref());
    let mut residual: Vec<(f64, usize)> = (0..n)
        .map(|i| {
            let r: f64 = (0..k).map(|j| (fitted[(i, j)] - pb[(i, j)]).powi(2)).sum();
            (r, i)
        })
        .collect();
    residual.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut keep: Vec<usize> = residual[..n - drop].iter().map(|r| r.1).collect();
    keep.sort_unstable();
    Some(keep)
}

/// The start map of size `k` fitted to `seeds`, weighted by the seeds' vertex areas on
/// `A`; with `trim > 0`, fitted again without that fraction of the seeds it explains
/// worst.
fn start_map(a: &Basis, b: &Basis, seeds: &[(u32, u32)], k: usize, trim: f64) -> Result<Mat<f64>> {
    let (sa, sb): (Vec<u32>, Vec<u32>) = seeds.iter().copied().unzip();
    let weights: Vec<f64> = sa.iter().map(|&x| a.mass[x as usize]).collect();
    let c = fit(a, b, &sa, &sb, &weights, k)?;
    let Some(keep) = best_explained(&a.rows(&sa, k), &b.rows(&sb, k), &c, trim) else {
        return Ok(c);
    };
    let (ka, kb): (Vec<u32>, Vec<u32>) = keep.iter().map(|&i| (sa[i], sb[i])).unzip();
    let kw: Vec<f64> = keep.iter().map(|&i| weights[i]).collect();
    fit(a, b, &ka, &kb, &kw, k)
}

/// The images of `points` of `A` among `candidates` of `B` under `c`: per point the
/// index into `candidates` of the nearest row of `Phi_B C^T` to `Phi_A[x]`, with the
/// squared distances to the nearest and the second nearest.
fn image(
    a: &Basis,
    b: &Basis,
    c: &Mat<f64>,
    points: &[u32],
    candidates: &[u32],
) -> Vec<(u32, f64, f64)> {
    let queries = a.rows(points, c.nrows());
    let targets = embedding(b, c, candidates);
    nearest_rows(queries.as_ref(), targets.as_ref())
}

/// The images of the samples (`queries`: their rows of `Phi_A`, at least `k` columns,
/// single precision) among `candidates` of `B` under `c` (`k x k`): per sample, the
/// index into `candidates` of the nearest row of `Phi_B C^T`, by the single-precision
/// search of [`super::dense_search::nearest_f32`].
fn sample_image(b: &Basis, c: &Mat<f64>, queries: MatRef<'_, f32>, candidates: &[u32]) -> Vec<u32> {
    let k = c.nrows();
    let e = embedding(b, c, candidates);
    let targets = Mat::<f32>::from_fn(e.nrows(), k, |i, j| e[(i, j)] as f32);
    super::dense_search::nearest_f32(queries.subcols(0, k), targets.as_ref())
}

/// `Phi_B[rows] C^T`: `B`'s vertices in `A`'s spectral coordinates.
fn embedding(b: &Basis, c: &Mat<f64>, rows: &[u32]) -> Mat<f64> {
    let k = c.nrows();
    let pb = b.rows(rows, k);
    crate::linalg::product(pb.as_ref(), c.transpose())
}

/// The working map in the callers' numbering, with confidences and, when asked,
/// barycentric images.
fn to_caller(
    mesh_a: &Mesh,
    mesh_b: &Mesh,
    a: &Basis,
    b: &Basis,
    w: WorkingMap,
    params: &DenseParams,
) -> DenseMap {
    let n_in = mesh_a.input_vertex_count();
    let to_b = mesh_b.to_input();
    let mut d: Vec<f64> = w.nearest.iter().map(|x| x.1).collect();
    d.sort_by(f64::total_cmp);
    // The scale: the median fit, but no less than 1e-12 of a row's mean squared norm
    // (an exact map's residuals are rounding noise, and stay at confidence 1).
    let k = w.c.nrows();
    let mean_sq = a
        .eigenvectors
        .chunks_exact(a.width)
        .map(|r| r[..k].iter().map(|x| x * x).sum::<f64>())
        .sum::<f64>()
        / a.n().max(1) as f64;
    let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
    let scale = median.max(1e-12 * mean_sq).max(f64::MIN_POSITIVE);
    let confidence_of = |d1: f64| -> f64 { 1.0 / (1.0 + d1.max(0.0) / scale) };
    let mut target = vec![LEFT_OUT; n_in];
    let mut confidence = vec![f64::NAN; n_in];
    for (x, &(y, d1)) in w.nearest.iter().enumerate() {
        let i = mesh_a.to_input()[x] as usize;
        target[i] = to_b[y as usize];
        confidence[i] = confidence_of(d1);
    }
    let (mut corners, mut weights) = (Vec::new(), Vec::new());
    if params.barycentric {
        corners = vec![[LEFT_OUT; 3]; n_in];
        weights = vec![[f64::NAN; 3]; n_in];
        let points = barycentric(mesh_b, a, b, &w);
        for (x, (t, bw)) in points.into_iter().enumerate() {
            let i = mesh_a.to_input()[x] as usize;
            corners[i] = t.map(|v| to_b[v as usize]);
            weights[i] = bw;
        }
    }
    DenseMap {
        target,
        confidence,
        corners,
        weights,
        map: FunctionalMap::from_mat(&w.c),
        seeds: w.seeds,
    }
}

/// Per vertex of `A`, the point of the triangles around its nearest vertex of `B`
/// nearest in the spectral embedding (linear over each triangle): corners (working
/// ids) and weights.
fn barycentric(mesh_b: &Mesh, a: &Basis, b: &Basis, w: &WorkingMap) -> Vec<([u32; 3], [f64; 3])> {
    let nb = b.n();
    let mut around: Vec<Vec<u32>> = vec![Vec::new(); nb];
    for (t, tri) in mesh_b.triangles().iter().enumerate() {
        for &v in tri {
            around[v as usize].push(t as u32);
        }
    }
    let all_b: Vec<u32> = (0..nb as u32).collect();
    let e = embedding(b, &w.c, &all_b);
    let k = w.c.nrows();
    let all_a: Vec<u32> = (0..a.n() as u32).collect();
    let q = a.rows(&all_a, k);
    w.nearest
        .par_iter()
        .enumerate()
        .map(|(x, &(y, _))| {
            let query: Vec<f64> = (0..k).map(|j| q[(x, j)]).collect();
            let mut best = (f64::INFINITY, [y, y, y], [1.0, 0.0, 0.0]);
            for &t in &around[y as usize] {
                let tri = mesh_b.triangles()[t as usize];
                let (d, bw) = closest_on_triangle(e.as_ref(), tri, &query);
                if d < best.0 {
                    best = (d, tri, bw);
                }
            }
            (best.1, best.2)
        })
        .collect()
}

/// The squared distance from `q` to the triangle of rows `tri` of `e` and the nearest
/// point's barycentric weights.
fn closest_on_triangle(e: MatRef<'_, f64>, tri: [u32; 3], q: &[f64]) -> (f64, [f64; 3]) {
    let k = q.len();
    let row = |v: u32, j: usize| e[(v as usize, j)];
    let (p0, p1, p2) = (tri[0], tri[1], tri[2]);
    // p = p0 + s e1 + t e2.
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (j, &qj) in q.iter().enumerate() {
        let (e1, e2, r) = (
            row(p1, j) - row(p0, j),
            row(p2, j) - row(p0, j),
            qj - row(p0, j),
        );
        a11 += e1 * e1;
        a12 += e1 * e2;
        a22 += e2 * e2;
        b1 += e1 * r;
        b2 += e2 * r;
    }
    let dist = |w: [f64; 3]| -> f64 {
        (0..k)
            .map(|j| {
                let p = w[0] * row(p0, j) + w[1] * row(p1, j) + w[2] * row(p2, j);
                (p - q[j]).powi(2)
            })
            .sum()
    };
    let det = a11 * a22 - a12 * a12;
    if det > 1e-300 {
        let s = (b1 * a22 - b2 * a12) / det;
        let t = (a11 * b2 - a12 * b1) / det;
        if s >= 0.0 && t >= 0.0 && s + t <= 1.0 {
            let w = [1.0 - s - t, s, t];
            return (dist(w), w);
        }
    }
    // The minimum of a convex quadratic outside the triangle lies on its boundary:
    // the best of the three edges' clamped projections.
    let mut best = (f64::INFINITY, [1.0, 0.0, 0.0]);
    for (i, j) in [(0usize, 1usize), (1, 2), (2, 0)] {
        let (vi, vj) = (tri[i], tri[j]);
        let (mut num, mut den) = (0.0, 0.0);
        for (c, &qc) in q.iter().enumerate() {
            let d = row(vj, c) - row(vi, c);
            num += d * (qc - row(vi, c));
            den += d * d;
        }
        let u = if den > 0.0 {
            (num / den).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut w = [0.0; 3];
        w[i] = 1.0 - u;
        w[j] = u;
        let d = dist(w);
        if d < best.0 {
            best = (d, w);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_on_a_triangle_inside_and_outside() {
        // Rows: (0,0), (1,0), (0,1) in 2-D.
        let e = Mat::from_fn(3, 2, |i, j| match (i, j) {
            (1, 0) | (2, 1) => 1.0,
            _ => 0.0,
        });
        let (d, w) = closest_on_triangle(e.as_ref(), [0, 1, 2], &[0.25, 0.25]);
        assert!(d < 1e-20);
        assert!((w[0] - 0.5).abs() < 1e-12 && (w[1] - 0.25).abs() < 1e-12);
        let (d, w) = closest_on_triangle(e.as_ref(), [0, 1, 2], &[1.0, 1.0]);
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        assert!((w[1] - 0.5).abs() < 1e-12 && (w[2] - 0.5).abs() < 1e-12);
        let (_, w) = closest_on_triangle(e.as_ref(), [0, 1, 2], &[-1.0, -2.0]);
        assert_eq!(w, [1.0, 0.0, 0.0]);
    }

    #[test]
    fn parameters_out_of_their_domain_are_refused() {
        let ok = DenseParams::default();
        assert!(ok.validate().is_ok());
        for bad in [
            DenseParams {
                k_start: 0,
                ..ok.clone()
            },
            DenseParams {
                k_end: 10,
                k_start: 20,
                ..ok.clone()
            },
            DenseParams {
                k_end: MAX_K + 1,
                ..ok.clone()
            },
            DenseParams {
                step: 0,
                ..ok.clone()
            },
            DenseParams {
                samples: 0,
                ..ok.clone()
            },
            DenseParams {
                trim: f64::NAN,
                ..ok.clone()
            },
            DenseParams {
                trim: 0.95,
                ..ok.clone()
            },
            DenseParams {
                vertex_rounds: 11,
                ..ok.clone()
            },
            DenseParams {
                start: StartFit::Oriented(EnergyWeights {
                    orientation: f64::INFINITY,
                    ..EnergyWeights::default()
                }),
                ..ok.clone()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
