//! The recognition harness (the paper's section 4.3): a folder of labelled
//! shapes, split 50/50 per class by seed, several seeds; for LDF, LGA-BoF and SI-HKS a
//! recognizer trained on one half classifies the other. Writes to the output folder
//! `report.md` (the tables, mean ± standard deviation over seeds, and min–max),
//! `runs.csv` (every seed), `confusion_<kind>_<classifier>.csv|png` (summed over the
//! seeds, class names on the axes) and `pr_<classifier>.png` (the mean
//! precision-recall curves).
//!
//!     cargo run --release --example recognize -- FOLDER --model MODEL.ldf
//!
//! FOLDER holds `meshes/*.ply|off|obj` and `classes.csv` (`shape,class` lines, shape =
//! the file name without its extension; a header line `shape,class` is allowed), or
//! one subfolder of meshes per class (the folder name is the class).
//!
//! Options: `--out DIR` (default `eval/recognition/<folder name>`), `--model FILE` (the
//! model that extracts the features; required), `--seeds N` (default 5: seeds 0..N),
//! `--words N` (vocabulary size, default 64), `--sigma F` (soft-assignment width factor,
//! default 1), `--max-points N` (feature rows k-means sees, default 10,000),
//! `--kinds ldf,lgabof,sihks` (default all three), `--cache DIR` (the
//! extracted features, default `<out>/features`; reused across runs and seeds).
//!
//! Retrieval is scored over the whole collection (every shape a query against all
//! others) with the descriptors of each seed's vocabulary, which is learned without
//! labels from that seed's training half.

#[path = "common/plot.rs"]
#[allow(dead_code)]
mod plot;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use ldf::container::{TensorData, TensorFile};
use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::model::Model;
use ldf::progress::NoProgress;
use ldf::recognition::{
    retrieval_scores, ClassifierKind, HistogramDistance, LogisticParams, Recognizer,
    RecognizerParams, RetrievalScores,
};
use ldf::Mesh;
use plotters::prelude::*;

struct Shape {
    name: String,
    path: PathBuf,
    class: usize,
}

fn usage() -> ! {
    eprintln!(
        "usage: recognize FOLDER --model FILE [--out DIR] [--seeds N] [--words N] \
         [--sigma F] [--max-points N] [--kinds ldf,lgabof,sihks] [--cache DIR]"
    );
    std::process::exit(2)
}

fn is_mesh(p: &Path) -> bool {
    matches!(
        p.extension()
            .and_then(|x| x.to_str())
            .map(|x| x.to_ascii_lowercase())
            .as_deref(),
        Some("ply" | "off" | "obj")
    )
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

/// The shapes and class names of a folder (see the module documentation).
fn load_folder(dir: &Path) -> Result<(Vec<Shape>, Vec<String>), String> {
    let csv = dir.join("classes.csv");
    let mut by_class: BTreeMap<String, Vec<(String, PathBuf)>> = BTreeMap::new();
    if csv.is_file() {
        let text = std::fs::read_to_string(&csv).map_err(|e| format!("{}: {e}", csv.display()))?;
        let meshes = dir.join("meshes");
        let files: BTreeMap<String, PathBuf> = sorted_entries(&meshes)?
            .into_iter()
            .filter(|p| is_mesh(p))
            .map(|p| (p.file_stem().unwrap().to_string_lossy().to_string(), p))
            .collect();
        for (ln, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || (ln == 0 && line == "shape,class") {
                continue;
            }
            let (shape, class) = line
                .split_once(',')
                .ok_or_else(|| format!("{}:{}: expected 'shape,class'", csv.display(), ln + 1))?;
            let path = files.get(shape.trim()).ok_or_else(|| {
                format!(
                    "{}:{}: no mesh '{}' in {}",
                    csv.display(),
                    ln + 1,
                    shape,
                    meshes.display()
                )
            })?;
            by_class
                .entry(class.trim().to_string())
                .or_default()
                .push((shape.trim().to_string(), path.clone()));
        }
    } else {
        for sub in sorted_entries(dir)? {
            if sub.is_dir() {
                let class = sub.file_name().unwrap().to_string_lossy().to_string();
                for p in sorted_entries(&sub)?.into_iter().filter(|p| is_mesh(p)) {
                    let name = format!("{class}/{}", p.file_stem().unwrap().to_string_lossy());
                    by_class.entry(class.clone()).or_default().push((name, p));
                }
            }
        }
    }
    if by_class.len() < 2 {
        return Err(format!(
            "{}: found {} class(es); need classes.csv + meshes/, or one subfolder per class",
            dir.display(),
            by_class.len()
        ));
    }
    let names: Vec<String> = by_class.keys().cloned().collect();
    let mut shapes = Vec::new();
    for (c, (_, list)) in by_class.into_iter().enumerate() {
        for (name, path) in list {
            shapes.push(Shape {
                name,
                path,
                class: c,
            });
        }
    }
    Ok((shapes, names))
}

fn kind_name(k: FeatureKind) -> &'static str {
    match k {
        FeatureKind::Ldf => "ldf",
        FeatureKind::LgaBof => "lgabof",
        FeatureKind::Sihks => "sihks",
    }
}

fn kind_label(k: FeatureKind) -> &'static str {
    match k {
        FeatureKind::Ldf => "LDF",
        FeatureKind::LgaBof => "LGA-BoF",
        FeatureKind::Sihks => "SI-HKS",
    }
}

const CACHE_KIND: &str = "recognition-features";

fn cache_path(cache: &Path, model: &Model, shape: &str, kind: FeatureKind) -> PathBuf {
    cache.join(format!("{:016x}", model.id())).join(format!(
        "{}.{}.safetensors",
        shape.replace('/', "__"),
        kind_name(kind)
    ))
}

fn read_cached(path: &Path, model: &Model, kind: FeatureKind) -> Option<Features> {
    let f = TensorFile::load(path, CACHE_KIND, 1).ok()?;
    let shape = f.shape("data").ok()?.to_vec();
    let [n, dim] = shape[..] else { return None };
    let data = f.f32("data", &[n, dim]).ok()?.to_vec();
    let vertices = f.u32("vertices", &[n]).ok()?.to_vec();
    Some(Features {
        vertices,
        dim,
        data,
        distances: Vec::new(),
        diameter: 0.0,
        positions: Vec::new(),
        normals: Vec::new(),
        basis: None,
        model_id: model.id(),
        kind: Some(kind),
    })
}

fn write_cached(path: &Path, f: &Features) -> Result<(), String> {
    std::fs::create_dir_all(path.parent().unwrap()).map_err(|e| e.to_string())?;
    let mut t = TensorFile::new(CACHE_KIND, 1);
    t.put("data", &[f.len(), f.dim], TensorData::F32(f.data.clone()));
    t.put("vertices", &[f.len()], TensorData::U32(f.vertices.clone()));
    t.save(path).map_err(|e| e.to_string())
}

/// Mean and (population) standard deviation, min, max.
fn stats(v: &[f64]) -> (f64, f64, f64, f64) {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt();
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (m, s, lo, hi)
}

fn pct(v: &[f64]) -> String {
    let (m, s, lo, hi) = stats(v);
    format!(
        "{:.1} ± {:.1} ({:.1}–{:.1})",
        100.0 * m,
        100.0 * s,
        100.0 * lo,
        100.0 * hi
    )
}

/// SplitMix64 shuffle, the same on every platform.
fn shuffle<T>(v: &mut [T], seed: u64) {
    let mut s = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0xd1b5_4a32_d192_ed03;
    let mut next = || {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    for i in (1..v.len()).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
}

/// Per class, its shapes shuffled by `seed`; the first ceil(n/2) train, the rest test.
fn split(shapes: &[Shape], classes: usize, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let (mut train, mut test) = (Vec::new(), Vec::new());
    for c in 0..classes {
        let mut members: Vec<usize> = (0..shapes.len())
            .filter(|&i| shapes[i].class == c)
            .collect();
        shuffle(&mut members, seed.wrapping_add(c as u64 * 1_000_003));
        let half = members.len().div_ceil(2);
        train.extend_from_slice(&members[..half]);
        test.extend_from_slice(&members[half..]);
    }
    (train, test)
}

/// Registers the system font once (the harness's plot module); false when none exists.
fn font() -> bool {
    plot::has_font()
}

/// The confusion matrix (rows: true class, columns: predicted) as a PNG heat map.
fn confusion_png(
    path: &Path,
    title: &str,
    names: &[String],
    m: &[Vec<usize>],
) -> Result<(), String> {
    let labelled = font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let c = names.len();
    let cell = 56u32;
    let left = 130u32;
    let top = 60u32;
    let bottom = 120u32;
    let size = (left + cell * c as u32 + 30, top + cell * c as u32 + bottom);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let style = |px: u32| ("sans-serif", px).into_font().color(&BLACK);
    if labelled {
        root.draw_text(title, &style(18), (10, 15))
            .map_err(|e| err(&e))?;
    }
    for (i, row) in m.iter().enumerate() {
        let total: usize = row.iter().sum::<usize>().max(1);
        for (j, &v) in row.iter().enumerate() {
            let f = v as f64 / total as f64;
            let shade = (255.0 * (1.0 - f)) as u8;
            let x0 = (left + cell * j as u32) as i32;
            let y0 = (top + cell * i as u32) as i32;
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell as i32, y0 + cell as i32)],
                RGBColor(shade, shade, 255).filled(),
            ))
            .map_err(|e| err(&e))?;
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell as i32, y0 + cell as i32)],
                RGBColor(200, 200, 200),
            ))
            .map_err(|e| err(&e))?;
            if labelled && v > 0 {
                let colour = if f > 0.5 { &WHITE } else { &BLACK };
                root.draw_text(
                    &v.to_string(),
                    &("sans-serif", 15).into_font().color(colour),
                    (x0 + 8, y0 + cell as i32 / 2 - 8),
                )
                .map_err(|e| err(&e))?;
            }
        }
    }
    if labelled {
        for (i, n) in names.iter().enumerate() {
            let y = (top + cell * i as u32 + cell / 2 - 8) as i32;
            root.draw_text(n, &style(14), (8, y)).map_err(|e| err(&e))?;
            let x = (left + cell * i as u32 + 4) as i32;
            let y = (top + cell * c as u32 + 8) as i32;
            root.draw_text(
                n,
                &("sans-serif", 14)
                    .into_font()
                    .transform(FontTransform::Rotate90)
                    .color(&BLACK),
                (x + 20, y),
            )
            .map_err(|e| err(&e))?;
        }
        root.draw_text(
            "true class (rows) / predicted (columns)",
            &style(13),
            (10, 38),
        )
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// One labelled, coloured precision-recall curve.
type Series = (String, RGBColor, Vec<(f64, f64)>);

/// Precision-recall curves as a PNG.
fn pr_png(path: &Path, title: &str, series: &[Series]) -> Result<(), String> {
    let labelled = font();
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let root = BitMapBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .margin(20)
        .x_label_area_size(45)
        .y_label_area_size(55);
    if labelled {
        builder.caption(title, ("sans-serif", 20));
    }
    let mut chart = builder
        .build_cartesian_2d(0.0..1.0, 0.0..1.02)
        .map_err(|e| err(&e))?;
    let mut mesh = chart.configure_mesh();
    if labelled {
        mesh.x_desc("recall").y_desc("precision (interpolated)");
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(|e| err(&e))?;
    for (label, colour, points) in series {
        let style = ShapeStyle::from(colour).stroke_width(2);
        let drawn = chart
            .draw_series(LineSeries::new(points.iter().copied(), style))
            .map_err(|e| err(&e))?;
        if labelled {
            drawn
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

struct Run {
    kind: FeatureKind,
    classifier: ClassifierKind,
    accuracy: Vec<f64>,
    retrieval: Vec<RetrievalScores>,
    confusion: Vec<Vec<usize>>,
    classify_ms: Vec<f64>,
    classify_cpu_ms: Vec<f64>,
    train_s: Vec<f64>,
}

/// CPU time of the whole process (every thread), in seconds.
fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut folder = None;
    let mut out = None;
    let mut model_path = None;
    let mut seeds = 5u64;
    let mut words = 64usize;
    let mut sigma = 1.0f64;
    let mut max_points = 10_000usize;
    let mut cache = None;
    let mut kinds = vec![FeatureKind::Ldf, FeatureKind::LgaBof, FeatureKind::Sihks];
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value())),
            "--model" => model_path = Some(PathBuf::from(value())),
            "--cache" => cache = Some(PathBuf::from(value())),
            "--seeds" => seeds = value().parse().unwrap_or_else(|_| usage()),
            "--words" => words = value().parse().unwrap_or_else(|_| usage()),
            "--sigma" => sigma = value().parse().unwrap_or_else(|_| usage()),
            "--max-points" => max_points = value().parse().unwrap_or_else(|_| usage()),
            "--kinds" => {
                kinds = value()
                    .split(',')
                    .map(|k| match k {
                        "ldf" => FeatureKind::Ldf,
                        "lgabof" => FeatureKind::LgaBof,
                        "sihks" => FeatureKind::Sihks,
                        _ => usage(),
                    })
                    .collect()
            }
            "-h" | "--help" => usage(),
            s if !s.starts_with("--") && folder.is_none() => folder = Some(PathBuf::from(s)),
            _ => usage(),
        }
    }
    let folder = folder.unwrap_or_else(|| usage());
    let Some(model_path) = model_path else {
        eprintln!("--model is required (e.g. eval/scape/model.ldf; see docs/recognition.md)");
        usage()
    };
    let set = folder
        .file_name()
        .map_or("set".into(), |n| n.to_string_lossy().to_string());
    let out = out.unwrap_or_else(|| PathBuf::from("eval/recognition").join(&set));
    let cache = cache.unwrap_or_else(|| out.join("features"));
    std::fs::create_dir_all(&out).expect("create the output folder");
    let t0 = Instant::now();
    let (shapes, names) = load_folder(&folder).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let model = Model::load(&model_path).unwrap_or_else(|e| {
        eprintln!("{}: {e}", model_path.display());
        std::process::exit(1)
    });
    println!(
        "{}: {} shapes in {} classes; model {} (id {:016x})",
        folder.display(),
        shapes.len(),
        names.len(),
        model_path.display(),
        model.id()
    );

    // Features, once per shape and kind (cached on disk).
    let t_extract = Instant::now();
    let bar = ProgressBar::new(shapes.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("extract {bar:40} {pos}/{len} {elapsed} (eta {eta}) {msg}")
            .unwrap(),
    );
    let mut feats: BTreeMap<&'static str, Vec<Features>> = BTreeMap::new();
    let mut extracted = 0usize;
    let mut extract_secs = 0.0;
    for s in &shapes {
        bar.set_message(s.name.clone());
        let mut mesh: Option<Mesh> = None;
        let mut order = kinds.clone();
        order.sort_by_key(|k| *k != FeatureKind::LgaBof);
        for &k in &order {
            let p = cache_path(&cache, &model, &s.name, k);
            let f = match read_cached(&p, &model, k) {
                Some(f) => f,
                None => {
                    let t = Instant::now();
                    if mesh.is_none() {
                        let a = ldf::mesh::io::read_mesh(&s.path).unwrap_or_else(|e| {
                            eprintln!("{e}");
                            std::process::exit(1)
                        });
                        mesh = Some(Mesh::new(&a.positions, &a.triangles).unwrap_or_else(|e| {
                            eprintln!("{}: {e}", s.path.display());
                            std::process::exit(1)
                        }));
                    }
                    // LDF is the network on the LGA-BoF: computed from the cached
                    // bags when there are some (the bags are the costly part).
                    let bags = if k == FeatureKind::Ldf {
                        read_cached(
                            &cache_path(&cache, &model, &s.name, FeatureKind::LgaBof),
                            &model,
                            FeatureKind::LgaBof,
                        )
                    } else {
                        None
                    };
                    let f = match bags {
                        Some(b) => {
                            let data = model
                                .network_features(&b.data, b.len(), b.dim)
                                .expect("network");
                            Features {
                                dim: model.feature_dim(),
                                data,
                                kind: Some(FeatureKind::Ldf),
                                ..b
                            }
                        }
                        None => {
                            let ep = ExtractParams {
                                kind: k,
                                geometry: false,
                                basis: false,
                            };
                            model
                                .extract_with(mesh.as_ref().unwrap(), None, &ep, &NoProgress)
                                .unwrap_or_else(|e| {
                                    eprintln!("{}: {e}", s.name);
                                    std::process::exit(1)
                                })
                        }
                    };
                    write_cached(&p, &f).unwrap_or_else(|e| eprintln!("cache: {e}"));
                    extract_secs += t.elapsed().as_secs_f64();
                    extracted += 1;
                    f
                }
            };
            feats.entry(kind_name(k)).or_default().push(f);
        }
        bar.inc(1);
    }
    bar.finish();
    let extract_total = t_extract.elapsed().as_secs_f64();
    println!(
        "features: {extract_total:.1} s ({extracted} extracted in {extract_secs:.1} s, the rest from {})",
        cache.display()
    );

    let labels: Vec<u32> = shapes.iter().map(|s| s.class as u32).collect();
    let c = names.len();
    let classifiers = [ClassifierKind::NearestClass, ClassifierKind::Logistic];
    let mut runs: Vec<Run> = Vec::new();
    for &k in &kinds {
        for &cl in &classifiers {
            runs.push(Run {
                kind: k,
                classifier: cl,
                accuracy: Vec::new(),
                retrieval: Vec::new(),
                confusion: vec![vec![0; c]; c],
                classify_ms: Vec::new(),
                classify_cpu_ms: Vec::new(),
                train_s: Vec::new(),
            });
        }
    }
    let t_seeds = Instant::now();
    let bar = ProgressBar::new(seeds * runs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("recognize {bar:40} {pos}/{len} {elapsed} (eta {eta}) {msg}")
            .unwrap(),
    );
    let mut csv = String::from(
        "seed,kind,classifier,accuracy,nn,first_tier,second_tier,e_measure,dcg,train_s,classify_ms\n",
    );
    for seed in 0..seeds {
        let (train, test) = split(&shapes, c, seed);
        // One vocabulary per kind and seed, shared by the two classifiers.
        let mut base: Option<(FeatureKind, Recognizer, f64)> = None;
        for run in runs.iter_mut() {
            bar.set_message(format!(
                "seed {seed} {} {}",
                kind_label(run.kind),
                run.classifier.name()
            ));
            let all = &feats[kind_name(run.kind)];
            if base.as_ref().map(|b| b.0) != Some(run.kind) {
                let tf: Vec<&Features> = train.iter().map(|&i| &all[i]).collect();
                let tl: Vec<u32> = train.iter().map(|&i| labels[i]).collect();
                let mut params = RecognizerParams {
                    metric: HistogramDistance::ChiSquared,
                    ..RecognizerParams::default()
                };
                params.vocabulary.words = words;
                params.vocabulary.sigma_factor = sigma;
                params.vocabulary.max_points = max_points;
                params.vocabulary.seed = seed;
                let t = Instant::now();
                let rec =
                    Recognizer::train(&tf, &tl, &names, &params, &NoProgress).unwrap_or_else(|e| {
                        eprintln!("training ({} seed {seed}): {e}", kind_label(run.kind));
                        std::process::exit(1)
                    });
                base = Some((run.kind, rec, t.elapsed().as_secs_f64()));
            }
            let (_, nearest, vocab_s) = base.as_ref().unwrap();
            let t = Instant::now();
            let rec = nearest
                .with_classifier(run.classifier, &LogisticParams::default())
                .expect("classifier");
            let train_s = vocab_s + t.elapsed().as_secs_f64();
            let mut correct = 0;
            let t = Instant::now();
            let cpu0 = process_cpu_seconds();
            for &i in &test {
                let got = rec.classify(&all[i]).expect("classify").label;
                run.confusion[labels[i] as usize][got] += 1;
                correct += usize::from(got == labels[i] as usize);
            }
            let classify_ms = 1e3 * t.elapsed().as_secs_f64() / test.len().max(1) as f64;
            let classify_cpu_ms = 1e3 * (process_cpu_seconds() - cpu0) / test.len().max(1) as f64;
            let accuracy = correct as f64 / test.len().max(1) as f64;
            // Retrieval over the whole collection with this split's vocabulary.
            let desc: Vec<Vec<f64>> = all.iter().map(|f| rec.descriptor(f).unwrap()).collect();
            let n = desc.len();
            let mut dist = vec![0.0; n * n];
            for a in 0..n {
                for b in 0..n {
                    dist[a * n + b] = rec.distance(&desc[a], &desc[b]);
                }
            }
            let r = retrieval_scores(&dist, &labels);
            csv.push_str(&format!(
                "{seed},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{train_s:.3},{classify_ms:.3}\n",
                kind_name(run.kind),
                run.classifier.name(),
                accuracy,
                r.nearest_neighbour,
                r.first_tier,
                r.second_tier,
                r.e_measure,
                r.dcg
            ));
            run.accuracy.push(accuracy);
            run.retrieval.push(r);
            run.classify_ms.push(classify_ms);
            run.classify_cpu_ms.push(classify_cpu_ms);
            run.train_s.push(train_s);
            bar.inc(1);
        }
    }
    bar.finish();
    let seeds_secs = t_seeds.elapsed().as_secs_f64();

    // The report.
    let mut md = format!(
        "# Recognition: {set}\n\n{} shapes, {} classes ({}); features by `{}`; {seeds} seeds \
         (50/50 per class, the odd shape to training); vocabulary {words} words, sigma \
         factor {sigma}, k-means on {max_points} feature rows; nearest class by chi-squared, or logistic regression. Mean ± \
         standard deviation over the seeds (min–max), in %.\n\n",
        shapes.len(),
        c,
        names.join(", "),
        model_path.display()
    );
    md.push_str("## Classification (test half)\n\n| feature | classifier | accuracy | train (s) | classify one shape: wall (ms) | CPU, all threads (ms) |\n|---|---|---|---|---|---|\n");
    for r in &runs {
        md.push_str(&format!(
            "| {} | {} | {} | {:.2} | {:.1} | {:.1} |\n",
            kind_label(r.kind),
            r.classifier.name(),
            pct(&r.accuracy),
            stats(&r.train_s).0,
            stats(&r.classify_ms).0,
            stats(&r.classify_cpu_ms).0
        ));
    }
    md.push_str("\n## Retrieval (whole collection, chi-squared distance)\n\n| feature | NN | first tier | second tier | e-measure | DCG |\n|---|---|---|---|---|---|\n");
    for r in runs
        .iter()
        .filter(|r| r.classifier == ClassifierKind::NearestClass)
    {
        let f =
            |g: fn(&RetrievalScores) -> f64| pct(&r.retrieval.iter().map(g).collect::<Vec<_>>());
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            kind_label(r.kind),
            f(|s| s.nearest_neighbour),
            f(|s| s.first_tier),
            f(|s| s.second_tier),
            f(|s| s.e_measure),
            f(|s| s.dcg)
        ));
    }
    md.push_str(&format!(
        "\nChance accuracy: {:.1}%. Times: features {extract_total:.0} s ({extracted} \
         extracted, {extract_secs:.0} s; the rest cached), {} recognizer runs {seeds_secs:.0} s, \
         total {:.0} s.\n",
        100.0 / c as f64,
        seeds as usize * runs.len(),
        t0.elapsed().as_secs_f64()
    ));
    for r in &runs {
        let stem = format!("confusion_{}_{}", kind_name(r.kind), r.classifier.name());
        let mut text = format!("true\\predicted,{}\n", names.join(","));
        for (i, row) in r.confusion.iter().enumerate() {
            text.push_str(&names[i]);
            for v in row {
                text.push_str(&format!(",{v}"));
            }
            text.push('\n');
        }
        std::fs::write(out.join(format!("{stem}.csv")), text).expect("write csv");
        let title = format!(
            "{set}: {} {} (summed over {seeds} seeds)",
            kind_label(r.kind),
            r.classifier.name()
        );
        if let Err(e) = confusion_png(
            &out.join(format!("{stem}.png")),
            &title,
            &names,
            &r.confusion,
        ) {
            eprintln!("{e}");
        }
    }
    let colours = [
        RGBColor(200, 30, 30),
        RGBColor(30, 90, 200),
        RGBColor(30, 150, 60),
    ];
    let series: Vec<Series> = runs
        .iter()
        .filter(|r| r.classifier == ClassifierKind::NearestClass)
        .enumerate()
        .map(|(i, r)| {
            let levels = r.retrieval[0].precision_recall.len();
            let points = (0..levels)
                .map(|l| {
                    let rec = r.retrieval[0].precision_recall[l].0;
                    let p = r
                        .retrieval
                        .iter()
                        .map(|s| s.precision_recall[l].1)
                        .sum::<f64>()
                        / r.retrieval.len() as f64;
                    (rec, p)
                })
                .collect();
            (kind_label(r.kind).to_string(), colours[i % 3], points)
        })
        .collect();
    let title = format!("{set}: precision-recall (mean over {seeds} seeds)");
    if let Err(e) = pr_png(&out.join("pr.png"), &title, &series) {
        eprintln!("{e}");
    }
    std::fs::write(out.join("runs.csv"), csv).expect("write runs.csv");
    std::fs::write(out.join("report.md"), &md).expect("write report.md");
    println!("{md}");
    println!("wrote {}", out.display());
}
