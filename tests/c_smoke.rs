//! Compiles tests/c/smoke.c (C99, -Werror) and tests/c/header_cxx.cpp with the `cc`
//! crate's compiler against include/ldf.h, links them to the libldf.so and libldf.a
//! that this `cargo test` run built, and runs them: the C ABI exactly as C sees it.

use std::path::{Path, PathBuf};
use std::process::Command;

/// target/<profile>/deps, where this `cargo test` run put the libldf.so and libldf.a it
/// built (only `cargo build` also copies them up to target/<profile>).
fn artifact_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().to_path_buf() // .../<profile>/deps/<test binary>
}

fn compiler(cpp: bool) -> cc::Build {
    let target = env!("LDF_BUILD_TARGET");
    let mut b = cc::Build::new();
    b.target(target)
        .host(target)
        .opt_level(1)
        .debug(false)
        .cargo_metadata(false)
        .cpp(cpp);
    b.warnings(true).extra_warnings(true).flag("-Werror");
    b.flag(if cpp { "-std=c++11" } else { "-std=c99" })
        .flag("-pedantic");
    b.include(Path::new(env!("CARGO_MANIFEST_DIR")).join("include"));
    b
}

/// Native libraries a static Rust library needs on Linux (`--print native-static-libs`).
const NATIVE_STATIC_LIBS: &[&str] = &[
    "-lgcc_s",
    "-lutil",
    "-lrt",
    "-lpthread",
    "-lm",
    "-ldl",
    "-lc",
];

/// The other C files of the smoke test, compiled with tests/c/smoke.c.
const SMOKE_PARTS: &[&str] = &["tests/c/smoke_dbn.c", "tests/c/smoke_model.c"];

fn build_and_run(source: &str, cpp: bool, statically: bool, args: &[&Path]) -> String {
    let libs = artifact_dir();
    let out_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let kind = if statically { "static" } else { "shared" };
    let exe = out_dir.join(format!(
        "{}-{kind}.exe",
        Path::new(source).file_stem().unwrap().to_str().unwrap()
    ));
    let mut cmd = compiler(cpp).get_compiler().to_command();
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join(source))
        .arg("-o")
        .arg(&exe);
    if source == "tests/c/smoke.c" {
        for part in SMOKE_PARTS {
            cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join(part));
        }
    }
    if statically {
        cmd.arg(libs.join("libldf.a")).args(NATIVE_STATIC_LIBS);
    } else {
        let dir = soname_dir(&libs);
        cmd.arg(format!("-L{}", dir.display())).arg("-lldf");
        cmd.arg(format!("-Wl,-rpath,{}", dir.display()));
    }
    if !cpp {
        cmd.arg("-lm");
    }
    let compiled = cmd.output().expect("run the C compiler");
    assert!(
        compiled.status.success(),
        "compiling {source} ({kind}) failed:\n{:?} {:?}\n{}",
        cmd.get_program(),
        cmd.get_args().collect::<Vec<_>>(),
        String::from_utf8_lossy(&compiled.stderr)
    );
    let run = Command::new(&exe)
        .args(args)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("run the test program");
    let stdout = String::from_utf8_lossy(&run.stdout).into_owned();
    assert!(
        run.status.success(),
        "{source} ({kind}) failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    print!("{stdout}");
    stdout
}

/// A directory where `libldf.so` and `libldf.so.<ABI>` both name the built library, as
/// an installed one would: executables record the SONAME and look for that file.
fn soname_dir(libs: &Path) -> PathBuf {
    let dir = scratch("lib-shared");
    for name in [
        "libldf.so".to_string(),
        format!("libldf.so.{}", env!("LDF_ABI_MAJOR")),
    ] {
        let link = dir.join(name);
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink(libs.join("libldf.so"), &link).unwrap();
    }
    dir
}

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn c_smoke_test_against_the_shared_library() {
    let dir = scratch("files-shared");
    let out = build_and_run("tests/c/smoke.c", false, false, &[&dir]);
    assert!(out.contains(" 0 failed"));
}

#[test]
fn c_smoke_test_against_the_static_library() {
    let dir = scratch("files-static");
    let out = build_and_run("tests/c/smoke.c", false, true, &[&dir]);
    assert!(out.contains(" 0 failed"));
}

#[test]
fn header_compiles_as_cpp_and_twice() {
    build_and_run("tests/c/header_cxx.cpp", true, false, &[]);
}

#[test]
fn shared_library_has_the_abi_soname() {
    let so = artifact_dir().join("libldf.so");
    let out = Command::new("readelf").arg("-d").arg(&so).output();
    let Ok(out) = out else {
        eprintln!("readelf not available; SONAME not checked");
        return;
    };
    let dynamic = String::from_utf8_lossy(&out.stdout);
    let want = format!("[libldf.so.{}]", env!("LDF_ABI_MAJOR"));
    assert!(
        dynamic.contains(&want),
        "SONAME {want} missing from:\n{dynamic}"
    );
}

#[test]
fn c_recognizer_test_against_the_shared_library() {
    let dir = scratch("files-recognizer");
    let out = build_and_run("tests/c/recognizer.c", false, false, &[&dir]);
    assert!(out.contains(" 0 failed"));
}

#[test]
fn c_dense_map_test_against_the_shared_library() {
    let out = build_and_run("tests/c/dense.c", false, false, &[]);
    assert!(out.contains(" 0 failed"));
}

#[test]
fn c_collection_of_dense_maps_test_against_the_shared_library() {
    let out = build_and_run("tests/c/collection_dense.c", false, false, &[]);
    assert!(out.contains(" 0 failed"));
}
