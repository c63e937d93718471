//! Fine-tuning a model's network for correspondence (`ldf::finetune`): on generated tube
//! poses with shared numbering, supervised fine-tuning beats the pretrained network on
//! a pose it never saw; the self-supervised mode runs without ground truth; the result
//! is the same on 1 and 3 threads; files round-trip; bad supervision is refused.

use crate::threads::on_threads;
use ldf::extract::Features;
use ldf::finetune::{Supervision, TrainingMode, TuningParams};
use ldf::matching::{match_points, MatchParams};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::{articulated_tube_with, ASYMMETRIC_BUMPS};
use ldf::{Error, Mesh};

const RINGS: usize = 40;
const AROUND: usize = 24;

fn tube(degrees: [f64; 3]) -> Mesh {
    let (p, t) = articulated_tube_with(
        degrees.map(f64::to_radians),
        RINGS,
        AROUND,
        &ASYMMETRIC_BUMPS,
    );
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

fn tuning(mode: TrainingMode) -> TuningParams {
    let mut t = TuningParams {
        mode,
        ..TuningParams::default()
    };
    t.tune.steps = 300;
    t.tune.learning_rate = 1e-3;
    t.tune.head = 16;
    t.tune.points_per_step = 60;
    t.self_supervised.partners = 2;
    t
}

fn identity(mesh: &Mesh) -> Vec<u32> {
    (0..mesh.input_vertex_count() as u32).collect()
}

/// Share of `a`'s feature points that raw nearest-neighbour matching (no refinement)
/// sends within 0.08 D of the same vertex on `b` (shared numbering).
fn raw_accuracy(model: &Model, a: &Mesh, b: &Mesh) -> f64 {
    accuracy(model, a, b, false)
}

fn accuracy(model: &Model, a: &Mesh, b: &Mesh, orient: bool) -> f64 {
    let fa: Features = model.extract(a, None, &NoProgress).unwrap();
    let fb: Features = model.extract(b, None, &NoProgress).unwrap();
    let params = MatchParams {
        orient: if orient {
            MatchParams::default().orient
        } else {
            None
        },
        ..MatchParams::default()
    };
    let matches = match_points(&fa.point_set(), &fb.point_set(), &params).unwrap();
    let right = matches
        .iter()
        .filter(|m| {
            let want = fa.vertices[m.source as usize];
            let d = b.geodesic_distance(&[want]).unwrap()[fb.vertices[m.target as usize] as usize];
            d <= 0.08 * fb.diameter
        })
        .count();
    right as f64 / matches.len() as f64
}

#[test]
fn supervised_fine_tuning_on_two_poses_beats_the_pretrained_network_on_a_third() {
    let train = [tube([30.0, -20.0, 25.0]), tube([-25.0, 35.0, -30.0])];
    let refs: Vec<&Mesh> = train.iter().collect();
    let (a, b) = (tube([0.0; 3]), tube([15.0, 10.0, -10.0]));
    // One hidden layer: on two training shapes a deeper sigmoid stack memorizes them
    // and gains nothing on a new pose (measured: 64-32 and 256-128 stacks +0 to +2
    // points; 256 alone +11 to +13 on three seeds).
    let mut params = small_params();
    params.dbn.hidden = vec![256];
    let model = Model::train(&refs, &params, &NoProgress).unwrap();
    let ids: Vec<Vec<u32>> = train.iter().map(identity).collect();
    let sup = Supervision {
        correspondences: ids.iter().map(|c| Some(c.as_slice())).collect(),
        groups: Vec::new(),
    };
    let seen = std::sync::Mutex::new(Vec::new());
    let progress = |f: f64| {
        seen.lock().unwrap().push(f);
        true
    };
    let mut t = tuning(TrainingMode::Supervised);
    t.tune.head = 32;
    let tuned = model.fine_tune(&refs, &sup, &t, &progress).unwrap();
    let seen = seen.into_inner().unwrap();
    assert!(seen.windows(2).all(|w| w[0] <= w[1]) && *seen.last().unwrap() == 1.0);
    assert_eq!(tuned.training.mode, TrainingMode::Supervised);
    assert_eq!((tuned.training.shapes, tuned.training.pairs), (2, 2));
    assert_eq!(tuned.feature_dim(), 32);
    // The loss falls.
    let l = &tuned.training.losses;
    assert!(l.len() >= 2 && l[l.len() - 1] < 0.8 * l[0], "losses {l:?}");
    let before = raw_accuracy(&model, &a, &b);
    let after = raw_accuracy(&tuned, &a, &b);
    assert!(
        after > before + 0.07,
        "raw accuracy on an unseen pose: pretrained {before:.3}, fine-tuned {after:.3}"
    );
    // Unit-length features, and the same with training in one call.
    let f = tuned.extract(&a, None, &NoProgress).unwrap();
    for row in f.data.chunks_exact(f.dim) {
        let n: f32 = row.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-4, "{n}");
    }
    let mut p = params.clone();
    p.tuning = t.clone();
    let one_call = Model::train_with(&refs, &sup, &p, &NoProgress).unwrap();
    assert_eq!(one_call.encoder, tuned.encoder);
}

#[test]
fn fine_tuning_is_the_same_on_one_and_three_threads_and_round_trips_its_file() {
    let train = [tube([30.0, -20.0, 25.0]), tube([-25.0, 35.0, -30.0])];
    let refs: Vec<&Mesh> = train.iter().collect();
    let model = Model::train(&refs, &small_params(), &NoProgress).unwrap();
    let run = |threads: usize, mode: TrainingMode| {
        let ids: Vec<Vec<u32>> = train.iter().map(identity).collect();
        let sup = Supervision {
            correspondences: if mode == TrainingMode::Supervised {
                ids.iter().map(|c| Some(c.as_slice())).collect()
            } else {
                Vec::new()
            },
            groups: Vec::new(),
        };
        let mut t = tuning(mode);
        t.tune.steps = 40;
        on_threads(threads, || {
            model.fine_tune(&refs, &sup, &t, &NoProgress).unwrap()
        })
    };
    for mode in [TrainingMode::Supervised, TrainingMode::SelfSupervised] {
        let one = run(1, mode);
        let three = run(3, mode);
        assert_eq!(one, three, "{mode:?}");
        assert_eq!(one.training.mode, mode);
        let dir = std::env::temp_dir().join(format!("ldf-finetune-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{}.ldf", mode.name()));
        one.save(&path).unwrap();
        let back = Model::load(&path).unwrap();
        assert_eq!(back, one);
        let f1 = one.extract(&train[0], None, &NoProgress).unwrap();
        let f2 = back.extract(&train[0], None, &NoProgress).unwrap();
        assert_eq!(f1.data, f2.data);
        std::fs::remove_dir_all(&dir).ok();
    }
    // The self-supervised mode used the library's own maps: some pairs had trusted
    // matches (one round checked above; two here).
    let t = tuning(TrainingMode::SelfSupervised);
    let s = model
        .fine_tune(&refs, &Supervision::default(), &t, &NoProgress)
        .unwrap();
    assert_eq!(s.training.rounds, 2);
    assert!(s.training.pairs >= 1);
}

#[test]
fn bad_supervision_is_refused_with_its_reason_and_nothing_trained() {
    let train = [tube([30.0, -20.0, 25.0]), tube([-25.0, 35.0, -30.0])];
    let refs: Vec<&Mesh> = train.iter().collect();
    let model = Model::train(&refs, &small_params(), &NoProgress).unwrap();
    let n = train[0].input_vertex_count();
    let good: Vec<u32> = (0..n as u32).collect();
    let short = vec![0u32; n - 1];
    let none = vec![u32::MAX; n];
    let mut past = good.clone();
    past[3] = u32::MAX - 1;
    let sup_t = tuning(TrainingMode::Supervised);
    let check = |corr: Vec<Option<&[u32]>>, groups: Vec<u32>, mode: TrainingMode, want: &str| {
        let sup = Supervision {
            correspondences: corr,
            groups,
        };
        let t = TuningParams {
            mode,
            ..sup_t.clone()
        };
        let e = model.fine_tune(&refs, &sup, &t, &NoProgress).unwrap_err();
        assert!(
            matches!(e, Error::InvalidArgument(_)) && e.message().contains(want),
            "{want}: {e}"
        );
    };
    let sup = TrainingMode::Supervised;
    check(
        vec![Some(&good[..]), Some(&short[..])],
        vec![],
        sup,
        "correspondence entries",
    );
    check(vec![Some(&good[..])], vec![], sup, "entry per mesh");
    check(
        vec![Some(&good[..]), Some(&none[..])],
        vec![],
        sup,
        "at least two meshes",
    );
    check(
        vec![Some(&good[..]), None],
        vec![],
        sup,
        "at least two meshes",
    );
    check(
        vec![Some(&good[..]), Some(&good[..])],
        vec![0],
        sup,
        "template groups",
    );
    check(
        vec![Some(&good[..]), Some(&good[..])],
        vec![0, 1],
        sup,
        "template group",
    );
    check(
        vec![Some(&good[..]), Some(&good[..])],
        vec![],
        TrainingMode::SelfSupervised,
        "use 'supervised'",
    );
    // An index past every other mesh's template points matches nothing there: trained
    // on the rest, not refused; but no shared index at all is.
    let shifted: Vec<u32> = (n as u32..2 * n as u32).collect();
    check(
        vec![Some(&good[..]), Some(&shifted[..])],
        vec![],
        sup,
        "share a template index",
    );
    let ok = Supervision {
        correspondences: vec![Some(&good[..]), Some(&past[..])],
        groups: vec![],
    };
    let mut t = sup_t.clone();
    t.tune.steps = 5;
    assert!(model.fine_tune(&refs, &ok, &t, &NoProgress).is_ok());
    // Parameters out of range.
    for (f, want) in [
        (
            &(|t: &mut TuningParams| t.tune.steps = 0) as &dyn Fn(&mut TuningParams),
            "steps",
        ),
        (
            &|t: &mut TuningParams| t.tune.temperature = f32::NAN,
            "temperature",
        ),
        (&|t: &mut TuningParams| t.tune.head = 1 << 20, "head"),
        (
            &|t: &mut TuningParams| t.self_supervised.rounds = 99,
            "rounds",
        ),
    ] {
        let mut t = sup_t.clone();
        f(&mut t);
        let sup = Supervision {
            correspondences: vec![Some(&good[..]), Some(&good[..])],
            groups: vec![],
        };
        let e = model.fine_tune(&refs, &sup, &t, &NoProgress).unwrap_err();
        assert!(e.message().contains(want), "{want}: {e}");
    }
    // A cancel leaves no model.
    let sup = Supervision {
        correspondences: vec![Some(&good[..]), Some(&good[..])],
        groups: vec![],
    };
    let e = model
        .fine_tune(&refs, &sup, &sup_t, &|f: f64| f < 0.5)
        .unwrap_err();
    assert!(matches!(e, Error::Cancelled(_)), "{e}");
}
