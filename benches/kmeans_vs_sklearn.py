#!/usr/bin/env python3
"""libldf's MWK-means and k-means++ next to scikit-learn's KMeans on one data set.

One seeded data set of N x 7 points (default 500,000): a Gaussian mixture of 40 blobs
(random centres in [-0.8, 0.8]^7, scales 0.05..0.25), clipped to [-1, 1] -- synthetic,
since real scaled SI-HKS + AGD descriptors are not produced by libldf yet. It is written
to a temporary raw float64 file that `target/release/examples/kmeans_bench` reads, so
both sides cluster the same bits.

Timings: wall-clock of the fit alone (data generation and loading excluded); with
--reps R, the three runs are interleaved R times and the minimum and median are given.

Threads: scikit-learn's Lloyd runs on OpenMP threads, set with threadpoolctl
(`threadpool_limits(THREADS)`) and OMP_NUM_THREADS / OPENBLAS_NUM_THREADS set before
numpy is imported; libldf on a rayon pool of THREADS (`--threads`, which sets the global
pool).

Prints one line per run and the ratios libldf / scikit-learn. Never fails on a time.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

ap = argparse.ArgumentParser()
ap.add_argument("--n", type=int, default=500_000)
ap.add_argument("--k", type=int, default=100)
ap.add_argument("--threads", type=int, default=2)
ap.add_argument("--seed", type=int, default=0)
ap.add_argument("--bin", default=None, help="kmeans_bench binary")
ap.add_argument("--extra", default="", help="extra arguments for the MWK-means run")
ap.add_argument("--reps", type=int, default=1, help="interleaved repetitions (min, median)")
args = ap.parse_args()

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[var] = str(args.threads)

import numpy as np  # noqa: E402
import sklearn  # noqa: E402
from sklearn.cluster import KMeans  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

DIM = 7
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
binary = args.bin or os.path.join(root, "target", "release", "examples", "kmeans_bench")


def mixture(n, dim, m, seed):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-0.8, 0.8, (m, dim))
    scales = rng.uniform(0.05, 0.25, m)
    j = rng.integers(0, m, n)
    x = centres[j] + scales[j, None] * rng.standard_normal((n, dim))
    return np.clip(x, -1.0, 1.0)


data = np.ascontiguousarray(mixture(args.n, DIM, 40, 2014), dtype=np.float64)
print(
    f"data: {args.n} x {DIM} Gaussian mixture (40 blobs, clipped to [-1, 1]), K = {args.k}, "
    f"{args.threads} threads; scikit-learn {sklearn.__version__}, numpy {np.__version__}"
)

with tempfile.TemporaryDirectory() as tmp:
    path = os.path.join(tmp, "points.f64")
    data.astype("<f8").tofile(path)

    def sklearn_run():
        with threadpool_limits(args.threads):
            km = KMeans(
                n_clusters=args.k,
                n_init=1,
                init="k-means++",
                algorithm="lloyd",
                random_state=args.seed,
            )
            t = time.perf_counter()
            km.fit(data)
            return time.perf_counter() - t, km

    def ours(method, extra=""):
        cmd = [
            binary, "--data", path, "--n", str(args.n), "--dim", str(DIM),
            "--k", str(args.k), "--method", method, "--threads", str(args.threads),
            "--seed", str(args.seed),
        ] + extra.split()
        env = dict(os.environ, RAYON_NUM_THREADS=str(args.threads))
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        line = out.strip().splitlines()[-1]
        return dict(f.split("=", 1) for f in line.split())

    runs = [("MWK-means (defaults)", "mwk", args.extra), ("k-means++ / Lloyd", "kpp", "")]
    times = {"sk": [], "mwk": [], "kpp": []}
    last = {}
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    for rep in range(args.reps):
        secs, km = sklearn_run()
        times["sk"].append(secs)
        for name, method, extra in runs:
            kv = ours(method, extra)
            times[method].append(float(kv["seconds"]))
            last[method] = kv
    print(f"load average at end: {os.getloadavg()[0]:.2f}")

    def stat(v):
        v = sorted(v)
        return v[0], v[len(v) // 2]

    sk_min, sk_med = stat(times["sk"])
    sk_conv = km.n_iter_ < km.max_iter
    print(
        f"scikit-learn KMeans (lloyd, k-means++, n_init=1, tol=1e-4, max_iter=300): "
        f"min {sk_min:.3f} s, median {sk_med:.3f} s over {args.reps}, iterations {km.n_iter_}, "
        f"converged {sk_conv}, inertia {km.inertia_:.6e}"
    )
    for name, method, extra in runs:
        kv = last[method]
        mn, md = stat(times[method])
        print(
            f"libldf {name}: min {mn:.3f} s ({mn / sk_min:.2f}x scikit-learn), median {md:.3f} s "
            f"({md / sk_med:.2f}x), iterations {kv['iterations']}, converged {kv['converged']}, "
            f"criterion {kv['criterion']}"
            + (f", anomalous clusters {kv['anomalous']}" if method == "mwk" else "")
            + f", re-seeded {kv['reseeded']}, non-empty {kv['nonempty']}"
        )
    if args.extra:
        print(f"(MWK-means extra arguments: {args.extra})")
sys.stdout.flush()
