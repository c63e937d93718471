//! The intrinsic Delaunay operators against cases with known answers: a Delaunay mesh
//! gives the cotangent operators, a flat obtuse pair gives the cotan operators of its
//! other diagonal, the sphere's eigenvalues on slivers (closer to l (l + 1) than the
//! cotan ones), sound operators on non-manifold and bounded meshes, the same bits on
//! any thread count, the cotan cache untouched.

use faer::{Mat, Side};

use super::intrinsic::DELAUNAY_EPS;
use super::{Laplacian, Operators};
use crate::progress::NoProgress;
use crate::shapes::{grid, icosphere, Arrays};
use crate::Mesh;

fn mesh((p, t): Arrays) -> Mesh {
    Mesh::new(&p, &t).unwrap()
}

fn intrinsic(m: &Mesh) -> &Operators {
    m.operators_of(Laplacian::IntrinsicDelaunay).unwrap()
}

/// `L` as a dense matrix.
fn dense(ops: &Operators) -> Mat<f64> {
    let l = &ops.stiffness;
    let n = l.ncols();
    let (cp, ri, v) = (l.symbolic().col_ptr(), l.symbolic().row_idx(), l.val());
    let mut a = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        for p in cp[j]..cp[j + 1] {
            a[(ri[p], j)] += v[p];
        }
    }
    a
}

/// Symmetric, finite, rows summing to 0, off-diagonals at most `DELAUNAY_EPS` (the
/// weights at least `-DELAUNAY_EPS`), positive semi-definite (smallest eigenvalue
/// above `-1e-10` of the largest), positive finite mass summing to the mesh's area.
fn check_sound(m: &Mesh, ops: &Operators) {
    let a = dense(ops);
    let n = a.nrows();
    let scale = (0..n).map(|i| a[(i, i)].abs()).fold(0.0, f64::max);
    assert!(scale > 0.0);
    for i in 0..n {
        let mut row = 0.0;
        for j in 0..n {
            assert!(a[(i, j)].is_finite());
            assert_eq!(a[(i, j)], a[(j, i)], "asymmetric at ({i}, {j})");
            if i != j {
                assert!(a[(i, j)] <= DELAUNAY_EPS, "L[{i},{j}] = {}", a[(i, j)]);
            }
            row += a[(i, j)];
        }
        assert!(
            row.abs() <= 1e-12 * scale,
            "row {i} sums to {row}: constants not in the kernel"
        );
    }
    let evd = a.self_adjoint_eigen(Side::Lower).unwrap();
    let s = evd.S().column_vector();
    let smallest = (0..n).map(|i| s[i]).fold(f64::INFINITY, f64::min);
    assert!(smallest >= -1e-10 * scale, "smallest eigenvalue {smallest}");
    assert!(ops.mass.iter().all(|&x| x.is_finite() && x > 0.0));
    let total: f64 = ops.mass.iter().sum();
    assert!(
        (total - m.total_area()).abs() <= 1e-9 * m.total_area(),
        "mass {total} vs area {}",
        m.total_area()
    );
}

#[test]
fn a_delaunay_mesh_gives_the_cotan_operators() {
    // An icosphere (closed, near-equilateral) and a flat grid of right triangles (with
    // boundary; its diagonals' weights are 0, no flip).
    for m in [mesh(icosphere(3)), mesh(grid(8, 5, 2.0, 1.0))] {
        let (c, i) = (m.operators(), intrinsic(&m));
        let (dc, di) = (dense(c), dense(i));
        let scale = (0..dc.nrows()).map(|k| dc[(k, k)]).fold(0.0, f64::max);
        for r in 0..dc.nrows() {
            for s in 0..dc.ncols() {
                let d = (dc[(r, s)] - di[(r, s)]).abs();
                assert!(
                    d <= 1e-12 * scale,
                    "L[{r},{s}]: {} vs {}",
                    dc[(r, s)],
                    di[(r, s)]
                );
            }
        }
        for (a, b) in c.mass.iter().zip(&i.mass) {
            assert!((a - b).abs() <= 1e-12 * a, "mass {a} vs {b}");
        }
    }
}

fn sliver_sphere(rings: usize, around: usize) -> Mesh {
    mesh(crate::shapes::sliver_sphere(rings, around))
}

#[test]
fn on_slivers_the_sphere_eigenvalues_are_closer_to_l_l_plus_1() {
    let m = sliver_sphere(60, 16);
    // A good part of the mesh is not Delaunay: over a quarter of its edges have a
    // negative cotan weight (a positive off-diagonal of L, stored twice).
    let positive = m
        .operators()
        .stiffness
        .val()
        .iter()
        .filter(|&&x| x > 1e-9)
        .count();
    assert!(
        positive > m.edges().len() / 2,
        "{positive} positive off-diagonals"
    );
    let k = 16; // l = 0..3: 1 + 3 + 5 + 7
    let exact: Vec<f64> = (0..4usize)
        .flat_map(|l| std::iter::repeat_n((l * (l + 1)) as f64, 2 * l + 1))
        .collect();
    let error = |kind| {
        let pairs = m.spectrum_of(kind, k, &NoProgress).unwrap();
        pairs.eigenvalues[1..]
            .iter()
            .zip(&exact[1..])
            .map(|(x, e)| (x - e).abs() / e)
            .fold(0.0, f64::max)
    };
    let (cotan, idt) = (error(Laplacian::Cotan), error(Laplacian::IntrinsicDelaunay));
    println!("largest relative eigenvalue error: cotan {cotan:.3}, intrinsic {idt:.3}");
    // Measured: cotan 0.61 (the largest relative error of eigenvalues 1..15),
    // intrinsic 0.049.
    assert!(
        idt < 0.2 * cotan,
        "relative eigenvalue error: intrinsic {idt}, cotan {cotan}"
    );
    assert!(idt < 0.06, "intrinsic {idt}");
    check_sound(&m, intrinsic(&m));
}

#[test]
fn non_manifold_and_bounded_meshes_give_sound_operators() {
    // Three triangles on the edge 0-1 (a fin at angles 0, 100 and 230 degrees), and a
    // bow-tie: two triangles sharing only vertex 1.
    #[rustfmt::skip]
    let fin = (
        vec![0.0, 0.0, 0.0,  0.0, 0.0, 1.0,  1.0, 0.0, 0.5,
             -0.17, 0.98, 0.4,  -0.64, -0.77, 0.6,
             0.5, 0.5, 1.8,  -0.5, 0.5, 1.8],
        vec![0, 1, 2,  0, 1, 3,  1, 0, 4,  1, 5, 6],
    );
    // A jittered grid (boundary, not Delaunay: flips also on the boundary's cover).
    let (mut p, t) = grid(9, 7, 1.0, 1.0);
    for (i, x) in p.chunks_exact_mut(3).enumerate() {
        x[0] += 0.03 * ((i * 37 % 11) as f64 - 5.0) / 5.0;
        x[1] += 0.03 * ((i * 53 % 7) as f64 - 3.0) / 3.0;
        x[2] = 0.1 * ((i * 17 % 5) as f64);
    }
    for m in [mesh(fin), mesh((p, t))] {
        check_sound(&m, intrinsic(&m));
        let pairs = m
            .spectrum_of(Laplacian::IntrinsicDelaunay, 4, &NoProgress)
            .unwrap();
        assert!(pairs.eigenvalues[0].abs() < 1e-8, "{:?}", pairs.eigenvalues);
    }
}

#[test]
fn the_same_bits_on_one_and_three_threads() {
    let build = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let m = sliver_sphere(40, 9);
            let o = Operators::intrinsic_delaunay(&m, super::intrinsic::MOLLIFY_FACTOR).unwrap();
            let s = m
                .spectrum_of(Laplacian::IntrinsicDelaunay, 10, &NoProgress)
                .unwrap();
            (o.stiffness.val().to_vec(), o.mass, s.eigenvectors.clone())
        })
    };
    let (a, b) = (build(1), build(3));
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.0), bits(&b.0));
    assert_eq!(bits(&a.1), bits(&b.1));
    assert_eq!(bits(&a.2), bits(&b.2));
}

#[test]
fn the_cotan_cache_is_untouched() {
    let m = sliver_sphere(30, 8);
    let cotan = m.operators().stiffness.val().to_vec();
    let _ = intrinsic(&m);
    let s1 = m.spectrum(6).unwrap();
    let s2 = m
        .spectrum_of(Laplacian::IntrinsicDelaunay, 6, &NoProgress)
        .unwrap();
    assert_eq!(m.operators().stiffness.val(), &cotan[..]);
    assert_ne!(s1.eigenvalues, s2.eigenvalues);
    assert!(std::ptr::eq(
        m.operators(),
        m.operators_of(Laplacian::Cotan).unwrap()
    ));
}

#[test]
fn an_obtuse_pair_is_flipped_to_the_other_diagonal() {
    // A flat rhombus a, b, c, d split along its long diagonal a-b: both triangles have
    // an angle of about 147 degrees opposite a-b, whose cotan weight is negative (a
    // positive off-diagonal of L). The intrinsic Delaunay triangulation is the other
    // split, along c-d (every angle of it acute, every weight positive): in the plane an
    // intrinsic flip is the extrinsic one, so the intrinsic operators of the first mesh
    // are the cotan operators of the second, mass included.
    let p = vec![0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 0.3, 0.0, 1.0, -0.3, 0.0];
    let long = mesh((p.clone(), vec![0, 1, 2, 1, 0, 3]));
    let short = mesh((p, vec![2, 3, 1, 3, 2, 0]));
    let cotan = dense(long.operators());
    assert!(cotan[(0, 1)] > 0.1, "L[0,1] = {}", cotan[(0, 1)]);
    let (want, got) = (dense(short.operators()), dense(intrinsic(&long)));
    for r in 0..4 {
        for s in 0..4 {
            assert!(
                (want[(r, s)] - got[(r, s)]).abs() <= 1e-12,
                "L[{r},{s}]: intrinsic {} vs the flipped mesh's cotan {}",
                got[(r, s)],
                want[(r, s)]
            );
            if r != s {
                assert!(got[(r, s)] <= 0.0, "L[{r},{s}] = {}", got[(r, s)]);
            }
        }
    }
    // a-b is gone, c-d is there.
    assert_eq!(got[(0, 1)], 0.0);
    assert!(got[(2, 3)] < -0.1);
    for (a, b) in short.operators().mass.iter().zip(&intrinsic(&long).mass) {
        assert!((a - b).abs() <= 1e-14, "mass {a} vs {b}");
    }
    check_sound(&long, intrinsic(&long));
}
