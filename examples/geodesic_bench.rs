//! Times libldf's heat-method geodesics on one mesh and prints one JSON object: the
//! operator build, the factorizations, one source, and `--sources` sources (evenly
//! spaced caller indices `i * n / count`, the same as benches/geodesic_vs_potpourri3d.py).
//!
//!     cargo run --release --example geodesic_bench -- FILE [--sources 400] [--reps 5]
//!         [--time-factor 1] [--dump OUT.f64 --dump-stride 80]
//!
//! `--dump` writes the fields of sources 0, stride, 2*stride, ... of that list (caller's
//! numbering, little-endian f64, row-major) for an accuracy check against exact
//! geodesics. Threads: rayon's pool, `RAYON_NUM_THREADS` to pin it.

use std::io::Write;
use std::time::Instant;

use ldf::geodesic::heat::{HeatParams, HeatSolver};

/// CPU seconds of this process, all threads (Linux schedstat, nanoseconds); 0 where
/// unavailable. Robust to other processes sharing the machine, unlike wall time.
fn cpu_s() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return 0.0;
    };
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .sum::<f64>()
        * 1e-9
}

fn main() {
    let mut file = None;
    let (mut count, mut reps, mut time_factor) = (400usize, 5usize, 1.0f64);
    let (mut dump, mut stride) = (None, 80usize);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--sources" => count = value().parse().expect("--sources N"),
            "--reps" => reps = value().parse().expect("--reps N"),
            "--time-factor" => time_factor = value().parse().expect("--time-factor X"),
            "--dump" => dump = Some(value()),
            "--dump-stride" => stride = value().parse().expect("--dump-stride N"),
            _ => file = Some(a),
        }
    }
    let file = file.expect("usage: geodesic_bench FILE [--sources N] [--reps N]");
    let started = Instant::now();
    let mesh = ldf::Mesh::read(&file).unwrap_or_else(|e| {
        eprintln!("cannot read {file}: {e}");
        std::process::exit(1)
    });
    let read_s = started.elapsed().as_secs_f64();

    let started = Instant::now();
    mesh.operators();
    let operators_s = started.elapsed().as_secs_f64();
    let params = HeatParams { time_factor };
    let mut factor_s = Vec::new();
    let mut solver = None;
    for _ in 0..reps.max(1) {
        let started = Instant::now();
        let s = HeatSolver::new(&mesh, &params).expect("heat solver");
        factor_s.push(started.elapsed().as_secs_f64());
        solver = Some(s);
    }
    let solver = solver.expect("at least one build");

    let n_input = mesh.input_vertex_count();
    let sources_input: Vec<usize> = (0..count).map(|i| i * n_input / count).collect();
    let sources: Vec<u32> = sources_input
        .iter()
        .map(|&i| {
            mesh.working_index(i)
                .unwrap_or_else(|| panic!("source {i} was left out by cleaning"))
        })
        .collect();

    let mut one_s = Vec::new();
    let mut one_cpu_s = Vec::new();
    for r in 0..reps.max(1) * 4 {
        let s = sources[r % sources.len()];
        let (started, cpu) = (Instant::now(), cpu_s());
        let d = solver.distance(&[s]).expect("distance");
        one_s.push(started.elapsed().as_secs_f64());
        one_cpu_s.push(cpu_s() - cpu);
        assert!(d.iter().all(|x| x.is_finite()));
    }
    let mut many_s = Vec::new();
    let mut many_cpu_s = Vec::new();
    let mut fields = Vec::new();
    for _ in 0..reps.max(1) {
        let (started, cpu) = (Instant::now(), cpu_s());
        fields = solver.distances_from_each(&sources).expect("distances");
        many_s.push(started.elapsed().as_secs_f64());
        many_cpu_s.push(cpu_s() - cpu);
    }
    let finite = fields.iter().all(|x| x.is_finite());

    if let Some(path) = &dump {
        let n = mesh.vertex_count();
        let mut out = std::io::BufWriter::new(std::fs::File::create(path).expect("dump file"));
        for row in (0..count).step_by(stride.max(1)) {
            let field = mesh.scatter_to_input(&fields[row * n..(row + 1) * n], 1);
            for x in field {
                out.write_all(&x.to_le_bytes()).expect("write dump");
            }
        }
    }

    // The best of the repetitions: on a shared machine it is the least disturbed one.
    let best = |v: Vec<f64>| v.into_iter().fold(f64::INFINITY, f64::min);
    let many = best(many_s);
    println!(
        "{{\"mesh\": \"{}\", \"vertices\": {}, \"triangles\": {}, \"boundary\": {}, \
         \"threads\": {}, \"time_step\": {:e}, \"read_s\": {:.6}, \"operators_s\": {:.6}, \
         \"factor_s\": {:.6}, \"one_source_s\": {:.6}, \"one_source_cpu_s\": {:.6}, \
         \"sources\": {}, \"many_s\": {:.6}, \"many_cpu_s\": {:.6}, \"per_source_s\": {:.6}, \
         \"finite\": {}}}",
        file.replace('\\', "\\\\").replace('"', "\\\""),
        mesh.vertex_count(),
        mesh.triangle_count(),
        solver.has_boundary(),
        rayon::current_num_threads(),
        solver.time_step(),
        read_s,
        operators_s,
        best(factor_s),
        best(one_s),
        best(one_cpu_s),
        count,
        many,
        best(many_cpu_s),
        many / count as f64,
        finite
    );
}
