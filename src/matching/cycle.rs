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
//! SCAPE, LDF, spectral + orientation matches, ZoomOut from 8 starts
//! (`examples/evaluate --cycle 8`: the 100 test pairs and each of the 36 test shapes
//! to and from 8 hubs, 562 maps): 89.0% of the matches within 0.08 D, against 79.3%
//! from one start (a first version, which updated every pair at once from the previous
//! round's picks, gave 88.6% there with 27 picks still flipping after 8 rounds). On 40
//! pairs of 12 shapes with every ordered pair computed (`match_study --cycle-study 3`,
//! LDF raw + orientation): 95.0% against 89.5% for the pairs' own picks and 77.7% for
//! one start (96.8% for the best candidate of each), settled in 3 rounds.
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
//! than the right ones do. It is for near-isometric collections. It needs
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
//! SCAPE 27 of 562 picks still flipped back and forth after 8 rounds.) Deterministic,
//! the same whatever the thread count.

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
}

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
        Ok(())
    }
}

impl Default for CycleParams {
    fn default() -> Self {
        CycleParams {
            tolerance: 0.08,
            rounds: 8,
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
    /// Per pair (in the order given), the picked candidate's matches.
    pub maps: Vec<Vec<Match>>,
    /// Per pair, ZoomOut's candidates and the pair's own pick.
    pub candidates: Vec<Candidates>,
    /// The cycle-consistent picks.
    pub picks: Picks,
}

/// Matches every ordered pair of `pairs` (indices into `shapes`) by `params`, keeping
/// all of ZoomOut's candidates (`params.zoomout` with `flips >= 1`), then picks each
/// pair's map by [`consistent_picks`]. `pairs` should close triangles (`x -> c`,
/// `c -> y` beside `x -> y`): every ordered pair of a few shapes, or each shape to and
/// from a few hub shapes; a pair in no triangle keeps its own pick. In parallel over
/// pairs; the same result whatever the thread count. `progress` hears the share of
/// pairs matched (the picks take a moment after), and may cancel.
pub fn match_collection(
    shapes: &[PointSet],
    pairs: &[(usize, usize)],
    params: &MatchParams,
    cycle: &CycleParams,
    progress: &dyn Progress,
) -> Result<CollectionMaps> {
    cycle.validate()?;
    let zoom = match &params.zoomout {
        Some(z) if z.flips > 0 => z.clone(),
        _ => {
            return Err(Error::InvalidArgument(
                "cycle consistency picks among ZoomOut's starts: MatchParams.zoomout with \
                 flips >= 1"
                    .into(),
            ))
        }
    };
    // consistent_picks' own check of the pairs, before the costly part.
    pair_index(shapes.len(), pairs)?;
    let before = MatchParams {
        zoomout: None,
        ..params.clone()
    };
    let tracker = Tracker::new(progress);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let candidates: Vec<Candidates> = pairs
        .par_iter()
        .map(|&(x, y)| {
            tracker.check("cycle-consistent matching")?;
            let (a, b) = (&shapes[x], &shapes[y]);
            let c = refine_candidates(a, b, &match_points(a, b, &before)?, &zoom)?;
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
    let picks = consistent_picks(shapes, &given, cycle)?;
    let maps = candidates
        .iter()
        .zip(&picks.picks)
        .map(|(c, &k)| c.results[k].clone())
        .collect();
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
        let mut per = Vec::with_capacity(pc.results.len());
        for (k, matches) in pc.results.iter().enumerate() {
            let mut img = vec![u32::MAX; na];
            for m in matches {
                let (s, t) = (m.source as usize, m.target as usize);
                if s >= na || t >= nb {
                    return Err(Error::InvalidArgument(format!(
                        "{what}, candidate {k}: match {s} -> {t} out of range ({na} and {nb} \
                         points)"
                    )));
                }
                if img[s] != u32::MAX {
                    return Err(Error::InvalidArgument(format!(
                        "{what}, candidate {k}: point {s} matched twice"
                    )));
                }
                img[s] = m.target;
            }
            per.push(img);
        }
        images.push(per);
    }
    // Every triangle x -> c -> y whose three maps are given, as the pairs
    // [direct x -> y, first x -> c, second c -> y]; per pair, the triangles it is in.
    let mut triangles: Vec<[usize; 3]> = Vec::new();
    for (d, pc) in pairs.iter().enumerate() {
        for c in 0..shapes.len() {
            if let (Some(&f), Some(&s)) = (index.get(&(pc.from, c)), index.get(&(c, pc.to))) {
                triangles.push([d, f, s]);
            }
        }
    }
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
