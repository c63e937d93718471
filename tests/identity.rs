//! Features of two different models (of the same width) or of two kinds are refused by
//! matching, from Rust and through the C ABI (issue 25, class 6); features of one model,
//! also saved and reloaded, match.

use std::ffi::CString;
use std::ptr;

use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::CodebookParams;
use ldf::dbn::DbnParams;
use ldf::extract::{ExtractParams, FeatureKind};
use ldf::ffi::collection::ldf_match_collection;
use ldf::ffi::*;
use ldf::matching::cycle::{match_collection_features, CycleParams};
use ldf::matching::{check_same_source, match_features, MatchMethod, MatchParams};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::icosphere;
use ldf::{Error, Mesh};

fn mesh() -> Mesh {
    let (p, t) = icosphere(2);
    Mesh::new(&p, &t).unwrap()
}

/// A tiny model; `seed` seeds the network's weights. Its width is 6, the SI-HKS's
/// (six frequencies by default), so features of the two kinds have one width.
fn model(seed: u64) -> Model {
    let params = ModelParams {
        codebook: CodebookParams {
            clustering: ClusterParams {
                k: 5,
                ..ClusterParams::default()
            },
            ..CodebookParams::default()
        },
        dbn: DbnParams {
            hidden: vec![8, 6],
            epochs: 2,
            seed,
            ..DbnParams::default()
        },
        samples: 20,
        ..ModelParams::default()
    };
    Model::train(&[&mesh()], &params, &NoProgress).unwrap()
}

fn raw() -> MatchParams {
    MatchParams {
        method: MatchMethod::Raw,
        orient: None,
        ..MatchParams::default()
    }
}

fn refused(r: ldf::Result<impl std::fmt::Debug>, what: &str) {
    match r {
        Err(Error::InvalidArgument(m)) => assert!(m.contains(what), "{m}"),
        other => panic!("expected InvalidArgument '{what}', got {other:?}"),
    }
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ldf-identity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn features_of_two_models_of_one_width_are_refused_in_rust() {
    let (a, b) = (model(1), model(2));
    assert_eq!(a.feature_dim(), b.feature_dim());
    assert_ne!(a, b);
    assert_ne!(a.id(), b.id());
    assert_ne!(a.id(), 0);
    let m = mesh();
    let fa = a.extract(&m, None, &NoProgress).unwrap();
    let fb = b.extract(&m, None, &NoProgress).unwrap();
    assert_eq!((fa.model_id, fa.kind), (a.id(), Some(FeatureKind::Ldf)));
    assert_eq!(fa.dim, fb.dim);
    refused(
        match_features(&fa, &fb, &raw()),
        "features of different models",
    );
    refused(
        match_features(&fa, &fb, &MatchParams::default()),
        "features of different models",
    );
    refused(
        match_collection_features(
            &[&fa, &fa.clone(), &fb],
            &[(0, 1), (1, 0)],
            &raw(),
            &CycleParams::default(),
            &NoProgress,
        ),
        "features of different models",
    );
    // The same model: fine, as are the same model's features on another mesh and a
    // saved and reloaded copy of the model (the same content, the same id).
    match_features(&fa, &fa.clone(), &MatchParams::default()).unwrap();
    let path = temp("a.ldfm");
    a.save(&path).unwrap();
    let reloaded = Model::load(&path).unwrap();
    assert_eq!(reloaded.id(), a.id());
    let fr = reloaded.extract(&m, None, &NoProgress).unwrap();
    assert_eq!(fr, fa);
    match_features(&fa, &fr, &MatchParams::default()).unwrap();
    match_collection_features(
        &[&fa, &fr],
        &[(0, 1), (1, 0)],
        &raw(),
        &CycleParams::default(),
        &NoProgress,
    )
    .unwrap();
    // Training is deterministic: the same parameters, the same model and id.
    assert_eq!(model(1).id(), a.id());
    // Unknown origin (features built by hand, 0 / None) is not refused.
    let mut anon = fb.clone();
    anon.model_id = 0;
    anon.kind = None;
    check_same_source(&fa, &anon).unwrap();
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn features_of_two_kinds_are_refused() {
    let a = model(1);
    let m = mesh();
    let with = |kind| ExtractParams {
        kind,
        geometry: true,
        basis: false,
    };
    let ldf = a
        .extract_with(&m, None, &with(FeatureKind::Ldf), &NoProgress)
        .unwrap();
    let bof = a
        .extract_with(&m, None, &with(FeatureKind::LgaBof), &NoProgress)
        .unwrap();
    let sihks = a
        .extract_with(&m, None, &with(FeatureKind::Sihks), &NoProgress)
        .unwrap();
    // Of another width: the width is named first.
    assert_ne!(bof.dim, ldf.dim);
    refused(match_features(&ldf, &bof, &raw()), "columns");
    // Of one width, the kinds still do not mix.
    assert_eq!(sihks.dim, ldf.dim);
    refused(
        match_features(&ldf, &sihks, &raw()),
        "features of different kinds",
    );
    refused(
        match_features(&sihks, &ldf, &raw()),
        "features of different kinds",
    );
    match_features(&sihks, &sihks.clone(), &raw()).unwrap();
}

fn last_error() -> String {
    let mut buf = vec![0u8; 1024];
    // SAFETY: `buf` holds 1024 bytes.
    let n = unsafe { ldf_last_error(buf.as_mut_ptr().cast(), buf.len()) };
    buf.truncate(n.saturating_sub(1).min(1023));
    String::from_utf8_lossy(&buf).into_owned()
}

#[test]
fn the_c_abi_refuses_features_of_two_models_and_two_kinds() {
    let (a, b) = (model(3), model(4));
    let (pa, pb) = (temp("c-a.ldfm"), temp("c-b.ldfm"));
    a.save(&pa).unwrap();
    b.save(&pb).unwrap();
    let load = |p: &std::path::Path| {
        let c = CString::new(p.to_str().unwrap()).unwrap();
        let mut out = ptr::null_mut();
        // SAFETY: a NUL-terminated path and a writable out-pointer.
        assert_eq!(unsafe { ldf_model_load(c.as_ptr(), &mut out) }, LDF_OK);
        out
    };
    let (ma, mb, ma2) = (load(&pa), load(&pb), load(&pa));
    let (p, t) = icosphere(2);
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let s = unsafe { ldf_mesh_new(p.as_ptr(), p.len() / 3, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(s, LDF_OK);
    let extract = |model: *const LdfModel, kind: i32| {
        let mut params = std::mem::MaybeUninit::uninit();
        let mut out = ptr::null_mut();
        // SAFETY: live handles, writable out-pointers.
        unsafe {
            assert_eq!(ldf_extract_params_default(params.as_mut_ptr()), LDF_OK);
            let mut params = params.assume_init();
            params.kind = kind;
            assert_eq!(ldf_extract(model, mesh, &params, &mut out), LDF_OK);
        }
        out
    };
    let fa = extract(ma, LDF_FEATURE_LDF);
    let fb = extract(mb, LDF_FEATURE_LDF);
    let fa2 = extract(ma2, LDF_FEATURE_LDF);
    let fs = extract(ma, LDF_FEATURE_SIHKS);
    // SAFETY: live handles throughout; every handle handed out is freed at the end.
    unsafe {
        assert_eq!(ldf_features_dim(fa), ldf_features_dim(fb));
        assert_eq!(ldf_features_dim(fa), ldf_features_dim(fs));
        assert_eq!(ldf_features_model_id(fa), a.id());
        assert_eq!(ldf_features_model_id(fa2), a.id());
        assert_eq!(ldf_features_model_id(fb), b.id());
        assert_eq!(ldf_features_model_id(ptr::null()), 0);
        let mut matches = ptr::null_mut();
        assert_eq!(
            ldf_match(fa, fb, ptr::null(), &mut matches),
            LDF_ERR_INVALID_ARG
        );
        assert!(matches.is_null());
        assert!(
            last_error().contains("features of different models"),
            "{}",
            last_error()
        );
        assert_eq!(
            ldf_match(fa, fs, ptr::null(), &mut matches),
            LDF_ERR_INVALID_ARG
        );
        assert!(matches.is_null());
        assert!(
            last_error().contains("features of different kinds"),
            "{}",
            last_error()
        );
        // One model loaded twice is one model.
        assert_eq!(ldf_match(fa, fa2, ptr::null(), &mut matches), LDF_OK);
        assert!(!matches.is_null());
        ldf_matches_free(matches);
        // The collection call: all of one model.
        let pairs = [0usize, 1, 1, 0];
        let mut out = [ptr::null_mut(); 2];
        let mixed = [fa as *const LdfFeatures, fb];
        let s = ldf_match_collection(
            mixed.as_ptr(),
            2,
            pairs.as_ptr(),
            2,
            ptr::null(),
            ptr::null(),
            None,
            ptr::null_mut(),
            out.as_mut_ptr(),
        );
        assert_eq!(s, LDF_ERR_INVALID_ARG);
        assert!(out.iter().all(|m| m.is_null()));
        assert!(
            last_error().contains("features of different models"),
            "{}",
            last_error()
        );
        let same = [fa as *const LdfFeatures, fa2];
        let s = ldf_match_collection(
            same.as_ptr(),
            2,
            pairs.as_ptr(),
            2,
            ptr::null(),
            ptr::null(),
            None,
            ptr::null_mut(),
            out.as_mut_ptr(),
        );
        assert_eq!(s, LDF_OK, "{}", last_error());
        for m in out {
            ldf_matches_free(m);
        }
        for f in [fa, fb, fa2, fs] {
            ldf_features_free(f);
        }
        for m in [ma, mb, ma2] {
            ldf_model_free(m);
        }
        ldf_mesh_free(mesh);
    }
    std::fs::remove_file(&pa).unwrap();
    std::fs::remove_file(&pb).unwrap();
}

#[test]
fn the_fine_tuned_encoder_is_part_of_the_identity() {
    use ldf::dbn::encoder::Encoder;
    use ldf::finetune::{Supervision, TrainingMode, TuningParams};
    let a = model(1);
    // A model with an encoder (as fine-tuning leaves it), made through the file.
    let mut tuned = a.clone();
    tuned.encoder = Some(Encoder::from_dbn(&a.dbn, 0, 0, true, 5).unwrap());
    tuned.training.mode = TrainingMode::Supervised;
    let tuned = Model::from_file(&tuned.to_file()).unwrap();
    assert_ne!(tuned.id(), a.id());
    assert_eq!(tuned.feature_dim(), a.feature_dim());
    let m = mesh();
    let ft = tuned.extract(&m, None, &NoProgress).unwrap();
    let fa = a.extract(&m, None, &NoProgress).unwrap();
    assert_eq!(ft.model_id, tuned.id());
    refused(
        match_features(&fa, &ft, &raw()),
        "features of different models",
    );
    // Fine-tuning "unsupervised" drops the encoder: the id is recomputed, back to the
    // pretrained model's.
    let back = tuned
        .fine_tune(
            &[],
            &Supervision::default(),
            &TuningParams::default(),
            &NoProgress,
        )
        .unwrap();
    assert!(back.encoder.is_none());
    assert_eq!(back.id(), a.id());
}
