//! The discrete Laplace–Beltrami operator of a mesh: the cotangent stiffness matrix `L`
//! and the lumped (barycentric) mass matrix `M`, so that `L phi = lambda M phi` is the
//! eigenproblem of the spectrum.
//!
//! Sign convention: `L` is positive semi-definite, `L_ij = -(cot a_ij + cot b_ij) / 2` on
//! an edge and `L_ii = -sum_j L_ij`. (libigl's `cotmatrix` is the negative of this.)
//!
//! Two operators ([`Laplacian`]): the mesh's own cotangent Laplacian ([`Mesh::operators`],
//! what the features and every other layer use) and the intrinsic Delaunay Laplacian of
//! Sharp and Crane 2020 ([`intrinsic`], [`Mesh::operators_of`]), the same construction
//! on the intrinsic Delaunay triangulation of the mesh's tufted cover.

pub mod intrinsic;
#[cfg(test)]
mod intrinsic_tests;

use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use rayon::prelude::*;

use crate::error::Result;
use crate::mesh::Mesh;

/// Which discrete Laplace–Beltrami operator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Laplacian {
    /// The cotangent stiffness and barycentric lumped mass of the mesh's own
    /// triangulation ([`Mesh::operators`]), cotangents clamped by [`COT_CLAMP`].
    #[default]
    Cotan,
    /// The same on the intrinsic Delaunay triangulation of the mesh's tufted cover,
    /// with intrinsic mollification ([`intrinsic`]; Sharp and Crane 2020, the
    /// `robust-laplacian` package's `mesh_laplacian`).
    IntrinsicDelaunay,
}

/// Cotangents are clamped to `[-COT_CLAMP, COT_CLAMP]` (an angle of about 1e-5 rad, or
/// within 1e-5 rad of pi), so a sliver triangle gives large but finite weights rather
/// than Inf or NaN.
pub const COT_CLAMP: f64 = 1e5;

/// `L` and the diagonal of `M`, in the mesh's working numbering.
pub struct Operators {
    /// Symmetric `n x n` cotangent stiffness, stored in full (both triangles), rows
    /// sorted within each column, diagonal present.
    pub stiffness: SparseColMat<usize, f64>,
    /// Lumped mass: a third of the area of each incident triangle.
    pub mass: Vec<f64>,
}

/// The mesh's cache slot of its operators ([`Mesh::operators`]).
#[derive(Default)]
struct OperatorsCache(std::sync::OnceLock<Operators>);

/// The mesh's cache slot of its intrinsic Delaunay operators (a slot of its own, so
/// that [`Mesh::operators`] stays the cotangent one).
#[derive(Default)]
struct IntrinsicCache(std::sync::OnceLock<std::result::Result<Operators, crate::Error>>);

impl Mesh {
    /// The cotangent stiffness matrix and lumped mass, built on first use and cached.
    pub fn operators(&self) -> &Operators {
        self.cache::<OperatorsCache>()
            .0
            .get_or_init(|| Operators::new(self))
    }

    /// The operators of `kind`, built on first use and cached (each kind in a slot of
    /// its own; [`Laplacian::Cotan`] is [`Mesh::operators`]). The intrinsic one fails
    /// only if its flip loop runs out (`Error::Numerical`), and keeps failing.
    pub fn operators_of(&self, kind: Laplacian) -> Result<&Operators> {
        match kind {
            Laplacian::Cotan => Ok(self.operators()),
            Laplacian::IntrinsicDelaunay => self
                .cache::<IntrinsicCache>()
                .0
                .get_or_init(|| Operators::intrinsic_delaunay(self, intrinsic::MOLLIFY_FACTOR))
                .as_ref()
                .map_err(Clone::clone),
        }
    }
}

/// A sparse matrix in compressed sparse row form, in the caller's vertex numbering.
#[derive(Debug, Clone, PartialEq)]
pub struct CsrMatrix {
    /// Rows and columns (the matrix is square).
    pub n: usize,
    /// `n + 1` offsets: row `i`'s entries are `row_ptr[i]..row_ptr[i + 1]`.
    pub row_ptr: Vec<usize>,
    /// Column index of each stored entry.
    pub col_idx: Vec<u32>,
    /// Value of each stored entry.
    pub values: Vec<f64>,
}

/// Half the clamped cotangent of each corner of a triangle, in corner order.
fn half_cotangents(p: [[f64; 3]; 3]) -> [f64; 3] {
    use crate::mesh::geometry::{cross, dot, norm, sub};
    let mut out = [0.0; 3];
    for c in 0..3 {
        let u = sub(p[(c + 1) % 3], p[c]);
        let v = sub(p[(c + 2) % 3], p[c]);
        let sin_scaled = norm(cross(u, v));
        let cot = dot(u, v) / sin_scaled.max(f64::MIN_POSITIVE);
        out[c] = 0.5 * cot.clamp(-COT_CLAMP, COT_CLAMP);
    }
    out
}

impl Operators {
    pub(crate) fn new(mesh: &Mesh) -> Operators {
        let positions = mesh.positions();
        let triangles = mesh.triangles();
        let edges = mesh.edges();
        let n = positions.len();

        let corner_weights: Vec<[f64; 3]> = triangles
            .par_iter()
            .map(|t| half_cotangents(t.map(|v| positions[v as usize])))
            .collect();
        // Serial accumulation keeps the sum order, hence the bits, independent of threads.
        let mut edge_weight = vec![0.0; edges.len()];
        for (opposite, w) in mesh.triangle_edges().iter().zip(&corner_weights) {
            for c in 0..3 {
                edge_weight[opposite[c] as usize] += w[c];
            }
        }

        let stiffness = assemble(n, edges, &edge_weight);

        let mut mass = vec![0.0; n];
        for (t, &a) in triangles.iter().zip(mesh.face_areas()) {
            for &v in t {
                mass[v as usize] += a / 3.0;
            }
        }
        Operators { stiffness, mass }
    }

    /// The intrinsic Delaunay operators with mollification `mollify_factor` (relative
    /// to the mean edge length; [`intrinsic`]).
    pub(crate) fn intrinsic_delaunay(mesh: &Mesh, mollify_factor: f64) -> Result<Operators> {
        let parts = intrinsic::intrinsic_delaunay(mesh, mollify_factor)?;
        let n = mesh.vertex_count();
        Ok(Operators {
            stiffness: assemble(n, &parts.edges, &parts.weights),
            mass: parts.mass,
        })
    }

    /// Stored entries of `L` (its CSR and CSC forms have the same count).
    pub fn stiffness_nnz(&self) -> usize {
        self.stiffness.symbolic().col_ptr()[self.stiffness.ncols()]
    }
}

/// The symmetric `n x n` matrix with `-weights[e]` on edge `edges[e]` and the diagonal
/// that makes each row sum to 0. `edges` sorted, each `(i, j)` with `i < j`, no repeats.
fn assemble(n: usize, edges: &[[u32; 2]], edge_weight: &[f64]) -> SparseColMat<usize, f64> {
    // Column layout: rows below the diagonal (from edges (i, v), i < v), the
    // diagonal, then rows above it (from edges (v, k), v < k). Edges are sorted, so
    // both runs arrive in increasing order.
    let mut below = vec![0usize; n];
    let mut degree = vec![0usize; n];
    for e in edges {
        below[e[1] as usize] += 1;
        degree[e[0] as usize] += 1;
        degree[e[1] as usize] += 1;
    }
    let mut col_ptr = vec![0usize; n + 1];
    for v in 0..n {
        col_ptr[v + 1] = col_ptr[v] + degree[v] + 1;
    }
    let nnz = col_ptr[n];
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0; nnz];
    let mut next_below: Vec<usize> = col_ptr[..n].to_vec();
    let mut next_above: Vec<usize> = (0..n).map(|v| col_ptr[v] + below[v] + 1).collect();
    let mut diagonal = vec![0.0; n];
    for (e, &[i, j]) in edges.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        let w = edge_weight[e];
        row_idx[next_above[i]] = j;
        values[next_above[i]] = -w;
        next_above[i] += 1;
        row_idx[next_below[j]] = i;
        values[next_below[j]] = -w;
        next_below[j] += 1;
        diagonal[i] += w;
        diagonal[j] += w;
    }
    for v in 0..n {
        let slot = col_ptr[v] + below[v];
        row_idx[slot] = v;
        values[slot] = diagonal[v];
    }
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(symbolic, values)
}

impl Mesh {
    /// `L` in the caller's numbering: `input_vertex_count()` rows, empty rows for
    /// left-out vertices, column indices sorted within each row.
    pub fn stiffness_csr(&self) -> CsrMatrix {
        let ops = self.operators();
        let n = self.input_vertex_count();
        let nnz = ops.stiffness_nnz();
        let mut m = CsrMatrix {
            n,
            row_ptr: vec![0; n + 1],
            col_idx: vec![0; nnz],
            values: vec![0.0; nnz],
        };
        self.write_stiffness_csr(&mut m.row_ptr, &mut m.col_idx, &mut m.values);
        m
    }

    /// Fills caller-provided CSR arrays of `L` in the caller's numbering.
    /// `row_ptr` has `input_vertex_count() + 1` entries; the others `stiffness_nnz()`.
    pub fn write_stiffness_csr(
        &self,
        row_ptr: &mut [usize],
        col_idx: &mut [u32],
        values: &mut [f64],
    ) {
        let ops = self.operators();
        let l = &ops.stiffness;
        let (cp, ri, val) = (l.symbolic().col_ptr(), l.symbolic().row_idx(), l.val());
        assert_eq!(
            row_ptr.len(),
            self.input_vertex_count() + 1,
            "row_ptr length"
        );
        assert_eq!(col_idx.len(), ops.stiffness_nnz(), "col_idx length");
        assert_eq!(values.len(), ops.stiffness_nnz(), "values length");
        let to_input = self.to_input();
        let mut at = 0;
        row_ptr[0] = 0;
        for input in 0..self.input_vertex_count() {
            if let Some(w) = self.working_index(input) {
                // L is symmetric, so working column w is working row w. The working
                // numbering is increasing in the caller's, so the columns stay sorted.
                let (start, end) = (cp[w as usize], cp[w as usize + 1]);
                for k in start..end {
                    col_idx[at] = to_input[ri[k]];
                    values[at] = val[k];
                    at += 1;
                }
            }
            row_ptr[input + 1] = at;
        }
    }

    /// The diagonal of `M` in the caller's numbering, NaN for left-out vertices.
    pub fn mass_diagonal(&self) -> Vec<f64> {
        self.scatter_to_input(&self.operators().mass, 1)
    }
}
