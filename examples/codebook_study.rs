//! Which soft-quantization width `k_BoF` to default to: a codebook (K = 100, defaults)
//! trained on SCAPE mesh000-004, the LGA-BoFs of 400 farthest point samples on test
//! pairs of other poses, matched raw (nearest bag, L2), scored by the geodesic error of
//! the match divided by the geodesic diameter (SCAPE shares one numbering, so the truth
//! is the identity; "mirror-tolerant" also accepts the left-right image from
//! `symmetry.txt`). Prints the fraction of matches within 0.08 D for several `k_BoF`,
//! and the mean number of words a vertex effectively uses (exp of the entropy of theta).
//! Spectral matching, and the LDF next to the LGA-BoF: `examples/model_study.rs`.
//!
//!     cargo run --release --example codebook_study [-- ../shared/data/scape] [--spectral]
//!
//! `--spectral`: the default `k_BoF` only, with spectral matching next to raw.

use std::time::Instant;

use ldf::codebook::{Codebook, CodebookParams};
use ldf::lgabof::LgaBofParams;
use ldf::matching::spectral::{spectral_matches, SpectralParams};
use ldf::matching::PointSet;
use ldf::progress::NoProgress;
use ldf::Mesh;

fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "../shared/data/scape".into());
    let read = |i: usize| Mesh::read(format!("{dir}/meshes/mesh{i:03}.ply")).expect("mesh");
    let symmetry: Vec<usize> = std::fs::read_to_string(format!("{dir}/symmetry.txt"))
        .expect("symmetry.txt")
        .lines()
        .map(|l| l.trim().parse().unwrap())
        .collect();
    let t = Instant::now();
    let train: Vec<Mesh> = (0..5).map(read).collect();
    let refs: Vec<&Mesh> = train.iter().collect();
    let cb = Codebook::train(&refs, &CodebookParams::default(), &NoProgress).unwrap();
    println!(
        "codebook: {} words from {} points of {} shapes in {:.1} s ({} iterations, converged {}), sigma_min {:.4}",
        cb.size(),
        cb.training.points,
        cb.training.shapes,
        t.elapsed().as_secs_f64(),
        cb.training.iterations,
        cb.training.converged,
        cb.sigma_min
    );
    let pairs = [(10usize, 20usize), (30, 45), (60, 12)];
    let tests: Vec<(Mesh, Mesh)> = pairs.iter().map(|&(a, b)| (read(a), read(b))).collect();
    let only_default = std::env::args().any(|a| a == "--spectral");
    let widths: &[f64] = if only_default {
        &[1.0]
    } else {
        &[0.25, 0.5, 1.0, 2.0, 4.0, 8.0]
    };
    for &k_bof in widths {
        let (mut s_strict, mut s_tolerant) = (0usize, 0usize);
        let cbk = Codebook {
            k_bof,
            ..cb.clone()
        };
        let (mut strict, mut tolerant, mut total, mut words) = (0usize, 0usize, 0usize, 0.0);
        for (a, b) in &tests {
            let fa = a.sampling(400, 0, &NoProgress).unwrap();
            let fb = b.sampling(400, 0, &NoProgress).unwrap();
            let ba = cbk
                .lgabof(a, &fa.samples, &LgaBofParams::default(), &NoProgress)
                .unwrap();
            let bb = cbk
                .lgabof(b, &fb.samples, &LgaBofParams::default(), &NoProgress)
                .unwrap();
            let theta = cbk
                .assign(&cbk.descriptor.compute(a, &NoProgress).unwrap())
                .unwrap();
            let entropy: f64 = theta
                .chunks_exact(cbk.size())
                .map(|r| {
                    (-r.iter()
                        .filter(|&&x| x > 0.0)
                        .map(|&x| x * x.ln())
                        .sum::<f64>())
                    .exp()
                })
                .sum::<f64>()
                / a.vertex_count() as f64;
            words += entropy / tests.len() as f64;
            let len = ldf::lgabof::bof_len(cbk.size());
            let fields = fb.fields.as_ref().unwrap();
            let n = b.vertex_count();
            for (i, &va) in fa.samples.iter().enumerate() {
                let q = &ba[i * len..(i + 1) * len];
                let best = (0..fb.samples.len())
                    .min_by(|&x, &y| {
                        let d = |j: usize| -> f32 {
                            bb[j * len..(j + 1) * len]
                                .iter()
                                .zip(q)
                                .map(|(u, v)| (u - v) * (u - v))
                                .sum()
                        };
                        d(x).total_cmp(&d(y))
                    })
                    .unwrap();
                // Both meshes keep every vertex, so working ids are SCAPE's ids.
                let truth = va as usize;
                let err = fields[best * n + truth] as f64 / fb.diameter;
                let err_m = fields[best * n + symmetry[truth]] as f64 / fb.diameter;
                strict += (err <= 0.08) as usize;
                tolerant += (err.min(err_m) <= 0.08) as usize;
                total += 1;
            }
            if only_default {
                let sample_matrix = |f: &ldf::geodesic::sampling::Fps, n: usize| -> Vec<f64> {
                    let fields = f.fields.as_ref().unwrap();
                    let k = f.samples.len();
                    let mut d = vec![0.0; k * k];
                    for i in 0..k {
                        for j in 0..k {
                            let dij = fields[i * n + f.samples[j] as usize] as f64;
                            let dji = fields[j * n + f.samples[i] as usize] as f64;
                            d[i * k + j] = if i == j { 0.0 } else { 0.5 * (dij + dji) };
                        }
                    }
                    d
                };
                let (da, db) = (sample_matrix(&fa, a.vertex_count()), sample_matrix(&fb, n));
                let pa = PointSet::new(&ba, len).with_distances(&da, fa.diameter);
                let pb = PointSet::new(&bb, len).with_distances(&db, fb.diameter);
                for m in spectral_matches(&pa, &pb, &SpectralParams::default()).unwrap() {
                    let truth = fa.samples[m.source as usize] as usize;
                    let err = fields[m.target as usize * n + truth] as f64 / fb.diameter;
                    let err_m =
                        fields[m.target as usize * n + symmetry[truth]] as f64 / fb.diameter;
                    s_strict += (err <= 0.08) as usize;
                    s_tolerant += (err.min(err_m) <= 0.08) as usize;
                }
            }
        }
        println!(
            "k_BoF {k_bof:5}: {:.1} words per vertex; raw LGA-BoF matches within 0.08 D: {:.1}% strict, {:.1}% mirror-tolerant ({total} matches)",
            words,
            100.0 * strict as f64 / total as f64,
            100.0 * tolerant as f64 / total as f64
        );
        if only_default {
            println!(
                "            spectral LGA-BoF matches within 0.08 D: {:.1}% strict, {:.1}% mirror-tolerant",
                100.0 * s_strict as f64 / total as f64,
                100.0 * s_tolerant as f64 / total as f64
            );
        }
    }
}
