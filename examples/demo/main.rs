//! The main job in one command, with no download: generates a family of articulated
//! tubes in eight poses (the same material point has the same vertex number in every
//! pose, so the ground truth is known; bumps in mirror pairs give each tube a
//! left-right symmetry, as a body has, with its map in `symmetry.txt`), writes them as a data set in the layout of
//! `../shared/data`, trains a model on four poses, extracts local deep features on the
//! other four, matches every test pair, prints the accuracy next to the SI-HKS and
//! LGA-BoF baselines, and writes the curves (PNG) and a matched pair (coloured PLY).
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
use common::pipeline::{run, Headline, Options};
use ldf::model::ModelParams;
use ldf::shapes::{articulated_tube_mirror, articulated_tube_with, SYMMETRIC_BUMPS};

const RINGS: usize = 70;
const AROUND: usize = 40;

/// Joint angles (degrees) of the eight poses; pose 0 is straight.
const POSES: [[f64; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [35.0, -20.0, 40.0],
    [-40.0, 30.0, 10.0],
    [20.0, 45.0, -35.0],
    [-25.0, -40.0, -20.0],
    [45.0, 10.0, 30.0],
    [-10.0, -30.0, 45.0],
    [30.0, -45.0, -10.0],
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
            s if s.starts_with("--") => {
                eprintln!(
                    "unknown option {s}; usage: demo [DATASET_DIR] [--out DIR] [--max-pairs N] \
                     [--cycle H]"
                );
                std::process::exit(2)
            }
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let generated = dir.is_none();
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
            method: "raw+orient",
            calls: "A model trained on the training shapes (`ldf_model_train`, Rust \
                    `Model::train`), local deep features extracted at 400 feature points of \
                    each test shape (`ldf_extract`), and each test pair matched with the \
                    defaults (`ldf_match`: nearest features, then the orientation test that \
                    tells left from right).",
        }),
    };
    if let Err(e) = run(&ds, &opts) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
