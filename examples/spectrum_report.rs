//! Computes the k smallest Laplace–Beltrami eigenpairs of a mesh and reports the time,
//! the largest relative residual and the low end of the spectrum.
//!
//!     cargo run --release --example spectrum_report [-- FILE [K [REPEAT]]]   # default: icosphere, k = 100
//!
//! `REPEAT` (default 1) solves that many times in one process, each on a freshly read
//! mesh (the spectrum is cached on a mesh), and prints each time: the first solve of a
//! process also pays for mapping its memory, later ones mostly reuse it.

use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let file = args.next();
    let k: usize = args
        .next()
        .map(|s| s.parse().expect("K must be a number"))
        .unwrap_or(100);
    let repeat: usize = args
        .next()
        .map(|s| s.parse().expect("REPEAT must be a number"))
        .unwrap_or(1);
    for _ in 0..repeat.max(1) {
        report(file.as_deref(), k);
    }
}

fn report(file: Option<&str>, k: usize) {
    let mesh = match file {
        Some(f) => ldf::Mesh::read(f),
        None => {
            let (p, t) = ldf::shapes::icosphere(5);
            ldf::Mesh::new(&p, &t)
        }
    };
    let mesh = mesh.unwrap_or_else(|e| {
        eprintln!("cannot read the mesh: {e}");
        std::process::exit(1)
    });
    let started = Instant::now();
    match mesh.spectrum(k) {
        Ok(e) => {
            println!(
                "{}: {} vertices, k = {k}: {:.3} s, max relative residual {:.1e}, {} solves, completeness by {:?}, {} pair(s) recovered, shift {}",
                file.unwrap_or("icosphere(5)"),
                mesh.vertex_count(),
                started.elapsed().as_secs_f64(),
                e.max_residual,
                e.solves,
                e.completeness,
                e.recovered,
                e.shift.map_or("none (dense)".into(), |s| format!("{s:.4}"))
            );
            let show: Vec<String> = e
                .eigenvalues
                .iter()
                .take(8)
                .map(|l| format!("{l:.4}"))
                .collect();
            println!(
                "lambda_0..7 = {}   lambda_{} = {:.4}",
                show.join(" "),
                k - 1,
                e.eigenvalues[k - 1]
            );
        }
        Err(e) => {
            eprintln!("eigensolver failed: {e}");
            std::process::exit(1)
        }
    }
}
