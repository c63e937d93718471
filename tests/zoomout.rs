//! ZoomOut (src/matching/zoomout.rs) on shapes with known correspondence: two poses of
//! the articulated tube (same numbering, near-isometric), from sparse seeds that are
//! partly wrong; and its refusals of bad input.

use crate::threads::on_threads;
use ldf::matching::zoomout::{zoomout, Basis, FunctionalMap, ZoomOutParams};
use ldf::shapes::articulated_tube;
use ldf::Mesh;

const K: usize = 40;

struct Shape {
    mesh: Mesh,
    vectors: Vec<f64>,
    mass: Vec<f64>,
}

fn shape(angles: [f64; 3]) -> Shape {
    let (p, t) = articulated_tube(angles, 48, 16);
    let mesh = Mesh::new(&p, &t).unwrap();
    let spectrum = mesh.spectrum(K).unwrap();
    let vectors = spectrum.eigenvectors.clone();
    let mass = mesh.operators().mass.clone();
    Shape {
        mesh,
        vectors,
        mass,
    }
}

fn basis(s: &Shape) -> Basis<'_> {
    Basis {
        eigenvectors: &s.vectors,
        width: K,
        mass: &s.mass,
    }
}

/// Fraction of `images` (of vertices `0..n` of the first pose) within `tol` (Euclidean,
/// on the second pose) of the true image, the same vertex.
fn within(b: &Shape, images: &[u32], tol: f64) -> f64 {
    let p = b.mesh.positions();
    let ok = images
        .iter()
        .enumerate()
        .filter(|&(i, &y)| {
            let (u, v) = (p[i], p[y as usize]);
            let d2: f64 = (0..3).map(|c| (u[c] - v[c]).powi(2)).sum();
            d2.sqrt() <= tol
        })
        .count();
    ok as f64 / images.len() as f64
}

/// Every 13th vertex matched to itself, and every third of those instead to a vertex
/// a quarter of the mesh away (wrong by about a quarter of the tube's length).
fn noisy_seeds(n: usize) -> Vec<(u32, u32)> {
    (0..n)
        .step_by(13)
        .enumerate()
        .map(|(j, v)| {
            let target = if j % 3 == 0 { (v + n / 4) % n } else { v };
            (v as u32, target as u32)
        })
        .collect()
}

#[test]
fn zoomout_turns_partly_wrong_seeds_into_an_accurate_dense_map() {
    let a = shape([0.3, -0.5, 0.4]);
    let b = shape([-0.4, 0.6, -0.2]);
    let n = a.mass.len();
    let seeds = noisy_seeds(n);
    let params = ZoomOutParams {
        k_end: K,
        samples: 400,
        ..ZoomOutParams::default()
    };
    let all: Vec<u32> = (0..n as u32).collect();
    // Tolerance: about two edge lengths of the 48 x 16 tube (length 4).
    let tol = 0.2;
    let map = zoomout(&basis(&a), &basis(&b), &seeds, &params).unwrap();
    assert_eq!(map.k, K);
    let refined = within(
        &b,
        &map.map_points(&basis(&a), &basis(&b), &all).unwrap(),
        tol,
    );
    // The same seeds fitted at the full size at once, without the iterations: the wrong
    // third of the seeds spoils it.
    let direct = FunctionalMap::fit_seeds(&basis(&a), &basis(&b), &seeds, K).unwrap();
    let direct = within(
        &b,
        &direct.map_points(&basis(&a), &basis(&b), &all).unwrap(),
        tol,
    );
    println!("within {tol}: ZoomOut {refined:.3}, direct fit {direct:.3}");
    assert!(refined >= 0.95, "ZoomOut map: {refined:.3} within {tol}");
    assert!(
        direct < refined,
        "direct fit {direct:.3} vs ZoomOut {refined:.3}"
    );
}

#[test]
fn zoomout_is_deterministic_whatever_the_thread_count() {
    let a = shape([0.3, -0.5, 0.4]);
    let b = shape([-0.4, 0.6, -0.2]);
    let seeds = noisy_seeds(a.mass.len());
    let params = ZoomOutParams {
        k_end: 20,
        samples: 300,
        ..ZoomOutParams::default()
    };
    let run = |threads: usize| {
        on_threads(threads, || {
            zoomout(&basis(&a), &basis(&b), &seeds, &params).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn zoomout_refuses_bad_input() {
    let a = shape([0.0, 0.0, 0.0]);
    let n = a.mass.len() as u32;
    let p = ZoomOutParams::default();
    let ok = [(0u32, 0u32), (5, 5), (9, 9)];
    let err = |b: &Basis, seeds: &[(u32, u32)], p: &ZoomOutParams| {
        zoomout(&basis(&a), b, seeds, p).unwrap_err().to_string()
    };
    assert!(err(&basis(&a), &[], &p).contains("at least one seed"));
    assert!(err(&basis(&a), &[(0, n)], &p).contains("out of range"));
    let big = ZoomOutParams {
        k_end: K + 1,
        ..p.clone()
    };
    assert!(err(&basis(&a), &ok, &big).contains("needs that many eigenvectors"));
    for bad in [
        ZoomOutParams {
            k_start: 0,
            ..p.clone()
        },
        ZoomOutParams {
            k_start: 30,
            k_end: 20,
            ..p.clone()
        },
        ZoomOutParams {
            step: 0,
            ..p.clone()
        },
        ZoomOutParams {
            samples: 0,
            ..p.clone()
        },
    ] {
        assert!(
            zoomout(&basis(&a), &basis(&a), &ok, &bad).is_err(),
            "{bad:?}"
        );
    }
    let mut mass = a.mass.clone();
    mass[3] = f64::NAN;
    let nan_mass = Basis {
        mass: &mass,
        ..basis(&a)
    };
    assert!(err(&nan_mass, &ok, &p).contains("not finite and positive"));
    let mut vectors = a.vectors.clone();
    vectors[7] = f64::INFINITY;
    let inf = Basis {
        eigenvectors: &vectors,
        ..basis(&a)
    };
    assert!(err(&inf, &ok, &p).contains("not finite"));
    let short = Basis {
        eigenvectors: &a.vectors[1..],
        ..basis(&a)
    };
    assert!(err(&short, &ok, &p).contains("eigenvector values"));
    let map = zoomout(
        &basis(&a),
        &basis(&a),
        &ok,
        &ZoomOutParams { k_end: 10, ..p },
    )
    .unwrap();
    assert!(map
        .map_points(&basis(&a), &basis(&a), &[n])
        .unwrap_err()
        .to_string()
        .contains("out of range"));
}

/// Through `match_points`: raw matches of every 7th vertex by a feature that is the
/// vertex's own number (so the raw map is the identity) except on a third of the points,
/// whose features are swapped with a point a quarter of the list away; ZoomOut after the
/// raw matches puts nearly all of them back.
#[test]
fn match_points_with_zoomout_repairs_wrong_raw_matches() {
    use ldf::matching::{match_points, MatchMethod, MatchParams, PointSet};
    let a = shape([0.3, -0.5, 0.4]);
    let b = shape([-0.4, 0.6, -0.2]);
    let points: Vec<u32> = (0..a.mass.len() as u32).step_by(7).collect();
    let m = points.len();
    let fa: Vec<f32> = (0..m).map(|i| i as f32).collect();
    let fb: Vec<f32> = (0..m)
        .map(|i| {
            if i % 3 == 0 {
                ((i + m / 4) % m) as f32
            } else {
                i as f32
            }
        })
        .collect();
    let pa = PointSet::new(&fa, 1).with_surface(basis(&a), &points);
    let pb = PointSet::new(&fb, 1).with_surface(basis(&b), &points);
    let mut params = MatchParams {
        method: MatchMethod::Raw,
        orient: None,
        zoomout: None,
        ..MatchParams::default()
    };
    let right = |matches: &[ldf::matching::Match]| {
        matches.iter().filter(|x| x.source == x.target).count() as f64 / m as f64
    };
    let raw = right(&match_points(&pa, &pb, &params).unwrap());
    // One start: these point sets carry no geometry to pick among several by.
    params.zoomout = Some(ZoomOutParams {
        k_end: 30,
        samples: 400,
        flips: 0,
        ..ZoomOutParams::default()
    });
    let refined = match_points(&pa, &pb, &params).unwrap();
    assert_eq!(refined.len(), m);
    assert!(refined
        .iter()
        .enumerate()
        .all(|(i, x)| x.source == i as u32 && (0.0..=1.0).contains(&x.confidence)));
    let zoomed = right(&refined);
    println!("raw {raw:.3}, raw + ZoomOut {zoomed:.3} of {m} points on the true point");
    assert!(raw < 0.7, "raw {raw:.3}");
    assert!(zoomed >= 0.9, "raw + ZoomOut {zoomed:.3}");

    // Refusals: a shape without its basis, a basis whose point list is not the points'.
    let bare = PointSet::new(&fb, 1);
    let message = match_points(&pa, &bare, &params).unwrap_err().to_string();
    assert!(message.contains("bases"), "{message}");
    let short = PointSet::new(&fb, 1).with_surface(basis(&b), &points[1..]);
    let message = match_points(&pa, &short, &params).unwrap_err().to_string();
    assert!(message.contains("point vertices"), "{message}");
}

#[test]
fn zoomout_from_and_map_points_to_refuse_bad_input() {
    use ldf::matching::zoomout::zoomout_from;
    let a = shape([0.0, 0.0, 0.0]);
    let p = ZoomOutParams {
        k_end: 10,
        ..ZoomOutParams::default()
    };
    let map = zoomout(&basis(&a), &basis(&a), &[(0, 0), (5, 5), (9, 9)], &p).unwrap();
    for bad in [
        FunctionalMap { k: 0, c: vec![] },
        FunctionalMap {
            k: 11,
            c: vec![0.0; 121],
        },
        FunctionalMap {
            k: 3,
            c: vec![0.0; 8],
        },
    ] {
        let message = zoomout_from(&basis(&a), &basis(&a), &bad, &p)
            .unwrap_err()
            .to_string();
        assert!(message.contains("start map"), "{message}");
    }
    let n = a.mass.len() as u32;
    let err = |candidates: &[u32]| {
        map.map_points_to(&basis(&a), &basis(&a), &[0, 1], candidates)
            .unwrap_err()
            .to_string()
    };
    assert!(err(&[]).contains("no candidate"));
    assert!(err(&[0, n]).contains("out of range"));
    // A valid call answers with indices into the candidates.
    let images = map
        .map_points_to(&basis(&a), &basis(&a), &[0, 1], &[7, 0, 1])
        .unwrap();
    assert!(images.iter().all(|&j| j < 3));
}
