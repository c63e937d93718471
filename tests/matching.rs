//! Matching on synthetic point sets with known correspondence: raw nearest features,
//! mutual filtering, spectral matching recovering a map that the features alone get
//! wrong, mirror-symmetric pairs, determinism across thread counts, and bad input.

use crate::threads::on_threads;
use ldf::matching::raw::raw_matches;
use ldf::matching::spectral::{spectral_matches, SpectralParams};
use ldf::matching::symmetry::symmetric_pairs;
use ldf::matching::{match_points, MatchMethod, MatchParams, PointSet};
use ldf::Error;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-12), self.next());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// `n` points in the unit square, their Euclidean distances (a flat surface's
/// geodesics), and a permutation.
struct Scene {
    xy: Vec<[f64; 2]>,
    perm: Vec<usize>,
}

fn scene(n: usize, seed: u64) -> Scene {
    let mut r = Rng(seed);
    let xy = (0..n).map(|_| [r.next(), r.next()]).collect();
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = (r.next() * (i + 1) as f64) as usize;
        perm.swap(i, j.min(i));
    }
    Scene { xy, perm }
}

fn distances(xy: &[[f64; 2]]) -> Vec<f64> {
    let n = xy.len();
    let mut d = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            d[i * n + j] = ((xy[i][0] - xy[j][0]).powi(2) + (xy[i][1] - xy[j][1]).powi(2)).sqrt();
        }
    }
    d
}

/// Features: a smooth function of position plus noise of size `noise`.
fn features(xy: &[[f64; 2]], noise: f64, r: &mut Rng) -> Vec<f32> {
    xy.iter()
        .flat_map(|p| {
            [
                (p[0] + noise * r.normal()) as f32,
                (p[1] + noise * r.normal()) as f32,
                ((3.0 * p[0]).sin() * (2.0 * p[1]).cos() + noise * r.normal()) as f32,
            ]
        })
        .collect()
}

/// Shape B holds A's points in the order `perm` (B's point k is A's point perm[k]).
fn shapes(s: &Scene, noise: f64, seed: u64) -> (Vec<f32>, Vec<f64>, Vec<f32>, Vec<f64>) {
    let mut r = Rng(seed);
    let fa = features(&s.xy, noise, &mut r);
    let xy_b: Vec<[f64; 2]> = s.perm.iter().map(|&i| s.xy[i]).collect();
    let fb = features(&xy_b, noise, &mut r);
    (fa, distances(&s.xy), fb, distances(&xy_b))
}

fn accuracy(matches: &[ldf::matching::Match], perm: &[usize]) -> f64 {
    let mut inverse = vec![0usize; perm.len()];
    for (k, &i) in perm.iter().enumerate() {
        inverse[i] = k;
    }
    matches
        .iter()
        .filter(|m| inverse[m.source as usize] == m.target as usize)
        .count() as f64
        / matches.len().max(1) as f64
}

fn set<'a>(f: &'a [f32], d: &'a [f64]) -> PointSet<'a> {
    PointSet::new(f, 3).with_distances(d, 2f64.sqrt())
}

#[test]
fn raw_matching_recovers_a_permutation_from_clean_features() {
    let s = scene(200, 1);
    let (fa, da, fb, db) = shapes(&s, 1e-4, 2);
    let m = raw_matches(&set(&fa, &da), &set(&fb, &db), false).unwrap();
    assert_eq!(m.len(), 200);
    assert_eq!(accuracy(&m, &s.perm), 1.0);
    assert!(m.iter().all(|x| (0.0..=1.0).contains(&x.confidence)));
    // Noisy features: mutual pairs are fewer and more often right than all pairs.
    let (fa, da, fb, db) = shapes(&s, 0.03, 3);
    let all = raw_matches(&set(&fa, &da), &set(&fb, &db), false).unwrap();
    let mutual = raw_matches(&set(&fa, &da), &set(&fb, &db), true).unwrap();
    println!(
        "raw: {:.3} of {}; mutual: {:.3} of {}",
        accuracy(&all, &s.perm),
        all.len(),
        accuracy(&mutual, &s.perm),
        mutual.len()
    );
    assert!(mutual.len() < all.len());
    assert!(accuracy(&mutual, &s.perm) > accuracy(&all, &s.perm));
}

#[test]
fn spectral_matching_fixes_what_ambiguous_features_get_wrong() {
    let s = scene(150, 4);
    let (fa, da, fb, db) = shapes(&s, 0.04, 5);
    let (a, b) = (set(&fa, &da), set(&fb, &db));
    let raw = accuracy(&raw_matches(&a, &b, false).unwrap(), &s.perm);
    let m = spectral_matches(&a, &b, &SpectralParams::default()).unwrap();
    assert_eq!(m.len(), 150);
    let mut targets: Vec<u32> = m
        .iter()
        .filter(|x| x.confidence > 0.0)
        .map(|x| x.target)
        .collect();
    let taken = targets.len();
    targets.sort_unstable();
    targets.dedup();
    assert_eq!(targets.len(), taken, "one-to-one");
    let spectral = accuracy(&m, &s.perm);
    println!("raw {raw:.3}, spectral {spectral:.3}");
    assert!(raw < 0.8, "the test needs ambiguous features: raw {raw}");
    assert!(
        spectral > 0.85 && spectral > raw + 0.3,
        "spectral {spectral}, raw {raw}"
    );
}

#[test]
fn spectral_matching_is_the_same_whatever_the_thread_count() {
    let s = scene(100, 6);
    let (fa, da, fb, db) = shapes(&s, 0.04, 7);
    let run = |t: usize| {
        on_threads(t, || {
            spectral_matches(&set(&fa, &da), &set(&fb, &db), &SpectralParams::default()).unwrap()
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}

#[test]
fn mirror_symmetric_points_pair_up() {
    // Points and their mirror images across x = 0.5, with features that cannot tell
    // left from right (an intrinsic descriptor's blindness), plus a little noise.
    let mut r = Rng(8);
    let half: Vec<[f64; 2]> = (0..60)
        .map(|_| [0.05 + 0.38 * r.next(), r.next()])
        .collect();
    let xy: Vec<[f64; 2]> = half
        .iter()
        .cloned()
        .chain(half.iter().map(|p| [1.0 - p[0], p[1]]))
        .collect();
    let f: Vec<f32> = xy
        .iter()
        .flat_map(|p| {
            let u = (p[0] - 0.5).abs();
            [
                (u + 0.002 * r.normal()) as f32,
                (p[1] + 0.002 * r.normal()) as f32,
                ((5.0 * u).cos() * p[1]) as f32,
            ]
        })
        .collect();
    let d = distances(&xy);
    let pairs = symmetric_pairs(&set(&f, &d), 0.05).unwrap();
    let right = pairs
        .iter()
        .filter(|m| m.target as usize == m.source as usize + 60)
        .count();
    println!(
        "{} pairs, {right} correct of 60 mirrored pairs",
        pairs.len()
    );
    assert!(right >= 50 && right as f64 >= 0.9 * pairs.len() as f64);
}

#[test]
fn bad_input_is_refused() {
    let s = scene(20, 9);
    let (fa, da, fb, db) = shapes(&s, 0.01, 10);
    let bad = |r: ldf::Result<Vec<ldf::matching::Match>>| {
        assert!(matches!(r, Err(Error::InvalidArgument(_))), "{r:?}")
    };
    let a = set(&fa, &da);
    let b2 = PointSet {
        dim: 2,
        features: &fb[..40],
        ..set(&fb, &db)
    };
    bad(raw_matches(&a, &b2, false));
    let mut nan = fa.clone();
    nan[5] = f32::NAN;
    bad(raw_matches(&set(&nan, &da), &set(&fb, &db), false));
    bad(raw_matches(&set(&[], &[]), &set(&fb, &db), false));
    bad(spectral_matches(
        &set(&fa, &da[..10]),
        &set(&fb, &db),
        &SpectralParams::default(),
    ));
    bad(spectral_matches(
        &PointSet { diameter: 0.0, ..a },
        &set(&fb, &db),
        &SpectralParams::default(),
    ));
    for p in [
        SpectralParams {
            candidates: 0,
            ..SpectralParams::default()
        },
        SpectralParams {
            sigma: 0.0,
            ..SpectralParams::default()
        },
        SpectralParams {
            min_confidence: 1.0,
            ..SpectralParams::default()
        },
    ] {
        bad(spectral_matches(&a, &set(&fb, &db), &p));
        // Refused whichever method runs, not only once spectral matching is chosen.
        bad(match_points(
            &a,
            &set(&fb, &db),
            &MatchParams {
                method: MatchMethod::Raw,
                spectral: p.clone(),
                orient: None,
                zoomout: None,
            },
        ));
    }
    bad(symmetric_pairs(&a, 1.0));
    let mut neg = da.clone();
    neg[3] = -1.0;
    bad(symmetric_pairs(&set(&fa, &neg), 0.05));
}

#[test]
fn wide_features_match_exactly_as_brute_force() {
    // 64 columns take the screened (matrix product) path; the result must be the exact
    // nearest neighbour, ties and all, with the exact distance ratio as confidence.
    let (na, nb, dim) = (150usize, 170usize, 64usize);
    let mut state = 12345u64;
    let mut next = || {
        state = ldf::geodesic::sampling::splitmix64(state);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let fa: Vec<f32> = (0..na * dim).map(|_| next()).collect();
    let mut fb: Vec<f32> = (0..nb * dim).map(|_| next()).collect();
    // Two identical rows in b: the lower index must win the tie.
    let dup = fb[5 * dim..6 * dim].to_vec();
    fb[9 * dim..10 * dim].copy_from_slice(&dup);
    let (a, b) = (PointSet::new(&fa, dim), PointSet::new(&fb, dim));
    let got = raw_matches(&a, &b, false).unwrap();
    for (i, m) in got.iter().enumerate() {
        let d = |j: usize| -> f64 {
            (0..dim)
                .map(|c| {
                    let x = (fa[i * dim + c] - fb[j * dim + c]) as f64;
                    x * x
                })
                .sum()
        };
        let mut order: Vec<usize> = (0..nb).collect();
        order.sort_by(|&x, &y| d(x).total_cmp(&d(y)).then(x.cmp(&y)));
        assert_eq!(m.target as usize, order[0], "row {i}");
        let want = 1.0 - (d(order[0]) / d(order[1])).sqrt();
        assert!(
            (m.confidence - want.clamp(0.0, 1.0)).abs() < 1e-12,
            "row {i}"
        );
    }
    // Row 5's own copy in a finds 5, not 9.
    let q = PointSet::new(&dup, dim);
    assert_eq!(raw_matches(&q, &b, false).unwrap()[0].target, 5);
}
