//! ZoomOut (src/matching/zoomout.rs) on shapes with known correspondence: two poses of
//! the articulated tube (same numbering, near-isometric), from sparse seeds that are
//! partly wrong; and its refusals of bad input.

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
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| zoomout(&basis(&a), &basis(&b), &seeds, &params).unwrap())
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
