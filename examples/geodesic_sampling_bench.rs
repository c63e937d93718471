//! Times the geodesic pipeline of one mesh: a full fast-marching field, farthest point
//! sampling with fields, the diameter, the modified AGD, and the LGA-BoF balls
//! (radius 0.08 D) with their in-ball all-pairs distances.
//!
//!     cargo run --release --example geodesic_sampling_bench                  # icosphere(5)
//!     cargo run --release --example geodesic_sampling_bench -- mesh.ply [samples] [seed]
//!
//! Thread count: rayon's default (all cores) unless RAYON_NUM_THREADS is set.
//! `LDF_BENCH_BALLS_ONLY=1`: only the stencils, FPS (for D and the centres) and the balls;
//! `LDF_BENCH_NO_BALLS=1`: everything but the balls.

use std::time::Instant;

use ldf::geodesic::agd::modified_agd;
use ldf::geodesic::local::LocalGeodesics;
use ldf::geodesic::sampling::{farthest_point_sampling, geodesic_diameter, FpsOptions};
use ldf::progress::NoProgress;
use ldf::shapes::icosphere;
use ldf::Mesh;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = match args.first() {
        Some(path) => Mesh::read(path),
        None => {
            let (p, t) = icosphere(5);
            Mesh::new(&p, &t)
        }
    }
    .unwrap_or_else(|e| {
        eprintln!("cannot read the mesh: {e}");
        std::process::exit(1)
    });
    let samples: usize = args.get(1).map_or(400, |s| s.parse().expect("samples"));
    let seed: u64 = args.get(2).map_or(0, |s| s.parse().expect("seed"));
    println!(
        "mesh {}: {} vertices, {} triangles, area {:.4}; {} rayon threads",
        args.first().map_or("icosphere(5)", |s| s.as_str()),
        mesh.vertex_count(),
        mesh.triangle_count(),
        mesh.total_area(),
        rayon::current_num_threads()
    );
    let _ = mesh.operators(); // lumped mass, not part of the geodesic timings

    let t = Instant::now();
    let geo = LocalGeodesics::new(&mesh);
    let (obtuse, unfolded) = geo.obtuse_corner_counts();
    println!(
        "  stencils              {:8.1} ms  ({obtuse} obtuse corners, {unfolded} unfolded)",
        ms(t)
    );

    let balls_only = std::env::var("LDF_BENCH_BALLS_ONLY").is_ok_and(|v| v == "1");
    if balls_only {
        let opts = FpsOptions {
            samples,
            seed,
            fields: true,
        };
        let fps = farthest_point_sampling(&mesh, &geo, &opts).expect("fps");
        balls(&mesh, &geo, &fps);
        return;
    }

    let t = Instant::now();
    let field = geo.distances(&[0]).expect("field");
    let reps = 10;
    for _ in 1..reps {
        let _ = geo.distances(&[0]).expect("field");
    }
    println!(
        "  full FMM field        {:8.2} ms  (mean of {reps}; max distance {:.4})",
        ms(t) / reps as f64,
        field.iter().cloned().fold(0.0, f64::max)
    );

    let t = Instant::now();
    let d2 = geodesic_diameter(&geo, seed, 2).expect("diameter");
    println!(
        "  double sweep D        {:8.1} ms  D >= {:.5}",
        ms(t),
        d2.value
    );

    let t = Instant::now();
    let opts = FpsOptions {
        samples,
        seed,
        fields: false,
    };
    let fps0 = farthest_point_sampling(&mesh, &geo, &opts).expect("fps");
    println!(
        "  FPS({samples}) selection    {:8.1} ms  covering radius {:.5}",
        ms(t),
        fps0.covering_radius
    );

    let t = Instant::now();
    let opts = FpsOptions {
        fields: true,
        ..opts
    };
    let fps = farthest_point_sampling(&mesh, &geo, &opts).expect("fps");
    let t_fps = ms(t);
    println!(
        "  FPS({samples}) + fields     {:8.1} ms  D >= {:.5} (max over fields)",
        t_fps, fps.diameter
    );
    let t = Instant::now();
    let agd = modified_agd(&mesh, &fps).expect("agd");
    let t_agd = ms(t);
    let (lo, hi) = agd
        .values
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    println!(
        "  AGD from fields       {:8.1} ms  range [{lo:.3}, {hi:.3}], mean distance {:.5}",
        t_agd, agd.mean_distance
    );
    println!(
        "  FPS + D + AGD total   {:8.1} ms  (fast-marching fields)",
        t_fps + t_agd
    );

    // What the C API runs (ldf_mesh_fps_fields, ldf_mesh_geodesic_diameter,
    // ldf_mesh_agd): fast-marching selection, heat-method fields (factorization
    // included), on a fresh copy of the mesh so that nothing is cached.
    let fresh = Mesh::new(
        &mesh
            .positions()
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<_>>(),
        &mesh
            .triangles()
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<_>>(),
    )
    .expect("copy");
    let _ = fresh.operators();
    let t = Instant::now();
    let sampled = fresh
        .sampling(samples, seed, &NoProgress)
        .expect("sampling");
    let t_sampling = ms(t);
    let t = Instant::now();
    let agd_heat = fresh.agd(samples, seed, &NoProgress).expect("agd");
    let t_agd_heat = ms(t);
    let worst = agd_heat
        .values
        .iter()
        .zip(&agd.values)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "  C API path: FPS + heat fields {:8.1} ms, AGD {:6.1} ms, total {:8.1} ms  D >= {:.5}; |AGD heat - AGD FMM| <= {worst:.4}",
        t_sampling,
        t_agd_heat,
        t_sampling + t_agd_heat,
        sampled.diameter
    );

    if std::env::var_os("LDF_BENCH_NO_BALLS").is_some() {
        return;
    }
    balls(&mesh, &geo, &fps);
}

/// The LGA-BoF balls (radius 0.08 D) around the FPS samples, with their in-ball
/// all-pairs distances: all vertices, then at most 150 and 64 nodes.
fn balls(mesh: &Mesh, geo: &LocalGeodesics, fps: &ldf::geodesic::sampling::Fps) {
    let radius = 0.08 * fps.diameter;
    for max_nodes in [None, Some(150), Some(64)] {
        if max_nodes.is_none() && mesh.vertex_count() > 20_000 {
            // Thousands of vertices per ball: the all-vertices variant takes minutes.
            println!("  (all-vertex in-ball pairs skipped above 20k vertices)");
            continue;
        }
        let t = Instant::now();
        let stats = geo
            .map_balls(&fps.samples, radius, max_nodes, |_, b| {
                let max = b.pairwise.iter().cloned().fold(0.0, f64::max);
                (b.ball.vertices.len(), b.nodes.len(), max)
            })
            .expect("balls");
        let t_balls = ms(t);
        let mean_m = stats.iter().map(|s| s.0).sum::<usize>() as f64 / stats.len() as f64;
        let max_m = stats.iter().map(|s| s.0).max().unwrap_or(0);
        let pairs: usize = stats.iter().map(|s| s.1 * s.1).sum();
        // One march per node, each accepting the whole ball.
        let pops: usize = stats.iter().map(|s| s.0 * s.1).sum();
        let max_pair = stats.iter().map(|s| s.2).fold(0.0, f64::max);
        let label = max_nodes.map_or("all vertices".to_string(), |k| format!("<= {k} nodes"));
        println!(
            "  {} balls r=0.08D, pairwise, {label:>12}: {:8.1} ms  (m mean {mean_m:.0}, max {max_m}; {:.2} M pairs; {:.1} M pops, {:.0} ns/pop/thread; max pair {:.3} r)",
            stats.len(),
            t_balls,
            pairs as f64 / 1e6,
            pops as f64 / 1e6,
            t_balls * 1e6 * rayon::current_num_threads() as f64 / pops as f64,
            max_pair / radius
        );
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
