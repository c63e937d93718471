//! The dense-map harness: the test pairs of a data set (the evaluate
//! harness's split and pair draw), each mapped densely by `ldf::matching::dense` with
//! one or more parameter sets, and, side by side, maps made elsewhere (pyFM, by
//! `scripts/pyfm_bench.py`) read from files; every map scored by the same code.
//!
//!     cargo run --release --example dense_eval -- ../shared/data/scape \
//!         --model eval/scape/model-supervised-0.ldf --max-pairs 20
//!
//! Scoring: for every vertex of the source with a ground truth (SCAPE and TOSCA: every
//! vertex, shared numbering; FAUST_r: the 5,000 template points), the geodesic distance
//! on the target between the predicted and the true vertex, by the heat method from the
//! true vertex (`HeatSolver`, one-way; 0 where the prediction is the truth), over the
//! target's geodesic diameter (the FPS estimate the library uses) and over the square
//! root of its area. `--score-vertices N` scores `N` of them spread by a stride instead
//! (for TOSCA's 50k-vertex meshes). Per method: the share within the set's threshold
//! (0.08 D; TOSCA 0.125 D) and the mean error, both averaged over pairs; the pairs
//! whose mean error exceeds 0.2 D; the time per pair, wall and CPU (user + system, all
//! threads: what to compare on a shared machine).
//!
//! Options: `--model FILE` (required), `--max-pairs N` (per class, the evaluate
//! harness's seeded draw; default 20), `--variants a,b` (parameter sets, see
//! `variant`, e.g. `oriented` or `oriented:S/D/L/C/O` for the energy-based start map;
//! default `default`), `--threads N` (rayon threads; default all),
//! `--external LABEL=DIR` (maps `DIR/<a>__<b>.txt`, one target vertex per source
//! vertex in input numbering, and `DIR/times.csv` `a,b,seconds`; repeatable),
//! `--write-pairs FILE` (write the pairs `a_path b_path a_name b_name` and stop),
//! `--pairs FILE` (map these pairs instead of the draw: a `--write-pairs` file, the
//! shapes named by its last two columns; for a variant set, e.g. remeshed shapes from
//! `scripts/remesh-variants.sh`, scored on the pairs of the original set's draw),
//! `--score-vertices N`, `--csv FILE` (per pair and method), `--table FILE` (the
//! Markdown table, also printed), `--write-map DIR` (the first pair's dense map as a
//! text file of target vertices and two coloured PLYs), `--kind ldf|sihks|lgabof` (the
//! features that seed the maps; default ldf).
//!
//! `--collection N`: instead of the draw, every ordered pair of the first `N` test
//! shapes of the set's first class with that many (its test order), mapped as a
//! collection by `ldf::matching::cycle::match_collection_dense` (default parameters, or
//! the first `--variants` set): the methods are `direct` (each pair's own dense map) and
//! `voted` (after the vote through the collection's cycles); the time is the whole
//! collection's over its pairs.

#[path = "common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use common::dataset::{shuffle, Dataset};
use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::matching::cycle::{match_collection_dense, CycleParams};
use ldf::matching::dense::{dense_map, DenseParams, StartFit};
use ldf::matching::fmap_energy::EnergyWeights;
use ldf::model::Model;
use ldf::progress::NoProgress;
use ldf::{Laplacian, Mesh};

/// The named parameter sets `--variants` takes.
fn variant(name: &str) -> DenseParams {
    let d = DenseParams::default();
    match name {
        "default" => d,
        // The start map alone, no ZoomOut.
        "fit" => DenseParams {
            k_end: d.k_start,
            vertex_rounds: 0,
            ..d
        },
        // The ZoomOut the library had (k 6 -> 40 on 1000 samples), seeded the same way.
        "zo40" => DenseParams {
            k_start: 6,
            k_end: 40,
            samples: 1000,
            trim: 0.0,
            vertex_rounds: 0,
            ..d
        },
        "notrim" => DenseParams { trim: 0.0, ..d },
        "novr" => DenseParams {
            vertex_rounds: 0,
            ..d
        },
        "vr2" => DenseParams {
            vertex_rounds: 2,
            ..d
        },
        "ks10" => DenseParams { k_start: 10, ..d },
        "ks30" => DenseParams { k_start: 30, ..d },
        "ks40" => DenseParams { k_start: 40, ..d },
        "k60" => DenseParams { k_end: 60, ..d },
        "k150" => DenseParams { k_end: 150, ..d },
        "k200" => DenseParams { k_end: 200, ..d },
        "s1000" => DenseParams { samples: 1000, ..d },
        "s4000" => DenseParams { samples: 4000, ..d },
        "step1" => DenseParams { step: 1, ..d },
        "step3" => DenseParams { step: 3, ..d },
        "step4" => DenseParams { step: 4, ..d },
        "step5" => DenseParams { step: 5, ..d },
        "exact" => DenseParams {
            exact_search: true,
            ..d
        },
        "bary" => DenseParams {
            barycentric: true,
            ..d
        },
        // The defaults on either operator (docs/dense.md, "The operator").
        "cotan" => DenseParams {
            laplacian: Laplacian::Cotan,
            ..d
        },
        "idt" => DenseParams {
            laplacian: Laplacian::IntrinsicDelaunay,
            ..d
        },
        // The orientation-preserving energy as the start map (docs/dense.md, "The
        // orientation-preserving start map"): its default weights, or
        // `oriented:S/D/L/C/O` (seeds, descriptors, Laplacian, commutativity,
        // orientation), optionally `/P` descriptors.
        "oriented" => DenseParams {
            start: StartFit::Oriented(EnergyWeights::default()),
            ..d
        },
        "fit-oriented" => DenseParams {
            k_end: d.k_start,
            vertex_rounds: 0,
            start: StartFit::Oriented(EnergyWeights::default()),
            ..d
        },
        other if other.starts_with("oriented:") => {
            let w: Vec<f64> = other["oriented:".len()..]
                .split('/')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            assert!(
                w.len() == 5 || w.len() == 6,
                "variant {other}: oriented:S/D/L/C/O[/P]"
            );
            DenseParams {
                start: StartFit::Oriented(EnergyWeights {
                    seeds: w[0],
                    descriptors: w[1],
                    laplacian: w[2],
                    commutativity: w[3],
                    orientation: w[4],
                    descriptor_count: w.get(5).map_or(16, |&p| p as usize),
                }),
                ..d
            }
        }
        other => panic!("unknown variant {other}"),
    }
}

struct Shape {
    name: String,
    mesh: Mesh,
    features: Features,
    template: Option<Vec<u32>>,
    extract_seconds: f64,
}

type Score = (String, f64, f64, f64, f64, f64);

/// The process's CPU time so far (user + system, all threads), in seconds, from
/// `/proc/self/stat` (clock ticks of 1/100 s); NaN where that cannot be read.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // The fields after the command name (which may hold spaces) in parentheses.
    let Some(rest) = stat.rsplit_once(')').map(|r| r.1) else {
        return f64::NAN;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name.
    match (
        f.get(11).and_then(|x| x.parse::<f64>().ok()),
        f.get(12).and_then(|x| x.parse::<f64>().ok()),
    ) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

struct PairResult {
    a: String,
    b: String,
    /// Per method: share within the threshold, mean error (D), mean error (sqrt A),
    /// seconds (wall), CPU seconds (user + system, all threads; NaN for external maps).
    scores: Vec<Score>,
}

fn bar(len: u64, what: &str) -> ProgressBar {
    let b = ProgressBar::new(len);
    b.set_style(
        ProgressStyle::with_template(
            "{msg:>18} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta})",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    b.set_message(what.to_string());
    b
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let usage = "usage: dense_eval DATASET_DIR --model FILE [--max-pairs N] [--variants a,b] \
                 [--threads N] [--external LABEL=DIR]... [--write-pairs FILE] [--pairs FILE] \
                 [--score-vertices N] [--csv FILE] [--table FILE] [--write-map DIR] \
                 [--kind ldf|sihks|lgabof] [--collection N]";
    let mut args = std::env::args().skip(1);
    let (mut dir, mut model_path, mut write_pairs, mut csv, mut table, mut write_map) =
        (None, None, None, None, None, None);
    let mut pairs_file: Option<PathBuf> = None;
    let mut max_pairs = 20usize;
    let mut variants = vec!["default".to_string()];
    let mut threads = 0usize;
    let mut external: Vec<(String, PathBuf)> = Vec::new();
    let mut score_vertices = 0usize;
    let mut kind = FeatureKind::Ldf;
    let mut collection = 0usize;
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| format!("{name} needs a value\n{usage}"))
        };
        match a.as_str() {
            "--model" => model_path = Some(PathBuf::from(value("--model")?)),
            "--max-pairs" => max_pairs = value("--max-pairs")?.parse().map_err(|_| usage)?,
            "--variants" => {
                variants = value("--variants")?
                    .split(',')
                    .map(str::to_string)
                    .collect()
            }
            "--threads" => threads = value("--threads")?.parse().map_err(|_| usage)?,
            "--external" => {
                let v = value("--external")?;
                let (l, d) = v.split_once('=').ok_or("--external LABEL=DIR")?;
                external.push((l.to_string(), PathBuf::from(d)));
            }
            "--write-pairs" => write_pairs = Some(PathBuf::from(value("--write-pairs")?)),
            "--pairs" => pairs_file = Some(PathBuf::from(value("--pairs")?)),
            "--score-vertices" => {
                score_vertices = value("--score-vertices")?.parse().map_err(|_| usage)?
            }
            "--kind" => {
                kind = match value("--kind")?.as_str() {
                    "ldf" => FeatureKind::Ldf,
                    "sihks" => FeatureKind::Sihks,
                    "lgabof" => FeatureKind::LgaBof,
                    k => return Err(format!("--kind {k}: ldf, sihks or lgabof")),
                }
            }
            "--collection" => collection = value("--collection")?.parse().map_err(|_| usage)?,
            "--csv" => csv = Some(PathBuf::from(value("--csv")?)),
            "--table" => table = Some(PathBuf::from(value("--table")?)),
            "--write-map" => write_map = Some(PathBuf::from(value("--write-map")?)),
            "-h" | "--help" => {
                println!("{usage}");
                return Ok(());
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}\n{usage}")),
            s => dir = Some(PathBuf::from(s)),
        }
    }
    for v in &variants {
        variant(v).validate().map_err(|e| e.message().to_string())?;
    }
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()
            .map_err(|e| e.to_string())?;
    }
    let dir = dir.ok_or(usage)?;
    let ds = Dataset::load(&dir)?;
    let (_, test) = ds.split(ds.usual_split);
    let mut pairs = Vec::new();
    if let Some(file) = &pairs_file {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let find = |name: &str| {
            ds.shapes
                .iter()
                .position(|s| s.name == name)
                .ok_or_else(|| format!("{}: no shape {name} in {}", file.display(), ds.name))
        };
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 2 {
                return Err(format!(
                    "{}: '{line}': expected two shape names",
                    file.display()
                ));
            }
            pairs.push((find(f[f.len() - 2])?, find(f[f.len() - 1])?));
        }
    } else if collection > 0 {
        let members = collection_members(&ds, &test, collection)?;
        for &x in &members {
            pairs.extend(members.iter().filter(|&&y| y != x).map(|&y| (x, y)));
        }
    } else {
        for (_, mut p) in ds.pairs(&test) {
            shuffle(&mut p, 0);
            if max_pairs > 0 {
                p.truncate(max_pairs);
            }
            pairs.extend(p);
        }
    }
    if let Some(path) = write_pairs {
        let mut text = String::new();
        for &(a, b) in &pairs {
            let (sa, sb) = (&ds.shapes[a], &ds.shapes[b]);
            writeln!(
                text,
                "{} {} {} {}",
                sa.path.display(),
                sb.path.display(),
                sa.name,
                sb.name
            )
            .unwrap();
        }
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        println!("{} pairs written to {}", pairs.len(), path.display());
        return Ok(());
    }
    let model_path = model_path.ok_or("--model FILE is required")?;
    let model = Model::load(&model_path).map_err(|e| e.message().to_string())?;
    let threshold = ds.headline;
    println!(
        "{}: {} test pairs, threshold {threshold} D, model {}, {} threads",
        ds.name,
        pairs.len(),
        model_path.display(),
        rayon::current_num_threads()
    );

    // Shapes, read and extracted once each, in the order the pairs need them.
    let mut needed: Vec<usize> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
    needed.sort_unstable();
    needed.dedup();
    let b = bar(needed.len() as u64, "extracting");
    let mut shapes: BTreeMap<usize, Shape> = BTreeMap::new();
    for &i in &needed {
        let s = &ds.shapes[i];
        let t = Instant::now();
        let mesh = Mesh::read(&s.path).map_err(|e| format!("{}: {}", s.name, e.message()))?;
        let features = model
            .extract_with(
                &mesh,
                None,
                &ExtractParams {
                    kind,
                    geometry: true,
                    basis: false,
                },
                &NoProgress,
            )
            .map_err(|e| format!("{}: {}", s.name, e.message()))?;
        shapes.insert(
            i,
            Shape {
                name: s.name.clone(),
                mesh,
                features,
                template: s.template.clone(),
                extract_seconds: t.elapsed().as_secs_f64(),
            },
        );
        b.inc(1);
    }
    b.finish();
    let extract_mean =
        shapes.values().map(|s| s.extract_seconds).sum::<f64>() / shapes.len().max(1) as f64;

    let times: Vec<BTreeMap<(String, String), f64>> = external
        .iter()
        .map(|(_, d)| read_times(&d.join("times.csv")))
        .collect();
    // The collection's maps, made at once: per pair, (direct, voted).
    let mut collected: Vec<(Vec<u32>, Vec<u32>)> = Vec::new();
    let (mut collection_secs, mut collection_cpu) = (0.0, 0.0);
    if collection > 0 {
        let order: Vec<usize> = shapes.keys().copied().collect();
        let slot = |i: usize| order.iter().position(|&j| j == i).unwrap();
        let local: Vec<(usize, usize)> = pairs.iter().map(|&(a, b)| (slot(a), slot(b))).collect();
        let meshes: Vec<&Mesh> = shapes.values().map(|s| &s.mesh).collect();
        let features: Vec<&Features> = shapes.values().map(|s| &s.features).collect();
        println!(
            "mapping the collection: {} shapes, {} pairs",
            meshes.len(),
            local.len()
        );
        let (t, c0) = (Instant::now(), cpu_seconds());
        let made = match_collection_dense(
            &meshes,
            &features,
            &local,
            &variant(&variants[0]),
            &CycleParams::default(),
            &NoProgress,
        )
        .map_err(|e| e.message().to_string())?;
        collection_secs = t.elapsed().as_secs_f64() / pairs.len() as f64;
        collection_cpu = (cpu_seconds() - c0) / pairs.len() as f64;
        println!(
            "{} rounds of vote and remake; feature points moved, per pair: {:?}",
            made.rounds, made.voted
        );
        collected = made
            .direct
            .into_iter()
            .zip(made.maps)
            .map(|(d, v)| (d.target, v.target))
            .collect();
    }
    let b = bar(pairs.len() as u64, "mapping + scoring");
    let mut results = Vec::new();
    for (p, &(ia, ib)) in pairs.iter().enumerate() {
        let (sa, sb) = (&shapes[&ia], &shapes[&ib]);
        let mut maps: Vec<(String, Vec<u32>, f64)> = Vec::new();
        let mut cpu: Vec<f64> = Vec::new();
        if collection > 0 {
            let (direct, voted) = std::mem::take(&mut collected[p]);
            maps.push(("direct".into(), direct, collection_secs));
            maps.push(("voted".into(), voted, collection_secs));
            cpu.extend([collection_cpu, collection_cpu]);
        }
        for v in variants.iter().filter(|_| collection == 0) {
            let params = variant(v);
            let t = Instant::now();
            let c0 = cpu_seconds();
            let m = dense_map(
                &sa.mesh,
                &sa.features,
                &sb.mesh,
                &sb.features,
                &params,
                &NoProgress,
            )
            .map_err(|e| format!("{} -> {}: {}", sa.name, sb.name, e.message()))?;
            let secs = t.elapsed().as_secs_f64();
            cpu.push(cpu_seconds() - c0);
            if p == 0 {
                if let Some(d) = &write_map {
                    common::dense::write_map(
                        d,
                        "",
                        (&sa.name, &sa.mesh),
                        (&sb.name, &sb.mesh),
                        &m.target,
                    )?;
                }
            }
            maps.push((v.clone(), m.target, secs));
        }
        for ((label, d), times) in external.iter().zip(&times) {
            let file = d.join(format!("{}__{}.txt", sa.name, sb.name));
            let map = read_map(&file, sa.mesh.input_vertex_count())?;
            let secs = times
                .get(&(sa.name.clone(), sb.name.clone()))
                .copied()
                .unwrap_or(f64::NAN);
            maps.push((label.clone(), map, secs));
            cpu.push(f64::NAN);
        }
        let cases = common::dense::cases(
            &sa.mesh,
            sa.template.as_deref(),
            &sb.mesh,
            sb.template.as_deref(),
            score_vertices,
        );
        let targets: Vec<&[u32]> = maps.iter().map(|m| m.1.as_slice()).collect();
        let errors = common::dense::errors(&sb.mesh, &cases, &targets)?;
        let diameter = sb
            .mesh
            .geodesic_diameter(&NoProgress)
            .map_err(|e| e.message().to_string())?;
        let root_area = sb.mesh.total_area().sqrt();
        let scores: Vec<Score> = maps
            .iter()
            .zip(errors)
            .zip(&cpu)
            .map(|(((label, _, secs), e), &cpu)| {
                let (within, mean_d, mean_root_area) =
                    common::dense::summary(&e, diameter, root_area, threshold);
                (label.clone(), within, mean_d, mean_root_area, *secs, cpu)
            })
            .collect();
        let line: Vec<String> = scores
            .iter()
            .map(|s: &Score| {
                format!(
                    "{} {:.1}% {:.4} D {:.2} s ({:.2} s CPU)",
                    s.0,
                    100.0 * s.1,
                    s.2,
                    s.4,
                    s.5
                )
            })
            .collect();
        b.println(format!("{} -> {}: {}", sa.name, sb.name, line.join(", ")));
        if b.is_hidden() {
            eprintln!("{} -> {}: {}", sa.name, sb.name, line.join(", "));
        }
        results.push(PairResult {
            a: sa.name.clone(),
            b: sb.name.clone(),
            scores,
        });
        b.inc(1);
    }
    b.finish();

    let labels: Vec<String> = results
        .first()
        .map(|r| r.scores.iter().map(|s| s.0.clone()).collect())
        .unwrap_or_default();
    let n = results.len().max(1) as f64;
    let mut md = format!(
        "{}: {} pairs, {} threads, threshold {threshold} D, features extracted in {:.2} s \
         per shape (not in the times)\n\n| method | within {threshold} D | mean error (D) | \
         mean error (sqrt A) | pairs over 0.2 D | s per pair | CPU s per pair |\n\
         |---|---|---|---|---|---|---|\n",
        ds.name,
        results.len(),
        rayon::current_num_threads(),
        extract_mean
    );
    for (m, label) in labels.iter().enumerate() {
        let col = |f: fn(&Score) -> f64| results.iter().map(|r| f(&r.scores[m])).sum::<f64>() / n;
        let over = results.iter().filter(|r| r.scores[m].2 > 0.2).count();
        writeln!(
            md,
            "| {label} | {:.1}% | {:.4} | {:.4} | {over} | {:.3} | {:.3} |",
            100.0 * col(|s| s.1),
            col(|s| s.2),
            col(|s| s.3),
            col(|s| s.4),
            col(|s| s.5)
        )
        .unwrap();
    }
    println!("\n{md}");
    if let Some(t) = table {
        std::fs::write(&t, &md).map_err(|e| format!("{}: {e}", t.display()))?;
    }
    if let Some(c) = csv {
        let mut text =
            String::from("a,b,method,within,mean_d,mean_sqrt_area,seconds,cpu_seconds\n");
        for r in &results {
            for s in &r.scores {
                writeln!(
                    text,
                    "{},{},{},{},{},{},{},{}",
                    r.a, r.b, s.0, s.1, s.2, s.3, s.4, s.5
                )
                .unwrap();
            }
        }
        std::fs::write(&c, text).map_err(|e| format!("{}: {e}", c.display()))?;
    }
    Ok(())
}

/// The first `n` test shapes (in `test`'s order) of the first class that has that many.
fn collection_members(ds: &Dataset, test: &[usize], n: usize) -> Result<Vec<usize>, String> {
    let mut classes: Vec<&str> = Vec::new();
    for &i in test {
        let c = ds.shapes[i].class.as_str();
        if !classes.contains(&c) {
            classes.push(c);
        }
    }
    classes
        .iter()
        .map(|c| {
            test.iter()
                .copied()
                .filter(|&i| ds.shapes[i].class == *c)
                .take(n)
                .collect::<Vec<usize>>()
        })
        .find(|m| m.len() == n)
        .ok_or_else(|| {
            format!(
                "--collection {n}: no class of {} has {n} test shapes",
                ds.name
            )
        })
}

fn read_map(path: &Path, n: usize) -> Result<Vec<u32>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let map: Vec<u32> = text
        .split_whitespace()
        .map(|s| {
            s.parse::<u32>()
                .map_err(|e| format!("{}: {e}", path.display()))
        })
        .collect::<Result<_, _>>()?;
    if map.len() != n {
        return Err(format!(
            "{}: {} entries for {n} vertices",
            path.display(),
            map.len()
        ));
    }
    Ok(map)
}

fn read_times(path: &Path) -> BTreeMap<(String, String), f64> {
    let mut out = BTreeMap::new();
    if let Ok(text) = std::fs::read_to_string(path) {
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            if f.len() >= 3 {
                if let Ok(s) = f[2].trim().parse() {
                    out.insert((f[0].to_string(), f[1].to_string()), s);
                }
            }
        }
    }
    out
}
