#!/usr/bin/env python3
"""libldf's eigensolver vs scipy's eigsh (shift-invert, SuperLU) on the same L and M.

Run by hand (never part of the tests):

    benches/run_spectrum_vs_scipy.sh [--k 100] [--meshes faust_r/tr_reg_000 scape/mesh000 ...]

In one process: libldf (ctypes, target/release/libldf.so) builds each mesh, its L and M
are copied out (ldf_mesh_stiffness_csr, ldf_mesh_mass) and handed to
scipy.sparse.linalg.eigsh(L, k, M, sigma=-1/area, which='LM') — the same shift libldf
uses — while libldf's own ldf_mesh_spectrum is timed on a fresh mesh. Both get one
thread (RAYON_NUM_THREADS=1, OPENBLAS_NUM_THREADS=1; with OpenBLAS threading eigsh is
several times slower, method.md §8). Each solver runs --repeat times (3 by default; libldf
on a fresh mesh each time) and its fastest run is reported: on a shared machine one run
of either side could be 30% off. Reported: times, their ratio, the largest relative
eigenvalue difference, and each side's largest relative residual
||L phi - lambda M phi|| / ((||L||_inf + |lambda| max M) ||phi||).
With scikit-sparse importable (run_spectrum_vs_scipy.sh builds it against Debian's
libsuitesparse-dev), eigsh is also run with CHOLMOD's factorization of L - sigma M as its
OPinv: the strongest scipy setup. libldf's peak memory is measured in a fresh child process
(VmHWM after a reset, minus the RSS before the call). SI-HKS for all vertices (default
parameters) is timed on the cached spectrum.
"""
import argparse
import ctypes
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("RAYON_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.sparse.linalg import LinearOperator, eigsh  # noqa: E402

try:
    from sksparse.cholmod import cholesky  # noqa: E402
except ImportError:
    cholesky = None

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from plyio import read_binary_ply  # noqa: E402


class Ldf:
    def __init__(self, path):
        self.lib = lib = ctypes.CDLL(str(path))
        vp, sz = ctypes.c_void_p, ctypes.c_size_t
        lib.ldf_mesh_new.argtypes = [vp, sz, vp, sz, ctypes.POINTER(vp)]
        lib.ldf_mesh_free.argtypes = [vp]
        lib.ldf_mesh_free.restype = None
        lib.ldf_mesh_vertex_count.argtypes = [vp]
        lib.ldf_mesh_vertex_count.restype = sz
        lib.ldf_mesh_stiffness_nnz.argtypes = [vp, ctypes.POINTER(sz)]
        lib.ldf_mesh_stiffness_csr.argtypes = [vp, vp, sz, vp, vp, sz]
        lib.ldf_mesh_mass.argtypes = [vp, vp, sz]
        lib.ldf_mesh_spectrum.argtypes = [vp, sz, vp, vp]
        lib.ldf_mesh_sihks.argtypes = [vp, vp, vp]
        lib.ldf_last_error.argtypes = [ctypes.c_char_p, sz]
        lib.ldf_last_error.restype = sz

    def check(self, status, what):
        if status != 0:
            buf = ctypes.create_string_buffer(4096)
            self.lib.ldf_last_error(buf, len(buf))
            raise RuntimeError(f"{what}: status {status}: {buf.value.decode()}")

    def mesh(self, V, F):
        out = ctypes.c_void_p()
        self.check(self.lib.ldf_mesh_new(V.ctypes.data, V.shape[0], F.ctypes.data, F.shape[0], ctypes.byref(out)),
                   "ldf_mesh_new")
        return out

    def operators(self, m):
        n = self.lib.ldf_mesh_vertex_count(m)
        nnz = ctypes.c_size_t()
        self.check(self.lib.ldf_mesh_stiffness_nnz(m, ctypes.byref(nnz)), "nnz")
        rp = np.empty(n + 1, dtype=np.uintp)
        ci = np.empty(nnz.value, dtype=np.uint32)
        va = np.empty(nnz.value)
        mass = np.empty(n)
        self.check(self.lib.ldf_mesh_stiffness_csr(m, rp.ctypes.data, n + 1, ci.ctypes.data, va.ctypes.data,
                                                   nnz.value), "csr")
        self.check(self.lib.ldf_mesh_mass(m, mass.ctypes.data, n), "mass")
        return sp.csr_matrix((va, ci, rp), shape=(n, n)), mass

    def spectrum(self, m, k):
        n = self.lib.ldf_mesh_vertex_count(m)
        lam = np.empty(k)
        phi = np.empty((n, k))
        self.check(self.lib.ldf_mesh_spectrum(m, k, lam.ctypes.data, phi.ctypes.data), "ldf_mesh_spectrum")
        return lam, phi

    def sihks(self, m):
        out = np.empty((self.lib.ldf_mesh_vertex_count(m), 6))
        self.check(self.lib.ldf_mesh_sihks(m, None, out.ctypes.data), "ldf_mesh_sihks")
        return out


def rss_kib(field):
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def ldf_peak_mib(lib, mesh_path, k):
    """libldf's extra peak memory for one spectrum (MiB), measured in a fresh Python
    process: forking this one after libldf's thread pool started would leave the child
    without its worker threads."""
    import subprocess
    out = subprocess.run([sys.executable, __file__, "--peak-child", str(mesh_path), "--k", str(k), "--lib", lib],
                         capture_output=True, text=True, timeout=600)
    try:
        return float(out.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return float("nan")


def peak_child(args):
    ldf = Ldf(args.lib)
    V, F = read_binary_ply(args.peak_child)
    F = np.ascontiguousarray(F, dtype=np.uint32)
    m = ldf.mesh(V, F)
    Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to the current RSS
    base = rss_kib("VmRSS")
    ldf.spectrum(m, args.k)
    print((rss_kib("VmHWM") - base) / 1024)


def eigsh_cholmod(L, M, k, sigma):
    factor = cholesky((L - sigma * M).tocsc())
    n = L.shape[0]
    opinv = LinearOperator((n, n), matvec=factor, dtype=np.float64)
    return eigsh(L, k=k, M=M, sigma=sigma, which="LM", OPinv=opinv)


def residual(L, mass, lam, phi):
    linf = abs(L).sum(axis=1).max()
    r = L @ phi - (mass[:, None] * phi) * lam[None, :]
    return float(np.max(np.linalg.norm(r, axis=0) / ((linf + np.abs(lam) * mass.max()) * np.linalg.norm(phi, axis=0))))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data"))
    ap.add_argument("--lib", default=str(REPO / "target" / "release" / "libldf.so"))
    ap.add_argument("--k", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs of each solver per mesh; the fastest is reported (default 3)")
    ap.add_argument("--meshes", nargs="+",
                    default=["faust_r/tr_reg_000", "scape/mesh000", "tosca/cat0", "tosca/david0"])
    ap.add_argument("--peak-child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.peak_child:
        return peak_child(args)
    ldf = Ldf(args.lib)
    print(f"scipy {scipy.__version__}, numpy {np.__version__}; RAYON_NUM_THREADS={os.environ['RAYON_NUM_THREADS']} "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; k = {args.k}; load {os.getloadavg()}")
    print(f"CHOLMOD (scikit-sparse): {'yes' if cholesky else 'not importable, column left empty'}")
    print(f"{'mesh':<20} {'n':>6} {'SuperLU s':>9} {'CHOLMOD s':>9} {'libldf s':>9} {'SLU/ldf':>7} "
          f"{'CHM/ldf':>7} {'max rel dlambda':>15} {'res scipy':>9} {'res ldf':>8} {'ldf MiB':>7} "
          f"{'SI-HKS s':>8}")
    for name in args.meshes:
        ds, shape = name.split("/")
        mesh_path = Path(args.data) / ds / "meshes" / f"{shape}.ply"
        V, F = read_binary_ply(mesh_path)
        F = np.ascontiguousarray(F, dtype=np.uint32)  # libldf's index type
        m = ldf.mesh(V, F)
        L, mass = ldf.operators(m)
        ldf.lib.ldf_mesh_free(m)
        area = mass.sum()
        M = sp.diags(mass).tocsc()
        t_scipy = float("inf")
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            lam_s, phi_s = eigsh(L.tocsc(), k=args.k, M=M, sigma=-1.0 / area, which="LM")
            t_scipy = min(t_scipy, time.perf_counter() - t0)
        order = np.argsort(lam_s)
        lam_s, phi_s = lam_s[order], phi_s[:, order]
        t_chol = float("nan")
        if cholesky is not None:
            t_chol = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                lam_c, _ = eigsh_cholmod(L.tocsc(), M, args.k, -1.0 / area)
                t_chol = min(t_chol, time.perf_counter() - t0)
        t_ldf = float("inf")
        for _ in range(args.repeat):
            m = ldf.mesh(V, F)  # fresh: the spectrum is cached per mesh
            t0 = time.perf_counter()
            lam_l, phi_l = ldf.spectrum(m, args.k)
            t_ldf = min(t_ldf, time.perf_counter() - t0)
            if _ + 1 < args.repeat:
                ldf.lib.ldf_mesh_free(m)
        t0 = time.perf_counter()
        ldf.sihks(m)
        t_sihks = time.perf_counter() - t0
        ldf.lib.ldf_mesh_free(m)
        peak = ldf_peak_mib(args.lib, mesh_path, args.k)
        dl = float(np.max(np.abs(lam_l[1:] - lam_s[1:]) / lam_s[1:]))
        print(f"{name:<20} {V.shape[0]:>6} {t_scipy:>9.2f} {t_chol:>9.2f} {t_ldf:>9.2f} {t_scipy / t_ldf:>7.2f} "
              f"{t_chol / t_ldf:>7.2f} {dl:>15.1e} {residual(L, mass, lam_s, phi_s):>9.1e} "
              f"{residual(L, mass, lam_l, phi_l):>8.1e} {peak:>7.0f} {t_sihks:>8.3f}", flush=True)


if __name__ == "__main__":
    main()
