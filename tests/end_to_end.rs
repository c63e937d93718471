//! End to end on generated shapes with known correspondence (articulated tubes in
//! several poses, same numbering): the tube family itself, the orientation test that
//! tells a reflection from a bend, the refinement that undoes mirrored matches on a
//! left-right symmetric tube, and a small model trained, saved, loaded and matched.

use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::matching::orient::{orientation_scores, refine, OrientParams};
use ldf::matching::{match_points, Match, MatchMethod, MatchParams};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::{
    articulated_tube_mirror, articulated_tube_with, TubeBump, ASYMMETRIC_BUMPS, SYMMETRIC_BUMPS,
};
use ldf::Mesh;

const RINGS: usize = 40;
const AROUND: usize = 24;

fn tube(degrees: [f64; 3], bumps: &[TubeBump]) -> Mesh {
    let (p, t) = articulated_tube_with(degrees.map(f64::to_radians), RINGS, AROUND, bumps);
    Mesh::new(&p, &t).unwrap()
}

fn reflected(mesh: &Mesh) -> Mesh {
    let p: Vec<f64> = mesh
        .positions()
        .iter()
        .flat_map(|q| [q[0], -q[1], q[2]])
        .collect();
    // A reflection reverses the corner order's orientation: swap two corners back.
    let t: Vec<u32> = mesh
        .triangles()
        .iter()
        .flat_map(|t| [t[0], t[2], t[1]])
        .collect();
    Mesh::new(&p, &t).unwrap()
}

#[test]
fn tubes_are_closed_outward_and_bend_near_isometrically() {
    let straight = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let bent = tube([40.0, -35.0, 30.0], &ASYMMETRIC_BUMPS);
    for m in [&straight, &bent] {
        assert!(m.report().is_closed_manifold(), "{:?}", m.report());
        assert!(m.report().is_untouched());
        assert!(m.signed_volume() > 0.0, "outward orientation");
        assert_eq!(m.vertex_count(), RINGS * AROUND + 2);
    }
    // Same edges, similar lengths: the bend stretches the joints' outer side a little.
    let rel: Vec<f64> = straight
        .edge_lengths()
        .iter()
        .zip(bent.edge_lengths())
        .map(|(a, b)| (b - a).abs() / a)
        .collect();
    let mean = rel.iter().sum::<f64>() / rel.len() as f64;
    let area = (bent.total_area() - straight.total_area()).abs() / straight.total_area();
    assert!(mean < 0.05, "mean relative edge-length change {mean}");
    assert!(area < 0.02, "relative area change {area}");
    // The mirror map of a symmetric tube is an involution that moves y to -y.
    let sym = tube([20.0, 10.0, -30.0], &SYMMETRIC_BUMPS);
    let map = articulated_tube_mirror(RINGS, AROUND);
    for (v, &w) in map.iter().enumerate() {
        assert_eq!(map[w as usize] as usize, v);
        let (p, q) = (sym.positions()[v], sym.positions()[w as usize]);
        assert!(
            (p[0] - q[0]).abs() < 1e-9 && (p[1] + q[1]).abs() < 1e-9 && (p[2] - q[2]).abs() < 1e-9
        );
    }
}

/// The SI-HKS at `points` with the geometry, and with the spectral basis (what ZoomOut
/// needs) when `basis`. (Where only the geometry is read, as by the orientation test,
/// the feature values do not matter.)
fn sihks_at(mesh: &Mesh, points: &[u32], model: &Model, basis: bool) -> Features {
    model
        .extract_with(
            mesh,
            Some(points),
            &ExtractParams {
                kind: FeatureKind::Sihks,
                geometry: true,
                basis,
            },
            &NoProgress,
        )
        .unwrap()
}

/// Point `i` of one shape matched to point `i` of the other, for `n` points.
fn identity(n: usize) -> Vec<Match> {
    (0..n as u32)
        .map(|i| Match {
            source: i,
            target: i,
            confidence: 1.0,
        })
        .collect()
}

/// The straight asymmetric tube, the same tube bent by `degrees`, a small model trained
/// on the straight one, and its 120 farthest point samples (the same vertices on both).
fn posed_pair(degrees: [f64; 3]) -> (Mesh, Mesh, Model, Vec<u32>) {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let b = tube(degrees, &ASYMMETRIC_BUMPS);
    let model = Model::train(&[&a], &small_params(), &NoProgress).unwrap();
    let points = a.farthest_points(120, 0).unwrap();
    (a, b, model, points)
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

/// Whether each match's target lies within 0.08 D (geodesic, on b) of the truth.
fn correct(
    matches: &[Match],
    a: &Features,
    b: &Features,
    truth: impl Fn(u32) -> u32,
    mesh_b: &Mesh,
) -> Vec<bool> {
    matches
        .iter()
        .map(|m| {
            let want = truth(a.vertices[m.source as usize]);
            let d =
                mesh_b.geodesic_distance(&[want]).unwrap()[b.vertices[m.target as usize] as usize];
            d <= 0.08 * b.diameter
        })
        .collect()
}

fn accuracy(
    matches: &[Match],
    a: &Features,
    b: &Features,
    truth: impl Fn(u32) -> u32,
    mesh_b: &Mesh,
) -> f64 {
    let right = correct(matches, a, b, truth, mesh_b);
    right.iter().filter(|&&r| r).count() as f64 / matches.len() as f64
}

#[test]
fn orientation_scores_tell_a_reflection_from_a_bend() {
    let a = tube([0.0; 3], &ASYMMETRIC_BUMPS);
    let bent = tube([35.0, -25.0, 30.0], &ASYMMETRIC_BUMPS);
    let mirror = reflected(&bent);
    let model = Model::train(&[&a], &small_params(), &NoProgress).unwrap();
    let points = a.farthest_points(120, 0).unwrap();
    let fa = sihks_at(&a, &points, &model, false);
    let identity = identity(points.len());
    let params = OrientParams::default();
    for (other, sign) in [(&bent, 1.0), (&mirror, -1.0)] {
        let fb = sihks_at(other, &points, &model, false);
        let s = orientation_scores(&fa.point_set(), &fb.point_set(), &identity, &params);
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        let agree = s.iter().filter(|&&x| x * sign > 0.5).count() as f64 / s.len() as f64;
        assert!(
            mean * sign > 0.8,
            "mean score {mean} (expected sign {sign})"
        );
        assert!(
            agree > 0.9,
            "{agree} of the matches with a clear score of sign {sign}"
        );
    }
}

#[test]
fn orientation_refinement_undoes_mirrored_matches_on_a_symmetric_tube() {
    let a = tube([0.0; 3], &SYMMETRIC_BUMPS);
    let b = tube([30.0, -30.0, 25.0], &SYMMETRIC_BUMPS);
    let model = Model::train(&[&a], &small_params(), &NoProgress).unwrap();
    let sihks = |m: &Mesh| {
        model
            .extract_with(
                m,
                None,
                &ExtractParams {
                    kind: FeatureKind::Sihks,
                    geometry: true,
                    basis: false,
                },
                &NoProgress,
            )
            .unwrap()
    };
    let (fa, fb) = (sihks(&a), sihks(&b));
    let mirror = articulated_tube_mirror(RINGS, AROUND);
    let run = |orient: Option<OrientParams>| {
        let params = MatchParams {
            method: MatchMethod::Spectral,
            orient,
            ..MatchParams::default()
        };
        let m = match_points(&fa.point_set(), &fb.point_set(), &params).unwrap();
        let strict = correct(&m, &fa, &fb, |v| v, &b);
        let mirrored = correct(&m, &fa, &fb, |v| mirror[v as usize], &b);
        let share = |x: usize| x as f64 / m.len() as f64;
        (
            share(strict.iter().filter(|&&r| r).count()),
            // Right only as the mirror image (points near the symmetry plane, right
            // both ways, do not count).
            share(
                strict
                    .iter()
                    .zip(&mirrored)
                    .filter(|&(&s, &r)| r && !s)
                    .count(),
            ),
        )
    };
    let (plain, plain_mirror) = run(None);
    let (refined, refined_mirror) = run(Some(OrientParams::default()));
    println!("strict / mirrored only: spectral {plain:.3} / {plain_mirror:.3}, refined {refined:.3} / {refined_mirror:.3}");
    assert!(
        plain_mirror > 0.1,
        "the case has mirrored matches to undo: {plain_mirror}"
    );
    assert!(refined > 0.9, "refined strict accuracy {refined}");
    assert!(
        refined > plain + 0.1 || plain > 0.9,
        "refinement {plain} -> {refined}"
    );
    assert!(refined_mirror < 0.05, "still mirrored: {refined_mirror}");
}

#[test]
fn a_small_model_matches_tube_poses_from_its_file() {
    let poses = [
        [0.0, 0.0, 0.0],
        [35.0, -20.0, 40.0],
        [-40.0, 30.0, 10.0],
        [20.0, 45.0, -35.0],
    ];
    let meshes: Vec<Mesh> = poses.iter().map(|&p| tube(p, &ASYMMETRIC_BUMPS)).collect();
    let model = Model::train(&[&meshes[0], &meshes[1]], &small_params(), &NoProgress).unwrap();
    let dir = std::env::temp_dir().join(format!("ldf-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tubes.ldf");
    model.save(&path).unwrap();
    let loaded = Model::load(&path).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let (a, b) = (&meshes[2], &meshes[3]);
    let fa = loaded.extract(a, None, &NoProgress).unwrap();
    let fb = loaded.extract(b, None, &NoProgress).unwrap();
    assert_eq!(
        fa,
        model.extract(a, None, &NoProgress).unwrap(),
        "the file gives the same features"
    );
    for (method, orient, floor) in [
        (MatchMethod::Raw, None, 0.25),
        (MatchMethod::Spectral, None, 0.3),
        (MatchMethod::Spectral, Some(OrientParams::default()), 0.8),
    ] {
        let params = MatchParams {
            method,
            orient: orient.clone(),
            ..MatchParams::default()
        };
        let m = match_points(&fa.point_set(), &fb.point_set(), &params).unwrap();
        let acc = accuracy(&m, &fa, &fb, |v| v, b);
        println!("{method:?} orient {}: {acc:.3}", orient.is_some());
        // Chance is about the share of the surface within 0.08 D of a point: a few %.
        assert!(
            acc > floor,
            "{method:?} (orient {}): {acc}",
            orient.is_some()
        );
    }
}

#[test]
fn extraction_geometry_is_the_same_from_the_cache_and_from_caller_points() {
    let mesh = tube([20.0, -10.0, 30.0], &ASYMMETRIC_BUMPS);
    let model = Model::train(&[&mesh], &small_params(), &NoProgress).unwrap();
    let own = model.extract(&mesh, None, &NoProgress).unwrap();
    // The same points given by the caller take the heat-solve path.
    let fresh = tube([20.0, -10.0, 30.0], &ASYMMETRIC_BUMPS);
    let given = model
        .extract(&fresh, Some(&own.vertices), &NoProgress)
        .unwrap();
    assert_eq!(own.data, given.data);
    let worst = own
        .distances
        .iter()
        .zip(&given.distances)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-5 * own.diameter, "distances differ by {worst}");
    assert_eq!(own.diameter, given.diameter);
    let n = own.len();
    for i in 0..n {
        assert_eq!(own.distances[i * n + i], 0.0);
        for j in 0..n {
            assert_eq!(own.distances[i * n + j], own.distances[j * n + i]);
        }
    }
}

#[test]
fn normals_are_outward_on_closed_meshes_and_follow_the_corners_on_open_ones() {
    let model = Model::train(
        &[&tube([0.0; 3], &ASYMMETRIC_BUMPS)],
        &small_params(),
        &NoProgress,
    )
    .unwrap();
    let params = ExtractParams {
        kind: FeatureKind::Sihks,
        geometry: true,
        basis: false,
    };
    // A closed tube with every triangle's corners reversed: still outward normals.
    let (p, t) = articulated_tube_with([0.0; 3], RINGS, AROUND, &ASYMMETRIC_BUMPS);
    let flipped: Vec<u32> = t.chunks_exact(3).flat_map(|c| [c[0], c[2], c[1]]).collect();
    for tri in [&t, &flipped] {
        let m = Mesh::new(&p, tri).unwrap();
        let f = model.extract_with(&m, None, &params, &NoProgress).unwrap();
        // Outward on a tube: away from the skeleton (the x axis when straight).
        let outward = f
            .positions
            .iter()
            .zip(&f.normals)
            .filter(|(q, n)| (q[1] * n[1] + q[2] * n[2]) > 0.0)
            .count();
        assert!(
            outward as f64 > 0.9 * f.len() as f64,
            "{outward} of {}",
            f.len()
        );
    }
    // An open grid keeps its corner order: counter-clockwise from +z means +z normals,
    // even bent so that the cone volume changes sign.
    let (mut gp, gt) = ldf::shapes::grid(20, 20, 1.0, 1.0);
    for q in gp.chunks_exact_mut(3) {
        q[2] = 2.0 * (q[0] - 0.5) * (q[0] - 0.5);
    }
    let g = Mesh::new(&gp, &gt).unwrap();
    let f = model.extract_with(&g, None, &params, &NoProgress).unwrap();
    assert!(f.normals.iter().all(|n| n[2] > 0.0));
}

#[test]
fn refinement_never_returns_a_map_worse_than_its_input() {
    // A perfect map in, with features that keep every point's true image out of its
    // re-matching candidates: each round can only move points away from the truth, and
    // the quality guard must hand the input back unchanged.
    let (a, b, model, points) = posed_pair([30.0, -20.0, 25.0]);
    let n = points.len();
    let (mut fa, mut fb) = (
        sihks_at(&a, &points, &model, false),
        sihks_at(&b, &points, &model, false),
    );
    // One feature each: point i of `a` sits next to point (i + n/2) mod n of `b`.
    fa.dim = 1;
    fa.data = (0..n).map(|i| i as f32).collect();
    fb.dim = 1;
    fb.data = (0..n).map(|t| ((t + n - n / 2) % n) as f32).collect();
    let identity = identity(n);
    let params = OrientParams {
        candidates: 4,
        ..OrientParams::default()
    };
    let refined = refine(&fa.point_set(), &fb.point_set(), &identity, &params).unwrap();
    assert_eq!(refined, identity);
    // The same features with the truth among the candidates: the map stays right.
    fb.data = fa.data.clone();
    let refined = refine(&fa.point_set(), &fb.point_set(), &identity, &params).unwrap();
    let kept = refined.iter().filter(|m| m.source == m.target).count();
    assert!(kept as f64 > 0.95 * n as f64, "{kept} of {n} kept");
}

/// ZoomOut from several starts ([`ZoomOutParams::flips`]) leaves a *turned* start's
/// basin: seeds that map the asymmetric tube end for end and round the other way (an
/// orientation-preserving map, so the orientation test cannot refuse it, and bending
/// is near-isometric, so only the varying radius and the bumps tell it from the truth)
/// stay turned under one ZoomOut and are put right by the pick among flipped starts.
#[test]
fn zoomout_from_flipped_starts_undoes_a_turned_start() {
    use ldf::matching::zoomout::{local_distortion, refine, ZoomOutParams};
    let (a, b, model, points) = posed_pair([30.0, -25.0, 20.0]);
    let (fa, fb) = (
        sihks_at(&a, &points, &model, true),
        sihks_at(&b, &points, &model, true),
    );
    let (pa, pb) = (fa.point_set(), fb.point_set());
    // Vertex 0 and the last are the poles, then rings of AROUND vertices.
    let last = (RINGS * AROUND + 1) as u32;
    let turned = |v: u32| -> u32 {
        match v {
            0 => last,
            v if v == last => 0,
            v => {
                let (i, j) = ((v as usize - 1) / AROUND, (v as usize - 1) % AROUND);
                (1 + (RINGS - 1 - i) * AROUND + (AROUND - j) % AROUND) as u32
            }
        }
    };
    // Each point to the point of b nearest to its turned image.
    let seeds: Vec<Match> = points
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let d = b.geodesic_distance(&[turned(v)]).unwrap();
            let target = (0..points.len())
                .min_by(|&x, &y| d[points[x] as usize].total_cmp(&d[points[y] as usize]))
                .unwrap();
            Match {
                source: i as u32,
                target: target as u32,
                confidence: 1.0,
            }
        })
        .collect();
    let identity = identity(points.len());
    let one = ZoomOutParams {
        k_end: 30,
        samples: 600,
        flips: 0,
        ..ZoomOutParams::default()
    };
    let eight = ZoomOutParams {
        flips: 3,
        ..one.clone()
    };
    // From right seeds, several starts keep the right map.
    let from_truth = refine(&pa, &pb, &identity, &eight).unwrap();
    let acc_truth = accuracy(&from_truth, &fa, &fb, |v| v, &b);
    assert!(acc_truth > 0.9, "from the truth, 8 starts: {acc_truth:.3}");
    // The candidates behind that pick (what ldf::matching::cycle picks from): every
    // start's result, the pick among the eligible ones, and it is refine's answer.
    let cands = ldf::matching::zoomout::refine_candidates(&pa, &pb, &identity, &eight).unwrap();
    assert_eq!((cands.results.len(), cands.eligible.len()), (8, 8));
    assert!(cands.eligible[cands.pick]);
    assert_eq!(cands.results[cands.pick], from_truth);
    let single = refine(&pa, &pb, &seeds, &one).unwrap();
    // The turn flips the sign of basis functions beyond the third here (3 flips, 8
    // starts, stay at 3%): all 5 non-constant functions of the start, 32 starts.
    let several = refine(
        &pa,
        &pb,
        &seeds,
        &ZoomOutParams {
            flips: 5,
            ..one.clone()
        },
    )
    .unwrap();
    let truth = |v: u32| v;
    let (acc_one, acc_several) = (
        accuracy(&single, &fa, &fb, truth, &b),
        accuracy(&several, &fa, &fb, truth, &b),
    );
    let (d_truth, d_turned) = (
        local_distortion(&pa, &pb, &identity).unwrap(),
        local_distortion(&pa, &pb, &seeds).unwrap(),
    );
    println!(
        "turned start: one ZoomOut {acc_one:.3}, 32 starts {acc_several:.3} within 0.08 D; \
         local distortion of the truth {d_truth:.4}, of the turned seeds {d_turned:.4}"
    );
    assert!(acc_one < 0.5, "one ZoomOut {acc_one:.3}");
    assert!(acc_several > 0.9, "32 starts {acc_several:.3}");
    assert!(d_truth < 0.5 * d_turned, "{d_truth} against {d_turned}");
    // The same point set against itself: no distortion at all.
    assert_eq!(local_distortion(&pa, &pa, &identity).unwrap(), 0.0);

    // Refusals: too many flips, flips reaching past the start's size, and flips without
    // the points' geometry.
    for bad in [
        ZoomOutParams {
            flips: 7,
            k_start: 10,
            ..one.clone()
        },
        ZoomOutParams {
            flips: 6,
            ..one.clone()
        },
    ] {
        let message = refine(&pa, &pb, &seeds, &bad).unwrap_err().to_string();
        assert!(message.contains("flips"), "{message}");
    }
    let bare = ldf::matching::PointSet::new(&fb.data, fb.dim)
        .with_surface(fb.basis.as_ref().unwrap().basis(), &fb.vertices);
    let flipped = ZoomOutParams { flips: 2, ..one };
    let message = refine(&pa, &bare, &seeds, &flipped)
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("distances") && message.contains("flips = 0"),
        "{message}"
    );
    // local_distortion refuses the same bare set, and a match naming no point.
    let bare_message = local_distortion(&pa, &bare, &identity)
        .unwrap_err()
        .to_string();
    assert!(bare_message.contains("distances"), "{bare_message}");
    let beyond = [Match {
        source: 0,
        target: points.len() as u32,
        confidence: 1.0,
    }];
    let range_message = local_distortion(&pa, &pb, &beyond).unwrap_err().to_string();
    assert!(range_message.contains("out of range"), "{range_message}");
}

/// Cycle-consistent matching over three poses of the asymmetric tube (every ordered
/// pair, ZoomOut from 32 starts): each map right, the picks settled; a pair started on
/// a wrong candidate put right by the others; a cancel from the progress callback
/// stops it with `Cancelled`; matching without several starts, or naming a shape that
/// is not there, is refused.
#[test]
fn cycle_consistent_matching_over_three_tube_poses() {
    use ldf::matching::cycle::{consistent_picks, match_collection, CycleParams, PairCandidates};
    use ldf::matching::zoomout::ZoomOutParams;
    let (a, b, model, points) = posed_pair([30.0, -25.0, 20.0]);
    let c = tube([-20.0, 35.0, -15.0], &ASYMMETRIC_BUMPS);
    let meshes = [&a, &b, &c];
    let features: Vec<Features> = meshes
        .iter()
        .map(|m| sihks_at(m, &points, &model, true))
        .collect();
    let sets: Vec<_> = features.iter().map(|f| f.point_set()).collect();
    let pairs: Vec<(usize, usize)> = (0..3)
        .flat_map(|x| (0..3).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect();
    let params = MatchParams {
        method: MatchMethod::Raw,
        orient: Some(OrientParams::default()),
        zoomout: Some(ZoomOutParams {
            k_end: 30,
            samples: 600,
            flips: 5,
            ..ZoomOutParams::default()
        }),
        ..MatchParams::default()
    };
    let found =
        match_collection(&sets, &pairs, &params, &CycleParams::default(), &NoProgress).unwrap();
    assert_eq!(found.maps.len(), pairs.len());
    assert_eq!(found.picks.changed.last(), Some(&0));
    for (p, &(x, y)) in pairs.iter().enumerate() {
        assert_eq!(found.candidates[p].results.len(), 32);
        // One shape between: two images per point, too few for the vote to change one.
        assert_eq!(
            found.maps[p], found.candidates[p].results[found.picks.picks[p]],
            "{x} -> {y}"
        );
        let acc = accuracy(&found.maps[p], &features[x], &features[y], |v| v, meshes[y]);
        assert!(acc > 0.9, "{x} -> {y}: {acc:.3}");
    }
    // Started from the worst eligible candidate for 0 -> 1, the other two shapes put it
    // right.
    let acc_of = |p: usize, k: usize| {
        let (x, y) = pairs[p];
        accuracy(
            &found.candidates[p].results[k],
            &features[x],
            &features[y],
            |v| v,
            meshes[y],
        )
    };
    let c0 = &found.candidates[0];
    let worst = (0..c0.results.len())
        .filter(|&k| c0.eligible[k])
        .min_by(|&i, &j| acc_of(0, i).total_cmp(&acc_of(0, j)))
        .unwrap();
    assert!(acc_of(0, worst) < 0.5);
    let given: Vec<PairCandidates> = pairs
        .iter()
        .zip(&found.candidates)
        .enumerate()
        .map(|(p, (&(from, to), c))| PairCandidates {
            from,
            to,
            results: &c.results,
            eligible: &c.eligible,
            pick: if p == 0 { worst } else { c.pick },
        })
        .collect();
    let picks = consistent_picks(&sets, &given, &CycleParams::default()).unwrap();
    assert!(acc_of(0, picks.picks[0]) > 0.9, "{picks:?}");
    let cancelled = match_collection(
        &sets,
        &pairs,
        &params,
        &CycleParams::default(),
        &|_: f64| false,
    );
    assert!(
        matches!(cancelled, Err(ldf::Error::Cancelled(_))),
        "{cancelled:?}"
    );
    let one_start = MatchParams {
        zoomout: Some(ZoomOutParams::default()),
        ..params.clone()
    };
    // From one start: each pair's own map (the vote then has too few images here).
    let single = match_collection(
        &sets,
        &pairs,
        &one_start,
        &CycleParams::default(),
        &NoProgress,
    )
    .unwrap();
    for (p, &(x, y)) in pairs.iter().enumerate() {
        let own = match_points(&sets[x], &sets[y], &one_start).unwrap();
        assert_eq!(single.maps[p], own, "{x} -> {y}");
        assert_eq!(single.candidates[p].results.len(), 1);
    }
    assert_eq!(single.picks.picks, vec![0; pairs.len()]);
    let refused = match_collection(
        &sets,
        &[(0, 3)],
        &params,
        &CycleParams::default(),
        &NoProgress,
    )
    .unwrap_err();
    assert!(
        refused.message().contains("out of range"),
        "{}",
        refused.message()
    );
}

/// Five poses of the asymmetric tube, raw + orientation matches (no ZoomOut, so maps
/// with errors left to correct), every ordered pair: three shapes between each pair,
/// four images per point, enough for the vote to overrule a direct image.
#[test]
fn the_collection_call_votes_through_five_tube_poses() {
    use ldf::matching::cycle::{match_collection, vote_maps, CycleParams};
    let (a, b, model, points) = posed_pair([30.0, -25.0, 20.0]);
    let others = [
        [-20.0, 35.0, -15.0],
        [40.0, 10.0, -30.0],
        [-35.0, -20.0, 25.0],
    ];
    let rest: Vec<Mesh> = others.iter().map(|&d| tube(d, &ASYMMETRIC_BUMPS)).collect();
    let meshes: Vec<&Mesh> = [&a, &b].into_iter().chain(&rest).collect();
    let features: Vec<Features> = meshes
        .iter()
        .map(|m| sihks_at(m, &points, &model, false))
        .collect();
    let sets: Vec<_> = features.iter().map(|f| f.point_set()).collect();
    let n = meshes.len();
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|x| (0..n).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect();
    let params = MatchParams {
        method: MatchMethod::Raw,
        orient: Some(OrientParams::default()),
        ..MatchParams::default()
    };
    let own: Vec<Vec<Match>> = pairs
        .iter()
        .map(|&(x, y)| match_points(&sets[x], &sets[y], &params).unwrap())
        .collect();
    let run = |cycle: &CycleParams| {
        match_collection(&sets, &pairs, &params, cycle, &NoProgress)
            .unwrap()
            .maps
    };
    // Without the vote: each pair's own map; with it: the vote on those maps.
    let off = CycleParams {
        vote_rounds: 0,
        ..CycleParams::default()
    };
    assert_eq!(run(&off), own);
    let voted = run(&CycleParams::default());
    assert_eq!(
        voted,
        vote_maps(&sets, &pairs, &own, &CycleParams::default()).unwrap()
    );
    let mean = |maps: &[Vec<Match>]| {
        pairs
            .iter()
            .zip(maps)
            .map(|(&(x, y), m)| accuracy(m, &features[x], &features[y], |v| v, meshes[y]))
            .sum::<f64>()
            / pairs.len() as f64
    };
    let (before, after) = (mean(&own), mean(&voted));
    let moved = own
        .iter()
        .zip(&voted)
        .flat_map(|(o, v)| o.iter().zip(v))
        .filter(|(o, v)| o.target != v.target)
        .count();
    println!("raw + orientation {before:.3}, after the vote {after:.3}, {moved} images moved");
    assert!(moved > 0, "the vote changed no image");
    assert!(after >= before, "the vote lost: {before:.3} -> {after:.3}");
}
