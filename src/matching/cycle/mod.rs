//! Picking among each pair's candidate maps by cycle consistency over a collection of
//! shapes: the map `x -> y` should agree with the maps composed through every other
//! shape `c` of the collection, `x -> c -> y`.
//!
//! # Why
//!
//! ZoomOut from several starts ([`super::zoomout::refine_candidates`]) finds the right
//! map among its candidates in most SCAPE pairs, but a pair's own evidence cannot
//! always tell it from a *turned* one (front taken for back and left for right: it
//! keeps the surface's orientation and nearly every geodesic distance). Other shapes
//! can: when most maps of the collection are right, the compositions through them
//! mostly give the right map, and a turned candidate disagrees with every one of them.
//! Then a pointwise vote ([`vote_maps`], one round by default) corrects what the
//! picked map still gets wrong on a part (a limb taken for its mirror, errors just
//! above the tolerance): each point takes, among its direct image and its images
//! through the other shapes, the one most of them agree with.
//! SCAPE, LDF, spectral + orientation matches, ZoomOut from 8 starts
//! (`examples/evaluate --cycle 8`: the 100 test pairs and each of the 36 test shapes
//! to and from 8 hubs, 562 maps): 89.0% of the matches within 0.08 D with the picks,
//! **92.9%** after the vote, against 79.3% from one start (a first version of the
//! picks, which updated every pair at once from the previous round's picks, gave 88.6%
//! there with 27 picks still flipping after 8 rounds). On 40 pairs of 12 shapes with
//! every ordered pair computed (`match_study --cycle-study 3`, LDF raw + orientation):
//! picks 95.0% against 89.5% for the pairs' own picks and 77.7% for one start (96.8%
//! for the best candidate of each), settled in 3 rounds; after the vote 99.7% (99.7,
//! 99.6% after 2, 3 rounds of it).
//!
//! # What it cannot do
//!
//! It corrects the maps of a shape only against the others: if every map into and out
//! of one shape is turned, the compositions agree with them, and they stay; and the
//! rounds start from the pairs' own picks, so where those are wrong as often as right
//! the cycles can settle on wrong maps. On TOSCA (`evaluate --cycle 8`) it gives 83.0%
//! within 0.125 D against 92.4% from one start, gaining on some classes (victoria 71 ->
//! 97%) and losing on others (michael 95 -> 54%); started from the one-start results
//! (`match_study --cycle-study`, every ordered pair) it falls from 92.1% to 77.2%:
//! among poses that far from isometric, wrong candidates agree with each other more
//! than the right ones do. It is for near-isometric collections; on the others,
//! match from one start and let the vote alone correct the maps ([`match_collection`]
//! without several starts: TOSCA 92.4% -> 93.2% within 0.125 D, with the picks and the
//! vote 83.4%; FAUST, across people, 76.4% -> 84.3% within 0.08 D, with the picks and
//! the vote 54.6%).
//! The vote needs at least two shapes between `x` and `y` (three images). It needs
//! the candidates of the pairs that close cycles (`x -> c` and `c -> y` for the pair
//! `x -> y`); the caller decides which pairs to compute (every ordered pair, or each
//! shape to and from a few hub shapes).
//!
//! # The rule
//!
//! The pairs' maps close triangles `x -> c -> y` (the maps `x -> y`, `x -> c`, `c -> y`
//! all given); a triangle scores how many points of `x` the direct map and the composed
//! one send within `tolerance` of each other (units of `y`'s geodesic diameter). Pairs
//! are visited in turn, each taking the eligible candidate that maximizes the summed
//! score of every triangle it is in (in any of the three places; its current pick on
//! ties), with the others' current picks. A change raises the total score of all
//! triangles, so the rounds end: when a round changes nothing (or after `rounds`).
//! (Updating all pairs at once, from the previous round's picks, does not settle: on
//! SCAPE 27 of 562 picks still flipped back and forth after 8 rounds.) Then the vote,
//! through the same triangles: a point of `x` has the image of the direct map and one
//! per triangle, `second(first(p))`; with at least three, it takes the one within
//! `tolerance` of the most others (the direct one counting twice, [`DIRECT_VOTES`], and
//! winning ties). Every pair votes at once from the previous round's maps.
//! Deterministic, the same whatever the thread count.

use std::collections::HashMap;

use rayon::prelude::*;

use super::zoomout::{refine_candidates, Candidates};
use super::{match_points, Match, MatchParams, PointSet};
use crate::error::{Error, Result};
use crate::progress::{Progress, Tracker};

/// The parameters of [`consistent_picks`].
#[derive(Clone, Debug, PartialEq)]
pub struct CycleParams {
    /// Two images agree within this geodesic distance, in units of the target shape's
    /// diameter. Default 0.08 (SCAPE's headline threshold).
    pub tolerance: f64,
    /// At most this many rounds (each visits every pair once). Default 8.
    pub rounds: usize,
    /// Rounds of [`vote_maps`] ([`match_collection`]: after the picks; 0: none, the
    /// picked candidates as they are). Default 1; at most [`MAX_VOTE_ROUNDS`].
    pub vote_rounds: usize,
}

/// In [`vote_maps`], the direct image of a point counts as this many images: another
/// image replaces it only when at least this many more compositions agree with it than
/// with the direct one. With 1, three images (two shapes between) let two agreeing
/// compositions overrule every direct image, and compositions of two maps are wrong
/// more often than one map: on the demo's four test tubes (maps 66% right) the vote
/// then fell to 53%; with 2 it leaves them as they are, and on SCAPE (8 shapes
/// between) it corrects more (one start + vote 82.7% -> 85.0%, picks + vote 92.4% ->
/// 92.9%; TOSCA one start + vote 93.7% -> 93.2%, FAUST 82.9% -> 84.3%).
pub const DIRECT_VOTES: usize = 2;

/// The most rounds of [`vote_maps`] [`CycleParams::vote_rounds`] takes (each is cheap,
/// but the votes settle in one or two).
pub const MAX_VOTE_ROUNDS: usize = 16;

impl CycleParams {
    /// `tolerance` a positive number, `rounds` at least 1.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::InvalidArgument(format!(
                "cycle consistency: tolerance {} is not a positive number (units of the \
                 diameter)",
                self.tolerance
            )));
        }
        if self.rounds == 0 {
            return Err(Error::InvalidArgument(
                "cycle consistency: rounds must be at least 1".into(),
            ));
        }
        if self.vote_rounds > MAX_VOTE_ROUNDS {
            return Err(Error::InvalidArgument(format!(
                "cycle consistency: vote_rounds {} is above {MAX_VOTE_ROUNDS}",
                self.vote_rounds
            )));
        }
        Ok(())
    }
}

impl Default for CycleParams {
    fn default() -> Self {
        CycleParams {
            tolerance: 0.08,
            rounds: 8,
            vote_rounds: 1,
        }
    }
}

/// One ordered pair's candidate maps: points of shape `from` to points of shape `to`.
#[derive(Clone, Debug)]
pub struct PairCandidates<'a> {
    pub from: usize,
    pub to: usize,
    /// Per candidate, its matches (each point of `from` at most once).
    pub results: &'a [Vec<Match>],
    /// Per candidate, whether it may be picked.
    pub eligible: &'a [bool],
    /// The pair's own pick, the start of the rounds.
    pub pick: usize,
}

/// What [`consistent_picks`] decided.
#[derive(Clone, Debug, PartialEq)]
pub struct Picks {
    /// Per pair (in the order given), the index of the picked candidate.
    pub picks: Vec<usize>,
    /// Per round run, how many picks it changed (the last is 0 when it settled).
    pub changed: Vec<usize>,
}

/// The maps of a collection's pairs ([`match_collection`]).
#[derive(Clone, Debug)]
pub struct CollectionMaps {
    /// Per pair (in the order given), its map: the picked candidate's matches, after
    /// [`CycleParams::vote_rounds`] rounds of [`vote_maps`].
    pub maps: Vec<Vec<Match>>,
    /// Per pair, ZoomOut's candidates and the pair's own pick (without several
    /// starts: the pair's one map).
    pub candidates: Vec<Candidates>,
    /// The cycle-consistent picks (without several starts: all 0, no rounds).
    pub picks: Picks,
}

/// [`match_collection`] on the shapes' extracted features, after refusing any two of
/// different models or kinds ([`crate::matching::check_same_source`]: every shape
/// against the first, so the whole collection is of one model and kind).
pub fn match_collection_features(
    shapes: &[&crate::extract::Features],
    pairs: &[(usize, usize)],
    params: &MatchParams,
    cycle: &CycleParams,
    progress: &dyn Progress,
) -> Result<CollectionMaps> {
    check_collection(shapes)?;
    let sets: Vec<PointSet> = shapes.iter().map(|f| f.point_set()).collect();
    match_collection(&sets, pairs, params, cycle, progress)
}

/// Every shape's features of the first's model and kind.
pub(crate) fn check_collection(shapes: &[&crate::extract::Features]) -> Result<()> {
    if let Some((first, rest)) = shapes.split_first() {
        for (i, s) in rest.iter().enumerate() {
            crate::matching::check_same_source(first, s).map_err(|e| {
                Error::InvalidArgument(format!("shapes 0 and {}: {}", i + 1, e.message()))
            })?;
        }
    }
    Ok(())
}

/// Matches every ordered pair of `pairs` (indices into `shapes`) by `params`, then,
/// with ZoomOut from several starts (`params.zoomout` with `flips >= 1`), keeps all of
/// its candidates and picks each pair's map by [`consistent_picks`]; otherwise each
/// pair has its one map (the picks are then trivial). Then [`CycleParams::vote_rounds`]
/// rounds of [`vote_maps`]. `pairs` should close triangles (`x -> c`, `c -> y` beside
/// `x -> y`): every ordered pair of a few shapes, or each shape to and from a few hub
/// shapes; a pair in no triangle keeps its own map. In parallel over pairs; the same
/// result whatever the thread count. `progress` hears the share of pairs matched (the
/// picks and votes take a moment after), and may cancel.
pub fn match_collection(
    shapes: &[PointSet],
    pairs: &[(usize, usize)],
    params: &MatchParams,
    cycle: &CycleParams,
    progress: &dyn Progress,
) -> Result<CollectionMaps> {
    cycle.validate()?;
    let zoom = params.zoomout.clone().filter(|z| z.flips > 0);
    // consistent_picks' and vote_maps' own checks, before the costly part.
    pair_index(shapes.len(), pairs)?;
    if cycle.vote_rounds > 0 {
        for (i, s) in shapes.iter().enumerate() {
            s.validate(&format!("shape {i}"), true)?;
        }
    }
    let before = MatchParams {
        zoomout: if zoom.is_some() {
            None
        } else {
            params.zoomout.clone()
        },
        ..params.clone()
    };
    let tracker = Tracker::new(progress);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let candidates: Vec<Candidates> = pairs
        .par_iter()
        .map(|&(x, y)| {
            tracker.check("cycle-consistent matching")?;
            let (a, b) = (&shapes[x], &shapes[y]);
            let m = match_points(a, b, &before)?;
            let c = match &zoom {
                Some(z) => refine_candidates(a, b, &m, z)?,
                None => Candidates::single(m),
            };
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            tracker.report(n as f64 / pairs.len() as f64);
            Ok(c)
        })
        .collect::<Result<_>>()?;
    let given: Vec<PairCandidates> = pairs
        .iter()
        .zip(&candidates)
        .map(|(&(from, to), c)| PairCandidates {
            from,
            to,
            results: &c.results,
            eligible: &c.eligible,
            pick: c.pick,
        })
        .collect();
    let picks = if zoom.is_some() {
        consistent_picks(shapes, &given, cycle)?
    } else {
        Picks {
            picks: vec![0; pairs.len()],
            changed: Vec::new(),
        }
    };
    let picked: Vec<Vec<Match>> = candidates
        .iter()
        .zip(&picks.picks)
        .map(|(c, &k)| c.results[k].clone())
        .collect();
    let maps = match cycle.vote_rounds {
        0 => picked,
        _ => vote_maps(shapes, pairs, &picked, cycle)?,
    };
    Ok(CollectionMaps {
        maps,
        candidates,
        picks,
    })
}

/// Each ordered pair's position in `pairs`, once every pair is checked: shapes in
/// `0..shapes`, not a shape to itself, not given twice.
fn pair_index(shapes: usize, pairs: &[(usize, usize)]) -> Result<HashMap<(usize, usize), usize>> {
    let mut index = HashMap::with_capacity(pairs.len());
    for (p, &(x, y)) in pairs.iter().enumerate() {
        let what = format!("pair {p} ({x} -> {y})");
        if x >= shapes || y >= shapes {
            return Err(Error::InvalidArgument(format!(
                "{what}: shape index out of range ({shapes} shapes)"
            )));
        }
        if x == y {
            return Err(Error::InvalidArgument(format!("{what}: a shape to itself")));
        }
        if index.insert((x, y), p).is_some() {
            return Err(Error::InvalidArgument(format!("{what}: given twice")));
        }
    }
    Ok(index)
}

/// The image of every point of a map's first shape (`u32::MAX`: none), once the
/// matches are checked against the shapes' point counts `na` and `nb`.
fn images_of(matches: &[Match], na: usize, nb: usize, what: &str) -> Result<Vec<u32>> {
    let mut img = vec![u32::MAX; na];
    for m in matches {
        let (s, t) = (m.source as usize, m.target as usize);
        if s >= na || t >= nb {
            return Err(Error::InvalidArgument(format!(
                "{what}: match {s} -> {t} out of range ({na} and {nb} points)"
            )));
        }
        if img[s] != u32::MAX {
            return Err(Error::InvalidArgument(format!(
                "{what}: point {s} matched twice"
            )));
        }
        img[s] = m.target;
    }
    Ok(img)
}

/// Every triangle `x -> c -> y` whose three maps are among `pairs`, as their positions
/// `[direct x -> y, first x -> c, second c -> y]`, in the order of the direct pairs
/// and then of `c`.
fn triangles_of(
    shapes: usize,
    pairs: &[(usize, usize)],
    index: &HashMap<(usize, usize), usize>,
) -> Vec<[usize; 3]> {
    let mut triangles = Vec::new();
    for (d, &(x, y)) in pairs.iter().enumerate() {
        for c in 0..shapes {
            if let (Some(&f), Some(&s)) = (index.get(&(x, c)), index.get(&(c, y))) {
                triangles.push([d, f, s]);
            }
        }
    }
    triangles
}

/// Picks each pair's candidate by cycle consistency (see the module docs). `shapes`
/// give each shape's point distances and diameter; `pairs` name shapes by index into
/// it, each ordered pair at most once.
pub fn consistent_picks(
    shapes: &[PointSet],
    pairs: &[PairCandidates],
    params: &CycleParams,
) -> Result<Picks> {
    params.validate()?;
    for (i, s) in shapes.iter().enumerate() {
        s.validate(&format!("shape {i}"), true)?;
    }
    let points = |s: usize| shapes[s].len();
    let ends: Vec<(usize, usize)> = pairs.iter().map(|pc| (pc.from, pc.to)).collect();
    let index = pair_index(shapes.len(), &ends)?;
    // Per pair, per candidate: the image of every point of `from` (u32::MAX: none).
    let mut images: Vec<Vec<Vec<u32>>> = Vec::with_capacity(pairs.len());
    for (p, pc) in pairs.iter().enumerate() {
        let what = format!("pair {p} ({} -> {})", pc.from, pc.to);
        if pc.results.is_empty() || pc.eligible.len() != pc.results.len() {
            return Err(Error::InvalidArgument(format!(
                "{what}: {} candidates, {} eligibility flags (at least one candidate, one \
                 flag each)",
                pc.results.len(),
                pc.eligible.len()
            )));
        }
        if pc.pick >= pc.results.len() || !pc.eligible[pc.pick] {
            return Err(Error::InvalidArgument(format!(
                "{what}: the pick {} is not an eligible candidate",
                pc.pick
            )));
        }
        let (na, nb) = (points(pc.from), points(pc.to));
        let per = pc
            .results
            .iter()
            .enumerate()
            .map(|(k, matches)| images_of(matches, na, nb, &format!("{what}, candidate {k}")))
            .collect::<Result<Vec<_>>>()?;
        images.push(per);
    }
    let triangles = triangles_of(shapes.len(), &ends, &index);
    let mut member: Vec<Vec<usize>> = vec![Vec::new(); pairs.len()];
    for (t, tri) in triangles.iter().enumerate() {
        for &p in tri {
            member[p].push(t);
        }
    }
    // How many points of the triangle's first shape the direct map and the composed
    // one send within the tolerance of each other, with `(pair, candidate)` in place of
    // that pair's pick.
    let agreement = |tri: &[usize; 3], picks: &[usize], with: (usize, usize)| -> usize {
        let img = |q: usize| {
            let k = if q == with.0 { with.1 } else { picks[q] };
            &images[q][k]
        };
        let (direct, first, second) = (img(tri[0]), img(tri[1]), img(tri[2]));
        let end = &shapes[pairs[tri[0]].to];
        let (nb, within) = (end.len(), params.tolerance * end.diameter);
        direct
            .iter()
            .zip(first)
            .filter(|&(&t, &j)| {
                if t == u32::MAX || j == u32::MAX {
                    return false;
                }
                let l = second[j as usize];
                l != u32::MAX && end.distances[t as usize * nb + l as usize] <= within
            })
            .count()
    };
    let mut picks: Vec<usize> = pairs.iter().map(|pc| pc.pick).collect();
    let mut changed = Vec::new();
    for _ in 0..params.rounds {
        let mut n = 0;
        for p in 0..pairs.len() {
            if member[p].is_empty() {
                continue;
            }
            // The candidates' scores over every triangle the pair is in (in parallel:
            // each is a sum in a fixed order, so the same whatever the thread count).
            let score: Vec<usize> = (0..pairs[p].results.len())
                .into_par_iter()
                .map(|k| {
                    if !pairs[p].eligible[k] {
                        return 0;
                    }
                    member[p]
                        .iter()
                        .map(|&t| agreement(&triangles[t], &picks, (p, k)))
                        .sum()
                })
                .collect();
            let mut best = picks[p];
            for (k, &s) in score.iter().enumerate() {
                if pairs[p].eligible[k] && s > score[best] {
                    best = k;
                }
            }
            if best != picks[p] {
                picks[p] = best;
                n += 1;
            }
        }
        changed.push(n);
        if n == 0 {
            break;
        }
    }
    Ok(Picks { picks, changed })
}

/// Corrects the maps of a collection point by point: each point of `x` in the map
/// `x -> y` takes, among its direct image and its images through every other shape
/// whose maps close a triangle (`x -> c -> y`), the one most of them agree with
/// (within `params.tolerance` of `y`'s diameter; the direct image counting as
/// [`DIRECT_VOTES`] and winning ties, and kept where fewer than three images are
/// known). `params.vote_rounds` rounds (0: the maps as given), each from the previous
/// round's maps (all pairs at once, so the same whatever the order and thread count).
/// A voted match's confidence becomes the share of images, so weighted, that agree
/// with it (the others keep theirs). `maps[i]` is pair `pairs[i]`'s map, each point of
/// its first shape at most once; the result may send two points to one.
///
/// Why: after [`consistent_picks`] a pair's map can still be wrong on a part (a limb
/// taken for its mirror, an error just above the tolerance) where most maps composed
/// through the others are right there.
pub fn vote_maps(
    shapes: &[PointSet],
    pairs: &[(usize, usize)],
    maps: &[Vec<Match>],
    params: &CycleParams,
) -> Result<Vec<Vec<Match>>> {
    params.validate()?;
    for (i, s) in shapes.iter().enumerate() {
        s.validate(&format!("shape {i}"), true)?;
    }
    let index = pair_index(shapes.len(), pairs)?;
    if maps.len() != pairs.len() {
        return Err(Error::InvalidArgument(format!(
            "map voting: {} maps for {} pairs (one each)",
            maps.len(),
            pairs.len()
        )));
    }
    let mut images = pairs
        .iter()
        .zip(maps)
        .enumerate()
        .map(|(p, (&(x, y), m))| {
            images_of(
                m,
                shapes[x].len(),
                shapes[y].len(),
                &format!("pair {p} ({x} -> {y})"),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let triangles = triangles_of(shapes.len(), pairs, &index);
    let mut through: Vec<Vec<(usize, usize)>> = vec![Vec::new(); pairs.len()];
    for t in &triangles {
        through[t[0]].push((t[1], t[2]));
    }
    // The given confidences, for the points the votes leave alone.
    let mut confidence: Vec<Vec<f64>> = images
        .iter()
        .zip(maps)
        .map(|(img, m)| {
            let mut c = vec![0.0; img.len()];
            for x in m {
                c[x.source as usize] = x.confidence;
            }
            c
        })
        .collect();
    for _ in 0..params.vote_rounds {
        let next: Vec<(Vec<u32>, Vec<f64>)> = (0..pairs.len())
            .into_par_iter()
            .map(|d| {
                let end = &shapes[pairs[d].1];
                let (nb, within) = (end.len(), params.tolerance * end.diameter);
                let mut img = images[d].clone();
                let mut conf = confidence[d].clone();
                let mut votes = Vec::with_capacity(through[d].len() + 1);
                for (p, slot) in img.iter_mut().enumerate() {
                    votes.clear();
                    votes.push(*slot);
                    for &(f, s) in &through[d] {
                        let j = images[f][p];
                        votes.push(if j == u32::MAX {
                            j
                        } else {
                            images[s][j as usize]
                        });
                    }
                    let direct = *slot != u32::MAX;
                    votes.retain(|&v| v != u32::MAX);
                    if votes.len() < 3 {
                        continue;
                    }
                    let weight = |i: usize| if i == 0 && direct { DIRECT_VOTES } else { 1 };
                    let support = |v: u32| -> usize {
                        votes
                            .iter()
                            .enumerate()
                            .filter(|&(_, &u)| {
                                end.distances[v as usize * nb + u as usize] <= within
                            })
                            .map(|(i, _)| weight(i))
                            .sum()
                    };
                    let total: usize = (0..votes.len()).map(weight).sum();
                    // The direct image first, so that it wins ties.
                    let (mut best, mut most) = (votes[0], 0);
                    if !direct {
                        most = 1; // a point the map left out: taken only when two agree
                    }
                    for &v in &votes {
                        let n = support(v);
                        if n > most {
                            (best, most) = (v, n);
                        }
                    }
                    if most >= 2 || direct {
                        *slot = best;
                        conf[p] = most as f64 / total as f64;
                    }
                }
                (img, conf)
            })
            .collect();
        (images, confidence) = next.into_iter().unzip();
    }
    Ok(images
        .iter()
        .zip(&confidence)
        .map(|(img, conf)| {
            img.iter()
                .zip(conf)
                .enumerate()
                .filter(|(_, (&t, _))| t != u32::MAX)
                .map(|(s, (&t, &c))| Match {
                    source: s as u32,
                    target: t,
                    confidence: c,
                })
                .collect()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 24;

    /// A ring of `N` points, distances along it (diameter pi).
    fn ring_distances() -> Vec<f64> {
        let step = 2.0 * std::f64::consts::PI / N as f64;
        (0..N * N)
            .map(|k| {
                let d = (k / N).abs_diff(k % N);
                d.min(N - d) as f64 * step
            })
            .collect()
    }

    fn ring(features: &[f32], distances: &[f64]) -> PointSet<'static> {
        // Leaked: the tests' point sets live as long as the test.
        let features: &'static [f32] = Box::leak(features.to_vec().into_boxed_slice());
        let distances: &'static [f64] = Box::leak(distances.to_vec().into_boxed_slice());
        PointSet {
            distances,
            diameter: std::f64::consts::PI,
            ..PointSet::new(features, 1)
        }
    }

    fn map(shift: usize) -> Vec<Match> {
        (0..N as u32)
            .map(|i| Match {
                source: i,
                target: (i + shift as u32) % N as u32,
                confidence: 1.0,
            })
            .collect()
    }

    /// Every ordered pair of `k` rings with two candidates, the right map (0) and the
    /// map turned by half a ring (1), each pair's pick from `start`.
    fn collection(
        k: usize,
        start: impl Fn(usize, usize) -> usize,
    ) -> (Vec<PointSet<'static>>, Vec<(usize, usize, usize)>) {
        let d = ring_distances();
        let f = vec![0.0f32; N];
        let shapes = (0..k).map(|_| ring(&f, &d)).collect();
        let mut pairs = Vec::new();
        for x in 0..k {
            for y in 0..k {
                if x != y {
                    pairs.push((x, y, start(x, y)));
                }
            }
        }
        (shapes, pairs)
    }

    fn run(
        shapes: &[PointSet],
        pairs: &[(usize, usize, usize)],
        results: &[Vec<Match>],
        eligible: &[bool],
    ) -> Result<Picks> {
        let pcs: Vec<PairCandidates> = pairs
            .iter()
            .map(|&(from, to, pick)| PairCandidates {
                from,
                to,
                results,
                eligible,
                pick,
            })
            .collect();
        consistent_picks(shapes, &pcs, &CycleParams::default())
    }

    #[test]
    fn turned_picks_are_corrected_by_the_others() {
        // 5 of the 30 ordered pairs start on the turned map.
        let wrong = [(0, 1), (2, 4), (3, 0), (5, 2), (1, 5)];
        let (shapes, pairs) = collection(6, |x, y| wrong.contains(&(x, y)) as usize);
        let results = [map(0), map(N / 2)];
        let picks = run(&shapes, &pairs, &results, &[true, true]).unwrap();
        assert!(picks.picks.iter().all(|&p| p == 0), "{picks:?}");
        assert_eq!(picks.changed, vec![5, 0]);
    }

    #[test]
    fn an_ineligible_candidate_is_never_picked() {
        let (shapes, pairs) = collection(4, |x, _| (x == 0) as usize);
        let results = [map(0), map(N / 2), map(3)];
        // The right map ineligible: a start on it is refused, and from the turned map
        // no pair moves to it, however well it agrees.
        let picks = run(&shapes, &pairs, &results, &[false, true, true]);
        assert!(picks.is_err(), "picks start on an ineligible candidate");
        let (shapes, pairs) = collection(4, |_, _| 1);
        let picks = run(&shapes, &pairs, &results, &[false, true, true]).unwrap();
        assert!(picks.picks.iter().all(|&p| p != 0));
    }

    #[test]
    fn a_shape_turned_against_all_others_stays_turned() {
        // Every map into and out of shape 0 turned: the compositions agree with them
        // (turned twice is right), so nothing can tell; the documented limitation.
        let (shapes, pairs) = collection(5, |x, y| (x == 0 || y == 0) as usize);
        let results = [map(0), map(N / 2)];
        let picks = run(&shapes, &pairs, &results, &[true, true]).unwrap();
        let start: Vec<usize> = pairs.iter().map(|p| p.2).collect();
        assert_eq!(picks.picks, start);
        assert_eq!(picks.changed, vec![0]);
    }

    #[test]
    fn the_picks_do_not_depend_on_the_thread_count() {
        let wrong = [(0, 1), (2, 3), (3, 1), (1, 0), (4, 2), (0, 4)];
        let (shapes, pairs) = collection(5, |x, y| wrong.contains(&(x, y)) as usize);
        let results = [map(0), map(N / 2), map(1), map(N / 2 + 1)];
        let on = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run(&shapes, &pairs, &results, &[true; 4]).unwrap())
        };
        let one = on(1);
        assert_eq!(one, on(3));
        // Shifted by one point: within the tolerance of the right map, so as good.
        assert!(one.picks.iter().all(|&p| p == 0 || p == 2), "{one:?}");
    }

    /// Shapes, ordered pairs, a map per pair.
    type Mapped = (Vec<PointSet<'static>>, Vec<(usize, usize)>, Vec<Vec<Match>>);

    /// Every ordered pair of `k` rings mapped by `map(0)` (right), but for those that
    /// `change` edits.
    fn right_maps(k: usize, change: impl Fn(usize, usize, &mut Vec<Match>)) -> Mapped {
        let (shapes, pairs) = collection(k, |_, _| 0);
        let ends: Vec<(usize, usize)> = pairs.iter().map(|p| (p.0, p.1)).collect();
        let maps = ends
            .iter()
            .map(|&(x, y)| {
                let mut m = map(0);
                change(x, y, &mut m);
                m
            })
            .collect();
        (shapes, ends, maps)
    }

    fn target_of(m: &[Match], s: u32) -> Option<u32> {
        m.iter().find(|x| x.source == s).map(|x| x.target)
    }

    #[test]
    fn a_part_wrong_in_one_map_is_voted_right() {
        // Points 0..6 of 0 -> 1 sent half a ring away (a limb taken for its mirror);
        // point 9 left out.
        let (shapes, pairs, maps) = right_maps(5, |x, y, m| {
            if (x, y) == (0, 1) {
                for t in &mut m[..6] {
                    t.target = (t.target + N as u32 / 2) % N as u32;
                }
                m.remove(9);
            }
        });
        let on = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| vote_maps(&shapes, &pairs, &maps, &CycleParams::default()))
                .unwrap()
        };
        let voted = on(1);
        assert_eq!(voted, on(3));
        let wrong = pairs.iter().position(|&p| p == (0, 1)).unwrap();
        for (p, m) in voted.iter().enumerate() {
            assert_eq!(m.len(), N, "pair {:?}", pairs[p]);
            for s in 0..N as u32 {
                assert_eq!(target_of(m, s), Some(s), "pair {:?}, point {s}", pairs[p]);
            }
        }
        // The corrected points: the 3 shapes between against the direct image (which
        // counts twice: 3 of 5); the filled one: the 3 images through them.
        let conf = |s: u32| {
            voted[wrong]
                .iter()
                .find(|x| x.source == s)
                .unwrap()
                .confidence
        };
        assert_eq!(conf(0), 0.6);
        assert_eq!(conf(9), 1.0);
        assert_eq!(conf(12), 1.0);
        // More rounds change no image once every map is right (only the confidences,
        // every image now agreeing); none gives the maps back.
        let targets = |maps: &[Vec<Match>]| -> Vec<Vec<(u32, u32)>> {
            maps.iter()
                .map(|m| m.iter().map(|x| (x.source, x.target)).collect())
                .collect()
        };
        let three = vote_maps(
            &shapes,
            &pairs,
            &maps,
            &CycleParams {
                vote_rounds: 3,
                ..CycleParams::default()
            },
        )
        .unwrap();
        assert_eq!(targets(&three), targets(&voted));
        assert!(three.iter().flatten().all(|x| x.confidence == 1.0));
        let none = vote_maps(
            &shapes,
            &pairs,
            &maps,
            &CycleParams {
                vote_rounds: 0,
                ..CycleParams::default()
            },
        )
        .unwrap();
        assert_eq!(none[wrong].len(), N - 1);
        assert_eq!(target_of(&none[wrong], 0), Some(N as u32 / 2));
    }

    #[test]
    fn ties_too_few_images_and_two_against_one_keep_the_direct_one() {
        // Four rings: 0 -> 1's point 0 has three images (direct, through 2, through 3),
        // all different: a tie, the direct one stays.
        let (shapes, pairs, maps) = right_maps(4, |x, y, m| match (x, y) {
            (0, 1) => m[0].target = 5,
            (0, 2) => m[0].target = 10,
            _ => {}
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        let p01 = pairs.iter().position(|&p| p == (0, 1)).unwrap();
        assert_eq!(target_of(&voted[p01], 0), Some(5));
        // Four rings, 0 -> 1's point 3 sent elsewhere, both compositions agreeing on the
        // right image: two against the direct one, which counts twice, so it stays.
        let (shapes, pairs, maps) = right_maps(4, |x, y, m| {
            if (x, y) == (0, 1) {
                m[3].target = 15;
            }
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        assert_eq!(target_of(&voted[p01], 3), Some(15));
        // Three rings: one image through the other shape, two in all: nothing changes.
        let (shapes, pairs, maps) = right_maps(3, |x, y, m| {
            if (x, y) == (0, 1) {
                m[0].target = 5;
            }
        });
        let voted = vote_maps(&shapes, &pairs, &maps, &CycleParams::default()).unwrap();
        assert_eq!(voted, maps);
    }

    #[test]
    fn bad_maps_are_refused_with_a_reason() {
        let (shapes, pairs, maps) = right_maps(3, |_, _, _| {});
        let params = CycleParams::default();
        let with = |edit: &dyn Fn(&mut Vec<Vec<Match>>)| {
            let mut m = maps.clone();
            edit(&mut m);
            vote_maps(&shapes, &pairs, &m, &params)
                .unwrap_err()
                .message()
                .to_string()
        };
        assert!(with(&|m| {
            m.pop();
        })
        .contains("one each"));
        assert!(with(&|m| m[2][4].target = N as u32).contains("out of range"));
        assert!(with(&|m| m[1][4].source = 3).contains("matched twice"));
        let e = vote_maps(&shapes, &[(0, 0)], &maps[..1], &params).unwrap_err();
        assert!(e.message().contains("itself"), "{}", e.message());
        let absurd = CycleParams {
            vote_rounds: MAX_VOTE_ROUNDS + 1,
            ..params.clone()
        };
        let e = vote_maps(&shapes, &pairs, &maps, &absurd).unwrap_err();
        assert!(e.message().contains("vote_rounds"), "{}", e.message());
        let f = vec![0.0f32; N];
        let bare = [PointSet::new(&f, 1), PointSet::new(&f, 1)];
        let e = vote_maps(&bare, &[(0, 1)], &maps[..1], &params).unwrap_err();
        assert!(e.message().contains("distances"), "{}", e.message());
    }

    #[test]
    fn bad_input_is_refused_with_a_reason() {
        let (shapes, pairs) = collection(3, |_, _| 0);
        let results = [map(0), map(N / 2)];
        let eligible = [true, true];
        let pc = |from, to, pick, results: &'static [Vec<Match>], eligible: &'static [bool]| {
            PairCandidates {
                from,
                to,
                results,
                eligible,
                pick,
            }
        };
        let leak =
            |r: Vec<Vec<Match>>| -> &'static [Vec<Match>] { Box::leak(r.into_boxed_slice()) };
        let r2 = leak(results.to_vec());
        let e2: &'static [bool] = Box::leak(eligible.to_vec().into_boxed_slice());
        let params = CycleParams::default();
        let cases: Vec<(Vec<PairCandidates>, CycleParams, &str)> = vec![
            (vec![pc(0, 3, 0, r2, e2)], params.clone(), "out of range"),
            (vec![pc(1, 1, 0, r2, e2)], params.clone(), "itself"),
            (
                vec![pc(0, 1, 0, r2, e2), pc(0, 1, 0, r2, e2)],
                params.clone(),
                "twice",
            ),
            (
                vec![pc(0, 1, 0, r2, &e2[..1])],
                params.clone(),
                "eligibility",
            ),
            (
                vec![pc(0, 1, 0, &r2[..0], &e2[..0])],
                params.clone(),
                "at least one",
            ),
            (vec![pc(0, 1, 2, r2, e2)], params.clone(), "not an eligible"),
            (
                vec![pc(
                    0,
                    1,
                    0,
                    leak(vec![vec![Match {
                        source: 0,
                        target: N as u32,
                        confidence: 1.0,
                    }]]),
                    &e2[..1],
                )],
                params.clone(),
                "out of range",
            ),
            (
                vec![pc(
                    0,
                    1,
                    0,
                    leak(vec![vec![
                        Match {
                            source: 2,
                            target: 1,
                            confidence: 1.0,
                        },
                        Match {
                            source: 2,
                            target: 3,
                            confidence: 1.0,
                        },
                    ]]),
                    &e2[..1],
                )],
                params.clone(),
                "matched twice",
            ),
            (
                vec![pc(0, 1, 0, r2, e2)],
                CycleParams {
                    tolerance: f64::NAN,
                    ..params.clone()
                },
                "tolerance",
            ),
            (
                vec![pc(0, 1, 0, r2, e2)],
                CycleParams {
                    tolerance: -0.1,
                    ..params.clone()
                },
                "tolerance",
            ),
            (
                vec![pc(0, 1, 0, r2, e2)],
                CycleParams {
                    rounds: 0,
                    ..params.clone()
                },
                "rounds",
            ),
        ];
        for (pcs, p, want) in cases {
            let e = consistent_picks(&shapes, &pcs, &p).unwrap_err();
            assert!(e.message().contains(want), "{want}: {}", e.message());
        }
        // Shapes without distances.
        let f = vec![0.0f32; N];
        let bare = [PointSet::new(&f, 1), PointSet::new(&f, 1)];
        let e = consistent_picks(&bare, &[pc(0, 1, 0, r2, e2)], &params).unwrap_err();
        assert!(e.message().contains("distances"), "{}", e.message());
        let _ = pairs;
    }
}
