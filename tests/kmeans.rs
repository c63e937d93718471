//! MWK-means (iMWK-means, de Amorim & Mirkin 2012) and the k-means++ option: planted
//! clusters with noise features, agreement with plain k-means, determinism over thread
//! counts, degenerate inputs, and agreement with the authors' reference algorithm on
//! `tests/fixtures/mwk_reference.txt` (made by `tests/fixtures/make_mwk_fixture.py`).

use crate::threads::on_threads;
use ldf::codebook::kmeans::{cluster, ClusterMethod, ClusterParams, Clustering};
use ldf::progress::{NoProgress, Tracker};
use ldf::Error;

fn run(data: &[f64], dim: usize, params: &ClusterParams) -> ldf::Result<Clustering> {
    cluster(
        data,
        data.len() / dim,
        dim,
        params,
        &Tracker::new(&NoProgress),
    )
}

/// SplitMix64 in [0, 1).
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        (-2.0 * (1.0 - self.unit()).ln()).sqrt() * (std::f64::consts::TAU * self.unit()).cos()
    }
}

/// Planted clusters: `sizes[j]` points around centres in the first `informative`
/// dimensions (sd `sd`), uniform noise in [-1, 1] in the others. In every informative
/// dimension the centres take the evenly spaced levels of [-0.75, 0.75] in a seeded
/// order, so any two differ in every informative dimension (by 1.5 / (clusters - 1) at
/// least). Returns (data, truth), points shuffled.
fn planted(
    sizes: &[usize],
    informative: usize,
    noise: usize,
    sd: f64,
    seed: u64,
) -> (Vec<f64>, Vec<u32>) {
    let mut rng = Rng(seed);
    let dim = informative + noise;
    let m = sizes.len();
    let mut centres = vec![vec![0.0; informative]; m];
    for v in 0..informative {
        let mut level: Vec<usize> = (0..m).collect();
        for i in (1..m).rev() {
            let j = (rng.unit() * (i + 1) as f64) as usize;
            level.swap(i, j);
        }
        for (j, c) in centres.iter_mut().enumerate() {
            c[v] = if m > 1 {
                -0.75 + 1.5 * level[j] as f64 / (m - 1) as f64
            } else {
                0.0
            };
        }
    }
    let mut points: Vec<(Vec<f64>, u32)> = Vec::new();
    for (j, &s) in sizes.iter().enumerate() {
        for _ in 0..s {
            let mut y: Vec<f64> = centres[j].iter().map(|&c| c + sd * rng.normal()).collect();
            y.extend((0..noise).map(|_| 2.0 * rng.unit() - 1.0));
            points.push((y, j as u32));
        }
    }
    for i in (1..points.len()).rev() {
        let j = (rng.unit() * (i + 1) as f64) as usize;
        points.swap(i, j);
    }
    let truth = points.iter().map(|p| p.1).collect();
    let data = points.into_iter().flat_map(|p| p.0).collect();
    assert_eq!(
        dim * sizes.iter().sum::<usize>(),
        (&data as &Vec<f64>).len()
    );
    (data, truth)
}

/// Adjusted Rand index (Hubert & Arabie 1985).
fn ari(a: &[u32], b: &[u32]) -> f64 {
    let ka = *a.iter().max().unwrap() as usize + 1;
    let kb = *b.iter().max().unwrap() as usize + 1;
    let mut table = vec![0f64; ka * kb];
    for (&x, &y) in a.iter().zip(b) {
        table[x as usize * kb + y as usize] += 1.0;
    }
    let c2 = |x: f64| x * (x - 1.0) / 2.0;
    let sum_cells: f64 = table.iter().map(|&x| c2(x)).sum();
    let rows: f64 = table.chunks(kb).map(|r| c2(r.iter().sum())).sum();
    let cols: f64 = (0..kb)
        .map(|j| c2((0..ka).map(|i| table[i * kb + j]).sum()))
        .sum();
    let n = c2(a.len() as f64);
    let expected = rows * cols / n;
    (sum_cells - expected) / (0.5 * (rows + cols) - expected)
}

/// The permutation `p` with `b[i] == p[a[i]]` for all `i`, if the partitions are equal.
fn same_partition(a: &[u32], b: &[u32], k: usize) -> Option<Vec<u32>> {
    let mut map = vec![u32::MAX; k];
    let mut back = vec![u32::MAX; k];
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (x as usize, y as usize);
        if map[x] == u32::MAX && back[y] == u32::MAX {
            map[x] = y as u32;
            back[y] = x as u32;
        } else if map[x] != y as u32 {
            return None;
        }
    }
    Some(map)
}

fn check_weights(c: &Clustering) {
    for row in c.weights.chunks(c.dim) {
        assert!(row.iter().all(|w| w.is_finite() && *w >= 0.0), "{row:?}");
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{row:?}");
    }
    assert!(c.centres.iter().all(|x| x.is_finite()));
    assert!(c.criterion.is_finite() && c.criterion >= 0.0);
    assert!(c.labels.iter().all(|&l| (l as usize) < c.k));
}

#[test]
fn recovers_planted_clusters_and_down_weights_noise_features() {
    // Four clusters in four informative features plus three uniform-noise features, on
    // five seeds: MWK-means finds them (measured: ARI 1.0 on all of seeds 11..18, both
    // betas) and weights the noise low (equal weights would be 1/7 = 0.143).
    let (informative, noise) = (4, 3);
    let dim = informative + noise;
    let sizes = [400, 300, 250, 200];
    let mut worst_noise: f64 = 0.0;
    let mut least_informative: f64 = 1.0;
    for seed in 11..16 {
        let (data, truth) = planted(&sizes, informative, noise, 0.05, seed);
        for beta in [2.0, 1.5] {
            let params = ClusterParams {
                k: sizes.len(),
                beta,
                ..Default::default()
            };
            let c = run(&data, dim, &params).unwrap();
            check_weights(&c);
            assert!(c.converged, "seed {seed}, beta {beta}: did not converge");
            let score = ari(&c.labels, &truth);
            assert!(score > 0.95, "seed {seed}, beta {beta}: ARI {score}");
            for (j, row) in c.weights.chunks(dim).enumerate() {
                let inf = row[..informative].iter().cloned().fold(1.0, f64::min);
                let noi = row[informative..].iter().cloned().fold(0.0, f64::max);
                assert!(
                    noi < 0.1 && inf > 0.15,
                    "seed {seed}, beta {beta}, cluster {j}: weights {row:?}"
                );
                worst_noise = worst_noise.max(noi);
                least_informative = least_informative.min(inf);
            }
        }
    }
    eprintln!("largest noise weight {worst_noise:.4}, smallest informative {least_informative:.4}");
}

#[test]
fn feature_weights_beat_euclidean_k_means_when_noise_dominates() {
    // Six clusters, three noise features: neither method is perfect on every seed (local
    // optima), but MWK-means is far ahead (measured mean ARI over these seeds: MWK 0.83
    // (beta 2) and 0.89 (beta 1.5), k-means++ 0.55).
    let sizes = [400, 300, 250, 200, 150, 100];
    let (mut mwk2, mut mwk15, mut kpp) = (0.0, 0.0, 0.0);
    let seeds = 11u64..19;
    let count = (seeds.end - seeds.start) as f64;
    for seed in seeds {
        let (data, truth) = planted(&sizes, 4, 3, 0.05, seed);
        let with = |method, beta| ClusterParams {
            k: 6,
            method,
            beta,
            ..Default::default()
        };
        let score = |p: ClusterParams| ari(&run(&data, 7, &p).unwrap().labels, &truth) / count;
        mwk2 += score(with(ClusterMethod::MinkowskiWeighted, 2.0));
        mwk15 += score(with(ClusterMethod::MinkowskiWeighted, 1.5));
        kpp += score(with(ClusterMethod::KMeansPlusPlus, 2.0));
    }
    eprintln!("mean ARI: MWK beta 2 {mwk2:.3}, beta 1.5 {mwk15:.3}, k-means++ {kpp:.3}");
    assert!(
        mwk2 > kpp + 0.15 && mwk15 > kpp + 0.15,
        "{mwk2} {mwk15} {kpp}"
    );
}

/// Lloyd's k-means written out plainly, from given centres, until the labels repeat.
fn naive_lloyd(data: &[f64], dim: usize, mut centres: Vec<f64>, cap: usize) -> Vec<u32> {
    let k = centres.len() / dim;
    let mut labels: Vec<u32> = Vec::new();
    for _ in 0..cap {
        let new: Vec<u32> = data
            .chunks(dim)
            .map(|y| {
                let d = |j: usize| -> f64 {
                    (0..dim)
                        .map(|v| (y[v] - centres[j * dim + v]).powi(2))
                        .sum()
                };
                (1..k).fold(0, |b, j| if d(j) < d(b) { j } else { b }) as u32
            })
            .collect();
        if new == labels {
            break;
        }
        labels = new;
        for j in 0..k {
            let m: Vec<&[f64]> = data
                .chunks(dim)
                .zip(&labels)
                .filter(|(_, &l)| l as usize == j)
                .map(|(y, _)| y)
                .collect();
            assert!(!m.is_empty(), "test set-up: cluster {j} emptied");
            for v in 0..dim {
                centres[j * dim + v] = m.iter().map(|y| y[v]).sum::<f64>() / m.len() as f64;
            }
        }
    }
    labels
}

#[test]
fn beta_two_with_equal_fixed_weights_is_plain_k_means() {
    // Overlapping clusters so that Lloyd takes several passes.
    let (data, _) = planted(&[300, 250, 200, 150, 100], 3, 1, 0.3, 5);
    let dim = 4;
    let k = 5;
    let start: Vec<f64> = data
        .chunks(dim)
        .step_by(97)
        .take(k)
        .flatten()
        .copied()
        .collect();
    let expect = naive_lloyd(&data, dim, start.clone(), 100);
    let mwk = run(
        &data,
        dim,
        &ClusterParams {
            k,
            beta: 2.0,
            fixed_weights: true,
            initial_centres: Some(start.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let kpp = run(
        &data,
        dim,
        &ClusterParams {
            k,
            method: ClusterMethod::KMeansPlusPlus,
            initial_centres: Some(start),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(mwk.converged && kpp.converged);
    assert!(mwk.iterations > 3, "too easy: {} passes", mwk.iterations);
    assert_eq!(mwk.labels, expect);
    assert_eq!(kpp.labels, expect);
    assert_eq!(mwk.iterations, kpp.iterations);
    for (a, b) in mwk.centres.iter().zip(&kpp.centres) {
        assert!((a - b).abs() < 1e-12);
    }
    // Weighted criterion = inertia / dim^2 with weights 1/dim.
    let rel = (mwk.criterion * (dim * dim) as f64 - kpp.criterion).abs() / kpp.criterion;
    assert!(rel < 1e-12, "{rel}");
    assert!(mwk.weights.iter().all(|&w| w == 0.25));
}

#[test]
fn the_same_bits_whatever_the_thread_count() {
    // Several blocks of rows, and a subsampled initialisation.
    let (data, _) = planted(&[4000, 3000, 2500, 1500, 1000], 4, 2, 0.1, 3);
    let dim = 6;
    let cases = [
        ClusterParams {
            k: 12,
            init_sample: 5000,
            ..Default::default()
        },
        ClusterParams {
            k: 12,
            beta: 1.5,
            init_sample: 3000,
            ..Default::default()
        },
        ClusterParams {
            k: 12,
            method: ClusterMethod::KMeansPlusPlus,
            seed: 9,
            ..Default::default()
        },
    ];
    for params in &cases {
        let results: Vec<Clustering> = [1, 2, 3]
            .iter()
            .map(|&t| on_threads(t, || run(&data, dim, params).unwrap()))
            .collect();
        let bits = |c: &Clustering| {
            let mut v: Vec<u64> = c.centres.iter().map(|x| x.to_bits()).collect();
            v.extend(c.weights.iter().map(|x| x.to_bits()));
            v.push(c.criterion.to_bits());
            v
        };
        for r in &results[1..] {
            assert_eq!(r.labels, results[0].labels, "{params:?}");
            assert_eq!(bits(r), bits(&results[0]), "{params:?}");
            assert_eq!(r.iterations, results[0].iterations);
        }
        check_weights(&results[0]);
    }
}

#[test]
fn duplicate_points_constant_features_and_one_cluster() {
    // Five distinct points, each 40 times, and a constant third feature.
    let base = [
        [0.1, 0.2],
        [0.9, -0.5],
        [-0.7, 0.4],
        [0.3, 0.8],
        [-0.2, -0.9],
    ];
    let data: Vec<f64> = (0..200)
        .flat_map(|i| {
            let p = base[(i * 7) % 5];
            [p[0], p[1], 0.25]
        })
        .collect();
    for beta in [1.0, 1.5, 2.0] {
        let c = run(
            &data,
            3,
            &ClusterParams {
                k: 5,
                beta,
                ..Default::default()
            },
        )
        .unwrap();
        check_weights(&c);
        let truth: Vec<u32> = (0..200).map(|i| ((i * 7) % 5) as u32).collect();
        assert!(
            same_partition(&truth, &c.labels, 5).is_some(),
            "beta {beta}"
        );
        assert!(c.criterion.abs() < 1e-20, "beta {beta}: {}", c.criterion);
        // Six clusters from five distinct points: refused.
        let e = run(
            &data,
            3,
            &ClusterParams {
                k: 6,
                beta,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(ref m) if m.contains("distinct")),
            "{e}"
        );
    }
    // Every anomalous cluster dropped (theta above n): the seeds all come from the
    // k-means++-style top-up.
    let c = run(
        &data,
        3,
        &ClusterParams {
            k: 5,
            anomalous_min_size: usize::MAX,
            ..Default::default()
        },
    )
    .unwrap();
    check_weights(&c);
    assert_eq!(c.criterion, 0.0);
    // k = 1: one cluster whose centre is the mean (beta 2) or the median (beta 1).
    let (data, _) = planted(&[300], 2, 1, 0.2, 8);
    for (beta, method) in [
        (2.0, ClusterMethod::MinkowskiWeighted),
        (1.0, ClusterMethod::MinkowskiWeighted),
        (2.0, ClusterMethod::KMeansPlusPlus),
    ] {
        let c = run(
            &data,
            3,
            &ClusterParams {
                k: 1,
                beta,
                method,
                ..Default::default()
            },
        )
        .unwrap();
        check_weights(&c);
        assert!(c.converged && c.labels.iter().all(|&l| l == 0));
        for v in 0..3 {
            let mut col: Vec<f64> = data.chunks(3).map(|y| y[v]).collect();
            let want = if beta == 2.0 {
                col.iter().sum::<f64>() / 300.0
            } else {
                col.sort_by(f64::total_cmp);
                0.5 * (col[149] + col[150])
            };
            assert!((c.centres[v] - want).abs() < 1e-12, "beta {beta}, v {v}");
        }
    }
    // All points equal in one feature, and k = 1 on a single repeated point.
    let same = vec![0.5; 30];
    let c = run(
        &same,
        3,
        &ClusterParams {
            k: 1,
            ..Default::default()
        },
    )
    .unwrap();
    check_weights(&c);
    assert!(c.weights.iter().all(|&w| (w - 1.0 / 3.0).abs() < 1e-15));
}

#[test]
fn an_emptied_cluster_is_reseeded() {
    let (data, _) = planted(&[200, 200, 200], 2, 0, 0.05, 4);
    // The third start is far from every point: it empties at the first pass.
    let mut start: Vec<f64> = data[..4].to_vec();
    start.extend([50.0, 50.0]);
    for method in [
        ClusterMethod::MinkowskiWeighted,
        ClusterMethod::KMeansPlusPlus,
    ] {
        let c = run(
            &data,
            2,
            &ClusterParams {
                k: 3,
                method,
                initial_centres: Some(start.clone()),
                ..Default::default()
            },
        )
        .unwrap();
        check_weights(&c);
        assert!(c.reseeded >= 1, "{method:?}");
        let mut counts = [0; 3];
        for &l in &c.labels {
            counts[l as usize] += 1;
        }
        assert!(counts.iter().all(|&x| x > 0), "{method:?}: {counts:?}");
        assert!(c.centres.iter().all(|x| x.abs() < 1.5));
    }
}

#[test]
fn bad_arguments_are_refused() {
    let data = vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let ok = ClusterParams {
        k: 2,
        ..Default::default()
    };
    let refuse = |data: &[f64], n: usize, dim: usize, p: &ClusterParams, what: &str| {
        let e = cluster(data, n, dim, p, &Tracker::new(&NoProgress)).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(ref m) if m.contains(what)),
            "expected '{what}', got {e:?}"
        );
    };
    assert!(cluster(&data, 3, 2, &ok, &Tracker::new(&NoProgress)).is_ok());
    refuse(&[], 0, 2, &ok, "no data");
    refuse(&data, 4, 2, &ok, "do not make");
    refuse(&data, 3, 0, &ok, "no data");
    let mut nan = data.clone();
    nan[3] = f64::NAN;
    refuse(&nan, 3, 2, &ok, "point 1 has a non-finite value");
    nan[3] = f64::INFINITY;
    refuse(&nan, 3, 2, &ok, "non-finite");
    let with = |f: &dyn Fn(&mut ClusterParams)| {
        let mut p = ok.clone();
        f(&mut p);
        p
    };
    refuse(&data, 3, 2, &with(&|p| p.k = 0), "k must be");
    refuse(&data, 3, 2, &with(&|p| p.k = 4), "3 points");
    refuse(&data, 3, 2, &with(&|p| p.beta = 0.5), "beta");
    refuse(&data, 3, 2, &with(&|p| p.beta = f64::NAN), "beta");
    refuse(&data, 3, 2, &with(&|p| p.beta = 1e6), "beta");
    refuse(
        &data,
        3,
        2,
        &with(&|p| p.max_iterations = 0),
        "max_iterations",
    );
    refuse(&data, 3, 2, &with(&|p| p.tolerance = f64::NAN), "tolerance");
    refuse(
        &data,
        3,
        2,
        &with(&|p| p.initial_centres = Some(vec![0.0; 3])),
        "initial centre",
    );
}

#[test]
fn cancellation_is_honoured() {
    let (data, _) = planted(&[500, 500], 2, 1, 0.1, 2);
    for method in [
        ClusterMethod::MinkowskiWeighted,
        ClusterMethod::KMeansPlusPlus,
    ] {
        let stop = |f: f64| f < 0.05;
        let e = cluster(
            &data,
            1000,
            3,
            &ClusterParams {
                k: 10,
                method,
                ..Default::default()
            },
            &Tracker::new(&stop),
        )
        .unwrap_err();
        assert!(matches!(e, Error::Cancelled(_)), "{e:?}");
    }
}

/// `tests/fixtures/mwk_reference.txt`: the data, then per beta the reference's result.
struct Case {
    beta: f64,
    iterations: usize,
    anomalous: usize,
    criterion: f64,
    labels: Vec<u32>,
    centres: Vec<f64>,
    weights: Vec<f64>,
}

fn field<'a>(lines: &mut impl Iterator<Item = &'a str>, name: &str) -> String {
    let l = lines.next().unwrap();
    l.strip_prefix(name)
        .unwrap_or_else(|| panic!("{name}: {l}"))
        .trim()
        .to_string()
}

fn load_fixture() -> (Vec<f64>, usize, usize, Vec<Case>) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/mwk_reference.txt"
    ))
    .unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .skip(1)
        .step_by(2)
        .map(|x| x.parse().unwrap())
        .collect();
    let (n, dim, k) = (head[0], head[1], head[2]);
    let nums = |l: &str| -> Vec<f64> { l.split_whitespace().map(|x| x.parse().unwrap()).collect() };
    assert_eq!(lines.next(), Some("data"));
    let data: Vec<f64> = (0..n).flat_map(|_| nums(lines.next().unwrap())).collect();
    let mut cases = Vec::new();
    while let Some(l) = lines.next() {
        let beta: f64 = l.strip_prefix("case beta ").unwrap().parse().unwrap();
        let iterations = field(&mut lines, "iterations").parse().unwrap();
        let anomalous = field(&mut lines, "anomalous").parse().unwrap();
        let _seeds = field(&mut lines, "seed_sizes");
        let criterion = field(&mut lines, "criterion").parse().unwrap();
        let labels = field(&mut lines, "labels")
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect();
        assert_eq!(field(&mut lines, "centres"), "");
        let centres = (0..k).flat_map(|_| nums(lines.next().unwrap())).collect();
        assert_eq!(field(&mut lines, "weights"), "");
        let weights = (0..k).flat_map(|_| nums(lines.next().unwrap())).collect();
        cases.push(Case {
            beta,
            iterations,
            anomalous,
            criterion,
            labels,
            centres,
            weights,
        });
    }
    (data, dim, k, cases)
}

#[test]
fn agrees_with_the_reference_imwk_means() {
    let (data, dim, k, cases) = load_fixture();
    assert_eq!(cases.len(), 2);
    for case in &cases {
        let c = run(
            &data,
            dim,
            &ClusterParams {
                k,
                beta: case.beta,
                init_sample: 0,
                ..Default::default()
            },
        )
        .unwrap();
        let beta = case.beta;
        assert!(c.converged);
        assert_eq!(c.anomalous_clusters, case.anomalous, "beta {beta}");
        // The same partition, up to the clusters' order.
        let map = same_partition(&case.labels, &c.labels, k)
            .unwrap_or_else(|| panic!("beta {beta}: partitions differ"));
        // The reference's Minkowski centre is a step search that stops within ~1e-3 of
        // the minimiser for beta != 2 (exact mean for beta = 2); ours is exact.
        let (tol_c, tol_w) = if beta == 2.0 {
            (1e-12, 1e-12)
        } else {
            (2e-3, 2e-3)
        };
        let (mut dc, mut dw) = (0.0f64, 0.0f64);
        for (r, &ours) in map.iter().enumerate() {
            for v in 0..dim {
                let (o, rf) = (ours as usize * dim + v, r * dim + v);
                dc = dc.max((c.centres[o] - case.centres[rf]).abs());
                dw = dw.max((c.weights[o] - case.weights[rf]).abs());
            }
        }
        let dcrit = (c.criterion - case.criterion).abs() / case.criterion;
        eprintln!(
            "beta {beta}: max |centre diff| {dc:.2e}, max |weight diff| {dw:.2e}, \
             criterion rel diff {dcrit:.2e}, iterations {} (reference {})",
            c.iterations, case.iterations
        );
        assert!(dc <= tol_c, "beta {beta}: centres differ by {dc}");
        assert!(dw <= tol_w, "beta {beta}: weights differ by {dw}");
        assert!(dcrit <= if beta == 2.0 { 1e-12 } else { 1e-3 }, "{dcrit}");
        assert_eq!(c.iterations, case.iterations, "beta {beta}");
    }
}
