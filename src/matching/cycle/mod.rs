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

mod from_dense;
mod picks;
#[cfg(test)]
mod testing;
mod vote;

pub use from_dense::{
    match_collection_dense, vote_dense_maps, CollectionDenseMaps, DENSE_VOTE_ROUNDS, REMAKE_SHARE,
};
pub use picks::consistent_picks;
pub use vote::vote_maps;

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
    /// The first shape (index into the shapes).
    pub from: usize,
    /// The second shape.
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

#[cfg(test)]
mod tests {
    use super::testing::*;
    use super::*;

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
