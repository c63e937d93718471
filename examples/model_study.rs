//! Does the network earn its place? A model with the default parameters trained on
//! SCAPE mesh000-004 (words from their vertices, 400 FPS points each, the
//! 5050-1000-800-400 DBN on those 2,000 bags), then raw and spectral matching of the
//! 400 FPS points on three test pairs with the LGA-BoF alone and with the LDF, scored
//! like method.md §6 at 0.08 D, strict and mirror-tolerant (SCAPE's `symmetry.txt`).
//!
//!     cargo run --release --example model_study [-- ../shared/data/scape]

use std::time::Instant;

use ldf::geodesic::sampling::Fps;
use ldf::lgabof::bof_len;
use ldf::matching::raw::raw_matches;
use ldf::matching::spectral::{spectral_matches, SpectralParams};
use ldf::matching::{Match, PointSet};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::Mesh;

fn sample_matrix(f: &Fps, n: usize) -> Vec<f64> {
    let fields = f.fields.as_ref().unwrap();
    let k = f.samples.len();
    let mut d = vec![0.0; k * k];
    for i in 0..k {
        for j in 0..k {
            if i != j {
                let dij = fields[i * n + f.samples[j] as usize] as f64;
                let dji = fields[j * n + f.samples[i] as usize] as f64;
                d[i * k + j] = 0.5 * (dij + dji);
            }
        }
    }
    d
}

fn main() {
    let dir = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .unwrap_or_else(|| "../shared/data/scape".into());
    let read = |i: usize| Mesh::read(format!("{dir}/meshes/mesh{i:03}.ply")).expect("mesh");
    let symmetry: Vec<usize> = std::fs::read_to_string(format!("{dir}/symmetry.txt"))
        .expect("symmetry.txt")
        .lines()
        .map(|l| l.trim().parse().unwrap())
        .collect();
    let train: Vec<Mesh> = (0..5).map(read).collect();
    let refs: Vec<&Mesh> = train.iter().collect();
    let t = Instant::now();
    let model = Model::train(&refs, &ModelParams::default(), &NoProgress).unwrap();
    println!(
        "model: {} words, network {:?} ({} epochs per layer trained), {:.1} s",
        model.codebook.size(),
        model.dbn.params().hidden,
        model
            .dbn
            .epochs_trained()
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("/"),
        t.elapsed().as_secs_f64()
    );
    let pairs = [(10usize, 20usize), (30, 45), (60, 12)];
    // [feature][method] -> (strict, tolerant)
    let mut score = [[(0usize, 0usize); 2]; 2];
    let mut total = 0usize;
    for &(ia, ib) in &pairs {
        let (a, b) = (read(ia), read(ib));
        let fa = a.sampling(400, 0, &NoProgress).unwrap();
        let fb = b.sampling(400, 0, &NoProgress).unwrap();
        let (da, db) = (
            sample_matrix(&fa, a.vertex_count()),
            sample_matrix(&fb, b.vertex_count()),
        );
        let len = bof_len(model.codebook.size());
        let bag_a = model
            .codebook
            .lgabof(&a, &fa.samples, &model.lgabof, &NoProgress)
            .unwrap();
        let bag_b = model
            .codebook
            .lgabof(&b, &fb.samples, &model.lgabof, &NoProgress)
            .unwrap();
        let ldf_a = model.extract(&a, Some(&fa.samples), &NoProgress).unwrap();
        let ldf_b = model.extract(&b, Some(&fb.samples), &NoProgress).unwrap();
        let n = b.vertex_count();
        let fields = fb.fields.as_ref().unwrap();
        let tally = |m: &[Match], slot: &mut (usize, usize)| {
            for x in m {
                let truth = fa.samples[x.source as usize] as usize;
                let err = fields[x.target as usize * n + truth] as f64 / fb.diameter;
                let err_m = fields[x.target as usize * n + symmetry[truth]] as f64 / fb.diameter;
                slot.0 += (err <= 0.08) as usize;
                slot.1 += (err.min(err_m) <= 0.08) as usize;
            }
        };
        for (fi, (xa, xb, dim)) in [(&bag_a, &bag_b, len), (&ldf_a.data, &ldf_b.data, ldf_a.dim)]
            .into_iter()
            .enumerate()
        {
            let pa = PointSet {
                features: xa,
                dim,
                distances: &da,
                diameter: fa.diameter,
            };
            let pb = PointSet {
                features: xb,
                dim,
                distances: &db,
                diameter: fb.diameter,
            };
            tally(&raw_matches(&pa, &pb, false).unwrap(), &mut score[fi][0]);
            tally(
                &spectral_matches(&pa, &pb, &SpectralParams::default()).unwrap(),
                &mut score[fi][1],
            );
        }
        total += fa.samples.len();
    }
    for (fi, name) in ["LGA-BoF (5050)", "LDF (400)"].iter().enumerate() {
        for (mi, method) in ["raw", "spectral"].iter().enumerate() {
            let (s, t) = score[fi][mi];
            println!(
                "{name:15} {method:8}: within 0.08 D {:.1}% strict, {:.1}% mirror-tolerant ({total} matches)",
                100.0 * s as f64 / total as f64,
                100.0 * t as f64 / total as f64
            );
        }
    }
}
