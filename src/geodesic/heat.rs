//! Global geodesic distance by the heat method (Crane, Weischedel & Wardetzky,
//! "Geodesics in heat", ToG 2013).
//!
//! Per field: (1) diffuse heat from the sources for one backward-Euler step,
//! `(M + t L) u = delta`; (2) on each triangle take the unit vector `X = -grad u / |grad u|`;
//! (3) solve the Poisson problem `L phi = b`, `b_i = sum_f A_f X_f . grad(hat_i)` (the
//! weak divergence, which is exactly the right-hand side of `min ||grad phi - X||^2`);
//! (4) shift `phi` so it is zero at the sources.
//!
//! # Choices
//!
//! - **Time step** `t = m h^2`, `h` the mean edge length, `m` =
//!   [`HeatParams::time_factor`] (1 by default, as in Crane's paper, libigl and
//!   geometry-central). Larger `m` smooths the field (less accurate near features, more
//!   robust on noisy meshes).
//! - **Boundaries**: on a mesh with a boundary the heat is the average of the Neumann
//!   solution (natural boundary, `M + t L` as is) and the Dirichlet one (`u = 0` on the
//!   boundary, boundary rows and columns eliminated), as Crane recommends: Neumann alone
//!   makes the isolines meet the boundary at right angles, Dirichlet alone makes them
//!   run along it, and the average is close to the truth in between (grid test, source
//!   in the middle of an edge: largest error along that edge 2.7%, potpourri3d's
//!   Neumann-only 14.8%). A source on
//!   the boundary would be wiped out by `u = 0` (libigl's behaviour); here the Dirichlet
//!   value at a boundary source is fixed to its Neumann heat instead, so the two
//!   solutions stay on one scale. The Dirichlet factor exists only when the mesh has a
//!   boundary.
//! - **Poisson step**: `L` is singular (constants). Instead of a regularization
//!   `L + eps M`, which biases every field by `eps / lambda_1`, one vertex (vertex 0) is
//!   pinned: its row and column are replaced by the identity. The divergence sums to zero
//!   (up to rounding), so the pinned system's solution is the exact least-squares
//!   potential up to a constant, which step (4) removes anyway.
//! - **Normalization guard**: far from the sources `u` can be as small as 1e-300, where
//!   `|grad u|^2` underflows to 0 and a naive normalization gives NaN (geometry-central
//!   #36). The per-triangle differences of `u` are first divided by the larger of the
//!   two in magnitude, which leaves the direction unchanged and the length in
//!   a range where squaring is safe; a triangle whose differences are below the smallest
//!   normal double (they have lost their significant bits: the heat itself has
//!   underflowed there) gets `X = 0`, i.e. it does not constrain the potential, and the
//!   Poisson solve fills it in smoothly from its neighbours. A non-finite value that
//!   still reached a field would be an [`Error::Numerical`], never a silent 0. The limit
//!   that remains is the heat's own range: at `t = h^2` it falls by about 0.42 decades
//!   per edge, so beyond roughly 700 edges from every source it is exactly 0 and the
//!   field goes flat there (potpourri3d's, which normalizes naively, breaks down at
//!   about 390 edges on the same strip). A larger time factor reaches farther.
//! - **Mass**: the heat step uses the lumped mass of [`crate::Operators`]. The
//!   consistent (Galerkin) mass, geometry-central's choice, was tried and measured worse
//!   on the flat-grid test (3.0% against 1.5% mean relative error at 64 x 64).
//! - **Shift and clamp**: with one source, `d = phi - phi(s)`. With a set of sources in
//!   one field, `d = phi - mean_s phi(s)` (the minimum or per-source shift would fold
//!   values, CGAL #9565); the sources are then set to exactly 0. Rounding and the
//!   method's error near a source can leave tiny negatives: they are clamped to 0.
//!
//! # Speed and determinism
//!
//! One symbolic analysis (AMD) serves every factor: `M + t L`, its Dirichlet variant and
//! the pinned `L` have the pattern of `L` (eliminated entries are stored zeros). faer
//! computes the simplicial `L L^T` factors; the triangular solves are done here, because
//! they are bound by streaming the factor from memory: fields are processed in blocks of
//! [`LANES`], stored vertex-major (`[f64; LANES]` per vertex, two cache lines), so one
//! pass over the factor serves the whole block with contiguous, vectorized updates
//! (faer's simplicial solve takes 4 strided columns per pass). Everything inside a block
//! stays in the factor's (AMD) vertex order, triangles included, so no permutation is
//! applied per solve; fields are gathered back to mesh order once, at the end. Blocks run
//! in parallel with rayon. Each lane's arithmetic is the same whatever the block width
//! and thread count, so a field's bits depend on the mesh and its sources only: the
//! single-source call and the blocked one agree exactly.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::linalg::cholesky::{Analysis, Factor};
use crate::mesh::Mesh;

/// Fields per block. CPU time per field, 400 sources, one thread (SCAPE 12.5k / TOSCA
/// david0 52k vertices): 4 lanes 0.45 / 4.6 ms, 8 lanes 0.33 / 2.9 ms, 16 lanes
/// 0.29 / 2.0 ms, 32 lanes 0.30 / 2.6 ms. Wider blocks also mean fewer blocks to share
/// among threads, so 16.
pub const LANES: usize = 16;

/// Parameters of [`HeatSolver::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct HeatParams {
    /// `m` in the time step `t = m h^2`, `h` the mean edge length. Must be finite and
    /// positive. 1 is the paper's value; raise it (e.g. to 10) for noisy meshes, or for
    /// meshes over ~700 edges across, where the heat underflows (see the module docs).
    pub time_factor: f64,
}

impl Default for HeatParams {
    fn default() -> Self {
        HeatParams { time_factor: 1.0 }
    }
}

/// Per triangle, what the gradient and the divergence need, in a 2D frame of the
/// triangle (corner 0 at the origin, corner 1 on the x axis). With `q_c` the corners,
/// `h_c = 2A grad(hat_c)`, the rotated opposite edge: `h1 = (y2, -x2)`, `h2 = (0, l)`,
/// `h0 = -(h1 + h2)`. The scale `2A` cancels in the normalized gradient, and the
/// divergence term `A X . grad(hat_c) = X . h_c / 2` needs no area. Corners are in the
/// factor's vertex order.
#[derive(Debug, Clone, Copy)]
struct FaceFrame {
    v: [u32; 3],
    h1x: f64,
    h1y: f64,
    h2y: f64,
}

/// Dirichlet heat factor and what a boundary source needs.
struct Dirichlet {
    factor: Factor,
    /// Per mesh vertex.
    is_boundary: Vec<bool>,
    /// Boundary vertices, in factor order.
    boundary_in_factor: Vec<u32>,
    /// `M + t L` in mesh order, in the pattern of `L`: the couplings a boundary source's
    /// fixed value moves to the right-hand side.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    heat_values: Vec<f64>,
}

/// Prefactored heat-method distance on one mesh. Build once, query many times;
/// `Send + Sync`, so one solver can serve many threads.
pub struct HeatSolver {
    n: usize,
    time_step: f64,
    /// Mesh vertex -> position in the factor's order.
    to_factor: Vec<u32>,
    /// Structure of the factors (shared by all of them) and the blocked solves.
    analysis: Analysis,
    faces: Vec<FaceFrame>,
    heat: Factor,
    poisson: Factor,
    dirichlet: Option<Dirichlet>,
    /// The Poisson step's pinned vertex, in factor order.
    pin: usize,
}

/// The Poisson step's pinned vertex (mesh order).
const PIN: usize = 0;

impl HeatSolver {
    /// Factors the heat and Poisson operators of `mesh` (and the Dirichlet heat operator
    /// when the mesh has a boundary).
    pub fn new(mesh: &Mesh, params: &HeatParams) -> Result<HeatSolver> {
        let m = params.time_factor;
        if !(m.is_finite() && m > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "heat method time factor {m}: it must be finite and positive"
            )));
        }
        let h = mesh.mean_edge_length();
        let time_step = m * h * h;
        if !(time_step.is_finite() && time_step > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "heat method time step {time_step} (factor {m}, mean edge length {h}) is not \
                 finite and positive"
            )));
        }
        let n = mesh.vertex_count();
        let ops = mesh.operators();
        let l = ops.stiffness.as_ref();
        let analysis = Analysis::new(l, "heat method")?;
        let (col_ptr, row_idx) = (analysis.input_col_ptr(), analysis.input_row_idx());
        let l_values = l.val();

        // M + t L.
        let mut heat_values: Vec<f64> = l_values.iter().map(|&x| time_step * x).collect();
        for j in 0..n {
            for k in col_ptr[j] as usize..col_ptr[j + 1] as usize {
                if row_idx[k] as usize == j {
                    heat_values[k] += ops.mass[j];
                }
            }
        }
        // L with vertex PIN replaced by the identity.
        let mut poisson_values = l_values.to_vec();
        eliminate(col_ptr, row_idx, &mut poisson_values, |v| v == PIN);

        let is_boundary = boundary_vertices(mesh);
        let has_boundary = is_boundary.iter().any(|&b| b);

        let to_factor = analysis.to_factor().to_vec();

        let factor = |values: &[f64], what: &str| -> Result<Factor> {
            analysis
                .factor(values)
                .map_err(|e| Error::Numerical(format!("heat method: Cholesky of {what}: {e}")))
        };
        let dirichlet_values = has_boundary.then(|| {
            let mut v = heat_values.clone();
            eliminate(col_ptr, row_idx, &mut v, |i| is_boundary[i]);
            v
        });
        let ((heat, poisson), dirichlet_factor) = rayon::join(
            || {
                rayon::join(
                    || factor(&heat_values, "M + t L"),
                    || factor(&poisson_values, "the pinned L"),
                )
            },
            || dirichlet_values.map(|v| factor(&v, "the Dirichlet M + t L")),
        );
        let (heat, poisson) = (heat?, poisson?);
        let dirichlet = match dirichlet_factor {
            Some(f) => {
                let mut boundary_in_factor: Vec<u32> = (0..n)
                    .filter(|&v| is_boundary[v])
                    .map(|v| to_factor[v])
                    .collect();
                boundary_in_factor.sort_unstable();
                Some(Dirichlet {
                    factor: f?,
                    is_boundary,
                    boundary_in_factor,
                    col_ptr: col_ptr.to_vec(),
                    row_idx: row_idx.to_vec(),
                    heat_values,
                })
            }
            None => None,
        };

        let positions = mesh.positions();
        let mut faces: Vec<FaceFrame> = mesh
            .triangles()
            .par_iter()
            .map(|&t| {
                let mut f = face_frame(t, positions);
                f.v = f.v.map(|v| to_factor[v as usize]);
                f
            })
            .collect();
        // Visit triangles in the factor's order too, for locality of the lane rows.
        faces.sort_by_key(|f| *f.v.iter().min().expect("three corners"));
        Ok(HeatSolver {
            n,
            time_step,
            pin: to_factor[PIN] as usize,
            to_factor,
            analysis,
            faces,
            heat,
            poisson,
            dirichlet,
        })
    }

    /// Vertices of the mesh the solver was built on (the length of a field).
    pub fn vertex_count(&self) -> usize {
        self.n
    }

    /// The time step `t = m h^2` in use.
    pub fn time_step(&self) -> f64 {
        self.time_step
    }

    /// Whether the heat is the Neumann/Dirichlet average (the mesh has a boundary).
    pub fn has_boundary(&self) -> bool {
        self.dirichlet.is_some()
    }

    /// Distance from every vertex to the nearest of `sources` (working indices), one
    /// field with all sources heated at once. Repeated sources count once.
    pub fn distance(&self, sources: &[u32]) -> Result<Vec<f64>> {
        self.check_sources(sources)?;
        let mut set = sources.to_vec();
        set.sort_unstable();
        set.dedup();
        let mut out = vec![0.0; self.n];
        let mut ws = Workspace::<1>::new(self);
        self.solve_block(&[&set], &mut ws, &mut out)?;
        Ok(out)
    }

    /// One distance field per source: row-major `sources.len() x n`, row `k` the
    /// distance from `sources[k]`.
    pub fn distances_from_each(&self, sources: &[u32]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; sources.len() * self.n];
        self.distances_from_each_into(sources, &mut out)?;
        Ok(out)
    }

    /// As [`HeatSolver::distances_from_each`], into a caller's `sources.len() x n`
    /// row-major buffer (no allocation of the result).
    pub fn distances_from_each_into(&self, sources: &[u32], out: &mut [f64]) -> Result<()> {
        self.check_sources(sources)?;
        let n = self.n;
        if out.len() != sources.len() * n {
            return Err(Error::BufferTooSmall(format!(
                "the output holds {} values; {} sources x {n} vertices need {}",
                out.len(),
                sources.len(),
                sources.len() * n
            )));
        }
        // A workspace per rayon work item, reused across the blocks it takes. Every
        // block fails alike if any does (a factor gone bad), so which one reports does
        // not matter.
        out.par_chunks_mut(LANES * n)
            .zip(sources.par_chunks(LANES))
            .try_for_each_init(
                || Workspace::<LANES>::new(self),
                |ws, (rows, block)| {
                    let sets: Vec<&[u32]> = block.chunks(1).collect();
                    self.solve_block(&sets, ws, rows)
                },
            )
    }

    fn check_sources(&self, sources: &[u32]) -> Result<()> {
        if sources.is_empty() {
            return Err(Error::InvalidArgument(
                "geodesic distance: the source list is empty".into(),
            ));
        }
        if let Some(&bad) = sources.iter().find(|&&s| s as usize >= self.n) {
            return Err(Error::InvalidArgument(format!(
                "geodesic distance: source vertex {bad} is out of range (the mesh has {} \
                 vertices)",
                self.n
            )));
        }
        Ok(())
    }

    /// One field per entry of `sets` (at most `W`, each a non-empty, valid source set),
    /// written to the rows of `out` (`sets.len() x n`, row-major, mesh order). Unused
    /// lanes carry zero heat, hence zero fields, and are not read.
    fn solve_block<const W: usize>(
        &self,
        sets: &[&[u32]],
        ws: &mut Workspace<W>,
        out: &mut [f64],
    ) -> Result<()> {
        let n = self.n;
        let k = sets.len();
        debug_assert!(k <= W);
        let to_factor = |v: u32| self.to_factor[v as usize] as usize;

        // 1. Heat: a unit at each source.
        ws.u.fill([0.0; W]);
        for (j, set) in sets.iter().enumerate() {
            for &s in *set {
                ws.u[to_factor(s)][j] = 1.0;
            }
        }
        if let Some(d) = &self.dirichlet {
            ws.u_d.copy_from_slice(&ws.u);
            self.solve(&self.heat, &mut ws.u);
            // Boundary rows carry the prescribed values: 0, or the Neumann heat at a
            // boundary source, whose couplings move to the interior rows.
            for &b in &d.boundary_in_factor {
                ws.u_d[b as usize] = [0.0; W];
            }
            for (j, set) in sets.iter().enumerate() {
                for &s in *set {
                    let s = s as usize;
                    if !d.is_boundary[s] {
                        continue;
                    }
                    let g = ws.u[to_factor(s as u32)][j];
                    ws.u_d[to_factor(s as u32)][j] = g;
                    for p in d.col_ptr[s] as usize..d.col_ptr[s + 1] as usize {
                        let i = d.row_idx[p];
                        if !d.is_boundary[i as usize] {
                            ws.u_d[to_factor(i)][j] -= d.heat_values[p] * g;
                        }
                    }
                }
            }
            self.solve(&d.factor, &mut ws.u_d);
            for (x, y) in ws.u.iter_mut().zip(&ws.u_d) {
                for l in 0..W {
                    x[l] = 0.5 * (x[l] + y[l]);
                }
            }
        } else {
            self.solve(&self.heat, &mut ws.u);
        }

        // 2-3. Normalized gradient and its divergence; then the potential.
        ws.b.fill([0.0; W]);
        divergence_of_unit_gradient(&self.faces, &ws.u, &mut ws.b);
        ws.b[self.pin] = [0.0; W];
        self.solve(&self.poisson, &mut ws.b);

        // 4. Shift, clamp, back to mesh order.
        let phi = &ws.b;
        if !phi.iter().all(|x| x[..k].iter().all(|v| v.is_finite())) {
            return Err(Error::Numerical(
                "heat method: the Poisson solve gave a non-finite potential".into(),
            ));
        }
        let mut offset = [0.0; W];
        for (j, set) in sets.iter().enumerate() {
            offset[j] = set.iter().map(|&s| phi[to_factor(s)][j]).sum::<f64>() / set.len() as f64;
        }
        for (v, &f) in self.to_factor.iter().enumerate() {
            let x = &phi[f as usize];
            for j in 0..k {
                let d = x[j] - offset[j];
                out[j * n + v] = if d > 0.0 { d } else { 0.0 };
            }
        }
        for (j, set) in sets.iter().enumerate() {
            for &s in *set {
                out[j * n + s as usize] = 0.0;
            }
        }
        Ok(())
    }

    /// `x <- A^-1 x` for `W` right-hand sides at once (see [`crate::linalg::cholesky`]).
    fn solve<const W: usize>(&self, factor: &Factor, x: &mut [[f64; W]]) {
        self.analysis.solve_block(factor, x);
    }
}

/// A block's buffers, vertex-major in the factor's order, allocated once per rayon work
/// item, not per source.
struct Workspace<const W: usize> {
    u: Vec<[f64; W]>,
    u_d: Vec<[f64; W]>,
    b: Vec<[f64; W]>,
}

impl<const W: usize> Workspace<W> {
    fn new(solver: &HeatSolver) -> Workspace<W> {
        let n = solver.n;
        let u_d = if solver.dirichlet.is_some() {
            vec![[0.0; W]; n]
        } else {
            Vec::new()
        };
        Workspace {
            u: vec![[0.0; W]; n],
            u_d,
            b: vec![[0.0; W]; n],
        }
    }
}

/// `b_i += sum_f A_f X_f . grad(hat_i)`, `X = -grad u / |grad u|`, with the underflow
/// guard of the module docs, for `W` fields at once. Branch-free per lane (the guards
/// are selects) so the lane loop vectorizes. Serial over triangles: the accumulation
/// order, hence the bits, is fixed.
fn divergence_of_unit_gradient<const W: usize>(
    faces: &[FaceFrame],
    u: &[[f64; W]],
    b: &mut [[f64; W]],
) {
    for f in faces {
        let [a, c1, c2] = f.v.map(|v| v as usize);
        let (ua, u1, u2) = (&u[a], &u[c1], &u[c2]);
        let mut out1 = [0.0; W];
        let mut out2 = [0.0; W];
        for l in 0..W {
            let d1 = u1[l] - ua[l];
            let d2 = u2[l] - ua[l];
            let s = d1.abs().max(d2.abs());
            // Subnormal differences carry too few bits to give a direction (and 1 / s
            // would overflow); the comparison is also false for NaN.
            let r = if (f64::MIN_POSITIVE..f64::INFINITY).contains(&s) {
                1.0 / s
            } else {
                0.0
            };
            let (d1, d2) = (d1 * r, d2 * r);
            // 2A grad u / s, in the face frame (h2 has no x component).
            let gx = d1 * f.h1x;
            let gy = d1 * f.h1y + d2 * f.h2y;
            let norm = (gx * gx + gy * gy).sqrt();
            // X / 2.
            let scale = if norm > 0.0 { -0.5 / norm } else { 0.0 };
            let (xx, xy) = (gx * scale, gy * scale);
            out1[l] = xx * f.h1x + xy * f.h1y;
            out2[l] = xy * f.h2y;
        }
        for l in 0..W {
            b[a][l] -= out1[l] + out2[l];
        }
        for l in 0..W {
            b[c1][l] += out1[l];
        }
        for l in 0..W {
            b[c2][l] += out2[l];
        }
    }
}

fn face_frame(t: [u32; 3], positions: &[[f64; 3]]) -> FaceFrame {
    let [p0, p1, p2] = t.map(|v| positions[v as usize]);
    let e1 = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
    let e2 = [p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]];
    let l = (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]).sqrt();
    let cross = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    let twice_area = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
    if !(l > 0.0 && twice_area > 0.0 && twice_area.is_finite()) {
        // Cleaning drops zero-area triangles; should one slip through, it carries no
        // gradient rather than an infinite one.
        return FaceFrame {
            v: t,
            h1x: 0.0,
            h1y: 0.0,
            h2y: 0.0,
        };
    }
    let x2 = (e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2]) / l;
    let y2 = twice_area / l;
    FaceFrame {
        v: t,
        h1x: y2,
        h1y: -x2,
        h2y: l,
    }
}

/// Replaces the rows and columns of the selected vertices by the identity, keeping the
/// pattern (eliminated entries become stored zeros).
fn eliminate(col_ptr: &[u32], row_idx: &[u32], values: &mut [f64], fixed: impl Fn(usize) -> bool) {
    for j in 0..col_ptr.len() - 1 {
        let fj = fixed(j);
        for k in col_ptr[j] as usize..col_ptr[j + 1] as usize {
            let i = row_idx[k] as usize;
            if i == j {
                if fj {
                    values[k] = 1.0;
                }
            } else if fj || fixed(i) {
                values[k] = 0.0;
            }
        }
    }
}

/// Vertices on an edge that only one triangle uses.
fn boundary_vertices(mesh: &Mesh) -> Vec<bool> {
    let mut uses = vec![0u32; mesh.edges().len()];
    for opposite in mesh.triangle_edges() {
        for &e in opposite {
            uses[e as usize] += 1;
        }
    }
    let mut out = vec![false; mesh.vertex_count()];
    for (e, &c) in mesh.edges().iter().zip(&uses) {
        if c == 1 {
            out[e[0] as usize] = true;
            out[e[1] as usize] = true;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solver_is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<HeatSolver>();
    }
}
