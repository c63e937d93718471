//! Dense maps (`ldf::matching::dense`) on generated tubes with known correspondence:
//! a mesh maps exactly to itself, and to a vertex-permuted copy within a vertex; a
//! left-right symmetric tube maps to a posed copy of itself, not to its mirror twin;
//! posed tubes map within 0.05 D on at least 95% of the vertices (also in the bases of
//! the intrinsic Delaunay Laplacian, which maps a mesh to itself too); the map is in the
//! caller's numbering with NaN-free confidences and left-out vertices marked; bad input
//! and cancelled runs give errors; the result is the same on 1 and 3 threads (also with
//! the orientation-preserving start map); with that start map, a symmetric tube seeded
//! 50-80% mirrored maps right side right where the seed fit alone maps it mirrored.

use crate::threads::on_threads;
use std::sync::OnceLock;

use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::matching::dense::{
    dense_map, dense_map_from_seeds, DenseMap, DenseParams, StartFit, LEFT_OUT,
};
use ldf::matching::fmap_energy::EnergyWeights;
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::{
    articulated_tube_mirror, articulated_tube_with, TubeBump, ASYMMETRIC_BUMPS, SYMMETRIC_BUMPS,
};
use ldf::{Error, Laplacian, Mesh};

const RINGS: usize = 40;
const AROUND: usize = 24;

fn arrays(degrees: [f64; 3], bumps: &[TubeBump]) -> (Vec<f64>, Vec<u32>) {
    articulated_tube_with(degrees.map(f64::to_radians), RINGS, AROUND, bumps)
}

fn tube(degrees: [f64; 3], bumps: &[TubeBump]) -> Mesh {
    let (p, t) = arrays(degrees, bumps);
    Mesh::new(&p, &t).unwrap()
}

fn small_params() -> ModelParams {
    let mut p = ModelParams::default();
    p.codebook.clustering.k = 24;
    p.codebook.descriptor.spectrum_k = 40;
    p.codebook.descriptor.agd_samples = 100;
    p.dbn.hidden = vec![64, 32];
    p.dbn.epochs = 4;
    p.samples = 120;
    p.lgabof.radius = 0.1;
    p
}

/// One small model for every test, trained on the straight asymmetric tube.
fn model() -> &'static Model {
    static MODEL: OnceLock<Model> = OnceLock::new();
    MODEL.get_or_init(|| {
        let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
        Model::train(&[&a], &small_params(), &NoProgress).unwrap()
    })
}

fn features(mesh: &Mesh, kind: FeatureKind) -> Features {
    model()
        .extract_with(
            mesh,
            None,
            &ExtractParams {
                kind,
                geometry: true,
                basis: false,
            },
            &NoProgress,
        )
        .unwrap()
}

fn map(a: &Mesh, b: &Mesh, kind: FeatureKind) -> DenseMap {
    let (fa, fb) = (features(a, kind), features(b, kind));
    dense_map(a, &fa, b, &fb, &DenseParams::default(), &NoProgress).unwrap()
}

/// Per source vertex, the geodesic error on `b` (units of its diameter) of `m` against
/// the true image `truth(v)` (both numberings the working ones: the meshes here are
/// untouched by cleaning).
fn errors(m: &DenseMap, b: &Mesh, truth: impl Fn(u32) -> u32) -> Vec<f64> {
    let heat = b.heat_solver().unwrap();
    let d = b.geodesic_diameter(&NoProgress).unwrap();
    let n = b.vertex_count();
    let sources: Vec<u32> = (0..m.target.len() as u32).map(&truth).collect();
    let mut out = vec![0.0; sources.len() * n];
    heat.distances_from_each_into(&sources, &mut out).unwrap();
    m.target
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            if t == sources[i] {
                0.0
            } else {
                out[i * n + t as usize].max(0.0) / d
            }
        })
        .collect()
}

fn share(e: &[f64], r: f64) -> f64 {
    e.iter().filter(|&&x| x <= r).count() as f64 / e.len() as f64
}

#[test]
fn a_mesh_maps_exactly_to_itself() {
    let a = tube([20.0, -10.0, 15.0], &ASYMMETRIC_BUMPS);
    let m = map(&a, &a, FeatureKind::Ldf);
    let wrong = m
        .target
        .iter()
        .enumerate()
        .filter(|&(i, &t)| t as usize != i)
        .count();
    assert_eq!(wrong, 0, "{wrong} vertices not mapped to themselves");
    assert!(m
        .confidence
        .iter()
        .all(|c| c.is_finite() && *c > 0.0 && *c <= 1.0));
}

#[test]
fn a_mesh_maps_exactly_to_itself_on_the_intrinsic_delaunay_laplacian() {
    let a = tube([20.0, -10.0, 15.0], &ASYMMETRIC_BUMPS);
    let f = features(&a, FeatureKind::Ldf);
    let p = DenseParams {
        laplacian: Laplacian::IntrinsicDelaunay,
        ..DenseParams::default()
    };
    let m = dense_map(&a, &f, &a, &f, &p, &NoProgress).unwrap();
    let wrong = m
        .target
        .iter()
        .enumerate()
        .filter(|&(i, &t)| t as usize != i)
        .count();
    assert_eq!(wrong, 0, "{wrong} vertices not mapped to themselves");
    // The intrinsic basis is cached apart from the cotan one that the features used.
    let k = p.k_end;
    let cotan = a.spectrum(k).unwrap();
    let idt = a
        .spectrum_of(Laplacian::IntrinsicDelaunay, k, &NoProgress)
        .unwrap();
    assert!(!std::sync::Arc::ptr_eq(&cotan, &idt));
    let again = a
        .spectrum_of(Laplacian::IntrinsicDelaunay, k, &NoProgress)
        .unwrap();
    assert!(std::sync::Arc::ptr_eq(&idt, &again));
}

#[test]
fn posed_tubes_map_as_well_on_the_intrinsic_delaunay_laplacian() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let p = DenseParams {
        laplacian: Laplacian::IntrinsicDelaunay,
        ..DenseParams::default()
    };
    let fa = features(&a, FeatureKind::Sihks);
    for degrees in [[35.0, -25.0, 30.0], [-30.0, 40.0, -20.0]] {
        let b = tube(degrees, &ASYMMETRIC_BUMPS);
        // SI-HKS seeds, as in posed_tubes_map_within_five_hundredths_of_the_diameter.
        let fb = features(&b, FeatureKind::Sihks);
        let m = dense_map(&a, &fa, &b, &fb, &p, &NoProgress).unwrap();
        let s = share(&errors(&m, &b, |v| v), 0.05);
        println!(
            "{degrees:?} intrinsic Delaunay: {:.1}% within 0.05 D",
            100.0 * s
        );
        assert!(s >= 0.95, "{degrees:?}: {s} within 0.05 D");
    }
}

#[test]
fn a_vertex_permuted_copy_maps_onto_its_copy_in_the_callers_numbering() {
    let (p, t) = arrays([20.0, -10.0, 15.0], &ASYMMETRIC_BUMPS);
    let n = p.len() / 3;
    // new index of old vertex v: perm[v]; a fixed shuffle.
    let mut perm: Vec<u32> = (0..n as u32).collect();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for i in (1..n).rev() {
        state = ldf::geodesic::sampling::splitmix64(state);
        perm.swap(i, (state % (i as u64 + 1)) as usize);
    }
    let mut q = vec![0.0; p.len()];
    for v in 0..n {
        let w = perm[v] as usize;
        q[3 * w..3 * w + 3].copy_from_slice(&p[3 * v..3 * v + 3]);
    }
    let s: Vec<u32> = t.iter().map(|&v| perm[v as usize]).collect();
    let (a, b) = (Mesh::new(&p, &t).unwrap(), Mesh::new(&q, &s).unwrap());
    let m = map(&a, &b, FeatureKind::Sihks);
    // The meshes are untouched by cleaning: working ids are the caller's.
    let inverse = {
        let mut inv = vec![0u32; n];
        for (v, &w) in perm.iter().enumerate() {
            inv[w as usize] = v as u32;
        }
        inv
    };
    // Scored on `a` (the copy's errors pulled back through the permutation).
    let pulled = DenseMap {
        target: m.target.iter().map(|&t| inverse[t as usize]).collect(),
        ..m.clone()
    };
    let e = errors(&pulled, &a, |v| v);
    let exact = (0..n).filter(|&v| m.target[v] == perm[v]).count();
    let worst = e.iter().cloned().fold(0.0, f64::max);
    println!("{exact} of {n} exact, worst error {worst:.4} D");
    // Not exact: each image lands on the copy or a vertex next to it (the two meshes'
    // eigenvectors are solved apart; see docs/dense.md, "Limits").
    assert!(worst <= 0.03, "worst error {worst} D");
}

#[test]
fn posed_tubes_map_within_five_hundredths_of_the_diameter() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    for degrees in [[35.0, -25.0, 30.0], [-30.0, 40.0, -20.0]] {
        let b = tube(degrees, &ASYMMETRIC_BUMPS);
        // SI-HKS seeds: the tiny test model's network matches only 1 in 120 feature
        // points within 0.05 D on these poses (its LDF seeds are noise), SI-HKS 97.
        let kind = FeatureKind::Sihks;
        let e = errors(&map(&a, &b, kind), &b, |v| v);
        let s = share(&e, 0.05);
        println!("{degrees:?} {kind:?}: {:.1}% within 0.05 D", 100.0 * s);
        assert!(s >= 0.95, "{degrees:?} {kind:?}: {s} within 0.05 D");
    }
}

#[test]
fn a_symmetric_tube_maps_to_itself_not_to_its_mirror_image() {
    let a = tube([0.0; 3], &SYMMETRIC_BUMPS);
    let b = tube([30.0, -30.0, 25.0], &SYMMETRIC_BUMPS);
    let mirror = articulated_tube_mirror(RINGS, AROUND);
    let m = map(&a, &b, FeatureKind::Sihks);
    let (right, mirror_only) = right_and_mirrored(&m, &b, &mirror);
    println!("strict {right:.3}, mirror only {mirror_only:.3}");
    assert!(right >= 0.95, "strict {right}");
    assert!(mirror_only < 0.02, "mirrored {mirror_only}");
}

#[test]
fn left_out_vertices_are_marked_and_the_rest_are_in_the_callers_numbering() {
    // Vertex 0 of the caller's arrays is unreferenced: the library leaves it out.
    let (p, t) = arrays([10.0, 0.0, -10.0], &ASYMMETRIC_BUMPS);
    let mut q = vec![9.0, 9.0, 9.0];
    q.extend_from_slice(&p);
    let s: Vec<u32> = t.iter().map(|&v| v + 1).collect();
    let a = Mesh::new(&q, &s).unwrap();
    let b = tube([10.0, 0.0, -10.0], &ASYMMETRIC_BUMPS);
    assert_eq!(a.input_vertex_count(), b.vertex_count() + 1);
    let (fa, fb) = (
        features(&a, FeatureKind::Sihks),
        features(&b, FeatureKind::Sihks),
    );
    let params = DenseParams {
        barycentric: true,
        ..DenseParams::default()
    };
    let m = dense_map(&a, &fa, &b, &fb, &params, &NoProgress).unwrap();
    assert_eq!(m.target.len(), a.input_vertex_count());
    assert_eq!(m.target[0], LEFT_OUT);
    assert!(m.confidence[0].is_nan());
    assert_eq!(m.corners[0], [LEFT_OUT; 3]);
    let right = (1..m.target.len())
        .filter(|&i| m.target[i] == i as u32 - 1)
        .count() as f64
        / (m.target.len() - 1) as f64;
    assert!(
        right > 0.99,
        "{right} of the vertices mapped to their copies"
    );
    for i in 1..m.target.len() {
        assert!(m.confidence[i].is_finite() && m.confidence[i] > 0.0 && m.confidence[i] <= 1.0);
        assert!(m.corners[i].contains(&m.target[i]) || m.weights[i].iter().all(|w| *w < 1.0));
        let w = m.weights[i];
        assert!(w.iter().all(|x| *x >= 0.0) && (w.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn bad_input_is_refused_and_a_cancelled_run_makes_nothing() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let b = tube([35.0, -25.0, 30.0], &ASYMMETRIC_BUMPS);
    let (fa, fb) = (
        features(&a, FeatureKind::Ldf),
        features(&b, FeatureKind::Ldf),
    );
    let d = DenseParams::default();
    let invalid = |r: ldf::Result<DenseMap>, what: &str| match r {
        Err(Error::InvalidArgument(m)) => println!("{what}: {m}"),
        other => panic!("{what}: {:?}", other.map(|m| m.seeds)),
    };
    // Features of the other mesh.
    invalid(
        dense_map(&a, &fb, &b, &fa, &d, &NoProgress),
        "features swapped",
    );
    // Features of two kinds.
    let sb = features(&b, FeatureKind::Sihks);
    invalid(dense_map(&a, &fa, &b, &sb, &d, &NoProgress), "two kinds");
    // Features of another model (same width).
    let other = Model::train(&[&b], &small_params(), &NoProgress).unwrap();
    let ob = other.extract(&b, None, &NoProgress).unwrap();
    invalid(dense_map(&a, &fa, &b, &ob, &d, &NoProgress), "two models");
    // Without geometry, the orientation test cannot run.
    let bare = model()
        .extract_with(
            &b,
            None,
            &ExtractParams {
                geometry: false,
                ..ExtractParams::default()
            },
            &NoProgress,
        )
        .unwrap();
    invalid(
        dense_map(&a, &fa, &b, &bare, &d, &NoProgress),
        "no geometry",
    );
    invalid(
        dense_map(
            &a,
            &fa,
            &b,
            &fb,
            &DenseParams {
                k_start: 0,
                ..d.clone()
            },
            &NoProgress,
        ),
        "k_start 0",
    );
    invalid(
        dense_map_from_seeds(&a, &b, &[(0, b.vertex_count() as u32)], &d, &NoProgress),
        "seed out of range",
    );
    invalid(
        dense_map_from_seeds(&a, &b, &[], &d, &NoProgress),
        "no seeds",
    );
    // Cancelled at every stage: an error, never a map.
    for stop in [0.05, 0.2, 0.5, 0.95] {
        let cancel = move |f: f64| f < stop;
        match dense_map(&a, &fa, &b, &fb, &d, &cancel) {
            Err(Error::Cancelled(_)) => {}
            other => panic!("cancel at {stop}: {:?}", other.map(|m| m.seeds)),
        }
    }
}

#[test]
fn the_map_is_the_same_on_one_and_three_threads() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let b = tube([-30.0, 40.0, -20.0], &ASYMMETRIC_BUMPS);
    let run = |threads: usize| on_threads(threads, || map(&a, &b, FeatureKind::Ldf));
    let (one, three) = (run(1), run(3));
    assert!(one == three, "the maps differ between 1 and 3 threads");
    // The oriented start map too (its two shapes' operators are built in parallel).
    let seeds: Vec<(u32, u32)> = (0..a.vertex_count() as u32)
        .step_by(7)
        .map(|v| (v, v))
        .collect();
    let oriented = DenseParams {
        start: StartFit::Oriented(EnergyWeights::default()),
        ..DenseParams::default()
    };
    let run = |threads: usize| {
        on_threads(threads, || {
            dense_map_from_seeds(&a, &b, &seeds, &oriented, &NoProgress).unwrap()
        })
    };
    let (one, three) = (run(1), run(3));
    assert!(
        one == three,
        "the oriented maps differ between 1 and 3 threads"
    );
}

#[test]
fn caller_seeds_alone_make_a_map() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let b = tube([35.0, -25.0, 30.0], &ASYMMETRIC_BUMPS);
    // Every 7th vertex with its true image.
    let seeds: Vec<(u32, u32)> = (0..a.vertex_count() as u32)
        .step_by(7)
        .map(|v| (v, v))
        .collect();
    let m = dense_map_from_seeds(&a, &b, &seeds, &DenseParams::default(), &NoProgress).unwrap();
    let s = share(&errors(&m, &b, |v| v), 0.05);
    assert!(s >= 0.95, "{s} within 0.05 D");
}

// ---- a collection's dense maps, voted through its cycles ----------------------------

/// Five posed tubes (one numbering: the true map is the identity), their SI-HKS
/// features (the tiny model's LDF seeds are noise, see above) and every ordered pair.
fn collection() -> (Vec<Mesh>, Vec<Features>, Vec<(usize, usize)>) {
    let poses = [
        [0.0, 0.0, 0.0],
        [35.0, -25.0, 30.0],
        [-30.0, 40.0, -20.0],
        [20.0, 20.0, -35.0],
        [-25.0, -30.0, 25.0],
    ];
    let meshes: Vec<Mesh> = poses.iter().map(|&d| tube(d, &ASYMMETRIC_BUMPS)).collect();
    let features = meshes
        .iter()
        .map(|m| features(m, FeatureKind::Sihks))
        .collect();
    let n = meshes.len();
    let pairs = (0..n)
        .flat_map(|x| (0..n).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect();
    (meshes, features, pairs)
}

/// Per pair, the share of `maps`' vertices within 0.05 D of the truth (the identity).
fn shares_right(maps: &[DenseMap], meshes: &[Mesh], pairs: &[(usize, usize)]) -> Vec<f64> {
    maps.iter()
        .zip(pairs)
        .map(|(map, &(_, y))| share(&errors(map, &meshes[y], |v| v), 0.05))
        .collect()
}

#[test]
fn the_collection_corrects_the_dense_maps_its_cycles_disagree_with() {
    use ldf::matching::cycle::{match_collection_dense, CycleParams};
    let (meshes, feats, pairs) = collection();
    let (m, f): (Vec<&Mesh>, Vec<&Features>) = (meshes.iter().collect(), feats.iter().collect());
    let (dp, cp) = (DenseParams::default(), CycleParams::default());
    let made = match_collection_dense(&m, &f, &pairs, &dp, &cp, &NoProgress).unwrap();
    let (direct, voted) = (
        shares_right(&made.direct, &meshes, &pairs),
        shares_right(&made.maps, &meshes, &pairs),
    );
    println!("direct maps within 0.05 D: {direct:.3?}");
    println!(
        "after the vote:            {voted:.3?} (points moved {:?})",
        made.voted
    );
    // Measured: five of the twenty direct maps are mostly wrong (10-21% right), three
    // of them are mended (95-100%); the two left start at shape 1, two of whose four
    // maps out are wrong and a third 80% right, so its compositions agree with them.
    let mended = direct
        .iter()
        .zip(&voted)
        .filter(|&(&d, &v)| d < 0.5 && v >= 0.9)
        .count();
    assert!(mended >= 2, "{mended} wrong maps mended");
    for (p, (&v, &d)) in voted.iter().zip(&direct).enumerate() {
        assert!(v >= d - 0.02, "pair {p}: {d} before the vote, {v} after");
    }
}

#[test]
fn the_vote_mends_one_wrong_map_among_right_ones() {
    use ldf::matching::cycle::{vote_dense_maps, CycleParams};
    let (meshes, feats, pairs) = collection();
    let (m, f): (Vec<&Mesh>, Vec<&Features>) = (meshes.iter().collect(), feats.iter().collect());
    let dp = DenseParams::default();
    // Right maps from true seeds (every 7th vertex), then pair 0 -> 1 made wrong: every
    // vertex sent 15 rings along the tube (about a third of it), nowhere right.
    let mut maps: Vec<DenseMap> = pairs
        .iter()
        .map(|&(x, y)| {
            let seeds: Vec<(u32, u32)> = (0..meshes[x].vertex_count() as u32)
                .step_by(7)
                .map(|v| (v, v))
                .collect();
            dense_map_from_seeds(&meshes[x], &meshes[y], &seeds, &dp, &NoProgress).unwrap()
        })
        .collect();
    let n = meshes[1].vertex_count() as u32;
    maps[0].target = (0..n).map(|v| (v + 15 * AROUND as u32) % n).collect();
    let before = shares_right(&maps, &meshes, &pairs);
    assert!(before[0] < 0.1, "the corrupted map is {} right", before[0]);
    let voted = vote_dense_maps(
        &m,
        &f,
        &pairs,
        &maps,
        &dp,
        &CycleParams::default(),
        &NoProgress,
    )
    .unwrap();
    // The rounds stop when one changes no map: voting the settled maps again changes none.
    assert!(
        voted.rounds < ldf::matching::cycle::DENSE_VOTE_ROUNDS,
        "{} rounds",
        voted.rounds
    );
    let again = vote_dense_maps(
        &m,
        &f,
        &pairs,
        &voted.maps,
        &dp,
        &CycleParams::default(),
        &NoProgress,
    )
    .unwrap();
    assert!(again.maps == voted.maps, "the settled maps moved again");
    assert_eq!(again.voted, vec![0; pairs.len()]);
    let after = shares_right(&voted.maps, &meshes, &pairs);
    println!(
        "corrupted pair {:.3} -> {:.3}; moved {:?}",
        before[0], after[0], voted.voted
    );
    assert!(
        after[0] >= 0.9,
        "the corrupted pair is {} right after the vote",
        after[0]
    );
    for (p, (&a, &b)) in after.iter().zip(&before).enumerate().skip(1) {
        assert!(a >= b - 0.02, "pair {p}: {b} before the vote, {a} after");
    }
}

#[test]
fn the_collection_of_dense_maps_is_checked_deterministic_and_cancellable() {
    use ldf::matching::cycle::{match_collection_dense, vote_dense_maps, CycleParams};
    let (meshes, feats, pairs) = collection();
    let (m, f): (Vec<&Mesh>, Vec<&Features>) = (meshes.iter().collect(), feats.iter().collect());
    let (dp, cp) = (DenseParams::default(), CycleParams::default());
    let run = |threads: usize| {
        on_threads(threads, || {
            match_collection_dense(&m, &f, &pairs, &dp, &cp, &NoProgress).unwrap()
        })
    };
    let (one, three) = (run(1), run(3));
    assert!(
        one.maps == three.maps && one.voted == three.voted,
        "1 and 3 threads differ"
    );

    let refused = |r: ldf::Result<ldf::matching::cycle::CollectionDenseMaps>, what: &str| match r {
        Err(Error::InvalidArgument(msg)) => println!("{what}: {msg}"),
        other => panic!("{what}: {:?}", other.map(|c| c.voted)),
    };
    refused(
        match_collection_dense(&m[..4], &f, &pairs, &dp, &cp, &NoProgress),
        "4 meshes, 5 feature sets",
    );
    refused(
        match_collection_dense(&m, &f, &[(0, 0)], &dp, &cp, &NoProgress),
        "a shape to itself",
    );
    refused(
        match_collection_dense(&m, &f, &[(0, 5)], &dp, &cp, &NoProgress),
        "a shape out of range",
    );
    let mut short = one.direct.clone();
    short[3].target.pop();
    refused(
        vote_dense_maps(&m, &f, &pairs, &short, &dp, &cp, &NoProgress),
        "a map of the wrong length",
    );
    refused(
        vote_dense_maps(&m, &f, &pairs[1..], &one.direct, &dp, &cp, &NoProgress),
        "more maps than pairs",
    );
    let bare = model()
        .extract_with(
            &meshes[2],
            None,
            &ExtractParams {
                kind: FeatureKind::Sihks,
                geometry: false,
                basis: false,
            },
            &NoProgress,
        )
        .unwrap();
    let mut f_bare = f.clone();
    f_bare[2] = &bare;
    refused(
        match_collection_dense(&m, &f_bare, &pairs, &dp, &cp, &NoProgress),
        "features without geometry",
    );
    for stop in [0.0, 0.3, 0.7] {
        let cancel = |x: f64| x < stop;
        match match_collection_dense(&m, &f, &pairs, &dp, &cp, &cancel) {
            Err(Error::Cancelled(_)) => {}
            other => panic!("cancel at {stop}: {:?}", other.map(|c| c.voted)),
        }
    }
}

// ---- the orientation-preserving start map -------------------------------------------

/// The share of `m`'s vertices right within 0.05 D and the share right only as the
/// mirror image (the symmetric tube's twin; vertices near the symmetry plane, right
/// both ways, do not count), against the identity numbering.
fn right_and_mirrored(m: &DenseMap, b: &Mesh, mirror: &[u32]) -> (f64, f64) {
    let strict = errors(m, b, |v| v);
    let mirrored = errors(m, b, |v| mirror[v as usize]);
    let mirror_only = strict
        .iter()
        .zip(&mirrored)
        .filter(|&(&s, &r)| r <= 0.05 && s > 0.05)
        .count() as f64
        / strict.len() as f64;
    (share(&strict, 0.05), mirror_only)
}

/// Seeds on every 7th vertex of a left-right symmetric tube, `mirrored_share` of them
/// (the first of each run of ten) sent to the mirror twin of their true image, the
/// rest right; the map from them with the plain seed fit and with the
/// orientation-preserving start map: (right, mirrored) shares of each.
fn mixed_seed_maps(mirrored_share: f64) -> ((f64, f64), (f64, f64)) {
    let a = tube([0.0; 3], &SYMMETRIC_BUMPS);
    let b = tube([30.0, -30.0, 25.0], &SYMMETRIC_BUMPS);
    let mirror = articulated_tube_mirror(RINGS, AROUND);
    let oriented = DenseParams {
        start: StartFit::Oriented(EnergyWeights::default()),
        ..DenseParams::default()
    };
    let seeds: Vec<(u32, u32)> = (0..a.vertex_count() as u32)
        .step_by(7)
        .enumerate()
        .map(|(i, v)| {
            if ((i % 10) as f64) < 10.0 * mirrored_share {
                (v, mirror[v as usize])
            } else {
                (v, v)
            }
        })
        .collect();
    let plain = dense_map_from_seeds(&a, &b, &seeds, &DenseParams::default(), &NoProgress).unwrap();
    let energy = dense_map_from_seeds(&a, &b, &seeds, &oriented, &NoProgress).unwrap();
    (
        right_and_mirrored(&plain, &b, &mirror),
        right_and_mirrored(&energy, &b, &mirror),
    )
}

#[test]
fn the_orientation_term_maps_a_symmetric_tube_right_side_right_from_mixed_seeds() {
    // Measured (right / mirrored within 0.05 D), default weights: seeds only 0.34 /
    // 0.66 at half the seeds mirrored and 0.33 / 0.67 from 70% on; oriented 1.00 / 0.00
    // up to 80% mirrored, 0.60 / 0.40 at 90% and 0.53 / 0.47 with every seed mirrored
    // (the seeds then outweigh the orientation term): asserted up to 80%.
    for mirrored_share in [0.5, 0.7, 0.8, 0.9, 1.0] {
        let ((p_right, p_mirror), (e_right, e_mirror)) = mixed_seed_maps(mirrored_share);
        println!(
            "{mirrored_share} mirrored: seeds only {p_right:.3} right, {p_mirror:.3} mirrored; \
             oriented {e_right:.3} right, {e_mirror:.3} mirrored"
        );
        if mirrored_share > 0.8 {
            continue;
        }
        assert!(p_right < 0.5 && p_mirror > 0.5, "the plain fit went right");
        assert!(e_right >= 0.9, "oriented: {e_right} right");
        assert!(e_mirror < 0.1, "oriented: {e_mirror} mirrored");
    }
}
