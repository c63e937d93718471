//! The test fixtures of the signatures: small meshes and their eigenpairs from a dense
//! solve of `M^-1/2 L M^-1/2`, so the tests check the signatures, not an iterative
//! eigensolver.

use super::*;
use crate::shapes;
use crate::Mesh;
use faer::{Mat, Side};

/// The first `k` eigenpairs of `L phi = lambda M phi`, by a dense solve.
pub(super) struct Dense {
    pub(super) evals: Vec<f64>,
    pub(super) evecs: Vec<f64>,
    pub(super) n: usize,
    pub(super) mass: Vec<f64>,
    pub(super) area: f64,
}

impl Dense {
    pub(super) fn new(mesh: &Mesh, k: usize) -> Dense {
        let ops = mesh.operators();
        let n = mesh.vertex_count();
        let k = k.min(n);
        let isq: Vec<f64> = ops.mass.iter().map(|m| 1.0 / m.sqrt()).collect();
        let l = &ops.stiffness;
        let sym = l.symbolic();
        let (cp, ri, v) = (sym.col_ptr(), sym.row_idx(), l.val());
        let mut a = Mat::<f64>::zeros(n, n);
        for j in 0..n {
            for p in cp[j]..cp[j + 1] {
                let i = ri[p];
                a[(i, j)] = v[p] * isq[i] * isq[j];
            }
        }
        let evd = a.self_adjoint_eigen(Side::Lower).expect("dense eigensolve");
        let s = evd.S().column_vector();
        let u = evd.U();
        let evals = (0..k).map(|c| s[c]).collect();
        let mut evecs = vec![0.0; n * k];
        for i in 0..n {
            for c in 0..k {
                evecs[i * k + c] = u[(i, c)] * isq[i];
            }
        }
        Dense {
            evals,
            evecs,
            n,
            mass: ops.mass.clone(),
            area: mesh.total_area(),
        }
    }
    pub(super) fn pairs(&self) -> EigenpairsRef<'_> {
        EigenpairsRef {
            eigenvalues: &self.evals,
            eigenvectors: &self.evecs,
            n: self.n,
        }
    }
    /// The first `k` pairs.
    pub(super) fn first(&self, k: usize) -> Dense {
        let kk = self.evals.len();
        Dense {
            evals: self.evals[..k].to_vec(),
            evecs: (0..self.n)
                .flat_map(|i| self.evecs[i * kk..][..k].to_vec())
                .collect(),
            n: self.n,
            mass: self.mass.clone(),
            area: self.area,
        }
    }
    /// The exact eigenpairs of the same mesh scaled by `s`: `lambda / s^2`, `phi / s`.
    pub(super) fn scaled(&self, s: f64) -> Dense {
        Dense {
            evals: self.evals.iter().map(|l| l / (s * s)).collect(),
            evecs: self.evecs.iter().map(|p| p / s).collect(),
            n: self.n,
            mass: self.mass.iter().map(|m| m * s * s).collect(),
            area: self.area * s * s,
        }
    }
}

/// The bumpy sphere (642 vertices) and its first 101 pairs, solved once.
pub(super) fn bumpy() -> &'static (Mesh, Dense) {
    static CELL: std::sync::OnceLock<(Mesh, Dense)> = std::sync::OnceLock::new();
    CELL.get_or_init(|| {
        let m = mesh(bumpy_sphere(3, 1.0));
        let d = Dense::new(&m, 101);
        (m, d)
    })
}

/// The bumpy sphere scaled by 10, as a new mesh, and its first 100 pairs.
pub(super) fn bumpy_times_ten() -> &'static Dense {
    static CELL: std::sync::OnceLock<Dense> = std::sync::OnceLock::new();
    CELL.get_or_init(|| Dense::new(&mesh(bumpy_sphere(3, 10.0)), 100))
}

pub(super) fn mesh(arrays: shapes::Arrays) -> Mesh {
    Mesh::new(&arrays.0, &arrays.1).expect("valid mesh")
}

/// An icosphere with each vertex's radius jittered by up to +-5% (deterministic):
/// no symmetry, so no degenerate eigenvalue straddles the cut at `k`.
pub(super) fn bumpy_sphere(subdivisions: usize, scale: f64) -> shapes::Arrays {
    let (mut p, t) = shapes::icosphere(subdivisions);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for v in p.chunks_exact_mut(3) {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let r = 1.0 + 0.05 * ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
        for c in v.iter_mut() {
            *c *= r * scale;
        }
    }
    (p, t)
}

pub(super) fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

pub(super) fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}
