//! The trained model (codebook + DBN + extraction parameters): training end to end on
//! small generated meshes, extraction, the file round trip, refused files and parts
//! that do not fit together.

use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::CodebookParams;
use ldf::dbn::DbnParams;
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::icosphere;
use ldf::{Error, Mesh};

fn bumpy(sub: usize, phase: f64) -> Mesh {
    let (mut p, t) = icosphere(sub);
    for v in p.chunks_exact_mut(3) {
        let s = 1.0 + 0.12 * (3.0 * v[0] + phase).sin() * (2.0 * v[1]).cos();
        v[0] *= s;
        v[1] *= 0.7 * s;
        v[2] *= 0.5 * s;
    }
    Mesh::new(&p, &t).unwrap()
}

fn small_params() -> ModelParams {
    ModelParams {
        codebook: CodebookParams {
            clustering: ClusterParams {
                k: 6,
                ..ClusterParams::default()
            },
            ..CodebookParams::default()
        },
        dbn: DbnParams {
            hidden: vec![16, 8],
            epochs: 5,
            batch_size: 20,
            ..DbnParams::default()
        },
        samples: 40,
        ..ModelParams::default()
    }
}

#[test]
fn a_model_trains_extracts_and_round_trips_its_file() {
    let (a, b) = (bumpy(3, 0.0), bumpy(3, 0.4));
    let seen = std::sync::Mutex::new(Vec::new());
    let progress = |f: f64| {
        seen.lock().unwrap().push(f);
        true
    };
    let model = Model::train(&[&a, &b], &small_params(), &progress).unwrap();
    let seen = seen.into_inner().unwrap();
    assert!(seen.windows(2).all(|w| w[0] <= w[1]) && *seen.last().unwrap() == 1.0);
    assert_eq!(model.dbn.input_dim(), 21);
    let f = model.extract(&a, None, &NoProgress).unwrap();
    assert_eq!((f.vertices.len(), f.dim, f.data.len()), (40, 8, 320));
    assert!(f.data.iter().all(|x| (0.0..=1.0).contains(x)));
    let g = model.extract(&a, Some(&[5, 6, 7]), &NoProgress).unwrap();
    assert_eq!(g.vertices, vec![5, 6, 7]);

    let bytes = model.to_file().to_bytes().unwrap();
    let back = Model::from_bytes(&bytes).unwrap();
    assert_eq!(back, model);
    assert_eq!(back.extract(&a, None, &NoProgress).unwrap(), f);
    for cut in [0, 8, bytes.len() / 3, bytes.len() - 1] {
        assert!(matches!(
            Model::from_bytes(&bytes[..cut]),
            Err(Error::Format(_))
        ));
    }
    let mut flipped = bytes.clone();
    let last = flipped.len() - 3;
    flipped[last] ^= 0x40;
    assert!(matches!(Model::from_bytes(&flipped), Err(Error::Format(_))));
    // A codebook file is not a model; a model whose parts disagree is refused.
    let cb_bytes = model.codebook.to_file().to_bytes().unwrap();
    assert!(matches!(
        Model::from_bytes(&cb_bytes),
        Err(Error::Format(_))
    ));
    let other = Model::train(
        &[&a],
        &ModelParams {
            codebook: CodebookParams {
                clustering: ClusterParams {
                    k: 5,
                    ..ClusterParams::default()
                },
                ..CodebookParams::default()
            },
            ..small_params()
        },
        &NoProgress,
    )
    .unwrap();
    let e = Model::from_parts(
        model.codebook.clone(),
        other.dbn.clone(),
        40,
        0,
        model.lgabof.clone(),
    )
    .unwrap_err();
    assert!(e.message().contains("inputs"), "{e}");
    let cancel = |_: f64| false;
    assert!(matches!(
        Model::train(&[&a], &small_params(), &cancel),
        Err(Error::Cancelled(_))
    ));
}
