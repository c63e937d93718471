//! Reads every mesh file under a folder (default: the project's shared research data,
//! `../shared/data`) and prints one line per file of what cleaning found, then totals.
//! Shows how real data looks to libldf: non-manifold SCAPE scans, TOSCA's stray pieces.
//!
//!     cargo run --release --example dataset_report [-- FOLDER]

use std::path::{Path, PathBuf};
use std::time::Instant;

fn mesh_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            mesh_files(&path, out);
        } else if matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("ply" | "off" | "obj")
        ) {
            out.push(path);
        }
    }
}

fn main() {
    let root = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "../shared/data".into()),
    );
    let mut files = Vec::new();
    mesh_files(&root, &mut files);
    if files.is_empty() {
        eprintln!("no .ply/.off/.obj files under {}", root.display());
        std::process::exit(1);
    }
    println!(
        "{:<40} {:>7} {:>7} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6} {:>8}",
        "file", "verts", "tris", "drop", "unref", "comps", "nm-e", "nm-v", "flip", "bound", "ms"
    );
    let (mut refused, mut touched) = (0, 0);
    for (i, path) in files.iter().enumerate() {
        let name = path
            .strip_prefix(&root)
            .unwrap_or(path)
            .display()
            .to_string();
        let started = Instant::now();
        match ldf::Mesh::read(path) {
            Ok(m) => {
                let r = m.report();
                let dropped = r.input_triangles - r.triangles;
                if !r.is_untouched() {
                    touched += 1;
                }
                println!(
                    "{:<40} {:>7} {:>7} {:>5} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6} {:>8.1}",
                    name,
                    r.input_vertices,
                    r.input_triangles,
                    dropped,
                    r.unreferenced_vertices,
                    r.components,
                    r.nonmanifold_edges,
                    r.nonmanifold_vertices,
                    r.inconsistently_oriented_edges,
                    r.boundary_edges,
                    started.elapsed().as_secs_f64() * 1e3
                );
            }
            Err(e) => {
                refused += 1;
                println!("{name:<40} refused: {e}");
            }
        }
        eprint!("\r{}/{} files", i + 1, files.len());
    }
    eprintln!();
    println!(
        "{} files: {} refused, {} changed by cleaning",
        files.len(),
        refused,
        touched
    );
}
