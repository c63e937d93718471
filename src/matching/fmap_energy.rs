//! The energy-based start map of the dense map ([`super::dense::StartFit::Oriented`]):
//! the functional map `C` of size `k` minimizing, in the shapes' Laplace–Beltrami bases,
//!
//! ```text
//!   w_seeds   sum_i m_i |Phi_A[s_i] C - Phi_B[t_i]|^2          (the seeds)
//! + w_descr   |C D_B - D_A|^2                                   (descriptor preservation)
//! + w_lap     sum_ab mask(lambda_A[a], mu_B[b]) C_ab^2          (Laplacian commutativity)
//! + w_comm    sum_f |C X_B(f) - X_A(f) C|^2                     (descriptor-operator commutativity)
//! + w_orient  sum_f |C O_B(f) - O_A(f) C|^2                     (orientation preservation)
//! ```
//!
//! as in Ren, Poulenard, Liu and Ovsjanikov 2018 ("Continuous and orientation-preserving
//! correspondences via functional maps") and pyFM's `FunctionalMapping.fit`. `C` pulls
//! functions on `B` back to `A` (`Phi_A[x] C b ~ (g o T)(x)` for `g = Phi_B b`), so
//! `B`'s operators stand on its right and `A`'s on its left (pyFM's `C12` with shape 1
//! = `B`). The descriptors `f` are `WKS_ENERGIES`-energy wave kernel signatures of
//! each shape's own spectrum ([`crate::spectrum::signatures::wks`], pyFM's `auto_WKS`),
//! [`EnergyWeights::descriptors`] of the columns kept evenly, each centred and scaled to
//! unit `L2(M)` norm; `D = Phi^T M f` (`k x p`); `X(f) = Phi^T M diag(f) Phi`, the
//! multiplication by `f`; `O(f) = Phi^T M O_f Phi` with `O_f(g) = <n, grad f x grad g>`
//! per face, carried to the vertices by the area-weighted average of the faces around
//! each (pyFM's `get_orientation_op`, whose `1 / vertex area` the `M` cancels); the mask
//! is pyFM's default, the resolvent one of Ren et al. 2019 (`gamma = 0.5`, both spectra
//! divided by their largest eigenvalue).
//!
//! Every term is quadratic in `C`, so the energy is one linear least-squares problem in
//! the `k^2` entries of `C` (400 at `k = 20`): its normal equations are assembled
//! directly (the commutativity terms' Hessians from Kronecker identities, no `k^2 x k^2`
//! operator products) and solved by one Cholesky factorization. No iterative optimizer
//! (pyFM's L-BFGS) is needed: the solution is the exact minimizer. Each term's Hessian
//! is divided by its mean diagonal entry (the weights are the terms' relative
//! stiffnesses, independent of the meshes' scale and `k`), much as pyFM's
//! `canonical_taus` divide by the trace. With [`super::dense::DenseParams::trim`], the
//! seeds the first solution explains worst are dropped and the energy solved again, as
//! the seed-only start does.

use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, Side};

use super::zoomout::Basis;
use crate::error::{Error, Result};
use crate::spectrum::signatures::{wks, EigenpairsRef};
use crate::Mesh;

/// The energies of the wave kernel signature the descriptors are taken from (pyFM's
/// `n_descr` of its Quickstart, 100).
pub const WKS_ENERGIES: usize = 100;

/// The most descriptors [`EnergyWeights::descriptors`] takes.
pub const MAX_DESCRIPTORS: usize = WKS_ENERGIES;

/// The terms' weights of the energy-based start map (module docs). The defaults were
/// chosen on FAUST_r and SCAPE test pairs (docs/dense.md, "The orientation-preserving
/// start map").
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyWeights {
    /// The seeds' fit. Must be positive (the only term that pins the constant's image
    /// and the map's scale when the descriptors are centred). Default 0.3.
    pub seeds: f64,
    /// Descriptor preservation. Default 1.
    pub descriptors: f64,
    /// Laplacian commutativity (the resolvent mask). Default 1.
    pub laplacian: f64,
    /// Descriptor-operator (multiplicative) commutativity. Default 1.
    pub commutativity: f64,
    /// Orientation preservation. Default 1.
    pub orientation: f64,
    /// The number of WKS descriptors (of [`WKS_ENERGIES`], kept evenly), in
    /// `1..=MAX_DESCRIPTORS`. Default 16.
    pub descriptor_count: usize,
}

impl Default for EnergyWeights {
    fn default() -> Self {
        EnergyWeights {
            seeds: 0.3,
            descriptors: 1.0,
            laplacian: 1.0,
            commutativity: 1.0,
            orientation: 1.0,
            descriptor_count: 16,
        }
    }
}

impl EnergyWeights {
    /// Checks the weights (finite, non-negative, `seeds` positive) and the descriptor
    /// count; `Error::InvalidArgument` otherwise.
    pub fn validate(&self) -> Result<()> {
        let all = [
            ("seeds", self.seeds),
            ("descriptors", self.descriptors),
            ("laplacian", self.laplacian),
            ("commutativity", self.commutativity),
            ("orientation", self.orientation),
        ];
        if let Some((name, w)) = all.iter().find(|(_, w)| !(w.is_finite() && *w >= 0.0)) {
            return Err(Error::InvalidArgument(format!(
                "start map energy weight {name} = {w}: must be finite and >= 0"
            )));
        }
        if self.seeds <= 0.0 {
            return Err(Error::InvalidArgument(format!(
                "start map energy weight seeds = {}: must be positive",
                self.seeds
            )));
        }
        if !(1..=MAX_DESCRIPTORS).contains(&self.descriptor_count) {
            return Err(Error::InvalidArgument(format!(
                "start map descriptor_count {} must lie in 1..={MAX_DESCRIPTORS}",
                self.descriptor_count
            )));
        }
        Ok(())
    }
}

/// One shape as the energy reads it: its working mesh (the faces, normals and areas of
/// the orientation operator), its basis and the basis's eigenvalues (all of its width).
#[derive(Clone, Copy)]
pub(crate) struct Shape<'a> {
    pub mesh: &'a Mesh,
    pub basis: &'a Basis<'a>,
    pub eigenvalues: &'a [f64],
}

/// The energy's minimizer of size `k` (`k x k`, `Phi_A[s] C ~ Phi_B[t]`), with the
/// seeds' area weights on `A`; with `trim > 0`, solved again without that fraction of
/// the seeds the first solution explains worst (when at least `k` seeds stay).
pub(crate) fn oriented_start(
    a: Shape,
    b: Shape,
    seeds: &[(u32, u32)],
    k: usize,
    trim: f64,
    w: &EnergyWeights,
) -> Result<Mat<f64>> {
    w.validate()?;
    let k = k.min(a.basis.width).min(b.basis.width);
    let (ra, rb) = rayon::join(|| reduce(a, k, w), || reduce(b, k, w));
    let (ra, rb) = (ra?, rb?);
    let mut fixed = Normal::new(k);
    if w.descriptors > 0.0 {
        fixed.add(&descriptor_term(&ra.descr, &rb.descr, k), w.descriptors);
    }
    if w.laplacian > 0.0 {
        fixed.add(
            &laplacian_term(&a.eigenvalues[..k], &b.eigenvalues[..k]),
            w.laplacian,
        );
    }
    if w.commutativity > 0.0 {
        fixed.add(&commutation_term(&ra.mult, &rb.mult, k), w.commutativity);
    }
    if w.orientation > 0.0 {
        fixed.add(&commutation_term(&ra.orient, &rb.orient, k), w.orientation);
    }
    let (sa, sb): (Vec<u32>, Vec<u32>) = seeds.iter().copied().unzip();
    let weights: Vec<f64> = sa.iter().map(|&x| a.basis.mass[x as usize]).collect();
    let pa = a.basis.rows(&sa, k);
    let pb = b.basis.rows(&sb, k);
    let all: Vec<usize> = (0..seeds.len()).collect();
    let solve_with = |keep: &[usize]| -> Result<Mat<f64>> {
        let mut total = fixed.clone();
        total.add(&seed_term(&pa, &pb, &weights, keep, k), w.seeds);
        total.solve(k)
    };
    let c = solve_with(&all)?;
    match super::dense::best_explained(&pa, &pb, &c, trim) {
        Some(keep) => solve_with(&keep),
        None => Ok(c),
    }
}

/// One term's normal equations in the entries of `C` (entry `C[a][b]` at `a * k + b`):
/// the Hessian `h` (`k^2 x k^2`) and the right-hand side `r` (`k^2`), energy
/// `x^T h x - 2 r^T x + const`.
#[derive(Clone)]
struct Normal {
    h: Mat<f64>,
    r: Vec<f64>,
}

impl Normal {
    fn new(k: usize) -> Self {
        Normal {
            h: Mat::zeros(k * k, k * k),
            r: vec![0.0; k * k],
        }
    }

    /// Adds `term` scaled by `weight` over its mean diagonal entry (nothing for a term
    /// whose Hessian is zero).
    fn add(&mut self, term: &Normal, weight: f64) {
        let m = term.h.nrows();
        let mean = (0..m).map(|i| term.h[(i, i)]).sum::<f64>() / m as f64;
        if !(mean.is_finite() && mean > 0.0) {
            return;
        }
        let s = weight / mean;
        for j in 0..m {
            for i in 0..m {
                self.h[(i, j)] += s * term.h[(i, j)];
            }
        }
        for (x, y) in self.r.iter_mut().zip(&term.r) {
            *x += s * y;
        }
    }

    /// The minimizer, as the `k x k` map, by Cholesky with a relative ridge of 1e-9.
    fn solve(mut self, k: usize) -> Result<Mat<f64>> {
        let m = k * k;
        let mean = (0..m).map(|i| self.h[(i, i)]).sum::<f64>() / m as f64;
        let ridge = (1e-9 * mean).max(f64::MIN_POSITIVE);
        for i in 0..m {
            self.h[(i, i)] += ridge;
        }
        let llt = self.h.llt(Side::Lower).map_err(|_| {
            Error::Numerical("the start map's energy is not positive definite".into())
        })?;
        let x = llt.solve(Mat::from_fn(m, 1, |i, _| self.r[i]));
        Ok(Mat::from_fn(k, k, |a, b| x[(a * k + b, 0)]))
    }
}

/// `sum_{i in keep} w_i |P_A[i] C - P_B[i]|^2`: Hessian `delta_bb' G[a][a']` with
/// `G = P_A^T W P_A`, right-hand side `P_A^T W P_B`.
fn seed_term(pa: &Mat<f64>, pb: &Mat<f64>, w: &[f64], keep: &[usize], k: usize) -> Normal {
    let wa = Mat::from_fn(keep.len(), k, |i, j| w[keep[i]] * pa[(keep[i], j)]);
    let ka = Mat::from_fn(keep.len(), k, |i, j| pa[(keep[i], j)]);
    let kb = Mat::from_fn(keep.len(), k, |i, j| pb[(keep[i], j)]);
    let g = crate::linalg::product(wa.transpose(), ka.as_ref());
    let rhs = crate::linalg::product(wa.transpose(), kb.as_ref());
    let mut out = Normal::new(k);
    for a in 0..k {
        for a2 in 0..k {
            for b in 0..k {
                out.h[(a * k + b, a2 * k + b)] = g[(a, a2)];
            }
        }
        for b in 0..k {
            out.r[a * k + b] = rhs[(a, b)];
        }
    }
    out
}

/// `|C D_B - D_A|^2`: Hessian `delta_aa' (D_B D_B^T)[b][b']`, right-hand side
/// `D_A D_B^T`.
fn descriptor_term(da: &Mat<f64>, db: &Mat<f64>, k: usize) -> Normal {
    let g = crate::linalg::product(db.as_ref(), db.transpose());
    let rhs = crate::linalg::product(da.as_ref(), db.transpose());
    let mut out = Normal::new(k);
    for a in 0..k {
        for b in 0..k {
            for b2 in 0..k {
                out.h[(a * k + b, a * k + b2)] = g[(b, b2)];
            }
            out.r[a * k + b] = rhs[(a, b)];
        }
    }
    out
}

/// pyFM's resolvent mask (Ren et al. 2019, `gamma = 0.5`) between `A`'s eigenvalue `a`
/// and `B`'s `b`, both spectra divided by their largest eigenvalue.
fn laplacian_term(la: &[f64], lb: &[f64]) -> Normal {
    let k = la.len();
    let scale = la
        .iter()
        .chain(lb)
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(f64::MIN_POSITIVE);
    let parts = |l: f64| {
        let g = (l.abs() / scale).sqrt();
        (g / (g * g + 1.0), 1.0 / (g * g + 1.0))
    };
    let mut out = Normal::new(k);
    for (a, &l) in la.iter().enumerate() {
        let (re_a, im_a) = parts(l);
        for (b, &m) in lb.iter().enumerate() {
            let (re_b, im_b) = parts(m);
            out.h[(a * k + b, a * k + b)] = (re_a - re_b).powi(2) + (im_a - im_b).powi(2);
        }
    }
    out
}

/// `sum_f |C X_f - Y_f C|^2` for `B`'s operators `X_f` and `A`'s `Y_f`: Hessian
/// `delta_aa' (X X^T)[b][b'] - Y[a][a'] X[b][b'] - Y[a'][a] X[b'][b] + delta_bb' (Y^T Y)[a][a']`
/// summed over `f`, no right-hand side.
fn commutation_term(ya: &[Mat<f64>], xb: &[Mat<f64>], k: usize) -> Normal {
    let mut out = Normal::new(k);
    let mut xx = Mat::<f64>::zeros(k, k);
    let mut yy = Mat::<f64>::zeros(k, k);
    for (y, x) in ya.iter().zip(xb) {
        crate::linalg::gemm(xx.as_mut(), Accum::Add, x.as_ref(), x.transpose(), 1.0);
        crate::linalg::gemm(yy.as_mut(), Accum::Add, y.transpose(), y.as_ref(), 1.0);
        for a in 0..k {
            for a2 in 0..k {
                let (y1, y2) = (y[(a, a2)], y[(a2, a)]);
                for b in 0..k {
                    for b2 in 0..k {
                        out.h[(a * k + b, a2 * k + b2)] -= y1 * x[(b, b2)] + y2 * x[(b2, b)];
                    }
                }
            }
        }
    }
    for a in 0..k {
        for b in 0..k {
            for b2 in 0..k {
                out.h[(a * k + b, a * k + b2)] += xx[(b, b2)];
            }
            for a2 in 0..k {
                out.h[(a * k + b, a2 * k + b)] += yy[(a, a2)];
            }
        }
    }
    out
}

/// One shape's descriptors in its basis: `D` (`k x p`), the multiplication operators
/// and the orientation operators (`k x k` each).
struct Reduced {
    descr: Mat<f64>,
    mult: Vec<Mat<f64>>,
    orient: Vec<Mat<f64>>,
}

/// The shape's centred, `L2(M)`-normalized WKS columns (`descriptor_count` of
/// [`WKS_ENERGIES`]), each a vector over the vertices.
fn descriptors(s: Shape, count: usize) -> Result<Vec<Vec<f64>>> {
    let n = s.basis.n();
    let w = wks(
        EigenpairsRef {
            eigenvalues: s.eigenvalues,
            eigenvectors: s.basis.eigenvectors,
            n,
        },
        WKS_ENERGIES,
    )?;
    let mass = s.basis.mass;
    let total: f64 = mass.iter().sum();
    Ok((0..count)
        .map(|c| {
            let j = (2 * c + 1) * WKS_ENERGIES / (2 * count);
            let mut f: Vec<f64> = (0..n).map(|x| w[x * WKS_ENERGIES + j]).collect();
            let mean = f.iter().zip(mass).map(|(v, m)| v * m).sum::<f64>() / total;
            f.iter_mut().for_each(|v| *v -= mean);
            let norm = f
                .iter()
                .zip(mass)
                .map(|(v, m)| v * v * m)
                .sum::<f64>()
                .sqrt();
            if norm > 0.0 {
                f.iter_mut().for_each(|v| *v /= norm);
            }
            f
        })
        .collect())
}

fn reduce(s: Shape, k: usize, w: &EnergyWeights) -> Result<Reduced> {
    let n = s.basis.n();
    let mass = s.basis.mass;
    let fs = descriptors(s, w.descriptor_count)?;
    let p = fs.len();
    let (ev, width) = (s.basis.eigenvectors, s.basis.width);
    // Transposed (`k x n`, one vertex a column) so that each column is read from one
    // row of the row-major eigenvectors.
    let phi_t = Mat::from_fn(k, n, |j, x| ev[x * width + j]);
    let mf = Mat::from_fn(n, p, |x, c| mass[x] * fs[c][x]);
    let descr = crate::linalg::product(phi_t.as_ref(), mf.as_ref());
    // Every operator of a kind from one product: `Phi^T [G_1 | .. | G_p]`, `k x p k`.
    let split = |all: Mat<f64>| -> Vec<Mat<f64>> {
        (0..p)
            .map(|c| Mat::from_fn(k, k, |i, j| all[(i, c * k + j)]))
            .collect()
    };
    let mut mult = Vec::new();
    if w.commutativity > 0.0 {
        let g_t = Mat::from_fn(p * k, n, |cj, x| mf[(x, cj / k)] * ev[x * width + cj % k]);
        let all = crate::linalg::product(phi_t.as_ref(), g_t.transpose());
        mult = split(all);
    }
    let mut orient = Vec::new();
    if w.orientation > 0.0 {
        let tris = s.mesh.triangles();
        // Per face, the sum of the basis over its corners (the face-to-vertex average
        // tested against `Phi^T`), and per face and descriptor, the basis weighted by
        // the face's orientation coefficients; one face a column.
        let row = |v: u32, j: usize| ev[v as usize * width + j];
        let u_t = Mat::from_fn(k, tris.len(), |j, t| {
            let tri = tris[t];
            row(tri[0], j) + row(tri[1], j) + row(tri[2], j)
        });
        let coef: Vec<Vec<[f64; 3]>> = fs
            .iter()
            .map(|f| orientation_coefficients(s.mesh, f))
            .collect();
        let w_t = Mat::from_fn(p * k, tris.len(), |cj, t| {
            let (c, j) = (cj / k, cj % k);
            let (tri, sc) = (tris[t], coef[c][t]);
            sc[0] * row(tri[0], j) + sc[1] * row(tri[1], j) + sc[2] * row(tri[2], j)
        });
        let all = crate::linalg::product(u_t.as_ref(), w_t.transpose());
        orient = split(all);
    }
    Ok(Reduced {
        descr,
        mult,
        orient,
    })
}

/// Per face `t`, the coefficients `s` with `A_t / 3 <n_t, grad f x grad g>_t =
/// s[0] g(v0) + s[1] g(v1) + s[2] g(v2)` for any `g` linear over the face (`A_t` its
/// area, `n_t` its unit normal, `v` its corners): `s_j = <J_j, n x grad f> / 3` with
/// `J_j = n x (v_{j+2} - v_{j+1}) / 2` (`A_t` times the gradient of the `j`-th hat
/// function). Zero for a face without area. `f` per working vertex.
pub(crate) fn orientation_coefficients(mesh: &Mesh, f: &[f64]) -> Vec<[f64; 3]> {
    let p = mesh.positions();
    mesh.triangles()
        .iter()
        .zip(mesh.face_normals())
        .zip(mesh.face_areas())
        .map(|((tri, n), &area)| {
            if !(area.is_finite() && area > 0.0) {
                return [0.0; 3];
            }
            let v = tri.map(|i| p[i as usize]);
            let j: [[f64; 3]; 3] =
                std::array::from_fn(|c| scale(cross(*n, sub(v[(c + 2) % 3], v[(c + 1) % 3])), 0.5));
            let mut grad = [0.0; 3];
            for c in 0..3 {
                grad = add(grad, scale(j[c], f[tri[c] as usize] / area));
            }
            let rot = cross(*n, grad);
            std::array::from_fn(|c| dot(j[c], rot) / 3.0)
        })
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::NoProgress;

    fn grid() -> Mesh {
        let (p, t) = crate::shapes::grid(6, 5, 1.5, 1.0);
        Mesh::new(&p, &t).unwrap()
    }

    #[test]
    fn the_orientation_operator_of_x_on_y_is_one_on_a_flat_grid() {
        let mesh = grid();
        let x: Vec<f64> = mesh.positions().iter().map(|p| p[0]).collect();
        let y: Vec<f64> = mesh.positions().iter().map(|p| p[1]).collect();
        let coef = orientation_coefficients(&mesh, &x);
        let mut at_vertex = vec![0.0; mesh.vertex_count()];
        for (((tri, s), n), &area) in mesh
            .triangles()
            .iter()
            .zip(&coef)
            .zip(mesh.face_normals())
            .zip(mesh.face_areas())
        {
            let v: f64 = (0..3).map(|c| s[c] * y[tri[c] as usize]).sum();
            // Per face: <n, grad x x grad y> = n . z, +1 on the counter-clockwise grid.
            assert!((n[2] - 1.0).abs() < 1e-12);
            assert!((3.0 * v / area - 1.0).abs() < 1e-12, "{}", 3.0 * v / area);
            for &c in tri {
                at_vertex[c as usize] += v;
            }
        }
        // Carried to the vertices by the area-weighted average (the lumped mass is a
        // third of each face's area): 1 everywhere, the boundary included.
        let mass = &mesh.operators().mass;
        for (i, (a, m)) in at_vertex.iter().zip(mass).enumerate() {
            assert!((a / m - 1.0).abs() < 1e-12, "vertex {i}: {}", a / m);
        }
        // Antisymmetric: y against x is -1; x against itself 0.
        let coef_y = orientation_coefficients(&mesh, &y);
        for ((tri, s), &area) in mesh.triangles().iter().zip(&coef_y).zip(mesh.face_areas()) {
            let v: f64 = (0..3).map(|c| s[c] * x[tri[c] as usize]).sum();
            assert!((3.0 * v / area + 1.0).abs() < 1e-12);
            let w: f64 = (0..3).map(|c| s[c] * y[tri[c] as usize]).sum();
            assert!(w.abs() < 1e-12);
        }
    }

    #[test]
    fn the_energy_maps_a_mesh_to_itself_by_the_identity() {
        let (p, t) = crate::shapes::articulated_tube([0.3, -0.2, 0.25], 16, 12);
        let mesh = Mesh::new(&p, &t).unwrap();
        let pairs = mesh.spectrum_with_progress(30, &NoProgress).unwrap();
        let basis = Basis {
            eigenvectors: &pairs.eigenvectors,
            width: pairs.eigenvalues.len(),
            mass: &mesh.operators().mass,
        };
        let shape = Shape {
            mesh: &mesh,
            basis: &basis,
            eigenvalues: &pairs.eigenvalues,
        };
        let seeds: Vec<(u32, u32)> = (0..mesh.vertex_count() as u32)
            .step_by(5)
            .map(|v| (v, v))
            .collect();
        let k = 20;
        for w in [
            EnergyWeights::default(),
            EnergyWeights {
                seeds: 1e-3,
                descriptors: 1.0,
                laplacian: 1.0,
                commutativity: 1.0,
                orientation: 1.0,
                descriptor_count: 8,
            },
        ] {
            let c = oriented_start(shape, shape, &seeds, k, 0.2, &w).unwrap();
            let worst = (0..k)
                .flat_map(|i| (0..k).map(move |j| (i, j)))
                .map(|(i, j)| (c[(i, j)] - if i == j { 1.0 } else { 0.0 }).abs())
                .fold(0.0f64, f64::max);
            assert!(worst < 1e-6, "{w:?}: off the identity by {worst}");
        }
    }

    #[test]
    fn bad_weights_are_refused() {
        assert!(EnergyWeights::default().validate().is_ok());
        let ok = EnergyWeights::default();
        for bad in [
            EnergyWeights {
                seeds: 0.0,
                ..ok.clone()
            },
            EnergyWeights {
                orientation: -1.0,
                ..ok.clone()
            },
            EnergyWeights {
                laplacian: f64::NAN,
                ..ok.clone()
            },
            EnergyWeights {
                descriptor_count: 0,
                ..ok.clone()
            },
            EnergyWeights {
                descriptor_count: MAX_DESCRIPTORS + 1,
                ..ok.clone()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
