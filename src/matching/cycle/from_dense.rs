//! A collection's dense maps corrected by its cycles: every pair's dense map
//! ([`crate::matching::dense::dense_map`]), read on the feature points, voted through
//! the other shapes ([`vote_maps`]), and grown again into dense maps from the voted
//! points.
//!
//! Why: a pair's dense map can be wrong on a part that the maps composed through the
//! other shapes get right (an arm taken for the other one where two poses differ most);
//! the vote sees that on the feature points, and the dense map seeded by the corrected
//! points carries it to every vertex. Starting from dense maps rather than from the
//! feature matches ([`match_collection`]) gives the vote maps that are right far more
//! often (dense maps are 97-99% right on SCAPE, TOSCA and FAUST_r against 86-97% for the
//! matches), which is what a vote needs.

use super::*;
use crate::extract::Features;
use crate::matching::dense::{dense_map, dense_map_from_seeds, DenseMap, DenseParams, LEFT_OUT};
use crate::Mesh;

/// A pair is mapped again when the vote moved at least this share of its feature
/// points. Fewer are the snapping's noise, and remaking a right map from them loses
/// more than it mends: on five posed tubes of 960 vertices and 120 feature points
/// (tests/dense.rs), the vote moves 1-12 points of the maps that are right (a right map
/// remade from 8 moved points fell from 98% to 92% within 0.05 D) and 64-96 of the
/// ones that are wrong.
pub const REMAKE_SHARE: f64 = 0.15;

/// At most this many rounds of vote and remake; the rounds stop early when one changes
/// no map. A map remade from voted points makes new compositions, which a second vote
/// can use: on 8 SCAPE shapes with unsupervised LDF seeds, one round took 83.5% of the
/// vertices within 0.08 D to 88.4%, three to 90.7%, and rounds 4-6 changed nothing
/// (docs/dense.md).
pub const DENSE_VOTE_ROUNDS: usize = 4;

/// What [`match_collection_dense`] gives.
#[derive(Clone, Debug)]
pub struct CollectionDenseMaps {
    /// Per pair (in the order given), its dense map after the vote.
    pub maps: Vec<DenseMap>,
    /// Per pair, its own dense map, before the vote.
    pub direct: Vec<DenseMap>,
    /// Per pair, how many of its feature points have another image in its final map
    /// than in its own (each read on the feature points as the vote reads them); 0 for a
    /// pair that kept its own map.
    pub voted: Vec<usize>,
    /// The rounds of vote and remake that ran (1 to [`DENSE_VOTE_ROUNDS`]; the last
    /// changed no map unless all ran).
    pub rounds: usize,
}

/// The dense map of every ordered pair of `pairs` (indices into `meshes`; `features[i]`
/// extracted from `meshes[i]`, by one model and kind, with geometry), corrected by
/// [`CycleParams::vote_rounds`] rounds of [`vote_maps`] on the feature points. Each
/// pair's dense map is read on the first shape's feature points, each image snapped to
/// the second shape's nearest feature point (straight-line distance; the vote compares
/// images on the feature points); a point the vote leaves keeps its exact dense image,
/// a point it moves takes the image the collection agrees on, and a pair with at least
/// [`REMAKE_SHARE`] of its points moved is mapped again by [`dense_map_from_seeds`]
/// from its voted points. The vote and remake repeat on the maps made, up to
/// [`DENSE_VOTE_ROUNDS`] rounds, until a round changes no map. `pairs`
/// should close triangles (`x -> c`, `c -> y` beside `x -> y`), as for
/// [`match_collection`]. Progress: the share of direct maps made, to 60%, then of the
/// maps made again; a cancel returns `Error::Cancelled`.
/// Deterministic whatever the thread count.
pub fn match_collection_dense(
    meshes: &[&Mesh],
    features: &[&Features],
    pairs: &[(usize, usize)],
    dense: &DenseParams,
    cycle: &CycleParams,
    progress: &dyn Progress,
) -> Result<CollectionDenseMaps> {
    check_inputs(meshes, features, pairs, dense, cycle)?;
    let tracker = Tracker::new(progress);
    let all: Vec<usize> = (0..pairs.len()).collect();
    let direct = maps_of(&all, &tracker, 0.0, 0.6, |p, go_on| {
        let (x, y) = pairs[p];
        dense_map(meshes[x], features[x], meshes[y], features[y], dense, go_on)
    })?;
    vote(meshes, features, pairs, direct, dense, cycle, &tracker, 0.6)
}

/// [`match_collection_dense`] from the caller's own dense maps: `direct[i]` is pair
/// `pairs[i]`'s map (made by [`dense_map`] with any parameters, or from the caller's
/// seeds by [`dense_map_from_seeds`]); `dense` is what the pairs the vote changes are
/// mapped again with. The same checks, and the vote and the maps made again as there.
pub fn vote_dense_maps(
    meshes: &[&Mesh],
    features: &[&Features],
    pairs: &[(usize, usize)],
    direct: &[DenseMap],
    dense: &DenseParams,
    cycle: &CycleParams,
    progress: &dyn Progress,
) -> Result<CollectionDenseMaps> {
    check_inputs(meshes, features, pairs, dense, cycle)?;
    if direct.len() != pairs.len() {
        return Err(Error::InvalidArgument(format!(
            "collection of dense maps: {} maps for {} pairs (one each)",
            direct.len(),
            pairs.len()
        )));
    }
    for (p, (map, &(x, y))) in direct.iter().zip(pairs).enumerate() {
        let (na, nb) = (
            meshes[x].input_vertex_count(),
            meshes[y].input_vertex_count(),
        );
        if map.target.len() != na
            || map.confidence.len() != na
            || map
                .target
                .iter()
                .any(|&t| t != LEFT_OUT && t as usize >= nb)
        {
            return Err(Error::InvalidArgument(format!(
                "pair {p} ({x} -> {y}): its dense map is not a map from mesh {x} ({na} \
                 vertices) to mesh {y} ({nb} vertices)"
            )));
        }
    }
    let tracker = Tracker::new(progress);
    vote(
        meshes,
        features,
        pairs,
        direct.to_vec(),
        dense,
        cycle,
        &tracker,
        0.0,
    )
}

/// The checks both entry points make before any map is made or voted.
fn check_inputs(
    meshes: &[&Mesh],
    features: &[&Features],
    pairs: &[(usize, usize)],
    dense: &DenseParams,
    cycle: &CycleParams,
) -> Result<()> {
    cycle.validate()?;
    dense.validate()?;
    if meshes.len() != features.len() {
        return Err(Error::InvalidArgument(format!(
            "collection of dense maps: {} meshes and {} feature sets (one each)",
            meshes.len(),
            features.len()
        )));
    }
    check_collection(features)?;
    pair_index(meshes.len(), pairs)?;
    for (i, (m, f)) in meshes.iter().zip(features).enumerate() {
        f.point_set().validate(&format!("shape {i}"), true)?;
        let n = m.vertex_count();
        if f.vertices.iter().any(|&v| v as usize >= n) {
            return Err(Error::InvalidArgument(format!(
                "shape {i}: its features were not extracted from its mesh (their points \
                 are not its vertices)"
            )));
        }
    }
    Ok(())
}

/// Rounds of [`vote_round`] from the pairs' own maps until one changes no map (at most
/// [`DENSE_VOTE_ROUNDS`]); progress from `start` to 1.
#[allow(clippy::too_many_arguments)]
fn vote(
    meshes: &[&Mesh],
    features: &[&Features],
    pairs: &[(usize, usize)],
    direct: Vec<DenseMap>,
    dense: &DenseParams,
    cycle: &CycleParams,
    tracker: &Tracker,
    start: f64,
) -> Result<CollectionDenseMaps> {
    let sets: Vec<PointSet> = features.iter().map(|f| f.point_set()).collect();
    let read = |maps: &[DenseMap]| -> Vec<Vec<Match>> {
        pairs
            .par_iter()
            .zip(maps)
            .map(|(&(x, y), map)| {
                on_feature_points(map, meshes[x], features[x], meshes[y], features[y])
            })
            .collect()
    };
    let own = read(&direct);
    let span = (1.0 - start) / DENSE_VOTE_ROUNDS as f64;
    let (mut maps, mut on_points, mut rounds) = (direct.clone(), own.clone(), 0);
    while rounds < DENSE_VOTE_ROUNDS {
        let at = start + span * rounds as f64;
        let next = vote_round(
            meshes, features, pairs, &sets, &maps, &on_points, dense, cycle, tracker, at, span,
        )?;
        rounds += 1;
        if next == maps {
            break;
        }
        maps = next;
        on_points = read(&maps);
    }
    tracker.finish("the collection's dense maps")?;
    let voted = own
        .iter()
        .zip(&on_points)
        .zip(pairs)
        .map(|((a, b), &(x, _))| {
            let n = sets[x].len();
            let (a, b) = (images(a, n), images(b, n));
            a.iter().zip(&b).filter(|(a, b)| a != b).count()
        })
        .collect();
    Ok(CollectionDenseMaps {
        maps,
        direct,
        voted,
        rounds,
    })
}

/// One vote on the feature points (`on_points[p]`: pair `p`'s map `maps[p]` read on
/// them) and the pairs it moves at least [`REMAKE_SHARE`] of the points of mapped
/// again; the others keep their map. Progress from `start` over `span`.
#[allow(clippy::too_many_arguments)]
fn vote_round(
    meshes: &[&Mesh],
    features: &[&Features],
    pairs: &[(usize, usize)],
    sets: &[PointSet],
    maps: &[DenseMap],
    on_points: &[Vec<Match>],
    dense: &DenseParams,
    cycle: &CycleParams,
    tracker: &Tracker,
    start: f64,
    span: f64,
) -> Result<Vec<DenseMap>> {
    let voted_maps = vote_maps(sets, pairs, on_points, cycle)?;
    // Per pair, each point's image before and after the vote (u32::MAX: none).
    let before: Vec<Vec<u32>> = on_points
        .iter()
        .zip(pairs)
        .map(|(m, &(x, _))| images(m, sets[x].len()))
        .collect();
    let after: Vec<Vec<u32>> = voted_maps
        .iter()
        .zip(pairs)
        .map(|(m, &(x, _))| images(m, sets[x].len()))
        .collect();
    let again: Vec<usize> = (0..pairs.len())
        .filter(|&p| {
            let moved = before[p]
                .iter()
                .zip(&after[p])
                .filter(|(b, a)| b != a)
                .count();
            moved as f64 >= REMAKE_SHARE * features[pairs[p].0].len() as f64
        })
        .collect();
    let redone = maps_of(&again, tracker, start, span, |p, go_on| {
        let (x, y) = pairs[p];
        let (ma, mb, fa, fb) = (meshes[x], meshes[y], features[x], features[y]);
        let seeds: Vec<(u32, u32)> = (0..fa.len())
            .filter(|&i| after[p][i] != u32::MAX)
            .map(|i| {
                let source = ma.to_input()[fa.vertices[i] as usize];
                let target = if after[p][i] == before[p][i] {
                    maps[p].target[source as usize] // kept: its exact dense image
                } else {
                    mb.to_input()[fb.vertices[after[p][i] as usize] as usize]
                };
                (source, target)
            })
            .collect();
        dense_map_from_seeds(ma, mb, &seeds, dense, go_on)
    })?;
    let mut next = maps.to_vec();
    for (p, map) in again.into_iter().zip(redone) {
        next[p] = map;
    }
    Ok(next)
}

/// `make(p, progress)` for every pair index of `items`, in parallel; `tracker` hears
/// the share of them done, mapped onto `[start, start + span]`, and each call's own
/// progress only relays a cancel.
fn maps_of<F>(
    items: &[usize],
    tracker: &Tracker,
    start: f64,
    span: f64,
    make: F,
) -> Result<Vec<DenseMap>>
where
    F: Fn(usize, &dyn Progress) -> Result<DenseMap> + Sync,
{
    let done = std::sync::atomic::AtomicUsize::new(0);
    let go_on = |_: f64| !tracker.is_cancelled();
    items
        .par_iter()
        .map(|&p| {
            tracker.check("the collection's dense maps")?;
            let map = make(p, &go_on)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            tracker.report(start + span * n as f64 / items.len() as f64);
            Ok(map)
        })
        .collect()
}

/// A dense map `a -> b` read on `a`'s feature points: each point to `b`'s feature point
/// nearest (in space) to its image; points whose vertex has no image are left out.
fn on_feature_points(
    map: &DenseMap,
    ma: &Mesh,
    fa: &Features,
    mb: &Mesh,
    fb: &Features,
) -> Vec<Match> {
    fa.vertices
        .iter()
        .enumerate()
        .filter_map(|(i, &w)| {
            let caller = ma.to_input()[w as usize] as usize;
            let t = map.target[caller];
            let wt = (t != LEFT_OUT)
                .then(|| mb.working_index(t as usize))
                .flatten()?;
            Some(Match {
                source: i as u32,
                target: nearest_point(fb, mb.positions()[wt as usize]),
                confidence: map.confidence[caller],
            })
        })
        .collect()
}

/// The feature point of `f` nearest to `p` in space (the lower index on ties).
fn nearest_point(f: &Features, p: [f64; 3]) -> u32 {
    let mut best = (0u32, f64::INFINITY);
    for (j, q) in f.positions.iter().enumerate() {
        let d: f64 = (0..3).map(|k| (q[k] - p[k]).powi(2)).sum();
        if d < best.1 {
            best = (j as u32, d);
        }
    }
    best.0
}

/// Each of `n` points' image under `matches` (`u32::MAX`: none).
fn images(matches: &[Match], n: usize) -> Vec<u32> {
    let mut img = vec![u32::MAX; n];
    for m in matches {
        img[m.source as usize] = m.target;
    }
    img
}
