//! The deep belief network: exact likelihood on a tiny RBM, the CD update against a
//! hand computation, class separation, determinism across thread counts, the file
//! format, and every refused input.

use crate::threads::on_threads;
use ldf::dbn::rng::Stream;
use ldf::dbn::{
    CdHyper, CdState, Dbn, DbnObserver, DbnParams, Draws, EpochReport, Rbm, VisibleUnits,
};
use ldf::Error;

fn sig(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// Exact mean log-likelihood of `data` (rows of `v` binary values) under a Bernoulli
/// RBM, by enumerating the 2^v visible states: log p(v) = -F(v) - log Z with the free
/// energy F(v) = -a.v - sum_j softplus(c_j + (v W)_j).
fn mean_log_likelihood(rbm: &Rbm, data: &[f32]) -> f64 {
    let (v, h) = (rbm.n_visible(), rbm.n_hidden());
    let w = rbm.weights();
    let neg_free = |x: &[f64]| -> f64 {
        let mut s: f64 = x
            .iter()
            .zip(rbm.visible_bias())
            .map(|(xi, &ai)| xi * ai as f64)
            .sum();
        for j in 0..h {
            let mut t = rbm.hidden_bias()[j] as f64;
            for i in 0..v {
                t += x[i] * w[i * h + j] as f64;
            }
            s += if t > 30.0 { t } else { t.exp().ln_1p() };
        }
        s
    };
    let mut terms = Vec::with_capacity(1 << v);
    for state in 0..(1u32 << v) {
        let x: Vec<f64> = (0..v).map(|i| ((state >> i) & 1) as f64).collect();
        terms.push(neg_free(&x));
    }
    let m = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let log_z = m + terms.iter().map(|t| (t - m).exp()).sum::<f64>().ln();
    let rows: Vec<&[f32]> = data.chunks(v).collect();
    rows.iter()
        .map(|r| neg_free(&r.iter().map(|&x| x as f64).collect::<Vec<_>>()) - log_z)
        .sum::<f64>()
        / rows.len() as f64
}

/// The 14 bars-and-stripes patterns of a 3 x 3 grid, each repeated `copies` times.
fn bars_and_stripes(copies: usize) -> Vec<f32> {
    let mut patterns = std::collections::BTreeSet::new();
    for m in 0..8u32 {
        let rows: Vec<f32> = (0..9).map(|k| ((m >> (k / 3)) & 1) as f32).collect();
        let cols: Vec<f32> = (0..9).map(|k| ((m >> (k % 3)) & 1) as f32).collect();
        patterns.insert(rows.iter().map(|&x| x as u8).collect::<Vec<_>>());
        patterns.insert(cols.iter().map(|&x| x as u8).collect::<Vec<_>>());
    }
    assert_eq!(patterns.len(), 14);
    let mut data = Vec::new();
    for _ in 0..copies {
        for p in &patterns {
            data.extend(p.iter().map(|&x| x as f32));
        }
    }
    data
}

fn tiny_params(epochs: usize) -> DbnParams {
    DbnParams {
        hidden: vec![6],
        learning_rate: 0.2,
        batch_size: 14,
        epochs,
        holdout_fraction: 0.0,
        seed: 11,
        ..DbnParams::default()
    }
}

#[test]
fn exact_log_likelihood_of_bars_and_stripes_rises() {
    let data = bars_and_stripes(4);
    let n = data.len() / 9;
    let ll: Vec<f64> = [1, 30, 1000]
        .iter()
        .map(|&e| {
            let dbn = Dbn::train(&data, n, 9, &tiny_params(e), &ldf::dbn::Quiet).unwrap();
            mean_log_likelihood(&dbn.layers()[0], &data)
        })
        .collect();
    println!("mean log-likelihood after 1, 30, 1000 epochs: {ll:?} (the best possible, uniform over the 14 patterns: {})", -(14f64).ln());
    assert!(ll[1] > ll[0] + 0.3, "{ll:?}");
    assert!(ll[2] > ll[1] + 0.3, "{ll:?}");
    // Better than a model that spreads its mass evenly over the 2^9 states.
    assert!(ll[2] > -(512f64).ln() + 2.0, "{ll:?}");
}

/// CD-k in f64 from the definitions, with the same draws.
#[allow(clippy::too_many_arguments)]
fn reference_cd(
    w: &mut [f64],
    a: &mut [f64],
    c: &mut [f64],
    inc: (&mut [f64], &mut [f64], &mut [f64]),
    v0: &[f64],
    b: usize,
    hy: &CdHyper,
    draws: &[f32],
    gaussian: bool,
) -> f64 {
    let (nv, nh) = (a.len(), c.len());
    let hid = |v: &[f64], w: &[f64], c: &[f64]| -> Vec<f64> {
        (0..b * nh)
            .map(|k| {
                let (r, j) = (k / nh, k % nh);
                sig(c[j] + (0..nv).map(|i| v[r * nv + i] * w[i * nh + j]).sum::<f64>())
            })
            .collect()
    };
    let h0 = hid(v0, w, c);
    let mut p = h0.clone();
    let mut v1 = vec![0.0; b * nv];
    let mut h1 = vec![0.0; b * nh];
    let mut err = 0.0;
    for step in 0..hy.cd_k {
        let hs: Vec<f64> = (0..b * nh)
            .map(|k| {
                if (draws[step * b * nh + k] as f64) < p[k] {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        for r in 0..b {
            for i in 0..nv {
                let x = a[i] + (0..nh).map(|j| hs[r * nh + j] * w[i * nh + j]).sum::<f64>();
                v1[r * nv + i] = if gaussian { x } else { sig(x) };
            }
        }
        if step == 0 {
            err = v0.iter().zip(&v1).map(|(x, y)| (x - y) * (x - y)).sum();
        }
        h1 = hid(&v1, w, c);
        p = h1.clone();
    }
    let (iw, ia, ic) = inc;
    let lr = hy.learning_rate as f64;
    let m = hy.momentum as f64;
    for i in 0..nv {
        for j in 0..nh {
            let g: f64 = (0..b)
                .map(|r| v0[r * nv + i] * h0[r * nh + j] - v1[r * nv + i] * h1[r * nh + j])
                .sum::<f64>()
                / b as f64;
            let k = i * nh + j;
            iw[k] = m * iw[k] + lr * (g - hy.weight_decay as f64 * w[k]);
            w[k] += iw[k];
        }
        let g: f64 = (0..b).map(|r| v0[r * nv + i] - v1[r * nv + i]).sum::<f64>() / b as f64;
        ia[i] = m * ia[i] + lr * g;
        a[i] += ia[i];
    }
    for j in 0..nh {
        let g: f64 = (0..b).map(|r| h0[r * nh + j] - h1[r * nh + j]).sum::<f64>() / b as f64;
        ic[j] = m * ic[j] + lr * g;
        c[j] += ic[j];
    }
    err
}

fn check_cd_against_reference(visible: VisibleUnits, cd_k: usize) {
    let (nv, nh, b) = (5, 3, 4);
    let s = Stream::new(99, &[1]);
    let w0: Vec<f32> = (0..nv * nh)
        .map(|k| 0.8 * s.normal(k as u64) as f32)
        .collect();
    let a0: Vec<f32> = (0..nv)
        .map(|i| 0.3 * s.normal(100 + i as u64) as f32)
        .collect();
    let c0: Vec<f32> = (0..nh)
        .map(|j| 0.3 * s.normal(200 + j as u64) as f32)
        .collect();
    let batch: Vec<f32> = (0..b * nv).map(|k| s.uniform(300 + k as u64)).collect();
    let mut rbm = Rbm::from_parts(visible, nv, nh, w0.clone(), a0.clone(), c0.clone()).unwrap();
    let mut st = CdState::new(nv, nh, b).unwrap();
    let to64 = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
    let (mut w, mut a, mut c) = (to64(&w0), to64(&a0), to64(&c0));
    let (mut iw, mut ia, mut ic) = (vec![0.0; nv * nh], vec![0.0; nv], vec![0.0; nh]);
    let v0 = to64(&batch);
    // Two updates: the second sees the first's momentum.
    for (round, momentum) in [(0u64, 0.5f32), (1, 0.9)] {
        let hy = CdHyper {
            learning_rate: 0.3,
            momentum,
            weight_decay: 0.01,
            cd_k,
        };
        let draws: Vec<f32> = (0..cd_k * b * nh)
            .map(|k| s.uniform(1000 * (round + 1) + k as u64))
            .collect();
        let got = rbm
            .cd_step(&mut st, &batch, b, &hy, Draws::Given(&draws))
            .unwrap();
        let gaussian = visible == VisibleUnits::Gaussian;
        let want = reference_cd(
            &mut w,
            &mut a,
            &mut c,
            (&mut iw, &mut ia, &mut ic),
            &v0,
            b,
            &hy,
            &draws,
            gaussian,
        );
        assert!(
            (got - want).abs() < 1e-5 * want.max(1.0),
            "error {got} vs {want}"
        );
        let close = |x: &[f32], y: &[f64], what: &str| {
            for (k, (p, q)) in x.iter().zip(y).enumerate() {
                assert!(
                    (*p as f64 - q).abs() < 2e-6,
                    "{what}[{k}]: {p} vs {q} ({visible:?}, CD-{cd_k}, round {round})"
                );
            }
        };
        close(rbm.weights(), &w, "weights");
        close(rbm.visible_bias(), &a, "visible bias");
        close(rbm.hidden_bias(), &c, "hidden bias");
        close(st.weight_increment(), &iw, "weight increment");
    }
    // The draws matter: flipping them all gives another update.
    let mut other = Rbm::from_parts(visible, nv, nh, w0, a0, c0).unwrap();
    let mut st2 = CdState::new(nv, nh, b).unwrap();
    let hy = CdHyper {
        learning_rate: 0.3,
        momentum: 0.5,
        weight_decay: 0.01,
        cd_k,
    };
    let ones = vec![0.9999f32; cd_k * b * nh];
    other
        .cd_step(&mut st2, &batch, b, &hy, Draws::Given(&ones))
        .unwrap();
    let zeros = vec![0.0f32; cd_k * b * nh];
    let mut third = other.clone();
    let before = third.weights().to_vec();
    third
        .cd_step(
            &mut CdState::new(nv, nh, b).unwrap(),
            &batch,
            b,
            &hy,
            Draws::Given(&zeros),
        )
        .unwrap();
    assert_ne!(before, third.weights());
}

#[test]
fn cd1_update_equals_the_hand_computed_one() {
    check_cd_against_reference(VisibleUnits::Bernoulli, 1);
    check_cd_against_reference(VisibleUnits::Gaussian, 1);
}

#[test]
fn cd3_update_equals_the_hand_computed_one() {
    check_cd_against_reference(VisibleUnits::Bernoulli, 3);
}

/// `n_per` rows of each of `classes` prototypes: binary prototypes of `dim` values
/// with 1 on a random 30%, each row a Bernoulli draw of 0.85 * prototype + 0.05.
fn latent_classes(classes: usize, n_per: usize, dim: usize, seed: u64) -> (Vec<f32>, Vec<usize>) {
    let s = Stream::new(seed, &[7]);
    let protos: Vec<Vec<f32>> = (0..classes)
        .map(|c| {
            (0..dim)
                .map(|i| {
                    if s.uniform((c * dim + i) as u64) < 0.3 {
                        0.9
                    } else {
                        0.05
                    }
                })
                .collect()
        })
        .collect();
    let mut data = Vec::new();
    let mut labels = Vec::new();
    for r in 0..classes * n_per {
        let c = r % classes;
        for (i, &p) in protos[c].iter().enumerate() {
            let u = s.uniform(1_000_000 + (r * dim + i) as u64);
            data.push(if u < p { 1.0 } else { 0.0 });
        }
        labels.push(c);
    }
    (data, labels)
}

/// Leave-one-out 1-nearest-neighbour accuracy (L2) of `features` (`d` per row).
fn one_nn_accuracy(features: &[f32], d: usize, labels: &[usize]) -> f64 {
    let n = labels.len();
    let mut right = 0;
    for i in 0..n {
        let fi = &features[i * d..(i + 1) * d];
        let mut best = (f32::INFINITY, usize::MAX);
        for j in (0..n).filter(|&j| j != i) {
            let fj = &features[j * d..(j + 1) * d];
            let dist: f32 = fi.iter().zip(fj).map(|(x, y)| (x - y) * (x - y)).sum();
            if dist < best.0 {
                best = (dist, j);
            }
        }
        right += (labels[best.1] == labels[i]) as usize;
    }
    right as f64 / n as f64
}

#[test]
fn top_layer_features_separate_latent_classes() {
    let (classes, dim) = (5, 80);
    let (data, labels) = latent_classes(classes, 60, dim, 3);
    let n = labels.len();
    let params = DbnParams {
        hidden: vec![60, 30, 10],
        epochs: 30,
        batch_size: 20,
        seed: 5,
        ..DbnParams::default()
    };
    let dbn = Dbn::train(&data, n, dim, &params, &ldf::dbn::Quiet).unwrap();
    let f = dbn.forward(&data, n, dim).unwrap();
    assert_eq!(f.len(), n * 10);
    let acc = one_nn_accuracy(&f, 10, &labels);
    println!(
        "1-NN accuracy of the 10-d top layer: {acc} (chance {})",
        1.0 / classes as f64
    );
    assert!(acc >= 0.9, "accuracy {acc}");
    // The features are not constant: the spread across rows is real.
    let spread = (0..10)
        .map(|j| {
            let col: Vec<f32> = (0..n).map(|r| f[r * 10 + j]).collect();
            col.iter().cloned().fold(f32::MIN, f32::max)
                - col.iter().cloned().fold(f32::MAX, f32::min)
        })
        .fold(0.0f32, f32::max);
    assert!(spread > 0.5, "{spread}");
}

/// Sizes above the block sizes, so several blocks of every kind run in parallel.
fn multi_block_case() -> (Vec<f32>, usize, usize, DbnParams) {
    let (n, v) = (230, 300);
    let s = Stream::new(1, &[2]);
    let data: Vec<f32> = (0..n * v).map(|k| s.uniform(k as u64).powi(3)).collect();
    let params = DbnParams {
        hidden: vec![150, 20],
        epochs: 3,
        batch_size: 40,
        holdout_fraction: 0.1,
        seed: 42,
        ..DbnParams::default()
    };
    (data, n, v, params)
}

#[test]
fn deterministic_whatever_the_thread_count() {
    let (data, n, v, params) = multi_block_case();
    let mut results = Vec::new();
    for threads in [1, 2, 3] {
        let (bytes, features) = on_threads(threads, || {
            let dbn = Dbn::train(&data, n, v, &params, &ldf::dbn::Quiet).unwrap();
            let f = dbn.forward(&data, n, v).unwrap();
            (bits_of(&dbn), f)
        });
        results.push((
            threads,
            bytes,
            features.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        ));
    }
    for r in &results[1..] {
        assert!(
            r.1 == results[0].1,
            "{} threads trained other bits than 1 thread",
            r.0
        );
        assert!(
            r.2 == results[0].2,
            "{} threads' features differ from 1 thread's",
            r.0
        );
    }
    // Another seed gives another network.
    let other = Dbn::train(
        &data,
        n,
        v,
        &DbnParams { seed: 43, ..params },
        &ldf::dbn::Quiet,
    )
    .unwrap();
    assert!(bits_of(&other) != results[0].1);
}

/// Every parameter's bits, layer by layer (the file's bytes are no measure: its JSON
/// header's key order is not fixed).
fn bits_of(dbn: &Dbn) -> Vec<u32> {
    let mut out = Vec::new();
    for l in dbn.layers() {
        for v in [l.weights(), l.visible_bias(), l.hidden_bias()] {
            out.extend(v.iter().map(|x| x.to_bits()));
        }
    }
    out
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("dbn");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn small_net() -> (Dbn, Vec<f32>, usize, usize) {
    let (data, labels) = latent_classes(3, 20, 30, 9);
    let params = DbnParams {
        hidden: vec![12, 5],
        epochs: 4,
        batch_size: 16,
        ..DbnParams::default()
    };
    let dbn = Dbn::train(&data, labels.len(), 30, &params, &ldf::dbn::Quiet).unwrap();
    (dbn, data, labels.len(), 30)
}

#[test]
fn save_load_round_trip_is_bit_exact() {
    let (dbn, data, n, v) = small_net();
    let path = scratch("round_trip.ldfdbn");
    dbn.save(&path).unwrap();
    let back = Dbn::load(&path).unwrap();
    assert_eq!(back, dbn);
    assert_eq!(back.params(), dbn.params());
    assert_eq!(back.epochs_trained(), dbn.epochs_trained());
    let f0 = dbn.forward(&data, n, v).unwrap();
    let f1 = back.forward(&data, n, v).unwrap();
    assert!(f0.iter().zip(&f1).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert_eq!((back.input_dim(), back.output_dim()), (30, 5));
}

#[test]
fn bad_files_are_refused() {
    let (dbn, ..) = small_net();
    let bytes = dbn.to_bytes().unwrap();
    let path = scratch("bad.ldfdbn");
    let load = |b: &[u8]| {
        std::fs::write(&path, b).unwrap();
        Dbn::load(&path)
    };
    for cut in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            matches!(load(&bytes[..cut]), Err(Error::Format(_))),
            "cut at {cut}"
        );
    }
    let mut flipped = bytes.clone();
    let k = bytes.len() - 40;
    flipped[k] ^= 0x10;
    let e = load(&flipped).unwrap_err();
    assert!(
        matches!(e, Error::Format(_)) && e.message().contains("checksum"),
        "{e}"
    );
    // Another kind of libldf file.
    let codebook = ldf::container::TensorFile::new("codebook", 1)
        .to_bytes()
        .unwrap();
    let e = load(&codebook).unwrap_err();
    assert!(
        matches!(e, Error::Format(_)) && e.message().contains("codebook"),
        "{e}"
    );
    // A newer format version.
    let mut newer = ldf::container::TensorFile::new("dbn", 2);
    newer.set_meta("sizes", "3,2");
    assert!(matches!(
        load(&newer.to_bytes().unwrap()),
        Err(Error::Unsupported(_))
    ));
    // Well-formed containers whose content disagrees with itself.
    let mut f = dbn.to_file();
    f.set_meta("sizes", "30,12,6");
    let e = Dbn::from_bytes(&f.to_bytes().unwrap()).unwrap_err();
    assert!(
        matches!(e, Error::Format(_)) && e.message().contains("shape"),
        "{e}"
    );
    let mut f = dbn.to_file();
    f.set_meta("sizes", "30,0,5");
    assert!(matches!(
        Dbn::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    let mut f = dbn.to_file();
    f.set_meta("visible", "poisson");
    assert!(matches!(
        Dbn::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    let mut f = dbn.to_file();
    f.set_meta("learning_rate", "-1");
    assert!(matches!(
        Dbn::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    let mut f = dbn.to_file();
    f.put(
        "layer1.hidden_bias",
        &[5],
        ldf::container::TensorData::F32(vec![f32::NAN; 5]),
    );
    assert!(matches!(
        Dbn::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    let mut f = dbn.to_file();
    f.put(
        "layer0.weights",
        &[30, 12],
        ldf::container::TensorData::F64(vec![0.0; 360]),
    );
    assert!(matches!(
        Dbn::from_bytes(&f.to_bytes().unwrap()),
        Err(Error::Format(_))
    ));
    assert!(matches!(
        Dbn::load(&scratch("missing.ldfdbn")),
        Err(Error::Io(_))
    ));
}

fn invalid<T: std::fmt::Debug>(r: Result<T, Error>, word: &str) {
    match r {
        Err(Error::InvalidArgument(m)) => assert!(m.contains(word), "message '{m}' lacks '{word}'"),
        other => panic!("expected InvalidArgument ({word}), got {other:?}"),
    }
}

#[test]
fn bad_inputs_are_refused() {
    let q = &ldf::dbn::Quiet;
    let p = DbnParams {
        hidden: vec![4],
        epochs: 1,
        ..DbnParams::default()
    };
    let data = vec![0.5f32; 6 * 3];
    let train = |d: &[f32], n: usize, v: usize, p: &DbnParams| Dbn::train(d, n, v, p, q);
    invalid(train(&[], 0, 3, &p), "no rows");
    invalid(train(&[], 6, 0, &p), "no columns");
    invalid(train(&data, 5, 3, &p), "n_rows x n_cols");
    for (k, bad, word) in [
        (4, f32::NAN, "finite"),
        (5, f32::INFINITY, "finite"),
        (7, 1.5, "[0, 1]"),
        (8, -0.1, "[0, 1]"),
    ] {
        let mut d = data.clone();
        d[k] = bad;
        invalid(train(&d, 6, 3, &p), word);
        if bad.is_finite() {
            // Gaussian units take any finite value.
            let g = DbnParams {
                visible: VisibleUnits::Gaussian,
                learning_rate: 0.01,
                ..p.clone()
            };
            assert!(train(&d, 6, 3, &g).is_ok());
        } else {
            let g = DbnParams {
                visible: VisibleUnits::Gaussian,
                ..p.clone()
            };
            invalid(train(&d, 6, 3, &g), "finite");
        }
    }
    let with = |f: &dyn Fn(&mut DbnParams)| {
        let mut q = p.clone();
        f(&mut q);
        q
    };
    invalid(
        train(&data, 6, 3, &with(&|p| p.hidden = vec![4, 0])),
        "size 0",
    );
    invalid(
        train(&data, 6, 3, &with(&|p| p.hidden.clear())),
        "hidden layer",
    );
    for lr in [0.0, -0.1, f32::NAN, f32::INFINITY] {
        invalid(
            train(&data, 6, 3, &with(&|p| p.learning_rate = lr)),
            "learning_rate",
        );
    }
    invalid(
        train(&data, 6, 3, &with(&|p| p.batch_size = 0)),
        "batch_size",
    );
    invalid(train(&data, 6, 3, &with(&|p| p.epochs = 0)), "epochs");
    invalid(train(&data, 6, 3, &with(&|p| p.cd_k = 0)), "cd_k");
    invalid(train(&data, 6, 3, &with(&|p| p.patience = 0)), "patience");
    for m in [1.0, -0.1, f32::NAN] {
        invalid(
            train(&data, 6, 3, &with(&|p| p.final_momentum = m)),
            "momentum",
        );
        invalid(
            train(&data, 6, 3, &with(&|p| p.initial_momentum = m)),
            "momentum",
        );
    }
    invalid(
        train(&data, 6, 3, &with(&|p| p.weight_decay = -1.0)),
        "weight_decay",
    );
    invalid(
        train(&data, 6, 3, &with(&|p| p.init_scale = f32::NAN)),
        "init_scale",
    );
    invalid(
        train(&data, 6, 3, &with(&|p| p.holdout_fraction = 1.0)),
        "holdout_fraction",
    );
    invalid(
        train(&data, 6, 3, &with(&|p| p.holdout_fraction = f64::NAN)),
        "holdout_fraction",
    );
    // Sizes whose products overflow.
    assert!(matches!(
        train(&data, usize::MAX / 2, 3, &p),
        Err(Error::TooLarge(_))
    ));
    assert!(matches!(
        train(&data, 6, 3, &with(&|p| p.hidden = vec![usize::MAX / 2])),
        Err(Error::TooLarge(_))
    ));
    // Forward: the network's own checks.
    let dbn = train(&data, 6, 3, &p).unwrap();
    invalid(dbn.forward(&data, 6, 2), "columns");
    invalid(dbn.forward(&[], 0, 3), "no rows");
    let mut d = data.clone();
    d[0] = f32::NAN;
    invalid(dbn.forward(&d, 6, 3), "finite");
    d[0] = 2.0;
    invalid(dbn.forward(&d, 6, 3), "[0, 1]");
    let mut out = vec![0.0; 5];
    assert!(matches!(
        dbn.forward_into(&data, 6, 3, &mut out),
        Err(Error::BufferTooSmall(_))
    ));
}

struct CancelAt {
    layer: usize,
    epoch: usize,
    seen: std::sync::Mutex<Vec<EpochReport>>,
}

impl DbnObserver for CancelAt {
    fn epoch(&self, r: &EpochReport) -> bool {
        self.seen.lock().unwrap().push(*r);
        !(r.layer == self.layer && r.epoch == self.epoch)
    }
}

#[test]
fn cancelling_returns_cancelled_and_reports_arrive_in_order() {
    let (data, labels) = latent_classes(3, 20, 30, 9);
    let n = labels.len();
    let p = DbnParams {
        hidden: vec![10, 6],
        epochs: 3,
        batch_size: 10,
        holdout_fraction: 0.0,
        ..DbnParams::default()
    };
    let obs = CancelAt {
        layer: 1,
        epoch: 2,
        seen: Default::default(),
    };
    let r = Dbn::train(&data, n, 30, &p, &obs);
    assert!(matches!(r, Err(Error::Cancelled(_))), "{r:?}");
    let seen: Vec<(usize, usize)> = obs
        .seen
        .lock()
        .unwrap()
        .iter()
        .map(|r| (r.layer, r.epoch))
        .collect();
    assert_eq!(seen, vec![(0, 1), (0, 2), (0, 3), (1, 1), (1, 2)]);
    assert!(obs
        .seen
        .lock()
        .unwrap()
        .iter()
        .all(|r| r.train_error.is_finite() && r.holdout_error.is_nan()));
    // A progress callback that says stop also cancels.
    struct StopHalfway;
    impl DbnObserver for StopHalfway {
        fn progress(&self, f: f64) -> bool {
            assert!((0.0..=1.0).contains(&f));
            f < 0.5
        }
    }
    assert!(matches!(
        Dbn::train(&data, n, 30, &p, &StopHalfway),
        Err(Error::Cancelled(_))
    ));
}

struct Record(std::sync::Mutex<Vec<EpochReport>>);
impl DbnObserver for Record {
    fn epoch(&self, r: &EpochReport) -> bool {
        self.0.lock().unwrap().push(*r);
        true
    }
}

#[test]
fn early_stopping_follows_the_held_out_error() {
    let (data, labels) = latent_classes(3, 40, 30, 4);
    let n = labels.len();
    // A high learning rate and no decay overfit 90 rows quickly.
    let p = DbnParams {
        hidden: vec![40],
        epochs: 60,
        batch_size: 5,
        learning_rate: 0.5,
        weight_decay: 0.0,
        holdout_fraction: 0.25,
        patience: 3,
        ..DbnParams::default()
    };
    let rec = Record(Default::default());
    let dbn = Dbn::train(&data, n, 30, &p, &rec).unwrap();
    let errors: Vec<f64> = rec
        .0
        .lock()
        .unwrap()
        .iter()
        .map(|r| r.holdout_error)
        .collect();
    assert!(errors.iter().all(|e| e.is_finite()));
    // Replay the rule on the reported errors.
    let (mut best, mut since, mut stop) = (f64::INFINITY, 0, p.epochs);
    for (e, &x) in errors.iter().enumerate() {
        if x < best {
            best = x;
            since = 0;
        } else {
            since += 1;
            if since >= p.patience {
                stop = e + 1;
                break;
            }
        }
    }
    println!("held-out errors {errors:?}, stopped after {stop}");
    assert_eq!(dbn.epochs_trained(), &[stop]);
    assert_eq!(errors.len(), stop);
}
