//! DBN training speed (the Rust side of `benches/run_dbn_vs_sklearn.sh`).
//!
//!     cargo run --release --example dbn_bench -- peak
//!     cargo run --release --example dbn_bench -- rbm  <data.f32> <rows> <cols> <hidden> <epochs> <batch>
//!     cargo run --release --example dbn_bench -- dbn  <data.f32> <rows> <cols> <h1,h2,..> <epochs> <batch>
//!     cargo run --release --example dbn_bench -- defaults <data.f32> <rows> <cols>
//!     cargo run --release --example dbn_bench -- step <batch> <visible> <hidden>
//!
//! `<data.f32>`: raw little-endian `f32`, row-major. Prints one `key value` line per
//! figure. Threads: the rayon default (`RAYON_NUM_THREADS`, else one per core).

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use ldf::dbn::{Dbn, DbnObserver, DbnParams, EpochReport};
use rayon::prelude::*;

struct Timer {
    start: Instant,
    last: std::sync::Mutex<Instant>,
    times: std::sync::Mutex<Vec<(usize, usize, f64, f64)>>,
}

impl DbnObserver for Timer {
    fn epoch(&self, r: &EpochReport) -> bool {
        let now = Instant::now();
        let mut last = self.last.lock().unwrap();
        let dt = now.duration_since(*last).as_secs_f64();
        *last = now;
        println!(
            "epoch layer={} epoch={} seconds={dt:.3} train_error={:.6} holdout_error={:.6}",
            r.layer, r.epoch, r.train_error, r.holdout_error
        );
        self.times
            .lock()
            .unwrap()
            .push((r.layer, r.epoch, dt, r.train_error));
        true
    }
}

/// GFLOP/s of a 2048^3 f32 GEMM: one faer `Par::Seq` product per thread on its own
/// fixed block of output columns (the way training runs its products), best of 3.
fn peak() -> f64 {
    let n = 2048;
    let a = Mat::<f32>::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 17) as f32 * 0.01);
    let b = Mat::<f32>::from_fn(n, n, |i, j| ((i * 5 + j * 11) % 13) as f32 * 0.01);
    let mut c = Mat::<f32>::zeros(n, n);
    let threads = rayon::current_num_threads();
    let mut best = 0.0f64;
    for _ in 0..4 {
        let t = Instant::now();
        let block = n.div_ceil(threads * 2).next_multiple_of(64);
        let cols: Vec<usize> = (0..n).step_by(block).collect();
        let mut parts: Vec<Mat<f32>> = cols
            .iter()
            .map(|&j| Mat::zeros(n, block.min(n - j)))
            .collect();
        parts
            .par_iter_mut()
            .zip(cols.par_iter())
            .for_each(|(p, &j)| {
                let w = p.ncols();
                matmul(
                    p.as_mut(),
                    Accum::Replace,
                    a.as_ref(),
                    b.as_ref().subcols(j, w),
                    1.0,
                    Par::Seq,
                );
            });
        let dt = t.elapsed().as_secs_f64();
        best = best.max(2.0 * (n as f64).powi(3) / dt / 1e9);
        std::hint::black_box(&parts);
    }
    matmul(
        c.as_mut(),
        Accum::Replace,
        a.as_ref(),
        b.as_ref(),
        1.0,
        Par::Seq,
    );
    std::hint::black_box(&c);
    best
}

fn read(path: &str, n: usize) -> Vec<f32> {
    let bytes = std::fs::read(path).expect("read the data file");
    assert_eq!(
        bytes.len(),
        n * 4,
        "the data file holds {} bytes, {} expected",
        bytes.len(),
        n * 4
    );
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    println!("threads {}", rayon::current_num_threads());
    match args[0].as_str() {
        "peak" => println!("faer_peak_gflops {:.1}", peak()),
        "step" => {
            // One CD-1 step on a batch: best of 30 (robust to other load on the machine).
            let (b, v, h): (usize, usize, usize) = (
                args[1].parse().unwrap(),
                args[2].parse().unwrap(),
                args[3].parse().unwrap(),
            );
            let s = ldf::dbn::rng::Stream::new(1, &[1]);
            let batch: Vec<f32> = (0..b * v).map(|k| s.uniform(k as u64)).collect();
            let w: Vec<f32> = (0..v * h)
                .map(|k| 0.01 * s.normal(k as u64) as f32)
                .collect();
            let mut rbm = ldf::dbn::Rbm::from_parts(
                ldf::dbn::VisibleUnits::Bernoulli,
                v,
                h,
                w,
                vec![0.0; v],
                vec![0.0; h],
            )
            .unwrap();
            let mut st = ldf::dbn::CdState::new(v, h, b).unwrap();
            let hy = ldf::dbn::CdHyper {
                learning_rate: 0.1,
                momentum: 0.9,
                weight_decay: 2e-4,
                cd_k: 1,
            };
            let mut best = f64::INFINITY;
            for i in 0..30 {
                let t = Instant::now();
                rbm.cd_step(
                    &mut st,
                    &batch,
                    b,
                    &hy,
                    ldf::dbn::Draws::Seeded(ldf::dbn::rng::Stream::new(0, &[i])),
                )
                .unwrap();
                best = best.min(t.elapsed().as_secs_f64());
            }
            let flops = 10.0 * (b * v * h) as f64;
            println!("step_ms {:.2} gflops {:.1}", best * 1e3, flops / best / 1e9);
        }
        mode @ ("rbm" | "dbn" | "defaults") => {
            let rows: usize = args[2].parse().unwrap();
            let cols: usize = args[3].parse().unwrap();
            let data = read(&args[1], rows * cols);
            let params = if mode == "defaults" {
                DbnParams::default()
            } else {
                DbnParams {
                    hidden: args[4].split(',').map(|s| s.parse().unwrap()).collect(),
                    epochs: args[5].parse().unwrap(),
                    batch_size: args[6].parse().unwrap(),
                    holdout_fraction: 0.0,
                    ..DbnParams::default()
                }
            };
            let hidden = params.hidden.clone();
            let timer = Timer {
                start: Instant::now(),
                last: std::sync::Mutex::new(Instant::now()),
                times: Default::default(),
            };
            let dbn = Dbn::train(&data, rows, cols, &params, &timer).expect("train");
            let total = timer.start.elapsed().as_secs_f64();
            let times = timer.times.lock().unwrap();
            let mut sizes = vec![cols];
            sizes.extend(&hidden);
            for (l, w) in sizes.windows(2).enumerate() {
                let t: Vec<f64> = times.iter().filter(|x| x.0 == l).map(|x| x.2).collect();
                // Skip the first epoch of layer 0 in the mean when there are more (it
                // includes the bias initialization); report it anyway.
                let mean = t.iter().sum::<f64>() / t.len() as f64;
                let flops = 10.0 * rows as f64 * w[0] as f64 * w[1] as f64;
                println!(
                    "layer {l} {}x{} epochs {} mean_epoch_seconds {mean:.3} gflops {:.1}",
                    w[0],
                    w[1],
                    t.len(),
                    flops / mean / 1e9
                );
            }
            println!("{mode}_total_seconds {total:.3}");
            println!("epochs_trained {:?}", dbn.epochs_trained());
        }
        other => panic!("unknown mode {other}"),
    }
}
