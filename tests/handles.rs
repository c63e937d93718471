//! Handles (issue 25, classes 5 and 7): what the tag check detects (a zeroed fake, a
//! handle of another type: `LDF_ERR_INVALID_ARG` without anything else touched, as
//! `LDF_ERR_INVALID_ARG`'s comment in the header says), and eight threads sharing one
//! model, one mesh and one features handle calling the thread-safe calls (extract,
//! match, spectrum, save to a path of each thread's and to one shared path): no
//! spurious error, results bit-identical to one thread's.

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::ptr;
use std::time::Instant;

use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::CodebookParams;
use ldf::dbn::DbnParams;
use ldf::ffi::*;
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::icosphere;
use ldf::Mesh;

fn temp_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ldf-handles-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tiny_model() -> Model {
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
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
            ..DbnParams::default()
        },
        samples: 30,
        ..ModelParams::default()
    };
    Model::train(&[&mesh], &params, &NoProgress).unwrap()
}

fn c_path(p: &Path) -> CString {
    CString::new(p.to_str().unwrap()).unwrap()
}

/// Shared raw handles: the calls used on them are documented thread-safe.
#[derive(Clone, Copy)]
struct Shared {
    model: *const LdfModel,
    mesh: *const LdfMesh,
    reference: *const LdfFeatures,
}
// SAFETY: the handles live until every thread is joined, and only thread-safe calls
// are made on them.
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

fn new_mesh() -> *mut LdfMesh {
    let (p, t) = icosphere(2);
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let s = unsafe { ldf_mesh_new(p.as_ptr(), p.len() / 3, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(s, LDF_OK);
    mesh
}

/// What one round of calls gives, to be compared bit for bit.
#[derive(PartialEq, Debug)]
struct Round {
    features: Vec<u32>,
    matches: (Vec<u32>, Vec<u32>, Vec<u64>),
    eigenvalues: Vec<u64>,
    eigenvectors: Vec<u64>,
}

const K: usize = 8;

/// One round: extract on the shared mesh with the shared model, match against the
/// shared reference features, the shared mesh's spectrum. Each status must be LDF_OK.
fn round(s: Shared) -> Round {
    // SAFETY: live handles; the buffers hold what the counts say.
    unsafe {
        let mut f = ptr::null_mut();
        assert_eq!(ldf_extract(s.model, s.mesh, ptr::null(), &mut f), LDF_OK);
        let n = ldf_features_count(f) * ldf_features_dim(f);
        let mut data = vec![0f32; n];
        assert_eq!(ldf_features_data(f, data.as_mut_ptr(), n), LDF_OK);
        let mut m = ptr::null_mut();
        assert_eq!(ldf_match(f, s.reference, ptr::null(), &mut m), LDF_OK);
        let c = ldf_matches_count(m);
        let (mut a, mut b, mut conf) = (vec![0u32; c], vec![0u32; c], vec![0f64; c]);
        assert_eq!(
            ldf_matches_get(m, a.as_mut_ptr(), b.as_mut_ptr(), conf.as_mut_ptr(), c),
            LDF_OK
        );
        ldf_matches_free(m);
        ldf_features_free(f);
        let nv = ldf_mesh_vertex_count(s.mesh);
        let (mut ev, mut vecs) = (vec![0f64; K], vec![0f64; K * nv]);
        assert_eq!(
            ldf_mesh_spectrum(s.mesh, K, ev.as_mut_ptr(), vecs.as_mut_ptr()),
            LDF_OK
        );
        Round {
            features: data.iter().map(|x| x.to_bits()).collect(),
            matches: (a, b, conf.iter().map(|x| x.to_bits()).collect()),
            eigenvalues: ev.iter().map(|x| x.to_bits()).collect(),
            eigenvectors: vecs.iter().map(|x| x.to_bits()).collect(),
        }
    }
}

// This test found a deadlock (1 of 3 runs, 2 cores): a rayon worker running one
// caller's ldf_extract held the mesh's sampling cache mutex across a parallel loop,
// stole another caller's ldf_extract job there, and that job locked the same mutex.
// The caches now compute without their lock held (src/geodesic/cache.rs,
// src/spectrum/mod.rs).
#[test]
fn eight_threads_sharing_handles_agree_with_one_bit_for_bit() {
    let dir = temp_dir();
    let model_path = dir.join("model.ldfm");
    tiny_model().save(&model_path).unwrap();
    let mut model = ptr::null_mut();
    // SAFETY: a NUL-terminated path, a writable out-pointer.
    assert_eq!(
        unsafe { ldf_model_load(c_path(&model_path).as_ptr(), &mut model) },
        LDF_OK
    );
    let expected_file = std::fs::read(&model_path).unwrap();

    // One thread, on a mesh of its own: the reference.
    let solo_mesh = new_mesh();
    let mut reference = ptr::null_mut();
    // SAFETY: live handles.
    assert_eq!(
        unsafe { ldf_extract(model, solo_mesh, ptr::null(), &mut reference) },
        LDF_OK
    );
    let solo = Shared {
        model,
        mesh: solo_mesh,
        reference,
    };
    let expected = round(solo);
    assert_eq!(round(solo), expected);

    // Eight threads on one fresh mesh: its caches (spectrum, descriptors, sampling,
    // distance fields) are filled by whichever thread comes first.
    let shared = Shared {
        model,
        mesh: new_mesh(),
        reference,
    };
    const THREADS: usize = 8;
    const ROUNDS: usize = 100;
    let one_path = dir.join("one.ldfm");
    let start = Instant::now();
    std::thread::scope(|scope| {
        for t in 0..THREADS {
            let (own, one) = (dir.join(format!("own-{t}.ldfm")), one_path.clone());
            let expected = &expected;
            let expected_file = &expected_file;
            scope.spawn(move || {
                let s = shared;
                let (own_c, one_c) = (c_path(&own), c_path(&one));
                for r in 0..ROUNDS {
                    assert!(round(s) == *expected, "thread {t} round {r} differs");
                    // SAFETY: a live model, NUL-terminated paths.
                    unsafe {
                        assert_eq!(ldf_model_save(s.model, own_c.as_ptr()), LDF_OK);
                        assert_eq!(ldf_model_save(s.model, one_c.as_ptr()), LDF_OK);
                    }
                    assert!(std::fs::read(&own).unwrap() == *expected_file);
                }
            });
        }
    });
    let took = start.elapsed();
    assert!(std::fs::read(&one_path).unwrap() == expected_file);
    // No temporary left behind.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    eprintln!(
        "{THREADS} threads x {ROUNDS} rounds (extract, match, spectrum, 2 saves) in {took:?}"
    );
    // SAFETY: every handle is live and freed once.
    unsafe {
        ldf_features_free(reference);
        ldf_mesh_free(shared.mesh as *mut LdfMesh);
        ldf_mesh_free(solo_mesh);
        ldf_model_free(model);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A zeroed block as large as any handle, and well aligned.
fn zeroed() -> Vec<u64> {
    vec![0u64; 4096]
}

#[test]
fn a_zeroed_fake_or_a_handle_of_another_type_is_not_live() {
    let fake = zeroed();
    let mesh = new_mesh();
    // SAFETY: the fakes are readable, aligned and large enough for any handle: the tag
    // check reads them and refuses them; the real handle is live, then freed once.
    unsafe {
        let p = fake.as_ptr();
        let mut out = ptr::null_mut();
        let mut ev = [0f64; 4];
        assert_eq!(
            ldf_mesh_spectrum(p.cast(), 4, ev.as_mut_ptr(), ptr::null_mut()),
            LDF_ERR_INVALID_ARG
        );
        assert_eq!(
            ldf_extract(p.cast(), mesh, ptr::null(), &mut out),
            LDF_ERR_INVALID_ARG
        );
        assert!(out.is_null());
        assert_eq!(ldf_features_count(p.cast()), 0);
        assert_eq!(ldf_matches_count(p.cast()), 0);
        assert_eq!(ldf_codebook_size(p.cast()), 0);
        assert_eq!(ldf_dbn_output_dim(p.cast()), 0);
        assert_eq!(ldf_model_feature_dim(p.cast()), 0);
        assert_eq!(ldf_features_model_id(p.cast()), 0);
        // A mesh where a model, features or matches are expected.
        assert_eq!(
            ldf_extract(mesh.cast(), mesh, ptr::null(), &mut out),
            LDF_ERR_INVALID_ARG
        );
        assert_eq!(ldf_features_count(mesh.cast()), 0);
        assert_eq!(ldf_matches_count(mesh.cast()), 0);
        // A free of a fake is a no-op (the zeroed block is untouched).
        ldf_features_free(fake.as_ptr() as *mut LdfFeatures);
        ldf_mesh_free(fake.as_ptr() as *mut LdfMesh);
        assert!(fake.iter().all(|&x| x == 0));
        assert_eq!(ldf_mesh_vertex_count(mesh), 162);
        ldf_mesh_free(mesh);
    }
}
