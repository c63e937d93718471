//! Local geodesic-aware bags of features (method.md §3): for a feature point `x` with
//! geodesic ball `O_x` of radius `d_l`,
//!
//! ```text
//! V(x) = sum_{i, j in O_x} w_i w_j theta(x_i) theta(x_j)^T exp(-k_gd g(x_i, x_j) / sigma_gd)
//! ```
//!
//! scaled so its largest entry is 1, returned as the upper triangle (`K (K + 1) / 2`
//! values, row by row) in `f32`, entries below [`FLUSH`] set to 0. `w_i` is the vertex's lumped area (the default: `V`
//! becomes an integral, stable under remeshing) or 1 (the paper's plain sum).
//!
//! **How the in-ball pairs are estimated.** All pairs of a ball of `m` vertices cost
//! `m` marches of `m` vertices (`m` is about 580 on SCAPE at `0.08 D`: 40 balls take
//! 4 s). Instead the mesh gets anchors, a farthest point sampling dense enough that
//! about `nodes_per_ball` of them fall in a ball, each marched once for all the balls
//! ([`AnchorMarches`]). Each ball vertex `j` is gathered into its anchor's cell `c(j)`
//! (`Phi_c = sum_{j in cell c, j in O_x} w_j theta_j`), and the pair `(i, j)` takes the
//! geodesic distance from `i` to the anchor `c(j)`:
//!
//! ```text
//! V ~ sum_i sum_c w_i theta_i exp(-k_gd g(i, c) / sigma_gd) Phi_c^T = (E A)^T Phi
//! ```
//!
//! symmetrized as `(V + V^T) / 2`, computed as `G Phi` with `G = (E A)^T` gathered
//! from each vertex's non-zero shares (about two of the `K`). Only one end of each pair moves, by at most an
//! anchor cell's radius, and every vertex's mass stays in the sum (dropping vertices to
//! a subsample would lose it). With every vertex an anchor (`nodes_per_ball = None`) it
//! is the exact sum, up to the symmetrization of the kernel rather than the distance.
//! Per ball, `G = (E A)^T` costs `m q` per non-zero share (the soft assignments are
//! sparse: a vertex uses about two words) and `V = G Phi` is one GEMM-shaped product
//! (`K x q` by `q x K`). Distances are the surface's geodesics (the marches are not
//! restricted to the ball).
//!
//! [`AnchorMarches`]: crate::geodesic::anchors::AnchorMarches

use faer::{Accum, Mat, MatRef};

use rayon::prelude::*;

use crate::codebook::Codebook;
use crate::error::{Error, Result};
use crate::geodesic::anchors::AnchorMarches;
use crate::geodesic::local::Workspace;
use crate::linalg::gemm;
use crate::progress::{NoProgress, Progress};
use crate::Mesh;

/// How the terms of the sum are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BofWeighting {
    /// By the vertices' lumped areas: stable when the same surface is meshed anew.
    Area,
    /// Each vertex 1, as the paper.
    Plain,
}

/// Bag entries below this fraction of the bag's largest are returned as 0.
pub const FLUSH: f64 = 1e-7;

/// Parameters of the LGA-BoF, all scale-free.
#[derive(Clone, Debug, PartialEq)]
pub struct LgaBofParams {
    /// Ball radius `d_l` as a fraction of the geodesic diameter `D`. Default 0.08.
    pub radius: f64,
    /// Kernel sharpness `k_gd`, with `sigma_gd = D`. Default 10.
    pub k_gd: f64,
    /// How the vertices' terms are weighted. Default [`BofWeighting::Area`].
    pub weighting: BofWeighting,
    /// Anchors per ball, on average (see the module notes): the mesh gets
    /// `ceil(nodes_per_ball * area / (pi r^2))` anchors. `None`: every vertex is an
    /// anchor (the exact sum; `n` marches). Default `Some(DEFAULT_NODES_PER_BALL)`.
    pub nodes_per_ball: Option<usize>,
}

/// The default anchor density of the in-ball estimate; see
/// [`LgaBofParams::nodes_per_ball`] and the README's LGA-BoF section for the error and
/// time it was chosen by.
pub const DEFAULT_NODES_PER_BALL: usize = 24;

impl Default for LgaBofParams {
    fn default() -> Self {
        LgaBofParams {
            radius: 0.08,
            k_gd: 10.0,
            weighting: BofWeighting::Area,
            nodes_per_ball: Some(DEFAULT_NODES_PER_BALL),
        }
    }
}

impl LgaBofParams {
    /// Checks every parameter's range; an out-of-range one gives `Error::InvalidArgument`.
    pub fn validate(&self) -> Result<()> {
        if !(self.radius.is_finite() && self.radius > 0.0 && self.radius <= 1.0) {
            return Err(Error::InvalidArgument(format!(
                "LGA-BoF radius {} (a fraction of the geodesic diameter) must lie in (0, 1]",
                self.radius
            )));
        }
        if !(self.k_gd.is_finite() && self.k_gd >= 0.0) {
            return Err(Error::InvalidArgument(format!(
                "LGA-BoF k_gd {} must be finite and non-negative",
                self.k_gd
            )));
        }
        if self.nodes_per_ball == Some(0) {
            return Err(Error::InvalidArgument(
                "LGA-BoF nodes_per_ball must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// Values per LGA-BoF: the upper triangle of a `k x k` matrix.
pub fn bof_len(k: usize) -> usize {
    k * (k + 1) / 2
}

/// Using a trained codebook: the LGA-BoF is built from a codebook's soft assignments,
/// so it lives here and the codebook knows nothing of it.
impl Codebook {
    /// The LGA-BoFs (`points.len() x K(K+1)/2`, `f32`) of `points` (working vertex ids)
    /// of `mesh`, from the descriptor this codebook was trained on (computed and cached
    /// on the mesh) and the mesh's geodesic diameter (from the descriptor's AGD
    /// sampling: `agd_samples`, `agd_seed`).
    pub fn lgabof(
        &self,
        mesh: &Mesh,
        points: &[u32],
        params: &LgaBofParams,
        progress: &dyn Progress,
    ) -> Result<Vec<f32>> {
        let descriptors = self.descriptor.compute(mesh, progress)?;
        self.lgabof_of_descriptors(mesh, &descriptors, points, params)
    }

    /// [`Codebook::lgabof`] from the caller's descriptor rows (`n x dim`, working
    /// numbering): the path of custom descriptors.
    pub fn lgabof_of_descriptors(
        &self,
        mesh: &Mesh,
        descriptors: &[f64],
        points: &[u32],
        params: &LgaBofParams,
    ) -> Result<Vec<f32>> {
        let n = mesh.vertex_count();
        if descriptors.len() != n * self.dim() {
            return Err(Error::InvalidArgument(format!(
                "{} descriptor values for {n} vertices of {} columns",
                descriptors.len(),
                self.dim()
            )));
        }
        params.validate()?;
        let theta = self.assign(descriptors)?;
        // The diameter from the sampling the AGD uses, so the mesh computes (and caches)
        // one sampling, not two that evict each other.
        let d = &self.descriptor;
        let diameter = mesh
            .sampling(d.agd_samples.min(n), d.agd_seed, &NoProgress)?
            .diameter;
        self::lgabof(mesh, &theta, self.size(), diameter, points, params)
    }
}

/// How many anchors `mesh` gets for balls of `params.radius * diameter`:
/// `ceil(nodes_per_ball * area / (pi r^2))`, or every vertex for the exact sum.
pub fn anchor_count(mesh: &Mesh, params: &LgaBofParams, diameter: f64) -> usize {
    let n = mesh.vertex_count();
    match params.nodes_per_ball {
        None => n,
        Some(q) => {
            let r = params.radius * diameter;
            let ball_area = std::f64::consts::PI * r * r;
            ((q as f64 * mesh.total_area() / ball_area).ceil() as usize).clamp(1, n)
        }
    }
}

/// Per-thread scratch of the per-ball products.
struct Scratch {
    ws: Workspace,
    /// Per vertex: its index in the current ball, or `u32::MAX`.
    local: Vec<u32>,
    /// Per anchor: its cell index in the current ball, or `u32::MAX`.
    cell: Vec<u32>,
    cells: Vec<u32>,
    /// `G`, `k x q`.
    a: Vec<f64>,
    /// `E`, `m x q`.
    e: Vec<f64>,
    /// `Phi`, `q x k`.
    phi: Vec<f64>,
}

/// The LGA-BoFs of `points` (working vertex ids) from the soft assignments `theta`
/// (`n x k`, working numbering) and the geodesic diameter: `points.len() x bof_len(k)`.
/// Parallel over anchors, then over points; the same bits whatever the thread count.
pub fn lgabof(
    mesh: &Mesh,
    theta: &[f64],
    k: usize,
    diameter: f64,
    points: &[u32],
    params: &LgaBofParams,
) -> Result<Vec<f32>> {
    params.validate()?;
    let n = mesh.vertex_count();
    if k == 0 || theta.len() != n * k {
        return Err(Error::InvalidArgument(format!(
            "soft assignments: {} values for {n} vertices and {k} words",
            theta.len()
        )));
    }
    if !(diameter.is_finite() && diameter > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "geodesic diameter {diameter} must be positive"
        )));
    }
    if let Some(&p) = points.iter().find(|&&p| p as usize >= n) {
        return Err(Error::InvalidArgument(format!(
            "feature point {p} is out of range (the mesh has {n} vertices)"
        )));
    }
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let radius = params.radius * diameter;
    let anchors = anchor_count(mesh, params, diameter);
    let marches = mesh.anchor_marches(anchors, points, radius)?;
    let decay = params.k_gd / diameter;
    // The kernel of every march value, once (balls share the anchors).
    let kernel: Vec<f32> = marches
        .entries()
        .par_iter()
        .with_min_len(4096)
        .map(|&(_, g)| (-decay * g as f64).exp() as f32)
        .collect();
    let ball = BallGeometry {
        marches: &marches,
        kernel: &kernel,
        // A ball vertex lies within r of the centre, an anchor whose cell meets the
        // ball within r + rho; the slack covers the f32 rounding of the march order.
        reach_past_centre: radius * (1.0 + 1e-5),
        anchor_bound: (radius + marches.fps.covering_radius) * (1.0 + 1e-5),
    };
    let mass = &mesh.operators().mass;
    let geo = mesh.local_geodesics();
    let sparse = SparseTheta::new(theta, k);
    let rows: Vec<Vec<f32>> = points
        .par_iter()
        .map_init(
            || Scratch {
                ws: geo.workspace(),
                local: vec![u32::MAX; n],
                cell: vec![u32::MAX; anchors],
                cells: Vec::new(),
                a: Vec::new(),
                e: Vec::new(),
                phi: Vec::new(),
            },
            |s, &p| {
                geo.march(&mut s.ws, &[(p, 0.0)], radius)?;
                Ok(ball_bof(&ball, &sparse, k, mass, params.weighting, s))
            },
        )
        .collect::<Result<_>>()?;
    Ok(rows.concat())
}

/// What every ball reads: the anchor marches, their kernel values, and the bounds that
/// let a ball read only the start of each march.
struct BallGeometry<'a> {
    marches: &'a AnchorMarches,
    kernel: &'a [f32],
    reach_past_centre: f64,
    anchor_bound: f64,
}

/// The non-zero shares of each vertex's soft assignment (compressed rows): a vertex
/// effectively uses about two words, so the per-ball products skip the other 98.
struct SparseTheta {
    offsets: Vec<usize>,
    words: Vec<u32>,
    shares: Vec<f64>,
}

impl SparseTheta {
    fn new(theta: &[f64], k: usize) -> SparseTheta {
        let mut t = SparseTheta {
            offsets: vec![0],
            words: Vec::new(),
            shares: Vec::new(),
        };
        for row in theta.chunks_exact(k) {
            for (c, &x) in row.iter().enumerate() {
                if x != 0.0 {
                    t.words.push(c as u32);
                    t.shares.push(x);
                }
            }
            t.offsets.push(t.words.len());
        }
        t
    }

    fn row(&self, v: u32) -> (&[u32], &[f64]) {
        let (a, b) = (self.offsets[v as usize], self.offsets[v as usize + 1]);
        (&self.words[a..b], &self.shares[a..b])
    }
}

/// The LGA-BoF of the ball that `s.ws` holds (its last march).
fn ball_bof(
    geometry: &BallGeometry,
    theta: &SparseTheta,
    k: usize,
    mass: &[f64],
    weighting: BofWeighting,
    s: &mut Scratch,
) -> Vec<f32> {
    let marches = geometry.marches;
    let verts = s.ws.accepted();
    let m = verts.len();
    let owner = &marches.fps.owner;
    s.cells.clear();
    for (j, &v) in verts.iter().enumerate() {
        s.local[v as usize] = j as u32;
        let a = owner[v as usize];
        if s.cell[a as usize] == u32::MAX {
            s.cell[a as usize] = s.cells.len() as u32;
            s.cells.push(a);
        }
    }
    let q = s.cells.len();
    // E (m x q): the kernel of each cell's anchor march at the ball's vertices (every
    // one is within the march's reach; see AnchorMarches). A march lists vertices
    // nearest first, and a ball vertex is within d(anchor, centre) + r of the anchor,
    // so each march is read only that far.
    s.e.clear();
    s.e.resize(m * q, 0.0);
    for (c, &a) in s.cells.iter().enumerate() {
        let to_centre = s.ws.distance(marches.fps.samples[a as usize]);
        let bound = (to_centre.min(geometry.anchor_bound) + geometry.reach_past_centre) as f32;
        let (entries, first) = marches.march_of(a).expect("cells near a ball are marched");
        for (&(v, g), &kv) in entries.iter().zip(&geometry.kernel[first..]) {
            if g > bound {
                break;
            }
            let j = s.local[v as usize];
            if j != u32::MAX {
                s.e[j as usize * q + c] = kv as f64;
            }
        }
    }
    // G (k x q) = sum_i w_i theta_i E(i, .), Phi (q x k): the weighted shares summed
    // per anchor cell; both from the non-zero shares only.
    s.a.clear();
    s.a.resize(k * q, 0.0);
    s.phi.clear();
    s.phi.resize(q * k, 0.0);
    for (j, &v) in verts.iter().enumerate() {
        let w = match weighting {
            BofWeighting::Area => mass[v as usize],
            BofWeighting::Plain => 1.0,
        };
        let cell = s.cell[owner[v as usize] as usize] as usize * k;
        let e_row = &s.e[j * q..(j + 1) * q];
        let (words, shares) = theta.row(v);
        for (&c, &x) in words.iter().zip(shares) {
            let wx = w * x;
            s.phi[cell + c as usize] += wx;
            let g_row = &mut s.a[c as usize * q..(c as usize + 1) * q];
            for (g, &e) in g_row.iter_mut().zip(e_row) {
                *g += wx * e;
            }
        }
    }
    for &v in verts {
        s.local[v as usize] = u32::MAX;
    }
    for &a in &s.cells {
        s.cell[a as usize] = u32::MAX;
    }
    let g = MatRef::from_row_major_slice(&s.a, k, q);
    let phi = MatRef::from_row_major_slice(&s.phi, q, k);
    let mut v = Mat::<f64>::zeros(k, k);
    gemm(v.as_mut(), Accum::Replace, g, phi, 1.0);
    let mut out = Vec::with_capacity(bof_len(k));
    let mut largest = 0.0f64;
    for r in 0..k {
        for c in r..k {
            let x = 0.5 * (v[(r, c)] + v[(c, r)]);
            largest = largest.max(x);
            out.push(x);
        }
    }
    // largest > 0: every weight, assignment row (sums to 1) and kernel value at the
    // diagonal cell pairs is positive. Entries below FLUSH of the largest become 0:
    // they are below f32's resolution next to it, and as products of two tiny shares
    // they reach 1e-35 and less, where a network's f32 products turn subnormal and run
    // many times slower.
    out.iter()
        .map(|&x| {
            let y = x / largest;
            if y < FLUSH {
                0.0
            } else {
                y as f32
            }
        })
        .collect()
}
