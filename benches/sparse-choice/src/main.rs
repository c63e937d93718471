//! faer vs nalgebra-sparse for libldf's sparse-matrix-and-solver role.
//!
//! The benchmark behind the dependency decision (libldf uses faer). By hand only, from
//! this folder:
//!
//! ```text
//! cargo run --release                       # default meshes from ../../../shared/data
//! cargo run --release -- MESH.ply [MESH.ply ...] [--timeout 120] [--mem-limit-gib 4] [--reps 5]
//! ```
//!
//! For each mesh it builds A = M + t L (t = mean edge length squared: the heat-method
//! matrix, SPD) from `ldf::Mesh::operators()`, converts it to each library's CSC form and
//! times:
//!
//! - faer 0.24 (`SymbolicLlt::try_new` + `Llt::try_new_with_symbolic`, AMD ordering, which
//!   is what `sp_cholesky(Side::Lower)` does), on 1 thread (`Par::Seq`) and on 2
//!   (`Par::rayon(2)`);
//! - nalgebra-sparse (`CscCholesky::factor`, single-threaded, no fill-reducing ordering of
//!   its own): once on A permuted with faer's AMD ordering (what libldf would have to do
//!   with nalgebra-sparse), and once in the natural (file) order, as the crate ships. The
//!   natural-order run is done in a child process that is killed past `--timeout` seconds
//!   or `--mem-limit-gib` of resident memory, and is skipped when the predicted factor
//!   (exact column counts from the elimination tree, computed in O(n) memory) would not fit.
//!
//! Timed: the factorization, one solve with a random right-hand side, 32 solves one after
//! the other, one solve of a 32-column block, and a sparse matrix-vector product. Checked:
//! the residual ||A x - b|| / ||b|| (with an SpMV independent of both libraries), and the
//! factor's nonzeros. It never fails on a time.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, simplicial, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Accum, Mat, Par, Side};
use nalgebra::DMatrix;
use nalgebra_sparse::factorization::{CscCholesky, CscSymbolicCholesky};
use nalgebra_sparse::ops::serial::{spmm_csc_dense, spmm_csr_dense};
use nalgebra_sparse::ops::Op;
use nalgebra_sparse::{CscMatrix, CsrMatrix};

// ------------------------------------------------------------------------------ input

/// The heat-method matrix in full symmetric CSC storage (rows sorted in each column).
struct Problem {
    name: String,
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    val: Vec<f64>,
    t: f64,
    how_read: String,
}

/// Binary little-endian PLY: float x y z, faces as uchar count + int indices (the data set's
/// layout). Used when `ldf::Mesh::read` is not available.
fn read_ply(path: &Path) -> Result<(Vec<f64>, Vec<u32>), String> {
    let mut data = Vec::new();
    std::fs::File::open(path).and_then(|mut f| f.read_to_end(&mut data)).map_err(|e| format!("{}: {e}", path.display()))?;
    let marker = b"end_header\n";
    let end = data.windows(marker.len()).position(|w| w == marker).ok_or("no end_header")? + marker.len();
    let header = std::str::from_utf8(&data[..end]).map_err(|e| e.to_string())?;
    if !header.contains("format binary_little_endian 1.0") {
        return Err("not binary little-endian PLY".into());
    }
    let (mut nv, mut nf) = (0usize, 0usize);
    for line in header.lines() {
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.len() == 3 && t[0] == "element" {
            match t[1] {
                "vertex" => nv = t[2].parse().map_err(|_| "bad vertex count")?,
                "face" => nf = t[2].parse().map_err(|_| "bad face count")?,
                other => return Err(format!("unexpected element {other}")),
            }
        }
    }
    let need = end + nv * 12 + nf * 13;
    if data.len() != need {
        return Err(format!("size {} != expected {need} (not float xyz + triangles?)", data.len()));
    }
    let f32_at = |o: usize| f32::from_le_bytes(data[o..o + 4].try_into().unwrap()) as f64;
    let positions: Vec<f64> = (0..nv * 3).map(|k| f32_at(end + 4 * k)).collect();
    let mut triangles = Vec::with_capacity(nf * 3);
    let base = end + nv * 12;
    for f in 0..nf {
        let o = base + 13 * f;
        if data[o] != 3 {
            return Err(format!("face {f} is not a triangle"));
        }
        for c in 0..3 {
            let p = o + 1 + 4 * c;
            let i = i32::from_le_bytes(data[p..p + 4].try_into().unwrap());
            if i < 0 || i as usize >= nv {
                return Err(format!("face {f}: index {i} out of range"));
            }
            triangles.push(i as u32);
        }
    }
    Ok((positions, triangles))
}

fn load(path: &Path) -> Problem {
    let t0 = Instant::now();
    let (mesh, how) = match ldf::Mesh::read(path) {
        Ok(m) => (m, "ldf::Mesh::read".to_string()),
        Err(e) => {
            let (p, t) = read_ply(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let m = ldf::Mesh::new(&p, &t).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (m, format!("bench's PLY reader + ldf::Mesh::new (ldf::Mesh::read: {e})"))
        }
    };
    let ops = mesh.operators();
    let h = mesh.mean_edge_length();
    let t = h * h;
    let l = &ops.stiffness;
    let n = l.ncols();
    let col_ptr = l.symbolic().col_ptr().to_vec();
    let row_idx = l.symbolic().row_idx().to_vec();
    let mut val: Vec<f64> = l.val().iter().map(|v| t * v).collect();
    for j in 0..n {
        let k = (col_ptr[j]..col_ptr[j + 1]).find(|&k| row_idx[k] == j).expect("diagonal stored");
        val[k] += ops.mass[j];
    }
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let how_read = format!("{how}; mesh + operators + A in {:.0} ms", t0.elapsed().as_secs_f64() * 1e3);
    Problem { name, n, col_ptr, row_idx, val, t, how_read }
}

// ------------------------------------------------------------------------------ helpers

/// SplitMix64 uniform in [-1, 1): reproducible right-hand sides without a dependency.
fn random_vec(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

/// ||A x - b|| / ||b|| with a plain CSC product (full symmetric storage), independent of
/// both libraries.
fn residual(p: &Problem, x: &[f64], b: &[f64]) -> f64 {
    let mut r: Vec<f64> = b.iter().map(|v| -v).collect();
    for j in 0..p.n {
        for k in p.col_ptr[j]..p.col_ptr[j + 1] {
            r[p.row_idx[k]] += p.val[k] * x[j];
        }
    }
    let nr = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nb = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    nr / nb
}

#[derive(Clone, Copy, Default)]
struct T2 {
    med: f64,
    min: f64,
}

/// Runs `f` `reps` times; median and min in seconds.
fn bench(reps: usize, mut f: impl FnMut()) -> T2 {
    let mut xs: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    T2 { med: xs[xs.len() / 2], min: xs[0] }
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg").map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" ")).unwrap_or_default()
}

fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse().ok()
}

fn rss_kib_of(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find(|l| l.starts_with("VmRSS:"))?.split_whitespace().nth(1)?.parse().ok()
}

// ------------------------------------------------------------------------------ faer

struct Measured {
    convert: T2,
    amd: T2,
    symbolic: T2,
    numeric: T2,
    factor: T2,
    nnz_l: usize,
    solve1: T2,
    solve32: T2,
    block32: T2,
    spmv: T2,
    spmv_csr: T2,
    resid: f64,
    resid_block: f64,
}

fn faer_matrix(p: &Problem) -> SparseColMat<usize, f64> {
    let sym = SymbolicSparseColMat::new_checked(p.n, p.n, p.col_ptr.clone(), None, p.row_idx.clone());
    SparseColMat::new(sym, p.val.clone())
}

fn run_faer(p: &Problem, par: Par, reps: usize, b: &[f64], b32: &[Vec<f64>]) -> Measured {
    faer::set_global_parallelism(par);
    let n = p.n;
    let convert = bench(reps, || {
        std::hint::black_box(faer_matrix(p));
    });
    let a = faer_matrix(p);
    let symbolic = bench(reps, || {
        std::hint::black_box(SymbolicLlt::try_new(a.symbolic(), Side::Lower).unwrap());
    });
    let amd = time_amd(&a, reps).0;
    let sym = SymbolicLlt::try_new(a.symbolic(), Side::Lower).unwrap();
    let numeric = bench(reps, || {
        std::hint::black_box(Llt::try_new_with_symbolic(sym.clone(), a.as_ref(), Side::Lower).unwrap());
    });
    let factor = bench(reps, || {
        std::hint::black_box(a.sp_cholesky(Side::Lower).unwrap());
    });
    let llt = a.sp_cholesky(Side::Lower).unwrap();

    // Exact nnz(L) for the AMD ordering (simplicial structure: no supernode padding).
    let simp = factorize_symbolic_cholesky(
        a.symbolic(),
        Side::Lower,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams { supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL, ..Default::default() },
    )
    .unwrap();

    let bmat = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
    let mut x = bmat.clone();
    let solve1 = bench(reps * 4, || {
        x.copy_from(&bmat);
        llt.solve_in_place(x.as_mut());
    });
    let xs: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
    let resid = residual(p, &xs, b);

    let cols: Vec<Mat<f64>> = b32.iter().map(|c| Mat::from_fn(n, 1, |i, _| c[i])).collect();
    let mut work: Vec<Mat<f64>> = cols.clone();
    let solve32 = bench(reps, || {
        for (w, c) in work.iter_mut().zip(&cols) {
            w.copy_from(c);
            llt.solve_in_place(w.as_mut());
        }
    });
    let block = Mat::<f64>::from_fn(n, b32.len(), |i, j| b32[j][i]);
    let mut xb = block.clone();
    let block32 = bench(reps, || {
        xb.copy_from(&block);
        llt.solve_in_place(xb.as_mut());
    });
    let last = b32.len() - 1;
    let xl: Vec<f64> = (0..n).map(|i| xb[(i, last)]).collect();
    let resid_block = residual(p, &xl, &b32[last]);

    let mut y = Mat::<f64>::zeros(n, 1);
    let spmv = bench(reps * 40, || {
        sparse_dense_matmul(y.as_mut(), Accum::Replace, a.as_ref(), bmat.as_ref(), 1.0, par);
    });
    std::hint::black_box(&y);
    Measured {
        convert,
        amd,
        symbolic,
        numeric,
        factor,
        nnz_l: simp.len_val(),
        solve1,
        solve32,
        block32,
        spmv,
        spmv_csr: spmv,
        resid,
        resid_block,
    }
}

/// faer's AMD ordering alone (what its symbolic analysis runs first): time and `(fwd, inv)`.
fn time_amd(a: &SparseColMat<usize, f64>, reps: usize) -> (T2, Vec<usize>, Vec<usize>) {
    let n = a.ncols();
    let nnz = a.val().len();
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let mut mem = MemBuffer::new(amd::order_scratch::<usize>(n, nnz));
    let t = bench(reps, || {
        amd::order(&mut fwd, &mut inv, a.symbolic(), amd::Control::default(), MemStack::new(&mut mem)).unwrap();
    });
    (t, fwd, inv)
}

/// faer's own symbolic analysis with its default settings: which variant it picks, the
/// values it stores (supernodes are dense blocks), and its AMD permutation (`fwd`, `inv`).
fn faer_structure(p: &Problem) -> (String, usize, Vec<usize>, Vec<usize>) {
    let a = faer_matrix(p);
    let s = factorize_symbolic_cholesky(a.symbolic(), Side::Lower, SymmetricOrdering::Amd, Default::default()).unwrap();
    let kind = match s.raw() {
        SymbolicCholeskyRaw::Simplicial(_) => "simplicial".to_string(),
        SymbolicCholeskyRaw::Supernodal(sn) => format!("supernodal, {} supernodes", sn.n_supernodes()),
    };
    let perm = s.perm().expect("AMD permutation");
    let (fwd, inv) = perm.arrays();
    (kind, s.len_val(), fwd.to_vec(), inv.to_vec())
}

/// Exact column counts of L for the natural order (elimination tree, O(n) memory):
/// nnz(L) and the left-looking flop count sum_j c_j^2.
fn natural_order_prediction(p: &Problem) -> (usize, f64) {
    let a = faer_matrix(p);
    let mut etree = vec![0isize; p.n];
    let mut counts = vec![0usize; p.n];
    let mut mem = MemBuffer::new(simplicial::prefactorize_symbolic_cholesky_scratch::<usize>(p.n, p.val.len()));
    simplicial::prefactorize_symbolic_cholesky(&mut etree, &mut counts, a.symbolic(), MemStack::new(&mut mem));
    let nnz = counts.iter().sum();
    let flops = counts.iter().map(|&c| (c as f64) * (c as f64)).sum();
    (nnz, flops)
}

// ------------------------------------------------------------------------------ nalgebra-sparse

/// A in nalgebra-sparse's CSC, optionally permuted symmetrically: new index `inv[old]`.
fn nalgebra_matrix(p: &Problem, inv: Option<&[usize]>) -> CscMatrix<f64> {
    match inv {
        None => CscMatrix::try_from_csc_data(p.n, p.n, p.col_ptr.clone(), p.row_idx.clone(), p.val.clone()).unwrap(),
        Some(inv) => {
            let n = p.n;
            let mut counts = vec![0usize; n];
            for j in 0..n {
                counts[inv[j]] = p.col_ptr[j + 1] - p.col_ptr[j];
            }
            let mut ptr = vec![0usize; n + 1];
            for j in 0..n {
                ptr[j + 1] = ptr[j] + counts[j];
            }
            let mut rows = vec![0usize; ptr[n]];
            let mut vals = vec![0.0; ptr[n]];
            let mut entries: Vec<(usize, f64)> = Vec::new();
            for j in 0..n {
                entries.clear();
                entries.extend((p.col_ptr[j]..p.col_ptr[j + 1]).map(|k| (inv[p.row_idx[k]], p.val[k])));
                entries.sort_unstable_by_key(|e| e.0);
                let s = ptr[inv[j]];
                for (o, &(r, v)) in entries.iter().enumerate() {
                    rows[s + o] = r;
                    vals[s + o] = v;
                }
            }
            CscMatrix::try_from_csc_data(n, n, ptr, rows, vals).unwrap()
        }
    }
}

/// nalgebra-sparse with the AMD ordering it lacks, taken from faer (`amd` is its time):
/// factorization = AMD + symmetric permutation into nalgebra's CSC + nalgebra's symbolic +
/// numeric (sums of the medians, and of the minima).
fn run_nalgebra_amd(p: &Problem, amd: T2, inv: &[usize], reps: usize, b: &[f64], b32: &[Vec<f64>]) -> Measured {
    let n = p.n;
    let convert = bench(reps, || {
        std::hint::black_box(nalgebra_matrix(p, None));
    });
    let permute = bench(reps, || {
        std::hint::black_box(nalgebra_matrix(p, Some(inv)));
    });
    let a = nalgebra_matrix(p, Some(inv));
    let sym_t = bench(reps, || {
        std::hint::black_box(CscSymbolicCholesky::factor(a.pattern().clone()));
    });
    let mut num_times = Vec::new();
    for _ in 0..reps.max(1) {
        let sym = CscSymbolicCholesky::factor(a.pattern().clone());
        let t = Instant::now();
        std::hint::black_box(CscCholesky::factor_numerical(sym, a.values()).unwrap());
        num_times.push(t.elapsed().as_secs_f64());
    }
    num_times.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let numeric = T2 { med: num_times[num_times.len() / 2], min: num_times[0] };
    let symbolic = T2 { med: permute.med + sym_t.med, min: permute.min + sym_t.min };
    let factor = T2 { med: amd.med + symbolic.med + numeric.med, min: amd.min + symbolic.min + numeric.min };
    let chol = CscCholesky::factor(&a).unwrap();
    let nnz_l = chol.l().nnz();

    // Solves include the permutation of b and of x back (faer's solve does the same inside).
    let solve_one = |src: &[f64], out: &mut DMatrix<f64>| {
        for i in 0..n {
            out[(inv[i], 0)] = src[i];
        }
        chol.solve_mut(&mut *out);
    };
    let unpermute = |xp: &DMatrix<f64>, col: usize| -> Vec<f64> { (0..n).map(|i| xp[(inv[i], col)]).collect() };
    let mut xp = DMatrix::<f64>::zeros(n, 1);
    let mut x = vec![0.0; n];
    let solve1 = bench(reps * 4, || {
        solve_one(b, &mut xp);
        for i in 0..n {
            x[i] = xp[(inv[i], 0)];
        }
    });
    let resid = residual(p, &x, b);

    let mut works: Vec<DMatrix<f64>> = (0..b32.len()).map(|_| DMatrix::zeros(n, 1)).collect();
    let solve32 = bench(reps, || {
        for (w, c) in works.iter_mut().zip(b32) {
            solve_one(c, w);
            for i in 0..n {
                x[i] = w[(inv[i], 0)];
            }
        }
    });
    let mut xb = DMatrix::<f64>::zeros(n, b32.len());
    let block32 = bench(reps, || {
        for (j, c) in b32.iter().enumerate() {
            for i in 0..n {
                xb[(inv[i], j)] = c[i];
            }
        }
        chol.solve_mut(&mut xb);
    });
    let last = b32.len() - 1;
    let resid_block = residual(p, &unpermute(&xb, last), &b32[last]);

    // SpMV on the unpermuted matrix (as libldf would store A).
    let a0 = nalgebra_matrix(p, None);
    let bm = DMatrix::<f64>::from_column_slice(n, 1, b);
    let mut y = DMatrix::<f64>::zeros(n, 1);
    let spmv = bench(reps * 40, || {
        spmm_csc_dense(0.0, &mut y, 1.0, Op::NoOp(&a0), Op::NoOp(&bm));
    });
    // A is symmetric, so its CSC arrays are also its CSR arrays: nalgebra's CSR product
    // (a gather loop) is the other way a user could do it.
    let a_csr = CsrMatrix::try_from_csr_data(n, n, p.col_ptr.clone(), p.row_idx.clone(), p.val.clone()).unwrap();
    let spmv_csr = bench(reps * 40, || {
        spmm_csr_dense(0.0, &mut y, 1.0, Op::NoOp(&a_csr), Op::NoOp(&bm));
    });
    std::hint::black_box(&y);
    Measured { convert, amd, symbolic, numeric, factor, nnz_l, solve1, solve32, block32, spmv, spmv_csr, resid, resid_block }
}

/// The child process: nalgebra-sparse's factorization in the natural order, as shipped.
/// Prints one `RESULT` line.
fn natural_worker(path: &Path) {
    let p = load(path);
    let b = random_vec(p.n, 1);
    let a = nalgebra_matrix(&p, None);
    let t = Instant::now();
    let chol = CscCholesky::factor(&a).unwrap();
    let factor_s = t.elapsed().as_secs_f64();
    let mut x = DMatrix::<f64>::from_column_slice(p.n, 1, &b);
    let t = Instant::now();
    chol.solve_mut(&mut x);
    let solve_s = t.elapsed().as_secs_f64();
    let resid = residual(&p, x.as_slice(), &b);
    println!(
        "RESULT factor_s={factor_s} solve_s={solve_s} nnz_l={} resid={resid} hwm_kib={}",
        chol.l().nnz(),
        peak_rss_kib().unwrap_or(0)
    );
}

enum Natural {
    Skipped(String),
    Done { factor_s: f64, solve_s: f64, nnz_l: usize, resid: f64, hwm_gib: f64 },
    Killed(String),
}

fn run_natural(path: &Path, timeout: f64, mem_limit_gib: f64) -> Natural {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(exe)
        .arg("--natural-worker")
        .arg(path)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn worker");
    let pid = child.id();
    let start = Instant::now();
    let mut peak = 0u64;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut out = String::new();
            for line in BufReader::new(child.stdout.take().unwrap()).lines() {
                out.push_str(&line.unwrap());
                out.push('\n');
            }
            let line = match out.lines().find(|l| l.starts_with("RESULT ")) {
                Some(l) => l.to_string(),
                None => return Natural::Killed(format!("worker exited with {status} and no result")),
            };
            let get = |k: &str| -> f64 {
                line.split_whitespace()
                    .find_map(|kv| kv.strip_prefix(&format!("{k}=")))
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(f64::NAN)
            };
            return Natural::Done {
                factor_s: get("factor_s"),
                solve_s: get("solve_s"),
                nnz_l: get("nnz_l") as usize,
                resid: get("resid"),
                hwm_gib: get("hwm_kib") / (1024.0 * 1024.0),
            };
        }
        if let Some(r) = rss_kib_of(pid) {
            peak = peak.max(r);
        }
        let gib = peak as f64 / (1024.0 * 1024.0);
        let why = if start.elapsed().as_secs_f64() > timeout {
            Some(format!("> {timeout:.0} s (killed at the timeout; resident {gib:.2} GiB)"))
        } else if gib > mem_limit_gib {
            Some(format!("killed at {gib:.2} GiB resident (limit {mem_limit_gib} GiB)"))
        } else {
            None
        };
        if let Some(why) = why {
            let _ = child.kill();
            let _ = child.wait();
            return Natural::Killed(why);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

// ------------------------------------------------------------------------------ report

fn ms(t: T2) -> String {
    format!("{:>9.2} {:>9.2}", t.med * 1e3, t.min * 1e3)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--natural-worker") {
        natural_worker(Path::new(&args[1]));
        return;
    }
    let mut meshes: Vec<PathBuf> = Vec::new();
    let (mut timeout, mut mem_limit_gib, mut reps) = (120.0, 4.0, 5usize);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--timeout" => timeout = it.next().and_then(|v| v.parse().ok()).expect("--timeout SECONDS"),
            "--mem-limit-gib" => mem_limit_gib = it.next().and_then(|v| v.parse().ok()).expect("--mem-limit-gib G"),
            "--reps" => reps = it.next().and_then(|v| v.parse().ok()).expect("--reps N"),
            "-h" | "--help" => {
                println!("usage: sparse-choice [MESH.ply ...] [--timeout S] [--mem-limit-gib G] [--reps N]");
                return;
            }
            _ => meshes.push(PathBuf::from(a)),
        }
    }
    if meshes.is_empty() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
        let data = data.canonicalize().unwrap_or(data);
        meshes = vec![
            data.join("scape/meshes/mesh000.ply"),
            data.join("tosca/meshes/cat0.ply"),
            data.join("tosca/meshes/michael0.ply"),
        ];
    }

    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap().trim().to_string()))
        .unwrap_or_else(|| "unknown".into());
    println!("== sparse-choice: faer 0.24 vs nalgebra-sparse 0.12 (A = M + t L, t = mean edge length^2)");
    println!("cpu: {cpu}, {} threads available", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    println!("faer: AMD ordering, threads 1 (Par::Seq) and 2 (Par::rayon(2)); nalgebra-sparse: single-threaded");
    println!("reps: factor/symbolic/numeric/convert/32 solves {reps}, 1 solve {}, spmv {}; columns: median min (ms)", reps * 4, reps * 40);
    println!("load average at start: {} (other work on the machine inflates medians; min is the steadier figure)", loadavg());
    println!("natural-order nalgebra run: child process, timeout {timeout} s, memory limit {mem_limit_gib} GiB");

    let mut summary = Vec::new();
    for path in &meshes {
        let p = load(path);
        let nnz_a = p.val.len();
        println!("\n== {} ({}): n = {}, nnz(A) = {nnz_a}, t = {:.6e}", p.name, path.display(), p.n, p.t);
        println!("   {}", p.how_read);
        let b = random_vec(p.n, 1);
        let b32: Vec<Vec<f64>> = (0..32).map(|k| random_vec(p.n, 100 + k)).collect();

        let f1 = run_faer(&p, Par::Seq, reps, &b, &b32);
        let f2 = run_faer(&p, Par::rayon(2), reps, &b, &b32);
        faer::set_global_parallelism(Par::Seq);
        let (kind, stored, fwd, inv) = faer_structure(&p);
        let (_, amd_fwd, amd_inv) = time_amd(&faer_matrix(&p), 1);
        let same_perm = amd_fwd == fwd && amd_inv == inv;
        let na = run_nalgebra_amd(&p, f1.amd, &inv, reps, &b, &b32);
        let (pred_nnz, pred_flops) = natural_order_prediction(&p);
        // u_pattern + l_pattern indices (usize) + values: 24 bytes per entry of L.
        let pred_gib = pred_nnz as f64 * 24.0 / (1u64 << 30) as f64;
        let natural = if pred_gib > mem_limit_gib {
            Natural::Skipped(format!("predicted factor {pred_gib:.2} GiB > limit {mem_limit_gib} GiB: not run"))
        } else {
            run_natural(path, timeout, mem_limit_gib)
        };

        println!("faer symbolic: {kind}, stores {stored} values; exact nnz(L) with AMD = {}", f1.nnz_l);
        println!("faer's amd::order alone gives the permutation its symbolic uses: {}", if same_perm { "yes" } else { "NO" });
        println!("nalgebra natural order: predicted nnz(L) = {pred_nnz} ({pred_gib:.2} GiB), ~{pred_flops:.3e} flops");
        println!("{:<48} {:>19} {:>19} {:>19} {:>9}", "step (ms: median min)", "faer 1 thread", "faer 2 threads", "nalgebra + AMD", "nalg/faer1");
        let row = |name: &str, a: T2, b: T2, c: T2| {
            println!("{name:<48} {} {} {} {:>9.2}", ms(a), ms(b), ms(c), c.med / a.med);
        };
        row("convert arrays to the library's CSC", f1.convert, f2.convert, na.convert);
        row("  AMD ordering (faer's amd, both)", f1.amd, f2.amd, na.amd);
        row("  symbolic (faer: incl. AMD; nalg: permute+sym.)", f1.symbolic, f2.symbolic, na.symbolic);
        row("  numeric", f1.numeric, f2.numeric, na.numeric);
        row("Cholesky factorization, total", f1.factor, f2.factor, na.factor);
        row("1 solve", f1.solve1, f2.solve1, na.solve1);
        row("32 solves, one after the other", f1.solve32, f2.solve32, na.solve32);
        row("1 solve of a 32-column block", f1.block32, f2.block32, na.block32);
        row("SpMV A x (nalgebra: CscMatrix)", f1.spmv, f2.spmv, na.spmv);
        row("SpMV A x (nalgebra: CsrMatrix, A symmetric)", f1.spmv, f2.spmv, na.spmv_csr);
        println!("{:<48} {:>19} {:>19} {:>19}", "nnz(L)", f1.nnz_l, f2.nnz_l, na.nnz_l);
        println!("{:<48} {:>19.3e} {:>19.3e} {:>19.3e}", "residual ||Ax-b||/||b||, 1 rhs", f1.resid, f2.resid, na.resid);
        println!("{:<48} {:>19.3e} {:>19.3e} {:>19.3e}", "residual, block column 32", f1.resid_block, f2.resid_block, na.resid_block);
        let nat_ratio = match &natural {
            Natural::Skipped(why) | Natural::Killed(why) => {
                println!("nalgebra natural order (as shipped): {why}");
                None
            }
            Natural::Done { factor_s, solve_s, nnz_l, resid, hwm_gib } => {
                println!(
                    "nalgebra natural order (as shipped): factor {:.2} ms, 1 solve {:.2} ms, nnz(L) = {nnz_l}, residual {resid:.3e}, peak RSS {hwm_gib:.2} GiB; factor ratio vs faer 1 thread {:.1}",
                    factor_s * 1e3,
                    solve_s * 1e3,
                    factor_s / f1.factor.med
                );
                Some(factor_s / f1.factor.med)
            }
        };
        summary.push((p.name.clone(), p.n, na.factor.med / f1.factor.med, nat_ratio, na.solve1.med / f1.solve1.med, na.spmv.med.min(na.spmv_csr.med) / f1.spmv.med, f1.factor.med / f2.factor.med));
    }
    println!("\n== summary (ratios of medians; > 1 means nalgebra-sparse is slower)");
    println!("{:<10} {:>7} {:>18} {:>22} {:>14} {:>10} {:>18}", "mesh", "n", "factor nalg+AMD/faer", "factor nalg natural/faer", "solve nalg/faer", "spmv*", "faer 1t/2t factor");
    for (name, n, fa, nat, s, m, sp) in summary {
        let nat = nat.map(|r| format!("{r:.1}")).unwrap_or_else(|| "not run / killed".into());
        println!("{name:<10} {n:>7} {fa:>18.2} {nat:>22} {s:>14.2} {m:>10.2} {sp:>18.2}");
    }
    println!("(* spmv: nalgebra's faster of CscMatrix/CsrMatrix; all ratios against faer on 1 thread)");
    println!("load average at end: {}", loadavg());
    println!("peak RSS of this process: {:.2} GiB", peak_rss_kib().unwrap_or(0) as f64 / (1024.0 * 1024.0));
}
