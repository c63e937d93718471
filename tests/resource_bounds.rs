//! Issue 25: what a caller's parameters or a file's stored sizes can make libldf
//! allocate is bounded (docs/limits.md). Each case below drives one C entry point with
//! an absurd but type-valid size on a small generated mesh, in a child process under a
//! 2 GiB address-space limit (`ulimit -v`): where a fallible path or an up-front check
//! is missing, the child aborts ("memory allocation failed") or panics instead of
//! returning a status. Every case must end in a status: `LDF_ERR_TOO_LARGE` or
//! `LDF_ERR_INVALID_ARG` (`LDF_ERR_FORMAT` for a file) with a message naming the
//! figure, or `LDF_OK` where the size is a cap that the library clamps (noted per case).
//!
//! Run one case alone with `LDF_BOUNDS_CASE=<name> cargo test --release --test suite
//! resource_bounds:: -- --nocapture` (no address-space limit then).

use std::ffi::CString;
use std::ptr;

use ldf::container::{TensorData, TensorFile};
use ldf::ffi::*;
use ldf::shapes::icosphere;

/// An absurd count: every buffer it sizes is far beyond 2 GiB, yet it is a valid
/// `size_t` whose products with small sizes do not overflow.
const HUGE: usize = 1 << 40;

const CASE_VAR: &str = "LDF_BOUNDS_CASE";
const RESULT_TAG: &str = "LDF-BOUNDS-RESULT";

/// What a case may end in.
#[derive(Clone, Copy)]
enum Expect {
    /// A refusal (`TOO_LARGE`, `INVALID_ARG` or, for files, `FORMAT`) whose message
    /// holds this text (the figure).
    Refused(&'static str),
    /// `LDF_OK` (the size is a cap the library clamps) or a refusal naming this text.
    OkOrRefused(&'static str),
}

struct Case {
    name: &'static str,
    run: fn() -> LdfStatus,
    expect: Expect,
}

fn last_error() -> String {
    let mut buf = [0u8; 1024];
    // SAFETY: the buffer holds its length.
    let len = unsafe { ldf_last_error(buf.as_mut_ptr().cast(), buf.len()) };
    String::from_utf8_lossy(&buf[..len.saturating_sub(1).min(buf.len() - 1)]).into_owned()
}

fn mesh(level: usize) -> *mut LdfMesh {
    let (p, t) = icosphere(level);
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let s = unsafe { ldf_mesh_new(p.as_ptr(), p.len() / 3, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(s, LDF_OK, "{}", last_error());
    mesh
}

/// An icosphere with a radial bump field: no symmetry, so every vertex has its own
/// descriptor and a codebook of 40 words can be trained on 162 vertices.
fn bumpy_mesh() -> *mut LdfMesh {
    let (mut p, t) = icosphere(2);
    for v in p.chunks_exact_mut(3) {
        let s = 1.0 + 0.2 * (3.0 * v[0] + 1.0).sin() * (2.0 * v[1] + 0.5).cos() + 0.1 * v[2];
        v.iter_mut().for_each(|x| *x *= s);
    }
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let s = unsafe { ldf_mesh_new(p.as_ptr(), p.len() / 3, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(s, LDF_OK, "{}", last_error());
    mesh
}

/// A model of 40 words (bags of 820 values) on [`bumpy_mesh`].
fn model_of_40_words(mesh: *const LdfMesh) -> *mut LdfModel {
    let mut p = model_params();
    p.codebook.n_words = 40;
    let (s, model) = train_model(&[mesh], &p);
    assert_eq!(s, LDF_OK, "{}", last_error());
    model
}

/// One million copies of vertex 0: a valid point list (4 MB) whose bags of 820 floats
/// take 3.3 GB.
const MANY_POINTS: usize = 1_000_000;

fn vertex_count(mesh: *const LdfMesh) -> usize {
    // SAFETY: a live handle.
    unsafe { ldf_mesh_vertex_count(mesh) }
}

fn geodesic_params(n_samples: usize) -> LdfGeodesicParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    unsafe {
        assert_eq!(ldf_geodesic_params_default(p.as_mut_ptr()), LDF_OK);
        LdfGeodesicParams {
            n_samples,
            ..p.assume_init()
        }
    }
}

/// Small and quick codebook parameters: 5 words, 20 eigenpairs, 50 AGD samples.
fn codebook_params() -> LdfCodebookParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_codebook_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.n_words = 5;
    p.sihks.spectrum.k = 20;
    p.agd_samples = 50;
    p
}

fn train_codebook(
    meshes: &[*const LdfMesh],
    p: &LdfCodebookParams,
) -> (LdfStatus, *mut LdfCodebook) {
    let mut cb = ptr::null_mut();
    // SAFETY: live mesh handles, a params struct, an out-parameter.
    let s = unsafe { ldf_codebook_train(meshes.as_ptr(), meshes.len(), p, &mut cb) };
    (s, cb)
}

fn dbn_params() -> LdfDbnParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_dbn_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.n_layers = 2;
    p.layer_sizes[0] = 8;
    p.layer_sizes[1] = 6;
    p.epochs = 2;
    p
}

fn model_params() -> LdfModelParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_model_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.codebook = codebook_params();
    p.dbn = dbn_params();
    p.samples = 30;
    p
}

fn train_model(meshes: &[*const LdfMesh], p: &LdfModelParams) -> (LdfStatus, *mut LdfModel) {
    let mut model = ptr::null_mut();
    // SAFETY: live mesh handles, a params struct, an out-parameter.
    let s = unsafe { ldf_model_train(meshes.as_ptr(), meshes.len(), p, &mut model) };
    (s, model)
}

fn tiny_model(mesh: *const LdfMesh) -> *mut LdfModel {
    let (s, model) = train_model(&[mesh], &model_params());
    assert_eq!(s, LDF_OK, "{}", last_error());
    model
}

fn features(model: *const LdfModel, mesh: *const LdfMesh, basis: bool) -> *mut LdfFeatures {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read; live handles.
    unsafe {
        assert_eq!(ldf_extract_params_default(p.as_mut_ptr()), LDF_OK);
        let mut p = p.assume_init();
        p.basis = i32::from(basis);
        let mut f = ptr::null_mut();
        let s = ldf_extract(model, mesh, &p, &mut f);
        assert_eq!(s, LDF_OK, "{}", last_error());
        f
    }
}

fn match_params() -> LdfMatchParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    unsafe {
        assert_eq!(ldf_match_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    }
}

/// Matches two extractions of one small mesh with `params`.
fn run_match(params: LdfMatchParams, basis: bool) -> LdfStatus {
    let m = mesh(2);
    let model = tiny_model(m);
    let f = features(model, m, basis);
    let mut out = ptr::null_mut();
    // SAFETY: live handles, a params struct, an out-parameter.
    unsafe { ldf_match(f, f, &params, &mut out) }
}

fn dense_params() -> LdfDenseParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_dense_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.k_start = 6;
    p.k_end = 20;
    p
}

fn run_dense(params: LdfDenseParams) -> LdfStatus {
    let m = mesh(2);
    let model = tiny_model(m);
    let f = features(model, m, false);
    let mut out = ptr::null_mut();
    // SAFETY: live handles, a params struct, an out-parameter.
    unsafe { ldf_match_dense(m, f, m, f, &params, &mut out) }
}

fn tuning_params() -> LdfTuningParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_tuning_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.mode = LDF_TRAINING_SUPERVISED;
    p.steps = 2;
    p.head = 4;
    p
}

/// Fine-tunes a tiny model on two copies of one mesh (identity correspondences).
fn run_fine_tune(tuning: LdfTuningParams) -> LdfStatus {
    let m = mesh(2);
    let model = tiny_model(m);
    let ids: Vec<u32> = (0..vertex_count(m) as u32).collect();
    let meshes = [m as *const LdfMesh, m];
    let corr = if tuning.mode == LDF_TRAINING_SUPERVISED {
        vec![ids.as_ptr(), ids.as_ptr()]
    } else {
        Vec::new()
    };
    let corr_ptr = if corr.is_empty() {
        ptr::null()
    } else {
        corr.as_ptr()
    };
    let mut out = ptr::null_mut();
    // SAFETY: live handles, a params struct, correspondences of n values each.
    unsafe {
        ldf_model_fine_tune(
            model,
            meshes.as_ptr(),
            2,
            &tuning,
            corr_ptr,
            ptr::null(),
            None,
            ptr::null_mut(),
            &mut out,
        )
    }
}

fn recognizer_params() -> LdfRecognizerParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: filled by the call before it is read.
    let mut p = unsafe {
        assert_eq!(ldf_recognizer_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.words = 4;
    p
}

fn run_recognizer(params: LdfRecognizerParams) -> LdfStatus {
    let (a, b) = (mesh(2), mesh(3));
    let model = tiny_model(a);
    let fs = [
        features(model, a, false) as *const LdfFeatures,
        features(model, b, false),
    ];
    let labels = [0u32, 1];
    let names = [c"a".as_ptr(), c"b".as_ptr()];
    let mut out = ptr::null_mut();
    // SAFETY: live handles, n labels and class names, an out-parameter.
    unsafe {
        ldf_recognizer_train(
            fs.as_ptr(),
            labels.as_ptr(),
            2,
            names.as_ptr(),
            2,
            &params,
            &mut out,
        )
    }
}

fn temp_path(name: &str) -> CString {
    let dir = std::env::temp_dir().join(format!("ldf-bounds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    CString::new(dir.join(name).to_str().unwrap()).unwrap()
}

/// A small trained codebook's file with its words replaced by `k` words of the same
/// dimension (all finite), so that its stored size K is `k` and the file still holds
/// every value it claims: `k x dim x 16` bytes of words and weights.
fn codebook_file_with_words(k: usize) -> CString {
    let m = mesh(2);
    let (s, cb) = train_codebook(&[m], &codebook_params());
    assert_eq!(s, LDF_OK, "{}", last_error());
    let path = temp_path("small.ldfc");
    // SAFETY: a live handle and a path.
    assert_eq!(unsafe { ldf_codebook_save(cb, path.as_ptr()) }, LDF_OK);
    let bytes = std::fs::read(path.to_str().unwrap()).unwrap();
    let small = ldf::codebook::Codebook::from_bytes(&bytes).unwrap();
    let mut file: TensorFile = small.to_file();
    let dim = small.dim();
    let words: Vec<f64> = (0..k * dim).map(|i| (i % 997) as f64 * 1e-3).collect();
    file.put("words", &[k, dim], TensorData::F64(words));
    file.put(
        "weights",
        &[k, dim],
        TensorData::F64(vec![1.0 / dim as f64; k * dim]),
    );
    file.set_meta("k", k);
    let big = temp_path("big.ldfc");
    file.save(std::path::Path::new(big.to_str().unwrap()))
        .unwrap();
    big
}

/// A codebook file (as far as its container goes) holding one `f32` tensor of `values`
/// zeros, written sparse (the header, then a hole): the loader reads all of it, and
/// its values must be had beside its bytes. The checksum is wrong, which the loader
/// finds only after decoding, so the file reaches the decoding.
fn sparse_codebook_file(values: usize) -> CString {
    let bytes = 4 * values;
    let mut header = format!(
        "{{\"__metadata__\":{{\"format\":\"libldf\",\"kind\":\"codebook\",\
         \"format_version\":\"1\",\"checksum\":\"00000000\"}},\
         \"words\":{{\"dtype\":\"F32\",\"shape\":[{values}],\"data_offsets\":[0,{bytes}]}}}}"
    );
    while header.len() % 8 != 0 {
        header.push(' ');
    }
    let path = temp_path("sparse.ldfc");
    let mut file = std::fs::File::create(path.to_str().unwrap()).unwrap();
    use std::io::Write;
    file.write_all(&(header.len() as u64).to_le_bytes())
        .unwrap();
    file.write_all(header.as_bytes()).unwrap();
    file.set_len((8 + header.len() + bytes) as u64).unwrap();
    path
}

fn cases() -> Vec<Case> {
    use Expect::*;
    vec![
        Case {
            name: "spectrum k",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let p = LdfSpectrumParams {
                    k: HUGE,
                    progress: None,
                    progress_user_data: ptr::null_mut(),
                };
                let mut values = [0.0f64; 4];
                // SAFETY: the call is refused before writing (the case's point).
                unsafe {
                    ldf_mesh_spectrum_with_params(m, &p, values.as_mut_ptr(), ptr::null_mut())
                }
            },
        },
        Case {
            name: "sihks frequencies",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let mut p = std::mem::MaybeUninit::uninit();
                // SAFETY: filled before read; refused before writing.
                unsafe {
                    assert_eq!(ldf_sihks_params_default(p.as_mut_ptr()), LDF_OK);
                    let mut p = p.assume_init();
                    p.frequencies = HUGE;
                    let mut out = [0.0f64; 4];
                    ldf_mesh_sihks(m, &p, out.as_mut_ptr())
                }
            },
        },
        Case {
            name: "wks energies",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let mut out = [0.0f64; 4];
                // SAFETY: refused before writing.
                unsafe { ldf_mesh_wks(m, HUGE, ptr::null(), out.as_mut_ptr()) }
            },
        },
        Case {
            name: "fps samples",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let mut out = [0u32; 4];
                // SAFETY: refused before writing.
                unsafe { ldf_mesh_fps(m, HUGE, 0, out.as_mut_ptr()) }
            },
        },
        Case {
            name: "fps_fields samples",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let p = geodesic_params(HUGE);
                let mut out = [0u32; 4];
                // SAFETY: refused before writing.
                unsafe {
                    ldf_mesh_fps_fields(m, &p, out.as_mut_ptr(), ptr::null_mut(), ptr::null_mut())
                }
            },
        },
        Case {
            name: "agd samples",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(3);
                let p = geodesic_params(HUGE);
                let mut out = [0.0f64; 4];
                // SAFETY: refused before writing.
                unsafe { ldf_mesh_agd_with_params(m, &p, out.as_mut_ptr()) }
            },
        },
        Case {
            name: "codebook n_words",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = codebook_params();
                p.n_words = HUGE;
                train_codebook(&[m], &p).0
            },
        },
        Case {
            name: "codebook spectrum k",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = codebook_params();
                p.sihks.spectrum.k = HUGE;
                train_codebook(&[m], &p).0
            },
        },
        Case {
            name: "codebook wks_energies",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = codebook_params();
                p.descriptor = LDF_DESCRIPTOR_WKS_AGD;
                p.wks_energies = HUGE;
                train_codebook(&[m], &p).0
            },
        },
        Case {
            name: "codebook agd_samples",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = codebook_params();
                p.agd_samples = HUGE;
                train_codebook(&[m], &p).0
            },
        },
        Case {
            name: "codebook max_points_per_shape (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = codebook_params();
                p.max_points_per_shape = HUGE;
                train_codebook(&[m], &p).0
            },
        },
        Case {
            name: "codebook_train_descriptors n_words",
            expect: Refused("1099511627776"),
            run: || {
                let rows: Vec<f64> = (0..200).map(|i| (i as f64 * 0.37).sin()).collect();
                let blocks = [rows.as_ptr()];
                let counts = [100usize];
                let mut p = codebook_params();
                p.n_words = HUGE;
                let mut cb = ptr::null_mut();
                // SAFETY: one block of 100 rows of 2 values.
                unsafe {
                    ldf_codebook_train_descriptors(
                        blocks.as_ptr(),
                        counts.as_ptr(),
                        1,
                        2,
                        &p,
                        &mut cb,
                    )
                }
            },
        },
        Case {
            name: "lgabof nodes_per_ball (a cap)",
            expect: OkOrRefused("18446744073709551615"),
            run: || {
                let m = mesh(2);
                let (s, cb) = train_codebook(&[m], &codebook_params());
                assert_eq!(s, LDF_OK, "{}", last_error());
                let mut p = std::mem::MaybeUninit::uninit();
                // SAFETY: filled before read; out holds 2 bags of 15 values.
                unsafe {
                    assert_eq!(ldf_lgabof_params_default(p.as_mut_ptr()), LDF_OK);
                    let mut p = p.assume_init();
                    p.nodes_per_ball = usize::MAX;
                    p.radius = 1.0;
                    let points = [0u32, 7];
                    let mut out = vec![0f32; 2 * ldf_codebook_bof_len(cb)];
                    ldf_mesh_lgabof(m, cb, points.as_ptr(), 2, &p, out.as_mut_ptr())
                }
            },
        },
        Case {
            name: "lgabof exact sum (every vertex an anchor), 41k vertices",
            expect: Refused("anchors over a mesh of 40962 vertices"),
            run: || {
                let small = mesh(2);
                let (s, cb) = train_codebook(&[small], &codebook_params());
                assert_eq!(s, LDF_OK, "{}", last_error());
                let m = mesh(6);
                let mut p = std::mem::MaybeUninit::uninit();
                // SAFETY: filled before read; out holds 400 bags.
                unsafe {
                    assert_eq!(ldf_lgabof_params_default(p.as_mut_ptr()), LDF_OK);
                    let mut p = p.assume_init();
                    p.nodes_per_ball = 0;
                    let points: Vec<u32> = (0..400).map(|i| i * 100).collect();
                    let mut out = vec![0f32; points.len() * ldf_codebook_bof_len(cb)];
                    ldf_mesh_lgabof(m, cb, points.as_ptr(), points.len(), &p, out.as_mut_ptr())
                }
            },
        },
        Case {
            name: "extract LGA-BoFs at 10^6 caller points",
            expect: Refused("1000000 feature points"),
            run: || {
                let m = bumpy_mesh();
                let model = model_of_40_words(m);
                let points = vec![0u32; MANY_POINTS];
                let mut p = std::mem::MaybeUninit::uninit();
                // SAFETY: filled before read; live handles; the point list holds its count.
                unsafe {
                    assert_eq!(ldf_extract_params_default(p.as_mut_ptr()), LDF_OK);
                    let mut p = p.assume_init();
                    p.kind = LDF_FEATURE_LGABOF;
                    p.geometry = 0;
                    p.vertices = points.as_ptr();
                    p.n_vertices = points.len();
                    let mut f = ptr::null_mut();
                    ldf_extract(model, m, &p, &mut f)
                }
            },
        },
        Case {
            name: "extract local deep features at 10^6 caller points",
            expect: Refused("1000000 feature points"),
            run: || {
                let m = bumpy_mesh();
                let model = model_of_40_words(m);
                let points = vec![0u32; MANY_POINTS];
                let mut p = std::mem::MaybeUninit::uninit();
                // SAFETY: as above.
                unsafe {
                    assert_eq!(ldf_extract_params_default(p.as_mut_ptr()), LDF_OK);
                    let mut p = p.assume_init();
                    p.geometry = 0;
                    p.vertices = points.as_ptr();
                    p.n_vertices = points.len();
                    let mut f = ptr::null_mut();
                    ldf_extract(model, m, &p, &mut f)
                }
            },
        },
        Case {
            name: "lgabof at 10^6 points",
            expect: Refused("1000000 feature points"),
            run: || {
                let m = bumpy_mesh();
                let model = model_of_40_words(m);
                let mut cb = ptr::null_mut();
                // SAFETY: live handles, an out-parameter.
                assert_eq!(unsafe { ldf_model_codebook(model, &mut cb) }, LDF_OK);
                let points = vec![0u32; MANY_POINTS];
                // The output would be 820 x 10^6 floats (3.3 GB), more than any caller
                // under the limit holds: a dangling pointer stands for it, and the call
                // must refuse before it forms the output (the case's point).
                let out = ptr::NonNull::<f32>::dangling().as_ptr();
                // SAFETY: see above.
                unsafe { ldf_mesh_lgabof(m, cb, points.as_ptr(), points.len(), ptr::null(), out) }
            },
        },
        Case {
            name: "codebook file of 40000 words",
            expect: Refused("40000"),
            run: || {
                let path = codebook_file_with_words(40_000);
                let mut cb = ptr::null_mut();
                // SAFETY: a path and an out-parameter.
                let s = unsafe { ldf_codebook_load(path.as_ptr(), &mut cb) };
                if s != LDF_OK {
                    return s;
                }
                let m = mesh(2);
                let points = [0u32];
                // The output would be 800020000 floats (3.2 GB): no caller under the
                // limit can hold it, so a dangling pointer stands for it; the call must
                // refuse before it forms the output (the case's point), which it did not.
                let out = ptr::NonNull::<f32>::dangling().as_ptr();
                // SAFETY: see above.
                unsafe { ldf_mesh_lgabof(m, cb, points.as_ptr(), 1, ptr::null(), out) }
            },
        },
        Case {
            name: "codebook file of 1.2 GB of values",
            expect: Refused("1200000000 bytes"),
            run: || {
                let path = sparse_codebook_file(300_000_000);
                let mut cb = ptr::null_mut();
                // SAFETY: a path and an out-parameter.
                unsafe { ldf_codebook_load(path.as_ptr(), &mut cb) }
            },
        },
        Case {
            name: "mesh file declaring 10^12 vertices",
            expect: Refused("1000000000000"),
            run: || {
                let path = temp_path("declared.off");
                std::fs::write(
                    path.to_str().unwrap(),
                    "OFF\n1000000000000 1000000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                )
                .unwrap();
                let mut m = ptr::null_mut();
                // SAFETY: a path and an out-parameter.
                unsafe { ldf_mesh_read(path.as_ptr(), &mut m) }
            },
        },
        Case {
            name: "dbn layer size",
            expect: Refused("1099511627776"),
            run: || {
                let data: Vec<f32> = (0..400).map(|i| (i % 10) as f32 / 10.0).collect();
                let mut p = dbn_params();
                p.layer_sizes[0] = HUGE;
                let mut dbn = ptr::null_mut();
                // SAFETY: 100 x 4 floats.
                unsafe { ldf_dbn_train(data.as_ptr(), 100, 4, &p, &mut dbn) }
            },
        },
        Case {
            name: "dbn two wide layers",
            expect: Refused("1048576"),
            run: || {
                let data: Vec<f32> = (0..400).map(|i| (i % 10) as f32 / 10.0).collect();
                let mut p = dbn_params();
                p.layer_sizes[0] = 1 << 20;
                p.layer_sizes[1] = 1 << 20;
                let mut dbn = ptr::null_mut();
                // SAFETY: 100 x 4 floats.
                unsafe { ldf_dbn_train(data.as_ptr(), 100, 4, &p, &mut dbn) }
            },
        },
        Case {
            name: "dbn batch_size (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let data: Vec<f32> = (0..400).map(|i| (i % 10) as f32 / 10.0).collect();
                let mut p = dbn_params();
                p.batch_size = HUGE;
                let mut dbn = ptr::null_mut();
                // SAFETY: 100 x 4 floats.
                unsafe { ldf_dbn_train(data.as_ptr(), 100, 4, &p, &mut dbn) }
            },
        },
        Case {
            name: "model samples (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = model_params();
                p.samples = HUGE;
                train_model(&[m], &p).0
            },
        },
        Case {
            name: "model dbn layer size",
            expect: Refused("1099511627776"),
            run: || {
                let m = mesh(2);
                let mut p = model_params();
                p.dbn.layer_sizes[1] = HUGE;
                train_model(&[m], &p).0
            },
        },
        Case {
            name: "match spectral candidates (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = match_params();
                p.method = LDF_MATCH_SPECTRAL;
                p.spectral.candidates = HUGE;
                run_match(p, false)
            },
        },
        Case {
            name: "match orientation candidates (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = match_params();
                p.orientation.candidates = HUGE;
                run_match(p, false)
            },
        },
        Case {
            name: "match orientation neighbours (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = match_params();
                p.orientation.neighbours = HUGE;
                run_match(p, false)
            },
        },
        Case {
            name: "match zoomout samples (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = match_params();
                p.zoomout = 1;
                p.zoomout_params.k_end = 20;
                p.zoomout_params.samples = HUGE;
                run_match(p, true)
            },
        },
        Case {
            name: "match zoomout k_end",
            expect: Refused("1099511627776"),
            run: || {
                let mut p = match_params();
                p.zoomout = 1;
                p.zoomout_params.k_end = HUGE;
                run_match(p, true)
            },
        },
        Case {
            name: "dense samples (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = dense_params();
                p.samples = HUGE;
                run_dense(p)
            },
        },
        Case {
            name: "dense k_end",
            expect: Refused("1099511627776"),
            run: || {
                let mut p = dense_params();
                p.k_end = HUGE;
                run_dense(p)
            },
        },
        Case {
            name: "recognizer words",
            expect: Refused("1099511627776"),
            run: || {
                let mut p = recognizer_params();
                p.words = HUGE;
                run_recognizer(p)
            },
        },
        Case {
            name: "recognizer max_points (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut p = recognizer_params();
                p.max_points = HUGE;
                run_recognizer(p)
            },
        },
        Case {
            name: "tuning points_per_step (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut t = tuning_params();
                t.points_per_step = HUGE;
                run_fine_tune(t)
            },
        },
        Case {
            name: "tuning targets_per_step (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut t = tuning_params();
                t.targets_per_step = HUGE;
                run_fine_tune(t)
            },
        },
        Case {
            name: "tuning head",
            expect: Refused("1099511627776"),
            run: || {
                let mut t = tuning_params();
                t.head = HUGE;
                run_fine_tune(t)
            },
        },
        Case {
            name: "tuning partners (a cap)",
            expect: OkOrRefused("1099511627776"),
            run: || {
                let mut t = tuning_params();
                t.mode = LDF_TRAINING_SELF;
                t.partners = HUGE;
                run_fine_tune(t)
            },
        },
    ]
}

/// The result line a child prints.
fn report(status: LdfStatus) {
    let message = if status == LDF_OK {
        String::new()
    } else {
        last_error()
    };
    println!("\n{RESULT_TAG} {status} {}", message.replace('\n', " "));
}

fn judge(case: &Case, status: LdfStatus, message: &str) -> std::result::Result<(), String> {
    let refused = [LDF_ERR_TOO_LARGE, LDF_ERR_INVALID_ARG, LDF_ERR_FORMAT].contains(&status);
    let (figure, ok_allowed) = match case.expect {
        Expect::Refused(f) => (f, false),
        Expect::OkOrRefused(f) => (f, true),
    };
    if status == LDF_OK && ok_allowed {
        return Ok(());
    }
    if refused && message.contains(figure) {
        return Ok(());
    }
    Err(format!(
        "status {status} ({}), message '{message}' (expected {}a refusal naming {figure})",
        // SAFETY: a static string for any code.
        unsafe { std::ffi::CStr::from_ptr(ldf_status_name(status)) }.to_string_lossy(),
        if ok_allowed { "LDF_OK or " } else { "" }
    ))
}

/// Every case in a child of its own, under a 2 GiB address-space limit (and a time
/// limit, so a case that computes for ever fails instead of hanging the suite).
#[cfg(unix)]
#[test]
fn absurd_sizes_give_a_status_under_a_2_gib_address_space_limit() {
    const NAME: &str =
        "resource_bounds::absurd_sizes_give_a_status_under_a_2_gib_address_space_limit";
    if let Some(name) = std::env::var_os(CASE_VAR) {
        let name = name.to_string_lossy();
        let case = cases()
            .into_iter()
            .find(|c| c.name == name)
            .expect("a known case");
        report((case.run)());
        return;
    }
    let mut failures = Vec::new();
    for case in cases() {
        let out = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v 2097152 && exec timeout 300 \"$0\" --exact {NAME} --nocapture --test-threads 1"
            ))
            .arg(std::env::current_exe().unwrap())
            .env(CASE_VAR, case.name)
            .env("RAYON_NUM_THREADS", "2")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let line = stdout
            .lines()
            .find_map(|l| l.find(RESULT_TAG).map(|i| &l[i + RESULT_TAG.len()..]));
        let verdict = match line {
            None => Err(format!(
                "no status: the child ended with {} (an abort or a panic)\n{}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .rev()
                    .take(6)
                    .collect::<Vec<_>>()
                    .join("\n")
            )),
            Some(rest) => {
                let rest = rest.trim_start();
                let (code, message) = rest.split_once(' ').unwrap_or((rest, ""));
                judge(&case, code.parse().unwrap_or(-1), message)
            }
        };
        println!(
            "{:45} {}",
            case.name,
            match &verdict {
                Ok(()) => format!("ok: {}", line.unwrap_or("").trim()),
                Err(e) => format!("FAILED: {e}"),
            }
        );
        if let Err(e) = verdict {
            failures.push(format!("{}: {e}", case.name));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
