//! A study of the matching parameters on a data set's test pairs, features extracted
//! once: each `--variant` is a feature, a method and orientation-refinement settings,
//! and prints its class-averaged strict and mirror-tolerant accuracy at the set's
//! headline threshold, with its matching time. Used to choose the defaults of
//! `OrientParams`; the numbers are on a subset, the harness (`evaluate`) gives the
//! full figures.
//!
//!     cargo run --release --example match_study -- ../shared/data/scape \
//!         --model eval/scape/model.ldf --shapes 12 --pairs 40 \
//!         --variant f=LDF,m=raw,orient=1 --variant f=LDF,m=raw,orient=1,cand=400
//!
//! Variant keys: `f` (SI-HKS, LGA-BoF, LDF), `m` (raw, mutual, spectral), `orient`
//! (0/1), the `OrientParams` fields `rad`, `nb`, `thr`, `cand`, `sigma`, `it`, and the
//! `SpectralParams` fields `sp_cand`, `sp_sigma`, and ZoomOut after the method and the
//! orientation refinement: `zo` (0/1) with the `ZoomOutParams` fields `zo_start`,
//! `zo_end`, `zo_step`, `zo_samples`, `zo_flips` (`ZOOMOUT_FROM_TRUTH=1` in the environment seeds it
//! with the ground truth instead, which tells the refinement's own error from its start's).
//! `mirror only`: the share of matches right as the mirror image and wrong as themselves.
//! `--cycle-study F`: for the first variant, every ordered pair of the shapes (within a
//! class) gets the 2^F ZoomOut results and the library's pick among them, then picks by
//! cycle consistency (`ldf::matching::cycle`'s rule, here with every other shape as an
//! intermediate); prints the study pairs' strict share for the one start, the pick,
//! and the best candidate (`CYCLE_TAU`: the agreement radius, default 0.08;
//! `CYCLE_FROM_FIRST=1`: the rounds start from the unflipped start's results).
//! `--zo-study F`: for the first variant, ZoomOut from its start map with the signs of
//! the map's columns 1..=F flipped every way (2^F starts), one line per start: pair,
//! start, strict share, mean orientation score, `|C^T C - I|_F`, geodesic quality, the
//! SI-HKS, LGA-BoF and LDF distances between matched points, the final map's departure
//! from commuting with the Laplacians, and the global and local geodesic distortion (a
//! study of how to pick a start without ground truth; `ZO_STUDY_TRUTH=1` adds a `truth`
//! line per pair, ZoomOut seeded by the ground truth, as a reference for the measures).
//! The pick `ZoomOutParams::flips` makes was chosen from these lines.
//! `--recall K` first prints, per feature, how often a point's true image is among its
//! K nearest in feature space (the best the refinement's re-matching can reach).
//! `--picture FILE` draws the first variant's worst pairs as a PNG (each point of the first
//! shape and its image on the second, coloured right / mirror-only / wrong, filled where
//! the final match passes the orientation test); `--per-pair` prints every pair's strict
//! and mirror-only shares, and the strict share of the refinement started from the
//! ground truth (which tells a bad start from a bad refinement).
//! The model must have been trained on the split's training half (`--seed`, default 0)
//! for the figures to mean anything.

#[path = "common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;

use common::dataset::{shuffle, Dataset, Split};
use common::pipeline::{extract, oracle_matches, pair_errors_with, FEATURES};
use common::plot::{point_panels, Dot, Panel};
use common::score::fraction;
use ldf::matching::orient::{orientation_scores, refine, OrientParams};
use ldf::matching::zoomout::ZoomOutParams;
use ldf::matching::{match_points, Match, MatchMethod, MatchParams, PointSet};
use ldf::model::Model;

struct Variant {
    text: String,
    feature: usize,
    params: MatchParams,
    zoomout: Option<ZoomOutParams>,
}

fn parse_variant(text: &str) -> Variant {
    let mut feature = 2;
    let mut params = MatchParams {
        orient: None,
        ..MatchParams::default()
    };
    let mut orient = OrientParams::default();
    let mut with_orient = false;
    let mut zoom = ZoomOutParams::default();
    let mut with_zoom = false;
    for kv in text.split(',') {
        let (k, v) = kv
            .split_once('=')
            .unwrap_or_else(|| panic!("'{kv}': expected key=value"));
        let num = || {
            v.parse::<f64>()
                .unwrap_or_else(|_| panic!("'{v}' is not a number"))
        };
        match k {
            "f" => {
                feature = FEATURES
                    .iter()
                    .position(|f| *f == v)
                    .unwrap_or_else(|| panic!("feature '{v}': one of {FEATURES:?}"))
            }
            "m" => {
                params.method = match v {
                    "raw" => MatchMethod::Raw,
                    "mutual" => MatchMethod::Mutual,
                    "spectral" => MatchMethod::Spectral,
                    _ => panic!("method '{v}': raw, mutual or spectral"),
                }
            }
            "orient" => with_orient = num() != 0.0,
            "rad" => orient.radius = num(),
            "nb" => orient.neighbours = num() as usize,
            "thr" => orient.threshold = num(),
            "cand" => orient.candidates = num() as usize,
            "sigma" => orient.sigma = num(),
            "it" => orient.iterations = num() as usize,
            "sp_cand" => params.spectral.candidates = num() as usize,
            "sp_sigma" => params.spectral.sigma = num(),
            "zo" => with_zoom = num() != 0.0,
            "zo_start" => zoom.k_start = num() as usize,
            "zo_end" => zoom.k_end = num() as usize,
            "zo_step" => zoom.step = num() as usize,
            "zo_samples" => zoom.samples = num() as usize,
            "zo_flips" => zoom.flips = num() as usize,
            _ => panic!("unknown key '{k}'"),
        }
    }
    params.orient = with_orient.then_some(orient);
    Variant {
        text: text.to_string(),
        feature,
        params,
        zoomout: with_zoom.then_some(zoom),
    }
}

/// Every point of `a` matched to each of its `k` nearest rows of `b` (brute force).
fn nearest_k(a: &PointSet, b: &PointSet, k: usize) -> Vec<Match> {
    let n_b = b.features.len() / b.dim;
    let mut out = Vec::new();
    for (i, q) in a.features.chunks(a.dim).enumerate() {
        let mut d: Vec<(f64, usize)> = b
            .features
            .chunks(b.dim)
            .enumerate()
            .map(|(t, r)| {
                let e: f64 = q.iter().zip(r).map(|(x, y)| ((x - y) as f64).powi(2)).sum();
                (e, t)
            })
            .collect();
        d.sort_by(|x, y| x.0.total_cmp(&y.0));
        out.extend(d.iter().take(k.min(n_b)).map(|&(_, t)| Match {
            source: i as u32,
            target: t as u32,
            confidence: 0.0,
        }));
    }
    out
}

/// Pairs drawn by `--picture` (the worst ones).
const PICTURED_PAIRS: usize = 6;

#[derive(Clone, Copy, PartialEq)]
enum Status {
    Right,
    MirrorOnly,
    Wrong,
}

/// The centroid and the two principal axes of `points` (largest spread first): a
/// shape's front view for a standing figure.
fn principal_plane(points: &[[f64; 3]]) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let n = points.len().max(1) as f64;
    let c: [f64; 3] = std::array::from_fn(|k| points.iter().map(|p| p[k]).sum::<f64>() / n);
    let cov = faer::Mat::from_fn(3, 3, |r, s| {
        points
            .iter()
            .map(|p| (p[r] - c[r]) * (p[s] - c[s]))
            .sum::<f64>()
            / n
    });
    let evd = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("eigen-decomposition of a 3 x 3 covariance");
    // Eigenvalues ascending: the last two columns are the widest directions.
    let axis = |j: usize| std::array::from_fn(|k| evd.U()[(k, j)]);
    (c, axis(2), axis(1))
}

/// The first shape's points and their images on the second, coloured by `status`.
fn pair_panels(
    title: &str,
    pa: &[[f64; 3]],
    pb: &[[f64; 3]],
    matches: &[Match],
    status: &[Status],
    passing: &[bool],
) -> [Panel; 2] {
    let colour = |s: Status| match s {
        Status::Right => (40, 160, 40),
        Status::MirrorOnly => (220, 30, 30),
        Status::Wrong => (40, 60, 220),
    };
    let project = |points: &[[f64; 3]], pick: &dyn Fn(&Match) -> usize| {
        let (c, up, side) = principal_plane(points);
        matches
            .iter()
            .zip(status)
            .zip(passing)
            .map(|((m, &s), &pass)| {
                let p = points[pick(m)];
                let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                let along = |a: [f64; 3]| d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
                Dot {
                    x: along(side),
                    y: along(up),
                    colour: colour(s),
                    filled: pass,
                }
            })
            .collect::<Vec<_>>()
    };
    let right = status.iter().filter(|&&s| s == Status::Right).count();
    let mirror = status.iter().filter(|&&s| s == Status::MirrorOnly).count();
    let n = status.len().max(1) as f64;
    [
        Panel {
            title: format!(
                "{title}: {:.0}% right, {:.0}% mirror",
                100.0 * right as f64 / n,
                100.0 * mirror as f64 / n
            ),
            points: project(pa, &|m| m.source as usize),
        },
        Panel {
            title: "their images".into(),
            points: project(pb, &|m| m.target as usize),
        },
    ]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut dir, mut model_path) = (None, None);
    let (mut shapes, mut pairs, mut seed) = (0usize, 0usize, 0u64);
    let mut variants = Vec::new();
    let mut recall = 0usize;
    let mut picture: Option<PathBuf> = None;
    let mut per_pair = false;
    let mut zo_study = 0usize;
    let mut cycle_study_flips = 0usize;
    while let Some(a) = args.next() {
        let mut value = || args.next().expect("option needs a value");
        match a.as_str() {
            "--model" => model_path = Some(PathBuf::from(value())),
            "--shapes" => shapes = value().parse().expect("--shapes N"),
            "--pairs" => pairs = value().parse().expect("--pairs N"),
            "--seed" => seed = value().parse().expect("--seed S"),
            "--variant" => variants.push(parse_variant(&value())),
            "--recall" => recall = value().parse().expect("--recall K"),
            "--picture" => picture = Some(PathBuf::from(value())),
            "--per-pair" => per_pair = true,
            "--zo-study" => zo_study = value().parse().expect("--zo-study FLIPS"),
            "--cycle-study" => cycle_study_flips = value().parse().expect("--cycle-study FLIPS"),
            s if s.starts_with("--") => panic!("unknown option {s}"),
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let dir = dir.expect("usage: match_study DATASET_DIR --model FILE [--variant SPEC]...");
    let ds = Dataset::load(&dir).unwrap_or_else(|e| panic!("{e}"));
    let model = Model::load(model_path.expect("--model FILE")).expect("model file");
    let split = match ds.usual_split {
        Split::Random { .. } => Split::Random { seed },
        s => s,
    };
    let (_, mut test) = ds.split(split);
    if shapes > 0 {
        // A spread of classes: every class's first test shapes before any class's later ones.
        let mut rank: BTreeMap<&str, usize> = BTreeMap::new();
        let mut keyed: Vec<(usize, usize)> = test
            .iter()
            .map(|&i| {
                let r = rank.entry(&ds.shapes[i].class).or_default();
                *r += 1;
                (*r, i)
            })
            .collect();
        keyed.sort();
        keyed.truncate(shapes);
        test = keyed.into_iter().map(|(_, i)| i).collect();
        test.sort();
    }
    let t = Instant::now();
    let extracted: Vec<_> = test
        .iter()
        .map(|&i| extract(&ds, i, &model).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let position: BTreeMap<usize, usize> = test.iter().enumerate().map(|(p, &i)| (i, p)).collect();
    let mut jobs = Vec::new();
    for (class, mut list) in ds.pairs(&test) {
        shuffle(&mut list, 1);
        if pairs > 0 {
            list.truncate(pairs);
        }
        jobs.extend(
            list.into_iter()
                .map(|(a, b)| (class.clone(), position[&a], position[&b])),
        );
    }
    println!(
        "{}: {} test shapes extracted in {:.1} s, {} pairs",
        ds.name,
        test.len(),
        t.elapsed().as_secs_f64(),
        jobs.len()
    );
    let h = ds.headline;
    println!(
        "| variant | strict | mirror-tolerant | mirror only | seconds |\n|---|---|---|---|---|"
    );
    if recall > 0 {
        // How often the true image (within the threshold) is among a point's K nearest
        // in feature space: what the refinement's re-matching can reach at best.
        for (f, name) in FEATURES.iter().enumerate() {
            let hits: Vec<(String, f64)> = jobs
                .par_iter()
                .map(|(class, x, y)| {
                    let (s, _, _) =
                        pair_errors_with(&ds, &extracted[*x], &extracted[*y], f, |a, b| {
                            Ok(nearest_k(a, b, recall))
                        })
                        .unwrap_or_else(|e| panic!("{e}"));
                    let points = s.len() / recall;
                    let hit = s
                        .chunks(recall)
                        .filter(|c| c.iter().any(|&e| e <= h))
                        .count();
                    (class.clone(), hit as f64 / points.max(1) as f64)
                })
                .collect();
            let mut per_class: BTreeMap<String, (f64, usize)> = BTreeMap::new();
            for (c, x) in hits {
                let e = per_class.entry(c).or_default();
                e.0 += x;
                e.1 += 1;
            }
            let mean = per_class.values().map(|e| e.0 / e.1 as f64).sum::<f64>()
                / per_class.len().max(1) as f64;
            println!("{name}: the true image among the {recall} nearest features for {:.1}% of the points", 100.0 * mean);
        }
    }
    if zo_study > 0 {
        zoomout_study(&ds, &extracted, &jobs, &variants[0], zo_study);
        return;
    }
    if cycle_study_flips > 0 {
        let mut ordered = Vec::new();
        for (_, list) in ds.pairs(&test) {
            for (a, b) in list {
                ordered.push((position[&a], position[&b]));
                ordered.push((position[&b], position[&a]));
            }
        }
        cycle_study(
            &ds,
            &extracted,
            &jobs,
            &ordered,
            &variants[0],
            cycle_study_flips,
        );
        return;
    }
    for (vi, v) in variants.iter().enumerate() {
        let t = Instant::now();
        let drawn = std::sync::Mutex::new(Vec::new());
        // Final matches that pass the orientation test: [mirror-only passing, mirror-only,
        // right passing, right].
        let anchor_counts = std::sync::Mutex::new([0usize; 4]);
        let results: Vec<(String, f64, f64, f64)> = jobs
            .par_iter()
            .enumerate()
            .map(|(ji, (class, x, y))| {
                let scores = std::sync::Mutex::new(Vec::new());
                let geometry = std::sync::Mutex::new(None);
                let (s, m, _) =
                    pair_errors_with(&ds, &extracted[*x], &extracted[*y], v.feature, |a, b| {
                        let mut matches = match_points(a, b, &v.params)?;
                        if let Some(z) = &v.zoomout {
                            // ZOOMOUT_FROM_TRUTH=1: seeded by the ground truth instead.
                            if std::env::var("ZOOMOUT_FROM_TRUTH").is_ok() {
                                matches = oracle_matches(&ds, &extracted[*x], &extracted[*y]);
                            }
                            matches = ldf::matching::zoomout::refine(a, b, &matches, z)?;
                        }
                        if let Some(o) = &v.params.orient {
                            *scores.lock().unwrap() = orientation_scores(a, b, &matches, o);
                        }
                        *geometry.lock().unwrap() =
                            Some((a.positions.to_vec(), b.positions.to_vec(), matches.clone()));
                        Ok(matches)
                    })
                    .unwrap_or_else(|e| panic!("{e}"));
                let scores = scores.into_inner().unwrap();
                let geometry = geometry.into_inner().unwrap();
                if let (Some(_), Some((pa, pb, matches))) = (&picture, geometry) {
                    if vi == 0 && matches.len() == s.len() {
                        let name = |p: usize| ds.shapes[test[p]].name.clone();
                        let title = format!("{} -> {}", name(*x), name(*y));
                        let status: Vec<Status> = s
                            .iter()
                            .zip(&m)
                            .map(|(&s, &m)| match (s <= h, m <= h) {
                                (true, _) => Status::Right,
                                (false, true) => Status::MirrorOnly,
                                _ => Status::Wrong,
                            })
                            .collect();
                        let passing: Vec<bool> = match &v.params.orient {
                            Some(o) if scores.len() == matches.len() => {
                                scores.iter().map(|&x| x > o.threshold).collect()
                            }
                            _ => vec![false; matches.len()],
                        };
                        drawn.lock().unwrap().push((
                            (fraction(&s, h), ji),
                            pair_panels(&title, &pa, &pb, &matches, &status, &passing),
                        ));
                    }
                }
                if let (Some(o), true) = (&v.params.orient, scores.len() == s.len()) {
                    let mut c = anchor_counts.lock().unwrap();
                    for ((&s, &m), &score) in s.iter().zip(&m).zip(&scores) {
                        let k = if s <= h {
                            2
                        } else if m <= h {
                            0
                        } else {
                            continue;
                        };
                        c[k] += (score > o.threshold) as usize;
                        c[k + 1] += 1;
                    }
                }
                let mirror_only = s.iter().zip(&m).filter(|&(&s, &m)| m <= h && s > h).count()
                    as f64
                    / s.len().max(1) as f64;
                if per_pair {
                    // The refinement started from the ground truth shows whether a bad
                    // pair is the start's fault or the refinement's.
                    let (a, b) = (&extracted[*x], &extracted[*y]);
                    let oracle = oracle_matches(&ds, a, b);
                    let truth_orientation = std::sync::Mutex::new(0.0);
                    let from_truth = pair_errors_with(&ds, a, b, v.feature, |pa, pb| {
                        let o = v.params.orient.clone().unwrap_or_default();
                        let sc = orientation_scores(pa, pb, &oracle, &o);
                        *truth_orientation.lock().unwrap() =
                            sc.iter().sum::<f64>() / sc.len().max(1) as f64;
                        refine(pa, pb, &oracle, &o)
                    })
                    .unwrap_or_else(|e| panic!("{e}"))
                    .0;
                    let truth_orientation = truth_orientation.into_inner().unwrap();
                    let name = |p: usize| ds.shapes[test[p]].name.clone();
                    println!(
                        "pair {ji} {} -> {}: strict {:.1}%, mirror-only {:.1}%; refined from the truth: strict {:.1}%; the truth's mean orientation score {:.2}",
                        name(*x),
                        name(*y),
                        100.0 * fraction(&s, h),
                        100.0 * mirror_only,
                        100.0 * fraction(&from_truth, h),
                        truth_orientation
                    );
                }
                (class.clone(), fraction(&s, h), fraction(&m, h), mirror_only)
            })
            .collect();
        let mut per_class: BTreeMap<String, ([f64; 3], usize)> = BTreeMap::new();
        for (c, s, m, o) in results {
            let e = per_class.entry(c).or_default();
            for (sum, x) in e.0.iter_mut().zip([s, m, o]) {
                *sum += x;
            }
            e.1 += 1;
        }
        let k = per_class.len().max(1) as f64;
        let mut mean = [0.0; 3];
        for (sums, count) in per_class.values() {
            for (acc, x) in mean.iter_mut().zip(sums) {
                *acc += x / *count as f64 / k;
            }
        }
        println!(
            "| {} | {:.1}% | {:.1}% | {:.1}% | {:.1} |",
            v.text,
            100.0 * mean[0],
            100.0 * mean[1],
            100.0 * mean[2],
            t.elapsed().as_secs_f64()
        );
        if let (Some(path), 0) = (&picture, vi) {
            let mut drawn = drawn.into_inner().unwrap();
            // The worst pairs: where a person learns what goes wrong.
            drawn.sort_by(|x, y| x.0 .0.total_cmp(&y.0 .0).then(x.0 .1.cmp(&y.0 .1)));
            drawn.truncate(PICTURED_PAIRS);
            let panels: Vec<Panel> = drawn.into_iter().flat_map(|d| d.1).collect();
            point_panels(path, &panels, 6).unwrap_or_else(|e| panic!("{e}"));
            println!(
                "picture of {}'s {} worst pairs: {} (green right, red mirror-only, blue wrong; filled: passes the orientation test)",
                v.text,
                panels.len() / 2,
                path.display()
            );
        }
        let c = anchor_counts.into_inner().unwrap();
        if c[1] + c[3] > 0 {
            println!(
                "|   passing the orientation test: {:.1}% of the mirror-only matches, {:.1}% of the right ones | | | | |",
                100.0 * c[0] as f64 / c[1].max(1) as f64,
                100.0 * c[2] as f64 / c[3].max(1) as f64
            );
        }
    }
}

/// ZoomOut from the first variant's matches with the signs of the start map's columns
/// 1..=flips flipped every way: each start's strict accuracy, and how often each
/// selection energy picks a good one.
fn zoomout_study(
    ds: &Dataset,
    extracted: &[common::pipeline::TestShape],
    jobs: &[(String, usize, usize)],
    v: &Variant,
    flips: usize,
) {
    use common::pipeline::{feature_energy, seed_map, zoomout_matches_from};
    let h = ds.headline;
    let z = v.zoomout.clone().unwrap_or_default();
    let o = v.params.orient.clone().unwrap_or_default();
    // Per pair: per candidate (strict, mirror, feature energy, orientation, orthogonality).
    let rows: Vec<(String, Vec<Vec<f64>>)> = jobs
        .par_iter()
        .map(|(class, x, y)| {
            let (a, b) = (&extracted[*x], &extracted[*y]);
            let cands = std::sync::Mutex::new(Vec::new());
            pair_errors_with(ds, a, b, v.feature, |pa, pb| {
                let seeds = match_points(pa, pb, &v.params)?;
                let start = seed_map(a, b, &seeds, z.k_start)?;
                let k0 = start.k;
                let mut starts: Vec<_> = (0..(1usize << flips))
                    .map(|s| {
                        let mut c = start.clone();
                        for j in 0..flips {
                            if s >> j & 1 == 1 {
                                for i in 0..k0 {
                                    c.c[i * k0 + j + 1] *= -1.0;
                                }
                            }
                        }
                        c
                    })
                    .collect();
                // ZO_STUDY_TRUTH=1: the ground truth's map last, printed apart (a
                // reference for the energies, not a candidate).
                if std::env::var("ZO_STUDY_TRUTH").is_ok() {
                    starts.push(seed_map(a, b, &oracle_matches(ds, a, b), z.k_start)?);
                }
                for c in starts {
                    let (m, map) = zoomout_matches_from(a, b, &c, &z)?;
                    let sc = orientation_scores(pa, pb, &m, &o);
                    let or = sc.iter().sum::<f64>() / sc.len().max(1) as f64;
                    let k = map.k;
                    let mut orth = 0.0;
                    for i in 0..k {
                        for j in 0..k {
                            let g: f64 = (0..k).map(|l| map.c[l * k + i] * map.c[l * k + j]).sum();
                            orth += (g - (i == j) as u8 as f64).powi(2);
                        }
                    }
                    let q = ldf::matching::orient::map_quality(pa, pb, &m, &o);
                    let global = global_distortion(pa, pb, &m);
                    let local = ldf::matching::zoomout::local_distortion(pa, pb, &m)?;
                    let e = [
                        or,
                        orth.sqrt(),
                        q,
                        feature_energy(a, b, &m, 0),
                        feature_energy(a, b, &m, 1),
                        feature_energy(a, b, &m, 2),
                        commutativity(a, b, &map),
                        global,
                        local,
                    ];
                    cands.lock().unwrap().push((m, e));
                }
                Ok(Vec::new())
            })
            .unwrap_or_else(|e| panic!("{e}"));
            let cands = cands.into_inner().unwrap();
            let scored: Vec<Vec<f64>> = cands
                .into_iter()
                .map(|(m, e)| {
                    let (s, _, _) = pair_errors_with(ds, a, b, v.feature, |_, _| Ok(m.clone()))
                        .unwrap_or_else(|e| panic!("{e}"));
                    let mut row = vec![fraction(&s, h)];
                    row.extend(e);
                    row
                })
                .collect();
            (class.clone(), scored)
        })
        .collect();
    // One line per candidate: pair, candidate, strict, orientation, orthogonality,
    // quality, SI-HKS, LGA-BoF and LDF energies, commutativity, global and local
    // geodesic distortion.
    let truth = std::env::var("ZO_STUDY_TRUTH").is_ok();
    for (i, (_, r)) in rows.iter().enumerate() {
        for (c, x) in r.iter().enumerate() {
            let cols: Vec<String> = x.iter().map(|v| format!("{v:.5}")).collect();
            let what = if truth && c + 1 == r.len() {
                "truth"
            } else {
                "cand"
            };
            println!("{what} {i} {c} {}", cols.join(" "));
        }
    }
}

/// How far the final functional map is from commuting with the Laplacians:
/// `sum C_li^2 (lambda_A_l - lambda_B_i)^2 / sum C_li^2 (lambda_A_l + lambda_B_i)^2`
/// (scale-free: both spectra are in their own units, so each is divided by its mean
/// over the map's size first).
fn commutativity(
    a: &common::pipeline::TestShape,
    b: &common::pipeline::TestShape,
    map: &ldf::matching::zoomout::FunctionalMap,
) -> f64 {
    let k = map.k;
    let (la, lb) = (a.eigenvalues(), b.eigenvalues());
    let norm = |l: &[f64]| -> Vec<f64> {
        let mean = l[..k].iter().sum::<f64>() / k as f64;
        l[..k].iter().map(|x| x / mean).collect()
    };
    let (la, lb) = (norm(la), norm(lb));
    let (mut num, mut den) = (0.0, 0.0);
    for (row, x) in map.c.chunks(k).zip(&la) {
        for (c, y) in row.iter().zip(&lb) {
            num += c * c * (x - y).powi(2);
            den += c * c * (x + y).powi(2);
        }
    }
    num / den.max(f64::MIN_POSITIVE)
}

/// Mean `|g_A(i, j) - g_B(T i, T j)|` (units of each shape's diameter) over all pairs of
/// matched points.
fn global_distortion(a: &PointSet, b: &PointSet, matches: &[Match]) -> f64 {
    let (na, nb) = (a.features.len() / a.dim, b.features.len() / b.dim);
    let ga = |i: usize, j: usize| a.distances[i * na + j] / a.diameter;
    let gb = |i: usize, j: usize| b.distances[i * nb + j] / b.diameter;
    let (mut sum, mut count) = (0.0, 0usize);
    for x in matches {
        for y in matches.iter().filter(|y| y.source > x.source) {
            sum += (ga(x.source as usize, y.source as usize)
                - gb(x.target as usize, y.target as usize))
            .abs();
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// Cycle consistency over the collection: every ordered pair of the shapes' classes
/// gets the 2^flips ZoomOut results of `ZoomOutParams::flips` and the library's pick
/// among them; then [`ldf::matching::cycle::consistent_picks`] with every other shape as
/// an intermediate. Prints the study pairs' strict share for the one start, the pair's
/// own pick, the cycle-consistent pick and the best candidate.
fn cycle_study(
    ds: &Dataset,
    extracted: &[common::pipeline::TestShape],
    jobs: &[(String, usize, usize)],
    ordered: &[(usize, usize)],
    v: &Variant,
    flips: usize,
) {
    use ldf::matching::cycle::{consistent_picks, CycleParams, PairCandidates};
    use ldf::matching::zoomout::refine_candidates;
    use std::collections::HashMap;
    let h = ds.headline;
    let zoom = ZoomOutParams {
        flips,
        ..v.zoomout.clone().unwrap_or_default()
    };
    let params = MatchParams {
        zoomout: None,
        ..v.params.clone()
    };
    let t = Instant::now();
    // Per ordered pair: the candidates and each one's strict share.
    let cands: Vec<(ldf::matching::zoomout::Candidates, Vec<f64>)> = ordered
        .par_iter()
        .map(|&(x, y)| {
            let (a, b) = (&extracted[x], &extracted[y]);
            let (pa, pb) = (a.point_set(v.feature), b.point_set(v.feature));
            let c = match_points(&pa, &pb, &params)
                .and_then(|m| refine_candidates(&pa, &pb, &m, &zoom))
                .unwrap_or_else(|e| panic!("{e}"));
            let strict = c
                .results
                .iter()
                .map(|m| {
                    let (s, _, _) = pair_errors_with(ds, a, b, v.feature, |_, _| Ok(m.clone()))
                        .unwrap_or_else(|e| panic!("{e}"));
                    fraction(&s, h)
                })
                .collect();
            (c, strict)
        })
        .collect();
    println!(
        "{} ordered pairs x {} candidates in {:.1} s",
        ordered.len(),
        1 << flips,
        t.elapsed().as_secs_f64()
    );
    let index: HashMap<(usize, usize), usize> =
        ordered.iter().enumerate().map(|(i, &p)| (p, i)).collect();
    let report = |what: &str, pick: &dyn Fn(usize) -> usize| {
        let mean = jobs
            .iter()
            .map(|(_, x, y)| {
                let p = index[&(*x, *y)];
                cands[p].1[pick(p)]
            })
            .sum::<f64>()
            / jobs.len().max(1) as f64;
        println!("| {what} | {:.1}% |", 100.0 * mean);
    };
    report("one start", &|_| 0);
    report("the pair's own pick (local distortion)", &|p| {
        cands[p].0.pick
    });
    report("best candidate (oracle)", &|p| {
        let s = &cands[p].1;
        (0..s.len()).max_by(|&i, &j| s[i].total_cmp(&s[j])).unwrap()
    });
    let sets: Vec<_> = extracted.iter().map(|s| s.point_set(v.feature)).collect();
    let pcs: Vec<PairCandidates> = ordered
        .iter()
        .zip(&cands)
        .map(|(&(from, to), (c, _))| PairCandidates {
            from,
            to,
            results: &c.results,
            eligible: &c.eligible,
            // CYCLE_FROM_FIRST=1: start from the unflipped start's result where eligible.
            pick: if std::env::var("CYCLE_FROM_FIRST").is_ok() && c.eligible[0] {
                0
            } else {
                c.pick
            },
        })
        .collect();
    let tolerance = std::env::var("CYCLE_TAU")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CycleParams::default().tolerance);
    let picks = consistent_picks(
        &sets,
        &pcs,
        &CycleParams {
            tolerance,
            ..CycleParams::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    report(
        &format!(
            "cycle-consistent pick (changed per round {:?})",
            picks.changed
        ),
        &|p| picks.picks[p],
    );
    let picked: Vec<Vec<ldf::matching::Match>> = cands
        .iter()
        .zip(&picks.picks)
        .map(|((c, _), &k)| c.results[k].clone())
        .collect();
    for rounds in 1..=3 {
        let voted = ldf::matching::cycle::vote_maps(
            &sets,
            ordered,
            &picked,
            &CycleParams {
                tolerance,
                vote_rounds: rounds,
                ..CycleParams::default()
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let mean = jobs
            .iter()
            .map(|(_, x, y)| {
                let p = index[&(*x, *y)];
                let (a, b) = (&extracted[*x], &extracted[*y]);
                let (s, _, _) = pair_errors_with(ds, a, b, v.feature, |_, _| Ok(voted[p].clone()))
                    .unwrap_or_else(|e| panic!("{e}"));
                fraction(&s, h)
            })
            .sum::<f64>()
            / jobs.len().max(1) as f64;
        println!(
            "| cycle pick, then {rounds} rounds of the pointwise vote | {:.1}% |",
            100.0 * mean
        );
    }
}
