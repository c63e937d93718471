//! Times feature extraction with a trained model, stage by stage, on fresh meshes (the
//! per-shape products are cached on a mesh, so every repeat reads the file anew): mesh
//! reading and cleaning, operators + spectrum, SI-HKS, the farthest point sampling with
//! its distance fields and the diameter, the AGD, the LGA-BoF's anchor marches, the
//! LGA-BoF's per-ball products, the network, and, on another fresh mesh, the whole
//! `Model::extract` (with geometry) end to end. Prints the min and median of each over
//! the repeats, and a checksum of the features (to compare builds).
//!
//!     cargo run --release --example extract_stages -- MODEL REPEATS MESH...
//!
//! Threads: rayon's default (all cores) unless RAYON_NUM_THREADS is set.

use std::time::Instant;

use ldf::lgabof::anchor_count;
use ldf::model::Model;
use ldf::progress::NoProgress;
use ldf::Mesh;

const STAGES: [&str; 11] = [
    "read + clean",
    "operators + spectrum",
    "SI-HKS",
    "sampling + fields + diameter",
    "AGD",
    "LGA-BoF: anchor marches",
    "LGA-BoF: balls",
    "network",
    "sum of stages",
    "extract (end to end)",
    "  of the balls: soft assignment",
];

fn stats(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (v[0], v[v.len() / 2])
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let model = Model::load(&args[0]).expect("model");
    let repeats: usize = args[1].parse().expect("repeats");
    let d = &model.codebook.descriptor;
    println!(
        "{} threads; model: K = {}, {} samples, spectrum k = {}",
        rayon::current_num_threads(),
        model.codebook.size(),
        model.samples,
        d.spectrum_k
    );
    for path in &args[2..] {
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); STAGES.len()];
        let mut vertices = 0;
        let mut checksum = 0.0f64;
        let mut marched = (0, 0);
        for _ in 0..repeats {
            let mut t = Instant::now();
            let mut lap = |i: usize, times: &mut Vec<Vec<f64>>| {
                times[i].push(t.elapsed().as_secs_f64());
                t = Instant::now();
            };
            let mesh = Mesh::read(path).expect("mesh");
            lap(0, &mut times);
            let n = mesh.vertex_count();
            vertices = n;
            mesh.spectrum(d.spectrum_k.min(n)).unwrap();
            lap(1, &mut times);
            mesh.sihks(d.spectrum_k.min(n), &d.sihks, &NoProgress)
                .unwrap();
            lap(2, &mut times);
            let fps = mesh
                .sampling(model.samples.min(n), model.seed, &NoProgress)
                .unwrap();
            let diameter = mesh
                .sampling(d.agd_samples.min(n), d.agd_seed, &NoProgress)
                .unwrap()
                .diameter;
            lap(3, &mut times);
            mesh.agd(d.agd_samples.min(n), d.agd_seed, &NoProgress)
                .unwrap();
            lap(4, &mut times);
            let points = fps.samples.clone();
            let anchors = anchor_count(&mesh, &model.lgabof, diameter);
            let marches = mesh
                .anchor_marches(anchors, &points, model.lgabof.radius * diameter)
                .unwrap();
            lap(5, &mut times);
            marched = marches.marched();
            let bags = model
                .codebook
                .lgabof(&mesh, &points, &model.lgabof, &NoProgress)
                .unwrap();
            lap(6, &mut times);
            let cols = ldf::lgabof::bof_len(model.codebook.size());
            let f = model.network_features(&bags, points.len(), cols).unwrap();
            lap(7, &mut times);
            let sum: f64 = (0..8).map(|i| *times[i].last().unwrap()).sum();
            times[8].push(sum);
            // The part of the balls' time that is the soft assignment of the
            // descriptors to the words (cached descriptors, so this is the assignment).
            let t1 = Instant::now();
            let descriptors = d.compute(&mesh, &NoProgress).unwrap();
            let _theta = model.codebook.assign(&descriptors).unwrap();
            times[10].push(t1.elapsed().as_secs_f64());
            let fresh = Mesh::read(path).expect("mesh");
            let t0 = Instant::now();
            let e = model.extract(&fresh, None, &NoProgress).unwrap();
            times[9].push(t0.elapsed().as_secs_f64());
            assert_eq!(e.data, f, "the staged features are extraction's");
            checksum = f.iter().map(|&x| x as f64).sum();
        }
        println!("{path}: {vertices} vertices, {repeats} repeats, checksum {checksum:.9e}");
        println!(
            "  {} anchors marched, {} values in all ({:.0} per march)",
            marched.0,
            marched.1,
            marched.1 as f64 / marched.0.max(1) as f64
        );
        for (name, v) in STAGES.iter().zip(times.iter_mut()) {
            let (min, med) = stats(v);
            println!("  {name:<30} min {min:7.3} s  median {med:7.3} s");
        }
    }
}
