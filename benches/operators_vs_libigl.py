#!/usr/bin/env python3
"""libldf vs libigl: cotangent Laplacian + lumped mass on a TOSCA mesh.

Run by hand (never part of the tests; it fails only on a wrong result, never on a time):

    benches/run_operators_vs_libigl.sh            # builds libldf, makes benches/.venv, runs 1 and 2 threads
    python3 benches/operators_vs_libigl.py --threads 1 [--data DIR] [--mesh michael0] [--lib PATH]

One process loads both libraries (libldf through ctypes on its C ABI) and times, interleaved
over --reps repetitions (median and min reported):

  libigl   igl.cotmatrix(V, F) and igl.massmatrix(V, F, MASSMATRIX_TYPE_BARYCENTRIC),
           each returning a scipy.sparse matrix (the pybind/nanobind conversion included);
  libldf   ldf_mesh_new (validation + cleaning + geometry), the first operator build
           (ldf_mesh_stiffness_nnz triggers it; it is cached per mesh, so each repetition
           uses a fresh mesh), and the copy-out (ldf_mesh_stiffness_csr + ldf_mesh_mass into
           freshly allocated numpy arrays), reported separately and in total.

Correctness is checked in the same run: libldf's L must equal -igl.cotmatrix and its mass
diagonal libigl's barycentric mass (max abs difference relative to the max |entry|).

--threads N sets RAYON_NUM_THREADS (libldf's pool), OPENBLAS_NUM_THREADS and OMP_NUM_THREADS
before any library is loaded. libigl's cotmatrix/massmatrix are single-threaded.
OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are left as found (no BLAS in the hot path) and printed.
The mesh data is read from ../shared/data beside the repository root unless --data is given;
it is never copied anywhere.
"""

import argparse
import csv
import ctypes
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default=str(REPO.parent / "shared" / "data"),
                   help="data folder holding index.csv and tosca/meshes/ (default: ../shared/data beside the repo)")
    p.add_argument("--mesh", default="michael0", help="TOSCA shape name (default michael0, 52,565 vertices)")
    p.add_argument("--ply", default=None, help="explicit PLY path (overrides --data/--mesh; no index.csv check)")
    p.add_argument("--lib", default=str(REPO / "target" / "release" / "libldf.so"), help="path to libldf.so")
    p.add_argument("--threads", type=int, default=1, help="threads for libldf (RAYON_NUM_THREADS); default 1")
    p.add_argument("--reps", type=int, default=7, help="timed repetitions (default 7), after one warm-up")
    return p.parse_args()


ARGS = parse_args()
# Pin threads before numpy, scipy, igl or libldf are loaded.
for var in ("RAYON_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plyio import read_binary_ply  # noqa: E402
import scipy  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import igl  # noqa: E402


# ----------------------------------------------------------------------------- PLY reading


def locate_mesh():
    if ARGS.ply:
        return Path(ARGS.ply), None
    data = Path(ARGS.data)
    index = data / "index.csv"
    expected = None
    if index.exists():
        with open(index, newline="") as f:
            for row in csv.DictReader(f):
                if row["dataset"] == "tosca" and row["shape"] == ARGS.mesh:
                    expected = (int(row["vertices"]), int(row["faces"]))
    else:
        print(f"warning: {index} not found; vertex/face counts not checked")
    return data / "tosca" / "meshes" / f"{ARGS.mesh}.ply", expected


# ----------------------------------------------------------------------------- libldf via ctypes
class Ldf:
    def __init__(self, path):
        self.lib = lib = ctypes.CDLL(path)
        c_size_p = ctypes.POINTER(ctypes.c_size_t)
        lib.ldf_mesh_new.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t,
                                     ctypes.POINTER(ctypes.c_void_p)]
        lib.ldf_mesh_new.restype = ctypes.c_int32
        lib.ldf_mesh_free.argtypes = [ctypes.c_void_p]
        lib.ldf_mesh_free.restype = None
        lib.ldf_mesh_vertex_count.argtypes = [ctypes.c_void_p]
        lib.ldf_mesh_vertex_count.restype = ctypes.c_size_t
        lib.ldf_mesh_stiffness_nnz.argtypes = [ctypes.c_void_p, c_size_p]
        lib.ldf_mesh_stiffness_nnz.restype = ctypes.c_int32
        lib.ldf_mesh_stiffness_csr.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
                                               ctypes.c_void_p, ctypes.c_size_t]
        lib.ldf_mesh_stiffness_csr.restype = ctypes.c_int32
        lib.ldf_mesh_mass.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
        lib.ldf_mesh_mass.restype = ctypes.c_int32
        lib.ldf_last_error.argtypes = [ctypes.c_char_p, ctypes.c_size_t]
        lib.ldf_last_error.restype = ctypes.c_size_t
        lib.ldf_version_string.argtypes = []
        lib.ldf_version_string.restype = ctypes.c_char_p

    def check(self, status, what):
        if status != 0:
            buf = ctypes.create_string_buffer(4096)
            self.lib.ldf_last_error(buf, len(buf))
            raise RuntimeError(f"{what} failed with status {status}: {buf.value.decode(errors='replace')}")

    def mesh_new(self, xyz, tri):
        out = ctypes.c_void_p()
        self.check(self.lib.ldf_mesh_new(xyz.ctypes.data, xyz.shape[0], tri.ctypes.data, tri.shape[0],
                                         ctypes.byref(out)), "ldf_mesh_new")
        return out

    def nnz(self, mesh):
        n = ctypes.c_size_t()
        self.check(self.lib.ldf_mesh_stiffness_nnz(mesh, ctypes.byref(n)), "ldf_mesh_stiffness_nnz")
        return n.value

    def copy_out(self, mesh, nnz):
        n = self.lib.ldf_mesh_vertex_count(mesh)
        row_ptr = np.empty(n + 1, dtype=np.uintp)
        col_idx = np.empty(nnz, dtype=np.uint32)
        values = np.empty(nnz, dtype=np.float64)
        mass = np.empty(n, dtype=np.float64)
        self.check(self.lib.ldf_mesh_stiffness_csr(mesh, row_ptr.ctypes.data, n + 1, col_idx.ctypes.data,
                                                   values.ctypes.data, nnz), "ldf_mesh_stiffness_csr")
        self.check(self.lib.ldf_mesh_mass(mesh, mass.ctypes.data, n), "ldf_mesh_mass")
        return row_ptr, col_idx, values, mass


# ----------------------------------------------------------------------------- environment
def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def version(dist):
    try:
        from importlib.metadata import version as v
        return v(dist)
    except Exception:
        return "unknown"


def git_head():
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except Exception:
        return "none (no commit)"


def loadavg():
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "unknown"


def fmt_ms(xs):
    return f"{statistics.median(xs) * 1e3:9.2f} {min(xs) * 1e3:9.2f}"


def main():
    path, expected = locate_mesh()
    ldf = Ldf(ARGS.lib)

    print("== environment")
    print(f"date              {time.strftime('%Y-%m-%d %H:%M:%S %Z')}")
    print(f"cpu               {cpu_model()} ({os.cpu_count()} logical cores)")
    print(f"python            {platform.python_version()}  numpy {np.__version__}  scipy {scipy.__version__}  "
          f"libigl {version('libigl')}")
    print(f"libldf            {ldf.lib.ldf_version_string().decode()} ({ARGS.lib}), git {git_head()}")
    for var in ("RAYON_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE",
                "OPENBLAS_L2_SIZE"):
        print(f"{var:<17} {os.environ.get(var, '(unset)')}")
    print("threads           libldf uses RAYON_NUM_THREADS; libigl cotmatrix/massmatrix are single-threaded")
    print(f"load average      {loadavg()} at start (other work on the machine inflates medians)")

    V, F = read_binary_ply(path)
    print(f"mesh              {path}: {V.shape[0]} vertices, {F.shape[0]} triangles")
    if expected is not None:
        if (V.shape[0], F.shape[0]) != expected:
            raise SystemExit(f"counts {V.shape[0]}/{F.shape[0]} differ from index.csv {expected}")
        print(f"                  matches index.csv ({expected[0]} vertices, {expected[1]} faces)")
    Vd = np.ascontiguousarray(V, dtype=np.float64)
    Fi = np.ascontiguousarray(F, dtype=np.int64)  # libigl's preferred index type
    Fu = np.ascontiguousarray(F, dtype=np.uint32)  # libldf's

    def run_igl():
        t0 = time.perf_counter()
        C = igl.cotmatrix(Vd, Fi)
        t1 = time.perf_counter()
        M = igl.massmatrix(Vd, Fi, igl.MASSMATRIX_TYPE_BARYCENTRIC)
        t2 = time.perf_counter()
        return (t1 - t0, t2 - t1, t2 - t0), (C, M)

    def run_ldf():
        t0 = time.perf_counter()
        mesh = ldf.mesh_new(Vd, Fu)
        t1 = time.perf_counter()
        nnz = ldf.nnz(mesh)
        t2 = time.perf_counter()
        out = ldf.copy_out(mesh, nnz)
        t3 = time.perf_counter()
        ldf.lib.ldf_mesh_free(mesh)
        return (t1 - t0, t2 - t1, t3 - t2, t3 - t0), out

    # Warm-up (page faults, lazy imports), not timed; its results are checked below.
    _, (C, M) = run_igl()
    _, (row_ptr, col_idx, values, mass) = run_ldf()

    igl_t, ldf_t = [], []
    for r in range(ARGS.reps):
        # Interleaved, alternating which library goes first.
        if r % 2 == 0:
            igl_t.append(run_igl()[0]); ldf_t.append(run_ldf()[0])
        else:
            ldf_t.append(run_ldf()[0]); igl_t.append(run_igl()[0])

    # ------------------------------------------------------------------ correctness
    n = V.shape[0]
    L = sp.csr_matrix((values, col_idx.astype(np.int64), row_ptr.astype(np.int64)), shape=(n, n))
    C = sp.csr_matrix(C)
    C.eliminate_zeros()
    Cmax = abs(C).max()
    dL = abs(L + C).max() / Cmax
    igl_mass = np.asarray(M.diagonal(), dtype=np.float64)
    dM = np.max(np.abs(mass - igl_mass)) / np.max(np.abs(igl_mass))
    sym = abs(L - L.T).max() / Cmax
    rowsum = np.max(np.abs(np.asarray(L.sum(axis=1)).ravel())) / Cmax
    print("\n== correctness (same run)")
    print(f"stiffness nnz     libldf {L.nnz}   libigl {C.nnz} (explicit zeros dropped)")
    print(f"max|L_ldf + C_igl| / max|C_igl|          = {dL:.3e}")
    print(f"max|M_ldf - M_igl| / max|M_igl|          = {dM:.3e}")
    print(f"max|L - L^T| / max|C|  = {sym:.3e}    max|row sum of L| / max|C| = {rowsum:.3e}")
    print(f"sum of libldf mass = {mass.sum():.10g}   sum of libigl mass = {igl_mass.sum():.10g}")
    ok = dL < 1e-10 and dM < 1e-10
    print("result            " + ("OK (L = -cotmatrix, M = barycentric mass)" if ok else "MISMATCH"))

    # ------------------------------------------------------------------ timings
    print(f"\n== timings, {ARGS.reps} interleaved repetitions after 1 warm-up "
          f"(libldf threads = {ARGS.threads}; ms)")
    print(f"{'step':<48} {'median':>9} {'min':>9}")
    rows = [
        ("libigl  cotmatrix", [t[0] for t in igl_t]),
        ("libigl  massmatrix (barycentric)", [t[1] for t in igl_t]),
        ("libigl  total", [t[2] for t in igl_t]),
        ("libldf  ldf_mesh_new (validate+clean+geometry)", [t[0] for t in ldf_t]),
        ("libldf  first operator build (stiffness_nnz)", [t[1] for t in ldf_t]),
        ("libldf  copy-out (stiffness_csr + mass)", [t[2] for t in ldf_t]),
        ("libldf  total", [t[3] for t in ldf_t]),
    ]
    for name, xs in rows:
        print(f"{name:<48} {fmt_ms(xs)}")
    igl_tot = [t[2] for t in igl_t]
    ldf_tot = [t[3] for t in ldf_t]
    ldf_ops = [t[1] + t[2] for t in ldf_t]
    print(f"ratio libldf total / libigl total        median {statistics.median(ldf_tot) / statistics.median(igl_tot):.2f}"
          f"   min {min(ldf_tot) / min(igl_tot):.2f}")
    print(f"ratio libldf (build+copy) / libigl total median {statistics.median(ldf_ops) / statistics.median(igl_tot):.2f}"
          f"   min {min(ldf_ops) / min(igl_tot):.2f}")
    print(f"load average      {loadavg()} at end")
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
