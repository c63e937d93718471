//! Fine-tuned local deep features against their inputs: split a data set as
//! `evaluate` does, pretrain a model on the training half (or load one), fine-tune its
//! network `supervised` (the data set's ground truth) and `self` (the library's own
//! confident maps among the training shapes) with several seeds, and score every test
//! pair by raw, raw+orient and spectral+orient matching for SI-HKS, LGA-BoF, the
//! unsupervised LDF and each fine-tuned LDF: strict and mirror-tolerant, mean and
//! standard deviation over the seeds. Writes `finetune.md` and `finetune.csv` (one row
//! per seed) under `--out`.
//!
//!     cargo run --release --example finetune_eval -- ../shared/data/scape --max-pairs 100
//!
//! Options: `--out DIR` (default `eval/<set>`), `--model FILE` (a pretrained model;
//! else one is trained and saved as `DIR/model.ldf`), `--modes supervised,self`,
//! `--seeds N` (fine-tuning seeds 0..N; default 3), `--max-pairs N` (test pairs per
//! class; default 100), `--steps N`, `--lr X`, `--temperature T`, `--head H`,
//! `--points N` (fine-tuning parameters; defaults `TuneParams::default()`), `--epochs N`
//! (pretraining epochs per layer), `--pretrain-seed N` (seeds the pretraining: the
//! codebook's clustering and the network's weights and batches; default 0; the feature
//! points keep seed 0 so every model is scored on the same points), `--cross FILE` (also score this other model, e.g.
//! one fine-tuned on another data set, as the row `LDF cross`), `--save-tuned` (write
//! each fine-tuned model as `DIR/model-<mode>-<seed>.ldf`).

#[path = "common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;

use common::dataset::{shuffle, Dataset};
use common::pipeline::{extract, pair_errors_of, params, TestShape};
use common::score::fraction;
use ldf::extract::Features;
use ldf::finetune::{Supervision, TrainingMode, TuningParams};
use ldf::matching::match_points;
use ldf::model::{Model, ModelParams};
use ldf::Mesh;

const METHODS: [&str; 3] = ["raw", "raw+orient", "spectral+orient"];

fn die(m: String) -> ! {
    eprintln!("error: {m}");
    std::process::exit(1)
}

/// Per vertex of shape `i` (input numbering), its template index: the identity where the
/// set shares numbering, the inverse of FAUST's `corr/` map otherwise.
fn correspondence(ds: &Dataset, i: usize, vertices: usize) -> Vec<u32> {
    match &ds.shapes[i].template {
        None => (0..vertices as u32).collect(),
        Some(t) => {
            let mut c = vec![u32::MAX; vertices];
            for (k, &v) in t.iter().enumerate() {
                if (v as usize) < vertices && c[v as usize] == u32::MAX {
                    c[v as usize] = k as u32;
                }
            }
            c
        }
    }
}

/// A score of one (variant, method): strict share, mirror-tolerant share, mean error.
type Scores = (f64, f64, f64);

struct Variant {
    name: String,
    seed: Option<u64>,
    /// Per test shape, its features.
    features: Vec<Features>,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut dir = None;
    let mut out = None;
    let mut model_path = None;
    let mut cross = None;
    let mut modes = vec![TrainingMode::Supervised, TrainingMode::SelfSupervised];
    let mut seeds = 3u64;
    let mut max_pairs = 100usize;
    let mut save_tuned = false;
    let mut pretrain_only = false;
    let mut tune_only = false;
    let mut first_seed = 0u64;
    let mut tuned_files: Vec<PathBuf> = Vec::new();
    let mut tuning = TuningParams::default();
    let mut pre = ModelParams::default();
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .unwrap_or_else(|| die(format!("{a} needs a value")))
        };
        let num =
            |s: String| -> f64 { s.parse().unwrap_or_else(|_| die(format!("bad number {s}"))) };
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value())),
            "--model" => model_path = Some(PathBuf::from(value())),
            "--cross" => cross = Some(PathBuf::from(value())),
            "--seeds" => seeds = num(value()) as u64,
            "--max-pairs" => max_pairs = num(value()) as usize,
            "--steps" => tuning.tune.steps = num(value()) as usize,
            "--lr" => tuning.tune.learning_rate = num(value()) as f32,
            "--temperature" => tuning.tune.temperature = num(value()) as f32,
            "--head" => tuning.tune.head = num(value()) as usize,
            "--layers" => tuning.tune.layers = num(value()) as usize,
            "--points" => tuning.tune.points_per_step = num(value()) as usize,
            "--targets" => tuning.tune.targets_per_step = num(value()) as usize,
            "--sigma" => tuning.tune.sigma = num(value()),
            "--decay" => tuning.tune.weight_decay = num(value()) as f32,
            "--rounds" => tuning.self_supervised.rounds = num(value()) as usize,
            "--epochs" => pre.dbn.epochs = num(value()) as usize,
            "--pretrain-seed" => {
                let seed = num(value()) as u64;
                pre.dbn.seed = seed;
                pre.codebook.clustering.seed = seed;
            }
            "--save-tuned" => save_tuned = true,
            "--pretrain-only" => pretrain_only = true,
            "--tune-only" => {
                tune_only = true;
                save_tuned = true
            }
            "--seed-from" => first_seed = num(value()) as u64,
            "--tuned" => tuned_files.extend(value().split(',').map(PathBuf::from)),
            "--modes" => {
                modes = value()
                    .split(',')
                    .filter(|s| !s.is_empty())
                    .map(|s| {
                        TrainingMode::from_name(s).unwrap_or_else(|| die(format!("mode {s}?")))
                    })
                    .collect()
            }
            s if s.starts_with("--") => die(format!("unknown option {s}")),
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let start = Instant::now();
    let dir = dir.unwrap_or_else(|| PathBuf::from("../shared/data/scape"));
    let ds = Dataset::load(&dir).unwrap_or_else(|e| die(e));
    let out = out.unwrap_or_else(|| PathBuf::from("eval").join(&ds.name));
    std::fs::create_dir_all(&out).unwrap_or_else(|e| die(format!("{}: {e}", out.display())));
    let (train, test) = ds.split(ds.usual_split);
    println!(
        "{}: {} train / {} test shapes",
        ds.name,
        train.len(),
        test.len()
    );

    let t = Instant::now();
    let meshes: Vec<Mesh> = train
        .par_iter()
        .map(|&i| Mesh::read(&ds.shapes[i].path).unwrap_or_else(|e| die(e.message().into())))
        .collect();
    let refs: Vec<&Mesh> = meshes.iter().collect();
    let model = match &model_path {
        Some(p) => Model::load(p).unwrap_or_else(|e| die(e.message().into())),
        None => {
            eprintln!("pretraining the model on {} shapes", refs.len());
            let m = Model::train(&refs, &pre, &ldf::progress::NoProgress)
                .unwrap_or_else(|e| die(e.message().into()));
            let p = out.join("model.ldf");
            m.save(&p).unwrap_or_else(|e| die(e.message().into()));
            println!("pretrained model saved to {}", p.display());
            m
        }
    };
    let pretrain_s = t.elapsed().as_secs_f64();
    if pretrain_only {
        println!("pretrained in {pretrain_s:.0} s");
        return;
    }
    let corrs: Vec<Vec<u32>> = train
        .iter()
        .zip(&meshes)
        .map(|(&i, m)| correspondence(&ds, i, m.input_vertex_count()))
        .collect();
    let classes: BTreeMap<&str, u32> = train
        .iter()
        .map(|&i| ds.shapes[i].class.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .enumerate()
        .map(|(k, c)| (c, k as u32))
        .collect();
    // Where the ground truth crosses classes (FAUST's template) every shape is one group.
    let groups: Vec<u32> = train
        .iter()
        .map(|&i| {
            if ds.pairs_across_classes {
                0
            } else {
                classes[ds.shapes[i].class.as_str()]
            }
        })
        .collect();

    let mut tuned_models: Vec<(String, u64, Model)> = Vec::new();
    let mut tune_seconds: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for &mode in &modes {
        for seed in first_seed..first_seed + seeds {
            let t = Instant::now();
            let mut tp = tuning.clone();
            tp.mode = mode;
            tp.tune.seed = seed;
            let sup = Supervision {
                correspondences: if mode == TrainingMode::Supervised {
                    corrs.iter().map(|c| Some(c.as_slice())).collect()
                } else {
                    Vec::new()
                },
                groups: groups.clone(),
            };
            eprintln!("fine-tuning: {} seed {seed}", mode.name());
            let tuned = model
                .fine_tune(&refs, &sup, &tp, &ldf::progress::NoProgress)
                .unwrap_or_else(|e| die(e.message().into()));
            let secs = t.elapsed().as_secs_f64();
            let l = &tuned.training.losses;
            eprintln!(
                "  {:.1} s, {} pairs, loss {:.3} -> {:.3}",
                secs,
                tuned.training.pairs,
                l.first().unwrap_or(&f64::NAN),
                l.last().unwrap_or(&f64::NAN)
            );
            if save_tuned {
                let p = out.join(format!("model-{}-{seed}.ldf", mode.name()));
                tuned.save(&p).unwrap_or_else(|e| die(e.message().into()));
            }
            tune_seconds
                .entry(mode.name().into())
                .or_default()
                .push(secs);
            tuned_models.push((format!("LDF {}", mode.name()), seed, tuned));
        }
    }

    if tune_only {
        println!("fine-tuned and saved: {tune_seconds:?} s");
        return;
    }
    for f in &tuned_files {
        let m = Model::load(f).unwrap_or_else(|e| die(format!("{}: {}", f.display(), e.message())));
        let seed = f
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.rsplit('-').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        tuned_models.push((format!("LDF {}", m.training.mode.name()), seed, m));
    }
    eprintln!("extracting {} test shapes", test.len());
    let shapes: Vec<TestShape> = test
        .iter()
        .map(|&i| extract(&ds, i, &model).unwrap_or_else(|e| die(e)))
        .collect();
    let mut variants = vec![
        Variant {
            name: "SI-HKS".into(),
            seed: None,
            features: shapes.iter().map(|s| s.features[0].clone()).collect(),
        },
        Variant {
            name: "LGA-BoF".into(),
            seed: None,
            features: shapes.iter().map(|s| s.features[1].clone()).collect(),
        },
        Variant {
            name: "LDF unsupervised".into(),
            seed: None,
            features: shapes.iter().map(|s| s.features[2].clone()).collect(),
        },
    ];
    let with_model = |m: &Model| -> Vec<Features> {
        shapes
            .iter()
            .map(|s| {
                let bof = &s.features[1];
                Features {
                    dim: m.feature_dim(),
                    data: m
                        .network_features(&bof.data, bof.len(), bof.dim)
                        .unwrap_or_else(|e| die(e.message().into())),
                    ..bof.clone()
                }
            })
            .collect()
    };
    // The unsupervised network's other readings (what pretraining alone leaves open): a
    // lower layer's output, and the top layer's output scaled to unit rows.
    let stack = ldf::dbn::encoder::Encoder::from_dbn(&model.dbn, 0, 0, false, 0)
        .unwrap_or_else(|e| die(e.message().into()));
    let n_layers = stack.layers.len();
    for (name, layers, normalize) in [
        ("LDF unsupervised, layer 1".to_string(), 1, false),
        ("LDF unsupervised, unit rows".to_string(), n_layers, true),
    ] {
        if layers == n_layers && !normalize {
            continue;
        }
        let e = ldf::dbn::encoder::Encoder::new(stack.layers[..layers].to_vec(), normalize)
            .unwrap_or_else(|e| die(e.message().into()));
        variants.push(Variant {
            name,
            seed: None,
            features: shapes
                .iter()
                .map(|s| {
                    let bof = &s.features[1];
                    let mut data = vec![0.0; bof.len() * e.output_dim()];
                    e.forward_into(&bof.data, &mut data);
                    Features {
                        dim: e.output_dim(),
                        data,
                        ..bof.clone()
                    }
                })
                .collect(),
        });
    }
    if let Some(p) = &cross {
        // Another model has its own codebook: extract with it from the meshes.
        let m = Model::load(p).unwrap_or_else(|e| die(e.message().into()));
        eprintln!("extracting the test shapes with {}", p.display());
        variants.push(Variant {
            name: "LDF cross".into(),
            seed: None,
            features: test
                .iter()
                .map(|&i| {
                    let [_, _, ldf] = extract(&ds, i, &m).unwrap_or_else(|e| die(e)).features;
                    ldf
                })
                .collect(),
        });
    }
    tuned_models.sort_by(|a, b| (&a.0, a.1).cmp(&(&b.0, b.1)));
    for (name, seed, m) in &tuned_models {
        variants.push(Variant {
            name: name.clone(),
            seed: Some(*seed),
            features: with_model(m),
        });
    }
    let position: BTreeMap<usize, usize> = test.iter().enumerate().map(|(p, &i)| (i, p)).collect();
    let mut jobs = Vec::new();
    for (class, mut pairs) in ds.pairs(&test) {
        shuffle(&mut pairs, 0);
        pairs.truncate(max_pairs);
        jobs.extend(
            pairs
                .into_iter()
                .map(|(a, b)| (class.clone(), position[&a], position[&b])),
        );
    }
    eprintln!(
        "matching {} pairs x {} variants",
        jobs.len(),
        variants.len()
    );
    let h = ds.headline;
    let mut csv = String::from("dataset,feature,seed,method,strict,mirror_tolerant,mean_error\n");
    let mut rows: BTreeMap<(String, &str), Vec<Scores>> = BTreeMap::new();
    for v in &variants {
        for method in METHODS {
            let mp = params(method, 0);
            let per_pair: Vec<(String, f64, f64, f64)> = jobs
                .par_iter()
                .map(|(class, x, y)| {
                    let (pa, pb) = (v.features[*x].point_set(), v.features[*y].point_set());
                    let (strict, tol, has_mirror) =
                        pair_errors_of(&ds, &shapes[*x], &shapes[*y], (&pa, &pb), |a, b| {
                            match_points(a, b, &mp)
                        })
                        .unwrap_or_else(|e| die(e));
                    let mean = strict.iter().sum::<f64>() / strict.len().max(1) as f64;
                    let t = if has_mirror {
                        fraction(&tol, h)
                    } else {
                        f64::NAN
                    };
                    (class.clone(), fraction(&strict, h), t, mean)
                })
                .collect();
            // Mean over a class's pairs, then over classes.
            let mut by_class: BTreeMap<&str, Vec<Scores>> = BTreeMap::new();
            for (c, s, t, m) in &per_pair {
                by_class.entry(c).or_default().push((*s, *t, *m));
            }
            let mean_of = |k: fn(&Scores) -> f64| {
                by_class
                    .values()
                    .map(|v| v.iter().map(k).sum::<f64>() / v.len() as f64)
                    .sum::<f64>()
                    / by_class.len() as f64
            };
            let cell = (mean_of(|x| x.0), mean_of(|x| x.1), mean_of(|x| x.2));
            writeln!(
                csv,
                "{},{},{},{method},{:.4},{:.4},{:.5}",
                ds.name,
                v.name,
                v.seed.map_or("-".into(), |s| s.to_string()),
                cell.0,
                cell.1,
                cell.2
            )
            .unwrap();
            rows.entry((v.name.clone(), method)).or_default().push(cell);
        }
    }
    let stat = |xs: &[f64]| {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let sd = if xs.len() > 1 {
            (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        (m, sd)
    };
    let pct = |(m, sd): (f64, f64), n: usize| {
        if m.is_nan() {
            "-".to_string()
        } else if n > 1 {
            format!("{:.1} ± {:.1}%", 100.0 * m, 100.0 * sd)
        } else {
            format!("{:.1}%", 100.0 * m)
        }
    };
    let mut md = String::new();
    writeln!(
        md,
        "# {}: fine-tuned LDF against its inputs\n\n{} train / {} test shapes, {} test \
         pairs; share of matches within {h} D (class-averaged), strict / mirror-tolerant; \
         fine-tuned rows: mean ± standard deviation over the fine-tuning seeds of one \
         pretrained model (one row per seed in finetune.csv; a single seed shows no \
         spread). Fine-tuning: {:?}.\n",
        ds.name,
        train.len(),
        test.len(),
        jobs.len(),
        tuning.tune
    )
    .unwrap();
    writeln!(
        md,
        "| feature | method | strict | mirror-tolerant | mean error (D) |"
    )
    .unwrap();
    writeln!(md, "|---|---|---|---|---|").unwrap();
    let mut names: Vec<String> = Vec::new();
    for v in &variants {
        if !names.contains(&v.name) {
            names.push(v.name.clone());
        }
    }
    for name in &names {
        for method in METHODS {
            let cells = &rows[&(name.clone(), method)];
            let n = cells.len();
            let s = stat(&cells.iter().map(|c| c.0).collect::<Vec<_>>());
            let t = stat(&cells.iter().map(|c| c.1).collect::<Vec<_>>());
            let e = stat(&cells.iter().map(|c| c.2).collect::<Vec<_>>());
            writeln!(
                md,
                "| {name} | {method} | {} | {} | {:.4}{} |",
                pct(s, n),
                pct(t, n),
                e.0,
                if n > 1 {
                    format!(" ± {:.4}", e.1)
                } else {
                    String::new()
                }
            )
            .unwrap();
        }
    }
    writeln!(
        md,
        "\nPretraining (or loading) {:.0} s; fine-tuning per seed (s): {}; whole run {:.0} s \
         on {} threads.",
        pretrain_s,
        tune_seconds
            .iter()
            .map(|(m, s)| format!(
                "{m} {}",
                s.iter()
                    .map(|x| format!("{x:.0}"))
                    .collect::<Vec<_>>()
                    .join("/")
            ))
            .collect::<Vec<_>>()
            .join(", "),
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    )
    .unwrap();
    std::fs::write(out.join("finetune.md"), &md).unwrap_or_else(|e| die(e.to_string()));
    std::fs::write(out.join("finetune.csv"), csv).unwrap_or_else(|e| die(e.to_string()));
    print!("{md}");
}
