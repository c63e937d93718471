//! Writes a mesh's intrinsic Delaunay operators for the peer check against the
//! `robust-laplacian` package (benches/intrinsic_laplacian/compare.sh), and times them.
//!
//!     cargo run --release --example intrinsic_laplacian_dump -- MESH OUT_DIR [REPS]
//!
//! `MESH` is a mesh file (PLY, OFF, OBJ), `sliver-sphere` (a generated unit sphere of
//! 60 rings of 10 vertices, each ring turned half a step: every triangle a sliver with
//! an angle of about 150 degrees) or `t-junction` (a generated non-manifold mesh: a
//! jittered flat 24 x 24 grid with a jittered sheet standing on its middle line, three
//! triangles on each of that line's edges). `OUT_DIR` gets, as raw little-endian arrays, the
//! working mesh (`V.f64`, `n x 3`; `F.u32`, `m x 3`: the cleaned mesh the operators are
//! built on, so both libraries see the same triangles), `L` in CSR form (`L_ptr.u64`,
//! `L_idx.u32`, `L_val.f64`: positive semi-definite, `L_ij = -w_ij`) and the lumped mass
//! (`M.f64`), and `time.txt`: the median of `REPS` (default 5) builds of the intrinsic
//! operators on a fresh mesh each (tufted cover, mollification, flips, assembly; the
//! mesh's cleaning and geometry not included), in seconds, then the cotan operators';
//! `eig.f64`: the 20 smallest eigenvalues of `L phi = lambda M phi` (libldf's solver).

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use ldf::progress::NoProgress;
use ldf::{Laplacian, Mesh};

/// Eigenvalues written for the spectral comparison.
const EIGENVALUES: usize = 20;

/// A flat jittered `n x n` grid on `z = 0` with a jittered vertical sheet standing on
/// its middle line `y = 0.5` (sharing that line's vertices): every edge of the line has
/// three triangles, and the jitter leaves many pairs not Delaunay.
fn t_junction(n: usize) -> (Vec<f64>, Vec<u32>) {
    assert!(n.is_multiple_of(2));
    let h = 1.0 / n as f64;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut jitter = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        0.35 * h * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
    };
    let mut p = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let inner = i > 0 && i < n && j > 0 && j < n && 2 * j != n;
            let (dx, dy) = if inner {
                (jitter(), jitter())
            } else {
                (0.0, 0.0)
            };
            p.extend([i as f64 * h + dx, j as f64 * h + dy, 0.0]);
        }
    }
    let flat = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let rows = n / 2;
    let sheet0 = (n + 1) * (n + 1);
    for k in 1..=rows {
        for i in 0..=n {
            let inner = i > 0 && i < n && k < rows;
            let (dx, dz) = if inner {
                (jitter(), jitter())
            } else {
                (0.0, 0.0)
            };
            p.extend([i as f64 * h + dx, 0.5, k as f64 * h + dz]);
        }
    }
    let sheet = |i: usize, k: usize| {
        if k == 0 {
            flat(i, n / 2)
        } else {
            (sheet0 + (k - 1) * (n + 1) + i) as u32
        }
    };
    let mut t = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (a, b, c, d) = (
                flat(i, j),
                flat(i + 1, j),
                flat(i + 1, j + 1),
                flat(i, j + 1),
            );
            t.extend([a, b, c, a, c, d]);
        }
    }
    for k in 0..rows {
        for i in 0..n {
            let (a, b, c, d) = (
                sheet(i, k),
                sheet(i + 1, k),
                sheet(i + 1, k + 1),
                sheet(i, k + 1),
            );
            t.extend([a, b, d, b, c, d]);
        }
    }
    (p, t)
}

fn write<T: Copy>(dir: &Path, name: &str, values: &[T], bytes: impl Fn(T) -> Vec<u8>) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join(name)).unwrap());
    for &v in values {
        f.write_all(&bytes(v)).unwrap();
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (source, out) = (&args[1], Path::new(&args[2]));
    let reps: usize = args.get(3).map_or(5, |r| r.parse().unwrap());
    std::fs::create_dir_all(out).unwrap();
    let load = || {
        if source == "sliver-sphere" {
            let (p, t) = ldf::shapes::sliver_sphere(60, 10);
            Mesh::new(&p, &t).unwrap()
        } else if source == "t-junction" {
            let (p, t) = t_junction(24);
            Mesh::new(&p, &t).unwrap()
        } else {
            Mesh::read(source).unwrap()
        }
    };
    let time = |kind| {
        let times = (0..reps)
            .map(|_| {
                let m = load();
                let start = Instant::now();
                m.operators_of(kind).unwrap();
                start.elapsed().as_secs_f64()
            })
            .collect();
        median(times)
    };
    let (t_idt, t_cot) = (time(Laplacian::IntrinsicDelaunay), time(Laplacian::Cotan));
    let m = load();
    let ops = m.operators_of(Laplacian::IntrinsicDelaunay).unwrap();
    let v: Vec<f64> = m.positions().iter().flatten().copied().collect();
    let f: Vec<u32> = m.triangles().iter().flatten().copied().collect();
    // L is symmetric: its CSC columns are its CSR rows.
    let l = &ops.stiffness;
    let ptr: Vec<u64> = l.symbolic().col_ptr().iter().map(|&x| x as u64).collect();
    let idx: Vec<u32> = l.symbolic().row_idx().iter().map(|&x| x as u32).collect();
    write(out, "V.f64", &v, |x: f64| x.to_le_bytes().to_vec());
    write(out, "F.u32", &f, |x: u32| x.to_le_bytes().to_vec());
    write(out, "L_ptr.u64", &ptr, |x: u64| x.to_le_bytes().to_vec());
    write(out, "L_idx.u32", &idx, |x: u32| x.to_le_bytes().to_vec());
    write(out, "L_val.f64", l.val(), |x: f64| x.to_le_bytes().to_vec());
    write(out, "M.f64", &ops.mass, |x: f64| x.to_le_bytes().to_vec());
    std::fs::write(out.join("time.txt"), format!("{t_idt} {t_cot}\n")).unwrap();
    // The smallest eigenvalues of L phi = lambda M phi by libldf's own solver.
    let k = EIGENVALUES.min(m.vertex_count() - 1);
    let pairs = m
        .spectrum_of(Laplacian::IntrinsicDelaunay, k, &NoProgress)
        .unwrap();
    write(out, "eig.f64", &pairs.eigenvalues, |x: f64| {
        x.to_le_bytes().to_vec()
    });
    // Vertex pairs of the intrinsic L that are no edge of the mesh: the flips' new
    // edges (a pair with two intrinsic edges counts once).
    let cotan = m.operators().stiffness.symbolic();
    let column = |s: faer::sparse::SymbolicSparseColMatRef<'_, usize>, j: usize| {
        s.row_idx()[s.col_ptr()[j]..s.col_ptr()[j + 1]].to_vec()
    };
    let new_pairs: usize = (0..m.vertex_count())
        .map(|j| {
            let old = column(cotan, j);
            column(l.symbolic(), j)
                .iter()
                .filter(|i| old.binary_search(i).is_err())
                .count()
        })
        .sum::<usize>()
        / 2;
    println!(
        "{source}: {} vertices, {} triangles; intrinsic Delaunay {:.4} s, cotan {:.4} s \
         (median of {reps}); {new_pairs} vertex pairs joined by flips",
        m.vertex_count(),
        m.triangle_count(),
        t_idt,
        t_cot
    );
}
