//! Codebook and LGA-BoF: the exact sum against a brute-force evaluation of the paper's
//! formula, the default anchor estimate against the exact sum, invariances, stability
//! under remeshing (area-weighted against plain), determinism, the codebook file (round
//! trip, refused and fuzzed files), and bad input.

use crate::threads::on_threads;
use ldf::codebook::descriptor::DescriptorKind;
use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::{Codebook, CodebookParams};
use ldf::container::{TensorData, TensorFile};
use ldf::lgabof::{bof_len, lgabof, BofWeighting, LgaBofParams};
use ldf::progress::NoProgress;
use ldf::shapes::{grid, icosphere};
use ldf::{Error, Mesh};

/// An ellipsoid with bumps: no symmetry, so descriptors and balls vary over it.
fn bumpy(sub: usize) -> (Vec<f64>, Vec<u32>) {
    let (mut p, t) = icosphere(sub);
    for v in p.chunks_exact_mut(3) {
        let s = 1.0 + 0.12 * (3.0 * v[0]).sin() * (2.0 * v[1]).cos() + 0.08 * (4.0 * v[2]).sin();
        v[0] *= s;
        v[1] *= 0.7 * s;
        v[2] *= 0.5 * s;
    }
    (p, t)
}

fn mesh_of((p, t): (Vec<f64>, Vec<u32>)) -> Mesh {
    Mesh::new(&p, &t).unwrap()
}

/// Deterministic positive soft assignments, rows summing to 1.
fn synthetic_theta(n: usize, k: usize) -> Vec<f64> {
    let mut theta = Vec::with_capacity(n * k);
    for v in 0..n {
        let row: Vec<f64> = (0..k)
            .map(|c| 0.05 + ((v * 7 + c * 13) % 17) as f64 / 17.0)
            .collect();
        let s: f64 = row.iter().sum();
        theta.extend(row.iter().map(|x| x / s));
    }
    theta
}

fn rel_frobenius(a: &[f32], b: &[f32]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum();
    let den: f64 = b.iter().map(|y| (*y as f64).powi(2)).sum();
    (num / den).sqrt()
}

fn exact() -> LgaBofParams {
    LgaBofParams {
        nodes_per_ball: None,
        ..LgaBofParams::default()
    }
}

#[test]
fn exact_sum_equals_the_papers_formula_evaluated_by_brute_force() {
    let mesh = mesh_of(bumpy(2));
    let (n, k) = (mesh.vertex_count(), 5);
    let theta = synthetic_theta(n, k);
    let diameter = mesh.geodesic_diameter(&NoProgress).unwrap();
    let points = [0u32, 17, 60, 101, 150];
    let mass = &mesh.operators().mass;
    let geo = mesh.local_geodesics();
    let fields: Vec<Vec<f64>> = (0..n as u32)
        .map(|v| geo.distances(&[v]).unwrap())
        .collect();
    for weighting in [BofWeighting::Area, BofWeighting::Plain] {
        let params = LgaBofParams {
            weighting,
            ..exact()
        };
        let got = lgabof(&mesh, &theta, k, diameter, &points, &params).unwrap();
        for (pi, &p) in points.iter().enumerate() {
            let r = params.radius * diameter;
            let ball: Vec<usize> = (0..n).filter(|&v| fields[p as usize][v] <= r).collect();
            let w = |v: usize| match weighting {
                BofWeighting::Area => mass[v],
                BofWeighting::Plain => 1.0,
            };
            let kern = |g: f64| (-params.k_gd * g / diameter).exp();
            let mut v_mat = vec![0.0; k * k];
            for &i in &ball {
                for &j in &ball {
                    let g = 0.5 * (kern(fields[j][i]) + kern(fields[i][j]));
                    for a in 0..k {
                        for b in 0..k {
                            v_mat[a * k + b] +=
                                w(i) * w(j) * theta[i * k + a] * theta[j * k + b] * g;
                        }
                    }
                }
            }
            let mut upper = Vec::new();
            for a in 0..k {
                for b in a..k {
                    upper.push(v_mat[a * k + b]);
                }
            }
            let largest = upper.iter().cloned().fold(0.0, f64::max);
            let row = &got[pi * bof_len(k)..(pi + 1) * bof_len(k)];
            for (x, y) in row.iter().zip(&upper) {
                assert!(
                    (*x as f64 - y / largest).abs() < 2e-6,
                    "{weighting:?} point {p}: {x} vs {}",
                    y / largest
                );
            }
        }
    }
}

#[test]
fn default_anchor_estimate_is_close_to_the_exact_sum() {
    let mesh = mesh_of(bumpy(4));
    let (n, k) = (mesh.vertex_count(), 8);
    let theta = synthetic_theta(n, k);
    let diameter = mesh.geodesic_diameter(&NoProgress).unwrap();
    let points: Vec<u32> = (0..10).map(|i| (i * 251) as u32).collect();
    let estimate = lgabof(
        &mesh,
        &theta,
        k,
        diameter,
        &points,
        &LgaBofParams::default(),
    )
    .unwrap();
    let reference = lgabof(&mesh, &theta, k, diameter, &points, &exact()).unwrap();
    let len = bof_len(k);
    let mut worst = 0.0f64;
    for p in 0..points.len() {
        let (a, b) = (
            &estimate[p * len..(p + 1) * len],
            &reference[p * len..(p + 1) * len],
        );
        assert!(a.iter().all(|x| x.is_finite() && (0.0..=1.0).contains(x)));
        assert_eq!(a.iter().cloned().fold(0.0, f32::max), 1.0);
        worst = worst.max(rel_frobenius(a, b));
    }
    println!("default vs exact LGA-BoF: worst relative Frobenius error {worst:.4}");
    assert!(worst < 0.05, "{worst}");
}

#[test]
fn cached_anchor_marches_are_extended_for_new_balls() {
    // A first call on a few points marches only the anchors near them; a later call on
    // points elsewhere must extend the cached marches and give the bags a fresh mesh
    // gives.
    let (k, params) = (6, LgaBofParams::default());
    let used = mesh_of(bumpy(4));
    let n = used.vertex_count();
    let theta = synthetic_theta(n, k);
    let diameter = used.geodesic_diameter(&NoProgress).unwrap();
    let (first, later) = ([0u32, 3], [1500u32, 2000, 2561]);
    let anchors = ldf::lgabof::anchor_count(&used, &params, diameter);
    lgabof(&used, &theta, k, diameter, &first, &params).unwrap();
    let before = used
        .anchor_marches(anchors, &first, params.radius * diameter)
        .unwrap()
        .marched()
        .0;
    let got = lgabof(&used, &theta, k, diameter, &later, &params).unwrap();
    let after = used
        .anchor_marches(anchors, &later, params.radius * diameter)
        .unwrap()
        .marched()
        .0;
    assert!(
        before < anchors && after > before,
        "{before} then {after} of {anchors}"
    );
    let fresh = mesh_of(bumpy(4));
    let want = lgabof(&fresh, &theta, k, diameter, &later, &params).unwrap();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got), bits(&want));
}

#[test]
fn bags_use_the_diameter_of_the_descriptors_own_sampling() {
    // With a non-default AGD seed the codebook's bags take D from that sampling (the one
    // the mesh already holds for the AGD), not from a second, default one.
    let mesh = mesh_of(bumpy(3));
    let mut params = small_params(6);
    params.descriptor.agd_seed = 3;
    params.descriptor.agd_samples = 20;
    let cb = Codebook::train(&[&mesh], &params, &NoProgress).unwrap();
    let d3 = mesh.sampling(20, 3, &NoProgress).unwrap().diameter;
    let default_d = mesh.geodesic_diameter(&NoProgress).unwrap();
    assert_ne!(
        d3, default_d,
        "the test needs samplings whose diameter estimates differ"
    );
    let points = [2u32, 300, 600];
    let got = cb
        .lgabof(&mesh, &points, &LgaBofParams::default(), &NoProgress)
        .unwrap();
    let theta = cb
        .assign(&cb.descriptor.compute(&mesh, &NoProgress).unwrap())
        .unwrap();
    let want = lgabof(&mesh, &theta, 6, d3, &points, &LgaBofParams::default()).unwrap();
    assert_eq!(got, want);
}

fn small_params(k: usize) -> CodebookParams {
    CodebookParams {
        clustering: ClusterParams {
            k,
            ..ClusterParams::default()
        },
        ..CodebookParams::default()
    }
}

fn transformed(p: &[f64], t: &[u32], f: impl Fn([f64; 3]) -> [f64; 3]) -> Mesh {
    let q: Vec<f64> = p
        .chunks_exact(3)
        .flat_map(|v| f([v[0], v[1], v[2]]))
        .collect();
    Mesh::new(&q, t).unwrap()
}

#[test]
fn lgabof_is_invariant_to_rigid_motion_scaling_and_vertex_order() {
    let (p, t) = bumpy(3);
    let mesh = Mesh::new(&p, &t).unwrap();
    let cb = Codebook::train(&[&mesh], &small_params(10), &NoProgress).unwrap();
    let points = [3u32, 90, 200, 333, 500, 640];
    let base = cb
        .lgabof(&mesh, &points, &LgaBofParams::default(), &NoProgress)
        .unwrap();
    assert_eq!(base.len(), points.len() * bof_len(10));
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let moved = transformed(&p, &t, |v| {
        [
            c * v[0] - s * v[1] + 3.0,
            s * v[0] + c * v[1] - 1.0,
            v[2] + 0.5,
        ]
    });
    let scaled = transformed(&p, &t, |v| [10.0 * v[0], 10.0 * v[1], 10.0 * v[2]]);
    for (what, m) in [("rigid motion", &moved), ("scaling by 10", &scaled)] {
        let other = cb
            .lgabof(m, &points, &LgaBofParams::default(), &NoProgress)
            .unwrap();
        let d = base
            .iter()
            .zip(&other)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        println!("{what}: max |difference| {d:.2e}");
        assert!(d < 1e-4, "{what}: {d}");
    }
    // A vertex permutation moves the seeded farthest point samplings (AGD estimate,
    // diameter, anchors), so the estimates move by their own error; the exact sum on
    // the same descriptors does not.
    let n = mesh.vertex_count();
    let perm: Vec<usize> = (0..n).map(|i| (i * 389 + 11) % n).collect(); // 389 coprime to 642
    let mut inv = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new as u32;
    }
    let q: Vec<f64> = perm
        .iter()
        .flat_map(|&old| p[old * 3..old * 3 + 3].to_vec())
        .collect();
    let tq: Vec<u32> = t.iter().map(|&v| inv[v as usize]).collect();
    let permuted = Mesh::new(&q, &tq).unwrap();
    let pp: Vec<u32> = points.iter().map(|&v| inv[v as usize]).collect();
    let desc = cb.descriptor.compute(&mesh, &NoProgress).unwrap();
    let desc_p: Vec<f64> = perm
        .iter()
        .flat_map(|&old| desc[old * 7..old * 7 + 7].to_vec())
        .collect();
    let a = cb
        .lgabof_of_descriptors(&mesh, &desc, &points, &exact())
        .unwrap();
    let b = cb
        .lgabof_of_descriptors(&permuted, &desc_p, &pp, &exact())
        .unwrap();
    let d = rel_frobenius(&a, &b);
    println!("vertex permutation, exact sum: relative difference {d:.2e}");
    assert!(d < 2e-3, "{d}");
    let full = cb
        .lgabof(&permuted, &pp, &LgaBofParams::default(), &NoProgress)
        .unwrap();
    let d = rel_frobenius(&full, &base);
    println!("vertex permutation, whole default pipeline: relative difference {d:.3}");
    assert!(d < 0.05, "{d}");
}

/// A bumpy height field over the unit square on a grid of `cells x cells` cells whose
/// columns left of `x = 0.5` are each split in `split` (so the graded mesh holds every
/// vertex of the uniform one, with `split` times the density on the left).
fn height_field(cells: usize, split: usize) -> Mesh {
    let mut xs = Vec::new();
    for i in 0..cells {
        let x = i as f64 / cells as f64;
        let parts = if x < 0.5 { split } else { 1 };
        for k in 0..parts {
            xs.push(x + k as f64 / (cells * parts) as f64);
        }
    }
    xs.push(1.0);
    let (mut p, t) = grid(xs.len() - 1, cells, 1.0, 1.0);
    for (idx, v) in p.chunks_exact_mut(3).enumerate() {
        let x = xs[idx % xs.len()];
        v[0] = x;
        v[2] = 0.08 * (2.0 * std::f64::consts::PI * x).sin() * (3.0 * v[1]).cos();
    }
    Mesh::new(&p, &t).unwrap()
}

fn nearest(mesh: &Mesh, x: [f64; 3]) -> u32 {
    let d = |p: &[f64; 3]| (0..3).map(|i| (p[i] - x[i]).powi(2)).sum::<f64>();
    (0..mesh.vertex_count())
        .min_by(|&a, &b| d(&mesh.positions()[a]).total_cmp(&d(&mesh.positions()[b])))
        .unwrap() as u32
}

fn position_columns(mesh: &Mesh) -> Vec<f64> {
    mesh.positions().iter().flat_map(|p| p.to_vec()).collect()
}

#[test]
fn area_weighted_lgabof_changes_little_when_the_surface_is_remeshed() {
    let uniform = height_field(40, 1);
    let graded = height_field(40, 3); // 3x denser left of x = 0.5
    let desc_u = position_columns(&uniform);
    let desc_g = position_columns(&graded);
    let cb = Codebook::train_on_descriptors(&[&desc_u], 3, &small_params(12), &NoProgress).unwrap();
    assert_eq!(cb.descriptor.kind, DescriptorKind::Custom(3));
    // Vertices of both meshes, with balls across the change of density.
    let spots = [
        [0.5, 0.5],
        [0.45, 0.3],
        [0.55, 0.7],
        [0.5, 0.2],
        [0.425, 0.6],
    ];
    let (pu, pg): (Vec<u32>, Vec<u32>) = spots
        .iter()
        .map(|s| {
            let z = 0.08 * (2.0 * std::f64::consts::PI * s[0]).sin() * (3.0 * s[1]).cos();
            (
                nearest(&uniform, [s[0], s[1], z]),
                nearest(&graded, [s[0], s[1], z]),
            )
        })
        .unzip();
    let mut diffs = Vec::new();
    for weighting in [BofWeighting::Area, BofWeighting::Plain] {
        let params = LgaBofParams {
            weighting,
            ..LgaBofParams::default()
        };
        let a = cb
            .lgabof_of_descriptors(&uniform, &desc_u, &pu, &params)
            .unwrap();
        let b = cb
            .lgabof_of_descriptors(&graded, &desc_g, &pg, &params)
            .unwrap();
        let d = rel_frobenius(&b, &a);
        println!("remeshed (uniform 40x40 cells vs 3x denser left half), {weighting:?}: relative difference {d:.4}");
        diffs.push(d);
    }
    assert!(diffs[0] < 0.1, "area-weighted: {}", diffs[0]);
    assert!(
        diffs[0] < 0.5 * diffs[1],
        "area {} vs plain {}",
        diffs[0],
        diffs[1]
    );
}

#[test]
fn training_and_bags_are_the_same_whatever_the_thread_count() {
    let run = |threads: usize| {
        on_threads(threads, || {
            let a = mesh_of(bumpy(3));
            let (p, t) = bumpy(3);
            let b = transformed(&p, &t, |v| [v[0] * 1.1, v[1], v[2] * 0.9]);
            let cb = Codebook::train(&[&a, &b], &small_params(8), &NoProgress).unwrap();
            let bags = cb
                .lgabof(&a, &[1, 100, 400], &LgaBofParams::default(), &NoProgress)
                .unwrap();
            (cb, bags)
        })
    };
    let (c1, b1) = run(1);
    let (c2, b2) = run(2);
    let (c3, b3) = run(3);
    assert_eq!(c1, c2);
    assert_eq!(c1, c3);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&b1), bits(&b2));
    assert_eq!(bits(&b1), bits(&b3));
    assert_eq!(c1.size(), 8);
    assert_eq!(c1.training.shapes, 2);
    // The soft assignments of the training rows sum to 1.
    let theta = c1
        .assign(
            &c1.descriptor
                .compute(&mesh_of(bumpy(3)), &NoProgress)
                .unwrap(),
        )
        .unwrap();
    for row in theta.chunks_exact(8) {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

fn small_codebook() -> Codebook {
    let mesh = height_field(12, 1);
    let d = position_columns(&mesh);
    Codebook::train_on_descriptors(&[&d], 3, &small_params(6), &NoProgress).unwrap()
}

#[test]
fn codebook_file_round_trips_bit_exactly_and_refuses_bad_files() {
    let cb = small_codebook();
    let dir = std::env::temp_dir().join(format!("ldf-codebook-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("words.safetensors");
    cb.save(&path).unwrap();
    assert_eq!(Codebook::load(&path).unwrap(), cb);
    // A codebook trained on a mesh keeps its descriptor parameters too.
    let mesh = mesh_of(bumpy(2));
    let cb_mesh = Codebook::train(&[&mesh], &small_params(5), &NoProgress).unwrap();
    assert_eq!(
        Codebook::from_bytes(&cb_mesh.to_file().to_bytes().unwrap()).unwrap(),
        cb_mesh
    );

    let bytes = std::fs::read(&path).unwrap();
    let refused = |b: &[u8]| match Codebook::from_bytes(b) {
        Err(Error::Format(_)) | Err(Error::Unsupported(_)) => true,
        Err(e) => panic!("unexpected error kind: {e:?}"),
        Ok(_) => false,
    };
    for cut in 0..bytes.len() {
        assert!(refused(&bytes[..cut]), "truncated at {cut} accepted");
    }
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x10;
        // A flip in the header's padding (spaces) may leave valid JSON and content;
        // anything else must be refused.
        if refused(&b) {
            continue;
        }
        assert_eq!(
            Codebook::from_bytes(&b).unwrap(),
            cb,
            "byte {i} flipped changed the content"
        );
    }
    // Random multi-byte damage, deterministic: never a panic, never a different codebook.
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..3000 {
        let mut b = bytes.clone();
        for _ in 0..1 + next() % 8 {
            let i = (next() % b.len() as u64) as usize;
            b[i] = next() as u8;
        }
        if next() % 4 == 0 {
            let cut = (next() % b.len() as u64) as usize;
            b.truncate(cut);
        }
        if let Ok(c) = Codebook::from_bytes(&b) {
            assert_eq!(c, cb);
        }
    }
    // Another kind, a newer version, missing or inconsistent parts.
    let mut f = cb.to_file();
    let other = TensorFile::from_bytes(&f.to_bytes().unwrap(), "codebook", 1).unwrap();
    assert_eq!(other, f);
    let mut dbn = TensorFile::new("dbn", 1);
    dbn.put("w", &[1], TensorData::F32(vec![0.0]));
    assert!(matches!(
        Codebook::from_bytes(&dbn.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    let newer = TensorFile::new("codebook", 2);
    assert!(matches!(
        Codebook::from_bytes(&newer.to_bytes().unwrap()),
        Err(Error::Unsupported(_))
    ));
    f.set_meta("k", 7);
    let e = Codebook::from_bytes(&f.to_bytes().unwrap()).unwrap_err();
    assert!(e.message().contains("shape"), "{e}");
    let mut f = cb.to_file();
    f.set_meta("sigma_min", 0.0);
    assert!(matches!(
        Codebook::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    assert!(matches!(
        Codebook::load(dir.join("missing.safetensors")),
        Err(Error::Io(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_refused_with_a_clear_error() {
    let mesh = mesh_of(bumpy(2));
    let invalid = |r: ldf::Result<Codebook>| match r {
        Err(Error::InvalidArgument(m)) => m,
        other => panic!("expected InvalidArgument, got {other:?}"),
    };
    invalid(Codebook::train(&[], &small_params(4), &NoProgress));
    invalid(Codebook::train(&[&mesh], &small_params(1), &NoProgress));
    let mut p = small_params(4);
    p.k_bof = 0.0;
    invalid(Codebook::train(&[&mesh], &p, &NoProgress));
    let mut p = small_params(4);
    p.descriptor.kind = DescriptorKind::Custom(3);
    invalid(Codebook::train(&[&mesh], &p, &NoProgress));
    // Fewer distinct rows than words.
    let rows = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
    assert!(Codebook::train_on_descriptors(&[&rows], 3, &small_params(4), &NoProgress).is_err());
    let nan = [0.0, f64::NAN, 0.0, 1.0, 1.0, 1.0];
    invalid(Codebook::train_on_descriptors(
        &[&nan],
        3,
        &small_params(2),
        &NoProgress,
    ));

    let cb = small_codebook();
    let grid_mesh = height_field(12, 1);
    let d = position_columns(&grid_mesh);
    let ok = cb
        .lgabof_of_descriptors(&grid_mesh, &d, &[0, 5], &LgaBofParams::default())
        .unwrap();
    assert_eq!(ok.len(), 2 * bof_len(6));
    let bad =
        |r: ldf::Result<Vec<f32>>| assert!(matches!(r, Err(Error::InvalidArgument(_))), "{r:?}");
    bad(cb.lgabof_of_descriptors(
        &grid_mesh,
        &d[..d.len() - 3],
        &[0],
        &LgaBofParams::default(),
    ));
    bad(cb.lgabof_of_descriptors(&grid_mesh, &d, &[10_000], &LgaBofParams::default()));
    let mut nan_d = d.clone();
    nan_d[4] = f64::NAN;
    bad(cb.lgabof_of_descriptors(&grid_mesh, &nan_d, &[0], &LgaBofParams::default()));
    for params in [
        LgaBofParams {
            radius: 0.0,
            ..LgaBofParams::default()
        },
        LgaBofParams {
            radius: 1.5,
            ..LgaBofParams::default()
        },
        LgaBofParams {
            radius: f64::NAN,
            ..LgaBofParams::default()
        },
        LgaBofParams {
            k_gd: -1.0,
            ..LgaBofParams::default()
        },
        LgaBofParams {
            nodes_per_ball: Some(0),
            ..LgaBofParams::default()
        },
    ] {
        bad(cb.lgabof_of_descriptors(&grid_mesh, &d, &[0], &params));
    }
    // A codebook of custom columns cannot compute them on a mesh.
    bad(cb.lgabof(&grid_mesh, &[0], &LgaBofParams::default(), &NoProgress));
    // An empty list of points is an empty result.
    assert!(cb
        .lgabof_of_descriptors(&grid_mesh, &d, &[], &LgaBofParams::default())
        .unwrap()
        .is_empty());
}

#[test]
fn bag_entries_below_the_flush_threshold_are_zero() {
    let (p, t) = ldf::shapes::icosphere(3);
    let mesh = ldf::Mesh::new(&p, &t).unwrap();
    let mut params = ldf::codebook::CodebookParams::default();
    params.clustering.k = 30;
    params.descriptor.spectrum_k = 30;
    let cb = ldf::codebook::Codebook::train(&[&mesh], &params, &ldf::progress::NoProgress).unwrap();
    let bags = cb
        .lgabof(
            &mesh,
            &[0, 100, 200],
            &ldf::lgabof::LgaBofParams::default(),
            &ldf::progress::NoProgress,
        )
        .unwrap();
    assert!(bags
        .iter()
        .all(|&x| x == 0.0 || x as f64 >= ldf::lgabof::FLUSH * 0.999));
    assert!(bags.contains(&0.0) && bags.contains(&1.0));
}
