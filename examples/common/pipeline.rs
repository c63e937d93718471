//! The evaluation pipeline shared by `evaluate` and `demo`: split, train a model,
//! extract the test shapes' features (LDF and the SI-HKS and LGA-BoF baselines), match
//! the test pairs by every method, score them, and write the CSV, the Markdown report,
//! the PNG curves and a coloured PLY pair.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::geodesic::sampling::Fps;
use ldf::matching::dense::{dense_map, DenseParams};
use ldf::matching::orient::OrientParams;
use ldf::matching::symmetry::symmetric_pairs;
use ldf::matching::{match_points, Match, MatchMethod, MatchParams, ZoomOutParams};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::Mesh;

use super::dataset::{shuffle, Dataset, Split};
use super::score::{thresholds, Key, Tally, X_MAX};
use super::{dense, render};
use super::{plot, ply};

pub const FEATURES: [&str; 3] = ["SI-HKS", "LGA-BoF", "LDF"];
pub const METHODS: [&str; 6] = [
    "raw",
    "raw+orient",
    "raw+orient+zoomout",
    "spectral",
    "spectral+orient",
    "spectral+orient+zoomout",
];

pub struct Options {
    pub model: ModelParams,
    pub split: Split,
    /// Test pairs per class at most (a seeded draw); 0: all.
    pub max_pairs: usize,
    pub pair_seed: u64,
    pub out: PathBuf,
    /// Use this model instead of training one.
    pub model_path: Option<PathBuf>,
    /// `ZoomOutParams::flips` of the ZoomOut rows (0: one start, the library default).
    pub zoomout_flips: usize,
    /// Hub shapes per class of the cycle-consistency row ([`CYCLE_METHOD`], LDF only);
    /// 0: no such row.
    pub cycle_hubs: usize,
    /// The row printed first, before the full table: the call a newcomer should make
    /// (feature, method, and a sentence naming the calls).
    pub headline: Option<Headline>,
    /// Features (names of [`FEATURES`]) whose dense rows ([`DENSE_METHOD`]) are made:
    /// each test pair mapped densely, seeded by that feature; empty: none.
    pub dense: Vec<&'static str>,
    /// Source vertices scored per dense map, spread by a stride; 0: every vertex with a
    /// ground truth (dense_eval's `--score-vertices`).
    pub dense_vertices: usize,
}

/// The recommended call of [`Options::headline`].
pub struct Headline {
    pub feature: &'static str,
    pub method: &'static str,
    pub calls: &'static str,
}

/// The collection-level row: spectral + orientation matches, ZoomOut from
/// [`CYCLE_FLIPS`] sign flips (8 starts), and among each pair's results the one the
/// other shapes' maps agree with ([`ldf::matching::cycle`]).
pub const CYCLE_METHOD: &str = "spectral+orient+zoomout+cycle";
/// The same maps after one round of the pointwise vote through the others
/// ([`ldf::matching::cycle::vote_maps`], the library's default).
pub const VOTE_METHOD: &str = "spectral+orient+zoomout+cycle+vote";
/// The vote on the one-start maps instead (no cycle pick among the starts).
pub const VOTE_FIRST_METHOD: &str = "spectral+orient+zoomout+vote";
/// The dense rows: every vertex of the source mapped by `ldf::matching::dense::dense_map`
/// with the defaults (seeded by the feature's raw+orient matches), scored per vertex.
pub const DENSE_METHOD: &str = "dense";
/// The collection rows, in the table's order.
const COLLECTION_METHODS: [&str; 3] = [VOTE_FIRST_METHOD, CYCLE_METHOD, VOTE_METHOD];
pub const CYCLE_FLIPS: usize = 3;
/// The feature of that row (LDF): one feature keeps its cost at about that of the
/// per-pair matching of all three.
pub const CYCLE_FEATURE: usize = 2;

/// Seconds per stage of one test shape's extraction.
#[derive(Clone, Copy, Default, Debug)]
pub struct StageTimes {
    pub read: f64,
    pub geodesics: f64,
    pub spectrum: f64,
    pub descriptors: f64,
    pub lgabof: f64,
    pub network: f64,
}

impl StageTimes {
    pub fn extraction(&self) -> f64 {
        self.geodesics + self.spectrum + self.descriptors + self.lgabof + self.network
    }
}

/// What a test shape keeps after its mesh is dropped (kept for the dense rows).
pub struct TestShape {
    index: usize,
    /// The mesh (with its cached spectrum and heat solver), where the dense rows need it.
    mesh: Option<Mesh>,
    n: usize,
    to_input: Vec<u32>,
    /// Input vertex -> working id, `u32::MAX` where the mesh left it out.
    to_working: Vec<u32>,
    fps: Arc<Fps>,
    area: f64,
    /// SI-HKS, LGA-BoF, LDF (as [`FEATURES`]).
    pub features: [Features; 3],
    /// FAUST: the template point each sample stands for.
    template_of_sample: Option<Vec<u32>>,
    times: StageTimes,
}

pub struct Report {
    pub tally: Tally,
    /// Feature -> (recall: correct pairs / ground-truth pairs, precision, detected).
    pub symmetry: BTreeMap<&'static str, (f64, f64, usize)>,
    pub train_seconds: f64,
    /// The model file given instead of training, if any.
    pub model_file: Option<PathBuf>,
    pub train_shapes: usize,
    pub test_shapes: usize,
    pub pairs: usize,
    pub samples: usize,
    pub times: Vec<StageTimes>,
    pub match_seconds: BTreeMap<&'static str, f64>,
    /// The dense rows, per pair and feature.
    pub dense: Vec<DensePair>,
    /// Source vertices scored per dense map (mean over the maps).
    pub dense_scored: f64,
    /// [`Options::dense_vertices`].
    pub dense_vertices: usize,
    pub total_seconds: f64,
}

/// One dense map's score ([`DENSE_METHOD`]).
pub struct DensePair {
    pub a: String,
    pub b: String,
    pub feature: &'static str,
    /// Share of the scored vertices within the threshold, mean error over the diameter
    /// and over sqrt(area), as `dense_eval` scores them.
    pub within: f64,
    pub mean_d: f64,
    pub mean_root_area: f64,
    /// The map's wall time (features extracted apart).
    pub seconds: f64,
}

/// A progress bar on a terminal; elsewhere (a log, CI) a line at every tenth.
struct Bar {
    bar: ProgressBar,
    what: String,
    tenths: AtomicU64,
    log: bool,
}

impl Bar {
    fn new(len: u64, what: &str) -> Bar {
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(
                "{msg:>22} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta})",
            )
            .unwrap()
            .progress_chars("=> "),
        );
        bar.set_message(what.to_string());
        Bar {
            bar,
            what: what.to_string(),
            tenths: AtomicU64::new(0),
            log: !std::io::stderr().is_terminal(),
        }
    }

    fn set(&self, pos: u64) {
        self.bar.set_position(pos);
        if self.log {
            let len = self.bar.length().unwrap_or(1).max(1);
            let tenth = 10 * pos.min(len) / len;
            if self.tenths.fetch_max(tenth, Ordering::Relaxed) < tenth {
                let elapsed = self.bar.elapsed().as_secs_f64();
                // What is left at the rate so far, so a log reader knows how long to wait.
                let left = elapsed * (len - pos.min(len)) as f64 / pos.max(1) as f64;
                eprintln!(
                    "{}: {}% ({elapsed:.0} s, about {left:.0} s left)",
                    self.what,
                    10 * tenth,
                );
            }
        }
    }

    fn inc(&self) {
        self.bar.inc(1);
        self.set(self.bar.position());
    }

    fn finish(&self) {
        self.bar.finish();
    }
}

fn err(e: ldf::Error) -> String {
    e.message().to_string()
}

pub fn run(ds: &Dataset, opts: &Options) -> Result<Report, String> {
    let start = Instant::now();
    std::fs::create_dir_all(&opts.out).map_err(|e| format!("{}: {e}", opts.out.display()))?;
    let (train, test) = ds.split(opts.split);
    if test.len() < 2 {
        return Err(format!("{} test shapes: need at least 2", test.len()));
    }
    println!(
        "{}: {} shapes, {} train / {} test",
        ds.name,
        ds.shapes.len(),
        train.len(),
        test.len()
    );
    // Rough rates on 2 cores at SCAPE's 12.5k vertices (docs/results.md): about 8 s of
    // training per training shape, 1 s of extraction per test shape.
    let estimate = if opts.model_path.is_some() {
        0
    } else {
        8 * train.len()
    } + test.len();
    println!(
        "expect roughly {} min for training and extraction on 2 cores at 12.5k vertices \
         (more for larger meshes); progress below",
        estimate.div_ceil(60)
    );
    let t = Instant::now();
    let model = match &opts.model_path {
        Some(p) => Model::load(p).map_err(err)?,
        None => {
            let b = Bar::new(train.len() as u64, "reading train shapes");
            let meshes: Vec<Mesh> = train
                .par_iter()
                .map(|&i| {
                    let m = Mesh::read(&ds.shapes[i].path)
                        .map_err(|e| format!("{}: {}", ds.shapes[i].name, e.message()));
                    b.inc();
                    m
                })
                .collect::<Result<_, _>>()?;
            b.finish();
            let refs: Vec<&Mesh> = meshes.iter().collect();
            let b = Bar::new(1000, "training the model");
            let model = Model::train(&refs, &opts.model, &|f: f64| {
                b.set((1000.0 * f) as u64);
                true
            })
            .map_err(err)?;
            b.finish();
            let path = opts.out.join("model.ldf");
            model.save(&path).map_err(err)?;
            println!("model saved to {}", path.display());
            model
        }
    };
    let train_seconds = t.elapsed().as_secs_f64();
    println!(
        "model: {} words, network {} -> {:?}, {:.1} s",
        model.codebook.size(),
        model.dbn.input_dim(),
        model.dbn.params().hidden,
        train_seconds
    );

    let position: BTreeMap<usize, usize> = test.iter().enumerate().map(|(p, &i)| (i, p)).collect();
    let mut jobs = Vec::new();
    for (class, mut pairs) in ds.pairs(&test) {
        shuffle(&mut pairs, opts.pair_seed);
        if opts.max_pairs > 0 {
            pairs.truncate(opts.max_pairs);
        }
        jobs.extend(
            pairs
                .into_iter()
                .map(|(a, b)| (class.clone(), (position[&a], position[&b]))),
        );
    }
    // The dense rows need the meshes of the shapes in a pair (about 33 MB each at 12.5k
    // vertices, with their operators and heat solver): only those are kept.
    let in_pair: std::collections::BTreeSet<usize> =
        jobs.iter().flat_map(|(_, (x, y))| [*x, *y]).collect();
    let b = Bar::new(test.len() as u64, "extracting features");
    let mut shapes = Vec::with_capacity(test.len());
    for (p, &i) in test.iter().enumerate() {
        let keep_mesh = !opts.dense.is_empty() && in_pair.contains(&p);
        shapes.push(extract_shape(ds, i, &model, keep_mesh)?);
        b.inc();
    }
    b.finish();

    println!(
        "matching {} test pairs with every feature and method: roughly {} min on 2 cores",
        jobs.len(),
        (2 * jobs.len()).div_ceil(60)
    );
    let b = Bar::new(jobs.len() as u64, "matching test pairs");
    let results: Vec<(String, PairScores)> = jobs
        .par_iter()
        .map(|(class, (x, y))| {
            let r = score_pair(ds, &shapes[*x], &shapes[*y], opts.zoomout_flips);
            b.inc();
            r.map(|scores| (class.clone(), scores))
        })
        .collect::<Result<_, _>>()?;
    b.finish();
    let mut tally = Tally::default();
    let mut match_seconds = BTreeMap::new();
    for (class, (errors, secs)) in results {
        for (key, e) in errors {
            tally.add(key, &class, e);
        }
        for (m, s) in METHODS.iter().zip(secs) {
            *match_seconds.entry(*m).or_insert(0.0) += s;
        }
    }
    if opts.cycle_hubs > 0 {
        let t = Instant::now();
        let scores = score_cycle(ds, &shapes, &jobs, opts.cycle_hubs, opts.pair_seed)?;
        for (class, errors) in scores {
            for (key, e) in errors {
                tally.add(key, &class, e);
            }
        }
        match_seconds.insert(CYCLE_METHOD, t.elapsed().as_secs_f64());
    }
    let (dense_rows, dense_scored) = if opts.dense.is_empty() {
        (Vec::new(), 0.0)
    } else {
        score_dense(ds, &shapes, &jobs, opts, &mut tally)?
    };
    for row in &dense_rows {
        *match_seconds.entry(DENSE_METHOD).or_insert(0.0) += row.seconds;
    }
    let symmetry = score_symmetry(ds, &shapes, ds.headline);
    if let Some((_, (x, y))) = jobs.first() {
        write_pair(ds, &shapes[*x], &shapes[*y], &opts.out)?;
    }
    let report = Report {
        tally,
        symmetry,
        train_seconds,
        model_file: opts.model_path.clone(),
        train_shapes: train.len(),
        test_shapes: test.len(),
        pairs: jobs.len(),
        samples: model.samples,
        times: shapes.iter().map(|s| s.times).collect(),
        match_seconds,
        dense: dense_rows,
        dense_scored,
        dense_vertices: opts.dense_vertices,
        total_seconds: start.elapsed().as_secs_f64(),
    };
    write_outputs(ds, &report, &opts.out, opts.headline.as_ref())?;
    Ok(report)
}

/// Reads test shape `i` and extracts its three kinds of features at the model's samples.
pub fn extract(ds: &Dataset, i: usize, model: &Model) -> Result<TestShape, String> {
    extract_shape(ds, i, model, false)
}

fn extract_shape(
    ds: &Dataset,
    i: usize,
    model: &Model,
    keep_mesh: bool,
) -> Result<TestShape, String> {
    let shape = &ds.shapes[i];
    let named = |e: ldf::Error| format!("{}: {}", shape.name, e.message());
    let mut times = StageTimes::default();
    let t = Instant::now();
    let mesh = Mesh::read(&shape.path).map_err(named)?;
    times.read = t.elapsed().as_secs_f64();
    let n = mesh.vertex_count();
    let t = Instant::now();
    let fps = mesh
        .sampling(model.samples.min(n), model.seed, &NoProgress)
        .map_err(named)?;
    times.geodesics = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let descriptor = &model.codebook.descriptor;
    mesh.spectrum(descriptor.spectrum_k.min(n)).map_err(named)?;
    times.spectrum = t.elapsed().as_secs_f64();
    let t = Instant::now();
    descriptor.compute(&mesh, &NoProgress).map_err(named)?;
    times.descriptors = t.elapsed().as_secs_f64();
    let t = Instant::now();
    // With the spectral basis, for ZoomOut (shared with the mesh's cache, not copied).
    let with = |kind| ExtractParams {
        kind,
        geometry: true,
        basis: true,
    };
    let bof = model
        .extract_with(&mesh, None, &with(FeatureKind::LgaBof), &NoProgress)
        .map_err(named)?;
    times.lgabof = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let ldf = Features {
        dim: model.feature_dim(),
        data: model
            .network_features(&bof.data, bof.len(), bof.dim)
            .map_err(named)?,
        ..bof.clone()
    };
    times.network = t.elapsed().as_secs_f64();
    let sihks = model
        .extract_with(&mesh, None, &with(FeatureKind::Sihks), &NoProgress)
        .map_err(named)?;
    let to_input = mesh.to_input().to_vec();
    let mut to_working = vec![u32::MAX; mesh.input_vertex_count()];
    for (w, &v) in to_input.iter().enumerate() {
        to_working[v as usize] = w as u32;
    }
    let template_of_sample = shape
        .template
        .as_ref()
        .map(|t| template_points(t, &to_input, &fps, n));
    Ok(TestShape {
        index: i,
        n,
        area: mesh.total_area(),
        mesh: keep_mesh.then_some(mesh),
        to_input,
        to_working,
        fps,
        features: [sihks, bof, ldf],
        template_of_sample,
        times,
    })
}

/// For each sample, a template point: its own where the template covers the sample's
/// vertex, else that of the geodesically nearest covered vertex.
fn template_points(template: &[u32], to_input: &[u32], fps: &Fps, n: usize) -> Vec<u32> {
    let mut point_of = std::collections::HashMap::new();
    for (k, &v) in template.iter().enumerate() {
        point_of.entry(v).or_insert(k as u32);
    }
    let fields = fps.fields.as_ref().expect("sampling with fields");
    fps.samples
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            if let Some(&k) = point_of.get(&to_input[s as usize]) {
                return k;
            }
            let row = &fields[i * n..(i + 1) * n];
            let (mut best, mut k) = (f32::INFINITY, 0);
            for (w, &d) in row.iter().enumerate() {
                if d < best {
                    if let Some(&kk) = point_of.get(&to_input[w]) {
                        best = d;
                        k = kk;
                    }
                }
            }
            k
        })
        .collect()
}

/// The true image on `b` (working id) of sample `i` of `a`, and of its mirror.
fn truth(ds: &Dataset, a: &TestShape, b: &TestShape, i: usize) -> (Option<u32>, Option<u32>) {
    let input = |w: u32| {
        b.to_working
            .get(w as usize)
            .copied()
            .filter(|&x| x != u32::MAX)
    };
    let ia = a.to_input[a.fps.samples[i] as usize];
    match (&a.template_of_sample, &ds.shapes[b.index].template) {
        (Some(ka), Some(tb)) => (input(tb[ka[i] as usize]), None),
        _ => {
            let mirror = ds
                .symmetry
                .get(&ds.shapes[b.index].class)
                .and_then(|m| m.get(ia as usize).copied())
                .and_then(input);
            (input(ia), mirror)
        }
    }
}

pub fn params(method: &str, zoomout_flips: usize) -> MatchParams {
    MatchParams {
        method: if method.starts_with("raw") {
            MatchMethod::Raw
        } else {
            MatchMethod::Spectral
        },
        orient: method.contains("orient").then(OrientParams::default),
        zoomout: method.ends_with("zoomout").then(|| ZoomOutParams {
            flips: zoomout_flips,
            ..ZoomOutParams::default()
        }),
        ..MatchParams::default()
    }
}

/// Per curve, one pair's errors.
type ClassErrors = Vec<(Key, Vec<f64>)>;
type PairScores = (ClassErrors, [f64; METHODS.len()]);

/// The geodesic errors (in units of `b`'s diameter), strict and mirror-tolerant, of
/// matching feature `f` (as [`FEATURES`]) of `a` to `b` with `params`; and whether `b`'s
/// class has a mirror map.
pub fn pair_errors(
    ds: &Dataset,
    a: &TestShape,
    b: &TestShape,
    f: usize,
    params: &MatchParams,
) -> Result<(Vec<f64>, Vec<f64>, bool), String> {
    pair_errors_with(ds, a, b, f, |pa, pb| match_points(pa, pb, params))
}

/// [`pair_errors`] of the matches `matcher` makes.
pub fn pair_errors_with(
    ds: &Dataset,
    a: &TestShape,
    b: &TestShape,
    f: usize,
    matcher: impl Fn(&ldf::matching::PointSet, &ldf::matching::PointSet) -> ldf::Result<Vec<Match>>,
) -> Result<(Vec<f64>, Vec<f64>, bool), String> {
    pair_errors_of(
        ds,
        a,
        b,
        (&a.features[f].point_set(), &b.features[f].point_set()),
        matcher,
    )
}

/// [`pair_errors_with`] on the given point sets of `a` and `b` (features at their
/// samples, e.g. another model's).
pub fn pair_errors_of(
    ds: &Dataset,
    a: &TestShape,
    b: &TestShape,
    (pa, pb): (&ldf::matching::PointSet, &ldf::matching::PointSet),
    matcher: impl Fn(&ldf::matching::PointSet, &ldf::matching::PointSet) -> ldf::Result<Vec<Match>>,
) -> Result<(Vec<f64>, Vec<f64>, bool), String> {
    let fields = b.fps.fields.as_ref().expect("sampling with fields");
    let diameter = b.fps.diameter;
    let truths: Vec<_> = (0..a.fps.samples.len())
        .map(|i| truth(ds, a, b, i))
        .collect();
    let matches: Vec<Match> = matcher(pa, pb).map_err(|e| {
        format!(
            "{} -> {}: {}",
            ds.shapes[a.index].name,
            ds.shapes[b.index].name,
            e.message()
        )
    })?;
    let (mut strict, mut tolerant) = (Vec::new(), Vec::new());
    for x in &matches {
        let row = &fields[x.target as usize * b.n..][..b.n];
        let (Some(t), mirror) = truths[x.source as usize] else {
            continue;
        };
        let e = row[t as usize] as f64;
        strict.push(e / diameter);
        tolerant.push(mirror.map_or(e, |m| e.min(row[m as usize] as f64)) / diameter);
    }
    let has_mirror = truths.iter().any(|t| t.1.is_some());
    Ok((strict, tolerant, has_mirror))
}

fn score_pair(
    ds: &Dataset,
    a: &TestShape,
    b: &TestShape,
    zoomout_flips: usize,
) -> Result<PairScores, String> {
    // Errors come in units of the diameter; the CSV also has them per sqrt(area).
    let per_root_area = b.fps.diameter / b.area.sqrt();
    let mut out = Vec::new();
    let mut secs = [0.0; METHODS.len()];
    for (f, feature) in FEATURES.iter().enumerate() {
        for (m, method) in METHODS.iter().enumerate() {
            let t = Instant::now();
            let errors = pair_errors(ds, a, b, f, &params(method, zoomout_flips))?;
            secs[m] += t.elapsed().as_secs_f64();
            out.extend(curves_of(feature, method, errors, per_root_area));
        }
    }
    Ok((out, secs))
}

/// One pair's errors (strict, mirror-tolerant, whether there is a mirror map) as the
/// curves' entries, in units of the diameter and of sqrt(area) (`per_root_area`: the
/// diameter over sqrt(area)).
fn curves_of(
    feature: &'static str,
    method: &'static str,
    (strict, tolerant, has_mirror): (Vec<f64>, Vec<f64>, bool),
    per_root_area: f64,
) -> ClassErrors {
    let mut out = Vec::new();
    for (unit, scale) in [("D", 1.0), ("sqrtA", per_root_area)] {
        let key = |mirror_tolerant| Key {
            feature,
            method,
            unit,
            mirror_tolerant,
        };
        out.push((key(false), strict.iter().map(|e| e * scale).collect()));
        if has_mirror {
            out.push((key(true), tolerant.iter().map(|e| e * scale).collect()));
        }
    }
    out
}

/// The collection rows ([`COLLECTION_METHODS`]): each class's test shapes matched to
/// and from `hubs` of them (a seeded draw; all when fewer) and the test pairs
/// themselves, every pair's candidates from ZoomOut with [`CYCLE_FLIPS`], then the
/// cycle-consistent picks, and the vote on them or on the one-start maps.
fn score_cycle(
    ds: &Dataset,
    shapes: &[TestShape],
    jobs: &[(String, (usize, usize))],
    hubs: usize,
    seed: u64,
) -> Result<Vec<(String, ClassErrors)>, String> {
    use ldf::matching::cycle::{match_collection, vote_maps, CycleParams};
    let f = CYCLE_FEATURE;
    let mut by_class: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (class, (x, y)) in jobs {
        for s in [*x, *y] {
            let list = by_class.entry(class.as_str()).or_default();
            if !list.contains(&s) {
                list.push(s);
            }
        }
    }
    let mut edges: Vec<(usize, usize)> = jobs.iter().map(|(_, p)| *p).collect();
    for list in by_class.values() {
        let mut order = list.clone();
        order.sort();
        shuffle(&mut order, seed);
        for &h in order.iter().take(hubs) {
            for &s in list {
                if s != h {
                    edges.push((s, h));
                    edges.push((h, s));
                }
            }
        }
    }
    edges.sort();
    edges.dedup();
    let params = MatchParams {
        zoomout: Some(ZoomOutParams {
            flips: CYCLE_FLIPS,
            ..ZoomOutParams::default()
        }),
        ..params("spectral+orient", 0)
    };
    let sets: Vec<_> = shapes.iter().map(|s| s.features[f].point_set()).collect();
    println!(
        "cycle consistency: matching {} pairs ({} hubs per class), ZoomOut from {} starts each",
        edges.len(),
        hubs,
        1 << CYCLE_FLIPS
    );
    let b = Bar::new(1000, "cycle consistency: candidate maps");
    let found = match_collection(
        &sets,
        &edges,
        &params,
        &CycleParams::default(),
        &|f: f64| {
            b.set((1000.0 * f) as u64);
            true
        },
    )
    .map_err(err)?;
    b.finish();
    println!(
        "cycle consistency: picks changed per round {:?}",
        found.picks.changed
    );
    // The vote on each pair's unflipped start instead (ZoomOut from one start).
    let first: Vec<Vec<ldf::matching::Match>> = found
        .candidates
        .iter()
        .map(|c| c.results[0].clone())
        .collect();
    let first_voted = vote_maps(&sets, &edges, &first, &CycleParams::default()).map_err(err)?;
    let at: BTreeMap<(usize, usize), usize> =
        edges.iter().enumerate().map(|(i, &p)| (p, i)).collect();
    let mut out = Vec::new();
    for (class, (x, y)) in jobs {
        let p = at[&(*x, *y)];
        let picked = &found.candidates[p].results[found.picks.picks[p]];
        let (a, b) = (&shapes[*x], &shapes[*y]);
        let per_root_area = b.fps.diameter / b.area.sqrt();
        for (method, m) in [
            (VOTE_FIRST_METHOD, &first_voted[p]),
            (CYCLE_METHOD, picked),
            (VOTE_METHOD, &found.maps[p]),
        ] {
            let errors = pair_errors_with(ds, a, b, f, |_, _| Ok(m.clone()))?;
            out.push((
                class.clone(),
                curves_of(FEATURES[f], method, errors, per_root_area),
            ));
        }
    }
    Ok(out)
}

/// The dense rows ([`DENSE_METHOD`]): each test pair mapped densely
/// (`dense_map`, the library's defaults) from each feature of `opts.dense`, one after
/// another (each map runs on every thread), and `opts.dense_vertices` source vertices (0:
/// every one with a ground truth) scored by [`dense::errors`], the code `dense_eval`
/// scores with, over the target's diameter (the FPS estimate the feature-point rows use);
/// into `tally` and, per pair, the rows returned, with the mean of vertices scored. The
/// first pair's map (LDF's, when LDF is among them) is written as `dense_*.ply` and a
/// text file, and drawn into `dense.png`.
fn score_dense(
    ds: &Dataset,
    shapes: &[TestShape],
    jobs: &[(String, (usize, usize))],
    opts: &Options,
    tally: &mut Tally,
) -> Result<(Vec<DensePair>, f64), String> {
    let features: Vec<(usize, &'static str)> = opts
        .dense
        .iter()
        .map(|name| {
            FEATURES
                .iter()
                .position(|f| f == name)
                .map(|f| (f, FEATURES[f]))
                .ok_or_else(|| format!("dense rows: unknown feature {name} (one of {FEATURES:?})"))
        })
        .collect::<Result<_, _>>()?;
    println!(
        "dense maps of {} test pairs seeded by {}: every vertex of the source mapped, {} scored",
        jobs.len(),
        features.iter().map(|f| f.1).collect::<Vec<_>>().join(", "),
        if opts.dense_vertices == 0 {
            "every one".to_string()
        } else {
            format!("{} of them", opts.dense_vertices)
        }
    );
    let params = DenseParams::default();
    let b = Bar::new(jobs.len() as u64, "dense maps");
    let (mut rows, mut scored) = (Vec::new(), 0usize);
    for (p, (class, (x, y))) in jobs.iter().enumerate() {
        let (sa, sb) = (&shapes[*x], &shapes[*y]);
        let (ma, mb) = match (&sa.mesh, &sb.mesh) {
            (Some(ma), Some(mb)) => (ma, mb),
            _ => return Err("dense rows: the test shapes were extracted without meshes".into()),
        };
        let (da, db) = (&ds.shapes[sa.index], &ds.shapes[sb.index]);
        let (mut maps, mut secs) = (Vec::new(), Vec::new());
        for &(f, _) in &features {
            let t = Instant::now();
            let m = dense_map(
                ma,
                &sa.features[f],
                mb,
                &sb.features[f],
                &params,
                &NoProgress,
            )
            .map_err(|e| format!("{} -> {}: {}", da.name, db.name, e.message()))?;
            secs.push(t.elapsed().as_secs_f64());
            maps.push(m.target);
        }
        let (ta, tb) = (da.template.as_deref(), db.template.as_deref());
        let cases = dense::cases(ma, ta, mb, tb, opts.dense_vertices);
        let targets: Vec<&[u32]> = maps.iter().map(Vec::as_slice).collect();
        let errors = dense::errors(mb, &cases, &targets)?;
        let (diameter, root_area) = (sb.fps.diameter, sb.area.sqrt());
        for ((&(_, feature), e), &seconds) in features.iter().zip(errors).zip(&secs) {
            let (within, mean_d, mean_root_area) =
                dense::summary(&e, diameter, root_area, ds.headline);
            for (unit, scale) in [("D", diameter), ("sqrtA", root_area)] {
                let key = Key {
                    feature,
                    method: DENSE_METHOD,
                    unit,
                    mirror_tolerant: false,
                };
                tally.add(key, class, e.iter().map(|x| x / scale).collect());
            }
            rows.push(DensePair {
                a: da.name.clone(),
                b: db.name.clone(),
                feature,
                within,
                mean_d,
                mean_root_area,
                seconds,
            });
        }
        scored += cases.len();
        if p == 0 {
            let k = features.iter().position(|f| f.1 == "LDF").unwrap_or(0);
            let (a, b) = ((da.name.as_str(), ma), (db.name.as_str(), mb));
            dense::write_map(&opts.out, "dense_", a, b, &maps[k])?;
            let truth = dense::cases(ma, ta, mb, tb, 0);
            dense::render_map(&opts.out.join("dense.png"), a, b, &maps[k], Some(&truth))?;
        }
        b.inc();
    }
    b.finish();
    Ok((rows, scored as f64 / jobs.len().max(1) as f64))
}

/// Symmetry by mutual second-best matches (exclusion radius = `r`), scored on every
/// test shape with a symmetry map: a detected pair `(i, j)` is correct when `j` lies
/// within `r` of `i`'s mirror; the ground-truth pairs are half the samples farther than
/// `r` from their own mirror.
fn score_symmetry(
    ds: &Dataset,
    shapes: &[TestShape],
    r: f64,
) -> BTreeMap<&'static str, (f64, f64, usize)> {
    let mut out = BTreeMap::new();
    for (f, feature) in FEATURES.iter().enumerate() {
        let (mut recall, mut precision, mut detected, mut count) = (0.0, 0.0, 0usize, 0usize);
        for s in shapes {
            let Some(map) = ds.symmetry.get(&ds.shapes[s.index].class) else {
                continue;
            };
            if ds.shapes[s.index].template.is_some() {
                continue;
            }
            let fields = s.fps.fields.as_ref().unwrap();
            let d = s.fps.diameter;
            let mirror_of = |i: usize| {
                map.get(s.to_input[s.fps.samples[i] as usize] as usize)
                    .and_then(|&m| s.to_working.get(m as usize).copied())
                    .filter(|&w| w != u32::MAX)
            };
            let truth_pairs = (0..s.fps.samples.len())
                .filter(|&i| {
                    mirror_of(i).is_some_and(|m| fields[i * s.n + m as usize] as f64 / d > r)
                })
                .count() as f64
                / 2.0;
            let Ok(pairs) = symmetric_pairs(&s.features[f].point_set(), r) else {
                continue;
            };
            let correct = pairs
                .iter()
                .filter(|p| {
                    mirror_of(p.source as usize).is_some_and(|m| {
                        fields[p.target as usize * s.n + m as usize] as f64 / d <= r
                    })
                })
                .count() as f64;
            recall += correct / truth_pairs.max(1.0);
            precision += correct / (pairs.len() as f64).max(1.0);
            detected += pairs.len();
            count += 1;
        }
        if count > 0 {
            out.insert(
                *feature,
                (
                    recall / count as f64,
                    precision / count as f64,
                    detected / count,
                ),
            );
        }
    }
    out
}

/// A matched pair for MeshLab: the source coloured by position, the target coloured
/// through the LDF map of the default matching, raw+orient (each vertex takes the colour
/// of the source point matched to its nearest matched sample), and the target coloured
/// by the ground truth for comparison.
fn write_pair(ds: &Dataset, a: &TestShape, b: &TestShape, out: &Path) -> Result<(), String> {
    let ma = Mesh::read(&ds.shapes[a.index].path).map_err(err)?;
    let mb = Mesh::read(&ds.shapes[b.index].path).map_err(err)?;
    let ca = ply::position_colours(ma.positions());
    let matches = match_points(
        &a.features[2].point_set(),
        &b.features[2].point_set(),
        &MatchParams::default(),
    )
    .map_err(err)?;
    let fields = b.fps.fields.as_ref().unwrap();
    let mut best = vec![(f32::INFINITY, [128u8; 3]); b.n];
    for m in &matches {
        let colour = ca[a.fps.samples[m.source as usize] as usize];
        let row = &fields[m.target as usize * b.n..][..b.n];
        for (slot, &d) in best.iter_mut().zip(row) {
            if d < slot.0 {
                *slot = (d, colour);
            }
        }
    }
    let matched: Vec<[u8; 3]> = best.iter().map(|x| x.1).collect();
    let truth: Vec<[u8; 3]> = (0..b.n)
        .map(|w| {
            let input = b.to_input[w] as usize;
            let source_input = match (&ds.shapes[b.index].template, &ds.shapes[a.index].template) {
                (Some(tb), Some(ta)) => tb
                    .iter()
                    .position(|&v| v as usize == input)
                    .map(|k| ta[k] as usize),
                _ => Some(input),
            };
            source_input
                .and_then(|v| a.to_working.get(v).copied())
                .filter(|&x| x != u32::MAX)
                .map_or([128, 128, 128], |x| ca[x as usize])
        })
        .collect();
    let (na, nb) = (&ds.shapes[a.index].name, &ds.shapes[b.index].name);
    ply::write_coloured(
        &out.join(format!("pair_{na}.ply")),
        ma.positions(),
        ma.triangles(),
        &ca,
    )?;
    ply::write_coloured(
        &out.join(format!("pair_{nb}_matched.ply")),
        mb.positions(),
        mb.triangles(),
        &matched,
    )?;
    ply::write_coloured(
        &out.join(format!("pair_{nb}_truth.ply")),
        mb.positions(),
        mb.triangles(),
        &truth,
    )?;
    render::render(
        &out.join("pair.png"),
        &[
            render::Panel::of(&ma, &ca, format!("{na}: coloured by position")),
            render::Panel::of(&mb, &matched, format!("{nb}: through the computed map")),
            render::Panel::of(&mb, &truth, format!("{nb}: through the true map")),
        ],
        render::View::default(),
        480,
    )?;
    Ok(())
}

/// The paper's figure for a row of the report, where it has one.
fn paper(ds: &str, feature: &str, method: &str) -> &'static str {
    match (
        ds.starts_with("tosca"),
        ds.starts_with("scape"),
        feature,
        method,
    ) {
        (true, _, "LDF", "spectral") => "90%",
        (true, _, "SI-HKS", "spectral") => "78.5%",
        (_, true, "LDF", "spectral") => "90%",
        (_, true, "SI-HKS", "spectral") => "20.1%",
        _ => "",
    }
}

/// The headline row in words: its strict and mirror-tolerant share and mean error.
fn headline_text(ds: &Dataset, r: &Report, line: &Headline) -> String {
    let key = |m| Key {
        feature: line.feature,
        method: line.method,
        unit: "D",
        mirror_tolerant: m,
    };
    let h = ds.headline;
    if line.method == DENSE_METHOD {
        return dense_headline_text(ds, r, line);
    }
    let tolerant = if r.tally.errors.contains_key(&key(true)) {
        format!(
            " ({:.1}% mirror-tolerant)",
            100.0 * r.tally.at(&key(true), h)
        )
    } else {
        String::new()
    };
    format!(
        "## The recommended call\n\n{}\n\n**{:.1}%** of the matches lie within {h} D of the true \
         point{tolerant}, mean error {:.3} D, over {} test pairs ({} feature points per \
         shape). The comparison with the baselines and the other methods follows.\n",
        line.calls,
        100.0 * r.tally.at(&key(false), h),
        r.tally.mean_error(&key(false)),
        r.pairs,
        r.samples,
    )
}

/// The mean time per pair of a feature's dense maps (the map alone), or `None` where
/// the feature has no dense rows. (Shares and errors come from the tally, class-averaged
/// as every row of the table; `dense.csv` has them per pair.)
fn dense_seconds(r: &Report, feature: &str) -> Option<f64> {
    let secs: Vec<f64> = r
        .dense
        .iter()
        .filter(|d| d.feature == feature)
        .map(|d| d.seconds)
        .collect();
    (!secs.is_empty()).then(|| secs.iter().sum::<f64>() / secs.len() as f64)
}

/// The headline of a dense row: the share of the source's vertices mapped within the
/// threshold, the mean error, the time per pair, and the seeds' own figure.
fn dense_headline_text(ds: &Dataset, r: &Report, line: &Headline) -> String {
    let key = |method| Key {
        feature: line.feature,
        method,
        unit: "D",
        mirror_tolerant: false,
    };
    let h = ds.headline;
    let seconds = dense_seconds(r, line.feature).unwrap_or(f64::NAN);
    let seeds = if r.tally.errors.contains_key(&key("raw+orient")) {
        format!(
            " The {} feature points that seed it were matched within {h} D for {:.1}% \
             (`ldf_match`, raw+orient, in the comparison below): the map corrects most of \
             the seeds' errors.",
            r.samples,
            100.0 * r.tally.at(&key("raw+orient"), h)
        )
    } else {
        String::new()
    };
    let scored = if r.dense_vertices == 0 {
        format!(
            "every vertex of the source scored, {:.0} per pair",
            r.dense_scored
        )
    } else {
        format!("{:.0} source vertices per pair scored", r.dense_scored)
    };
    format!(
        "## The recommended call\n\n{}\n\n**{:.1}%** of the source's vertices map within {h} D \
         of their true image (strict: the true vertex, not its mirror image; geodesic error \
         over the target's diameter), mean error {:.4} D, {:.2} s per pair for the map \
         (features extracted apart), over {} test pairs ({scored}).{seeds} The comparison \
         with the baselines and the other methods follows.\n",
        line.calls,
        100.0 * r.tally.at(&key(DENSE_METHOD), h),
        r.tally.mean_error(&key(DENSE_METHOD)),
        seconds,
        r.pairs,
    )
}

fn write_outputs(
    ds: &Dataset,
    r: &Report,
    out: &Path,
    headline: Option<&Headline>,
) -> Result<(), String> {
    let io = |e: std::io::Error| format!("{}: {e}", out.display());
    let mut csv =
        String::from("dataset,feature,method,unit,mirror_tolerant,class,threshold,fraction\n");
    for key in r.tally.errors.keys() {
        let (per_class, all) = r.tally.curves(key);
        for (class, c) in per_class
            .iter()
            .chain(std::iter::once((&"mean".to_string(), &all)))
        {
            for (x, y) in thresholds().zip(c) {
                writeln!(
                    csv,
                    "{},{},{},{},{},{},{:.4},{:.6}",
                    ds.name, key.feature, key.method, key.unit, key.mirror_tolerant, class, x, y
                )
                .unwrap();
            }
        }
    }
    std::fs::write(out.join("curves.csv"), csv).map_err(io)?;

    let h = ds.headline;
    let mut md = String::new();
    let what = if r.dense.is_empty() {
        "correspondence at feature points"
    } else {
        "dense maps and correspondence at feature points"
    };
    writeln!(md, "# {}: {what}\n", ds.name).unwrap();
    if let Some(line) = headline {
        writeln!(md, "{}", headline_text(ds, r, line)).unwrap();
        writeln!(md, "## Every feature and method\n").unwrap();
    }
    writeln!(
        md,
        "{} train / {} test shapes, {} test pairs; {} feature points per shape. Fraction of \
         matches with geodesic error <= {h} D (class-averaged); mirror-tolerant: the better \
         of the true vertex and its mirror image.\n",
        r.train_shapes, r.test_shapes, r.pairs, r.samples
    )
    .unwrap();
    // The paper reports SCAPE and TOSCA only: no empty column for other sets.
    let with_paper = ds.name.starts_with("tosca") || ds.name.starts_with("scape");
    if with_paper {
        writeln!(
            md,
            "| feature | method | strict | mirror-tolerant | mean error (D) | paper |"
        )
        .unwrap();
        writeln!(md, "|---|---|---|---|---|---|").unwrap();
    } else {
        writeln!(
            md,
            "| feature | method | strict | mirror-tolerant | mean error (D) |"
        )
        .unwrap();
        writeln!(md, "|---|---|---|---|---|").unwrap();
    }
    for feature in FEATURES {
        for method in METHODS
            .into_iter()
            .chain(COLLECTION_METHODS)
            .chain([DENSE_METHOD])
        {
            let key = |m| Key {
                feature,
                method,
                unit: "D",
                mirror_tolerant: m,
            };
            if !METHODS.contains(&method) && !r.tally.errors.contains_key(&key(false)) {
                continue;
            }
            let tol = if r.tally.errors.contains_key(&key(true)) {
                format!("{:.1}%", 100.0 * r.tally.at(&key(true), h))
            } else {
                "-".into()
            };
            let paper = if with_paper {
                format!(" {} |", paper(&ds.name, feature, method))
            } else {
                String::new()
            };
            writeln!(
                md,
                "| {feature} | {method} | {:.1}% | {tol} | {:.4} |{paper}",
                100.0 * r.tally.at(&key(false), h),
                r.tally.mean_error(&key(false)),
            )
            .unwrap();
        }
    }
    if !r.dense.is_empty() {
        let scored = if r.dense_vertices == 0 {
            format!(
                "every source vertex with a ground truth ({:.0} per pair)",
                r.dense_scored
            )
        } else {
            format!(
                "{:.0} source vertices per pair (a stride over all)",
                r.dense_scored
            )
        };
        let p = DenseParams::default();
        writeln!(
            md,
            "\n## Dense maps\n\nEvery vertex of the source mapped (`ldf::matching::dense::dense_map`, \
             C `ldf_match_dense`, the defaults: seeded by the feature's raw+orient matches, \
             ZoomOut k {} -> {}); {scored} scored by the geodesic error on the target over \
             its diameter, as `dense_eval` scores. Share within {h} D and mean error \
             class-averaged (the `dense` rows above); seconds per pair: the map alone \
             (features extracted apart), one pair at a time on {} threads; per pair in \
             `dense.csv`.\n",
            p.k_start,
            p.k_end,
            rayon::current_num_threads()
        )
        .unwrap();
        writeln!(
            md,
            "| feature | within {h} D | mean error (D) | mean error (sqrt A) | s per pair |"
        )
        .unwrap();
        writeln!(md, "|---|---|---|---|---|").unwrap();
        for feature in FEATURES {
            let Some(seconds) = dense_seconds(r, feature) else {
                continue;
            };
            let key = |unit| Key {
                feature,
                method: DENSE_METHOD,
                unit,
                mirror_tolerant: false,
            };
            writeln!(
                md,
                "| {feature} | {:.1}% | {:.4} | {:.4} | {seconds:.3} |",
                100.0 * r.tally.at(&key("D"), h),
                r.tally.mean_error(&key("D")),
                r.tally.mean_error(&key("sqrtA")),
            )
            .unwrap();
        }
        let mut csv = String::from("a,b,feature,within,mean_d,mean_sqrt_area,seconds\n");
        for d in &r.dense {
            writeln!(
                csv,
                "{},{},{},{:.6},{:.6},{:.6},{:.3}",
                d.a, d.b, d.feature, d.within, d.mean_d, d.mean_root_area, d.seconds
            )
            .unwrap();
        }
        std::fs::write(out.join("dense.csv"), csv).map_err(io)?;
    }
    if !r.symmetry.is_empty() {
        writeln!(
            md,
            "\nSymmetry (mutual second-best, raw; a pair is correct within {h} D of the mirror): \
             correct pairs / ground-truth pairs{}.\n",
            if ds.name.starts_with("scape") {
                " (paper, SCAPE: LDF 33.5%, SI-HKS 27.5%)"
            } else {
                ""
            }
        )
        .unwrap();
        writeln!(
            md,
            "| feature | recall | precision | pairs found per shape |"
        )
        .unwrap();
        writeln!(md, "|---|---|---|---|").unwrap();
        for (f, (rec, prec, n)) in &r.symmetry {
            writeln!(
                md,
                "| {f} | {:.1}% | {:.1}% | {n} |",
                100.0 * rec,
                100.0 * prec
            )
            .unwrap();
        }
    }
    let n = r.times.len().max(1) as f64;
    let mean = |f: fn(&StageTimes) -> f64| r.times.iter().map(f).sum::<f64>() / n;
    writeln!(
        md,
        "\n## Timings ({} threads)\n",
        rayon::current_num_threads()
    )
    .unwrap();
    let training = match &r.model_file {
        Some(p) => format!("Model read from {} (not trained in this run)", p.display()),
        None => format!(
            "Training: {:.1} s on {} shapes",
            r.train_seconds, r.train_shapes
        ),
    };
    writeln!(
        md,
        "{training}. Extraction per test shape (mean, s): geodesics \
         (FPS, distance fields, diameter) {:.3}, spectrum {:.3}, descriptors {:.3}, \
         LGA-BoF {:.3}, network {:.3}; total {:.3} (reading the file {:.3} more). \
         Matching, all pairs and features (s): {}. Whole run: {:.1} s.",
        mean(|t| t.geodesics),
        mean(|t| t.spectrum),
        mean(|t| t.descriptors),
        mean(|t| t.lgabof),
        mean(|t| t.network),
        mean(|t| t.extraction()),
        mean(|t| t.read),
        r.match_seconds
            .iter()
            .map(|(m, s)| format!("{m} {s:.1}"))
            .collect::<Vec<_>>()
            .join(", "),
        r.total_seconds
    )
    .unwrap();
    std::fs::write(out.join("report.md"), &md).map_err(io)?;
    print!("{md}");

    for (tolerant, suffix) in [(false, "strict"), (true, "mirror")] {
        // One panel per feature: the methods of that feature, the refined ones dark and
        // wide, the unrefined light, so the best row of each feature stands out.
        let hues = [
            (214.0, 39.0, 40.0),
            (31.0, 119.0, 180.0),
            (44.0, 160.0, 44.0),
            (148.0, 103.0, 189.0),
            (140.0, 86.0, 75.0),
            (0.0, 0.0, 0.0),
        ];
        let mut panels = Vec::new();
        for feature in FEATURES {
            let mut series = Vec::new();
            let methods = METHODS
                .into_iter()
                .chain(COLLECTION_METHODS)
                .chain([DENSE_METHOD]);
            for (m, method) in methods.enumerate() {
                let key = Key {
                    feature,
                    method,
                    unit: "D",
                    mirror_tolerant: tolerant,
                };
                if !r.tally.errors.contains_key(&key) {
                    continue;
                }
                // The dense map in a colour of its own, the widest.
                let dense = method == DENSE_METHOD;
                let hue = if dense {
                    (230.0, 85.0, 13.0)
                } else {
                    hues[m % hues.len()]
                };
                let strong = dense || method.contains("orient");
                let light = if strong { 0.0 } else { 0.45 };
                let mix = |c: f64| (c + (255.0 - c) * light) as u8;
                let (_, all) = r.tally.curves(&key);
                series.push(plot::Series {
                    label: format!("{method}: {:.1}% at {h} D", 100.0 * r.tally.at(&key, h)),
                    points: thresholds().zip(all).collect(),
                    colour: (mix(hue.0), mix(hue.1), mix(hue.2)),
                    width: if dense {
                        4
                    } else if strong {
                        3
                    } else {
                        1
                    },
                });
            }
            if !series.is_empty() {
                panels.push(plot::CurvePanel {
                    title: feature.to_string(),
                    series,
                });
            }
        }
        if panels.is_empty() {
            continue;
        }
        let title = format!(
            "{}: {} ({} test pairs)",
            ds.name,
            if tolerant {
                "mirror-tolerant"
            } else {
                "strict"
            },
            r.pairs
        );
        plot::curves(
            &out.join(format!("curves_{suffix}.png")),
            &title,
            "geodesic error / diameter",
            X_MAX,
            h,
            &panels,
        )?;
    }
    println!(
        "wrote {}/{{report.md, curves.csv, curves_*.png, pair.png, pair_*.ply{}}}",
        out.display(),
        if r.dense.is_empty() {
            ""
        } else {
            ", dense.csv, dense.png, dense_*.ply, dense_*.txt"
        }
    );
    Ok(())
}

/// The ground-truth map between the feature points: each point of `a` to the point of
/// `b` nearest (geodesically) to its true image; points without a truth are left out.
/// Only for studies: it shows what a perfect matcher over these points would return.
pub fn oracle_matches(ds: &Dataset, a: &TestShape, b: &TestShape) -> Vec<Match> {
    let fields = b.fps.fields.as_ref().expect("sampling with fields");
    let k = b.fps.samples.len();
    (0..a.fps.samples.len())
        .filter_map(|i| {
            let (t, _) = truth(ds, a, b, i);
            let t = t? as usize;
            let target =
                (0..k).min_by(|&x, &y| fields[x * b.n + t].total_cmp(&fields[y * b.n + t]))?;
            Some(Match {
                source: i as u32,
                target: target as u32,
                confidence: 1.0,
            })
        })
        .collect()
}

impl TestShape {
    /// Feature `f`'s (as [`FEATURES`]) point set.
    pub fn point_set(&self, f: usize) -> ldf::matching::PointSet<'_> {
        self.features[f].point_set()
    }

    /// The spectrum's eigenvalues (features extracted with the basis).
    pub fn eigenvalues(&self) -> &[f64] {
        &self.features[2]
            .basis
            .as_ref()
            .expect("features extracted with the basis")
            .spectrum
            .eigenvalues
    }
}

fn basis(s: &TestShape) -> ldf::matching::zoomout::Basis<'_> {
    s.features[2]
        .basis
        .as_ref()
        .expect("features extracted with the basis")
        .basis()
}

/// The least-squares functional map of size `k` of `seeds` (feature point matches).
pub fn seed_map(
    a: &TestShape,
    b: &TestShape,
    seeds: &[Match],
    k: usize,
) -> ldf::Result<ldf::matching::zoomout::FunctionalMap> {
    let pairs: Vec<(u32, u32)> = seeds
        .iter()
        .map(|m| {
            (
                a.fps.samples[m.source as usize],
                b.fps.samples[m.target as usize],
            )
        })
        .collect();
    ldf::matching::zoomout::FunctionalMap::fit_seeds(&basis(a), &basis(b), &pairs, k)
}

/// ZoomOut from `start`, as matches of every feature point of `a` to the feature point
/// of `b` nearest (on `b`) to its image; and the final map.
pub fn zoomout_matches_from(
    a: &TestShape,
    b: &TestShape,
    start: &ldf::matching::zoomout::FunctionalMap,
    params: &ldf::matching::zoomout::ZoomOutParams,
) -> ldf::Result<(Vec<Match>, ldf::matching::zoomout::FunctionalMap)> {
    let (ba, bb) = (basis(a), basis(b));
    let map = ldf::matching::zoomout::zoomout_from(&ba, &bb, start, params)?;
    let matches = map
        .map_points_to(&ba, &bb, &a.fps.samples, &b.fps.samples)?
        .into_iter()
        .enumerate()
        .map(|(i, t)| Match {
            source: i as u32,
            target: t,
            confidence: 1.0,
        })
        .collect();
    Ok((matches, map))
}

/// The mean squared feature distance (feature `f`, as [`FEATURES`]) between the matched
/// points of `matches`.
pub fn feature_energy(a: &TestShape, b: &TestShape, matches: &[Match], f: usize) -> f64 {
    let (fa, fb) = (&a.features[f], &b.features[f]);
    let dim = fa.dim;
    matches
        .iter()
        .map(|m| {
            let (r, t) = (m.source as usize, m.target as usize);
            fa.data[r * dim..(r + 1) * dim]
                .iter()
                .zip(&fb.data[t * dim..(t + 1) * dim])
                .map(|(p, q)| ((p - q) as f64).powi(2))
                .sum::<f64>()
        })
        .sum::<f64>()
        / matches.len().max(1) as f64
}
