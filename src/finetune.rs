//! Where fine-tuning's correspondences come from, and the rounds of the self-supervised
//! mode: the model-level half of fine-tuning (the encoder, its loss and optimizer are
//! [`crate::dbn::encoder`] and [`crate::dbn::metric`]).
//!
//! * **Supervised**: the caller gives, per training mesh, a template index per input
//!   vertex (`u32::MAX`: none), and optionally a template group per mesh (meshes of
//!   different groups are never paired). A feature point of mesh `a` with template
//!   index `t` corresponds, on mesh `b` of the same group, to the feature point whose
//!   geodesic Voronoi cell holds a vertex of index `t` (the nearest such vertex's owner).
//! * **Self-supervised**: no ground truth. The training shapes of a group are matched
//!   pairwise by the library's own matcher (raw matches refined by the orientation test,
//!   [`crate::matching::orient`]) with the current features, and only matches that
//!   (1) the reverse map sends back within [`SelfParams::cycle_tolerance`] of where they
//!   started and (2) are among the most confident [`SelfParams::keep`] of the rest are
//!   used as correspondences; then fine-tune, match again, for `rounds` rounds.
//!   A turned or mirrored map is what the guard is for: the orientation test re-matches
//!   every point against the mirror, and a map that is wrong on a part rarely survives
//!   the round trip through the reverse map, so few of its matches enter training.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::dbn::encoder::Encoder;
use crate::dbn::metric::{tune, TunePair, TuneParams, TuneShape, TuneTrace};
use crate::error::{Error, Result};
use crate::extract::PointGeometry;
use crate::matching::{match_points, MatchParams, PointSet};
use crate::progress::{Progress, Span, Tracker};

/// How a model's network is trained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrainingMode {
    /// The paper's: the greedy RBM stack alone (the default).
    Unsupervised,
    /// The stack, then fine-tuned on the caller's correspondences.
    Supervised,
    /// The stack, then fine-tuned on the library's own confident maps among the
    /// training shapes.
    SelfSupervised,
}

impl TrainingMode {
    /// The mode's name in model files and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            TrainingMode::Unsupervised => "unsupervised",
            TrainingMode::Supervised => "supervised",
            TrainingMode::SelfSupervised => "self",
        }
    }

    /// The mode of a [`TrainingMode::name`]; `None` for an unknown name.
    pub fn from_name(s: &str) -> Option<TrainingMode> {
        [
            TrainingMode::Unsupervised,
            TrainingMode::Supervised,
            TrainingMode::SelfSupervised,
        ]
        .into_iter()
        .find(|m| m.name() == s)
    }
}

/// The self-supervised mode's rounds.
#[derive(Clone, Debug, PartialEq)]
pub struct SelfParams {
    /// Rounds of matching then fine-tuning, >= 1. Default 2.
    pub rounds: usize,
    /// Share of the round-trip-consistent matches kept, the most confident, in (0, 1].
    /// Default 0.5.
    pub keep: f64,
    /// A match `i -> j` is round-trip consistent when the reverse map sends `j` within
    /// this many geodesic diameters of `i`, > 0. Default 0.05.
    pub cycle_tolerance: f64,
    /// Each shape is matched to at most this many others of its group (a seeded draw),
    /// >= 1. Default 8.
    pub partners: usize,
}

impl Default for SelfParams {
    fn default() -> Self {
        SelfParams {
            rounds: 2,
            keep: 0.5,
            cycle_tolerance: 0.05,
            partners: 8,
        }
    }
}

/// The fine-tuning part of [`crate::model::ModelParams`].
#[derive(Clone, Debug, PartialEq)]
pub struct TuningParams {
    /// Unsupervised (the stack alone), supervised or self-supervised fine-tuning.
    pub mode: TrainingMode,
    /// The fine-tuning steps themselves (both fine-tuned modes).
    pub tune: TuneParams,
    /// The rounds of matching and tuning of the self-supervised mode.
    pub self_supervised: SelfParams,
}

impl Default for TuningParams {
    fn default() -> Self {
        TuningParams {
            mode: TrainingMode::Unsupervised,
            tune: TuneParams::default(),
            self_supervised: SelfParams::default(),
        }
    }
}

/// The most rounds of the self-supervised mode.
pub const MAX_SELF_ROUNDS: usize = 16;

impl TuningParams {
    /// Refuses out-of-range parameters with an invalid-argument error that names them.
    pub fn validate(&self) -> Result<()> {
        if self.mode == TrainingMode::Unsupervised {
            return Ok(());
        }
        self.tune.validate()?;
        let s = &self.self_supervised;
        let bad = |m: String| Err(Error::InvalidArgument(m));
        if s.rounds == 0 || s.rounds > MAX_SELF_ROUNDS {
            return bad(format!(
                "self-supervised rounds is {}: use 1 to {MAX_SELF_ROUNDS}",
                s.rounds
            ));
        }
        if !(s.keep > 0.0 && s.keep <= 1.0) {
            return bad(format!("self-supervised keep is {}: use (0, 1]", s.keep));
        }
        if !(s.cycle_tolerance.is_finite() && s.cycle_tolerance > 0.0) {
            return bad(format!(
                "self-supervised cycle_tolerance is {}: use a finite value > 0",
                s.cycle_tolerance
            ));
        }
        if s.partners == 0 {
            return bad("self-supervised partners is 0: use at least 1".into());
        }
        Ok(())
    }
}

/// The ground truth a caller gives for supervised training: per mesh, a template index
/// per input vertex (`u32::MAX` where none; `None`: the mesh has none), and per mesh a
/// template group (empty: all one group). Meshes of different groups are never paired.
#[derive(Clone, Debug, Default)]
pub struct Supervision<'a> {
    /// Per training mesh, each vertex's corresponding vertex on the group's template
    /// (`None`: unknown; the mesh then takes no part in supervised pairs).
    pub correspondences: Vec<Option<&'a [u32]>>,
    /// Per training mesh, its template group (empty: all one group).
    pub groups: Vec<u32>,
}

/// One training shape's points as the tuning stages keep them.
pub(crate) struct ShapePoints {
    /// `k x cols` LGA-BoFs.
    pub bags: Vec<f32>,
    /// The points' geometry (distances, diameter, positions, normals).
    pub geometry: PointGeometry,
    /// Per feature point, its template index (supervised; `u32::MAX`: none).
    pub template_of_point: Vec<u32>,
    /// Template index -> the feature point nearest to a vertex of that index.
    pub point_of_template: HashMap<u32, u32>,
}

impl ShapePoints {
    fn tune_shape(&self) -> TuneShape<'_> {
        TuneShape {
            rows: &self.bags,
            distances: &self.geometry.distances,
            diameter: self.geometry.diameter,
        }
    }
}

/// Checks a supervision against the meshes' input vertex counts; returns each mesh's
/// group.
pub(crate) fn check_supervision(
    s: &Supervision,
    input_vertices: &[usize],
    mode: TrainingMode,
) -> Result<Vec<u32>> {
    let n = input_vertices.len();
    let bad = |m: String| Err(Error::InvalidArgument(m));
    if !s.groups.is_empty() && s.groups.len() != n {
        return bad(format!("{} template groups for {n} meshes", s.groups.len()));
    }
    let groups = if s.groups.is_empty() {
        vec![0; n]
    } else {
        s.groups.clone()
    };
    match mode {
        TrainingMode::Supervised => {
            if s.correspondences.len() != n {
                return bad(format!(
                    "supervised training needs a correspondence entry per mesh: {} for {n} \
                     meshes",
                    s.correspondences.len()
                ));
            }
            let mut with = 0;
            for (i, (c, &nv)) in s.correspondences.iter().zip(input_vertices).enumerate() {
                let Some(c) = c else { continue };
                if c.len() != nv {
                    return bad(format!(
                        "mesh {i}: {} correspondence entries for {nv} input vertices",
                        c.len()
                    ));
                }
                if c.iter().any(|&t| t != u32::MAX) {
                    with += 1;
                }
            }
            if with < 2 {
                return bad(format!(
                    "supervised training needs at least two meshes with a correspondence \
                     ({with} have one)"
                ));
            }
        }
        _ => {
            if s.correspondences.iter().any(Option::is_some) {
                return bad(format!(
                    "correspondences were given but the training mode is '{}': use \
                     'supervised'",
                    mode.name()
                ));
            }
        }
    }
    Ok(groups)
}

/// The template indices of a mesh's feature points and, per template index, the
/// feature point whose Voronoi cell holds the index's vertex nearest to its sample.
pub(crate) fn templates_of(
    correspondence: Option<&[u32]>,
    to_input: &[u32],
    points: &[u32],
    owner: &[u32],
    min_distance: &[f64],
) -> (Vec<u32>, HashMap<u32, u32>) {
    let Some(c) = correspondence else {
        return (vec![u32::MAX; points.len()], HashMap::new());
    };
    let template_of_point = points
        .iter()
        .map(|&w| c[to_input[w as usize] as usize])
        .collect();
    let mut best: HashMap<u32, (f64, u32)> = HashMap::new();
    for (w, &input) in to_input.iter().enumerate() {
        let t = c[input as usize];
        if t == u32::MAX {
            continue;
        }
        let d = min_distance[w];
        let e = best.entry(t).or_insert((f64::INFINITY, u32::MAX));
        // Ties to the lower vertex: the scan is in vertex order.
        if d < e.0 {
            *e = (d, owner[w]);
        }
    }
    let point_of_template = best.into_iter().map(|(t, (_, p))| (t, p)).collect();
    (template_of_point, point_of_template)
}

/// Every ordered pair of distinct shapes of one group, with the supervised targets.
fn supervised_pairs(shapes: &[ShapePoints], groups: &[u32]) -> Vec<TunePair> {
    let mut pairs = Vec::new();
    for a in 0..shapes.len() {
        for b in 0..shapes.len() {
            if a == b || groups[a] != groups[b] || shapes[b].point_of_template.is_empty() {
                continue;
            }
            let target: Vec<u32> = shapes[a]
                .template_of_point
                .iter()
                .map(|t| {
                    shapes[b]
                        .point_of_template
                        .get(t)
                        .copied()
                        .unwrap_or(u32::MAX)
                })
                .collect();
            if target.iter().any(|&t| t != u32::MAX) {
                pairs.push(TunePair { a, b, target });
            }
        }
    }
    pairs
}

/// Each shape's partners for the self-supervised matching: up to `partners` others of
/// its group, a seeded draw.
fn partner_pairs(groups: &[u32], partners: usize, seed: u64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for a in 0..groups.len() {
        let mut others: Vec<usize> = (0..groups.len())
            .filter(|&b| b != a && groups[b] == groups[a])
            .collect();
        crate::dbn::rng::Stream::new(seed, &[7, a as u64]).shuffle(&mut others);
        others.truncate(partners);
        others.sort_unstable();
        pairs.extend(others.into_iter().map(|b| (a, b)));
    }
    pairs
}

/// The confident, round-trip-consistent matches of `a -> b` as targets.
fn trusted_targets(
    forward: &[crate::matching::Match],
    backward: &[crate::matching::Match],
    a: &ShapePoints,
    ka: usize,
    params: &SelfParams,
) -> Vec<u32> {
    let mut back = vec![u32::MAX; a.geometry.positions.len().max(ka)];
    let mut back_of = HashMap::new();
    for m in backward {
        back_of.insert(m.source, m.target);
    }
    let tol = params.cycle_tolerance * a.geometry.diameter;
    let mut kept: Vec<(f64, u32, u32)> = forward
        .iter()
        .filter(|m| {
            back_of
                .get(&m.target)
                .is_some_and(|&r| a.geometry.distances[m.source as usize * ka + r as usize] <= tol)
        })
        .map(|m| (m.confidence, m.source, m.target))
        .collect();
    // Most confident first; ties by point, so the choice is deterministic.
    kept.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    let n = ((kept.len() as f64) * params.keep).ceil() as usize;
    for &(_, s, t) in &kept[..n.min(kept.len())] {
        back[s as usize] = t;
    }
    back.truncate(ka);
    back
}

fn point_set<'a>(s: &'a ShapePoints, features: &'a [f32], dim: usize) -> PointSet<'a> {
    PointSet {
        features,
        dim,
        distances: &s.geometry.distances,
        diameter: s.geometry.diameter,
        positions: &s.geometry.positions,
        normals: &s.geometry.normals,
        surface: None,
    }
}

/// What [`fine_tune`] made.
pub(crate) struct Tuned {
    /// The fine-tuned encoder.
    pub encoder: Encoder,
    /// Rounds of fine-tuning run.
    pub rounds: usize,
    /// Ordered pairs with at least one correspondence (the last round's).
    pub pairs: usize,
    /// The last round's loss trace.
    pub trace: TuneTrace,
}

fn usable(pairs: &[TunePair]) -> usize {
    pairs
        .iter()
        .filter(|p| p.target.iter().any(|&t| t != u32::MAX))
        .count()
}

/// Fine-tunes `encoder` in `params.mode` on the shapes.
pub(crate) fn fine_tune(
    encoder: Encoder,
    shapes: &[ShapePoints],
    groups: &[u32],
    params: &TuningParams,
    progress: &dyn Progress,
) -> Result<Tuned> {
    let tracker = Tracker::new(progress);
    let tune_shapes: Vec<TuneShape> = shapes.iter().map(ShapePoints::tune_shape).collect();
    match params.mode {
        TrainingMode::Unsupervised => Ok(Tuned {
            encoder,
            rounds: 0,
            pairs: 0,
            trace: TuneTrace::default(),
        }),
        TrainingMode::Supervised => {
            let pairs = supervised_pairs(shapes, groups);
            if pairs.is_empty() {
                return Err(Error::InvalidArgument(
                    "no two meshes of one template group share a template index: nothing \
                     to fine-tune on"
                        .into(),
                ));
            }
            let (e, trace) = tune(&encoder, &tune_shapes, &pairs, &params.tune, progress)?;
            Ok(Tuned {
                encoder: e,
                rounds: 1,
                pairs: usable(&pairs),
                trace,
            })
        }
        TrainingMode::SelfSupervised => {
            let sp = &params.self_supervised;
            let links = partner_pairs(groups, sp.partners, params.tune.seed);
            if links.is_empty() {
                return Err(Error::InvalidArgument(
                    "self-supervised training needs at least two meshes in one group".into(),
                ));
            }
            let rounds = sp.rounds;
            let mut enc = encoder;
            let mut trace = TuneTrace::default();
            let mut used = 0;
            let match_params = MatchParams::default();
            for round in 0..rounds {
                let share = 1.0 / rounds as f64;
                let base = round as f64 * share;
                // The first round matches with the pretrained stack's own output (a
                // fresh head would only project it at random).
                let current = if round == 0 && params.tune.head > 0 {
                    let stack = enc.layers[..enc.layers.len() - 1].to_vec();
                    Encoder::new(stack, false)?
                } else {
                    enc.clone()
                };
                let features: Vec<Vec<f32>> = shapes
                    .iter()
                    .map(|s| {
                        let k = s.bags.len() / current.input_dim();
                        let mut out = vec![0.0; k * current.output_dim()];
                        current.forward_into(&s.bags, &mut out);
                        out
                    })
                    .collect();
                let dim = current.output_dim();
                // Both directions of each link, so the round trip can be checked.
                let mut wanted: Vec<(usize, usize)> = links.clone();
                wanted.extend(links.iter().map(|&(a, b)| (b, a)));
                wanted.sort_unstable();
                wanted.dedup();
                let maps: Vec<Vec<crate::matching::Match>> = wanted
                    .par_iter()
                    .map(|&(a, b)| {
                        match_points(
                            &point_set(&shapes[a], &features[a], dim),
                            &point_set(&shapes[b], &features[b], dim),
                            &match_params,
                        )
                    })
                    .collect::<Result<_>>()?;
                tracker.check("self-supervised fine-tuning")?;
                let index: HashMap<(usize, usize), usize> =
                    wanted.iter().enumerate().map(|(i, &p)| (p, i)).collect();
                let pairs: Vec<TunePair> = links
                    .iter()
                    .map(|&(a, b)| {
                        let ka = shapes[a].bags.len() / enc.input_dim();
                        TunePair {
                            a,
                            b,
                            target: trusted_targets(
                                &maps[index[&(a, b)]],
                                &maps[index[&(b, a)]],
                                &shapes[a],
                                ka,
                                sp,
                            ),
                        }
                    })
                    .collect();
                tracker.report(base + 0.1 * share);
                let span = Span::new(&tracker, base + 0.1 * share, 0.9 * share);
                // The steps are a budget for all rounds together.
                let steps =
                    params.tune.steps / rounds + usize::from(round < params.tune.steps % rounds);
                let tuned = TuneParams {
                    seed: params.tune.seed.wrapping_add(round as u64),
                    steps: steps.max(1),
                    ..params.tune.clone()
                };
                used = usable(&pairs);
                let (e, t) = tune(&enc, &tune_shapes, &pairs, &tuned, &span)?;
                enc = e;
                trace = t;
            }
            Ok(Tuned {
                encoder: enc,
                rounds,
                pairs: used,
                trace,
            })
        }
    }
}
