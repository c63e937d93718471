//! Structural rules of the C boundary, checked on the source: every export runs inside
//! the guard (so a panic comes back as LDF_ERR_PANIC), and `unsafe` / `extern "C"`
//! appear nowhere outside src/ffi.

use std::fs;
use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The text of each `extern "C" fn` in `source`, from its signature to the closing brace
/// of its body (braces counted; the sources have no braces in strings that matter here).
fn exported_functions(source: &str) -> Vec<(String, String)> {
    let mut found = Vec::new();
    let mut rest = source;
    while let Some(at) = rest.find("extern \"C\" fn ") {
        let after = &rest[at + "extern \"C\" fn ".len()..];
        let name: String = after
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let open = after.find('{').unwrap();
        let mut depth = 0;
        let mut end = open;
        for (i, c) in after[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + i;
                        break;
                    }
                }
                _ => {}
            }
        }
        found.push((name, after[open..=end].to_string()));
        rest = &after[end..];
    }
    found
}

#[test]
fn every_export_runs_inside_the_guard() {
    let mut files = Vec::new();
    rust_files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src/ffi"),
        &mut files,
    );
    let mut count = 0;
    for file in files {
        let source = fs::read_to_string(&file).unwrap();
        for (name, body) in exported_functions(&source) {
            count += 1;
            // The first statement, after any comment lines.
            let first = body
                .trim_start_matches('{')
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty() && !l.starts_with("//"))
                .unwrap_or("");
            assert!(
                ["guard(", "guard_here(", "guard_or_here("]
                    .iter()
                    .any(|g| first.starts_with(g)),
                "{name} in {} does not start with one of the guards",
                file.display()
            );
        }
    }
    assert!(
        count >= 20,
        "found only {count} exports: is the scanner still right?"
    );
}

#[test]
fn unsafe_and_extern_c_live_only_in_ffi() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    // The one exception: the numerics' huge-page advice (`madvise`), one `unsafe` block
    // in its own module beside the numerics that use it (src/linalg/pages.rs says why),
    // allowed by one attribute in src/linalg/mod.rs.
    let pages = src.join("linalg").join("pages.rs");
    let linalg = src.join("linalg").join("mod.rs");
    for file in files {
        if file.starts_with(src.join("ffi")) || file == pages {
            continue;
        }
        let source = fs::read_to_string(&file).unwrap();
        for (i, line) in source.lines().enumerate() {
            let code = line.split("//").next().unwrap();
            if code.trim_start().starts_with("#![deny(unsafe_op")
                || code.trim() == "#[deny(unsafe_code)]"
                || (file == linalg && code.trim() == "#[allow(unsafe_code)]")
            {
                continue;
            }
            assert!(
                !code.contains("unsafe")
                    && !code.contains("extern \"C\"")
                    && !code.contains("no_mangle"),
                "{}:{}: `unsafe`/`extern \"C\"` outside src/ffi: {line}",
                file.display(),
                i + 1
            );
        }
    }
}

/// Every name the header defines belongs to the C API: `LDF_*` macros, `ldf_*`
/// functions, `Ldf*` types (cbindgen reads the whole crate; Rust-side constants must be
/// excluded in cbindgen.toml).
#[test]
fn the_header_defines_only_prefixed_names() {
    let header =
        fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("include/ldf.h")).unwrap();
    let mut bad = Vec::new();
    for line in header.lines() {
        let line = line.trim_start();
        if let Some(rest) = line.strip_prefix("#define ") {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.starts_with("LDF_") {
                bad.push(name);
            }
        }
    }
    assert!(
        bad.is_empty(),
        "names in include/ldf.h outside the C API: {bad:?}"
    );
}
