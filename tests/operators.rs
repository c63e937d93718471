//! The cotangent stiffness L and lumped mass M against cases with known answers.

use crate::threads::on_threads;
use ldf::shapes::{grid, icosphere, torus};
use ldf::{CsrMatrix, Mesh};

/// A small deterministic generator (splitmix64), so tests need no RNG crate.
struct Rng(u64);
impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_f64() * n as f64) as usize
    }
}

fn entry(l: &CsrMatrix, i: usize, j: u32) -> f64 {
    let (s, e) = (l.row_ptr[i], l.row_ptr[i + 1]);
    l.col_idx[s..e]
        .binary_search(&j)
        .map(|k| l.values[s + k])
        .unwrap_or(0.0)
}

fn apply(l: &CsrMatrix, x: &[f64]) -> Vec<f64> {
    (0..l.n)
        .map(|i| {
            (l.row_ptr[i]..l.row_ptr[i + 1])
                .map(|k| l.values[k] * x[l.col_idx[k] as usize])
                .sum()
        })
        .collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// A flat mesh with interior vertices moved at random, so cotangents differ everywhere.
fn jittered_grid(n: usize, seed: u64) -> (Vec<f64>, Vec<u32>) {
    let (mut p, t) = grid(n, n, 1.0, 1.0);
    let mut rng = Rng(seed);
    let h = 1.0 / n as f64;
    for j in 1..n {
        for i in 1..n {
            let v = j * (n + 1) + i;
            p[3 * v] += 0.3 * h * (rng.next_f64() - 0.5);
            p[3 * v + 1] += 0.3 * h * (rng.next_f64() - 0.5);
        }
    }
    (p, t)
}

#[test]
fn l_annihilates_constants_and_is_symmetric_with_nonnegative_diagonal() {
    for (p, t) in [icosphere(3), torus(1.0, 0.4, 30, 14), jittered_grid(12, 1)] {
        let mesh = Mesh::new(&p, &t).unwrap();
        let l = mesh.stiffness_csr();
        let ones = vec![1.0; l.n];
        let scale = max_abs(&l.values);
        assert!(max_abs(&apply(&l, &ones)) < 1e-12 * scale);
        for i in 0..l.n {
            assert!(entry(&l, i, i as u32) >= 0.0);
            for k in l.row_ptr[i]..l.row_ptr[i + 1] {
                let j = l.col_idx[k];
                assert_eq!(
                    l.values[k],
                    entry(&l, j as usize, i as u32),
                    "L[{i},{j}] vs L[{j},{i}]"
                );
            }
        }
    }
}

#[test]
fn l_is_positive_semidefinite() {
    // Exact check on a small mesh: all eigenvalues of the dense L are >= 0, one is 0.
    let (p, t) = icosphere(1);
    let mesh = Mesh::new(&p, &t).unwrap();
    let l = mesh.stiffness_csr();
    let dense = faer::Mat::<f64>::from_fn(l.n, l.n, |i, j| entry(&l, i, j as u32));
    let eig = dense.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    let scale = max_abs(&l.values);
    assert!(
        eig[0].abs() < 1e-10 * scale,
        "smallest eigenvalue {}",
        eig[0]
    );
    assert!(eig[1] > 1e-3 * scale, "second eigenvalue {}", eig[1]);
    // Random quadratic forms on a larger mesh with obtuse triangles.
    let (p, t) = jittered_grid(20, 7);
    let l = Mesh::new(&p, &t).unwrap().stiffness_csr();
    let mut rng = Rng(3);
    for _ in 0..20 {
        let x: Vec<f64> = (0..l.n).map(|_| rng.next_f64() - 0.5).collect();
        let q: f64 = apply(&l, &x).iter().zip(&x).map(|(a, b)| a * b).sum();
        assert!(q > 0.0);
    }
}

#[test]
fn linear_functions_are_harmonic_at_interior_vertices_of_a_flat_mesh() {
    let n = 10;
    let (p, t) = jittered_grid(n, 11);
    let mesh = Mesh::new(&p, &t).unwrap();
    let l = mesh.stiffness_csr();
    let f: Vec<f64> = p.chunks(3).map(|q| 2.0 * q[0] - 3.0 * q[1] + 0.5).collect();
    let lf = apply(&l, &f);
    let scale = max_abs(&l.values);
    for j in 0..=n {
        for i in 0..=n {
            let v = j * (n + 1) + i;
            let interior = i > 0 && j > 0 && i < n && j < n;
            if interior {
                assert!(lf[v].abs() < 1e-12 * scale, "(Lf)[{v}] = {}", lf[v]);
            }
        }
    }
    // ...and not at the boundary, where L carries the normal derivative.
    assert!(lf[0].abs() > 1e-3);
}

#[test]
fn the_mass_sums_to_the_area() {
    for (p, t) in [icosphere(3), torus(2.0, 0.5, 20, 10), jittered_grid(8, 5)] {
        let mesh = Mesh::new(&p, &t).unwrap();
        let sum: f64 = mesh.mass_diagonal().iter().sum();
        assert!((sum - mesh.total_area()).abs() < 1e-12 * mesh.total_area());
        assert!(mesh.mass_diagonal().iter().all(|&m| m > 0.0));
    }
}

#[test]
fn a_regular_grid_gives_the_five_point_stencil() {
    // Right isosceles triangles: axis edges face two 45-degree angles (weight
    // (1 + 1) / 2 = 1), diagonals face right angles (weight 0). So L is the 5-point
    // Laplacian, whatever the cell size, and an interior vertex's mass is h^2.
    let (n, h) = (6, 0.25);
    let (p, t) = grid(n, n, n as f64 * h, n as f64 * h);
    let mesh = Mesh::new(&p, &t).unwrap();
    let l = mesh.stiffness_csr();
    let m = mesh.mass_diagonal();
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    for j in 1..n {
        for i in 1..n {
            let v = id(i, j) as usize;
            assert!((entry(&l, v, v as u32) - 4.0).abs() < 1e-12);
            for w in [id(i - 1, j), id(i + 1, j), id(i, j - 1), id(i, j + 1)] {
                assert!((entry(&l, v, w) + 1.0).abs() < 1e-12);
            }
            assert!(entry(&l, v, id(i + 1, j + 1)).abs() < 1e-12);
            assert!(entry(&l, v, id(i - 1, j - 1)).abs() < 1e-12);
            assert!((m[v] - h * h).abs() < 1e-15);
        }
    }
}

#[test]
fn results_do_not_depend_on_vertex_order() {
    let (p, t) = torus(1.5, 0.5, 18, 9);
    let n = p.len() / 3;
    let mut perm: Vec<usize> = (0..n).collect();
    let mut rng = Rng(99);
    for i in (1..n).rev() {
        perm.swap(i, rng.below(i + 1));
    }
    // New vertex perm[i] is old vertex i.
    let mut q = vec![0.0; p.len()];
    for i in 0..n {
        q[3 * perm[i]..3 * perm[i] + 3].copy_from_slice(&p[3 * i..3 * i + 3]);
    }
    let mut tris: Vec<[u32; 3]> = t
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| perm[v as usize] as u32))
        .collect();
    tris.reverse();
    let u: Vec<u32> = tris.into_iter().flatten().collect();
    let (a, b) = (Mesh::new(&p, &t).unwrap(), Mesh::new(&q, &u).unwrap());
    let (la, lb) = (a.stiffness_csr(), b.stiffness_csr());
    let (ma, mb) = (a.mass_diagonal(), b.mass_diagonal());
    assert_eq!(la.values.len(), lb.values.len());
    for i in 0..n {
        assert!((ma[i] - mb[perm[i]]).abs() < 1e-15);
        for k in la.row_ptr[i]..la.row_ptr[i + 1] {
            let j = la.col_idx[k] as usize;
            let other = entry(&lb, perm[i], perm[j] as u32);
            assert!((la.values[k] - other).abs() < 1e-12, "L[{i},{j}]");
        }
    }
}

#[test]
fn l_is_scale_invariant_and_m_scales_with_area() {
    let (p, t) = icosphere(2);
    let scaled: Vec<f64> = p.iter().map(|x| 10.0 * x).collect();
    let (a, b) = (Mesh::new(&p, &t).unwrap(), Mesh::new(&scaled, &t).unwrap());
    let (la, lb) = (a.stiffness_csr(), b.stiffness_csr());
    assert!(la
        .values
        .iter()
        .zip(&lb.values)
        .all(|(x, y)| (x - y).abs() < 1e-11));
    let (ma, mb) = (a.mass_diagonal(), b.mass_diagonal());
    assert!(ma
        .iter()
        .zip(&mb)
        .all(|(x, y)| (100.0 * x - y).abs() < 1e-11 * y));
}

#[test]
fn sliver_triangles_give_finite_clamped_weights() {
    // A cap: the angle at vertex 2 is pi - 2e-9 rad and those at 0 and 1 are 1e-9 rad,
    // so unclamped cotangents would be about -5e8 and 1e9.
    let p = [
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.5,
        1e-9 / 2.0,
        0.0,
        0.5,
        -1.0,
        0.0,
    ];
    let mesh = Mesh::new(&p, &[0, 1, 2, 1, 0, 3]).unwrap();
    assert_eq!(mesh.report().zero_area_triangles, 0);
    let l = mesh.stiffness_csr();
    assert!(l.values.iter().all(|v| v.is_finite()));
    assert!(max_abs(&l.values) <= ldf::operators::COT_CLAMP + 1.0);
}

#[test]
fn left_out_vertices_have_empty_rows_and_nan_mass() {
    let (mut p, t) = icosphere(1);
    p.extend([3.0, 3.0, 3.0]);
    let mesh = Mesh::new(&p, &t).unwrap();
    let l = mesh.stiffness_csr();
    assert_eq!(l.n, 43);
    assert_eq!(l.row_ptr[42], l.row_ptr[43]);
    assert!(l.col_idx.iter().all(|&c| c < 42));
    assert!(mesh.mass_diagonal()[42].is_nan());
}

#[test]
fn operators_are_bitwise_identical_across_thread_counts() {
    let (p, t) = torus(1.0, 0.3, 40, 20);
    let build = |threads| {
        on_threads(threads, || {
            let mesh = Mesh::new(&p, &t).unwrap();
            (
                mesh.stiffness_csr(),
                mesh.mass_diagonal(),
                mesh.total_area(),
            )
        })
    };
    let (a, b) = (build(1), build(2));
    assert_eq!(a.0, b.0);
    assert_eq!(
        a.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.1.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(a.2.to_bits(), b.2.to_bits());
}
