//! Known answers for fast marching, geodesic balls, farthest point sampling, the
//! geodesic diameter and the modified AGD. Measured errors are printed
//! (`cargo test --release --test suite geodesic_local:: -- --nocapture`).

use crate::threads::on_threads;
use ldf::geodesic::agd::{modified_agd, modified_agd_exact};
use ldf::geodesic::local::LocalGeodesics;
use ldf::geodesic::sampling::{farthest_point_sampling, geodesic_diameter, FpsOptions};
use ldf::shapes::{grid, icosphere, torus};
use ldf::{Error, Mesh};

fn mesh((p, t): (Vec<f64>, Vec<u32>)) -> Mesh {
    Mesh::new(&p, &t).expect("valid mesh")
}

/// A rigid motion (rotation about a skew axis, then a translation) and a scaling.
fn transform((p, t): (Vec<f64>, Vec<u32>), scale: f64) -> (Vec<f64>, Vec<u32>) {
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let q: Vec<f64> = p
        .chunks_exact(3)
        .flat_map(|v| {
            // Rotation about z, then about x.
            let (x, y, z) = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]);
            let (y, z) = (c * y - s * z, s * y + c * z);
            [scale * x + 3.0, scale * y - 1.0, scale * z + 0.5]
        })
        .collect();
    (q, t)
}

fn ellipsoid(sub: usize) -> (Vec<f64>, Vec<u32>) {
    let (mut p, t) = icosphere(sub);
    for v in p.chunks_exact_mut(3) {
        v[1] *= 0.6;
        v[2] *= 0.4;
    }
    (p, t)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn flat_grid_is_euclidean_and_converges() {
    // Unit square, source at the centre; every triangle is right-angled (no obtuse
    // corner), so this is the plain Kimmel–Sethian update.
    let mut errors = Vec::new();
    for cells in [16, 32, 64] {
        let m = mesh(grid(cells, cells, 1.0, 1.0));
        let geo = LocalGeodesics::new(&m);
        let c = (cells / 2) * (cells + 1) + cells / 2;
        let d = geo.distances(&[c as u32]).unwrap();
        let pc = m.positions()[c];
        let exact: Vec<f64> = m
            .positions()
            .iter()
            .map(|p| ((p[0] - pc[0]).powi(2) + (p[1] - pc[1]).powi(2)).sqrt())
            .collect();
        let err = max_abs_diff(&d, &exact);
        // FMM never undercuts the truth by more than rounding on a flat mesh.
        let under = exact.iter().zip(&d).map(|(e, x)| e - x).fold(0.0, f64::max);
        println!("grid {cells}x{cells}: max |FMM - euclidean| = {err:.5} (h = {:.5}), max undercut {under:.2e}", 1.0 / cells as f64);
        assert!(under < 1e-9);
        errors.push(err);
    }
    // First order near a point source: the error is a few edge lengths' worth of the
    // source's curvature error at most, and shrinks with refinement.
    // Measured: 0.047, 0.030, 0.018 (0.76 h, 0.96 h, 1.17 h): the plane-wave update's
    // error near a point source decays more slowly than h.
    assert!(errors[0] < 0.05, "{errors:?}");
    assert!(
        errors[1] < 0.8 * errors[0] && errors[2] < 0.8 * errors[1],
        "{errors:?}"
    );
    assert!(errors[2] < 0.02, "{errors:?}");
}

#[test]
fn sphere_is_great_circle() {
    let mut errors = Vec::new();
    for sub in [3, 4, 5] {
        let m = mesh(icosphere(sub));
        let geo = LocalGeodesics::new(&m);
        let d = geo.distances(&[0]).unwrap();
        let p0 = m.positions()[0];
        let exact: Vec<f64> = m
            .positions()
            .iter()
            .map(|p| {
                (p[0] * p0[0] + p[1] * p0[1] + p[2] * p0[2])
                    .clamp(-1.0, 1.0)
                    .acos()
            })
            .collect();
        let err = max_abs_diff(&d, &exact);
        println!(
            "icosphere({sub}), {} vertices: max |FMM - great circle| = {err:.5} ({:.3}% of pi)",
            m.vertex_count(),
            100.0 * err / std::f64::consts::PI
        );
        errors.push(err);
    }
    // Measured: 0.044, 0.031, 0.020 (1.4%, 1.0%, 0.6% of pi).
    assert!(
        errors[0] < 0.05 && errors[1] < 0.035 && errors[2] < 0.025,
        "{errors:?}"
    );
    assert!(errors[2] < errors[1] && errors[1] < errors[0], "{errors:?}");
}

#[test]
fn truncated_march_equals_the_full_one_inside_the_radius() {
    for (name, arrays) in [("sphere", icosphere(4)), ("torus", torus(2.0, 0.6, 80, 30))] {
        let m = mesh(arrays);
        let geo = LocalGeodesics::new(&m);
        let full = geo.distances(&[7]).unwrap();
        let mut ws = geo.workspace();
        for radius in [0.0, 0.3, 0.9] {
            // Twice on the same workspace: nothing is left over from the last march.
            for _ in 0..2 {
                geo.march(&mut ws, &[(7, 0.0)], radius).unwrap();
                let mut inside: Vec<u32> = (0..m.vertex_count() as u32)
                    .filter(|&v| full[v as usize] <= radius)
                    .collect();
                let mut got = ws.accepted().to_vec();
                got.sort_unstable();
                inside.sort_unstable();
                assert_eq!(got, inside, "{name} radius {radius}");
                for &v in &got {
                    assert_eq!(ws.distance(v), full[v as usize]);
                }
            }
        }
        let ball = geo.ball(&mut ws, 7, 0.5).unwrap();
        assert_eq!(ball.vertices[0], 7);
        assert!(ball.distances.windows(2).all(|w| w[0] <= w[1]));
        assert!(ball.distances.iter().all(|&d| d <= 0.5));
    }
}

#[test]
fn ball_pairwise_is_symmetric_and_close_to_full_fields() {
    let m = mesh(icosphere(4));
    let geo = LocalGeodesics::new(&m);
    let mut ws = geo.workspace();
    let ball = geo.ball(&mut ws, 11, 0.35).unwrap();
    let k = ball.vertices.len();
    let mut bws = Default::default();
    let all = geo.ball_pairwise(&mut bws, &ball, None);
    assert_eq!(all.nodes, (0..k as u32).collect::<Vec<_>>());
    let mut worst: f64 = 0.0;
    for a in 0..k {
        assert_eq!(all.pairwise[a * k + a], 0.0);
        let field = geo.distances(&[ball.vertices[a]]).unwrap();
        for b in 0..k {
            assert_eq!(all.pairwise[a * k + b], all.pairwise[b * k + a]);
            // Against great circles: the in-ball restriction costs nothing on a sphere.
            let (p, q) = (
                m.positions()[ball.vertices[a] as usize],
                m.positions()[ball.vertices[b] as usize],
            );
            let g = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2])
                .clamp(-1.0, 1.0)
                .acos();
            worst = worst.max((all.pairwise[a * k + b] - g).abs());
            // ... and the restriction only ever lengthens paths (up to the symmetrization).
            let full = 0.5 * (field[ball.vertices[b] as usize] + field[ball.vertices[b] as usize]);
            assert!(all.pairwise[a * k + b] > full - 0.01);
        }
    }
    println!("ball of {k} vertices, r = 0.35 on the unit sphere: max |pairwise - great circle| = {worst:.5}");
    assert!(worst < 0.02);
    let area: f64 = all.node_areas.iter().sum();

    // The in-ball subsample: distinct nodes, centre first, a submatrix of the full one
    // (same marches), areas summing to the ball's.
    let sub = geo.ball_pairwise(&mut bws, &ball, Some(20));
    assert_eq!(sub.nodes.len(), 20);
    assert_eq!(sub.nodes[0], 0);
    let mut uniq = sub.nodes.clone();
    uniq.sort_unstable();
    uniq.dedup();
    assert_eq!(uniq.len(), 20);
    for a in 0..20 {
        for b in 0..20 {
            let (i, j) = (sub.nodes[a] as usize, sub.nodes[b] as usize);
            assert!((sub.pairwise[a * 20 + b] - all.pairwise[i * k + j]).abs() < 1e-12);
        }
    }
    assert!((sub.node_areas.iter().sum::<f64>() - area).abs() < 1e-12 * area);

    // map_balls: same result whatever the thread count, results in centre order.
    let centres = [3u32, 500, 11, 2000];
    let run = |threads: usize| {
        on_threads(threads, || {
            geo.balls_pairwise(&centres, 0.3, Some(30)).unwrap()
        })
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one, three);
    assert_eq!(
        one.iter().map(|b| b.ball.centre).collect::<Vec<_>>(),
        centres
    );
}

#[test]
fn balls_all_vertices_are_exact_symmetric_deterministic_and_great_circle() {
    // Several balls of every vertex on the sphere: bit-identical whatever the thread
    // count, each matrix exactly symmetric with zero diagonal, and close to great
    // circles (the restriction to the ball costs nothing on a sphere).
    let m = mesh(icosphere(4));
    let geo = LocalGeodesics::new(&m);
    let centres = [0u32, 7, 300, 1200, 2561];
    let run =
        |threads: usize| on_threads(threads, || geo.balls_pairwise(&centres, 0.3, None).unwrap());
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
    let mut worst: f64 = 0.0;
    for b in &one {
        let k = b.nodes.len();
        assert_eq!(k, b.ball.vertices.len());
        for i in 0..k {
            assert_eq!(b.pairwise[i * k + i], 0.0);
            let p = m.positions()[b.ball.vertices[i] as usize];
            for j in 0..k {
                assert_eq!(
                    b.pairwise[i * k + j].to_bits(),
                    b.pairwise[j * k + i].to_bits()
                );
                let q = m.positions()[b.ball.vertices[j] as usize];
                let g = (p[0] * q[0] + p[1] * q[1] + p[2] * q[2])
                    .clamp(-1.0, 1.0)
                    .acos();
                worst = worst.max((b.pairwise[i * k + j] - g).abs());
            }
        }
    }
    println!("5 balls r = 0.3 on the unit sphere: max |pairwise - great circle| = {worst:.5}");
    // Measured 0.0262 (pairs up to 0.6 apart, edge length about 0.06), the same before
    // and after the indexed-heap march (bit-identical values).
    assert!(worst < 0.03, "{worst}");
}

#[test]
fn fps_is_deterministic_spread_and_covers_like_the_ideal() {
    let m = mesh(icosphere(4));
    let geo = LocalGeodesics::new(&m);
    let n_samples = 100;
    let opts = FpsOptions {
        samples: n_samples,
        seed: 42,
        fields: true,
    };
    let run = |threads: usize| {
        on_threads(threads, || {
            farthest_point_sampling(&m, &geo, &opts).unwrap()
        })
    };
    let (a, b, c) = (run(1), run(2), run(4));
    assert_eq!(a, b);
    assert_eq!(a, c);
    let other = farthest_point_sampling(
        &m,
        &geo,
        &FpsOptions {
            seed: 43,
            ..opts.clone()
        },
    )
    .unwrap();
    assert_ne!(a.samples[0], other.samples[0]);

    let mut uniq = a.samples.clone();
    uniq.sort_unstable();
    uniq.dedup();
    assert_eq!(uniq.len(), n_samples);
    // Cells: every vertex owned, areas summing to the mesh's.
    let total: f64 = a.cell_areas.iter().sum();
    assert!((total - m.total_area()).abs() < 1e-9 * total);
    assert!(a.cell_areas.iter().all(|&x| x > 0.0));
    // Sample 1 is the far end of the double sweep from sample 0: antipodal on a sphere.
    let f = a.fields.as_ref().unwrap();
    let n = m.vertex_count();
    assert!((f[a.samples[1] as usize] as f64 - std::f64::consts::PI).abs() < 0.03);
    // Each sample's field is zero at itself.
    for (k, &s) in a.samples.iter().enumerate() {
        assert_eq!(f[k * n + s as usize], 0.0);
    }

    // Covering radius. N geodesic disks of radius r cover the sphere only if
    // N * 2 pi (1 - cos r) >= 4 pi: the optimum is at least r_min = acos(1 - 2/N).
    // A hexagonal covering reaches about r_hex = sqrt(2 A / (3 sqrt 3 N)), and FPS is
    // a 2-approximation of the optimal covering; measured it is within 1.4 r_hex.
    let area = 4.0 * std::f64::consts::PI;
    let r_min = (1.0 - 2.0 / n_samples as f64).acos();
    let r_hex = (2.0 * area / (3.0 * 3f64.sqrt() * n_samples as f64)).sqrt();
    let r = a.covering_radius;
    println!(
        "FPS({n_samples}) on the unit sphere: covering radius {r:.4}, r_min {r_min:.4}, r_hex {r_hex:.4} (ratio {:.3})",
        r / r_hex
    );
    assert!(r >= r_min * 0.98);
    assert!(r <= 1.4 * r_hex, "covering radius {r} vs hexagonal {r_hex}");
    // The min-distance field agrees with the full fields (it is their minimum, up to
    // the pruned march's border effect).
    let mut worst: f64 = 0.0;
    for v in 0..n {
        let min = (0..n_samples)
            .map(|k| f[k * n + v] as f64)
            .fold(f64::INFINITY, f64::min);
        worst = worst.max((min - a.min_distance[v]).abs());
    }
    println!("pruned-march vs full-field min distance: max difference {worst:.2e}");
    assert!(worst < 0.01);
}

#[test]
fn diameter_is_a_good_lower_bound() {
    let m = mesh(icosphere(4));
    let geo = LocalGeodesics::new(&m);
    let d = geo_diam(&geo);
    println!(
        "sphere diameter by double sweep: {d:.5} (pi = {:.5})",
        std::f64::consts::PI
    );
    assert!((d - std::f64::consts::PI).abs() < 0.03);

    // Brute force on small non-round meshes: the max over all fields.
    for (name, arrays) in [
        ("ellipsoid", ellipsoid(3)),
        ("torus", torus(2.0, 0.6, 40, 16)),
    ] {
        let m = mesh(arrays);
        let geo = LocalGeodesics::new(&m);
        let n = m.vertex_count();
        let exact = (0..n as u32)
            .map(|s| geo.distances(&[s]).unwrap().into_iter().fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let sweep = geodesic_diameter(&geo, 1, 2).unwrap();
        let more = geodesic_diameter(&geo, 1, 6).unwrap();
        let fps = farthest_point_sampling(
            &m,
            &geo,
            &FpsOptions {
                samples: 50,
                seed: 1,
                fields: true,
            },
        )
        .unwrap();
        println!(
            "{name} ({n} v): brute-force D {exact:.5}; double sweep {:.5} ({:.3}%), 6 sweeps {:.5}, FPS(50) fields {:.5} ({:.3}%)",
            sweep.value,
            100.0 * (exact - sweep.value) / exact,
            more.value,
            fps.diameter,
            100.0 * (exact - fps.diameter) / exact
        );
        assert!(sweep.value <= exact + 1e-12 && more.value <= exact + 1e-12);
        assert!(more.value >= sweep.value);
        assert!(fps.diameter <= exact * (1.0 + 1e-6)); // f32 fields
                                                       // The sweeps can stall at a local maximum (measured: 21.6% short on the
                                                       // ellipsoid, where a and b are each other's farthest points); the FPS fields
                                                       // reach the brute-force value.
        assert!(sweep.value >= 0.75 * exact);
        assert!(fps.diameter >= 0.99 * exact);
    }
}

fn geo_diam(geo: &LocalGeodesics) -> f64 {
    geodesic_diameter(geo, 0, 2).unwrap().value
}

#[test]
fn agd_known_answers() {
    // Constant on a sphere.
    let m = mesh(icosphere(4));
    let geo = LocalGeodesics::new(&m);
    let opts = FpsOptions {
        samples: 200,
        seed: 3,
        fields: true,
    };
    let fps = farthest_point_sampling(&m, &geo, &opts).unwrap();
    let agd = modified_agd(&m, &fps).unwrap();
    let dev = agd
        .values
        .iter()
        .map(|v| (v - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "sphere AGD: max |AGD - 1| = {dev:.5}; mean distance {:.5} (pi/2 = {:.5})",
        agd.mean_distance,
        std::f64::consts::FRAC_PI_2
    );
    assert!(dev < 0.01);
    assert!((agd.mean_distance - std::f64::consts::FRAC_PI_2).abs() < 0.02);

    // Against the exact all-pairs value on a small non-round mesh, and mean 1. Measured
    // max relative errors: 1.70% (50 samples), 1.22% (200), 1.19% (all 2562 vertices as
    // samples): the floor is not the sampling but the first-order scheme's asymmetry
    // g_x(y) != g_y(x) (the estimate uses columns, the reference their mean with rows).
    let base = ellipsoid(4);
    let m = mesh(base.clone());
    let geo = LocalGeodesics::new(&m);
    let exact = modified_agd_exact(&m, &geo).unwrap();
    let mass = &m.operators().mass;
    let area: f64 = mass.iter().sum();
    for (samples, bound) in [(50, 0.025), (200, 0.015), (m.vertex_count(), 0.015)] {
        let fps = farthest_point_sampling(
            &m,
            &geo,
            &FpsOptions {
                samples,
                seed: 5,
                fields: true,
            },
        )
        .unwrap();
        let est = modified_agd(&m, &fps).unwrap();
        let mean: f64 = est.values.iter().zip(mass).map(|(a, w)| a * w).sum::<f64>() / area;
        assert!((mean - 1.0).abs() < 1e-12);
        let err = est
            .values
            .iter()
            .zip(&exact.values)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0, f64::max);
        let (lo, hi) = exact
            .values
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
        println!(
            "ellipsoid ({} v, exact AGD in [{lo:.3}, {hi:.3}]): {samples} samples, max relative error {err:.5}",
            m.vertex_count()
        );
        assert!(err < bound);
    }

    // Invariant under a rigid motion and a scaling (the samples are the same vertices).
    let opts = FpsOptions {
        samples: 80,
        seed: 9,
        fields: true,
    };
    let a = modified_agd(&m, &farthest_point_sampling(&m, &geo, &opts).unwrap()).unwrap();
    for scale in [1.0, 10.0, 0.01] {
        let mt = mesh(transform(base.clone(), scale));
        let gt = LocalGeodesics::new(&mt);
        let b = modified_agd(&mt, &farthest_point_sampling(&mt, &gt, &opts).unwrap()).unwrap();
        let diff = max_abs_diff(&a.values, &b.values);
        println!("AGD after rigid motion and scaling by {scale}: max difference {diff:.2e}");
        assert!(diff < 1e-5);
        assert!((b.mean_distance / a.mean_distance - scale).abs() < 1e-5 * scale);
    }
}

#[test]
fn bad_input_is_an_error() {
    let m = mesh(icosphere(1));
    let n = m.vertex_count();
    let geo = LocalGeodesics::new(&m);
    let invalid = |r: Result<(), Error>| matches!(r, Err(Error::InvalidArgument(_)));
    for samples in [0, n + 1] {
        let opts = FpsOptions {
            samples,
            seed: 0,
            fields: false,
        };
        assert!(invalid(
            farthest_point_sampling(&m, &geo, &opts).map(|_| ())
        ));
    }
    // n samples is fine: every vertex once.
    let all = farthest_point_sampling(
        &m,
        &geo,
        &FpsOptions {
            samples: n,
            seed: 0,
            fields: false,
        },
    )
    .unwrap();
    let mut s = all.samples.clone();
    s.sort_unstable();
    assert_eq!(s, (0..n as u32).collect::<Vec<_>>());
    assert_eq!(all.covering_radius, 0.0);

    let mut ws = geo.workspace();
    assert!(invalid(geo.march(&mut ws, &[], 1.0)));
    assert!(invalid(geo.march(&mut ws, &[(n as u32, 0.0)], 1.0)));
    assert!(invalid(geo.march(&mut ws, &[(0, -1.0)], 1.0)));
    assert!(invalid(geo.march(&mut ws, &[(0, f64::NAN)], 1.0)));
    assert!(invalid(geo.march(&mut ws, &[(0, 0.0)], -1.0)));
    assert!(invalid(geo.march(&mut ws, &[(0, 0.0)], f64::NAN)));
    assert!(invalid(geo.distances(&[n as u32]).map(|_| ())));
    assert!(invalid(
        geo.map_balls(&[0], f64::INFINITY, None, |_, _| ())
            .map(|_| ())
    ));
    assert!(invalid(
        geo.map_balls(&[0], 0.5, Some(0), |_, _| ()).map(|_| ())
    ));
    assert!(invalid(
        geo.map_balls(&[n as u32], 0.5, None, |_, _| ()).map(|_| ())
    ));
    assert!(invalid(geodesic_diameter(&geo, 0, 0).map(|_| ())));
    let no_fields = farthest_point_sampling(
        &m,
        &geo,
        &FpsOptions {
            samples: 5,
            seed: 0,
            fields: false,
        },
    )
    .unwrap();
    assert!(invalid(modified_agd(&m, &no_fields).map(|_| ())));
    // A structure from another mesh is refused.
    let other = mesh(icosphere(2));
    assert!(invalid(
        farthest_point_sampling(&other, &geo, &FpsOptions::default()).map(|_| ())
    ));
    assert!(invalid(modified_agd_exact(&other, &geo).map(|_| ())));
}
