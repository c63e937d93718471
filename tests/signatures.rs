//! The spectrum and the signatures through the whole pipeline (Mesh -> operators ->
//! eigensolver -> HKS / SI-HKS / WKS): scipy reference spectra, scale invariance of
//! SI-HKS, the flat heat kernel, no NaN on real meshes, progress and cancellation.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use ldf::progress::NoProgress;
use ldf::shapes::grid;
use ldf::spectrum::SihksParams;
use ldf::{Error, Mesh};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    p.exists().then_some(p)
}

/// Eigenvalues written by tests/fixtures/make_spectrum_fixture.py (scipy eigsh on
/// libigl's operators).
fn reference_eigenvalues(name: &str) -> Vec<f64> {
    std::fs::read_to_string(fixture(name))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.trim().parse().unwrap())
        .collect()
}

/// Largest relative difference over the nonzero eigenvalues (the zero one: absolute,
/// against the scale of the spectrum).
fn max_relative_difference(ours: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(ours.len(), reference.len());
    let scale = reference[reference.len() - 1];
    assert!(ours[0].abs() < 1e-10 * scale && reference[0].abs() < 1e-10 * scale);
    ours[1..]
        .iter()
        .zip(&reference[1..])
        .map(|(a, b)| (a - b).abs() / b)
        .fold(0.0, f64::max)
}

#[test]
fn bumpy_ellipsoid_matches_scipy_eigsh_on_libigl_operators() {
    let reference = reference_eigenvalues("bumpy_ellipsoid.k60.txt");
    let mesh = Mesh::read(fixture("bumpy_ellipsoid.off")).unwrap();
    let ours = mesh.spectrum(reference.len()).unwrap();
    let d = max_relative_difference(&ours.eigenvalues, &reference);
    // Both solvers converge to ~1e-12; the operators agree to ~1e-14.
    assert!(d < 1e-9, "max relative eigenvalue difference {d:e}");
}

#[test]
fn faust_tr_reg_000_matches_scipy_eigsh_on_libigl_operators() {
    let Some(path) = shared_data("faust_r/meshes/tr_reg_000.ply") else {
        eprintln!("skipped: ../shared/data/faust_r/meshes/tr_reg_000.ply is not here");
        return;
    };
    let reference = reference_eigenvalues("tr_reg_000.k100.txt");
    let mesh = Mesh::read(path).unwrap();
    let ours = mesh.spectrum(100).unwrap();
    let d = max_relative_difference(&ours.eigenvalues, &reference);
    assert!(d < 1e-9, "max relative eigenvalue difference {d:e}");
    let sihks = mesh
        .sihks(100, &SihksParams::default(), &NoProgress)
        .unwrap();
    assert!(sihks.iter().all(|v| v.is_finite()));
}

fn scaled(positions: &[f64], s: f64) -> Vec<f64> {
    positions.iter().map(|x| x * s).collect()
}

#[test]
fn sihks_of_a_mesh_and_of_it_scaled_by_10_agree() {
    let mesh = Mesh::read(fixture("bumpy_ellipsoid.off")).unwrap();
    let positions: Vec<f64> = mesh.positions().iter().flatten().copied().collect();
    let triangles: Vec<u32> = mesh.triangles().iter().flatten().copied().collect();
    let big = Mesh::new(&scaled(&positions, 10.0), &triangles).unwrap();
    let params = SihksParams::default();
    let a = mesh.sihks(100, &params, &NoProgress).unwrap();
    let b = big.sihks(100, &params, &NoProgress).unwrap();
    // With the reference-area rescaling the descriptor is invariant exactly; what is
    // left is the eigensolver's own tolerance (eigenvalues to ~1e-12 relative, vectors
    // to ~1e-8 in the mass norm), so 1e-6 of the largest value is a generous bound.
    let top = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-6 * top, "difference {worst:e} of {top:e}");

    // In raw units (the paper's setting) scaling moves the decay through the window.
    let raw = SihksParams {
        reference_area: None,
        ..SihksParams::default()
    };
    let a = mesh.sihks(100, &raw, &NoProgress).unwrap();
    let b = big.sihks(100, &raw, &NoProgress).unwrap();
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst > 1e-3 * top,
        "raw units should not be scale invariant"
    );
}

#[test]
fn hks_at_small_t_follows_the_flat_heat_kernel() {
    // Unit square, 60 x 60 cells (61 x 61 vertices); the centre vertex is 0.5 from the
    // boundary.
    let (p, t) = grid(60, 60, 1.0, 1.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let centre = 30 * 61 + 30;
    let times = [1.5e-3, 2e-3, 3e-3];
    let h = mesh.hks(300, &times, &NoProgress).unwrap();
    for (j, &time) in times.iter().enumerate() {
        let expected = 1.0 / (4.0 * std::f64::consts::PI * time);
        let got = h[centre * times.len() + j];
        // Truncation (exp(-lambda_299 t) <= e^-5) and discretization (h^2 / t <= 0.19)
        // errors together stay under 5%.
        assert!(
            (got - expected).abs() < 0.05 * expected,
            "t = {time}: {got} vs 1/(4 pi t) = {expected}"
        );
    }
}

#[test]
fn signatures_are_finite_on_every_committed_mesh_and_left_out_rows_are_nan() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("cpp_tests/data");
    for name in ["sphere.off", "torus.ply", "grid_hole.obj", "two_pieces.off"] {
        let mesh = Mesh::read(data.join(name)).unwrap();
        let k = 100.min(mesh.vertex_count());
        let s = mesh.sihks(k, &SihksParams::default(), &NoProgress).unwrap();
        assert!(s.iter().all(|v| v.is_finite()), "{name}: SI-HKS");
        let h = mesh.hks(k, &[1e-3, 1.0, 1e3], &NoProgress).unwrap();
        assert!(h.iter().all(|v| v.is_finite() && *v > 0.0), "{name}: HKS");
        let w = mesh.wks(k, 10, &NoProgress).unwrap();
        assert!(w.iter().all(|v| v.is_finite()), "{name}: WKS");
        let back = mesh.scatter_to_input(&s, 6);
        let left_out = mesh.input_vertex_count() - mesh.vertex_count();
        let nan_rows = back
            .chunks(6)
            .filter(|r| r.iter().all(|v| v.is_nan()))
            .count();
        assert_eq!(nan_rows, left_out, "{name}");
    }
}

#[test]
fn real_meshes_give_no_nan() {
    for rel in ["scape/meshes/mesh000.ply", "tosca/meshes/cat0.ply"] {
        let Some(path) = shared_data(rel) else {
            eprintln!("skipped: ../shared/data/{rel} is not here");
            continue;
        };
        let mesh = Mesh::read(path).unwrap();
        let s = mesh
            .sihks(100, &SihksParams::default(), &NoProgress)
            .unwrap();
        assert!(s.iter().all(|v| v.is_finite()), "{rel}");
    }
}

#[test]
fn progress_is_monotone_and_cancel_leaves_no_cache() {
    let (p, t) = grid(40, 40, 1.0, 1.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let calls = AtomicUsize::new(0);
    let cancel_after_three = |_f: f64| calls.fetch_add(1, Ordering::Relaxed) < 2;
    match mesh.spectrum_with_progress(30, &cancel_after_three) {
        Err(Error::Cancelled(m)) => assert!(m.contains("cancelled"), "{m}"),
        other => panic!("expected a cancel, got {:?}", other.map(|_| ())),
    }
    assert_eq!(calls.load(Ordering::Relaxed), 3);

    let seen = Mutex::new(Vec::new());
    let record = |f: f64| {
        seen.lock().unwrap().push(f);
        true
    };
    let pairs = mesh.spectrum_with_progress(30, &record).unwrap();
    let seen = seen.into_inner().unwrap();
    assert!(seen.len() > 3, "{seen:?}");
    assert!(seen.windows(2).all(|w| w[0] <= w[1]), "{seen:?}");
    assert_eq!(*seen.last().unwrap(), 1.0);
    assert!(pairs.solves > 30);

    // Cached now: no solve, no report.
    let silent = |_f: f64| -> bool { panic!("the cached spectrum must not report") };
    mesh.spectrum_with_progress(30, &silent).unwrap();
}
