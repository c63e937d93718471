//! Issue 25's classes that show at the C boundary or in stored files: a cancel at the
//! last progress report (fraction 1.0) gives `LDF_ERR_CANCELLED` and leaves nothing
//! cached or made, and a codebook file whose stored descriptor parameters the API would
//! refuse is refused at load with `LDF_ERR_FORMAT` naming the field.

use std::ffi::{c_void, CString};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

use ldf::codebook::{Codebook, CodebookParams};
use ldf::container::TensorFile;
use ldf::ffi::*;
use ldf::progress::NoProgress;
use ldf::shapes::icosphere;
use ldf::{Error, Mesh};

/// Counts its calls and cancels at the last report only.
unsafe extern "C" fn cancel_at_end(fraction: f64, user_data: *mut c_void) -> i32 {
    // SAFETY: every test passes a live `AtomicUsize`.
    let calls = unsafe { &*(user_data as *const AtomicUsize) };
    calls.fetch_add(1, Ordering::Relaxed);
    i32::from(fraction >= 1.0)
}

/// Counts its calls and never cancels.
unsafe extern "C" fn count_only(_fraction: f64, user_data: *mut c_void) -> i32 {
    // SAFETY: as above.
    let calls = unsafe { &*(user_data as *const AtomicUsize) };
    calls.fetch_add(1, Ordering::Relaxed);
    0
}

type Callback = unsafe extern "C" fn(f64, *mut c_void) -> i32;

fn user(calls: &AtomicUsize) -> *mut c_void {
    calls as *const AtomicUsize as *mut c_void
}

/// A fresh mesh handle (its own, empty caches).
fn new_mesh() -> *mut LdfMesh {
    let (p, t) = icosphere(2);
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let status =
        unsafe { ldf_mesh_new(p.as_ptr(), p.len() / 3, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(status, LDF_OK);
    mesh
}

fn spectrum_params(callback: Callback, calls: &AtomicUsize) -> LdfSpectrumParams {
    LdfSpectrumParams {
        k: 20,
        progress: Some(callback),
        progress_user_data: user(calls),
    }
}

fn sihks_params(spectrum: LdfSpectrumParams) -> LdfSihksParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: as above.
    let p = unsafe {
        assert_eq!(ldf_sihks_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    LdfSihksParams { spectrum, ..p }
}

/// Runs one spectral call three times on a fresh mesh: cancelled at 1.0 (the callback
/// was called, the status says cancelled), then with a callback that goes on (it is
/// called: nothing was cached), then again (not called: now it is cached).
fn check_spectral_call(name: &str, call: impl Fn(*const LdfMesh, LdfSpectrumParams) -> LdfStatus) {
    let mesh = new_mesh();
    let calls = AtomicUsize::new(0);
    let status = call(mesh, spectrum_params(cancel_at_end, &calls));
    assert_eq!(status, LDF_ERR_CANCELLED, "{name}");
    assert!(calls.load(Ordering::Relaxed) > 0, "{name}");
    let again = AtomicUsize::new(0);
    assert_eq!(
        call(mesh, spectrum_params(count_only, &again)),
        LDF_OK,
        "{name}"
    );
    assert!(
        again.load(Ordering::Relaxed) > 0,
        "{name}: the cancelled spectrum was cached"
    );
    let cached = AtomicUsize::new(0);
    assert_eq!(
        call(mesh, spectrum_params(count_only, &cached)),
        LDF_OK,
        "{name}"
    );
    assert_eq!(cached.load(Ordering::Relaxed), 0, "{name}");
    // SAFETY: a live handle, freed once.
    unsafe { ldf_mesh_free(mesh) };
}

#[test]
fn a_cancel_at_the_last_report_cancels_the_spectral_calls() {
    let n = icosphere(2).0.len() / 3;
    check_spectral_call("ldf_mesh_spectrum_with_params", |mesh, p| {
        let mut values = vec![0.0; 20];
        let mut vectors = vec![0.0; 20 * n];
        // SAFETY: the outputs hold k and n x k doubles.
        let s = unsafe {
            ldf_mesh_spectrum_with_params(mesh, &p, values.as_mut_ptr(), vectors.as_mut_ptr())
        };
        if s != LDF_OK {
            assert!(
                values.iter().chain(&vectors).all(|&x| x == 0.0),
                "written on failure"
            );
        }
        s
    });
    check_spectral_call("ldf_mesh_sihks", |mesh, p| {
        let sp = sihks_params(p);
        let mut out = vec![0.0; n * sp.frequencies];
        // SAFETY: the output holds n x frequencies doubles.
        unsafe { ldf_mesh_sihks(mesh, &sp, out.as_mut_ptr()) }
    });
    check_spectral_call("ldf_mesh_hks", |mesh, p| {
        let times = [0.1, 1.0];
        let mut out = vec![0.0; n * times.len()];
        // SAFETY: the output holds n x n_times doubles.
        unsafe { ldf_mesh_hks(mesh, times.as_ptr(), times.len(), &p, out.as_mut_ptr()) }
    });
    check_spectral_call("ldf_mesh_wks", |mesh, p| {
        let mut out = vec![0.0; n * 4];
        // SAFETY: the output holds n x n_energies doubles.
        unsafe { ldf_mesh_wks(mesh, 4, &p, out.as_mut_ptr()) }
    });
}

fn codebook_params(callback: Option<Callback>, calls: &AtomicUsize) -> LdfCodebookParams {
    let mut p = std::mem::MaybeUninit::uninit();
    // SAFETY: as above.
    let mut p = unsafe {
        assert_eq!(ldf_codebook_params_default(p.as_mut_ptr()), LDF_OK);
        p.assume_init()
    };
    p.n_words = 6;
    p.sihks.spectrum.k = 20;
    p.agd_samples = 16;
    p.progress = callback;
    p.progress_user_data = user(calls);
    p
}

#[test]
fn a_cancel_at_the_last_report_cancels_codebook_training_and_the_lga_bof() {
    let mesh = new_mesh();
    let calls = AtomicUsize::new(0);
    let p = codebook_params(Some(cancel_at_end), &calls);
    let mut codebook = ptr::null_mut();
    let meshes = [mesh as *const LdfMesh];
    // SAFETY: one live mesh; `codebook` is an out-parameter.
    let status = unsafe { ldf_codebook_train(meshes.as_ptr(), 1, &p, &mut codebook) };
    assert_eq!(status, LDF_ERR_CANCELLED);
    assert!(calls.load(Ordering::Relaxed) > 0);
    assert!(codebook.is_null(), "a codebook was made");
    let p = codebook_params(None, &calls);
    // SAFETY: as above.
    assert_eq!(
        unsafe { ldf_codebook_train(meshes.as_ptr(), 1, &p, &mut codebook) },
        LDF_OK
    );

    // The LGA-BoF on a fresh mesh computes its descriptor, the spectrum with it.
    let other = new_mesh();
    let bof_len = unsafe { ldf_codebook_bof_len(codebook) };
    let points = [0u32, 5, 17];
    let bags = |callback: Callback, calls: &AtomicUsize| {
        let mut lp = std::mem::MaybeUninit::uninit();
        // SAFETY: as above.
        let mut lp = unsafe {
            assert_eq!(ldf_lgabof_params_default(lp.as_mut_ptr()), LDF_OK);
            lp.assume_init()
        };
        lp.progress = Some(callback);
        lp.progress_user_data = user(calls);
        let mut out = vec![0.0f32; points.len() * bof_len];
        // SAFETY: live handles; the output holds n_points x bof_len floats.
        let status = unsafe {
            ldf_mesh_lgabof(
                other,
                codebook,
                points.as_ptr(),
                points.len(),
                &lp,
                out.as_mut_ptr(),
            )
        };
        if status != LDF_OK {
            assert!(out.iter().all(|&x| x == 0.0), "written on failure");
        }
        status
    };
    let calls = AtomicUsize::new(0);
    assert_eq!(bags(cancel_at_end, &calls), LDF_ERR_CANCELLED);
    assert!(calls.load(Ordering::Relaxed) > 0);
    let again = AtomicUsize::new(0);
    assert_eq!(bags(count_only, &again), LDF_OK);
    assert!(
        again.load(Ordering::Relaxed) > 0,
        "the cancelled spectrum was cached"
    );
    // SAFETY: live handles, freed once.
    unsafe {
        ldf_codebook_free(codebook);
        ldf_mesh_free(other);
        ldf_mesh_free(mesh);
    }
}

/// A small codebook's file, to edit.
fn codebook_file() -> TensorFile {
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
    let mut params = CodebookParams::default();
    params.clustering.k = 6;
    params.descriptor.spectrum_k = 20;
    params.descriptor.agd_samples = 16;
    Codebook::train(&[&mesh], &params, &NoProgress)
        .unwrap()
        .to_file()
}

#[test]
fn stored_descriptor_parameters_are_validated_at_load_naming_the_field() {
    let file = codebook_file();
    let load = |f: &TensorFile| Codebook::from_bytes(&f.to_bytes().unwrap());
    assert!(load(&file).is_ok());
    let cases: [(&str, String, &str); 12] = [
        (
            "agd_samples",
            u64::MAX.to_string(),
            "agd_samples = 18446744073709551615 is out of range (1 ..= 4000)",
        ),
        ("agd_samples", "4001".into(), "agd_samples = 4001"),
        (
            "spectrum_k",
            "100000".into(),
            "spectrum_k = 100000 is out of range (2 ..= 1000)",
        ),
        (
            "sihks_alpha",
            "1".into(),
            "alpha is 1, expected finite and > 1",
        ),
        ("sihks_alpha", "NaN".into(), "alpha is NaN"),
        ("sihks_tau_step", "0".into(), "tau_step is 0"),
        ("sihks_tau_step", "-0.2".into(), "tau_step is -0.2"),
        (
            "sihks_tau_end",
            "0.5".into(),
            "tau_end (0.5) must be greater than tau_start (1)",
        ),
        (
            "sihks_tau_start",
            "inf".into(),
            "tau range [inf, 20] is not finite",
        ),
        ("sihks_tau_step", "0.0002".into(), "more than 65536 samples"),
        (
            "sihks_reference_area",
            "0".into(),
            "reference_area is 0, expected finite and > 0",
        ),
        ("sihks_reference_area", "-5".into(), "reference_area is -5"),
    ];
    for (key, value, expected) in cases {
        let mut f = file.clone();
        f.set_meta(key, &value);
        match load(&f) {
            Err(Error::Format(m)) => assert!(
                m.starts_with("codebook file: ") && m.contains(expected),
                "{key} = {value}: {m}"
            ),
            Err(e) => panic!("{key} = {value}: expected a format error, got {e:?}"),
            Ok(_) => panic!("{key} = {value}: loaded"),
        }
    }
}

#[test]
fn the_c_loader_refuses_a_stored_parameter_with_ldf_err_format() {
    let mut f = codebook_file();
    f.set_meta("agd_samples", u64::MAX);
    let path =
        std::env::temp_dir().join(format!("ldf-hardening-{}.safetensors", std::process::id()));
    f.save(&path).unwrap();
    let c_path = CString::new(path.to_str().unwrap()).unwrap();
    let mut codebook = ptr::null_mut();
    // SAFETY: a NUL-terminated path and an out-parameter.
    let status = unsafe { ldf_codebook_load(c_path.as_ptr(), &mut codebook) };
    std::fs::remove_file(&path).unwrap();
    assert_eq!(status, LDF_ERR_FORMAT);
    assert!(codebook.is_null());
    let mut buf = [0u8; 512];
    // SAFETY: the buffer holds `len` bytes.
    let len = unsafe { ldf_last_error(buf.as_mut_ptr().cast(), buf.len()) };
    let message = String::from_utf8_lossy(&buf[..(len - 1).min(buf.len() - 1)]);
    assert!(message.contains("agd_samples"), "{message}");
}

/// Issue 25, class 2: every eigenpair of a 10k-vertex mesh takes the dense path (4 GB),
/// which failed inside faer and came back as `LDF_ERR_PANIC` (or aborted); under a 2 GiB
/// address-space limit (a child process) it is now `LDF_ERR_TOO_LARGE` with the figure,
/// before any work.
#[cfg(target_os = "linux")]
#[test]
fn a_spectrum_too_large_for_memory_is_too_large_not_a_panic() {
    const NAME: &str = "a_spectrum_too_large_for_memory_is_too_large_not_a_panic";
    if std::env::var_os("LDF_HARDENING_CHILD").is_none() {
        let out = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "ulimit -v 2097152 && exec \"$0\" --exact {NAME} --nocapture"
            ))
            .arg(std::env::current_exe().unwrap())
            .env("LDF_HARDENING_CHILD", "1")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        return;
    }
    let (p, t) = icosphere(5);
    let n = p.len() / 3;
    let mut mesh = ptr::null_mut();
    // SAFETY: the arrays hold what the counts say.
    let status = unsafe { ldf_mesh_new(p.as_ptr(), n, t.as_ptr(), t.len() / 3, &mut mesh) };
    assert_eq!(status, LDF_OK);
    let calls = AtomicUsize::new(0);
    let mut sp = sihks_params(spectrum_params(count_only, &calls));
    sp.spectrum.k = n;
    let mut out = vec![0.0; n * sp.frequencies];
    // SAFETY: the output holds n x frequencies doubles.
    let status = unsafe { ldf_mesh_sihks(mesh, &sp, out.as_mut_ptr()) };
    let mut buf = [0u8; 512];
    // SAFETY: the buffer holds its length.
    let len = unsafe { ldf_last_error(buf.as_mut_ptr().cast(), buf.len()) };
    let message = String::from_utf8_lossy(&buf[..(len - 1).min(buf.len() - 1)]).into_owned();
    println!("{message}");
    assert_eq!(status, LDF_ERR_TOO_LARGE, "{message}");
    assert!(
        message.contains("k = 10242 eigenpairs of a 10242-vertex mesh need about 4.2 GB"),
        "{message}"
    );
    assert_eq!(calls.load(Ordering::Relaxed), 0, "work started");
    // SAFETY: a live handle, freed once.
    unsafe { ldf_mesh_free(mesh) };
}

/// Issue 25, class 1: `/dev/zero` under a mesh's name (one endless line, a PLY header
/// without end) and as a codebook path gives a status, not an abort.
#[cfg(unix)]
#[test]
fn dev_zero_as_a_path_gives_a_status() {
    let dir = std::env::temp_dir().join(format!("ldf-hardening-zero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for ext in ["obj", "off", "ply"] {
        let path = dir.join(format!("zero.{ext}"));
        std::os::unix::fs::symlink("/dev/zero", &path).unwrap();
        let c_path = CString::new(path.to_str().unwrap()).unwrap();
        let mut mesh = ptr::null_mut();
        // SAFETY: a NUL-terminated path and an out-parameter.
        let status = unsafe { ldf_mesh_read(c_path.as_ptr(), &mut mesh) };
        assert_eq!(status, LDF_ERR_FORMAT, "{ext}");
        assert!(mesh.is_null());
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let mut codebook = ptr::null_mut();
    // SAFETY: as above.
    let status = unsafe { ldf_codebook_load(c"/dev/zero".as_ptr(), &mut codebook) };
    assert_eq!(status, LDF_ERR_IO);
    assert!(codebook.is_null());
}
