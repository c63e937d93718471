//! The eigensolver against known spectra: the unit sphere's l(l+1) with complete
//! clusters, a dense solve, the Neumann rectangle, and invariances.

use crate::threads::on_threads;
use ldf::shapes::{grid, icosphere, torus};
use ldf::spectrum::{smallest_eigenpairs, Completeness, EigenOptions};
use ldf::Mesh;

fn solve(p: &[f64], t: &[u32], k: usize) -> ldf::spectrum::Eigenpairs {
    let mesh = Mesh::new(p, t).unwrap();
    let ops = mesh.operators();
    smallest_eigenpairs(&ops.stiffness, &ops.mass, k, &EigenOptions::default()).unwrap()
}

/// Degree l of the spherical harmonics band an eigenvalue belongs to.
fn band(lambda: f64) -> usize {
    ((-1.0 + (1.0 + 4.0 * lambda).sqrt()) / 2.0).round() as usize
}

#[test]
fn unit_sphere_has_complete_clusters_converging_to_l_l_plus_1() {
    // 100 = 1 + 3 + ... + 19: exactly the bands l = 0..9, each of multiplicity 2l + 1.
    let mut errors = Vec::new();
    for s in [3, 4] {
        let (p, t) = icosphere(s);
        let e = solve(&p, &t, 100);
        assert!(e.max_residual <= 1e-8);
        // Exact multiplicities up to 19, more than the 8-lane block: the inertia count
        // still proves the list complete (no deflated search needed).
        assert_eq!(e.completeness, Completeness::InertiaCount, "icosphere({s})");
        let mut counts = [0usize; 10];
        let mut worst: f64 = 0.0;
        for (i, &lambda) in e.eigenvalues.iter().enumerate() {
            if s == 4 {
                counts[band(lambda).min(9)] += 1;
            }
            let l = band(lambda) as f64;
            if i > 0 {
                worst = worst.max((lambda - l * (l + 1.0)).abs() / (l * (l + 1.0)));
            }
        }
        if s == 4 {
            assert_eq!(
                counts,
                [1, 3, 5, 7, 9, 11, 13, 15, 17, 19],
                "a cluster is incomplete"
            );
            assert!(worst < 0.05, "relative error {worst}");
        }
        errors.push(
            e.eigenvalues[1..16]
                .iter()
                .map(|&x| (x - 2.0f64.max(band(x) as f64 * (band(x) as f64 + 1.0))).abs())
                .fold(0.0, f64::max),
        );
    }
    // Halving the edge length divides the error by about 4: second order.
    let ratio = errors[0] / errors[1];
    assert!(
        ratio > 3.0 && ratio < 5.0,
        "convergence ratio {ratio} ({errors:?})"
    );
}

#[test]
fn matches_a_dense_solve_and_is_m_orthonormal() {
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
    let ops = mesh.operators();
    let k = 60;
    let e = smallest_eigenpairs(&ops.stiffness, &ops.mass, k, &EigenOptions::default()).unwrap();
    let n = mesh.vertex_count();
    let l = mesh.stiffness_csr();
    let m = &ops.mass;
    let dense = faer::Mat::<f64>::from_fn(n, n, |i, j| {
        let (s, end) = (l.row_ptr[i], l.row_ptr[i + 1]);
        let v = l.col_idx[s..end]
            .binary_search(&(j as u32))
            .map(|q| l.values[s + q])
            .unwrap_or(0.0);
        v / (m[i] * m[j]).sqrt()
    });
    let exact = dense.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
    for i in 0..k {
        assert!(
            (e.eigenvalues[i] - exact[i]).abs() <= 1e-8 * exact[k - 1],
            "pair {i}: {} vs {}",
            e.eigenvalues[i],
            exact[i]
        );
    }
    for a in 0..k {
        for b in 0..k {
            let dot: f64 = (0..n)
                .map(|i| e.eigenvectors[i * k + a] * m[i] * e.eigenvectors[i * k + b])
                .sum();
            let want = if a == b { 1.0 } else { 0.0 };
            assert!((dot - want).abs() < 1e-8, "phi_{a}^T M phi_{b} = {dot}");
        }
    }
}

#[test]
fn neumann_rectangle_matches_pi_squared_m2_over_a2_plus_n2_over_b2() {
    check_neumann_rectangle(2.0, 1.0, (60, 30), 12);
}

/// The first `count` eigenvalues of an `a x b` grid with `cells` against the Neumann
/// spectrum `pi^2 (m^2 / a^2 + n^2 / b^2)`, each within 1%.
fn check_neumann_rectangle(a: f64, b: f64, cells: (usize, usize), count: usize) {
    let (p, t) = grid(cells.0, cells.1, a, b);
    let e = solve(&p, &t, count);
    let mut exact: Vec<f64> = (0..8)
        .flat_map(|m| {
            (0..8).map(move |q| {
                std::f64::consts::PI.powi(2) * ((m * m) as f64 / (a * a) + (q * q) as f64 / (b * b))
            })
        })
        .collect();
    exact.sort_by(f64::total_cmp);
    assert!(e.eigenvalues[0].abs() < 1e-8);
    for (i, &want) in exact.iter().enumerate().take(count).skip(1) {
        let rel = (e.eigenvalues[i] - want).abs() / want;
        assert!(
            rel < 0.01,
            "lambda_{i} = {} vs {want} ({rel:.1e})",
            e.eigenvalues[i]
        );
    }
}

#[test]
fn rigid_motion_permutation_and_scaling() {
    let (p, t) = torus(1.0, 0.35, 40, 16);
    let base = solve(&p, &t, 30);
    // Rotate about an oblique axis and translate.
    let (c, s) = (0.6f64, 0.8f64);
    let moved: Vec<f64> = p
        .chunks(3)
        .flat_map(|q| {
            [
                c * q[0] - s * q[1] + 3.0,
                s * q[0] + c * q[1] - 1.0,
                q[2] + 0.5,
            ]
        })
        .collect();
    let rotated = solve(&moved, &t, 30);
    // Reverse the vertex order.
    let n = p.len() / 3;
    let rev_p: Vec<f64> = (0..n)
        .rev()
        .flat_map(|i| p[3 * i..3 * i + 3].to_vec())
        .collect();
    let rev_t: Vec<u32> = t.iter().map(|&v| (n - 1) as u32 - v).collect();
    let permuted = solve(&rev_p, &rev_t, 30);
    let scaled_p: Vec<f64> = p.iter().map(|x| 3.0 * x).collect();
    let scaled = solve(&scaled_p, &t, 30);
    for i in 1..30 {
        let l = base.eigenvalues[i];
        assert!((rotated.eigenvalues[i] - l).abs() < 1e-8 * l);
        assert!((permuted.eigenvalues[i] - l).abs() < 1e-8 * l);
        assert!((9.0 * scaled.eigenvalues[i] - l).abs() < 1e-8 * l);
    }
}

#[test]
fn mesh_cache_serves_fewer_pairs_and_bad_k_is_refused() {
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
    let many = mesh.spectrum(40).unwrap();
    let few = mesh.spectrum(10).unwrap();
    assert_eq!(&many.eigenvalues[..10], &few.eigenvalues[..]);
    assert_eq!(few.eigenvectors.len(), few.n * 10);
    assert!(matches!(
        mesh.spectrum(0),
        Err(ldf::Error::InvalidArgument(_))
    ));
    assert!(matches!(
        mesh.spectrum(10_000),
        Err(ldf::Error::InvalidArgument(_))
    ));
}

#[test]
fn tiny_meshes_where_k_plus_margin_exceeds_n() {
    let xyz = [
        1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0,
    ];
    let tri = [
        0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5,
    ];
    for k in 1..=6 {
        let e = solve(&xyz, &tri, k);
        assert_eq!(e.completeness, Completeness::Dense);
        assert!(
            e.eigenvalues[0].abs() < 1e-10,
            "k = {k}: {:?}",
            e.eigenvalues
        );
    }
}

/// Former hang: faer's Lanczos spun forever in its reorthogonalization on this grid.
#[test]
fn grid_40_by_40_with_k_30_terminates_and_converges() {
    let (p, t) = grid(40, 40, 1.0, 1.0);
    let e = solve(&p, &t, 30);
    assert_eq!(e.eigenvalues.len(), 30);
    assert!(e.max_residual <= 1e-8, "residual {:e}", e.max_residual);
    assert!(e.eigenvalues.windows(2).all(|w| w[0] <= w[1]));
}

/// Former hang: the bumpy ellipsoid fixture with k = 60.
#[test]
fn bumpy_ellipsoid_with_k_60_terminates_and_converges() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bumpy_ellipsoid.off");
    let mesh = Mesh::read(&path).unwrap();
    let e = mesh.spectrum(60).unwrap();
    assert_eq!(e.eigenvalues.len(), 60);
    assert!(e.max_residual <= 1e-8, "residual {:e}", e.max_residual);
    assert!(e.eigenvalues.windows(2).all(|w| w[0] <= w[1]));
}

/// Neumann unit square: `pi^2 (m^2 + n^2)`, the pairs `m != n` twice. The first 22
/// eigenvalues end with a whole cluster (`m^2 + n^2 = 20`), so a skipped member of any
/// pair shifts the sequence and fails the comparison (neighbouring clusters are at
/// least 5% apart, the discretization error at 60 x 60 under 1%).
#[test]
fn neumann_square_finds_every_member_of_its_double_eigenvalues() {
    check_neumann_rectangle(1.0, 1.0, (60, 60), 22);
}

/// 4 608 vertices: several of the eigensolver's fixed row blocks (2 048 rows), so the
/// parallel products and their ordered partial sums are exercised.
#[test]
fn the_same_bits_whatever_the_thread_count() {
    let (p, t) = torus(1.0, 0.4, 96, 48);
    let run = |threads: usize| on_threads(threads, || solve(&p, &t, 40));
    let one = run(1);
    for threads in [2, 3] {
        let other = run(threads);
        assert_eq!(one.eigenvalues, other.eigenvalues, "{threads} threads");
        assert_eq!(one.eigenvectors, other.eigenvectors, "{threads} threads");
    }
}
