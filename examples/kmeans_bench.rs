//! Times `ldf::codebook::kmeans::cluster` on one point matrix: a raw little-endian f64
//! file (`--data FILE --n N --dim D`, row-major), or without `--data` a seeded Gaussian
//! mixture of 500,000 x 7 points clipped to [-1, 1]. Prints one `key=value` line per run
//! (read by `benches/kmeans_vs_sklearn.py`). Threads: rayon's pool, so
//! `RAYON_NUM_THREADS` (or `--threads`).
//!
//! ```sh
//! cargo run --release --example kmeans_bench -- --method mwk --k 100
//! cargo run --release --example kmeans_bench -- --method kpp --threads 2
//! cargo run --release --example kmeans_bench -- --method mwk --init-sample 0 --max-iter 1
//! ```

use std::time::Instant;

use ldf::codebook::kmeans::{cluster, ClusterMethod, ClusterParams};
use ldf::progress::{NoProgress, Tracker};

fn main() {
    let mut args = std::env::args().skip(1);
    let mut file = None;
    let (mut n, mut dim) = (500_000usize, 7usize);
    let mut params = ClusterParams::default();
    let mut threads = 0usize;
    let mut reps = 1usize;
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--data" => file = Some(val()),
            "--n" => n = val().parse().unwrap(),
            "--dim" => dim = val().parse().unwrap(),
            "--k" => params.k = val().parse().unwrap(),
            "--beta" => params.beta = val().parse().unwrap(),
            "--seed" => params.seed = val().parse().unwrap(),
            "--init-sample" => params.init_sample = val().parse().unwrap(),
            "--max-iter" => params.max_iterations = val().parse().unwrap(),
            "--tolerance" => params.tolerance = val().parse().unwrap(),
            "--threads" => threads = val().parse().unwrap(),
            "--reps" => reps = val().parse().unwrap(),
            "--method" => {
                params.method = match val().as_str() {
                    "mwk" => ClusterMethod::MinkowskiWeighted,
                    "kpp" => ClusterMethod::KMeansPlusPlus,
                    m => panic!("--method mwk or kpp, not {m}"),
                }
            }
            _ => panic!("unknown argument {a}"),
        }
    }
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .unwrap();
    }
    let data = match &file {
        Some(path) => {
            let bytes = std::fs::read(path).expect("read --data");
            assert_eq!(bytes.len(), n * dim * 8, "--data size is not n*dim*8 bytes");
            bytes
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
                .collect()
        }
        None => mixture(n, dim, 40, 7),
    };
    for _ in 0..reps {
        let t = Instant::now();
        let c = cluster(&data, n, dim, &params, &Tracker::new(&NoProgress)).expect("cluster");
        let secs = t.elapsed().as_secs_f64();
        let used: std::collections::HashSet<u32> = c.labels.iter().copied().collect();
        println!(
            "method={} n={n} dim={dim} k={} beta={} init_sample={} threads={} seconds={secs:.3} \
             iterations={} converged={} criterion={:.6e} anomalous={} reseeded={} nonempty={}",
            if params.method == ClusterMethod::KMeansPlusPlus {
                "kpp"
            } else {
                "mwk"
            },
            c.k,
            params.beta,
            params.init_sample,
            rayon::current_num_threads(),
            c.iterations,
            c.converged,
            c.criterion,
            c.anomalous_clusters,
            c.reseeded,
            used.len()
        );
    }
}

/// `n x dim` points from `m` Gaussian blobs (random centres in [-0.8, 0.8], scales
/// 0.05..0.25), clipped to [-1, 1]; seeded, in-house generator.
fn mixture(n: usize, dim: usize, m: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    let mut next = move || {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let centres: Vec<f64> = (0..m * dim).map(|_| 1.6 * next() - 0.8).collect();
    let scales: Vec<f64> = (0..m).map(|_| 0.05 + 0.2 * next()).collect();
    let mut out = Vec::with_capacity(n * dim);
    for _ in 0..n {
        let j = ((next() * m as f64) as usize).min(m - 1);
        for v in 0..dim {
            let g = (-2.0 * (1.0 - next()).ln()).sqrt() * (std::f64::consts::TAU * next()).cos();
            out.push((centres[j * dim + v] + scales[j] * g).clamp(-1.0, 1.0));
        }
    }
    out
}
