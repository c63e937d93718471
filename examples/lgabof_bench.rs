//! Times the LGA-BoF of a mesh's 400 farthest point samples once the mesh's geodesic
//! products are cached, and, with `--study`, how the anchor
//! density (`nodes_per_ball`) trades time for accuracy against the exact all-pairs sum
//! (on the first 40 points). Words: the mesh's own scaled SI-HKS + AGD at 100 farthest
//! points, a stand-in vocabulary of K = 100 (neither the time nor the estimate's error
//! depends on how the words were found).
//!
//!     cargo run --release --example lgabof_bench -- ../shared/data/scape/meshes/mesh000.ply [--study]
//!
//! Threads: rayon's default (all cores) unless RAYON_NUM_THREADS is set.

use std::time::Instant;

use ldf::codebook::descriptor::DescriptorParams;
use ldf::codebook::quantize::{sigma_min, soft_assign};
use ldf::codebook::scaling::Scaling;
use ldf::lgabof::{lgabof, BofWeighting, LgaBofParams};
use ldf::progress::NoProgress;
use ldf::Mesh;

fn main() {
    let path = std::env::args().nth(1).expect("a mesh path");
    let mesh = Mesh::read(&path).expect("mesh");
    let t = Instant::now();
    let dp = DescriptorParams::default();
    let dim = dp.dim();
    let mut desc = dp.compute(&mesh, &NoProgress).unwrap();
    let scaling = Scaling::fit([&desc[..]], dim).unwrap();
    scaling.apply(&mut desc);
    let fps = mesh.sampling(400, 0, &NoProgress).unwrap();
    let diameter = fps.diameter;
    let words: Vec<f64> = fps.samples[..100]
        .iter()
        .flat_map(|&v| desc[v as usize * dim..(v as usize + 1) * dim].to_vec())
        .collect();
    let s = sigma_min(&words, dim).unwrap();
    let theta = soft_assign(&words, dim, s * s, &desc);
    println!(
        "{path}: {} vertices, D = {diameter:.4}; descriptors + sampling {:.2} s; {} threads",
        mesh.vertex_count(),
        t.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let points = &fps.samples[..];
    let nnz = theta.iter().filter(|&&x| x > 0.0).count() as f64 / mesh.vertex_count() as f64;
    let big = theta.iter().filter(|&&x| x > 1e-6).count() as f64 / mesh.vertex_count() as f64;
    println!("soft assignments: {nnz:.1} non-zero shares per vertex, {big:.1} above 1e-6");
    let study = std::env::args().any(|a| a == "--study");
    {
        let cap = ldf::lgabof::DEFAULT_NODES_PER_BALL;
        let r = LgaBofParams::default().radius * diameter;
        let na = ldf::lgabof::anchor_count(&mesh, &LgaBofParams::default(), diameter);
        let params = LgaBofParams::default();
        let t = Instant::now();
        lgabof(&mesh, &theta, 100, diameter, points, &params).unwrap();
        let cold = t.elapsed().as_secs_f64();
        let marches = mesh.anchor_marches(na, points, r).unwrap();
        println!(
            "anchors: {na}, {} marched, {} values, reach {:.3} D (r = 0.08 D, covering radius {:.3} D)",
            marches.marched().0,
            marches.marched().1,
            marches.reach / diameter,
            marches.fps.covering_radius / diameter,
        );
        let mut warm = f64::INFINITY;
        let c0 = cpu_seconds();
        let reps: usize = std::env::var("LDF_BENCH_REPS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(3);
        for _ in 0..reps {
            let t = Instant::now();
            lgabof(&mesh, &theta, 100, diameter, points, &params).unwrap();
            warm = warm.min(t.elapsed().as_secs_f64());
        }
        println!(
            "LGA-BoF, 400 points, defaults (nodes_per_ball {cap}, area-weighted): first call {cold:.3} s \
             (anchor marches included); with the anchor marches cached {warm:.3} s (best of 3; {:.3} s CPU per run)",
            (cpu_seconds() - c0) / reps as f64
        );
        if !study {
            return;
        }
    }
    let t = Instant::now();
    println!(
        "mean ball size {:.0} ({:.3} s for the 400 balls alone)",
        ball_sizes(&mesh, points, 0.08 * diameter),
        t.elapsed().as_secs_f64()
    );
    for weighting in [BofWeighting::Area, BofWeighting::Plain] {
        let exact_params = LgaBofParams {
            nodes_per_ball: None,
            weighting,
            ..Default::default()
        };
        let t = Instant::now();
        let exact = lgabof(&mesh, &theta, 100, diameter, &points[..40], &exact_params).unwrap();
        println!(
            "{weighting:?}: exact, 40 points: {:.2} s",
            t.elapsed().as_secs_f64()
        );
        for cap in [8, 16, 24, 32, 48, 64, 96] {
            let params = LgaBofParams {
                nodes_per_ball: Some(cap),
                weighting,
                ..Default::default()
            };
            let t = Instant::now();
            let all = lgabof(&mesh, &theta, 100, diameter, points, &params).unwrap();
            let secs = t.elapsed().as_secs_f64();
            let len = 5050;
            let mut errs: Vec<f64> = (0..40)
                .map(|p| {
                    let a = &all[p * len..(p + 1) * len];
                    let b = &exact[p * len..(p + 1) * len];
                    let num: f64 = a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum();
                    let den: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
                    (num / den).sqrt()
                })
                .collect();
            errs.sort_by(f64::total_cmp);
            println!(
                "  nodes_per_ball {cap:3}: 400 points {secs:.3} s; relative Frobenius error vs exact: mean {:.4}, max {:.4}",
                errs.iter().sum::<f64>() / 40.0,
                errs[39]
            );
        }
    }
}

fn ball_sizes(mesh: &Mesh, points: &[u32], radius: f64) -> f64 {
    let geo = mesh.local_geodesics();
    let mut ws = geo.workspace();
    let total: usize = points
        .iter()
        .map(|&p| geo.ball(&mut ws, p, radius).unwrap().vertices.len())
        .sum();
    total as f64 / points.len() as f64
}

/// This process's user + system CPU time, from /proc (Linux).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks: f64 = fields.get(11).and_then(|u| u.parse().ok()).unwrap_or(0.0)
        + fields.get(12).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}
