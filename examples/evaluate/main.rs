//! The evaluation harness (docs/results.md): split a data set 50/50 by seed (FAUST:
//! 000-079 / 080-099), train a model on the training half, extract the test shapes'
//! LDF, LGA-BoF and SI-HKS at 400 FPS points, match every test pair within a class by
//! raw and spectral matching, each with and without the orientation refinement, and
//! score them strict and mirror-tolerant. Writes `report.md` (the headline table next to
//! the paper's), `curves.csv`, `curves_strict.png`, `curves_mirror.png`, a coloured PLY
//! pair, and `model.ldf`.
//!
//!     cargo run --release --example evaluate -- ../shared/data/scape
//!     cargo run --release --example evaluate -- ../shared/data/tosca --out eval/tosca
//!
//! Options: `--out DIR` (default `eval/<set>`), `--seed S` (split; default 0),
//! `--max-pairs N` (test pairs per class, a seeded draw; default 0 = all),
//! `--model FILE` (use a trained model), `--epochs N` (DBN epochs per layer),
//! `--samples N` (feature points per shape; default 400), `--zoomout-flips F` (the
//! ZoomOut rows from `2^F` starts, `ZoomOutParams::flips`; default 0, one start),
//! `--cycle H` (adds three collection rows for LDF: every test shape of a class matched
//! to and from `H` hub shapes of it, ZoomOut from 8 starts; `+cycle`, each pair's
//! result picked by cycle consistency, `ldf::matching::cycle`; `+cycle+vote`, those
//! maps after a round of the pointwise vote through the other shapes, what
//! `match_collection` returns by default; `spectral+orient+zoomout+vote`, the vote on
//! the one-start maps instead; default 0, off), `--dense LIST` (the dense rows: each
//! test pair mapped densely, `ldf::matching::dense::dense_map` with the defaults, seeded
//! by each listed feature, of `LDF`, `SI-HKS`, `LGA-BoF`; default `LDF,SI-HKS`; `none`:
//! no dense rows), `--dense-vertices N` (source vertices scored per dense map, spread by
//! a stride, as `dense_eval --score-vertices`; default 0, every vertex with a ground
//! truth). The dense rows are also written per pair to `dense.csv`, and the first
//! pair's LDF map to `dense.png`, `dense_*.ply` and `dense_*.txt`. The dense rows keep
//! the mesh of every test shape in a pair (about 33 MB at SCAPE's 12.5k vertices: 1.2 GB
//! more for SCAPE's 36); `--dense none` saves it. Scoring every vertex costs the square
//! of the vertex count (a SCAPE pair: 4-5 s on 2 cores for the map and the scoring); on
//! TOSCA's 50k-vertex meshes pass `--dense-vertices 2000`, as docs/dense.md scores them.

#[path = "../common/mod.rs"]
mod common;

use std::path::PathBuf;

use common::dataset::{Dataset, Split};
use common::pipeline::{run, Options, FEATURES};
use ldf::model::ModelParams;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut dir = None;
    let mut out = None;
    let mut seed = None;
    let mut max_pairs = 0;
    let mut model_path = None;
    let mut zoomout_flips = 0;
    let mut cycle_hubs = 0;
    let mut dense: Vec<&'static str> = vec!["LDF", "SI-HKS"];
    let mut dense_vertices = 0;
    let mut params = ModelParams::default();
    let usage = "usage: evaluate [DATASET_DIR] [--out DIR] [--seed S] [--max-pairs N] \
                 [--model FILE] [--epochs N] [--samples N] [--zoomout-flips F] [--cycle H] \
                 [--dense LIST|none] [--dense-vertices N]";
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .unwrap_or_else(|| panic!("{name} needs a value\n{usage}"))
        };
        let number = |s: String| {
            s.parse::<u64>()
                .unwrap_or_else(|_| panic!("'{s}' is not a number\n{usage}"))
        };
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value("--out"))),
            "--seed" => seed = Some(number(value("--seed"))),
            "--max-pairs" => max_pairs = number(value("--max-pairs")) as usize,
            "--model" => model_path = Some(PathBuf::from(value("--model"))),
            "--epochs" => params.dbn.epochs = number(value("--epochs")) as usize,
            "--samples" => params.samples = number(value("--samples")) as usize,
            "--zoomout-flips" => zoomout_flips = number(value("--zoomout-flips")) as usize,
            "--cycle" => cycle_hubs = number(value("--cycle")) as usize,
            "--dense" => {
                let list = value("--dense");
                dense = if list == "none" {
                    Vec::new()
                } else {
                    list.split(',')
                        .map(|f| {
                            FEATURES.into_iter().find(|&k| k == f).unwrap_or_else(|| {
                                panic!("--dense: no feature {f} in {FEATURES:?}")
                            })
                        })
                        .collect()
                }
            }
            "--dense-vertices" => dense_vertices = number(value("--dense-vertices")) as usize,
            "-h" | "--help" => {
                println!("{usage}");
                return;
            }
            s if s.starts_with("--") => panic!("unknown option {s}\n{usage}"),
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let dir = dir.unwrap_or_else(|| PathBuf::from("../shared/data/scape"));
    let ds = Dataset::load(&dir).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let split = match (seed, ds.usual_split) {
        (Some(seed), Split::Random { .. }) => Split::Random { seed },
        (_, s) => s,
    };
    let opts = Options {
        model: params,
        split,
        max_pairs,
        pair_seed: 0,
        out: out.unwrap_or_else(|| PathBuf::from("eval").join(&ds.name)),
        model_path,
        zoomout_flips,
        cycle_hubs,
        headline: None,
        dense,
        dense_vertices,
    };
    if let Err(e) = run(&ds, &opts) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
