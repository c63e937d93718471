//! The main job in one command, with no download: generates a family of articulated
//! tubes in eight poses (the same material point has the same vertex number in every
//! pose, so the ground truth is known; bumps in mirror pairs give each tube a
//! left-right symmetry, as a body has, with its map in `symmetry.txt`; each joint bends
//! one way, as a body's do), writes them as a data set in the layout of
//! `../shared/data`, trains a model on four poses, extracts local deep features on the
//! other four, maps every vertex of each test pair's source densely (the recommended
//! call, printed first), matches the feature points by every method next to the SI-HKS
//! and LGA-BoF baselines, and writes the curves (PNG), the first pair's dense map
//! (`dense.png`, coloured PLYs) and its feature-point matches (`pair.png`, PLYs).
//! About 1 minute on 2 cores, 2 on a busy machine (training the model is 40% of it).
//!
//!     cargo run --release --example demo                  # generated shapes
//!     cargo run --release --example demo -- ../shared/data/scape --max-pairs 40
//!
//! With a path it runs the same pipeline on that data set (see `evaluate` for the
//! options, which it shares: `--max-pairs N`, `--cycle H`). Output goes to `demo_out/` (or `--out DIR`).

#[path = "../common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};

use common::dataset::{Dataset, Split};
use common::pipeline::{run, Headline, Options, DENSE_METHOD, FEATURES};
use ldf::model::ModelParams;
use ldf::shapes::{articulated_tube_mirror, articulated_tube_with, SYMMETRIC_BUMPS};

const RINGS: usize = 70;
const AROUND: usize = 40;

/// Joint angles (degrees) of the eight poses; pose 0 is straight. Each joint bends one
/// way only, as a knee or an elbow does (the first and third forwards, the second back),
/// by 0 to 45 degrees. The generator's bend is close to isometric but compresses the
/// inside of a joint: a joint bent the other way compresses the opposite side, which an
/// intrinsic method takes for the tube turned half a turn about its axis. With the
/// signs mixed (the demo's poses before), the pairs bent opposite ways at most joints
/// mapped 13-26% right by every feature and the dense map reached 73.5% (LDF); with
/// one-way joints every pair maps (docs/results.md, "Dense maps").
const POSES: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [35.0, -20.0, 40.0],
    [40.0, -30.0, 10.0],
    [20.0, -45.0, 35.0],
    [25.0, -40.0, 20.0],
    [45.0, -10.0, 30.0],
    [10.0, -30.0, 45.0],
    [30.0, -45.0, 10.0],
];

fn write_tubes(dir: &Path) -> Result<(), String> {
    let meshes = dir.join("meshes");
    std::fs::create_dir_all(&meshes).map_err(|e| format!("{}: {e}", meshes.display()))?;
    for (k, pose) in POSES.iter().enumerate() {
        let (p, t) =
            articulated_tube_with(pose.map(f64::to_radians), RINGS, AROUND, &SYMMETRIC_BUMPS);
        let positions: Vec<[f64; 3]> = p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let triangles: Vec<[u32; 3]> = t.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let colours = common::ply::position_colours(&positions);
        common::ply::write_coloured(
            &meshes.join(format!("tube{k}.ply")),
            &positions,
            &triangles,
            &colours,
        )?;
    }
    let mirror: String = articulated_tube_mirror(RINGS, AROUND)
        .iter()
        .map(|v| format!("{v}\n"))
        .collect();
    std::fs::write(dir.join("symmetry.txt"), mirror)
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(())
}

const USAGE: &str = "usage: demo [DATASET_DIR] [--out DIR] [--max-pairs N] [--cycle H]";

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = PathBuf::from("demo_out");
    let mut dir = None;
    let mut max_pairs = 0usize;
    let mut cycle = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--out" => out = PathBuf::from(it.next().expect("--out needs a folder")),
            "--max-pairs" => {
                max_pairs = it
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--max-pairs needs a number")
            }
            "--cycle" => {
                cycle = Some(
                    it.next()
                        .and_then(|v| v.parse().ok())
                        .expect("--cycle needs a number of hubs"),
                )
            }
            "-h" | "--help" => {
                println!(
                    "{USAGE}\n\nWith no DATASET_DIR: eight generated articulated tubes \
                     (written to DIR/tubes), a model trained on four, the other pairs mapped \
                     densely (the headline) and matched at feature points; DIR (default \
                     demo_out) gets report.md, dense.png, dense_*.ply, dense.csv, curves, \
                     pair.png and pair_*.ply."
                );
                return;
            }
            s if s.starts_with("--") => {
                eprintln!("unknown option {s}; {USAGE}");
                std::process::exit(2)
            }
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let generated = dir.is_none();
    if generated {
        println!(
            "the demo: 8 generated tubes, a model trained on 4, 6 test pairs mapped and \
             matched; about 1 minute on 2 cores, 2 on a busy machine (training 40% of it)"
        );
    }
    let dir = dir.unwrap_or_else(|| {
        let d = out.join("tubes");
        println!(
            "generating {} articulated tubes in {}",
            POSES.len(),
            d.display()
        );
        if let Err(e) = write_tubes(&d) {
            eprintln!("error: {e}");
            std::process::exit(1)
        }
        d
    });
    let ds = Dataset::load(&dir).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let opts = Options {
        model: ModelParams::default(),
        split: if generated {
            Split::Ordered {
                train: POSES.len() / 2,
            }
        } else {
            ds.usual_split
        },
        max_pairs,
        pair_seed: 0,
        out: if generated {
            out.clone()
        } else {
            out.join(&ds.name)
        },
        model_path: None,
        zoomout_flips: 0,
        // Off by default: on the four test tubes (two shapes between each pair) the
        // collection rows gain nothing (README, "Collection rows").
        cycle_hubs: cycle.unwrap_or(0),
        headline: Some(Headline {
            feature: "LDF",
            method: DENSE_METHOD,
            calls: "A model trained on the training shapes (`ldf_model_train`, Rust \
                    `Model::train`), local deep features extracted on each test shape \
                    (`ldf_extract`), and each test pair mapped densely with the defaults \
                    (`ldf_match_dense`, Rust `ldf::matching::dense::dense_map`: the \
                    features' nearest matches at 400 feature points, the orientation test \
                    that tells left from right, then a functional map refined by ZoomOut \
                    that carries every vertex of the source to a vertex of the target).",
        }),
        // Every feature's dense map; on the tubes (2,802 vertices) every source vertex
        // scored, on a data set 2,000 of them by a stride (as docs/dense.md scores SCAPE).
        dense: FEATURES.to_vec(),
        dense_vertices: if generated { 0 } else { 2000 },
    };
    if let Err(e) = run(&ds, &opts) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
