//! Shape recognition and retrieval (`ldf::recognition`): a generated collection of
//! classes (articulated tubes with different bumps, in several poses) recognized
//! perfectly; a class absent from training is no crash; descriptors invariant to rigid
//! motion and scale and stable under vertex permutation; files round-trip and every
//! field is validated at load; bad input refused with its reason; the same result on 1
//! and 3 threads; the retrieval metrics on worked cases.

use crate::threads::on_threads;
use std::sync::OnceLock;

use ldf::extract::{ExtractParams, FeatureKind, Features};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::recognition::descriptor::HistogramDistance;
use ldf::recognition::{retrieval_scores, ClassifierKind, Recognizer, RecognizerParams};
use ldf::shapes::{articulated_tube_with, TubeBump, ASYMMETRIC_BUMPS};
use ldf::{Error, Mesh};

const RINGS: usize = 36;
const AROUND: usize = 16;

const fn bump(along: f64, around: f64, height: f64, width: f64) -> TubeBump {
    TubeBump {
        along,
        around,
        height,
        width,
    }
}

/// Eight large bumps all over the tube.
const MANY_BUMPS: [TubeBump; 8] = [
    bump(0.5, 0.0, 0.6, 0.25),
    bump(0.9, 3.1, 0.6, 0.25),
    bump(1.4, 1.5, 0.6, 0.25),
    bump(1.9, 4.6, 0.6, 0.25),
    bump(2.4, 0.8, 0.6, 0.25),
    bump(2.9, 3.9, 0.6, 0.25),
    bump(3.3, 2.3, 0.6, 0.25),
    bump(3.6, 5.4, 0.6, 0.25),
];

/// The classes: a plain tube, three bumps, eight large bumps.
fn bumps(class: usize) -> &'static [TubeBump] {
    match class {
        0 => &[],
        1 => &ASYMMETRIC_BUMPS,
        _ => &MANY_BUMPS,
    }
}

const POSES: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [30.0, -20.0, 15.0],
    [-25.0, 35.0, 20.0],
    [45.0, 10.0, -30.0],
];

fn arrays(class: usize, pose: usize) -> (Vec<f64>, Vec<u32>) {
    articulated_tube_with(
        POSES[pose].map(f64::to_radians),
        RINGS,
        AROUND,
        bumps(class),
    )
}

fn tube(class: usize, pose: usize) -> Mesh {
    let (p, t) = arrays(class, pose);
    Mesh::new(&p, &t).unwrap()
}

fn small_params(seed: u64) -> ModelParams {
    let mut p = ModelParams::default();
    p.codebook.clustering.k = 16;
    p.codebook.clustering.seed = seed;
    p.codebook.descriptor.spectrum_k = 30;
    p.codebook.descriptor.agd_samples = 80;
    p.dbn.hidden = vec![48, 24];
    p.dbn.epochs = 4;
    p.dbn.seed = seed;
    p.samples = 150;
    p.lgabof.radius = 0.12;
    p
}

/// A tiny model trained on one pose of each class.
fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let meshes: Vec<Mesh> = (0..3).map(|c| tube(c, 0)).collect();
        let refs: Vec<&Mesh> = meshes.iter().collect();
        Model::train(&refs, &small_params(0), &NoProgress).unwrap()
    })
}

fn extract(mesh: &Mesh, kind: FeatureKind) -> Features {
    let ep = ExtractParams {
        kind,
        geometry: false,
        basis: false,
    };
    model().extract_with(mesh, None, &ep, &NoProgress).unwrap()
}

/// Every class x pose's features of `kind`, `[class][pose]`.
fn collection(kind: FeatureKind) -> &'static Vec<Vec<Features>> {
    static LDF: OnceLock<Vec<Vec<Features>>> = OnceLock::new();
    static SIHKS: OnceLock<Vec<Vec<Features>>> = OnceLock::new();
    let cell = match kind {
        FeatureKind::Ldf => &LDF,
        FeatureKind::Sihks => &SIHKS,
        FeatureKind::LgaBof => unreachable!("not used"),
    };
    cell.get_or_init(|| {
        (0..3)
            .map(|c| {
                (0..POSES.len())
                    .map(|p| extract(&tube(c, p), kind))
                    .collect()
            })
            .collect()
    })
}

fn names(n: usize) -> Vec<String> {
    ["plain", "three-bumps", "many-bumps"][..n]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn params(classifier: ClassifierKind) -> RecognizerParams {
    let mut p = RecognizerParams {
        classifier,
        ..RecognizerParams::default()
    };
    p.vocabulary.words = 32;
    p
}

/// Trains on poses 0 and 1 of every class.
fn trained(kind: FeatureKind, classifier: ClassifierKind) -> Recognizer {
    let c = collection(kind);
    let mut f = Vec::new();
    let mut l = Vec::new();
    for (class, poses) in c.iter().enumerate() {
        for p in &poses[..2] {
            f.push(p);
            l.push(class as u32);
        }
    }
    Recognizer::train(&f, &l, &names(3), &params(classifier), &NoProgress).unwrap()
}

#[test]
fn a_generated_collection_is_recognized_perfectly() {
    for kind in [FeatureKind::Ldf, FeatureKind::Sihks] {
        for classifier in [ClassifierKind::NearestClass, ClassifierKind::Logistic] {
            let rec = trained(kind, classifier);
            assert_eq!(rec.class_count(), 3);
            for (class, poses) in collection(kind).iter().enumerate() {
                for (p, f) in poses.iter().enumerate().skip(2) {
                    let c = rec.classify(f).unwrap();
                    assert_eq!(
                        c.label, class,
                        "{kind:?} {classifier:?}: class {class} pose {p} scored {:?}",
                        c.scores
                    );
                    assert!((c.scores.iter().sum::<f64>() - 1.0).abs() < 1e-9);
                    assert!(c.scores.iter().all(|s| (0.0..=1.0).contains(s)));
                }
            }
        }
    }
}

#[test]
fn retrieval_over_the_generated_collection_finds_its_class_first() {
    let rec = trained(FeatureKind::Ldf, ClassifierKind::NearestClass);
    let all: Vec<&Features> = collection(FeatureKind::Ldf).iter().flatten().collect();
    let labels: Vec<u32> = (0..3u32).flat_map(|c| [c; POSES.len()]).collect();
    let d: Vec<Vec<f64>> = all.iter().map(|f| rec.descriptor(f).unwrap()).collect();
    for x in &d {
        assert_eq!(x.len(), 32);
        assert!((x.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        assert!(x.iter().all(|&v| v >= 0.0));
    }
    let n = d.len();
    let dist: Vec<f64> = (0..n * n)
        .map(|k| rec.distance(&d[k / n], &d[k % n]))
        .collect();
    let s = retrieval_scores(&dist, &labels);
    assert_eq!(s.queries, 12);
    assert_eq!(s.nearest_neighbour, 1.0, "{s:?}");
    assert!(s.first_tier >= 0.9, "{s:?}");
}

#[test]
fn a_class_absent_from_training_is_no_crash() {
    let c = collection(FeatureKind::Ldf);
    let f: Vec<&Features> = vec![&c[0][0], &c[0][1], &c[1][0], &c[1][1]];
    let rec = Recognizer::train(
        &f,
        &[0, 0, 1, 1],
        &names(2),
        &params(ClassifierKind::NearestClass),
        &NoProgress,
    )
    .unwrap();
    for p in &c[2] {
        let got = rec.classify(p).unwrap();
        assert!(got.label < 2);
        assert_eq!(got.scores.len(), 2);
        assert!(got.scores.iter().all(|s| s.is_finite()));
    }
}

fn transformed(class: usize, pose: usize, f: impl Fn([f64; 3]) -> [f64; 3]) -> Mesh {
    let (p, t) = arrays(class, pose);
    let q: Vec<f64> = p
        .chunks_exact(3)
        .flat_map(|v| f([v[0], v[1], v[2]]))
        .collect();
    Mesh::new(&q, &t).unwrap()
}

/// The smallest descriptor distance between shapes of different classes.
fn between_classes(rec: &Recognizer) -> f64 {
    let c = collection(FeatureKind::Ldf);
    let mut best = f64::INFINITY;
    for a in 0..3 {
        for b in 0..3 {
            if a != b {
                for x in &c[a] {
                    for y in &c[b] {
                        let d =
                            rec.distance(&rec.descriptor(x).unwrap(), &rec.descriptor(y).unwrap());
                        best = best.min(d);
                    }
                }
            }
        }
    }
    best
}

#[test]
fn descriptors_are_invariant_to_rigid_motion_and_scale() {
    let rec = trained(FeatureKind::Ldf, ClassifierKind::NearestClass);
    let base = rec.descriptor(&collection(FeatureKind::Ldf)[0][2]).unwrap();
    let (c, s) = (0.6f64.cos(), 0.6f64.sin());
    let moved = transformed(0, 2, |[x, y, z]| {
        [c * x - s * y + 3.0, s * x + c * y - 1.0, z + 0.5]
    });
    let scaled = transformed(0, 2, |[x, y, z]| [2.5 * x, 2.5 * y, 2.5 * z]);
    let gap = between_classes(&rec);
    for (what, mesh) in [("rigid motion", moved), ("scaling by 2.5", scaled)] {
        let d = rec.distance(
            &base,
            &rec.descriptor(&extract(&mesh, FeatureKind::Ldf)).unwrap(),
        );
        assert!(
            d < 0.01 * gap && d < 1e-3,
            "{what}: distance {d:e} (between classes {gap:e})"
        );
    }
}

#[test]
fn descriptors_are_stable_under_vertex_permutation() {
    let rec = trained(FeatureKind::Ldf, ClassifierKind::NearestClass);
    let base = rec.descriptor(&collection(FeatureKind::Ldf)[1][3]).unwrap();
    let (p, t) = arrays(1, 3);
    let n = p.len() / 3;
    // A fixed permutation: new vertex i is old vertex perm[i].
    let perm: Vec<usize> = (0..n).map(|i| (i * 7919 + 13) % n).collect();
    assert!({
        let mut s = perm.clone();
        s.sort_unstable();
        s.dedup();
        s.len() == n
    });
    let mut inverse = vec![0u32; n];
    for (new, &old) in perm.iter().enumerate() {
        inverse[old] = new as u32;
    }
    let q: Vec<f64> = perm
        .iter()
        .flat_map(|&o| p[3 * o..3 * o + 3].to_vec())
        .collect();
    let u: Vec<u32> = t.iter().map(|&v| inverse[v as usize]).collect();
    let mesh = Mesh::new(&q, &u).unwrap();
    let d = rec.distance(
        &base,
        &rec.descriptor(&extract(&mesh, FeatureKind::Ldf)).unwrap(),
    );
    let gap = between_classes(&rec);
    assert!(
        d < 0.25 * gap,
        "permuted: distance {d:e} (between classes {gap:e})"
    );
    // And it is still recognized.
    assert_eq!(
        rec.classify(&extract(&mesh, FeatureKind::Ldf))
            .unwrap()
            .label,
        1
    );
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("recognition");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn labels_and_class_names_round_trip_through_the_file() {
    for classifier in [ClassifierKind::NearestClass, ClassifierKind::Logistic] {
        let rec = trained(FeatureKind::Ldf, classifier);
        let path = scratch(&format!("rec-{}.ldfr", classifier.name()));
        rec.save(&path).unwrap();
        let back = Recognizer::load(&path).unwrap();
        assert_eq!(back, rec);
        assert_eq!(back.classes, names(3));
        assert_eq!(back.labels, vec![0, 0, 1, 1, 2, 2]);
        let f = &collection(FeatureKind::Ldf)[2][3];
        assert_eq!(back.classify(f).unwrap(), rec.classify(f).unwrap());
    }
}

#[test]
fn damaged_or_inconsistent_files_are_refused() {
    let rec = trained(FeatureKind::Ldf, ClassifierKind::Logistic);
    let bytes = rec.to_bytes().unwrap();
    // A flipped bit: the checksum refuses it; a truncation too.
    let mut flipped = bytes.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 1;
    assert!(matches!(
        Recognizer::from_bytes(&flipped),
        Err(Error::Format(_))
    ));
    assert!(matches!(
        Recognizer::from_bytes(&bytes[..bytes.len() / 2]),
        Err(Error::Format(_))
    ));
    // A model file is another kind of file.
    let model_bytes = model().to_file().to_bytes().unwrap();
    assert!(matches!(
        Recognizer::from_bytes(&model_bytes),
        Err(Error::Format(_))
    ));
    // Well-formed containers whose fields fail validation.
    use ldf::container::TensorData;
    let bad = |edit: &dyn Fn(&mut ldf::container::TensorFile), want: &str| {
        let mut f = rec.to_file();
        edit(&mut f);
        match Recognizer::from_file(&f) {
            Err(Error::Format(m)) => assert!(m.contains(want), "{want}: {m}"),
            other => panic!("{want}: expected a format error, got {other:?}"),
        }
    };
    bad(
        &|f| {
            f.put(
                "train.labels",
                &[6],
                TensorData::U32(vec![0, 0, 1, 1, 2, 7]),
            )
        },
        "out of range",
    );
    bad(
        &|f| {
            f.put(
                "train.labels",
                &[6],
                TensorData::U32(vec![0, 0, 1, 1, 1, 1]),
            )
        },
        "no training shape",
    );
    bad(&|f| f.set_meta("class_1", "plain"), "same name");
    bad(&|f| f.set_meta("class_count", 1), "class_count");
    bad(&|f| f.set_meta("sigma", -1.0), "sigma");
    bad(&|f| f.set_meta("feature_kind", "mystery"), "feature kind");
    bad(&|f| f.set_meta("classifier", "svm"), "classifier");
    bad(&|f| f.set_meta("metric", "cosine"), "metric");
    bad(&|f| f.set_meta("temperature", 0.0), "temperature");
    bad(
        &|f| {
            let mut d = rec.descriptors.clone();
            d[0] += 0.5;
            f.put("train.descriptors", &[6, 32], TensorData::F64(d))
        },
        "histogram",
    );
    bad(
        &|f| {
            let mut c = rec.vocabulary.centres.clone();
            c[3] = f64::NAN;
            f.put(
                "vocabulary.centres",
                &[32, rec.vocabulary.dim],
                TensorData::F64(c),
            )
        },
        "not finite",
    );
    bad(
        &|f| {
            f.put(
                "vocabulary.scale",
                &[rec.vocabulary.dim],
                TensorData::F64(vec![0.0; rec.vocabulary.dim]),
            )
        },
        "scale",
    );
    bad(
        &|f| f.put("logistic.weights", &[3, 4], TensorData::F64(vec![0.0; 12])),
        "shape",
    );
}

fn refused(r: ldf::Result<Recognizer>, want: &str) {
    match r {
        Err(Error::InvalidArgument(m)) => assert!(m.contains(want), "{want}: {m}"),
        other => panic!(
            "{want}: expected InvalidArgument, got {:?}",
            other.map(|_| ())
        ),
    }
}

#[test]
fn bad_training_input_is_refused_with_its_reason() {
    let c = collection(FeatureKind::Ldf);
    let p = params(ClassifierKind::NearestClass);
    let f: Vec<&Features> = vec![&c[0][0], &c[1][0], &c[2][0]];
    let train =
        |f: &[&Features], l: &[u32], n: &[String]| Recognizer::train(f, l, n, &p, &NoProgress);
    refused(train(&[], &[], &names(3)), "empty");
    refused(train(&f, &[0, 1, 3], &names(3)), "out of range");
    refused(train(&f, &[0, 0, 0], &names(1)), "at least 2 classes");
    refused(
        train(&f, &[0, 0, 1], &names(3)),
        "class 2 ('many-bumps') has no training shape",
    );
    refused(train(&f, &[0, 1], &names(3)), "2 labels for 3");
    let mut foreign = c[2][0].clone();
    foreign.model_id ^= 0x5555;
    refused(
        train(&[&c[0][0], &c[1][0], &foreign], &[0, 1, 2], &names(3)),
        "another model",
    );
    let sihks = &collection(FeatureKind::Sihks)[2][0];
    refused(
        train(&[&c[0][0], &c[1][0], sihks], &[0, 1, 2], &names(3)),
        "one kind",
    );
    let mut empty = c[2][0].clone();
    empty.vertices.clear();
    empty.data.clear();
    refused(
        train(&[&c[0][0], &c[1][0], &empty], &[0, 1, 2], &names(3)),
        "non-empty",
    );
    let dup = vec!["a".to_string(), "a".to_string(), "b".to_string()];
    refused(train(&f, &[0, 1, 2], &dup), "same name");
    let mut big = params(ClassifierKind::NearestClass);
    big.vocabulary.words = 1;
    refused(
        Recognizer::train(&f, &[0, 1, 2], &names(3), &big, &NoProgress),
        "words",
    );

    // Classifying features of another kind or model.
    let rec = trained(FeatureKind::Ldf, ClassifierKind::NearestClass);
    match rec.classify(sihks) {
        Err(Error::InvalidArgument(m)) => assert!(m.contains("SI-HKS"), "{m}"),
        other => panic!("{other:?}"),
    }
    match rec.classify(&foreign) {
        Err(Error::InvalidArgument(m)) => assert!(m.contains("another model"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn training_is_deterministic_on_1_and_3_threads() {
    let run = |threads: usize| {
        on_threads(threads, || {
            (
                trained(FeatureKind::Ldf, ClassifierKind::NearestClass),
                trained(FeatureKind::Ldf, ClassifierKind::Logistic),
            )
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a, b);
    // And a different seed gives a different vocabulary.
    let c = collection(FeatureKind::Ldf);
    let f: Vec<&Features> = c.iter().flat_map(|p| &p[..2]).collect();
    let mut p = params(ClassifierKind::NearestClass);
    p.vocabulary.seed = 99;
    let other = Recognizer::train(&f, &[0, 0, 1, 1, 2, 2], &names(3), &p, &NoProgress).unwrap();
    assert_ne!(other.vocabulary.centres, a.0.vocabulary.centres);
}

#[test]
fn histogram_distances_and_retrieval_metrics_on_worked_cases() {
    let a = [0.5, 0.5, 0.0];
    let b = [0.0, 0.0, 1.0];
    assert!((HistogramDistance::ChiSquared.between(&a, &b) - 1.0).abs() < 1e-12);
    assert!((HistogramDistance::L1.between(&a, &b) - 2.0).abs() < 1e-12);
    assert_eq!(HistogramDistance::ChiSquared.between(&a, &a), 0.0);
    // Points on a line: query 0's ranking is 1 (other class), 2, 3.
    let x: [f64; 4] = [0.0, 1.0, 2.0, 3.0];
    let d: Vec<f64> = x
        .iter()
        .flat_map(|p| x.iter().map(move |q| (p - q).abs()))
        .collect();
    let s = retrieval_scores(&d, &[0, 1, 0, 0]);
    assert_eq!((s.queries, s.skipped), (3, 1));
    assert!((s.nearest_neighbour - 1.0 / 3.0).abs() < 1e-12);
    assert!((s.first_tier - 0.5).abs() < 1e-12);
    assert!((s.second_tier - 1.0).abs() < 1e-12);
    assert!((s.dcg - (1.0 + 1.0 / 3f64.log2()) / 2.0).abs() < 1e-12);
    // E-measure: 2 relevant in 3 results: P = 2/3, R = 1.
    assert!((s.e_measure - 2.0 * (2.0 / 3.0) / (2.0 / 3.0 + 1.0)).abs() < 1e-12);
    assert!((s.precision_recall[20].1 - 2.0 / 3.0).abs() < 1e-12);
    assert_eq!(s.precision_recall[0].0, 0.0);
    assert_eq!(s.precision_recall[20].0, 1.0);
}

#[test]
fn switching_the_classifier_keeps_the_vocabulary_and_equals_training_with_it() {
    let nearest = trained(FeatureKind::Ldf, ClassifierKind::NearestClass);
    let logistic = trained(FeatureKind::Ldf, ClassifierKind::Logistic);
    let switched = nearest
        .with_classifier(
            ClassifierKind::Logistic,
            &params(ClassifierKind::Logistic).logistic,
        )
        .unwrap();
    assert_eq!(switched, logistic);
    let back = switched
        .with_classifier(ClassifierKind::NearestClass, &Default::default())
        .unwrap();
    assert_eq!(back, nearest);
}
