#!/usr/bin/env python3
"""libldf's intrinsic Delaunay Laplacian vs robust_laplacian.mesh_laplacian (Sharp and
Crane 2020, the authors' package), on the same triangles.

    python compare.py DUMP_DIR [REPS]

DUMP_DIR is written by `examples/intrinsic_laplacian_dump.rs` (the cleaned mesh libldf
built its operators on, its L and M, and its build time); this script runs
`robust_laplacian.mesh_laplacian(V, F, mollify_factor=1e-5)` on that V and F, REPS times
(median), and prints the largest differences of L, M and the smallest eigenvalues
(libldf's solver against scipy's eigsh on robust_laplacian's operators) and the time
ratio.

robust_laplacian's conventions: L is the weak Laplacian, positive semi-definite
(positive diagonal, off-diagonals -w_ij), the sign libldf uses; the mass M is a
diagonal sparse matrix (libldf: the vector of its diagonal).
"""
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
import robust_laplacian

d = Path(sys.argv[1])
reps = int(sys.argv[2]) if len(sys.argv) > 2 else 5
V = np.fromfile(d / "V.f64", dtype="<f8").reshape(-1, 3)
F = np.fromfile(d / "F.u32", dtype="<u4").reshape(-1, 3).astype(np.int64)
n = V.shape[0]
ptr = np.fromfile(d / "L_ptr.u64", dtype="<u8").astype(np.int64)
idx = np.fromfile(d / "L_idx.u32", dtype="<u4").astype(np.int64)
val = np.fromfile(d / "L_val.f64", dtype="<f8")
ours_L = sp.csr_matrix((val, idx, ptr), shape=(n, n))
ours_M = np.fromfile(d / "M.f64", dtype="<f8")
ours_t, ours_cot_t = (float(x) for x in (d / "time.txt").read_text().split())

times = []
for _ in range(reps):
    start = time.perf_counter()
    L, M = robust_laplacian.mesh_laplacian(V, F, mollify_factor=1e-5)
    times.append(time.perf_counter() - start)
theirs_t = float(np.median(times))
L = sp.csr_matrix(L)
M = np.asarray(sp.csr_matrix(M).diagonal()).ravel()

diff = (ours_L - L).tocoo()
scale_L = abs(L).max()
# Relative per entry over the union of both patterns, entries under 1e-9 of the
# largest left out of the relative figure (they are zero in one and rounding in the
# other); the absolute figure covers them.
union = (abs(ours_L) + abs(L)).tocsr()
union.data[:] = 1.0
a = ours_L.multiply(union).tocsr()
b = L.multiply(union).tocsr()
a_dense = np.asarray(a[union.nonzero()]).ravel()
b_dense = np.asarray(b[union.nonzero()]).ravel()
big = np.maximum(abs(a_dense), abs(b_dense)) > 1e-9 * scale_L
rel_L = float(np.max(abs(a_dense - b_dense)[big] / np.maximum(abs(a_dense), abs(b_dense))[big]))
abs_L = float(abs(diff).max() / scale_L) if diff.nnz else 0.0
rel_M = float(np.max(abs(ours_M - M) / abs(M)))
# Entries above 1e-6 of the largest that differ by more than 1e-6 relative.
wrong = int(np.sum(abs(a_dense - b_dense)[big] > 1e-6 * np.maximum(abs(a_dense), abs(b_dense))[big]))
sym = float(abs(L - L.T).max()) if (L - L.T).nnz else 0.0
# The smallest eigenvalues: ours by libldf's solver (eig.f64), theirs by scipy's
# shift-invert Lanczos on robust_laplacian's L and M; relative differences over
# eigenvalues 1.. (the first is 0 on every connected mesh: its absolute value instead).
ours_eig = np.fromfile(d / "eig.f64", dtype="<f8")
k = len(ours_eig)
theirs_eig = np.sort(sla.eigsh(L.tocsc(), k=k, M=sp.diags(M).tocsc(), sigma=-1e-8,
                               which="LM")[0])
rel_eig = float(np.max(abs(ours_eig[1:] - theirs_eig[1:]) / abs(theirs_eig[1:])))
print(f"{d.name}: {n} vertices, {F.shape[0]} triangles; L nnz ours {ours_L.nnz}, theirs {L.nnz}")
print(f"  L: max relative difference per entry {rel_L:.2e} (entries over 1e-9 of max |L|), "
      f"max |difference| / max |L| {abs_L:.2e}, entries off by more than 1e-6 relative: {wrong}")
print(f"  M: max relative difference {rel_M:.2e}; sum ours {ours_M.sum():.9g}, theirs {M.sum():.9g}")
print(f"  eigenvalues 1..{k - 1}: max relative difference {rel_eig:.2e}; first: ours "
      f"{ours_eig[0]:.1e}, theirs {theirs_eig[0]:.1e}; largest ours {ours_eig[-1]:.6g}, "
      f"theirs {theirs_eig[-1]:.6g}")
print(f"  time: ours {ours_t * 1e3:.2f} ms, robust_laplacian {theirs_t * 1e3:.2f} ms "
      f"(median of {reps}), ratio ours/theirs {ours_t / theirs_t:.2f}; "
      f"our cotan operators {ours_cot_t * 1e3:.2f} ms")
print(f"| {d.name} | {n} | {rel_L:.1e} | {abs_L:.1e} | {rel_M:.1e} | {rel_eig:.1e} | "
      f"{ours_t * 1e3:.1f} | "
      f"{theirs_t * 1e3:.1f} | {ours_t / theirs_t:.2f} |")
