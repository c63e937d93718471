//! Heat-method geodesics against known answers: the plane (Euclidean), the unit sphere
//! (great circles), a cylinder (the unrolled plane), plus the invariants every field must
//! keep (zero at the sources, non-negative, finite), the multi-source field, boundary
//! sources, underflow far from the source, bad input and thread-count determinism.
//!
//! Errors are relative, `|d - d*| / d*`, over the vertices farther than two mean edge
//! lengths from the source (the method is not meant to be exact in the first ring; its
//! error there is of the order of `h` in absolute terms). Bounds sit 1.3x to 1.6x above
//! what was measured (the measured values are in the comments), and refinement must
//! shrink the error.

use crate::threads::on_threads;
use ldf::geodesic::heat::{HeatParams, HeatSolver};
use ldf::shapes::{grid, icosphere, torus};
use ldf::{Error, Mesh};

fn solver(mesh: &Mesh) -> HeatSolver {
    HeatSolver::new(mesh, &HeatParams::default()).expect("heat solver")
}

/// (mean, max) relative error of `d` against `exact` where `exact > cutoff`.
fn relative_error(d: &[f64], exact: &[f64], cutoff: f64) -> (f64, f64) {
    let (mut sum, mut max, mut count) = (0.0, 0.0f64, 0usize);
    for (&a, &b) in d.iter().zip(exact) {
        if b > cutoff {
            let e = (a - b).abs() / b;
            sum += e;
            max = max.max(e);
            count += 1;
        }
    }
    assert!(count > 0, "no vertex beyond the cutoff");
    (sum / count as f64, max)
}

fn assert_valid_field(d: &[f64], sources: &[u32]) {
    assert!(d.iter().all(|x| x.is_finite()), "non-finite distance");
    assert!(d.iter().all(|&x| x >= 0.0), "negative distance");
    for &s in sources {
        assert_eq!(d[s as usize], 0.0, "distance at source {s}");
    }
}

fn positions(mesh: &Mesh) -> &[[f64; 3]] {
    mesh.positions()
}

fn euclidean(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// Mean relative error on the unit square meshed `k x k`, from the centre.
fn grid_error(k: usize) -> (f64, f64) {
    let (p, t) = grid(k, k, 1.0, 1.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let centre = ((k / 2) * (k + 1) + k / 2) as u32;
    let s = solver(&mesh);
    assert!(s.has_boundary());
    let d = s.distance(&[centre]).unwrap();
    assert_valid_field(&d, &[centre]);
    let c = positions(&mesh)[centre as usize];
    let exact: Vec<f64> = positions(&mesh).iter().map(|&p| euclidean(p, c)).collect();
    relative_error(&d, &exact, 2.0 / k as f64)
}

#[test]
fn flat_grid_is_euclidean_and_converges() {
    let errors: Vec<(f64, f64)> = [16, 32, 64].iter().map(|&k| grid_error(k)).collect();
    eprintln!("grid 16/32/64: (mean, max) relative error {errors:?}");
    // Measured: mean 2.5%, 1.9%, 1.5% (potpourri3d: 3.1%, 2.1%, 1.5%); the max, 8.3%,
    // is at two edge lengths from the source, where the method smooths.
    assert!(errors[2].0 < 0.02, "{errors:?}");
    assert!(
        errors[1].0 < errors[0].0 && errors[2].0 < errors[1].0,
        "{errors:?}"
    );
}

/// Mean relative error on the icosphere of `subdivisions`, from vertex 0.
fn sphere_error(subdivisions: usize) -> (f64, f64) {
    let (p, t) = icosphere(subdivisions);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    assert!(!s.has_boundary());
    let d = s.distance(&[0]).unwrap();
    assert_valid_field(&d, &[0]);
    let c = positions(&mesh)[0];
    let exact: Vec<f64> = positions(&mesh)
        .iter()
        .map(|&p| {
            (p[0] * c[0] + p[1] * c[1] + p[2] * c[2])
                .clamp(-1.0, 1.0)
                .acos()
        })
        .collect();
    relative_error(&d, &exact, 2.0 * mesh.mean_edge_length())
}

#[test]
fn sphere_is_great_circle_and_converges() {
    let errors: Vec<(f64, f64)> = [3, 4, 5].iter().map(|&s| sphere_error(s)).collect();
    eprintln!("icosphere 3/4/5: (mean, max) relative error {errors:?}");
    // Measured: mean 1.8%, 1.1%, 0.7%.
    assert!(errors[2].0 < 0.01, "{errors:?}");
    assert!(
        errors[1].0 < errors[0].0 && errors[2].0 < errors[1].0,
        "{errors:?}"
    );
}

/// An open cylinder of radius `r` and height `height`, `nu` segments around and `nv`
/// along: a grid whose first and last columns are glued.
fn cylinder(r: f64, height: f64, nu: usize, nv: usize) -> (Vec<f64>, Vec<u32>) {
    let mut p = Vec::new();
    for j in 0..=nv {
        for i in 0..nu {
            let a = 2.0 * std::f64::consts::PI * i as f64 / nu as f64;
            p.extend([r * a.cos(), r * a.sin(), height * j as f64 / nv as f64]);
        }
    }
    let id = |i: usize, j: usize| (j * nu + i % nu) as u32;
    let mut t = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            t.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            t.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (p, t)
}

#[test]
fn cylinder_is_the_unrolled_plane() {
    let (r, height) = (1.0, 4.0);
    let mut errors = Vec::new();
    for (nu, nv) in [(48, 32), (96, 64)] {
        let (p, t) = cylinder(r, height, nu, nv);
        let mesh = Mesh::new(&p, &t).unwrap();
        let s = solver(&mesh);
        assert!(s.has_boundary());
        // A source on the middle ring.
        let src = (nv / 2 * nu) as u32;
        let d = s.distance(&[src]).unwrap();
        assert_valid_field(&d, &[src]);
        let c = positions(&mesh)[src as usize];
        let exact: Vec<f64> = positions(&mesh)
            .iter()
            .map(|&q| {
                let da =
                    (q[1].atan2(q[0]) - c[1].atan2(c[0])).rem_euclid(2.0 * std::f64::consts::PI);
                let arc = r * da.min(2.0 * std::f64::consts::PI - da);
                (arc * arc + (q[2] - c[2]).powi(2)).sqrt()
            })
            .collect();
        errors.push(relative_error(&d, &exact, 2.0 * mesh.mean_edge_length()));
    }
    eprintln!("cylinder 48x32 / 96x64: (mean, max) relative error {errors:?}");
    // Measured: mean 1.9%, 1.6%.
    assert!(errors[1].0 < 0.02, "{errors:?}");
    assert!(errors[1].0 < errors[0].0, "{errors:?}");
}

#[test]
fn fields_are_zero_at_sources_non_negative_and_finite() {
    let (p, t) = torus(2.0, 0.7, 64, 24);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    let n = mesh.vertex_count() as u32;
    let sources: Vec<u32> = (0..40).map(|i| i * n / 40).collect();
    let all = s.distances_from_each(&sources).unwrap();
    assert_eq!(all.len(), sources.len() * n as usize);
    for (row, &src) in all.chunks_exact(n as usize).zip(&sources) {
        assert_valid_field(row, &[src]);
        // Loose bounds on the farthest point: at least half a tube meridian away (pi r),
        // and no farther than half the outer equator plus half a meridian.
        let max = row.iter().cloned().fold(0.0, f64::max);
        let pi = std::f64::consts::PI;
        assert!(max > pi * 0.7 && max < pi * (2.0 + 0.7) + pi * 0.7, "{max}");
    }
    let set = s.distance(&sources).unwrap();
    assert_valid_field(&set, &sources);
}

#[test]
fn one_field_per_source_matches_the_single_source_call() {
    let (p, t) = icosphere(3);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    let n = mesh.vertex_count();
    // More than one block, and a last block that is not full.
    let sources: Vec<u32> = (0..45).map(|i| (i * 13 % n) as u32).collect();
    let all = s.distances_from_each(&sources).unwrap();
    for (row, &src) in all.chunks_exact(n).zip(&sources) {
        // Each field's arithmetic is the same in a block as alone: equal bits.
        assert!(
            row == s.distance(&[src]).unwrap().as_slice(),
            "source {src}"
        );
    }
}

#[test]
fn multi_source_field_is_the_minimum_of_single_fields() {
    let (p, t) = icosphere(4);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    let n = mesh.vertex_count();
    let sources = [0u32, 700, 1500, 2200];
    let set = s.distance(&sources).unwrap();
    assert_valid_field(&set, &sources);
    let each = s.distances_from_each(&sources).unwrap();
    let min: Vec<f64> = (0..n)
        .map(|v| {
            (0..sources.len())
                .map(|k| each[k * n + v])
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let pos = positions(&mesh);
    let exact: Vec<f64> = pos
        .iter()
        .map(|&q| {
            sources
                .iter()
                .map(|&s| {
                    let c = pos[s as usize];
                    (q[0] * c[0] + q[1] * c[1] + q[2] * c[2])
                        .clamp(-1.0, 1.0)
                        .acos()
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let cutoff = 2.0 * mesh.mean_edge_length();
    let (vs_min, _) = relative_error(&set, &min, cutoff);
    let (set_exact, _) = relative_error(&set, &exact, cutoff);
    let (min_exact, _) = relative_error(&min, &exact, cutoff);
    eprintln!(
        "multi-source: mean relative difference to the min of singles {vs_min:.4}; error \
         vs exact: set field {set_exact:.4}, min of singles {min_exact:.4}"
    );
    // Measured: 3.1% apart; vs exact 2.7% (set) and 1.5% (min of singles): the set
    // field rounds the ridges along the cut loci over a few edges, where two sources'
    // heat is comparable.
    assert!(vs_min < 0.05, "{vs_min}");
    assert!(
        set_exact < 0.04 && min_exact < 0.022,
        "{set_exact} {min_exact}"
    );
    // Repeated sources are one source.
    assert_eq!(
        s.distance(&[0, 700, 0]).unwrap(),
        s.distance(&[700, 0]).unwrap()
    );
}

#[test]
fn boundary_source_on_a_grid_uses_the_averaged_heat() {
    let k = 48;
    let (p, t) = grid(k, k, 1.0, 1.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    assert!(s.has_boundary());
    // A corner and the middle of the bottom edge: both on the boundary.
    for src in [0u32, (k / 2) as u32] {
        let d = s.distance(&[src]).unwrap();
        assert_valid_field(&d, &[src]);
        let c = positions(&mesh)[src as usize];
        let exact: Vec<f64> = positions(&mesh).iter().map(|&q| euclidean(q, c)).collect();
        let (mean, _) = relative_error(&d, &exact, 2.0 / k as f64);
        // Along the bottom edge (row 0), the boundary the source sits on.
        let bottom: Vec<usize> = (0..=k).collect();
        let (db, eb): (Vec<f64>, Vec<f64>) = bottom.iter().map(|&v| (d[v], exact[v])).unzip();
        let (mean_edge, max_edge) = relative_error(&db, &eb, 2.0 / k as f64);
        eprintln!(
            "grid {k}, boundary source {src}: mean relative error {mean:.4}, along the \
             boundary mean {mean_edge:.4} max {max_edge:.4}"
        );
        // Measured: mean 1.8% for both; along the boundary mean 3.7% / 1.6%, max 4.8% /
        // 2.7% (corner / mid-edge source; potpourri3d, Neumann only: max 4.4% / 14.8%).
        assert!(mean < 0.027, "{mean}");
        assert!(
            mean_edge < 0.055 && max_edge < 0.07,
            "{mean_edge} {max_edge}"
        );
    }
}

#[test]
fn long_strip_underflow_gives_no_nan() {
    // 1200 edges long: the heat falls by about 0.4 decades per edge at t = h^2, so it
    // reaches 1e-300 and then exact zero well before the far end; squaring a gradient
    // of 1e-200 would already underflow without the guard.
    let len = 1200;
    let (p, t) = grid(len, 2, len as f64, 2.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    let s = solver(&mesh);
    let d = s.distance(&[0]).unwrap();
    assert_valid_field(&d, &[0]);
    // Where the heat is still representable (the first ~700 edges), the distance is
    // accurate; beyond, the faces carry no direction and the Poisson solve fills in.
    let bottom: Vec<usize> = (0..=600).collect();
    let (db, eb): (Vec<f64>, Vec<f64>) = bottom.iter().map(|&v| (d[v], v as f64)).unzip();
    let (mean, max) = relative_error(&db, &eb, 2.0);
    eprintln!("strip, first 600 edges: mean relative error {mean:.4}, max {max:.4}");
    // Measured: mean 0.25%, max 5% (two edges from the source); 0.05% at edge 600.
    assert!(mean < 0.004 && max < 0.075, "{mean} {max}");
    assert!((d[600] - 600.0).abs() < 0.005 * 600.0, "{}", d[600]);
    // A tiny time step makes the heat underflow after a few dozen edges.
    let tiny = HeatSolver::new(&mesh, &HeatParams { time_factor: 1e-3 }).unwrap();
    assert_valid_field(&tiny.distance(&[0]).unwrap(), &[0]);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (p, t) = icosphere(4);
    let mesh = Mesh::new(&p, &t).unwrap();
    let sources: Vec<u32> = (0..100).map(|i| i * 25).collect();
    let run = |threads: usize| {
        on_threads(threads, || {
            solver(&mesh).distances_from_each(&sources).unwrap()
        })
    };
    let one = run(1);
    assert!(one == run(2), "1 and 2 threads differ");
    assert!(one == run(3), "1 and 3 threads differ");
}

#[test]
fn bad_input_is_an_invalid_argument() {
    let (p, t) = icosphere(1);
    let mesh = Mesh::new(&p, &t).unwrap();
    for m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = HeatSolver::new(&mesh, &HeatParams { time_factor: m }).err();
        assert!(
            matches!(e, Some(Error::InvalidArgument(_))),
            "time factor {m}: {e:?}"
        );
    }
    let s = solver(&mesh);
    let n = mesh.vertex_count() as u32;
    assert!(matches!(s.distance(&[]), Err(Error::InvalidArgument(_))));
    assert!(matches!(
        s.distances_from_each(&[]),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        s.distance(&[0, n]),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        s.distances_from_each(&[n + 7]),
        Err(Error::InvalidArgument(_))
    ));
    let mut short = vec![0.0; n as usize];
    assert!(matches!(
        s.distances_from_each_into(&[0, 1], &mut short),
        Err(Error::BufferTooSmall(_))
    ));
}

#[test]
fn tiny_meshes_give_valid_fields() {
    // One triangle: every vertex is on the boundary, so the Dirichlet system is the
    // identity and only the boundary-source rule keeps its heat.
    let mesh = Mesh::new(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], &[0, 1, 2]).unwrap();
    let s = solver(&mesh);
    assert!(s.has_boundary());
    for src in 0..3 {
        let d = s.distance(&[src]).unwrap();
        assert_valid_field(&d, &[src]);
        assert!(d.iter().any(|&x| x > 0.1), "{d:?}");
    }
    // A tetrahedron: closed, four vertices.
    let p = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let mesh = Mesh::new(&p, &[0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]).unwrap();
    let s = solver(&mesh);
    assert!(!s.has_boundary());
    let all = s.distances_from_each(&[0, 1, 2, 3]).unwrap();
    for (row, src) in all.chunks_exact(4).zip(0..) {
        assert_valid_field(row, &[src]);
    }
}
